// The `tamp` command line end to end: bad input gives one line and a non-zero exit with no
// output file; a small mixture reproduces its stored results and is bitwise identical for 1
// and 2 threads.
#include <gtest/gtest.h>
#include <gnu/libc-version.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "cli_util.hpp"
#include "tamp_git_commit.hpp"

namespace fs = std::filesystem;

namespace {
using Result = tamp::test::CliResult;
using tamp::test::scratch;
using tamp::test::slurp;
Result run(const std::string& args, const std::string& launcher = "") {
  return tamp::test::run_tamp(args, launcher);
}
fs::path write(const std::string& name, const std::string& text) {
  return tamp::test::write_scratch(name, text);
}
}  // namespace

struct BadConfig {
  const char* name;
  const char* toml;
  const char* expect;  // substring of the one-line message
};

class CliBadConfig : public ::testing::TestWithParam<BadConfig> {};

TEST_P(CliBadConfig, OneLineErrorNonZeroExitNoOutput) {
  const BadConfig& c = GetParam();
  const fs::path cfg = write(std::string(c.name) + ".toml", c.toml);
  const fs::path out = scratch() / (std::string(c.name) + ".h5");
  Result r = run("run " + cfg.string() + " -o " + out.string());
  EXPECT_NE(r.status, 0);
  EXPECT_NE(r.err.find(c.expect), std::string::npos) << r.err;
  EXPECT_NE(r.err.find(cfg.filename().string()), std::string::npos) << r.err;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  EXPECT_FALSE(fs::exists(out));
  EXPECT_FALSE(fs::exists(out.string() + ".tmp"));
}

INSTANTIATE_TEST_SUITE_P(
    Kinds, CliBadConfig,
    ::testing::Values(BadConfig{"unknown_key", "[sample]\ncolour = 1\n", "sample.colour"},
                      BadConfig{"unknown_section", "[samples]\npsr = 2\n", "samples"},
                      BadConfig{"wrong_type", "[sample]\nparticles = \"many\"\n", "sample.particles"},
                      BadConfig{"fc_range", "[sample]\nfines_content = 1.5\n", "sample.fines_content"},
                      BadConfig{"psr_range", "[sample]\npsr = 0.5\n", "sample.psr"},
                      BadConfig{"negative_size", "[sample]\ncoarse_diameter = -0.01\n", "sample.coarse_diameter"},
                      BadConfig{"nan", "[prepare]\nconfining_stress = nan\n", "prepare.confining_stress"},
                      BadConfig{"syntax", "[sample\npsr = 2\n", "syntax"},
                      BadConfig{"bad_packing", "[sample]\npacking = \"/nonexistent/pack.txt\"\n", "pack.txt"}),
    [](const auto& info) { return std::string(info.param.name); });

TEST(Cli, BadOverrideAndMissingFile) {
  Result r = run("run " + write("ok.toml", "").string() + " --set sample.psr=0.1 -o " +
                 (scratch() / "x.h5").string());
  EXPECT_NE(r.status, 0);
  EXPECT_NE(r.err.find("sample.psr"), std::string::npos) << r.err;
  r = run("run /nonexistent/config.toml");
  EXPECT_NE(r.status, 0);
  EXPECT_NE(r.err.find("/nonexistent/config.toml"), std::string::npos) << r.err;
  r = run("info " + write("garbage.h5", "not hdf5").string());
  EXPECT_NE(r.status, 0);
  EXPECT_NE(r.err.find("garbage.h5"), std::string::npos) << r.err;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
}

TEST(Cli, BadPackingLineNamesFileAndLine) {
  const fs::path p = write("bad_pack.txt", "2 0.01 0.01 0.01\n0.001 0.001 0.001 0.0005\n0.002 0.002 nan 0.0005\n");
  Result r = run("bench-scene " + p.string() + " --steps 1");
  EXPECT_NE(r.status, 0);
  EXPECT_NE(r.err.find("bad_pack.txt:3"), std::string::npos) << r.err;
}

