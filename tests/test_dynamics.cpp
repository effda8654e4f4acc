// Many-body verification: energy conservation and its second-order convergence, momentum
// conservation, thread-count independence, reordering invariance, and the stability guard.
#include <gtest/gtest.h>
#include <omp.h>

#include <cmath>
#include <cstring>
#include <map>

#include "kernels/integrate.hpp"
#include "kernels/pair_forces_simd.hpp"
#include "test_util.hpp"

using namespace tamp;

namespace {

// A compressed random cluster in a periodic box: 125 spheres on a jittered lattice with
// overlaps of ~1 % of the radius and random velocities.
Scene cluster(ContactModel m, bool periodic_cluster_in_middle = false) {
  const int k = 5;
  const double r0 = 1e-3, a = 1.97 * r0;  // lattice spacing: overlapping neighbours
  const double L = periodic_cluster_in_middle ? 30 * r0 : k * a;
  Scene s = test::empty_scene(k * k * k, true, L);
  std::mt19937_64 g(7);
  auto u = [&] { return (g() >> 11) * (1.0 / 9007199254740992.0) - 0.5; };
  const double off = periodic_cluster_in_middle ? 0.5 * L - 0.5 * k * a : 0.0;
  int n = 0;
  for (int ix = 0; ix < k; ++ix)
    for (int iy = 0; iy < k; ++iy)
      for (int iz = 0; iz < k; ++iz, ++n) {
        s.ps.set_sphere(n, r0 * (1 + 0.05 * u()), s.density);
        s.ps.x[n] = off + (ix + 0.5) * a + 0.02 * r0 * u();
        s.ps.y[n] = off + (iy + 0.5) * a + 0.02 * r0 * u();
        s.ps.z[n] = off + (iz + 0.5) * a + 0.02 * r0 * u();
        s.ps.vx[n] = 0.05 * u();
        s.ps.vy[n] = 0.05 * u();
        s.ps.vz[n] = 0.05 * u();
        if (m != ContactModel::Frictionless) {
          s.ps.wx[n] = 50 * u();
          s.ps.wy[n] = 50 * u();
          s.ps.wz[n] = 50 * u();
        }
      }
  s.skin = 0.2 * r0;
  s.set_model(m);
  s.rebuild();
  s.compute_forces();
  return s;
}

// Energy at full steps: U(x^n) + K of v^n = (v^(n-1/2) + v^(n+1/2)) / 2.
double max_energy_error(double dt_factor, double t_end) {
  Scene s = cluster(ContactModel::Frictionless);
  s.dt = dt_factor * critical_time_step(s);
  const long steps = static_cast<long>(std::lround(t_end / s.dt));
  double e0 = 0.0, worst = 0.0;
  std::vector<double> vx0, vy0, vz0;
  for (long k = 0; k < steps; ++k) {
    if (s.needs_rebuild()) s.rebuild();
    const double u = elastic_energy(s);
    vx0.assign(s.ps.vx.begin(), s.ps.vx.end());
    vy0.assign(s.ps.vy.begin(), s.ps.vy.end());
    vz0.assign(s.ps.vz.begin(), s.ps.vz.end());
    s.step();
    double kin = 0.0;
    for (std::int64_t i = 0; i < s.ps.n; ++i) {
      const double vx = 0.5 * (vx0[i] + s.ps.vx[i]), vy = 0.5 * (vy0[i] + s.ps.vy[i]),
                   vz = 0.5 * (vz0[i] + s.ps.vz[i]);
      kin += 0.5 * (vx * vx + vy * vy + vz * vz) / s.ps.inv_mass[i];
    }
    const double e = u + kin;
    if (k == 0) e0 = e;
    worst = std::max(worst, std::fabs(e - e0) / e0);
  }
  return worst;
}

}  // namespace

// Scene::step's one-pass integration and measurement (integrate_range_measured) moves every
// particle to the bit as integrate_range does, and returns what max_squared_displacement_range
// finds afterwards, with and without rotation and damping, on any sub-range.
TEST(Dynamics, MeasuredIntegrationEqualsIntegrationThenMeasurement) {
  const Scene base = cluster(ContactModel::MindlinNoSlip);
  std::mt19937_64 g(11);
  std::vector<double> x0(base.ps.x.begin(), base.ps.x.end()), y0 = x0, z0 = x0;
  for (std::int64_t i = 0; i < base.ps.n; ++i) {
    x0[i] = base.ps.x[i] + 1e-6 * static_cast<double>(g() % 1000);
    y0[i] = base.ps.y[i] - 1e-6 * static_cast<double>(g() % 1000);
    z0[i] = base.ps.z[i];
  }
  const auto same = [](const AlignedVector<double>& a, const AlignedVector<double>& b) {
    return a.size() == b.size() &&
           std::memcmp(a.data(), b.data(), a.size() * sizeof(double)) == 0;
  };
  const std::int64_t n = base.ps.n;
  using Range = std::pair<std::int64_t, std::int64_t>;
  for (const auto& [i0, i1] : {Range{0, n}, Range{3, n - 5}, Range{7, 8}, Range{9, 9}}) {
    const auto check = [&](auto rotation, auto damped) {
      constexpr bool R = decltype(rotation)::value, D = decltype(damped)::value;
      ParticleStore a = base.ps, b = base.ps;
      integrate_range<R, D>(a, 3e-7, 0.7, i0, i1);
      const double want =
          max_squared_displacement_range(a, x0.data(), y0.data(), z0.data(), i0, i1);
      const double got =
          integrate_range_measured<R, D>(b, 3e-7, 0.7, x0.data(), y0.data(), z0.data(), i0, i1);
      EXPECT_EQ(got, want) << R << D << " " << i0 << " " << i1;
      if (i1 > i0) {
        EXPECT_GT(got, 0.0);
      }
      for (auto arr : {&ParticleStore::x, &ParticleStore::y, &ParticleStore::z,
                       &ParticleStore::vx, &ParticleStore::vy, &ParticleStore::vz,
                       &ParticleStore::wx, &ParticleStore::wy, &ParticleStore::wz})
        EXPECT_TRUE(same(a.*arr, b.*arr)) << R << D << " " << i0 << " " << i1;
      EXPECT_FALSE(same(a.x, base.ps.x) && i1 > i0);  // it moved something
    };
    check(std::true_type{}, std::true_type{});
    check(std::true_type{}, std::false_type{});
    check(std::false_type{}, std::true_type{});
    check(std::false_type{}, std::false_type{});
  }
}

