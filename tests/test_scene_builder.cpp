// The one scene builder (runtime/scene/scene_builder.hpp): its skin policies, its periodic-cell
// check, and that the tests' mixture is the scene `tamp run` prepares, to the bit.
#include <gtest/gtest.h>

#include <algorithm>
#include <stdexcept>
#include <string>

#include "runtime/io/result_io.hpp"
#include "runtime/run/run.hpp"
#include "scratch_dir.hpp"
#include "test_util.hpp"

namespace tamp {
namespace {

double min_radius(const Scene& s) {
  return *std::min_element(s.ps.radius.begin(), s.ps.radius.begin() + s.ps.n);
}

TEST(SceneBuilder, AutomaticAndFixedSkins) {
  const Scene a = test::walled_mixture(test::tiny_mixture());
  const double rmin = min_radius(a);
  EXPECT_EQ(a.skin, 0.2 * rmin);
  EXPECT_EQ(a.skin_min, 0.2 * rmin);
  EXPECT_EQ(a.skin_max, 1.6 * rmin);
  EXPECT_EQ(a.near_skin, 0.25 * a.skin);
  EXPECT_EQ(a.near_min, 0.02 * rmin);
  EXPECT_EQ(a.near_max, 0.8 * rmin);
  EXPECT_TRUE(a.has_walls);
  EXPECT_GT(std::count(a.ps.fraction.begin(), a.ps.fraction.begin() + a.ps.n, 1), 0);
  const Scene f = test::mixture_scene(test::tiny_mixture(), true, /*fixed_skin=*/true);
  EXPECT_EQ(f.skin, 0.2 * rmin);
  EXPECT_EQ(f.skin_max, 0.0);
  EXPECT_EQ(f.near_skin, 0.0);
  EXPECT_EQ(f.near_max, 0.0);
  EXPECT_TRUE(f.periodic_cell());
}

// A cell that compression would shrink below the pair list's limit is refused in one line
// naming no config key (`tamp run` adds its own); a fixed cell is left to the pair list.
TEST(SceneBuilder, RefusesShrinkingCellTooSmallForThePairList) {
  const Mixture m = generate_mixture(test::tiny_mixture(20));
  SceneSpec spec;
  spec.box = {m.box_edge, m.box_edge, m.box_edge};
  spec.boundary = Boundary::PeriodicCell;
  try {
    build_scene({m.x, m.y, m.z, m.radius, m.fraction}, spec);
    FAIL() << "a 20-sphere cell was accepted";
  } catch (const std::invalid_argument& e) {
    const std::string msg = e.what();
    EXPECT_EQ(msg.rfind("a periodic cell of 20 spheres would shrink to an edge of ", 0), 0u)
        << msg;
    EXPECT_EQ(msg.find("sample."), std::string::npos) << msg;
    EXPECT_EQ(msg.find('\n'), std::string::npos) << msg;
  }
  spec.cell_shrinks = false;
  EXPECT_NO_THROW(build_scene({m.x, m.y, m.z, m.radius, m.fraction}, spec));
}

// configs/ci/tiny.toml's sample prepared by the tests' helpers is the state `tamp run` stores
// as /prepared, bit for bit: one scene builder.
TEST(SceneBuilder, TestsPrepareTheSampleTampRunPrepares) {
  const std::string out = (test::unique_temp_dir("tamp_scene_builder") / "tiny.h5").string();
  run_protocol(load_config(std::string(TAMP_SOURCE_DIR) + "/configs/ci/tiny.toml",
                           {"probe.method=\"linear\""}),
               out, 1);
  const ResultData r = read_result(out);
  const Scene s = test::prepared_tiny();
  ASSERT_EQ(r.prepared_x.size(), static_cast<std::size_t>(s.ps.n));
  for (std::int64_t i = 0; i < s.ps.n; ++i) {
    const std::int32_t id = s.ps.id[i];
    ASSERT_EQ(s.ps.x[i], r.prepared_x[id]) << id;
    ASSERT_EQ(s.ps.y[i], r.prepared_y[id]) << id;
    ASSERT_EQ(s.ps.z[i], r.prepared_z[id]) << id;
  }
}

}  // namespace
}  // namespace tamp
