#include "runtime/measure/reductions.hpp"

#include <algorithm>
#include <cmath>

#include "kernels/contact_law.hpp"
#include "kernels/pair_forces_simd.hpp"
#include "kernels/parallel.hpp"

namespace tamp {

namespace {
struct Sum3 {
  double a = 0, b = 0, c = 0;
  Sum3& operator+=(const Sum3& o) {
    a += o.a;
    b += o.b;
    c += o.c;
    return *this;
  }
};
struct Sum9 {
  double m[9] = {};
  Sum9& operator+=(const Sum9& o) {
    for (int k = 0; k < 9; ++k) m[k] += o.m[k];
    return *this;
  }
};
}  // namespace

std::int64_t count_contacts(const Scene& s) {
  const double* fn = s.state.fn.data();
  return static_cast<std::int64_t>(
      block_sum<double>(s.list.size(), [&](std::int64_t p) { return fn[p] > 0.0 ? 1.0 : 0.0; }));
}

double kinetic_energy(const Scene& s) {
  const ParticleStore& ps = s.ps;
  return block_sum<double>(ps.n, [&](std::int64_t i) {
    double e = 0.5 * (ps.vx[i] * ps.vx[i] + ps.vy[i] * ps.vy[i] + ps.vz[i] * ps.vz[i]) /
               ps.inv_mass[i];
    if (s.rotation)
      e += 0.5 * (ps.wx[i] * ps.wx[i] + ps.wy[i] * ps.wy[i] + ps.wz[i] * ps.wz[i]) /
           ps.inv_inertia[i];
    return e;
  });
}

double elastic_energy(const Scene& s) {
  const ParticleStore& ps = s.ps;
  const MinImage box(s.domain);
  const HertzMaterial& m = s.material;
  double e = block_sum<double>(s.list.size(), [&](std::int64_t p) {
    const std::int32_t i = s.list.pair_i[p], j = s.list.pair_j[p];
    const auto [dx, dy, dz] = pair_branch(s, box, p);
    const double ov = ps.radius[i] + ps.radius[j] - std::sqrt(dx * dx + dy * dy + dz * dz);
    if (ov <= 0.0) return 0.0;
    const double reff = effective_radius(ps.radius[i], ps.radius[j]);
    double u = law::normal_energy(hertz_normal_force(m, reff, ov), ov);
    if (s.tangential() && !s.state.sx.empty())
      u += law::spring_energy(s.state.sx[p], s.state.sy[p], s.state.sz[p],
                              mindlin_tangential_stiffness(m, reff, ov));
    return u;
  });
  if (s.has_walls) {
    const std::int64_t nc = static_cast<std::int64_t>(s.wall_cand.size());
    e += block_sum<double>(nc, [&](std::int64_t k) {
      const std::int32_t i = s.wall_cand[k];
      double u = 0.0;
      for (int w = 0; w < 6; ++w) {
        const int a = w / 2;
        const double pos = a == 0 ? ps.x[i] : (a == 1 ? ps.y[i] : ps.z[i]);
        const double gap = (w % 2 == 0 ? 1.0 : -1.0) * (pos - s.walls.position[w]);
        const double ov = ps.radius[i] - gap;
        if (ov > 0.0) u += law::normal_energy(hertz_normal_force(m, ps.radius[i], ov), ov);
      }
      return u;
    });
  }
  return e;
}

double unbalanced_ratio(const Scene& s) {
  const ParticleStore& ps = s.ps;
  const double net = block_sum<double>(ps.n, [&](std::int64_t i) {
    return std::sqrt(ps.fx[i] * ps.fx[i] + ps.fy[i] * ps.fy[i] + ps.fz[i] * ps.fz[i]);
  });
  const PairState& st = s.state;
  Sum3 c = block_sum<Sum3>(s.list.size(), [&](std::int64_t p) {
    if (st.fn[p] <= 0.0) return Sum3{};
    return Sum3{std::sqrt(st.fx[p] * st.fx[p] + st.fy[p] * st.fy[p] + st.fz[p] * st.fz[p]), 1.0,
                0.0};
  });
  Sum3 w = block_sum<Sum3>(static_cast<std::int64_t>(s.wall_fn.size()), [&](std::int64_t k) {
    return s.wall_fn[k] > 0.0 ? Sum3{s.wall_fn[k], 1.0, 0.0} : Sum3{};
  });
  const double ncontacts = c.b + w.b;
  if (ps.n == 0 || ncontacts == 0.0) return 0.0;
  const double mean_contact = (c.a + w.a) / ncontacts;
  return (net / ps.n) / mean_contact;
}

namespace {
// The contact part of V times the Love-Weber stress, all nine components.
Sum9 contact_virial(const Scene& s) {
  const MinImage box(s.domain);
  // Raw pointers: through the Scene the loop reloads every vector's data each pair.
  const double *fn = s.state.fn.data(), *fx = s.state.fx.data(), *fy = s.state.fy.data(),
               *fz = s.state.fz.data();
  const double *x = s.ps.x.data(), *y = s.ps.y.data(), *z = s.ps.z.data();
  const std::int32_t *pi = s.list.pair_i.data(), *pj = s.list.pair_j.data();
  return block_sum<Sum9>(s.list.size(), [=](std::int64_t p) {
    Sum9 r;
    if (fn[p] <= 0.0) return r;
    const std::array<double, 3> l = pair_branch(x, y, z, pi[p], pj[p], box);
    const double f[3] = {-fx[p], -fy[p], -fz[p]};  // force on j
    for (int a = 0; a < 3; ++a)
      for (int b = 0; b < 3; ++b) r.m[3 * a + b] = f[a] * l[b];
    return r;
  });
}

// Its diagonal, each component summed in the same blocks and order with the same operands, so
// the same bits as contact_virial's: written for the FIRE steps of the periodic cell, which
// take it every step. Each block's terms first (the SIMD kernel's lanes, the scalar branch
// for the rest), +0 for a pair apart as contact_virial's empty term, selected without a branch
// (touching and apart pairs alternate unpredictably in the list); then their sums in pair
// order.
Sum3 contact_normal_virial(const Scene& s) {
  const MinImage box(s.domain);
  const double *fn = s.state.fn.data(), *fx = s.state.fx.data(), *fy = s.state.fy.data(),
               *fz = s.state.fz.data();
  const double *x = s.ps.x.data(), *y = s.ps.y.data(), *z = s.ps.z.data();
  const std::int32_t *pi = s.list.pair_i.data(), *pj = s.list.pair_j.data();
  const std::int64_t n = s.list.size(), nb = detail::reduce_blocks(n);
  [[maybe_unused]] const char* isa = s.simd_isa.c_str();
#if defined(TAMP_OFFLOAD)
  const std::int64_t lanes = 0;  // the offload build has no host SIMD kernels
#else
  const std::int64_t lanes = s.simd ? simd_lanes(isa) : 0;
#endif
  std::vector<Sum3> partial(static_cast<std::size_t>(nb > 0 ? nb : 1));
  Sum3* out = partial.data();
  [[maybe_unused]] const Scene* sp = &s;
  parallel_for(nb, [=](std::int64_t b) {
    alignas(64) double t[3][kReduceBlock];
    const std::int64_t p0 = b * kReduceBlock, e = std::min(p0 + kReduceBlock, n);
    const std::int64_t s1 = lanes > 0 ? p0 + (e - p0) / lanes * lanes : p0;
#if !defined(TAMP_OFFLOAD)
    if (s1 > p0) {
      double* const terms[3] = {t[0], t[1], t[2]};
      virial_terms_simd(sp->list, sp->ps, sp->domain, sp->state, p0, s1, terms, isa);
    }
#endif
    for (std::int64_t p = s1; p < e; ++p) {
      const std::array<double, 3> l = pair_branch(x, y, z, pi[p], pj[p], box);
      const bool touching = fn[p] > 0.0;
      t[0][p - p0] = touching ? -fx[p] * l[0] : 0.0;
      t[1][p - p0] = touching ? -fy[p] * l[1] : 0.0;
      t[2][p - p0] = touching ? -fz[p] * l[2] : 0.0;
    }
    double a = 0, bb = 0, c = 0;
    for (std::int64_t p = p0; p < e; ++p) a += t[0][p - p0], bb += t[1][p - p0], c += t[2][p - p0];
    out[b] = Sum3{a, bb, c};
  });
  return detail::add_in_order(partial, nb);
}
}  // namespace

Mat3 love_weber_stress(const Scene& s, bool include_walls) {
  Sum9 t = contact_virial(s);
  if (include_walls && s.has_walls) {
    Sum9 w = block_sum<Sum9>(static_cast<std::int64_t>(s.wall_fn.size()), [&](std::int64_t k) {
      Sum9 r;
      const int a = static_cast<int>(k % 6) / 2;
      // Branch from the centre to the wall plane (gap) times the wall's normal force.
      if (s.wall_fn[k] > 0.0) r.m[4 * a] = s.wall_fn[k] * s.wall_gap[k];
      return r;
    });
    t += w;
  }
  const double v = s.volume();
  Mat3 out{};
  for (int a = 0; a < 3; ++a)
    for (int b = 0; b < 3; ++b) out[a][b] = t.m[3 * a + b] / v;
  return out;
}

std::array<double, 3> love_weber_normal_stresses(const Scene& s) {
  const Sum3 t = contact_normal_virial(s);
  const double v = s.volume();
  return {t.a / v, t.b / v, t.c / v};
}

std::array<double, 6> wall_forces_total(const Scene& s) {
  std::array<double, 6> out{};
  if (!s.has_walls) return out;
  // One pass for all six walls (a parallel region costs microseconds at this size); each
  // component is summed in the same blocks and order as a per-wall sum would.
  const std::int64_t nc = static_cast<std::int64_t>(s.wall_cand.size());
  const WallSum6 t = block_sum<WallSum6>(nc, wall_force_terms(s));
  for (int w = 0; w < 6; ++w) out[w] = t.w[w];
  return out;
}

std::vector<std::int32_t> contacts_per_particle(const Scene& s) {
  std::vector<std::int32_t> z(static_cast<std::size_t>(s.ps.n), 0);
  for (std::int64_t p = 0; p < s.list.size(); ++p)
    if (s.state.fn[p] > 0.0) {
      ++z[s.list.pair_i[p]];
      ++z[s.list.pair_j[p]];
    }
  return z;
}

}  // namespace tamp
