// Small scene builders shared by the tests.
#pragma once
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <random>
#include <vector>

#include "runtime/scene/mixture.hpp"
#include "runtime/scene/scene.hpp"
#include "runtime/scene/scene_builder.hpp"
#include "runtime/stages/fire.hpp"
#include "runtime/stages/relax.hpp"

namespace tamp::test {

// n spheres to place by hand (radius 0 until set_sphere) in open space, or in a periodic cell
// of edge box: the paper's material (Table 1: G = 29 GPa, nu = 0.15, rho = 2650 kg/m^3), no
// skin, and the store never reordered. Scenes of given spheres come from build_scene.
inline Scene empty_scene(std::int64_t n, bool periodic, double box) {
  Scene s;
  s.ps.resize(n);
  s.domain.periodic = {periodic, periodic, periodic};
  s.domain.length = {box, box, box};
  s.skin = 0.0;
  s.reorder_every = 0;  // keep indices stable unless a test asks for reordering
  return s;
}

// Spheres placed by a test, for build_scene (arrays() views the vectors).
struct Spheres {
  std::vector<double> x, y, z, r;  // m
  explicit Spheres(std::size_t n) : x(n), y(n), z(n), r(n) {}
  SphereArrays arrays() const { return {x, y, z, r}; }
};

// The scene build_scene makes of these spheres in a box of the given edge, with a fixed skin,
// no near list, and the store never reordered (the tests address spheres by index).
inline Scene fixed_skin_scene(const SphereArrays& spheres, double edge, Boundary boundary,
                              double skin, ContactModel model = ContactModel::Frictionless) {
  SceneSpec spec;
  spec.box = {edge, edge, edge};
  spec.boundary = boundary;
  spec.skin = skin;
  spec.near_factor = 0.0;
  spec.model = model;
  Scene s = build_scene(spheres, spec);
  s.reorder_every = 0;
  return s;
}

// n random polydisperse spheres (radii log-uniform over a size ratio) in a cube of edge L.
// std::mt19937_64 is specified by the standard, so the stream is portable; we only use raw
// draws scaled by hand (no std:: distributions).
inline Spheres random_spheres(std::int64_t n, double L, double rmin, double size_ratio,
                              std::uint64_t seed, double margin = 0.0) {
  Spheres s(static_cast<std::size_t>(n));
  std::mt19937_64 g(seed);
  auto u = [&] { return (g() >> 11) * (1.0 / 9007199254740992.0); };
  for (std::int64_t i = 0; i < n; ++i) {
    s.r[i] = rmin * std::pow(size_ratio, u());
    s.x[i] = margin + (L - 2 * margin) * u();
    s.y[i] = margin + (L - 2 * margin) * u();
    s.z[i] = margin + (L - 2 * margin) * u();
  }
  return s;
}

// A compressed random cluster in a periodic box: 125 spheres on a jittered lattice with
// overlaps of ~1 % of the radius and random velocities.
inline Scene cluster(ContactModel m, bool periodic_cluster_in_middle = false) {
  const int k = 5;
  const double r0 = 1e-3, a = 1.97 * r0;  // lattice spacing: overlapping neighbours
  const double L = periodic_cluster_in_middle ? 30 * r0 : k * a;
  Spheres sp(k * k * k);
  std::vector<std::array<double, 6>> v(sp.r.size());  // vx, vy, vz, wx, wy, wz
  std::mt19937_64 g(7);
  auto u = [&] { return (g() >> 11) * (1.0 / 9007199254740992.0) - 0.5; };
  const double off = periodic_cluster_in_middle ? 0.5 * L - 0.5 * k * a : 0.0;
  int n = 0;
  for (int ix = 0; ix < k; ++ix)
    for (int iy = 0; iy < k; ++iy)
      for (int iz = 0; iz < k; ++iz, ++n) {
        sp.r[n] = r0 * (1 + 0.05 * u());
        sp.x[n] = off + (ix + 0.5) * a + 0.02 * r0 * u();
        sp.y[n] = off + (iy + 0.5) * a + 0.02 * r0 * u();
        sp.z[n] = off + (iz + 0.5) * a + 0.02 * r0 * u();
        v[n][0] = 0.05 * u();
        v[n][1] = 0.05 * u();
        v[n][2] = 0.05 * u();
        if (m != ContactModel::Frictionless) {
          v[n][3] = 50 * u();
          v[n][4] = 50 * u();
          v[n][5] = 50 * u();
        }
      }
  Scene s = fixed_skin_scene(sp.arrays(), L, Boundary::PeriodicCell, 0.2 * r0, m);
  for (std::int64_t i = 0; i < s.ps.n; ++i) {
    s.ps.vx[i] = v[i][0], s.ps.vy[i] = v[i][1], s.ps.vz[i] = v[i][2];
    s.ps.wx[i] = v[i][3], s.ps.wy[i] = v[i][4], s.ps.wz[i] = v[i][5];
  }
  s.rebuild();
  s.compute_forces();
  return s;
}

// 600 random overlapping spheres of size ratio 9 (random_spheres) in a periodic box or between
// walls.
inline Scene random_mixture(bool periodic, std::uint64_t seed, ContactModel m) {
  const double L = 0.02;
  const Spheres sp = random_spheres(600, L, 0.25e-3, 9.0, seed, periodic ? 0.0 : 1e-3);
  return fixed_skin_scene(sp.arrays(), L, periodic ? Boundary::PeriodicCell : Boundary::Walls,
                          0.1e-3, m);
}

// A generated mixture between six walls at its box (or in a periodic cell of that box), the
// scene `tamp run` builds (runtime/scene/scene_builder.hpp: paper material, frictionless, the
// automatic adaptive skin and near list), ready for relax_overlaps and compression.
// fixed_skin: a skin of 0.2 r_min throughout and no near list instead, for the tests of the
// lists themselves, which set their skins by hand and compare with and without a near list.
inline Scene mixture_scene(const MixtureSpec& spec, bool periodic, bool fixed_skin = false) {
  const Mixture m = generate_mixture(spec);
  SceneSpec sc;
  sc.box = {m.box_edge, m.box_edge, m.box_edge};
  sc.boundary = periodic ? Boundary::PeriodicCell : Boundary::Walls;
  if (fixed_skin) {
    sc.skin = 0.2 * *std::min_element(m.radius.begin(), m.radius.end());
    sc.near_factor = 0.0;
  }
  return build_scene({m.x, m.y, m.z, m.radius, m.fraction}, sc);
}
inline Scene walled_mixture(const MixtureSpec& spec) { return mixture_scene(spec, false); }
// The tests' standard mixture: configs/ci/tiny.toml's PSR 2, FC 30 %, seed 3 (400 spheres;
// the checkpoint tests' dense cloud is 100 at an initial solid fraction of 0.55).
inline MixtureSpec tiny_mixture(long particles = 400, double initial_solid_fraction = 0.35) {
  MixtureSpec m;
  m.psr = 2.0;
  m.fines_content = 0.30;
  m.particles = particles;
  m.seed = 3;
  m.initial_solid_fraction = initial_solid_fraction;
  return m;
}
inline Scene periodic_mixture(const MixtureSpec& spec) { return mixture_scene(spec, true); }

// The tests' preparation: 1000 relaxation steps (tiny.toml's), then FIRE to the default
// criteria or the unbalanced ratio given.
inline PrepareConfig fire_settings(double unbalanced_ratio = PrepareConfig{}.unbalanced_ratio) {
  PrepareConfig p;
  p.relax_steps = 1000;
  p.unbalanced_ratio = unbalanced_ratio;
  return p;
}
inline Scene fire_prepared(Scene s, const PrepareConfig& p = fire_settings()) {
  History h;
  Progress pr(false);
  relax_overlaps(s, p, h, pr);
  compress_fire(s, p, h, pr);
  return s;
}
// configs/ci/tiny.toml's sample prepared as `tamp run` prepares it (FIRE to an unbalanced ratio
// of 1e-4): its /prepared state, to the bit (SceneBuilder tests).
inline Scene prepared_tiny() {
  return fire_prepared(walled_mixture(tiny_mixture()), fire_settings(1e-4));
}

// The scene turned by a rotation that takes its x axis to z (x -> z, y -> x, z -> y), with its
// walls or cell: a probe along z of the turned scene is a probe along x of the original.
inline Scene turned(const Scene& s) {
  Scene t = s;
  t.ps.x = s.ps.y, t.ps.y = s.ps.z, t.ps.z = s.ps.x;
  t.ps.vx = s.ps.vy, t.ps.vy = s.ps.vz, t.ps.vz = s.ps.vx;
  t.ps.wx = s.ps.wy, t.ps.wy = s.ps.wz, t.ps.wz = s.ps.wx;
  const Domain& d = s.domain;
  t.domain.periodic = {d.periodic[1], d.periodic[2], d.periodic[0]};
  t.domain.lo = {d.lo[1], d.lo[2], d.lo[0]};
  t.domain.length = {d.length[1], d.length[2], d.length[0]};
  const auto& w = s.walls.position;
  t.walls.position = {w[2], w[3], w[4], w[5], w[0], w[1]};
  const auto& v = s.walls.velocity;
  t.walls.velocity = {v[2], v[3], v[4], v[5], v[0], v[1]};
  t.rebuild();
  t.compute_forces();
  return t;
}

}  // namespace tamp::test
