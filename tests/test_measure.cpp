// Contact counts and CN_m (the paper's Eq. (2)) on hand-built configurations.
#include <gtest/gtest.h>

#include "runtime/measure/measure.hpp"
#include "test_util.hpp"

using namespace tamp;

TEST(Measure, ThorntonCoordinationOnHandBuiltGraph) {
  // 0-1-2-3 a chain, 4 with one contact to 0, 5 and 6 floating (rattlers without contacts).
  std::vector<std::int32_t> frac{0, 0, 0, 0, 1, 1, 1};
  std::vector<std::pair<std::int32_t, std::int32_t>> pairs{{0, 1}, {1, 2}, {2, 3}, {0, 4}};
  ContactCounts c = count_from_pairs(7, frac, pairs);
  EXPECT_EQ(c.nc, 4);
  EXPECT_EQ(c.np0, 2);
  EXPECT_EQ(c.np1, 2);  // 3 and 4
  EXPECT_EQ(c.np0_by_fraction[1], 2);
  EXPECT_EQ(c.np1_by_fraction[0], 1);
  EXPECT_EQ(c.np1_by_fraction[1], 1);
  EXPECT_DOUBLE_EQ(c.cn_m, (2.0 * 4 - 2) / (7 - 2 - 2));
  EXPECT_EQ(c.coarse_coarse, 3);
  EXPECT_EQ(c.coarse_fine, 1);
  EXPECT_EQ(c.fine_fine, 0);
  EXPECT_EQ(c.n_rattlers, 7);  // nobody has 4 contacts
}

TEST(Measure, RattlerRemovalIsRecursive) {
  // K5 (every node 4 contacts) plus node 5 tied to two K5 nodes and node 6 tied to 5:
  // 6 goes first (1 contact), then 5 (2 left); K5 remains with 4 each.
  std::vector<std::int32_t> frac(7, 0);
  std::vector<std::pair<std::int32_t, std::int32_t>> pairs;
  for (int i = 0; i < 5; ++i)
    for (int j = i + 1; j < 5; ++j) pairs.emplace_back(i, j);
  pairs.emplace_back(0, 5);
  pairs.emplace_back(1, 5);
  pairs.emplace_back(5, 6);
  ContactCounts c = count_from_pairs(7, frac, pairs);
  EXPECT_EQ(c.n_rattlers, 2);
  EXPECT_DOUBLE_EQ(c.cn_rattler_free, 4.0);
  // Two wall contacts on node 5 keep it (2 + 2 = 4), so only 6 is a rattler.
  std::vector<std::int32_t> walls(7, 0);
  walls[5] = 2;
  ContactCounts w = count_from_pairs(7, frac, pairs, walls);
  EXPECT_EQ(w.n_rattlers, 1);
}

TEST(Measure, WallContactsAreNotCounted) {
  // Two touching spheres, one also pressed into a wall: Nc = 1, both have one contact.
  Scene s = test::empty_scene(2, false, 1.0);
  const double R = 1e-3;
  s.ps.set_sphere(0, R, s.density);
  s.ps.set_sphere(1, R, s.density);
  s.has_walls = true;
  s.walls.position = {0, 0.1, 0, 0.1, 0, 0.1};
  s.ps.x[0] = R - 1e-6;  // overlaps the x-lo wall
  s.ps.x[1] = 3 * R - 2e-6;
  s.ps.y[0] = s.ps.y[1] = s.ps.z[0] = s.ps.z[1] = 0.05;
  s.skin = 0.1 * R;
  s.rebuild();
  s.compute_forces();
  ASSERT_GT(s.wall_fn[0], 0.0);
  ContactCounts c = contact_counts(s);
  EXPECT_EQ(c.nc, 1);
  EXPECT_EQ(c.np1, 2);
  EXPECT_TRUE(std::isnan(c.cn_m));  // no particle has two contacts: Eq. (2) is 0/0
}
