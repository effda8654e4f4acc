// The packing reader (runtime/packing.hpp): every bad particle line is refused naming the file
// and the line (NaN, inf, a non-positive or oversized radius, a centre far outside the box); the
// header is read on its own; a header that promises more lines than the file holds does not
// make the reader reserve for them.
#include <gtest/gtest.h>

#include <filesystem>
#include <stdexcept>
#include <string>

#include "cli_util.hpp"
#include "runtime/packing.hpp"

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
