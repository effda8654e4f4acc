// The packing reader (runtime/io/packing.hpp): every bad particle line is refused naming the file
// and the line (NaN, inf, a non-positive or oversized radius, a centre far outside the box); the
// header is read on its own; a header that promises more lines than the file holds does not
// make the reader reserve for them; `tamp run` from a packing file starts from the file's state.
#include <gtest/gtest.h>

#include <filesystem>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>

#include "cli_util.hpp"
#include "runtime/io/config.hpp"
#include "runtime/io/packing.hpp"
#include "runtime/io/result_io.hpp"
#include "runtime/run/run.hpp"

namespace fs = std::filesystem;
using namespace tamp;

namespace {

std::string error_reading(const fs::path& p) {
  try {
    read_packing(p.string());
  } catch (const std::runtime_error& e) {
    return e.what();
  }
  return "";
}

struct BadLine {
  const char* name;
  const char* line;     // the third line of a 2-sphere packing in a 0.01 m box
  const char* problem;  // part of the message after "FILE:3: "
};

class PackingBadLine : public ::testing::TestWithParam<BadLine> {};

}  // namespace

TEST_P(PackingBadLine, RefusedNamingFileAndLine) {
  const BadLine& b = GetParam();
  const fs::path p = test::write_scratch(std::string(b.name) + ".txt",
                                         std::string("2 0.01 0.01 0.01\n0.005 0.005 0.005 0.001\n") +
                                             b.line + "\n");
  const std::string e = error_reading(p);
  EXPECT_EQ(e.rfind(p.string() + ":3: ", 0), 0u) << e;
  EXPECT_NE(e.find(b.problem), std::string::npos) << e;
  EXPECT_EQ(e.find('\n'), std::string::npos) << e;
}

INSTANTIATE_TEST_SUITE_P(
    Lines, PackingBadLine,
    ::testing::Values(BadLine{"nan_x", "nan 0.002 0.002 0.001", "non-finite"},
                      BadLine{"inf_z", "0.002 0.002 inf 0.001", "non-finite"},
                      BadLine{"minus_inf_r", "0.002 0.002 0.002 -inf", "non-finite"},
                      BadLine{"negative_r", "0.002 0.002 0.002 -0.001", "radius must be positive"},
                      BadLine{"zero_r", "0.002 0.002 0.002 0", "radius must be positive"},
                      BadLine{"huge_r", "0.002 0.002 0.002 0.005", "does not fit in the box"},
                      BadLine{"far_x", "1e300 0.002 0.002 0.001", "x = 1e+300 m lies more than"},
                      BadLine{"far_y", "0.002 -0.0101 0.002 0.001", "y = -0.0101 m lies more than"},
                      BadLine{"far_z", "0.002 0.002 0.0201 0.001", "z = 0.0201 m lies more than"},
                      BadLine{"words", "0.002 0.002 one 0.001", "expected 'x y z r'"}),
    [](const auto& info) { return std::string(info.param.name); });

// Periodic images and spheres at the walls are fine: up to one box edge outside [0, L].
TEST(Packing, CentresWithinOneEdgeOfTheBoxAccepted) {
  const fs::path p = test::write_scratch(
      "images.txt", "3 0.01 0.02 0.01\n-0.0099 0.0399 0.0 0.001\n0.02 0.0 0.01 0.001\n"
                    "0.005 0.01 0.005 0.0049\n");
  const Packing k = read_packing(p.string());
  EXPECT_EQ(k.size(), 3u);
  EXPECT_DOUBLE_EQ(k.x[0], -0.0099);
}

TEST(Packing, HeaderAloneAndPromisesAreNotReservedFor) {
  const fs::path p = test::write_scratch("promise.txt", "40000000 1 2 3\n0.2 0.2 0.2 0.01\n");
  const PackingHeader h = read_packing_header(p.string());
  EXPECT_EQ(h.n, 40000000u);
  EXPECT_DOUBLE_EQ(h.box[1], 2.0);
  // The reader reserves no more than the file's bytes allow (4 x 4e7 doubles would be 1.3 GB):
  // it reads the one line and reports the shortfall.
  const std::string e = error_reading(p);
  EXPECT_NE(e.find(":2: found 1 particle lines, header says 40000000"), std::string::npos) << e;
  EXPECT_THROW(read_packing_header((test::scratch() / "none.txt").string()), std::runtime_error);
}

// sample.packing (docs/manual.md: the file's spheres in the periodic cell at its box, no
// overlap relaxation): tiny.toml's sample prepared in a periodic cell, its /prepared state and
// box written as a packing, run from the file under another seed and particle count (what a
// run that ignored the file would generate instead). The state is at the equilibrium criteria
// already, so the preparation ends at its first check and G0 is the writer's, within 3e-4:
// both states meet the stress tolerance 1e-3, and G0 goes as sigma^(1/3) with Hertz contacts
// (measured 1.3e-5). Not the same bits: the run from the file sorts and lists its spheres anew
// and takes prepare.check_interval FIRE steps before that check.
TEST(Packing, RunStartsFromThePackingsState) {
  const std::string tiny = std::string(TAMP_SOURCE_DIR) + "/configs/ci/tiny.toml";
  const std::vector<std::string> set = {"sample.boundary=\"periodic\"", "probe.method=\"linear\""};
  const std::string source = (test::scratch() / "source.h5").string();
  const nlohmann::json j0 = run_protocol(load_config(tiny, set), source, 1);
  const ResultData r0 = read_result(source);
  ASSERT_TRUE(r0.prepared_box.stored);
  for (double lo : r0.prepared_box.lo) ASSERT_EQ(lo, 0.0);  // the file's cell is [0, L)
  Packing k;
  k.box = r0.prepared_box.length;
  k.x = r0.prepared_x, k.y = r0.prepared_y, k.z = r0.prepared_z, k.r = r0.radius;
  const std::string pack = (test::scratch() / "prepared.txt").string();
  write_packing(pack, k);

  std::vector<std::string> from_file = set;
  for (const char* s : {"sample.seed=4", "sample.particles=300"}) from_file.push_back(s);
  from_file.push_back("sample.packing=\"" + pack + "\"");
  const Config cfg = load_config(tiny, from_file);
  const std::string out = (test::scratch() / "from_file.h5").string();
  const nlohmann::json j = run_protocol(cfg, out, 1);
  const ResultData r = read_result(out);
  EXPECT_EQ(j["Np"].get<long>(), static_cast<long>(k.size()));
  EXPECT_TRUE(r.radius == k.r) << "the radii are not the file's";
  EXPECT_EQ(j.value("steps_relax", 0L), 0);
  EXPECT_EQ(j["steps_compress"].get<long>(), cfg.prepare.check_interval);
  for (int a = 0; a < 3; ++a)  // measured: 1.2e-7 after those FIRE steps
    EXPECT_NEAR(r.prepared_box.length[a] / k.box[a], 1.0, 1e-6) << "edge " << a;
  EXPECT_NEAR(j["G0"].get<double>() / j0["G0"].get<double>(), 1.0, 3e-4);
}
