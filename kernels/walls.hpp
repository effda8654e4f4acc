// Six axis-aligned planar walls: frictionless Hertz contacts with R* = R of the sphere (a wall
// of the particles' material with R -> infinity, as PFC does). Walls are smooth platens: they
// carry no tangential spring, so the probe's lateral walls never restrain lateral expansion.
#pragma once
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>

#include "aligned.hpp"
#include "contact_law.hpp"
#include "parallel.hpp"
#include "particles.hpp"

namespace tamp {

// Wall k: axis k / 2, lower wall when k is even. Its inward normal is +e (lower) or -e (upper).
struct WallSet {
  std::array<double, 6> position{};  // m
  std::array<double, 6> velocity{};  // m/s, set by the servo each step
  double length(int axis) const { return position[2 * axis + 1] - position[2 * axis]; }
  double area(int k) const {
    const int a = k / 2;
    return length((a + 1) % 3) * length((a + 2) % 3);
  }
  double volume() const { return length(0) * length(1) * length(2); }
};

// Particles close enough to a wall to touch it before the next pair-list rebuild, and per
// candidate a mask of those walls (bit k: wall k): the kernel skips the others.
inline void wall_candidates(const ParticleStore& ps, const WallSet& w, double skin,
                            AlignedVector<std::int32_t>& out, AlignedVector<std::int32_t>& mask) {
  out.clear();
  mask.clear();
  const double* pos[3] = {ps.x.data(), ps.y.data(), ps.z.data()};
  for (std::int64_t i = 0; i < ps.n; ++i) {
    std::int32_t m = 0;
    for (int a = 0; a < 3; ++a) {
      m |= (pos[a][i] - w.position[2 * a] < ps.radius[i] + skin) << (2 * a);
      m |= (w.position[2 * a + 1] - pos[a][i] < ps.radius[i] + skin) << (2 * a + 1);
    }
    if (m) out.push_back(static_cast<std::int32_t>(i)), mask.push_back(m);
  }
}

// Wall contacts of candidates: the loop body shared by the device loop (wall_forces) and the
// host ranges (wall_forces_range), made inside the loop from the loop's own (mapped) pointers.
struct WallView {
  const std::int32_t *c, *cm;
  const double *x, *y, *z, *vx, *vy, *vz, *r, *im;
  double *fx, *fy, *fz, *wall_fn, *wall_gap;
  const double* wpos;
  const double* wvel;
  double cn, two_estar, beta;
  template <bool Viscous>
  void contact(std::int64_t k) const {
    const std::int32_t i = c[k];
    const double pos[3] = {x[i], y[i], z[i]};
    double f[3] = {0.0, 0.0, 0.0};
    for (int wk = 0; wk < 6; ++wk) {
      if (!(cm[k] >> wk & 1)) continue;
      const int a = wk / 2;
      const double sign = (wk % 2 == 0) ? 1.0 : -1.0;  // inward normal
      const double gap = sign * (pos[a] - wpos[wk]);
      const double overlap = r[i] - gap;
      double fe = 0.0;
      if (overlap > 0.0) {
        const double sq = law::contact_radius(r[i], overlap);  // R* = R
        fe = law::normal_force(cn, sq, overlap);
        double fw = fe;
        if constexpr (Viscous) {
          const double va = a == 0 ? vx[i] : (a == 1 ? vy[i] : vz[i]);
          const double vn = sign * (va - wvel[wk]);  // > 0: moving away
          fw -= law::dashpot(beta, law::normal_stiffness(two_estar, sq) / im[i]) * vn;
        }
        f[a] += sign * fw;
      }
      wall_fn[6 * k + wk] = fe;
      wall_gap[6 * k + wk] = gap;
    }
    fx[i] += f[0];
    fy[i] += f[1];
    fz[i] += f[2];
  }
};

// Adds wall forces to the particles (call after gather_forces) and stores, per candidate and
// wall, the normal force magnitude and the centre-to-wall distance (for stresses). Walls
// outside a candidate's mask are skipped: their entries keep the rebuild's zero force and a
// gap that stays above the radius until the next rebuild.
template <bool Viscous = false>
void wall_forces(const AlignedVector<std::int32_t>& cand, const AlignedVector<std::int32_t>& mask,
                 const WallSet& w, const HertzMaterial& mat, ParticleStore& ps, double* wall_fn,
                 double* wall_gap) {
  const std::int64_t nc = static_cast<std::int64_t>(cand.size()), n = ps.n;
  const std::int32_t* c = cand.data();
  const std::int32_t* cm = mask.data();
  const double *x = ps.x.data(), *y = ps.y.data(), *z = ps.z.data();
  const double *vx = ps.vx.data(), *vy = ps.vy.data(), *vz = ps.vz.data();
  double *fx = ps.fx.data(), *fy = ps.fy.data(), *fz = ps.fz.data();
  const double* r = ps.radius.data();
  const double* im = ps.inv_mass.data();
  const double cn = mat.normal_prefactor(), two_estar = mat.stiffness_prefactor();
  const double beta = mat.normal_damping;
  [[maybe_unused]] const std::int64_t nv = Viscous ? n : 0;
  double wpos[6], wvel[6];  // plain copies: a target region maps them by value
  for (int k = 0; k < 6; ++k) wpos[k] = w.position[k], wvel[k] = w.velocity[k];
  TAMP_TARGET_FOR(map(to : c[0:nc], cm[0:nc], x[0:n], y[0:n], z[0:n], r[0:n], vx[0:nv], vy[0:nv],
                      vz[0:nv], im[0:nv], wpos[0:6], wvel[0:6])
                  map(tofrom : fx[0:n], fy[0:n], fz[0:n], wall_fn[0:6 * nc],
                      wall_gap[0:6 * nc]))
  for (std::int64_t k = 0; k < nc; ++k) {
    const WallView v{c,  cm, x,  y,       z,        vx,   vy,   vz,        r,    im, fx,
                     fy, fz, wall_fn, wall_gap, wpos, wvel, cn, two_estar, beta};
    v.contact<Viscous>(k);
  }
}

// wall_forces for the candidates of particles [b0, b1) on the calling thread (candidates are in
// particle order): the part of a fused pair-force region whose pair sums are final.
template <bool Viscous = false>
void wall_forces_range(const AlignedVector<std::int32_t>& cand,
                       const AlignedVector<std::int32_t>& mask, const WallSet& w,
                       const HertzMaterial& mat, ParticleStore& ps, double* wall_fn,
                       double* wall_gap, std::int64_t b0, std::int64_t b1) {
  const std::int32_t* c = cand.data();
  const std::int64_t nc = static_cast<std::int64_t>(cand.size());
  const std::int64_t k0 = std::lower_bound(c, c + nc, b0) - c;
  const std::int64_t k1 = std::lower_bound(c + k0, c + nc, b1) - c;
  double wpos[6], wvel[6];
  for (int k = 0; k < 6; ++k) wpos[k] = w.position[k], wvel[k] = w.velocity[k];
  const WallView v{c,         mask.data(), ps.x.data(),  ps.y.data(),  ps.z.data(),
                   ps.vx.data(), ps.vy.data(), ps.vz.data(), ps.radius.data(), ps.inv_mass.data(),
                   ps.fx.data(), ps.fy.data(), ps.fz.data(), wall_fn,      wall_gap,
                   wpos,      wvel,        mat.normal_prefactor(), mat.stiffness_prefactor(),
                   mat.normal_damping};
  for (std::int64_t k = k0; k < k1; ++k) v.contact<Viscous>(k);
}

}  // namespace tamp