TEST(Dynamics, UndampedEnergyConservedWithSecondOrderConvergence) {
  const double t_end = 400 * 0.2 * critical_time_step(cluster(ContactModel::Frictionless));
  const double e1 = max_energy_error(0.2, t_end);
  const double e2 = max_energy_error(0.1, t_end);
  const double e3 = max_energy_error(0.05, t_end);
  EXPECT_LT(e1, 1e-3);
  // Second order: halving dt divides the error by ~4.
  EXPECT_GT(e1 / e2, 3.0);
  EXPECT_LT(e1 / e2, 5.0);
  EXPECT_GT(e2 / e3, 3.0);
  EXPECT_LT(e2 / e3, 5.0);
}

TEST(Dynamics, LinearAndAngularMomentumConserved) {
  Scene s = cluster(ContactModel::MindlinNoSlip, true);
  s.dt = 0.2 * critical_time_step(s);
  auto momenta = [&] {
    std::array<double, 6> p{};
    for (std::int64_t i = 0; i < s.ps.n; ++i) {
      const double m = 1 / s.ps.inv_mass[i], I = 1 / s.ps.inv_inertia[i];
      p[0] += m * s.ps.vx[i];
      p[1] += m * s.ps.vy[i];
      p[2] += m * s.ps.vz[i];
      // L = sum x x m v + I w; x at n, v at n-1/2: use x at the half step for exactness.
      const double hx = s.ps.x[i] - 0.5 * s.dt * s.ps.vx[i], hy = s.ps.y[i] - 0.5 * s.dt * s.ps.vy[i],
                   hz = s.ps.z[i] - 0.5 * s.dt * s.ps.vz[i];
      p[3] += m * (hy * s.ps.vz[i] - hz * s.ps.vy[i]) + I * s.ps.wx[i];
      p[4] += m * (hz * s.ps.vx[i] - hx * s.ps.vz[i]) + I * s.ps.wy[i];
      p[5] += m * (hx * s.ps.vy[i] - hy * s.ps.vx[i]) + I * s.ps.wz[i];
    }
    return p;
  };
  const auto p0 = momenta();
  double pscale = 0.0, lscale = 0.0;
  for (std::int64_t i = 0; i < s.ps.n; ++i) {
    const double m = 1 / s.ps.inv_mass[i];
    pscale += m * std::hypot(s.ps.vx[i], s.ps.vy[i], s.ps.vz[i]);
    lscale += m * 0.03 * std::hypot(s.ps.vx[i], s.ps.vy[i], s.ps.vz[i]);
  }
  ASSERT_GT(count_contacts(s), 200);  // a loaded, spinning cluster: forces and torques act
  for (int k = 0; k < 300; ++k) s.step();
  const auto p1 = momenta();
  for (int a = 0; a < 3; ++a) EXPECT_NEAR(p1[a], p0[a], 1e-12 * pscale) << "axis " << a;
  // Angular momentum: exact for the pair torques; the half-step position is O(dt^2).
  for (int a = 3; a < 6; ++a) EXPECT_NEAR(p1[a], p0[a], 1e-6 * lscale) << "axis " << a - 3;
}

namespace {
Scene random_mixture(bool periodic, std::uint64_t seed, ContactModel m) {
  const double L = 0.02;
  Scene s = test::empty_scene(600, periodic, L);
  test::random_spheres(s, L, 0.25e-3, 9.0, seed, periodic ? 0.0 : 1e-3);
  if (!periodic) {
    s.has_walls = true;
    s.walls.position = {0, L, 0, L, 0, L};
  }
  s.skin = 0.1e-3;
  s.set_model(m);
  return s;
}
std::vector<std::pair<std::int32_t, std::int32_t>> sorted_pairs(const Scene& s) {
  std::vector<std::pair<std::int32_t, std::int32_t>> v;
  for (std::int64_t p = 0; p < s.list.size(); ++p) {
    auto i = s.list.pair_i[p], j = s.list.pair_j[p];
    v.emplace_back(std::min(i, j), std::max(i, j));
  }
  std::sort(v.begin(), v.end());
  return v;
}
}  // namespace

class PairListVsBrute : public ::testing::TestWithParam<std::tuple<bool, bool>> {};

