// The two-level Verlet list (Scene::near_skin) and the per-candidate wall masks: both skip
// work that cannot change a force, so a run must be bitwise the same with and without them.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <random>
#include <vector>

#include "kernels/contact_law.hpp"
#include "kernels/integrate.hpp"
#include "runtime/measure/reductions.hpp"
#include "test_util.hpp"

namespace tamp {
namespace {

std::vector<std::pair<std::int32_t, std::int32_t>> sorted_pairs(const PairList& l) {
  std::vector<std::pair<std::int32_t, std::int32_t>> v;
  for (std::int64_t p = 0; p < l.size(); ++p)
    v.emplace_back(std::min(l.pair_i[p], l.pair_j[p]), std::max(l.pair_i[p], l.pair_j[p]));
  std::sort(v.begin(), v.end());
  return v;
}

double min_radius(const Scene& s) {
  return *std::min_element(s.ps.radius.begin(), s.ps.radius.begin() + s.ps.n);
}

// A mixture with random velocities of up to 1 m/s: spheres fly, collide and rattle.
Scene moving_mixture(bool periodic, ContactModel m) {
  Scene s = test::mixture_scene(test::tiny_mixture(), periodic, /*fixed_skin=*/true);
  s.set_model(m);
  const double rmin = min_radius(s);
  s.dt = 0.2 * rayleigh_time(rmin, s.density, s.material.shear_modulus, s.material.poisson_ratio);
  // The generated cloud overlaps: push the spheres apart first (damped, velocities reset).
  s.skin = 0.4 * rmin;
  s.local_damping = 0.9;
  for (int k = 0; k < 3000; ++k) {
    s.step();
    if (k % 10 == 0) s.zero_velocities();
  }
  s.local_damping = 0.0;
  s.step_count = 0;
  std::mt19937_64 g(7);
  auto u = [&] { return (g() >> 11) * (1.0 / 9007199254740992.0) - 0.5; };
  for (std::int64_t i = 0; i < s.ps.n; ++i)
    s.ps.vx[i] = 2 * u(), s.ps.vy[i] = 2 * u(), s.ps.vz[i] = 2 * u();
  if (periodic) s.domain.rate = {-20.0, -20.0, -20.0};  // a shrinking cell: the affine test
  return s;
}

// update_lists(near_d2) with the displacement a caller measured decides as update_lists()
// does, step after step; a wrong one is used (it forces a refresh), so the hint is consulted.
TEST(NearList, MeasuredDisplacementHintDecidesAsTheOwnPass) {
  Scene a = moving_mixture(false, ContactModel::Frictionless);
  a.near_skin = 0.25 * a.skin;
  a.rebuild();
  Scene b = a;
  int refreshes = 0;
  for (int k = 0; k < 400; ++k) {
    const double *xn = a.near_reference(0), *yn = a.near_reference(1), *zn = a.near_reference(2);
    ASSERT_NE(xn, nullptr);
    double d2 = 0.0;
    for (std::int64_t i = 0; i < a.ps.n; ++i) {
      const double dx = a.ps.x[i] - xn[i], dy = a.ps.y[i] - yn[i], dz = a.ps.z[i] - zn[i];
      d2 = std::max(d2, dx * dx + dy * dy + dz * dz);
    }
    const std::int64_t before = a.list_generation();
    a.update_lists(d2);
    b.update_lists();
    ASSERT_EQ(a.list_generation(), b.list_generation()) << "step " << k;
    refreshes += a.list_generation() != before;
    for (Scene* s : {&a, &b}) {
      s->compute_forces();
      integrate<false>(s->ps, s->dt, 0.0);
      ++s->step_count;
    }
  }
  EXPECT_GT(refreshes, 2);
  const std::int64_t before = a.list_generation();
  a.update_lists(1e6 * a.near_skin * a.near_skin);
  EXPECT_GT(a.list_generation(), before);
}

// Scene::step's integration measures the displacement its next list test needs: the same list
// decisions and the same bits as a scene that measures it by its own pass every step (walls
// and a fixed periodic cell, with and without springs). The measurement is what the test
// reads: particles moved by hand without forget_motion() go unseen for a step, and are seen
// when another time loop's step came between.
TEST(NearList, StepMeasuresItsDisplacementAsTheOwnPass) {
  for (bool periodic : {false, true})
    for (ContactModel m : {ContactModel::Frictionless, ContactModel::MindlinNoSlip}) {
      Scene a = moving_mixture(periodic, m);
      a.domain.rate = {};
      a.near_skin = 0.25 * a.skin;
      a.rebuild();
      Scene b = a;
      int changes = 0;
      for (int k = 0; k < 400; ++k) {
        const std::int64_t before = a.list_generation();
        b.forget_motion();
        a.step();
        b.step();
        ASSERT_EQ(a.list_generation(), b.list_generation()) << periodic << " step " << k;
        changes += a.list_generation() != before;
      }
      EXPECT_GT(changes, 2) << periodic;
      EXPECT_EQ(0, std::memcmp(a.ps.x.data(), b.ps.x.data(), a.ps.n * sizeof(double)));
      EXPECT_EQ(0, std::memcmp(a.ps.vz.data(), b.ps.vz.data(), a.ps.n * sizeof(double)));
      // A move by hand of a whole near skin before a step that changes no list: unseen with
      // the step's measurement, seen after forget_motion().
      bool tried = false;
      for (int k = 0; k < 100 && !tried; ++k) {
        const std::int64_t g = a.list_generation();
        Scene c = a;
        c.step();
        if (c.list_generation() != g) {
          a.step();
          continue;
        }
        Scene moved = a, told = a, looped = a;
        for (Scene* s : {&moved, &told, &looped})
          for (std::int64_t i = 0; i < s->ps.n; ++i) s->ps.x[i] += s->near_skin;
        told.forget_motion();
        ++looped.step_count;  // another time loop's step (FireStage counts its steps too)
        for (Scene* s : {&moved, &told, &looped}) s->step();
        EXPECT_EQ(moved.list_generation(), g) << periodic;
        EXPECT_GT(told.list_generation(), g) << periodic;
        EXPECT_GT(looped.list_generation(), g) << periodic;
        tried = true;
      }
      EXPECT_TRUE(tried) << periodic;
    }
}

TEST(NearList, FilterKeepsExactlyThePairsWithinTheNearSkin) {
  for (bool periodic : {false, true}) {
    Scene s = test::mixture_scene(test::tiny_mixture(400, 0.55), periodic, /*fixed_skin=*/true);
    s.skin = 0.8 * min_radius(s);
    s.rebuild();
    const double near = 0.1 * min_radius(s);
    PairList l;
    filter_pair_list(s.list, s.ps.x.data(), s.ps.y.data(), s.ps.z.data(), s.ps.radius.data(),
                     s.domain, near, l);
    const auto want = brute_force_pairs(s.ps.n, s.ps.x.data(), s.ps.y.data(), s.ps.z.data(),
                                        s.ps.radius.data(), s.domain, near);
    EXPECT_EQ(sorted_pairs(l), want) << (periodic ? "periodic" : "walls");
    EXPECT_GT(want.size(), 50u);
    EXPECT_LT(l.size(), s.list.size());
    // Rows of owners in order, and the transposed index lists every pair once by its second.
    for (std::int64_t a = 0; a < s.ps.n; ++a)
      for (std::int64_t p = l.row_start[a]; p < l.row_start[a + 1]; ++p) ASSERT_EQ(l.pair_i[p], a);
    std::vector<int> seen(static_cast<std::size_t>(l.size()), 0);
    for (std::int64_t b = 0; b < s.ps.n; ++b)
      for (std::int64_t k = l.trow_start[b]; k < l.trow_start[b + 1]; ++k) {
        ASSERT_EQ(l.pair_j[l.tpair[k]], b);
        ++seen[static_cast<std::size_t>(l.tpair[k])];
      }
    EXPECT_TRUE(std::all_of(seen.begin(), seen.end(), [](int c) { return c == 1; }));
  }
}

class NearListRun : public ::testing::TestWithParam<std::tuple<bool, ContactModel>> {};

TEST_P(NearListRun, BitwiseTheSameTrajectoryAsTheVerletList) {
  const auto [periodic, model] = GetParam();
  Scene a = moving_mixture(periodic, model), b = moving_mixture(periodic, model);
  const double rmin = min_radius(a);
  for (Scene* s : {&a, &b}) s->skin = 0.4 * rmin, s->skin_min = 0.2 * rmin, s->skin_max = rmin;
  b.near_skin = 0.1 * rmin, b.near_min = 0.02 * rmin, b.near_max = 0.5 * rmin;
  a.rebuild();
  b.rebuild();
  std::int64_t shorter = 0, contacts = 0;
  for (int k = 0; k < 3000; ++k) {
    a.step();
    b.step();
    shorter += b.list.size() < a.list.size();
    if (k % 100 == 0) contacts += count_contacts(b);
  }
  ASSERT_EQ(a.ps.n, b.ps.n);
  for (std::int64_t i = 0; i < a.ps.n; ++i) {
    ASSERT_EQ(a.ps.x[i], b.ps.x[i]) << i;
    ASSERT_EQ(a.ps.vz[i], b.ps.vz[i]) << i;
    ASSERT_EQ(a.ps.fy[i], b.ps.fy[i]) << i;
    ASSERT_EQ(a.ps.tx[i], b.ps.tx[i]) << i;
    ASSERT_EQ(a.ps.wz[i], b.ps.wz[i]) << i;
  }
  EXPECT_EQ(a.rebuilds, b.rebuilds);
  EXPECT_GT(b.near_refreshes, 10);  // the near list was refreshed, not only rebuilt
  EXPECT_GT(shorter, 2900);         // and the kernels ran over fewer pairs
  EXPECT_GT(contacts, 300);  // summed over 30 samples: the spheres collided throughout
}

INSTANTIATE_TEST_SUITE_P(
    BoundariesAndModels, NearListRun,
    ::testing::Combine(::testing::Bool(), ::testing::Values(ContactModel::Frictionless,
                                                            ContactModel::MindlinNoSlip)));

// A near list that lasts 2 x kNearLongSteps is refreshed anyway, so that a quasi-static stage
// (the probe) sheds the skin pairs the compression's wide near skin kept. Same trajectory.
TEST(NearList, QuietSceneShrinksTheNearSkinBitwise) {
  Scene a = moving_mixture(false, ContactModel::MindlinNoSlip);
  Scene b = moving_mixture(false, ContactModel::MindlinNoSlip);
  const double rmin = min_radius(a);
  for (Scene* s : {&a, &b}) {
    s->zero_velocities();
    s->dt *= 1e-3;  // quasi-static: the contacts load and unload, and little moves
    s->skin = 0.8 * rmin;
  }
  b.near_skin = 0.4 * rmin, b.near_min = 0.02 * rmin, b.near_max = 0.8 * rmin;
  a.rebuild();
  b.rebuild();
  const std::int64_t first = b.list.size(), rebuilds = b.rebuilds;
  for (int k = 0; k < 4 * Scene::kNearLongSteps + 10; ++k) {
    a.step();
    b.step();
  }
  for (std::int64_t i = 0; i < a.ps.n; ++i) {
    ASSERT_EQ(a.ps.x[i], b.ps.x[i]) << i;
    ASSERT_EQ(a.ps.fy[i], b.ps.fy[i]) << i;
    ASSERT_EQ(a.ps.tz[i], b.ps.tz[i]) << i;
  }
  EXPECT_EQ(b.rebuilds, rebuilds);     // no motion worth a rebuild
  EXPECT_EQ(b.near_refreshes, 2);      // at 500 and 1000 steps, for quiet alone
  EXPECT_DOUBLE_EQ(b.near_skin, 0.4 * rmin / 1.25 / 1.25);
  EXPECT_LT(b.list.size(), first);     // fewer kernel pairs
  EXPECT_GE(b.list.size(), count_contacts(b));
  EXPECT_GT(count_contacts(b), 50);      // with forces (and springs) throughout
}

TEST(WallMask, NoMaskedWallIsTouched) {
  // Walls outside a candidate's mask are not evaluated; the rebuild test must keep them out of
  // reach. Check every step, against every wall, while the walls squeeze the sample.
  Scene s = moving_mixture(false, ContactModel::Frictionless);
  s.skin = 0.3 * min_radius(s);
  s.rebuild();
  for (int w = 0; w < 6; ++w) s.walls.velocity[w] = (w % 2 == 0 ? 1.0 : -1.0) * 0.5;
  std::int64_t checked = 0, touching = 0;
  for (int k = 0; k < 3000; ++k) {
    s.step();
    s.update_lists();  // what the next step does before its forces: the state checked here
    ASSERT_EQ(s.wall_mask.size(), s.wall_cand.size());
    for (std::size_t c = 0; c < s.wall_cand.size(); ++c) {
      const std::int32_t i = s.wall_cand[c];
      const double pos[3] = {s.ps.x[i], s.ps.y[i], s.ps.z[i]};
      for (int w = 0; w < 6; ++w) {
        const double gap = (w % 2 == 0 ? 1.0 : -1.0) * (pos[w / 2] - s.walls.position[w]);
        if (s.wall_mask[c] >> w & 1) {
          touching += gap < s.ps.radius[i];
          continue;
        }
        ++checked;
        ASSERT_GT(gap, s.ps.radius[i]) << "step " << k << " candidate " << c << " wall " << w;
        ASSERT_EQ(s.wall_fn[6 * c + w], 0.0);
      }
    }
  }
  EXPECT_GT(s.rebuilds, 5);
  EXPECT_GT(checked, 1000);
  EXPECT_GT(touching, 100);
}

}  // namespace
}  // namespace tamp