// An output path that cannot be written is refused before computing (DESIGN.md, "Errors"),
// naming the path and the OS reason. The run is configs/default.toml, minutes of CPU time, under
// a CPU limit of 5 s: checked only at the end, it would be killed (SIGXCPU) instead. A missing
// folder and a folder under a regular file fail even for root; a read-only folder only without.
TEST(Cli, UnwritableOutputRefusedBeforeComputing) {
  const fs::path file = write("plain_file", "x");
  std::vector<std::pair<fs::path, std::string>> cases = {
      {scratch() / "missing_dir" / "out.h5", "No such file or directory"},
      {file / "out.h5", "Not a directory"}};
  const fs::path read_only = scratch() / "read_only";
  if (::geteuid() != 0) {
    fs::create_directories(read_only);
    fs::permissions(read_only, fs::perms::owner_read | fs::perms::owner_exec);
    cases.emplace_back(read_only / "out.h5", "Permission denied");
  }
  const std::string cfg = std::string(TAMP_SOURCE_DIR) + "/configs/default.toml";
  for (const auto& [out, reason] : cases) {
    Result r = run("run " + cfg + " -o " + out.string(), "ulimit -t 5; ");
    EXPECT_EQ(r.status, 1) << out << ": " << r.err;
    EXPECT_NE(r.err.find(out.string() + ": cannot create a file in " + out.parent_path().string() +
                         ": " + reason),
              std::string::npos)
        << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
    EXPECT_FALSE(fs::exists(out.parent_path() / "out.ckpt"));
  }
  if (fs::exists(read_only)) fs::permissions(read_only, fs::perms::owner_all);
}

// Command-line syntax exits 2 (DESIGN.md, "Errors"), with one line naming what is wrong;
// CLI11's own codes (106, 109, ...) and its "Run with --help" second line are not the contract.
struct BadSyntax {
  const char* name;
  const char* args;
  const char* expect;  // substring of the one-line message
};
class CliBadSyntax : public ::testing::TestWithParam<BadSyntax> {};
TEST_P(CliBadSyntax, ExitTwoOneLine) {
  const BadSyntax& c = GetParam();
  Result r = run(c.args);
  EXPECT_EQ(r.status, 2) << r.err;
  EXPECT_NE(r.err.find(c.expect), std::string::npos) << r.err;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  EXPECT_EQ(r.out, "");
}
INSTANTIATE_TEST_SUITE_P(
    Kinds, CliBadSyntax,
    ::testing::Values(
        BadSyntax{"unknown_command", "frobnicate x.toml",
                  "unknown command 'frobnicate' (run, sweep, info, fit, predict, bench-scene)"},
        BadSyntax{"no_command", "", "tamp: A subcommand is required (tamp --help)"},
        BadSyntax{"unknown_option", "run x.toml --frobnicate",
                  "tamp run: The following argument was not expected: --frobnicate"},
        BadSyntax{"missing_argument", "run", "tamp run: config is required"},
        BadSyntax{"missing_value", "run x.toml -o", "tamp run: --output: 1 required TEXT missing"},
        BadSyntax{"not_a_number", "sweep g.toml --jobs many",
                  "tamp sweep: Could not convert: --jobs = many"},
        BadSyntax{"excluded", "predict --psr 2 --fc 0.3 --cn 4 --fit f.json --printed",
                  "tamp predict: --fit excludes --printed"}),
    [](const auto& info) { return std::string(info.param.name); });

TEST(Cli, HelpAndVersionExitZero) {
  Result r = run("--help");
  EXPECT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.out.find("bench-scene"), std::string::npos) << r.out;
  r = run("run --help");
  EXPECT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.out.find("--resume"), std::string::npos) << r.out;
  r = run("--version");
  EXPECT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(r.out, "tamp " TAMP_VERSION " (git commit " TAMP_GIT_COMMIT ")\n");
}