TEST_P(PairListVsBrute, SamePairsAtBuildAndAfterMoves) {
  const auto [periodic, multilevel] = GetParam();
  for (std::uint64_t seed = 1; seed <= 3; ++seed) {
    Scene s = random_mixture(periodic, seed, ContactModel::Frictionless);
    s.grid.multilevel = multilevel;
    for (int round = 0; round < 3; ++round) {
      s.rebuild();
      auto got = sorted_pairs(s);
      auto want = brute_force_pairs(s.ps.n, s.ps.x.data(), s.ps.y.data(), s.ps.z.data(),
                                    s.ps.radius.data(), s.domain, s.skin);
      ASSERT_EQ(got, want) << "seed " << seed << " round " << round;
      ASSERT_GT(got.size(), 100u);
      // Each pair in the row of its member of higher index, rows in order, each row in
      // ascending second member.
      ASSERT_TRUE(s.list.backward);
      for (std::int64_t a = 0; a < s.ps.n; ++a)
        for (std::int64_t p = s.list.row_start[a]; p < s.list.row_start[a + 1]; ++p) {
          ASSERT_EQ(s.list.pair_i[p], a);
          ASSERT_LT(s.list.pair_j[p], a);
          if (p > s.list.row_start[a]) { ASSERT_LT(s.list.pair_j[p - 1], s.list.pair_j[p]); }
        }
      // Move everything randomly (periodic particles may leave the box: rebuild wraps).
      std::mt19937_64 g(seed * 10 + round);
      for (std::int64_t i = 0; i < s.ps.n; ++i) {
        s.ps.x[i] += 2e-3 * ((g() >> 11) * (1.0 / 9007199254740992.0) - 0.5);
        s.ps.y[i] += 2e-3 * ((g() >> 11) * (1.0 / 9007199254740992.0) - 0.5);
      }
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Boundaries, PairListVsBrute,
                         ::testing::Combine(::testing::Bool(), ::testing::Bool()));

// The list depends only on the pairs: one grid, or levels of any ratio and count (coarse
// spheres then reach over many cells of the fine grids), give the same rows in the same order,
// so the force sums do not change with the grid. A small periodic box makes the coarse reach
// wrap around the fine grids.
TEST(PairList, SameListForAnyGrid) {
  for (bool periodic : {false, true})
  for (double box : {0.02, 0.0096})
  for (std::uint64_t seed = 1; seed <= 2; ++seed) {
    if (!periodic && box < 0.02) continue;
    const std::int64_t n = box < 0.02 ? 80 : 600;
    Scene s = test::empty_scene(n, periodic, box);
    test::random_spheres(s, box, 0.25e-3, 9.0, seed, periodic ? 0.0 : 1e-3);
    const double skin = 0.1e-3;
    auto build = [&](bool multilevel, double ratio, int levels) {
      GridOptions o;
      o.multilevel = multilevel, o.level_ratio = ratio, o.max_levels = levels;
      PairList l;
      build_pair_list(n, s.ps.x.data(), s.ps.y.data(), s.ps.z.data(), s.ps.radius.data(),
                      s.domain, skin, o, l);
      return l;
    };
    const PairList want = build(false, 2.0, 1);
    ASSERT_GT(want.size(), n / 4);
    for (double ratio : {1.5, 2.0, 3.0})
      for (int levels : {2, 3, 6}) {
        const PairList got = build(true, ratio, levels);
        ASSERT_EQ(got.row_start, want.row_start) << ratio << " " << levels;
        ASSERT_EQ(got.size(), want.size());
        EXPECT_EQ(std::memcmp(got.pair_j.data(), want.pair_j.data(),
                              sizeof(std::int32_t) * got.pair_j.size()), 0)
            << "periodic " << periodic << " box " << box << " ratio " << ratio << " levels "
            << levels;
        EXPECT_EQ(std::memcmp(got.pair_i.data(), want.pair_i.data(),
                              sizeof(std::int32_t) * got.pair_i.size()), 0);
      }
  }
}

// The search's image without a division: min_image's value to the bit except within rounding
// of +-L/2, where both images are L/2 away.
TEST(PairList, MinImageForTestMatchesMinImage) {
  std::mt19937_64 g(5);
  const double L = 0.0571;
  std::size_t near_half = 0;
  for (int k = 0; k < 200000; ++k) {
    const double u = static_cast<double>(g() >> 11) * 0x1p-53;
    const double d = (k % 2 ? 3.0 : 1.0) * L * (2.0 * u - 1.0);  // |d| < L, then < 3 L
    const double want = min_image(d, L, true), got = min_image_for_test(d, L, true);
    if (std::fabs(std::fabs(d) - 0.5 * L) > 1e-12 * L) {
      ASSERT_EQ(std::memcmp(&want, &got, sizeof want), 0) << d;
    } else {
      ++near_half;
      EXPECT_NEAR(std::fabs(got), 0.5 * L, 1e-12 * L);
    }
    EXPECT_EQ(min_image_for_test(d, L, false), d);
  }
  // Exactly half a box: either image.
  EXPECT_EQ(std::fabs(min_image_for_test(0.5 * L, L, true)), 0.5 * L);
  EXPECT_EQ(std::fabs(min_image_for_test(-0.5 * L, L, true)), 0.5 * L);
  EXPECT_LT(near_half, 10u);
}

TEST(PairList, ReorderingDoesNotChangeResults) {
  auto run = [](int reorder_every) {
    Scene s = random_mixture(true, 5, ContactModel::MindlinNoSlip);
    s.reorder_every = reorder_every;
    s.dt = 1e-8;
    for (std::int64_t i = 0; i < s.ps.n; ++i) s.ps.vx[i] = 0.3 * ((i % 7) - 3);
    for (int k = 0; k < 300; ++k) {
      s.step();
      if (k % 50 == 0) s.rebuild();  // force rebuilds (and reorders) with history alive
    }
    std::map<int, std::array<double, 4>> by_id;
    for (std::int64_t i = 0; i < s.ps.n; ++i)
      by_id[s.ps.id[i]] = {s.ps.x[i], s.ps.fx[i], s.ps.ty[i], s.ps.wz[i]};
    return by_id;
  };
  auto a = run(0), b = run(1);
  double fscale = 0.0;
  for (auto& [id, v] : a) fscale = std::max(fscale, std::fabs(v[1]));
  ASSERT_GT(fscale, 0.0);
  for (auto& [id, v] : a) {
    EXPECT_NEAR(b[id][0], v[0], 1e-12);
    EXPECT_NEAR(b[id][1], v[1], 1e-9 * fscale);  // same sums in another order
  }
}

// A rebuild (here with a reorder of the store) keeps every touching pair's tangential spring,
// to the bit and with its sign for the new orientation, and starts every other pair at zero.
TEST(PairList, RebuildKeepsEachTouchingPairsSpring) {
  for (bool periodic : {false, true}) {
    Scene s = random_mixture(periodic, 4, ContactModel::MindlinNoSlip);
    s.dt = 1e-8;
    s.reorder_every = 1;
    for (std::int64_t i = 0; i < s.ps.n; ++i) s.ps.wz[i] = 20.0 * ((i % 5) - 2);
    for (int k = 0; k < 30; ++k) s.step();
    // Spring on the member of lower id, by (lower id, higher id).
    std::map<std::pair<int, int>, std::array<double, 3>> want;
    for (std::int64_t p = 0; p < s.list.size(); ++p) {
      if (s.state.fn[p] <= 0.0) continue;
      const int a = s.ps.id[s.list.pair_i[p]], b = s.ps.id[s.list.pair_j[p]];
      const double sg = a < b ? 1.0 : -1.0;
      want[{std::min(a, b), std::max(a, b)}] = {sg * s.state.sx[p], sg * s.state.sy[p],
                                                sg * s.state.sz[p]};
    }
    ASSERT_GT(want.size(), 200u);
    std::size_t nonzero = 0;
    for (auto& [k, v] : want) nonzero += v[0] != 0.0 || v[1] != 0.0 || v[2] != 0.0;
    ASSERT_GT(nonzero, want.size() / 2);
    s.rebuild();
    std::size_t found = 0;
    for (std::int64_t p = 0; p < s.list.size(); ++p) {
      const int a = s.ps.id[s.list.pair_i[p]], b = s.ps.id[s.list.pair_j[p]];
      const auto it = want.find({std::min(a, b), std::max(a, b)});
      const double sg = a < b ? 1.0 : -1.0;
      const std::array<double, 3> got{sg * s.state.sx[p], sg * s.state.sy[p], sg * s.state.sz[p]};
      if (it == want.end()) {
        EXPECT_EQ(got, (std::array<double, 3>{0.0, 0.0, 0.0})) << a << "-" << b;
        EXPECT_EQ(s.state.fn[p], 0.0);
      } else {
        ++found;
        EXPECT_EQ(got, it->second) << a << "-" << b;
        EXPECT_EQ(s.state.fn[p], 1.0);
      }
    }
    EXPECT_EQ(found, want.size()) << "periodic " << periodic;
  }
}

TEST(Determinism, OneAndTwoThreadsBitwiseIdentical) {
  auto run = [](int threads) {
    omp_set_num_threads(threads);
    Scene s = random_mixture(false, 9, ContactModel::MindlinNoSlip);
    s.reorder_every = 3;
    s.dt = 2e-8;
    s.local_damping = 0.7;
    for (int k = 0; k < 400; ++k) s.step();
    std::vector<double> out;
    for (auto* a : s.ps.double_arrays()) out.insert(out.end(), a->begin(), a->end());
    auto lw = love_weber_stress(s, true);
    for (auto& row : lw) out.insert(out.end(), row.begin(), row.end());
    out.push_back(unbalanced_ratio(s));
    out.push_back(kinetic_energy(s));
    omp_set_num_threads(1);
    return out;
  };
  auto a = run(1), b = run(2);
  ASSERT_EQ(a.size(), b.size());
  EXPECT_EQ(std::memcmp(a.data(), b.data(), a.size() * sizeof(double)), 0);
}

// The host's partitioned gathers (two passes, and one pass on the backward lists the build
// makes) must give the transposed gather's forces and torques to the bit, for any number of
// parts (threads): one part, two, and more parts than a small list has boundaries to spare.
// Pair forces from overlapping spheres of size ratio 9, spinning.
TEST(Gather, PartsMatchTransposedBitwise) {
  {  // a list with a pair in the row of its lower member is not backward
    PairList l;
    l.n_particles = 3;
    l.row_start = {0, 1, 1, 2};
    l.pair_i = {0, 2};
    l.pair_j = {1, 1};
    build_gather_parts(l, 1);
    EXPECT_FALSE(l.backward);
    l.row_start = {0, 0, 1, 2};
    l.pair_i = {1, 2};
    l.pair_j = {0, 1};
    build_gather_parts(l, 2);
    EXPECT_TRUE(l.backward);
  }
  // As built, more pairs touch than there are spheres: the row loop. With the radii shrunk
  // after the list is made, fewer: the parts walk the touching pairs only (detail::sparse_part).
  for (bool sparse : {false, true})
  for (bool periodic : {false, true}) {
    Scene s = random_mixture(periodic, 7, ContactModel::MindlinSliding);
    s.material.friction = 0.3;
    s.dt = 2e-8;
    std::mt19937_64 g(11);
    for (std::int64_t i = 0; i < s.ps.n; ++i)
      s.ps.wz[i] = 10.0 * (static_cast<double>(g() >> 11) * 0x1p-53 - 0.5);
    for (int k = 0; k < 20; ++k) s.step();  // springs loaded
    if (sparse)
      for (std::int64_t i = 0; i < s.ps.n; ++i) s.ps.radius[i] *= 0.85;
    pair_forces<MindlinSliding>(s.list, s.ps, s.domain, s.material, s.dt, s.state);
    ASSERT_GT(count_contacts(s), sparse ? 60 : 300);
    EXPECT_EQ(detail::sparse_part(s.state.fn.data(), 0, s.list.size(), s.ps.n), sparse)
        << count_contacts(s) << " contacts, " << s.list.size() << " pairs";
    gather_forces_transposed<true>(s.list, s.state, s.ps);
    std::vector<double> want;
    for (auto* a : {&s.ps.fx, &s.ps.fy, &s.ps.fz, &s.ps.tx, &s.ps.ty, &s.ps.tz})
      want.insert(want.end(), a->begin(), a->begin() + s.ps.n);
    for (int parts : {1, 2, 3, 7, 64})
    for (bool one_pass : {false, true}) {
      build_gather_parts(s.list, parts);
      ASSERT_TRUE(s.list.backward);
      for (auto* a : {&s.ps.fx, &s.ps.fy, &s.ps.fz, &s.ps.tx, &s.ps.ty, &s.ps.tz})
        std::fill(a->begin(), a->end(), 1.0);  // stale values must all be overwritten
      if (one_pass) gather_forces_parts<true, true>(s.list, s.state, s.ps);
      else gather_forces_parts<true>(s.list, s.state, s.ps);
      std::vector<double> got;
      for (auto* a : {&s.ps.fx, &s.ps.fy, &s.ps.fz, &s.ps.tx, &s.ps.ty, &s.ps.tz})
        got.insert(got.end(), a->begin(), a->begin() + s.ps.n);
      ASSERT_EQ(got.size(), want.size());
      EXPECT_EQ(std::memcmp(got.data(), want.data(), got.size() * sizeof(double)), 0)
          << parts << " parts, periodic " << periodic << ", one pass " << one_pass
          << ", sparse " << sparse;
      // Every pair gathered, none skipped: the same bits.
      detail::gather_parts<true, false, false>(s.list, s.state, s.ps);
      std::vector<double> all;
      for (auto* a : {&s.ps.fx, &s.ps.fy, &s.ps.fz, &s.ps.tx, &s.ps.ty, &s.ps.tz})
        all.insert(all.end(), a->begin(), a->begin() + s.ps.n);
      EXPECT_EQ(std::memcmp(all.data(), want.data(), all.size() * sizeof(double)), 0);
      EXPECT_EQ(s.list.part_start.size(), static_cast<std::size_t>(parts + 1));
      if (parts > 1) {
        EXPECT_GT(s.list.foreign.size(), 0u) << parts << " parts";
      }
    }
  }
}

// The fused kernel + gather (pair_forces_gathered) against the SIMD kernel followed by the
// transposed gather: the same particle forces and torques and the same pair state to the bit,
// for any number of gather parts (foreign pairs across part boundaries, parts shorter than a
// chunk or than the SIMD width, empty parts), every ISA, dense and sparse contact (parts
// that had fewer touching pairs than particles at the last step sum only the touching ones).
TEST(FusedGather, MatchesKernelThenGatherBitwise) {
  for (const char* isa : {"sse2", "avx2", "avx512f"})
  for (ContactModel model : {ContactModel::Frictionless, ContactModel::MindlinSliding,
                             ContactModel::MindlinNoSlip})
  for (bool sparse : {false, true})
  for (bool periodic : {false, true}) {
    if (!simd_arch_available(isa)) continue;
    Scene s = random_mixture(periodic, 7, model);
    s.material.friction = 0.3;
    s.dt = 2e-8;
    s.simd_isa = isa;
    std::mt19937_64 g(11);
    for (std::int64_t i = 0; i < s.ps.n; ++i)
      s.ps.wz[i] = 10.0 * (static_cast<double>(g() >> 11) * 0x1p-53 - 0.5);
    for (int k = 0; k < 20; ++k) s.step();  // springs loaded
    // The walk is picked from every 64th pair's fn (sparse_part): radii grown for the dense
    // case, so that ~16 samples of ~1000 pairs cannot fall under the threshold by chance.
    for (std::int64_t i = 0; i < s.ps.n; ++i) s.ps.radius[i] *= sparse ? 0.85 : 1.1;
    s.step();  // the last step's fn, which picks the walk, with the radii changed
    const PairState before = s.state;
    EXPECT_EQ(detail::sparse_part(before.fn.data(), 0, s.list.size(), s.ps.n), sparse);
    auto outputs = [](const Scene& t) {
      std::vector<double> out;
      for (auto* a : {&t.ps.fx, &t.ps.fy, &t.ps.fz, &t.ps.tx, &t.ps.ty, &t.ps.tz})
        out.insert(out.end(), a->begin(), a->begin() + t.ps.n);
      for (auto* a : {&t.state.fx, &t.state.fy, &t.state.fz, &t.state.fn, &t.state.sx,
                      &t.state.sy, &t.state.sz})
        if (!a->empty()) out.insert(out.end(), a->begin(), a->begin() + t.list.size());
      return out;
    };
    auto run = [&](auto model_tag, bool fused, int parts, const PartCost* cost = nullptr) {
      using M = decltype(model_tag);
      s.state = before;
      build_gather_parts(s.list, parts, cost);
      for (auto* a : {&s.ps.fx, &s.ps.fy, &s.ps.fz, &s.ps.tx, &s.ps.ty, &s.ps.tz})
        std::fill(a->begin(), a->end(), 1.0);  // stale values must all be overwritten
      if (fused) {
        EXPECT_TRUE(pair_forces_gathered<M>(s.list, s.ps, s.domain, s.material, s.dt, s.state,
                                            isa));
      } else {
        pair_forces_fast<M>(s.list, s.ps, s.domain, s.material, s.dt, s.state, isa);
        gather_forces_transposed<M::tangential>(s.list, s.state, s.ps);
      }
      return outputs(s);
    };
    auto check = [&](auto tag) {
      const auto want = run(tag, false, 1);
      for (int parts : {1, 2, 3, 7, 64, 400}) {
        const auto got = run(tag, true, parts);
        ASSERT_EQ(got.size(), want.size());
        EXPECT_EQ(std::memcmp(got.data(), want.data(), got.size() * sizeof(double)), 0)
            << isa << ", model " << static_cast<int>(model) << ", " << parts << " parts, sparse "
            << sparse << ", periodic " << periodic;
        if (parts == 2) {
          EXPECT_GT(s.list.foreign.size(), 0u);
        }
      }
      // Parts of unequal pair counts (PartBalance's): the same bits.
      const std::int64_t n = s.ps.n;
      for (const PartCost& c : {PartCost{{0, n / 3, n}, {1.0, 6.0}},
                                PartCost{{0, n / 2, n}, {7.0, 1.0}},
                                PartCost{{0, n / 5, n / 2, n}, {1.0, 9.0, 2.0}}}) {
        const int parts = static_cast<int>(c.rate.size());
        const auto got = run(tag, true, parts, &c);
        ASSERT_EQ(got.size(), want.size());
        EXPECT_EQ(std::memcmp(got.data(), want.data(), got.size() * sizeof(double)), 0)
            << isa << ", model " << static_cast<int>(model) << ", weighted " << parts
            << " parts, sparse " << sparse << ", periodic " << periodic;
      }
    };
    ASSERT_GT(count_contacts(s), sparse ? 40 : 300);
    switch (model) {
      case ContactModel::Frictionless: check(Frictionless{}); break;
      case ContactModel::MindlinSliding: check(MindlinSliding{}); break;
      case ContactModel::MindlinNoSlip: check(MindlinNoSlip{}); break;
    }
  }
}

// Pair costs move the partition's boundaries to equal cost: with rates r0 and r1 on the
// halves of a uniform partition, each part's rows cost half the total within one row.
// Costs that do not cover the list's particles are ignored (pair counts).
TEST(GatherParts, WeightedBoundariesSplitTheCost) {
  Scene s = random_mixture(true, 7, ContactModel::MindlinNoSlip);
  s.rebuild();
  PairList& l = s.list;
  const std::int64_t n = s.ps.n;
  build_gather_parts(l, 2);
  const std::vector<std::int64_t> even = l.part_start;
  const std::int64_t mid = even[1];
  auto cost_before = [&](const PartCost& c, std::int64_t a) {  // of rows [0, a)
    double sum = 0.0;
    for (std::int64_t b = 0; b < a; ++b)
      sum += (l.row_start[b + 1] - l.row_start[b]) * (b < c.start[1] ? c.rate[0] : c.rate[1]);
    return sum;
  };
  for (double r1 : {0.25, 1.0, 3.0}) {
    const PartCost c{{0, mid, n}, {1.0, r1}};
    build_gather_parts(l, 2, &c);
    const std::int64_t b = l.part_start[1];
    const double half = 0.5 * cost_before(c, n);
    EXPECT_GE(cost_before(c, b), half) << r1;
    EXPECT_LT(cost_before(c, b - 1), half) << r1;
    if (r1 > 1.0) { EXPECT_GT(b, mid); }  // the costlier upper half gets fewer rows
    if (r1 < 1.0) { EXPECT_LT(b, mid); }
    ASSERT_EQ(l.part_start.size(), 3u);
    EXPECT_EQ(l.part_start[0], 0);
    EXPECT_EQ(l.part_start[2], n);
    // The foreign pairs are those of the new boundary: every pair whose row is in part 1
    // and second member in part 0.
    std::int64_t foreign = 0;
    for (std::int64_t a = b; a < n; ++a)
      for (std::int64_t p = l.row_start[a]; p < l.row_start[a + 1]; ++p) foreign += l.pair_j[p] < b;
    EXPECT_EQ(static_cast<std::int64_t>(l.foreign.size()), foreign) << r1;
  }
  const PartCost wrong{{0, mid, n - 1}, {1.0, 3.0}};
  build_gather_parts(l, 2, &wrong);
  EXPECT_EQ(l.part_start, even);
}

// Each part's later foreign pairs are split into one slice per part by second member: the
// slices tile the part's particles, hold every foreign pair once, each particle's in pair
// order (the order of its sums), and split the count evenly up to one particle's pairs.
TEST(GatherParts, ForeignSlicesTileThePartInPairOrder) {
  Scene s = random_mixture(true, 7, ContactModel::MindlinNoSlip);
  s.rebuild();
  PairList& l = s.list;
  for (int T : {1, 2, 3, 5, 16}) {
    build_gather_parts(l, T);
    const std::int64_t W = T + 1;
    ASSERT_EQ(l.foreign_cut.size(), static_cast<std::size_t>(T * W)) << T;
    ASSERT_EQ(l.foreign_split.size(), static_cast<std::size_t>(T * W)) << T;
    std::int64_t split_parts = 0;
    for (std::int64_t t = 0; t < T; ++t) {
      const std::int64_t* cut = l.foreign_cut.data() + t * W;
      const std::int64_t* split = l.foreign_split.data() + t * W;
      const std::int64_t k0 = l.foreign_start[2 * t + 1], k1 = l.foreign_start[2 * t + 2];
      EXPECT_EQ(split[0], l.part_start[t]);
      EXPECT_EQ(split[T], l.part_start[t + 1]);
      EXPECT_EQ(cut[0], k0);
      EXPECT_EQ(cut[T], k1);
      // The part's foreign pairs, from the pairs themselves: rows in later parts, second
      // member in this part.
      std::vector<std::int32_t> want;
      for (std::int64_t a = l.part_start[t + 1]; a < l.n_particles; ++a)
        for (std::int64_t p = l.row_start[a]; p < l.row_start[a + 1]; ++p)
          if (l.pair_j[p] >= l.part_start[t] && l.pair_j[p] < l.part_start[t + 1])
            want.push_back(static_cast<std::int32_t>(p));
      std::vector<std::int32_t> got(l.foreign.begin() + k0, l.foreign.begin() + k1);
      std::int64_t largest = 0;  // one particle's foreign pairs, at most
      std::vector<std::int64_t> per(static_cast<std::size_t>(l.n_particles), 0);
      for (std::int32_t p : want) largest = std::max(largest, ++per[l.pair_j[p]]);
      for (std::int64_t u = 0; u < T; ++u) {
        EXPECT_LE(split[u], split[u + 1]);
        EXPECT_LE(cut[u], cut[u + 1]);
        for (std::int64_t k = cut[u]; k < cut[u + 1]; ++k) {
          const std::int32_t j = l.pair_j[l.foreign[k]];
          EXPECT_TRUE(j >= split[u] && j < split[u + 1]) << T << " " << t << " " << u;
          if (k > cut[u]) { EXPECT_LT(l.foreign[k - 1], l.foreign[k]); }  // pair order
        }
        const double even = static_cast<double>(k1 - k0) / T;
        EXPECT_LE(std::fabs(static_cast<double>(cut[u + 1] - cut[u]) - even),
                  static_cast<double>(largest) + 1.0) << T << " " << t << " " << u;
      }
      if (k1 - k0 > 0 && split[1] < split[T]) ++split_parts;
      std::sort(got.begin(), got.end());
      EXPECT_EQ(got, want) << T << " " << t;
    }
    if (T > 1) { EXPECT_GT(split_parts, 0) << T; }  // some part's pairs are really shared
  }
}

// PartBalance moves the boundaries only when the same part was the slowest, by over the
// tolerance, in two windows in a row, and then towards equal cost at the measured rates; a
// new list keeps the measured rates, a reset forgets them.
TEST(GatherParts, BalanceMovesOnlyOnRepeatedImbalance) {
  Scene s = random_mixture(true, 7, ContactModel::MindlinNoSlip);
  s.rebuild();
  build_gather_parts(s.list, 2);
  const std::vector<std::int64_t> even = s.list.part_start;
  PartBalance b;
  auto window = [&](double t0, double t1) {
    for (int k = 0; k < PartBalance::kWindow; ++k) {
      double* sec = b.seconds(s.list);
      ASSERT_NE(sec, nullptr);
      sec[0] += t0 / PartBalance::kWindow;
      sec[kPartSecondsStride] += t1 / PartBalance::kWindow;
      b.after_step(s.list);
    }
  };
  window(1.0, 1.02);  // within the tolerance
  window(1.0, 1.02);
  window(2.0, 1.0);   // part 0 slower, then part 1: a spike each, no move
  window(1.0, 2.0);
  EXPECT_EQ(b.moves(), 0);
  EXPECT_EQ(s.list.part_start, even);
  window(2.0, 1.0);
  window(2.0, 1.0);  // part 0 twice: part 0 shrinks
  EXPECT_EQ(b.moves(), 1);
  const std::int64_t moved = s.list.part_start[1];
  EXPECT_LT(moved, even[1]);
  // A new list (same particles) is partitioned at those rates.
  ASSERT_NE(b.cost(s.ps.n), nullptr);
  EXPECT_EQ(b.cost(s.ps.n + 1), nullptr);
  build_gather_parts(s.list, 2, b.cost(s.ps.n));
  EXPECT_EQ(s.list.part_start[1], moved);
  b.reset();
  EXPECT_EQ(b.cost(s.ps.n), nullptr);
  PairList one = s.list;
  build_gather_parts(one, 1);
  EXPECT_EQ(b.seconds(one), nullptr);  // one part: nothing to balance
}

// Walls added by each part of the fused region, for its own particles (pair_forces_gathered's
// part_done, as Scene::compute_forces does), must give the bits of pair forces, gather and then
// wall_forces over all candidates: particle forces, wall forces and gaps, for any part count.
TEST(FusedGather, WallsPerPartMatchWallForcesBitwise) {
  for (bool frictionless : {true, false}) {
    Scene s = random_mixture(false, 9, frictionless ? ContactModel::Frictionless
                                                    : ContactModel::MindlinNoSlip);
    const double L = 0.02, in = 1.1e-3;  // walls pushed into the outer spheres
    s.walls.position = {in, L - in, in, L - in, in, L - in};
    s.dt = 2e-8;
    s.rebuild();
    ASSERT_GT(s.wall_cand.size(), 50u);
    const PairState before = s.state;
    auto run = [&](auto model_tag, int parts) {
      using M = decltype(model_tag);
      s.state = before;
      build_gather_parts(s.list, parts);
      for (auto* a : {&s.ps.fx, &s.ps.fy, &s.ps.fz}) std::fill(a->begin(), a->end(), 1.0);
      std::fill(s.wall_fn.begin(), s.wall_fn.end(), 7.0);
      if (parts == 0) {
        pair_forces_fast<M>(s.list, s.ps, s.domain, s.material, s.dt, s.state);
        gather_forces_transposed<M::tangential>(s.list, s.state, s.ps);
        wall_forces<false>(s.wall_cand, s.wall_mask, s.walls, s.material, s.ps,
                           s.wall_fn.data(), s.wall_gap.data());
      } else {
        EXPECT_TRUE(pair_forces_gathered<M>(
            s.list, s.ps, s.domain, s.material, s.dt, s.state, nullptr,
            [&](std::int64_t b0, std::int64_t b1) {
              wall_forces_range<false>(s.wall_cand, s.wall_mask, s.walls, s.material, s.ps,
                                       s.wall_fn.data(), s.wall_gap.data(), b0, b1);
            }));
      }
      std::vector<double> out;
      for (auto* a : {&s.ps.fx, &s.ps.fy, &s.ps.fz}) out.insert(out.end(), a->begin(), a->end());
      out.insert(out.end(), s.wall_fn.begin(), s.wall_fn.end());
      out.insert(out.end(), s.wall_gap.begin(), s.wall_gap.end());
      return out;
    };
    auto check = [&](auto tag) {
      const auto want = run(tag, 0);
      int touching = 0;
      for (std::size_t k = 0; k < s.wall_fn.size(); ++k) touching += s.wall_fn[k] > 0.0;
      EXPECT_GT(touching, 10);
      for (int parts : {1, 2, 3, 7, 64}) {
        const auto got = run(tag, parts);
        ASSERT_EQ(got.size(), want.size());
        EXPECT_EQ(std::memcmp(got.data(), want.data(), got.size() * sizeof(double)), 0)
            << parts << " parts, frictionless " << frictionless;
      }
    };
    if (frictionless) check(Frictionless{});
    else check(MindlinNoSlip{});
  }
}

// block_sums gives each sum the bits of its own block_sum, and parallel_for_simd_max the
// exact max, on 1, 2 and 3 threads; the sums are of terms of mixed magnitude, so any other
// order of addition would show in the last bits.
TEST(ParallelHelpers, BlockSumsAndMaxMatchSeparatePasses) {
  std::mt19937_64 g(3);
  const std::int64_t n = 10000, m = 5003;
  std::vector<double> a(n), b(m);
  for (auto& v : a) v = std::ldexp(static_cast<double>(g() >> 11), -static_cast<int>(g() % 60));
  for (auto& v : b) v = static_cast<double>(g() >> 11) * 0x1p-40 - 4096.0;
  const int saved = omp_get_max_threads();
  for (int threads : {1, 2, 3}) {
    omp_set_num_threads(threads);
    const double sa = block_sum<double>(n, [&](std::int64_t i) { return a[i]; });
    const double sb = block_sum<double>(m, [&](std::int64_t i) { return b[i]; });
    const auto [ta, tb] = block_sums<double, double>(
        n, [&](std::int64_t i) { return a[i]; }, m, [&](std::int64_t i) { return b[i]; });
    EXPECT_EQ(std::memcmp(&sa, &ta, sizeof sa), 0) << threads;
    EXPECT_EQ(std::memcmp(&sb, &tb, sizeof sb), 0) << threads;
    std::vector<double> twice(n, 0.0);
    double* tw = twice.data();
    const double* pa = a.data();
    const double mx = parallel_for_simd_max(n, [=](std::int64_t i) {
      tw[i] = 2.0 * pa[i];  // the element-wise work still happens for every index
      return pa[i];
    });
    EXPECT_EQ(mx, *std::max_element(a.begin(), a.end())) << threads;
    for (std::int64_t i = 0; i < n; ++i) ASSERT_EQ(twice[i], 2.0 * a[i]);
  }
  omp_set_num_threads(saved);
  EXPECT_EQ(parallel_for_simd_max(0, [](std::int64_t) { return 1.0; }), 0.0);
}

// The SIMD pair kernel (the widest ISA this CPU has) must reproduce the scalar kernel bit for
// bit: same operations in the same order, no FMA contraction. Random overlapping spheres of size
// ratio 9, spinning, with Coulomb sliding active, periodic and between walls.
class SimdVsScalar
    : public ::testing::TestWithParam<std::tuple<ContactModel, bool, const char*>> {};
TEST_P(SimdVsScalar, BitwiseIdenticalStateAfterSteps) {
  const auto [model, periodic, isa] = GetParam();
  if (!simd_arch_available(isa)) GTEST_SKIP() << isa << " not available on this CPU";
  auto run = [&, model = model, periodic = periodic, isa = isa](bool simd) {
    Scene s = random_mixture(periodic, 5, model);
    s.material.friction = 0.3;
    s.simd = simd;
    s.simd_isa = isa;
    s.dt = 2e-8;
    std::mt19937_64 g(3);
    for (std::int64_t i = 0; i < s.ps.n; ++i) {
      s.ps.vx[i] = 1e-3 * (static_cast<double>(g() >> 11) * 0x1p-53 - 0.5);
      s.ps.wz[i] = 10.0 * (static_cast<double>(g() >> 11) * 0x1p-53 - 0.5);
    }
    for (int k = 0; k < 300; ++k) s.step();
    std::vector<double> out;
    for (auto* a : s.ps.double_arrays()) out.insert(out.end(), a->begin(), a->end());
    for (auto* a : {&s.state.fn, &s.state.sx, &s.state.sy, &s.state.sz})
      out.insert(out.end(), a->begin(), a->end());
    return std::make_pair(out, count_contacts(s));
  };
  const auto [a, ca] = run(false);
  const auto [b, cb] = run(true);
  ASSERT_GT(ca, 300);  // overlapping: the contact branch of the kernel is exercised
  EXPECT_EQ(ca, cb);
  ASSERT_EQ(a.size(), b.size());
  EXPECT_EQ(std::memcmp(a.data(), b.data(), a.size() * sizeof(double)), 0)
      << "SIMD path: " << simd_arch_name(isa);
}
INSTANTIATE_TEST_SUITE_P(Models, SimdVsScalar,
                         ::testing::Combine(::testing::ValuesIn(kContactModels),
                                            ::testing::Bool(),
                                            ::testing::Values("sse2", "avx2", "avx512f")));

TEST(StabilityGuard, TimeStepAboveCriticalStopsTheRun) {
  Scene s = cluster(ContactModel::Frictionless);
  s.dt = 2.5 * critical_time_step(s);  // beyond the central-difference limit
  bool caught = false;
  std::string msg;
  try {
    for (int k = 0; k < 5000; ++k) {
      s.step();
      stability_guard(s);
    }
  } catch (const InstabilityError& e) {
    caught = true;
    msg = e.what();
  }
  ASSERT_TRUE(caught) << "an unstable time step ran without being detected";
  EXPECT_NE(msg.find("time step"), std::string::npos) << msg;
  // The same scene at a safe step runs without tripping the guard.
  Scene t = cluster(ContactModel::Frictionless);
  t.dt = 0.3 * critical_time_step(t);
  EXPECT_NO_THROW(for (int k = 0; k < 2000; ++k) { t.step(); stability_guard(t); });
}
