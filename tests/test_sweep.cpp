// `tamp sweep`: run names, shard partition, bad input, and end to end on a 2 x 2 grid of
// 150-sphere scenes (about a second a run): a sweep killed part-way and rerun, a run interrupted
// by SIGTERM and resumed, --jobs 2 and an MPI sweep with 2 ranks all give the files, manifest, summary and bitwise results of an
// uninterrupted --jobs 1 sweep.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>
#include <string>

#include "cli_util.hpp"
#include <thread>
#include <vector>

#include "runtime/io/result_io.hpp"
#include "runtime/run/run.hpp"
#include "runtime/sweep/sweep.hpp"

namespace fs = std::filesystem;
using namespace tamp;

namespace {
using Result = tamp::test::CliResult;
using tamp::test::scratch;
using tamp::test::read_csv;
using tamp::test::slurp;
Result run(const std::string& args, const std::string& launcher = "") {
  return tamp::test::run_tamp(args, launcher);
}
fs::path write(const std::string& name, const std::string& text) {
  return tamp::test::write_scratch(name, text);
}
long lines(const std::string& s) { return std::count(s.begin(), s.end(), '\n'); }

// The paper's grid (DESIGN.md "Sweep grid (contract)") on the default config: 110 runs.
fs::path paper_grid() {
  return write("paper.toml", "base = \"" + std::string(TAMP_SOURCE_DIR) +
                                 "/configs/default.toml\"\n[set]\n\"sample.particles\" = 4000\n"
                                 "[grid]\n\"sample.psr\" = [2.0, 3.0, 4.45, 6.0, 7.5]\n"
                                 "\"sample.fines_content\" = [0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, "
                                 "0.7, 0.8, 0.9, 1.0]\n\"sample.seed\" = [1, 2]\n");
}

// configs/ci/tiny.toml cut to 150 spheres with loose equilibrium criteria: about 1 s a run.
// Its G0 values mean nothing physically (some are negative); the tests need them reproducible.
const std::string kSmallSet =
    "[set]\n\"sample.particles\" = 150\n\"prepare.relax_steps\" = 200\n"
    "\"prepare.unbalanced_ratio\" = 1.0e-2\n\"prepare.stress_tolerance\" = 1.0e-2\n";
fs::path small_grid() {
  return write("small.toml", "base = \"" + std::string(TAMP_SOURCE_DIR) +
                                 "/configs/ci/tiny.toml\"\n" + kSmallSet +
                                 "[grid]\n\"sample.fines_content\" = [0.2, 0.3]\n"
                                 "\"sample.seed\" = [1, 2]\n");
}
const std::set<std::string> kSmallNames = {"fines_content=0.2_seed=1", "fines_content=0.2_seed=2",
                                           "fines_content=0.3_seed=1", "fines_content=0.3_seed=2"};

std::set<std::string> files_with(const fs::path& dir, const std::string& ending) {
  std::set<std::string> names;
  if (!fs::exists(dir)) return names;
  for (const auto& e : fs::directory_iterator(dir)) {
    const std::string n = e.path().filename().string();
    if (n.size() >= ending.size() &&
        n.compare(n.size() - ending.size(), ending.size(), ending) == 0)
      names.insert(n.substr(0, n.size() - ending.size()));
  }
  return names;
}

// Every run present exactly once, manifest all done, summary rows equal (but for the
// timings), and bitwise equal G0, void ratio and CN_m.
void expect_same_sweep(const fs::path& ref, const fs::path& dir) {
  EXPECT_EQ(files_with(dir, ".h5"), kSmallNames);
  EXPECT_TRUE(files_with(dir, ".failed.json").empty());
  EXPECT_TRUE(files_with(dir, ".tmp").empty());
  EXPECT_FALSE(fs::exists(dir / "summary_partial.csv"));  // summary.csv replaced it
  const auto m = nlohmann::json::parse(slurp(dir / "manifest.json"));
  EXPECT_TRUE(m["summary_partial"].is_null());
  EXPECT_EQ(m["runs_total"], 4);
  EXPECT_EQ(m["runs_done"], 4);
  ASSERT_EQ(m["runs"].size(), 4u);
  for (const auto& r : m["runs"]) {
    EXPECT_EQ(r["status"], "done") << r["name"];
    EXPECT_EQ(r["file"].get<std::string>(), r["name"].get<std::string>() + ".h5");
    EXPECT_TRUE(r["wall_s"].is_number());
    EXPECT_FALSE(r["git_commit"].get<std::string>().empty());
  }
  const auto a = read_csv(ref / "summary.csv"), b = read_csv(dir / "summary.csv");
  ASSERT_EQ(a.size(), 4u);
  ASSERT_EQ(b.size(), 4u);
  for (std::size_t r = 0; r < a.size(); ++r) {
    ASSERT_EQ(a[r].size(), b[r].size());
    EXPECT_TRUE(a[r].count("sample.fines_content") && a[r].count("sample.seed") &&
                a[r].count("G0"));
    for (const auto& [col, cell] : a[r]) {
      if (col.rfind("wall_s", 0) == 0 || col == "cpu_s") continue;
      EXPECT_EQ(b[r].at(col), cell) << "row " << r << " column " << col;
    }
  }
  for (const std::string& name : kSmallNames) {
    const auto ra = result_summary((ref / (name + ".h5")).string());
    const auto rb = result_summary((dir / (name + ".h5")).string());
    for (const char* k : {"G0", "void_ratio", "CN_m"})
      EXPECT_EQ(ra[k].get<double>(), rb[k].get<double>()) << name << " " << k;
  }
}

// The uninterrupted --jobs 1 sweep every other mode is compared with.
fs::path reference_sweep() {
  const fs::path dir = scratch() / "reference";
  const Result r = run("sweep " + small_grid().string() + " -o " + dir.string() + " --jobs 1");
  EXPECT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(read_csv(dir / "summary.csv").size(), 4u);
  return dir;
}

// `tamp sweep GRID -o DIR --jobs 1` in the background, its output to LOG; its pid, or -1.
pid_t start_sweep(const std::string& grid, const fs::path& dir, const fs::path& log) {
  const pid_t pid = ::fork();
  if (pid == 0) {
    const int fd = ::open(log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    ::dup2(fd, 1);
    ::dup2(fd, 2);
    ::execl(TAMP_BINARY, TAMP_BINARY, "sweep", grid.c_str(), "-o", dir.c_str(), "--jobs", "1",
            static_cast<char*>(nullptr));
    ::_exit(127);
  }
  return pid;
}

// The first process whose command line contains TEXT, or -1.
pid_t process_mentioning(const std::string& text) {
  for (const auto& e : fs::directory_iterator("/proc")) {
    const std::string pid = e.path().filename().string();
    if (pid.find_first_not_of("0123456789") != std::string::npos) continue;
    std::string cmd = slurp(e.path() / "cmdline");
    std::replace(cmd.begin(), cmd.end(), '\0', ' ');
    if (cmd.find(text) != std::string::npos) return std::stoi(pid);
  }
  return -1;
}
bool process_mentions(const std::string& text) { return process_mentioning(text) >= 0; }
}  // namespace

TEST(SweepNames, FromVariedKeysSanitisedAndUnique) {
  EXPECT_EQ(
      run_name({{"sample.psr", "7.5"}, {"sample.fines_content", "0.3"}, {"sample.seed", "1"}}),
      "psr=7.5_fines_content=0.3_seed=1");
  EXPECT_EQ(run_name({}), "run");
  EXPECT_EQ(run_name({{"prepare.confining_stress", "200000.0"}}), "confining_stress=200000.0");
  // Two varied keys with one short name keep their sections.
  EXPECT_EQ(
      run_name({{"prepare.max_steps", "10"}, {"probe.max_steps", "20"}, {"sample.seed", "1"}}),
      "prepare.max_steps=10_probe.max_steps=20_seed=1");
  EXPECT_EQ(run_name({{"sample.size_range", "[0.5, 1.5]"}}), "size_range=0.5,1.5");
  EXPECT_EQ(run_name({{"prepare.unbalanced_ratio", "1e-05"}}), "unbalanced_ratio=1e-05");
  // Strings lose their quotes; '/', '_', ' ' and '%' are escaped, so distinct values stay
  // distinct and the name stays one path component.
  EXPECT_EQ(run_name({{"sample.boundary", "\"walls\""}}), "boundary=walls");
  std::set<std::string> names;
  for (const char* v : {"\"a b\"", "\"a_b\"", "\"a%20b\"", "\"a/b\"", "\"a=b\"", "\"ab\""}) {
    const std::string n = run_name({{"sample.packing", v}});
    EXPECT_EQ(n.find('/'), std::string::npos) << n;
    EXPECT_EQ(n.find('_'), std::string::npos) << n;
    names.insert(n);
  }
  EXPECT_EQ(names.size(), 6u);
}

TEST(SweepNames, PaperGridNamesUniqueAndStable) {
  const SweepPlan p = plan_sweep(paper_grid().string(), "");
  ASSERT_EQ(p.runs.size(), 110u);
  EXPECT_EQ(p.dir, (scratch() / "paper").string());  // beside the grid, named like it
  EXPECT_EQ(p.varied_keys,
            (std::vector<std::string>{"sample.psr", "sample.fines_content", "sample.seed"}));
  EXPECT_EQ(p.runs[0].name, "psr=2.0_fines_content=0.0_seed=1");
  EXPECT_EQ(p.runs[109].name, "psr=7.5_fines_content=1.0_seed=2");
  std::set<std::string> names;
  for (const SweepRun& r : p.runs) names.insert(r.name);
  EXPECT_EQ(names.size(), 110u);
  const SweepPlan again = plan_sweep(paper_grid().string(), "elsewhere");
  for (std::size_t i = 0; i < p.runs.size(); ++i) {
    EXPECT_EQ(again.runs[i].name, p.runs[i].name);
    EXPECT_EQ(again.runs[i].config_text, p.runs[i].config_text);
  }
  // The run's config is the base with [set] and its grid point applied.
  const Config c = parse_config(p.runs[23].config_text, "run 23");
  EXPECT_EQ(c.sample.particles, 4000);
  EXPECT_EQ(c.sample.psr, 3.0);
  EXPECT_EQ(c.sample.seed, 2);
}

TEST(SweepNames, RunCommandCarriesThreadsAndOverrides) {
  const SweepPlan p = plan_sweep(paper_grid().string(), "out");
  EXPECT_EQ(fs::path(p.base_path),
            (fs::path(TAMP_SOURCE_DIR) / "configs" / "default.toml").lexically_normal());
  SweepOptions o;
  o.executable = "/opt/tamp";
  o.threads_per_run = 3;
  const std::vector<std::string> expect = {"/opt/tamp",
                                           "run",
                                           p.base_path,
                                           "--resume",
                                           "-o",
                                           "out/psr=3.0_fines_content=0.0_seed=2.h5",
                                           "--threads",
                                           "3",
                                           "--set",
                                           "output.progress=false",
                                           "--set",
                                           "sample.particles=4000",
                                           "--set",
                                           "sample.psr=3.0",
                                           "--set",
                                           "sample.fines_content=0.0",
                                           "--set",
                                           "sample.seed=2"};
  EXPECT_EQ(run_command(p, o, 23), expect);
}

TEST(SweepShard, EveryRunInExactlyOneShard) {
  const SweepPlan p = plan_sweep(paper_grid().string(), "");
  for (int n = 1; n <= 7; ++n) {
    std::vector<int> owners(p.runs.size(), 0);
    std::vector<std::size_t> sizes(n + 1, 0);
    for (int i = 1; i <= n; ++i)
      for (const SweepRun& r : p.runs)
        if (in_shard(r.index, parse_shard(std::to_string(i) + "/" + std::to_string(n))))
          ++owners[r.index], ++sizes[i];
    for (std::size_t r = 0; r < owners.size(); ++r)
      EXPECT_EQ(owners[r], 1) << "run " << r << ", N = " << n;
    const auto [lo, hi] = std::minmax_element(sizes.begin() + 1, sizes.end());
    EXPECT_LE(*hi - *lo, 1u) << "N = " << n;  // round robin: balanced
  }
  const Shard s = parse_shard("2/3");
  EXPECT_EQ(s.index, 2);
  EXPECT_EQ(s.count, 3);
  for (const char* bad : {"0/0", "3/2", "x", "0/2", "1/0", "1/", "/2", "1/2/3", "-1/2", "1/2x", ""})
    EXPECT_THROW(parse_shard(bad), std::runtime_error) << bad;
}

TEST(SweepShard, DryRunListsEachShardsRuns) {
  const std::string grid = paper_grid().string();
  std::vector<std::string> all;
  for (int i = 1; i <= 3; ++i) {
    const Result r = run("sweep " + grid + " --dry-run --shard " + std::to_string(i) + "/3");
    ASSERT_EQ(r.status, 0) << r.err;
    std::istringstream in(r.out);
    std::string line;
    while (std::getline(in, line)) {
      EXPECT_NE(line.find(" pending"), std::string::npos) << line;
      all.push_back(line);
    }
  }
  EXPECT_EQ(all.size(), 110u);
  EXPECT_EQ(std::set<std::string>(all.begin(), all.end()).size(), 110u);
  EXPECT_FALSE(fs::exists(scratch() / "paper"));  // a dry run writes nothing
}

TEST(SweepBadInput, OneLineErrorNonZeroExitNothingWritten) {
  const fs::path out = scratch() / "bad_out";
  const std::string base = "base = \"" + std::string(TAMP_SOURCE_DIR) + "/configs/ci/tiny.toml\"\n";
  struct Case {
    std::string args, expect;
  };
  const fs::path unknown = write("unknown.toml", base + "[grid]\n\"sample.colour\" = [1, 2]\n");
  const fs::path twice = write("twice.toml", base + "[grid]\n\"sample.psr\" = [2.0, 2.00]\n");
  const fs::path no_base =
      write("no_base.toml", "base = \"missing.toml\"\n[grid]\n\"sample.seed\" = [1]\n");
  const std::string good = small_grid().string() + " -o " + out.string();
  for (const Case& c :
       {Case{unknown.string(), "unknown.toml: grid.sample.colour: unknown key"},
        Case{twice.string(), "twice.toml: grid.sample.psr: value 2.0 given twice"},
        Case{no_base.string(), "missing.toml"}, Case{good + " --shard 0/0", "--shard 0/0"},
        Case{good + " --shard 3/2", "--shard 3/2"}, Case{good + " --shard x", "--shard x"},
        Case{good + " --jobs 0", "--jobs 0"},
        Case{good + " --threads-per-run 0", "--threads-per-run 0"}}) {
    const bool has_out = c.args.find(" -o ") != std::string::npos;
    const Result r = run("sweep " + c.args + (has_out ? "" : " -o " + out.string()));
    EXPECT_NE(r.status, 0) << c.args;
    EXPECT_NE(r.err.find(c.expect), std::string::npos) << r.err;
    EXPECT_EQ(lines(r.err), 1) << r.err;
    EXPECT_FALSE(fs::exists(out)) << c.args;
  }
#ifndef TAMP_MPI
  const Result r = run("sweep " + good + " --mpi");
  EXPECT_NE(r.status, 0);
  EXPECT_NE(r.err.find("TAMP_MPI"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(out));
#endif
}

// An output directory that cannot be made or written is refused before any run starts, naming
// it and the OS reason (under a regular file: fails even for root, as the tests may run).
TEST(SweepBadInput, UnwritableDirectoryRefusedBeforeAnyRun) {
  const fs::path file = write("plain_file", "x");
  for (const fs::path& dir : {file / "sweep", file}) {
    const Result r = run("sweep " + small_grid().string() + " -o " + dir.string());
    EXPECT_EQ(r.status, 1) << dir;
    EXPECT_EQ(r.err.rfind("tamp: " + dir.string() + ": cannot create the directory: ", 0), 0u)
        << r.err;
    EXPECT_EQ(lines(r.err), 1) << r.err;
  }
  if (::geteuid() != 0) {
    const fs::path read_only = scratch() / "read_only_sweep";
    fs::create_directories(read_only);
    fs::permissions(read_only, fs::perms::owner_read | fs::perms::owner_exec);
    const Result r = run("sweep " + small_grid().string() + " -o " + read_only.string());
    fs::permissions(read_only, fs::perms::owner_all);
    EXPECT_EQ(r.status, 1);
    EXPECT_NE(r.err.find(read_only.string() + ": Permission denied"), std::string::npos) << r.err;
    EXPECT_EQ(lines(r.err), 1) << r.err;
    EXPECT_TRUE(fs::is_empty(read_only));
  }
}

TEST(SweepRun, KilledPartWayThenRerunEqualsUninterrupted) {
  const fs::path ref = reference_sweep();
  const fs::path dir = scratch() / "killed";
  const std::string grid = small_grid().string();
  const pid_t pid = start_sweep(grid, dir, scratch() / "killed.log");
  ASSERT_GT(pid, 0);
  // Kill it once a run is finished and the next one is in flight (its log exists).
  const auto in_flight = [&] {
    const std::size_t done = files_with(dir, ".h5").size();
    return done >= 1 && files_with(dir, ".log").size() > done;
  };
  const auto t0 = std::chrono::steady_clock::now();
  while (!in_flight() && std::chrono::steady_clock::now() - t0 < std::chrono::seconds(120))
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  ASSERT_EQ(::kill(pid, SIGKILL), 0);
  int status = 0;
  ::waitpid(pid, &status, 0);
  ASSERT_TRUE(WIFSIGNALED(status)) << "the sweep ended before it was killed";
  const std::set<std::string> before = files_with(dir, ".h5");
  ASSERT_GE(before.size(), 1u);
  ASSERT_LT(before.size(), 4u);
  std::map<std::string, fs::file_time_type> stamps;
  for (const std::string& n : before) stamps[n] = fs::last_write_time(dir / (n + ".h5"));
  // The run in flight died with the sweep (no orphan goes on writing into the directory).
  const auto t1 = std::chrono::steady_clock::now();
  while (process_mentions(dir.string()) &&
         std::chrono::steady_clock::now() - t1 < std::chrono::milliseconds(500))
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  EXPECT_FALSE(process_mentions(dir.string()));
  EXPECT_FALSE(fs::exists(dir / "summary.csv"));
  const auto m = nlohmann::json::parse(slurp(dir / "manifest.json"));
  EXPECT_LE(m["runs_done"].get<std::size_t>(), before.size());

  const Result r = run("sweep " + grid + " -o " + dir.string() + " --jobs 1");
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.err.find(std::to_string(4 - before.size()) + " runs to do"), std::string::npos)
      << r.err;
  for (const auto& [n, t] : stamps)
    EXPECT_EQ(fs::last_write_time(dir / (n + ".h5")), t) << n << " was rerun";
  expect_same_sweep(ref, dir);

  // A finished sweep reruns nothing.
  const Result again = run("sweep " + grid + " -o " + dir.string());
  ASSERT_EQ(again.status, 0) << again.err;
  EXPECT_NE(again.err.find("0 runs to do"), std::string::npos) << again.err;
  expect_same_sweep(ref, dir);
}

// SIGTERM to a run in flight: it checkpoints and exits 75, the sweep records it as interrupted
// and goes on; the rerun resumes it from the checkpoint, bitwise like an uninterrupted sweep.
TEST(SweepRun, InterruptedRunRecordedThenResumed) {
  const fs::path ref = reference_sweep();
  const fs::path dir = scratch() / "interrupted";
  const std::string grid = small_grid().string();
  const std::string name = "fines_content=0.2_seed=1";  // run 0, the first to start
  const pid_t pid = start_sweep(grid, dir, scratch() / "interrupted.log");
  ASSERT_GT(pid, 0);
  // Once the run has its signal handler (it has said it starts from the beginning).
  const auto t0 = std::chrono::steady_clock::now();
  while (slurp(dir / (name + ".log")).find("starting from the beginning") == std::string::npos &&
         std::chrono::steady_clock::now() - t0 < std::chrono::seconds(120))
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  const pid_t child = process_mentioning((dir / (name + ".h5")).string());
  ASSERT_GT(child, 0);
  ASSERT_EQ(::kill(child, SIGTERM), 0);
  int status = 0;
  ::waitpid(pid, &status, 0);
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 1) << slurp(scratch() / "interrupted.log");
  EXPECT_NE(slurp(scratch() / "interrupted.log").find(name + ": INTERRUPTED (exit 75)"),
            std::string::npos)
      << slurp(scratch() / "interrupted.log");
  EXPECT_FALSE(fs::exists(dir / (name + ".h5")));
  EXPECT_TRUE(fs::exists(dir / (name + ".ckpt")));
  auto m = nlohmann::json::parse(slurp(dir / "manifest.json"));
  EXPECT_EQ(m["runs_done"], 3);
  EXPECT_EQ(m["runs_interrupted"], 1);
  EXPECT_EQ(m["runs_failed"], 0);
  EXPECT_EQ(m["runs"][0]["status"], "interrupted");
  const Result dry = run("sweep " + grid + " -o " + dir.string() + " --dry-run");
  EXPECT_NE(dry.out.find("0 " + name + " interrupted\n"), std::string::npos) << dry.out;

