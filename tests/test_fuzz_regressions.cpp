// Hostile input: every input that a libFuzzer harness found a bug with (tests/data/fuzz/TARGET/)
// goes through the same reader and checks as in the harness (fuzz/targets.hpp) and must be
// refused with a clean one-line error or accepted cleanly; the seed corpora (fuzz/corpus/TARGET/,
// valid inputs) must be accepted. Under the sanitizer build (TAMP_SANITIZE) a crash, leak or
// undefined behaviour fails the test too. docs/reliability.md, "Hostile input".
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <ostream>
#include <sstream>
#include <string>
#include <vector>

#include "cli_util.hpp"
#include "fuzz/targets.hpp"

namespace fs = std::filesystem;

namespace {

struct Input {
  std::string target;  // config, sweep, packing, result
  fs::path file;
};

void PrintTo(const Input& in, std::ostream* os) { *os << in.file; }

tamp::fuzz::Outcome feed(const Input& in) {
  std::ifstream f(in.file, std::ios::binary);
  std::ostringstream s;
  s << f.rdbuf();
  const std::string bytes = s.str();
  const fs::path dir = tamp::test::scratch();
  if (in.target == "config") return tamp::fuzz::config_input(bytes);
  if (in.target == "sweep") return tamp::fuzz::sweep_input(bytes, dir);
  if (in.target == "packing") return tamp::fuzz::packing_input(bytes, dir);
  return tamp::fuzz::result_input(bytes, dir);
}

const char* const kTargets[] = {"config", "sweep", "packing", "result"};

std::vector<Input> inputs(const fs::path& root) {
  std::vector<Input> out;
  for (const char* target : kTargets) {
    const fs::path dir = root / target;
    if (!fs::is_directory(dir)) continue;
    std::vector<fs::path> files;
    for (const auto& e : fs::directory_iterator(dir))
      if (e.is_regular_file()) files.push_back(e.path());
    std::sort(files.begin(), files.end());
    for (const fs::path& f : files) out.push_back({target, f});
  }
  return out;
}

std::string test_name(const ::testing::TestParamInfo<Input>& info) {
  std::string name = info.param.target + "_" + info.param.file.filename().string();
  for (char& c : name)
    if (!std::isalnum(static_cast<unsigned char>(c))) c = '_';
  return name;
}

}  // namespace

class FuzzFinding : public ::testing::TestWithParam<Input> {};

TEST_P(FuzzFinding, RefusedOrAcceptedCleanly) {
  const tamp::fuzz::Outcome o = feed(GetParam());
  EXPECT_EQ(o.problem, "") << GetParam().file;
}

INSTANTIATE_TEST_SUITE_P(Files, FuzzFinding,
                         ::testing::ValuesIn(inputs(fs::path(TAMP_SOURCE_DIR) / "tests/data/fuzz")),
                         test_name);

class FuzzSeed : public ::testing::TestWithParam<Input> {};

TEST_P(FuzzSeed, Accepted) {
  const tamp::fuzz::Outcome o = feed(GetParam());
  EXPECT_EQ(o.problem, "") << GetParam().file;
  EXPECT_TRUE(o.accepted) << GetParam().file << " is a seed: a valid input";
}

INSTANTIATE_TEST_SUITE_P(Corpus, FuzzSeed,
                         ::testing::ValuesIn(inputs(fs::path(TAMP_SOURCE_DIR) / "fuzz/corpus")),
                         test_name);

// The checks themselves: a refusal that is not one line naming the source is a finding.
TEST(FuzzChecks, RefusalMustBeOneLineNamingTheSource) {
  EXPECT_EQ(tamp::fuzz::refusal("a.toml: sample.psr: must be >= 1", {"a.toml"}).problem, "");
  EXPECT_NE(tamp::fuzz::refusal("a.toml: two\nlines", {"a.toml"}).problem, "");
  EXPECT_NE(tamp::fuzz::refusal("sample.psr: must be >= 1", {"a.toml"}).problem, "");
  EXPECT_NE(tamp::fuzz::refusal("", {""}).problem, "");
}

TEST(FuzzChecks, ConfigInputSplitsOverridesAfterTheMark) {
  const auto in = tamp::fuzz::split_config_input("[sample]\npsr = 2.0\n%%\nsample.seed=4\nx=y");
  EXPECT_EQ(in.text, "[sample]\npsr = 2.0");
  EXPECT_EQ(in.overrides, (std::vector<std::string>{"sample.seed=4", "x=y"}));
  const auto o = tamp::fuzz::config_input("[sample]\npsr = 2.0\n%%\nsample.psr=0.5");
  EXPECT_FALSE(o.accepted);
  EXPECT_EQ(o.problem, "");
}

// Not a fuzzer's input: a grid's runs are expanded in memory and each run's config is read, so
// the product is capped.
TEST(HostileGrid, ProductOverTheLimitIsRefusedBeforeExpanding) {
  const std::string eleven = "[1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11]\n";
  const std::string grid = "base = \"base.toml\"\n[grid]\n\"sample.seed\" = " + eleven +
                           "\"sample.psr\" = " + eleven + "\"prepare.check_interval\" = " + eleven +
                           "\"prepare.relax_steps\" = " + eleven;  // 11^4 = 14641 runs
  const auto o = tamp::fuzz::sweep_input(grid, tamp::test::scratch());
  EXPECT_FALSE(o.accepted);
  EXPECT_EQ(o.problem, "");
  try {
    tamp::load_sweep_grid((tamp::test::scratch() / "grid.toml").string());
    ADD_FAILURE() << "a grid of 14641 runs was accepted";
  } catch (const tamp::ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("grid.toml: grid: more than 10000 runs"),
              std::string::npos)
        << e.what();
  }
}