// Regression: a small mixture against its stored result (tests/data/: `_made_by_commit` names
// the commit whose build stored it, `_reproduced_at_commit` the last one checked to give every
// stored value bit for bit, `_toolchain` the compiler and C library of that build).
// With the stored toolchain the run is deterministic (no FMA contraction, the SIMD kernels give
// the scalar bits), so every stored field must agree exactly: any change of the arithmetic, the
// schedule or the physics fails here and needs a new stored result, said so in its commit.
// Another compiler or libm may change the last bits of the generated mixture, and the packing
// process amplifies them into a different, statistically equivalent sample; then only the
// seed-scatter band is checked. 2000 spheres (seeds 1-3 scatter by G0 2.3 %, e 1.3 %, CN_m
// 0.3 %): 5 %, 3 %, 1 %; 400 spheres (seeds 1-6: G0 5-7 %, e 1.4 %): G0 5 %, e 2 %, CN_m 5 %.
// That band cannot see a bias of a few percent; tests/test_physics.cpp and LammpsCheck can.
struct Golden {
  const char* config;
  const char* golden;
  double tol_g0, tol_e, tol_cn;
};
std::string toolchain() {
  return std::string(TAMP_TOOLCHAIN) + ", glibc " + gnu_get_libc_version();
}
class CliRegression : public ::testing::TestWithParam<Golden> {};
TEST_P(CliRegression, StoredResultAndThreadIndependence) {
  const Golden c = GetParam();
  const std::string cfg = std::string(TAMP_SOURCE_DIR) + "/" + c.config;
  const std::string stem = fs::path(c.config).stem().string();
  const fs::path h1 = scratch() / (stem + "1.h5"), h2 = scratch() / (stem + "2.h5");
  Result a = run("run " + cfg + " --threads 1 -o " + h1.string());
  Result b = run("run " + cfg + " --threads 2 -o " + h2.string());
  ASSERT_EQ(a.status, 0) << a.err;
  ASSERT_EQ(b.status, 0) << b.err;
  auto ja = nlohmann::json::parse(a.out.substr(a.out.rfind('{')));
  auto jb = nlohmann::json::parse(b.out.substr(b.out.rfind('{')));
  for (const char* k : {"G0", "G0_contact", "void_ratio", "CN_m", "Nc", "Np0", "Np1", "steps",
                        "unbalanced_ratio", "d_sigma1", "gamma"})
    EXPECT_EQ(ja[k].dump(), jb[k].dump()) << k << ": 1 and 2 threads differ";
  std::ifstream gf(std::string(TAMP_SOURCE_DIR) + "/" + c.golden);
  auto g = nlohmann::json::parse(gf);
  const std::string made = "stored by commit " + g["_made_by_commit"].get<std::string>() +
                           " with " + g["_toolchain"].get<std::string>();
  if (g["_toolchain"].get<std::string>() == toolchain()) {
    for (const auto& [k, v] : g.items()) {
      if (k[0] == '_') continue;
      ASSERT_TRUE(ja.contains(k)) << k;
      if (v.is_number_integer())
        EXPECT_EQ(ja[k].get<long long>(), v.get<long long>()) << k << ", " << made;
      else
        EXPECT_EQ(ja[k].get<double>(), v.get<double>())
            << k << " = " << ja[k].dump() << ", stored " << v.dump() << ", " << made;
    }
  } else {
    std::cout << "CliRegression: built with " << toolchain() << ", not the stored result's "
              << g["_toolchain"].get<std::string>() << ": seed-scatter band only\n";
    EXPECT_NEAR(ja["G0"].get<double>() / g["G0"].get<double>(), 1.0, c.tol_g0) << made;
    EXPECT_NEAR(ja["void_ratio"].get<double>() / g["void_ratio"].get<double>(), 1.0, c.tol_e)
        << made;
    EXPECT_NEAR(ja["CN_m"].get<double>() / g["CN_m"].get<double>(), 1.0, c.tol_cn) << made;
  }
  EXPECT_TRUE(ja["probe_quasi_static"].get<bool>());
  EXPECT_TRUE(fs::exists(h1));
  EXPECT_TRUE(fs::exists(fs::path(h1).replace_extension(".xdmf")));
  Result info = run("info --json " + h1.string());
  ASSERT_EQ(info.status, 0) << info.err;
  auto ji = nlohmann::json::parse(info.out);
  EXPECT_EQ(ji["G0"].dump(), ja["G0"].dump());
  // --version names the commit and version that the result file records.
  Result v = run("--version");
  EXPECT_NE(v.out.find(ji["git_commit"].get<std::string>()), std::string::npos) << v.out;
  EXPECT_NE(v.out.find(ji["tamp_version"].get<std::string>()), std::string::npos) << v.out;
}
INSTANTIATE_TEST_SUITE_P(
    Mixtures, CliRegression,
    ::testing::Values(Golden{"configs/ci/tiny.toml", "tests/data/regression_tiny.json", 0.05, 0.02, 0.05},
                      Golden{"configs/ci/regression2k.toml", "tests/data/regression_2k.json", 0.05, 0.03, 0.01}));