  const Result r = run("sweep " + grid + " -o " + dir.string() + " --jobs 1");
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.err.find("1 runs to do"), std::string::npos) << r.err;
  const std::string log = slurp(dir / (name + ".log"));
  EXPECT_NE(log.find("tamp: resuming " + (dir / (name + ".ckpt")).string()), std::string::npos)
      << log;
  EXPECT_FALSE(fs::exists(dir / (name + ".ckpt")));  // consumed
  expect_same_sweep(ref, dir);
}

// Files whose names start with PREFIX (the per-process temporaries NAME.tmp.PID).
std::set<std::string> files_starting(const fs::path& dir, const std::string& prefix) {
  std::set<std::string> names;
  for (const auto& e : fs::directory_iterator(dir))
    if (e.path().filename().string().rfind(prefix, 0) == 0) names.insert(e.path().filename());
  return names;
}

// A file of a sweep that cannot be written, as on a full disk: the small sweep runs into DIR,
// and once `ready` holds, DIR/FILE.tmp.PID (FILE's temporary, named after the sweep's pid) is
// taken by a directory. Returns the sweep's log once it has ended with exit status 1 and one
// last line naming FILE and the OS reason; `warned`: that line came as a warning before.
// Then, with room again, the rerun must run nothing and leave the files of an uninterrupted
// sweep.
std::string sweep_with_blocked_file(const fs::path& dir, const std::string& file, bool warned,
                                    const std::function<bool()>& ready) {
  const fs::path ref = reference_sweep(), log = dir.string() + ".log";
  const std::string grid = small_grid().string();
  fs::create_directories(dir);
  const pid_t pid = start_sweep(grid, dir, log);
  EXPECT_GT(pid, 0);
  const auto t0 = std::chrono::steady_clock::now();
  while (!ready() && std::chrono::steady_clock::now() - t0 < std::chrono::seconds(120))
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  const fs::path blocked = dir / (file + ".tmp." + std::to_string(pid));
  fs::create_directories(blocked);
  std::ofstream(blocked / "keep") << "x";  // not empty: remove() leaves it
  int status = 0;
  ::waitpid(pid, &status, 0);
  const std::string err = slurp(log);
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 1) << err;
  const std::string why =
      (dir / file).string() + ": cannot create " + blocked.string() + ": Is a directory\n";
  EXPECT_EQ(err.substr(err.rfind('\n', err.size() - 2) + 1), "tamp: " + why) << err;
  EXPECT_EQ(err.find("tamp sweep: warning: " + why) != std::string::npos, warned) << err;
  EXPECT_NO_THROW(nlohmann::json::parse(slurp(dir / "manifest.json")));
  // The summary is written before the manifest, and only whole.
  EXPECT_EQ(fs::exists(dir / "summary.csv"), file != "summary.csv");
  fs::remove_all(blocked);
  EXPECT_EQ(files_starting(dir, file + ".tmp"), std::set<std::string>{});
  const std::string kept = slurp(dir / "manifest.json");

  const Result r = run("sweep " + grid + " -o " + dir.string());
  EXPECT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.err.find("0 runs to do"), std::string::npos) << r.err;
  expect_same_sweep(ref, dir);
  return kept;
}

