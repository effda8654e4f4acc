// kernels/pair_list: the Verlet list against brute force, on any grid, under reordering and
// rebuilds.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <map>

#include "kernels/pair_list.hpp"
#include "test_util.hpp"

using namespace tamp;

namespace {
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
    Scene s = test::random_mixture(periodic, seed, ContactModel::Frictionless);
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
    const test::Spheres sp =
        test::random_spheres(n, box, 0.25e-3, 9.0, seed, periodic ? 0.0 : 1e-3);
    Domain domain;
    domain.periodic = {periodic, periodic, periodic};
    domain.length = {box, box, box};
    const double skin = 0.1e-3;
    auto build = [&](bool multilevel, double ratio, int levels) {
      GridOptions o;
      o.multilevel = multilevel, o.level_ratio = ratio, o.max_levels = levels;
      PairList l;
      build_pair_list(n, sp.x.data(), sp.y.data(), sp.z.data(), sp.r.data(), domain, skin, o, l);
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
    Scene s = test::random_mixture(true, 5, ContactModel::MindlinNoSlip);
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
    Scene s = test::random_mixture(periodic, 4, ContactModel::MindlinNoSlip);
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