// The committed grid on representative samples reruns from its configs, as a reader checks it:
// one point (PSR 2, FC 50 %, seed 1: 2934 spheres) of a committed summary, run as `tamp run
// configs/paper/base.toml` with the grid's overrides (configs/paper/grid_rev.toml, and
// grid_rev_periodic.toml's `sample.boundary` in `extra`), on one thread as the sweep ran it:
// under `ctest -j2` two threads only contend with the other tests. Under the toolchain that
// made the data (gcc 12.2, glibc 2.36) every number below must agree to the bit: a change that
// moves them makes the committed grid unreproducible, and must say so. Another toolchain gets
// the seed-scatter band of the representative PSR 2 samples (seeds 1 and 2 within 2.6 % in G0).
// The step cap, 2.5 times the committed preparation, only makes a trajectory that went astray
// fail in seconds instead of running to the test's timeout; it is not reached on the committed
// path.
void rerun_committed_point(const std::string& summary, const std::string& extra) {
  const auto rows = tamp::test::read_csv(std::string(TAMP_SOURCE_DIR) + "/" + summary);
  const std::map<std::string, std::string>* row = nullptr;
  for (const auto& r : rows)
    if (r.at("sample.fines_content") == "0.5" && r.at("sample.seed") == "1") row = &r;
  ASSERT_NE(row, nullptr) << summary;
  const fs::path out = scratch() / "rev_psr2_fc50_s1.h5";
  const long cap = std::lround(2.5 * std::stod(row->at("steps_compress")));
  const Result r = run("run " + std::string(TAMP_SOURCE_DIR) +
                       "/configs/paper/base.toml --set sample.particles=rev " + extra +
                       " --set prepare.max_steps=" + std::to_string(cap) + " --set sample.psr=2.0 "
                       "--set sample.fines_content=0.5 --set sample.seed=1 --threads 1 -o " +
                       out.string());
  ASSERT_EQ(r.status, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out.substr(r.out.rfind('{')));
  if (toolchain() == "GNU 12.2.0, glibc 2.36") {
    for (const char* k : {"G0", "void_ratio", "CN_m", "box_over_dmax", "box_over_d50",
                          "unbalanced_ratio", "Np", "Nc", "steps_compress", "steps_probe"})
      EXPECT_EQ(j[k].get<double>(), std::stod(row->at(k))) << k << " = " << j[k].dump()
                                                           << ", committed " << row->at(k);
  } else {
    std::cout << "ReproductionData: built with " << toolchain()
              << ", not the data's GNU 12.2.0, glibc 2.36: seed-scatter band only\n";
    EXPECT_NEAR(j["G0"].get<double>() / std::stod(row->at("G0")), 1.0, 0.05);
    EXPECT_NEAR(j["void_ratio"].get<double>() / std::stod(row->at("void_ratio")), 1.0, 0.03);
  }
}