// The manifest cannot be written part-way (after the first run): each update says so in a
// warning and the runs go on; the sweep's last update fails.
TEST(SweepFullDisk, ManifestNotWrittenPartWayRunsGoOnAndTheRerunWritesIt) {
  const fs::path dir = scratch() / "manifest_blocked";
  sweep_with_blocked_file(dir, "manifest.json", true, [&] { return !files_with(dir, ".h5").empty(); });
}

// summary.csv cannot be written once every run is done: the manifest, written after it, says
// the runs are done and names no summary.
TEST(SweepFullDisk, SummaryNotWrittenIsAnErrorAndTheRerunWritesIt) {
  const fs::path dir = scratch() / "summary_blocked";
  const auto m = nlohmann::json::parse(
      sweep_with_blocked_file(dir, "summary.csv", true, [] { return true; }));
  EXPECT_EQ(m["runs_done"], 4);
  EXPECT_TRUE(m["summary"].is_null());
}

TEST(SweepRun, TwoJobsEqualOneJob) {
  const fs::path ref = reference_sweep();
  const fs::path dir = scratch() / "jobs2";
  const Result r = run("sweep " + small_grid().string() + " -o " + dir.string() + " --jobs 2");
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '['), 4) << r.err;  // one line per run
  expect_same_sweep(ref, dir);
}

