// runtime/scene/part_balance: the gather parts' boundaries, foreign slices and balancing.
#include <gtest/gtest.h>

#include <cmath>

#include "kernels/pair_forces_simd.hpp"
#include "runtime/scene/part_balance.hpp"
#include "test_util.hpp"

using namespace tamp;

// Pair costs move the partition's boundaries to equal cost: with rates r0 and r1 on the
// halves of a uniform partition, each part's rows cost half the total within one row.
// Costs that do not cover the list's particles are ignored (pair counts).
TEST(GatherParts, WeightedBoundariesSplitTheCost) {
  Scene s = test::random_mixture(true, 7, ContactModel::MindlinNoSlip);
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
  Scene s = test::random_mixture(true, 7, ContactModel::MindlinNoSlip);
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
  Scene s = test::random_mixture(true, 7, ContactModel::MindlinNoSlip);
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