// Between walls: about 10 CPU s.
TEST(ReproductionData, RevPointRerunsToTheCommittedBits) {
  rerun_committed_point("docs/reproduction/rev/summary_psr2.csv", "");
}

// In the periodic cell: about 30 CPU s.
TEST(ReproductionData, RevCellPointRerunsToTheCommittedBits) {
  rerun_committed_point("docs/reproduction/rev_periodic/summary_psr2.csv",
                        "--set sample.boundary=periodic");
}

// `tamp fit` rerun on the committed summaries gives the committed fit.json and fit.md, byte
// for byte: the 2000-sphere grid with its PSR 9 validation, and the representative samples
// between walls and in the cell. A change to the fit, or to what it prints, must regenerate
// them (the commands: docs/reproduction.md).
TEST(ReproductionData, CommittedFitsRerunFromTheCommittedSummaries) {
  const std::string src = TAMP_SOURCE_DIR;
  const std::vector<std::pair<std::string, std::string>> fits = {
      {"docs/reproduction/fit/summary.csv docs/reproduction/psr9/summary.csv", "docs/reproduction"},
      {"docs/reproduction/rev/summary_psr2.csv docs/reproduction/rev/summary_psr3.csv",
       "docs/reproduction/rev"},
      {"docs/reproduction/rev_periodic/summary_psr2.csv docs/reproduction/rev_periodic/summary_psr3.csv",
       "docs/reproduction/rev_periodic"}};
  int k = 0;
  for (const auto& [inputs, committed] : fits) {
    const fs::path out = scratch() / ("fit" + std::to_string(k++)) / "fit.json";
    fs::create_directories(out.parent_path());
    // From the source tree, so that the runs' sources name the committed paths.
    const Result r = tamp::test::run_command("cd " + src + " && " + TAMP_BINARY + " fit " + inputs +
                                             " -o " + out.string());
    ASSERT_EQ(r.status, 0) << r.err;
    EXPECT_EQ(slurp(out), slurp(fs::path(src) / committed / "fit.json")) << committed;
    EXPECT_EQ(slurp(out.parent_path() / "fit.md"), slurp(fs::path(src) / committed / "fit.md"))
        << committed;
  }
}

// Every committed PSR of the representative grid meets issue 25's criteria and coverage, as
// tools/rev_table.py checks them (box / d_max >= 5.8 and box / d50 >= 11.5 prepared,
// unbalanced ratio <= 1e-5, no warning, a quasi-static probe; FC 0-100 % with two walls seeds,
// a third where they differ by more than 5 % in G0, and one periodic seed): exit 0, nothing on
// stderr. A CSV committed short of them fails here.
TEST(ReproductionData, CommittedRevSummariesMeetTheCriteria) {
  const std::string src = TAMP_SOURCE_DIR;
  int psrs = 0;
  for (const auto& e : fs::directory_iterator(fs::path(src) / "docs/reproduction/rev")) {
    const std::string name = e.path().filename().string();
    if (name.rfind("summary_psr", 0) != 0 || e.path().extension() != ".csv") continue;
    const std::string psr = name.substr(11, name.size() - 15);  // summary_psr<P>.csv
    const fs::path cell = fs::path(src) / "docs/reproduction/rev_periodic" / name;
    ASSERT_TRUE(fs::exists(cell)) << cell;
    const Result r = tamp::test::run_command("/usr/bin/python3 " + src + "/tools/rev_table.py " +
                                             e.path().string() + " --psr " + psr + " --periodic " +
                                             cell.string());
    EXPECT_EQ(r.status, 0) << name << ": " << r.err;
    EXPECT_EQ(r.err, "") << name;
    EXPECT_NE(r.out.find("\nwalls: "), std::string::npos) << name << ": " << r.out;
    EXPECT_NE(r.out.find("\nperiodic: "), std::string::npos) << name << ": " << r.out;
    ++psrs;
  }
  EXPECT_GE(psrs, 2);
}