// Two shards at once into one directory, as two Slurm array tasks would: the last to finish
// leaves the complete manifest and summary behind.
TEST(SweepRun, TwoShardsAtOnceEqualOneJob) {
  const fs::path ref = reference_sweep();
  const fs::path dir = scratch() / "shards";
  const std::string sweep = std::string(TAMP_BINARY) + " sweep " + small_grid().string() + " -o " +
                            dir.string() + " --shard ";
  const std::string cmd =
      "(" + sweep + "1/2 & " + sweep + "2/2 & wait) 2>" + (scratch() / "shards.log").string();
  ASSERT_EQ(std::system(cmd.c_str()), 0) << slurp(scratch() / "shards.log");
  expect_same_sweep(ref, dir);
}

TEST(SweepRun, MpiTwoRanksEqualOneJob) {
#ifndef TAMP_MPIEXEC
  GTEST_SKIP() << "built without TAMP_MPI";
#else
  const fs::path ref = reference_sweep();
  const fs::path dir = scratch() / "mpi";
  const Result r = run("sweep " + small_grid().string() + " -o " + dir.string(),
                       std::string(TAMP_MPIEXEC) + " --allow-run-as-root --oversubscribe -np 2 ");
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.err.find("over 2 MPI ranks"), std::string::npos) << r.err;
  expect_same_sweep(ref, dir);
#endif
}

// A step budget is no part of a run's identity: rerun with a larger prepare.max_steps, a sweep
// keeps every run that finished within the old one and runs only the failed ones, to the
// results of a sweep that had the larger budget from the start; a budget below a finished
// run's steps is refused in one line (that result is not what this sweep would make).
TEST(SweepRun, LargerStepBudgetKeepsWhatFinished) {
  const fs::path ref = reference_sweep();
  std::vector<long> steps;
  for (const std::string& name : kSmallNames)
    steps.push_back(result_summary((ref / (name + ".h5")).string())["steps_compress"].get<long>());
  std::sort(steps.begin(), steps.end());
  ASSERT_LT(steps.front(), steps.back()) << "the runs need different step counts";
  const auto grid = [](long budget) {
    return write("budget" + std::to_string(budget) + ".toml",
                 "base = \"" + std::string(TAMP_SOURCE_DIR) + "/configs/ci/tiny.toml\"\n" +
                     kSmallSet + "\"prepare.max_steps\" = " + std::to_string(budget) + "\n" +
                     "[grid]\n\"sample.fines_content\" = [0.2, 0.3]\n\"sample.seed\" = [1, 2]\n")
        .string();
  };
  // The shortest run finishes within a budget of its own steps; the longest does not.
  const fs::path dir = scratch() / "budget";
  Result r = run("sweep " + grid(steps.front()) + " -o " + dir.string());
  EXPECT_EQ(r.status, 1) << r.err;
  const std::set<std::string> kept = files_with(dir, ".h5"), failed = files_with(dir, ".failed.json");
  ASSERT_FALSE(kept.empty());
  ASSERT_FALSE(failed.empty());
  EXPECT_EQ(kept.size() + failed.size(), 4u);
  std::map<std::string, fs::file_time_type> stamps;
  for (const std::string& n : kept) stamps[n] = fs::last_write_time(dir / (n + ".h5"));

  r = run("sweep " + small_grid().string() + " -o " + dir.string());
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.err.find(std::to_string(failed.size()) + " runs to do"), std::string::npos) << r.err;
  for (const auto& [n, t] : stamps)
    EXPECT_EQ(fs::last_write_time(dir / (n + ".h5")), t) << n << " was rerun";
  expect_same_sweep(ref, dir);

  const long below = steps.front() - 1;
  r = run("sweep " + grid(below) + " -o " + dir.string());
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find("took more steps than this sweep allows: steps_compress = "),
            std::string::npos)
      << r.err;
  EXPECT_NE(r.err.find(" > prepare.max_steps = " + std::to_string(below) + "; "),
            std::string::npos)
      << r.err;
  EXPECT_EQ(lines(r.err), 1) << r.err;
  for (const auto& [n, t] : stamps) EXPECT_EQ(fs::last_write_time(dir / (n + ".h5")), t) << n;
}

TEST(SweepRun, FailedRunRecordedAndRetriedOthersKept) {
  const std::string base = "base = \"" + std::string(TAMP_SOURCE_DIR) + "/configs/ci/tiny.toml\"\n";
  // 10 steps cannot compress the sample: that run fails with the time-out error.
  const std::string grid_text =
      base + kSmallSet + "[grid]\n\"prepare.max_steps\" = [10, 2000000]\n";
  const fs::path grid = write("fail.toml", grid_text);
  const fs::path dir = scratch() / "fail";
  Result r = run("sweep " + grid.string() + " -o " + dir.string());
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find("tamp: sweep: 1 runs failed"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("max_steps=10: FAILED (exit 1)"), std::string::npos) << r.err;
  EXPECT_EQ(files_with(dir, ".h5"), std::set<std::string>{"max_steps=2000000"});
  EXPECT_EQ(files_with(dir, ".failed.json"), std::set<std::string>{"max_steps=10"});
  EXPECT_FALSE(fs::exists(dir / "summary.csv"));
  // The run that finished is in the partial summary, the failed one is not.
  const auto partial = read_csv(dir / "summary_partial.csv");
  ASSERT_EQ(partial.size(), 1u);
  EXPECT_EQ(partial[0].at("prepare.max_steps"), "2000000");
  EXPECT_FALSE(partial[0].at("G0").empty());
  EXPECT_NE(r.err.find("summary_partial.csv has the runs done"), std::string::npos) << r.err;
  auto m = nlohmann::json::parse(slurp(dir / "manifest.json"));
  EXPECT_EQ(m["summary_partial"], "summary_partial.csv");
  EXPECT_TRUE(m["summary"].is_null());
  EXPECT_EQ(m["runs_failed"], 1);
  EXPECT_EQ(m["runs"][0]["status"], "failed");
  EXPECT_NE(m["runs"][0]["error"].get<std::string>().find("max_steps"), std::string::npos)
      << m["runs"][0]["error"];
  EXPECT_EQ(m["runs"][1]["status"], "done");
  const auto kept = fs::last_write_time(dir / "max_steps=2000000.h5");

  // A rerun retries the failed run only.
  r = run("sweep " + grid.string() + " -o " + dir.string());
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find("1 runs to do"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("max_steps=10: FAILED"), std::string::npos) << r.err;
  EXPECT_EQ(fs::last_write_time(dir / "max_steps=2000000.h5"), kept);

  // A result made with another config is never silently reused: one line naming the key.
  const fs::path other = write("other.toml", base + kSmallSet + "\"sample.seed\" = 7\n" +
                                                 "[grid]\n\"prepare.max_steps\" = [10, 2000000]\n");
  r = run("sweep " + other.string() + " -o " + dir.string());
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(
      r.err.find("max_steps=2000000.h5: made with another config: sample.seed (3 vs 7) (file vs"),
      std::string::npos)
      << r.err;
  EXPECT_EQ(lines(r.err), 1) << r.err;
  EXPECT_EQ(fs::last_write_time(dir / "max_steps=2000000.h5"), kept);
}

// [more_seeds]: a seed run at a point only where its [grid] seeds' G0 spread.
TEST(SweepMoreSeeds, SpreadOfTheSeedsG0) {
  EXPECT_EQ(seed_spread({200e6, 210e6}), 10e6 / 205e6);
  EXPECT_EQ(seed_spread({210e6, 200e6, 205e6}), 10e6 / 205e6);
  EXPECT_EQ(seed_spread({-1.0, 3.0}), 4.0);  // |mean|: tiny test samples can give G0 < 0
  EXPECT_EQ(seed_spread({5.0, 5.0}), 0.0);
  EXPECT_TRUE(std::isinf(seed_spread({1.0, -1.0})));  // mean 0: cannot tell
  EXPECT_TRUE(std::isinf(seed_spread({1.0, std::nan("")})));
}

TEST(SweepMoreSeeds, EachPointGetsItsSeedsAfterTheGridsRuns) {
  const fs::path grid = write("paper_more.toml", slurp(paper_grid()) +
                                                     "[more_seeds]\n\"sample.seed\" = [3, 4]\n"
                                                     "g0_spread = 0.05\n");
  const SweepPlan p = plan_sweep(grid.string(), "");
  const SweepPlan plain = plan_sweep(paper_grid().string(), "");
  ASSERT_EQ(p.runs.size(), 110u + 55u * 2u);
  EXPECT_EQ(p.g0_spread, 0.05);
  for (std::size_t i = 0; i < 110; ++i) {  // the [grid]'s runs are unchanged
    EXPECT_EQ(p.runs[i].name, plain.runs[i].name);
    EXPECT_EQ(p.runs[i].config_text, plain.runs[i].config_text);
    EXPECT_TRUE(p.runs[i].point_seeds.empty());
  }
  EXPECT_EQ(p.runs[110].name, "psr=2.0_fines_content=0.0_seed=3");
  EXPECT_EQ(p.runs[111].name, "psr=2.0_fines_content=0.0_seed=4");
  EXPECT_EQ(p.runs[112].name, "psr=2.0_fines_content=0.1_seed=3");
  EXPECT_EQ(p.runs[110].point_seeds, (std::vector<std::size_t>{0, 1}));
  EXPECT_EQ(p.runs[112].point_seeds, (std::vector<std::size_t>{2, 3}));
  std::set<std::string> names;
  for (const SweepRun& r : p.runs) {
    EXPECT_EQ(r.index, static_cast<std::size_t>(&r - p.runs.data()));
    names.insert(r.name);
  }
  EXPECT_EQ(names.size(), p.runs.size());
  for (std::size_t i = 110; i < p.runs.size(); ++i) {
    // Its point's config with another seed.
    const Config c = parse_config(p.runs[i].config_text, "run");
    const Config s = parse_config(p.runs[p.runs[i].point_seeds[0]].config_text, "seed");
    EXPECT_EQ(differing_keys(c, s),
              (std::vector<std::string>{"sample.seed (" + std::to_string(c.sample.seed) +
                                        " vs 1)"}));
    EXPECT_EQ(c.sample.seed, i % 2 == 0 ? 3 : 4);
  }
  // Nothing run yet: the [more_seeds] runs wait for their points' seeds.
  const Result dry = run("sweep " + grid.string() + " --dry-run");
  ASSERT_EQ(dry.status, 0) << dry.err;
  EXPECT_NE(dry.out.find("\n110 psr=2.0_fines_content=0.0_seed=3 waiting\n"), std::string::npos);
  EXPECT_NE(dry.out.find("\n109 psr=7.5_fines_content=1.0_seed=2 pending\n"), std::string::npos);
  EXPECT_EQ(lines(dry.out), 220);
}

namespace {
fs::path more_seeds_grid(const std::string& name, double g0_spread) {
  char spread[64];
  std::snprintf(spread, sizeof spread, "%.17g", g0_spread);
  return write(name, slurp(small_grid()) + "[more_seeds]\n\"sample.seed\" = [3]\ng0_spread = " +
                         spread + "\n");
}
double g0_of(const fs::path& h5) { return result_summary(h5.string())["G0"].get<double>(); }
std::string status_of(const nlohmann::json& manifest, const std::string& name) {
  for (const auto& r : manifest["runs"])
    if (r["name"] == name) return r["status"];
  return "absent";
}
}  // namespace

// The spread threshold decides per point from the results on disk: above both points' spreads
// nothing more runs and the [grid]'s runs make the summary; between them only the point with the
// larger spread gets seed 3; below both, both do. Finished runs are never rerun.
TEST(SweepMoreSeeds, SeedThreeRunsWhereTheTwoSeedsDiffer) {
  const fs::path ref = reference_sweep();
  const auto spread = [&](const std::string& fc) {
    return seed_spread({g0_of(ref / ("fines_content=" + fc + "_seed=1.h5")),
                        g0_of(ref / ("fines_content=" + fc + "_seed=2.h5"))});
  };
  const double s2 = spread("0.2"), s3 = spread("0.3");
  ASSERT_NE(s2, s3);
  ASSERT_GT(std::min(s2, s3), 1e-6);
  const std::string wide = s2 > s3 ? "0.2" : "0.3", narrow = s2 > s3 ? "0.3" : "0.2";
  const fs::path dir = scratch() / "more_seeds";
  fs::create_directories(dir);
  for (const std::string& n : kSmallNames) fs::copy_file(ref / (n + ".h5"), dir / (n + ".h5"));

  Result r = run("sweep " + more_seeds_grid("above.toml", 2 * std::max(s2, s3)).string() + " -o " +
                 dir.string());
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.err.find("0 runs to do"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("4 of 4 runs done (2 [more_seeds] runs not needed, 0 waiting"),
            std::string::npos)
      << r.err;
  auto m = nlohmann::json::parse(slurp(dir / "manifest.json"));
  EXPECT_EQ(m["runs_total"], 6);
  EXPECT_EQ(m["runs_not_needed"], 2);
  EXPECT_EQ(m["summary"], "summary.csv");
  EXPECT_EQ(status_of(m, "fines_content=0.2_seed=3"), "not_needed");
  EXPECT_EQ(m["runs"][4]["point_seeds"], nlohmann::json::array({0, 1}));
  EXPECT_EQ(read_csv(dir / "summary.csv").size(), 4u);

  r = run("sweep " + more_seeds_grid("between.toml", 0.5 * (s2 + s3)).string() + " -o " +
          dir.string());
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.err.find("1 runs to do"), std::string::npos) << r.err;
  const std::string third = "fines_content=" + wide + "_seed=3";
  std::set<std::string> expect = kSmallNames;
  expect.insert(third);
  EXPECT_EQ(files_with(dir, ".h5"), expect);
  EXPECT_EQ(parse_config(read_result((dir / (third + ".h5")).string(), false).config_text, "f")
                .sample.seed,
            3);
  m = nlohmann::json::parse(slurp(dir / "manifest.json"));
  EXPECT_EQ(status_of(m, third), "done");
  EXPECT_EQ(status_of(m, "fines_content=" + narrow + "_seed=3"), "not_needed");
  auto rows = read_csv(dir / "summary.csv");
  ASSERT_EQ(rows.size(), 5u);
  EXPECT_EQ(rows[4].at("sample.seed"), "3");
  EXPECT_EQ(rows[4].at("sample.fines_content"), wide);
  const auto kept = fs::last_write_time(dir / (third + ".h5"));

  r = run("sweep " + more_seeds_grid("below.toml", 0.5 * std::min(s2, s3)).string() + " -o " +
          dir.string());
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.err.find("1 runs to do"), std::string::npos) << r.err;
  EXPECT_EQ(files_with(dir, ".h5").size(), 6u);
  EXPECT_EQ(fs::last_write_time(dir / (third + ".h5")), kept);
  EXPECT_EQ(read_csv(dir / "summary.csv").size(), 6u);
  EXPECT_EQ(nlohmann::json::parse(slurp(dir / "manifest.json"))["runs_not_needed"], 0);
}

// A point's seed 3 runs as soon as its seeds are in, before the next point's runs; the count in
// the status lines grows as seeds become needed; MPI ranks that find nothing to do wait for the
// runs in flight and get the seeds they make needed, to the same results.
TEST(SweepMoreSeeds, SeedThreeFollowsItsPointAndMpiRunsTheSame) {
  const std::string grid = more_seeds_grid("always.toml", 1e-12).string();
  const fs::path dir = scratch() / "more_seeds_order";
  const Result r = run("sweep " + grid + " -o " + dir.string() + " --jobs 1");
  ASSERT_EQ(r.status, 0) << r.err;
  std::vector<std::string> order;
  std::istringstream in(r.err);
  for (std::string line; std::getline(in, line);)
    if (const auto b = line.find("] "); line.find("tamp sweep: [") == 0 && b != std::string::npos)
      order.push_back(line.substr(13, line.find(':', b) - 13));
  EXPECT_EQ(order, (std::vector<std::string>{
                       "1/4] fines_content=0.2_seed=1", "2/5] fines_content=0.2_seed=2",
                       "3/5] fines_content=0.2_seed=3", "4/5] fines_content=0.3_seed=1",
                       "5/6] fines_content=0.3_seed=2", "6/6] fines_content=0.3_seed=3"}))
      << r.err;
  EXPECT_EQ(read_csv(dir / "summary.csv").size(), 6u);
#ifdef TAMP_MPIEXEC
  const fs::path mpi = scratch() / "more_seeds_mpi";
  const Result m = run("sweep " + grid + " -o " + mpi.string(),
                       std::string(TAMP_MPIEXEC) + " --allow-run-as-root --oversubscribe -np 2 ");
  ASSERT_EQ(m.status, 0) << m.err;
  ASSERT_EQ(files_with(mpi, ".h5"), files_with(dir, ".h5"));
  for (const std::string& n : files_with(dir, ".h5"))
    EXPECT_EQ(g0_of(mpi / (n + ".h5")), g0_of(dir / (n + ".h5"))) << n;
  EXPECT_EQ(read_csv(mpi / "summary.csv").size(), 6u);
#endif
}
