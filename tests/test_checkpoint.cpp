// Checkpoint, resume and crash safety (docs/reliability.md): a run stopped at a step boundary
// in any stage and resumed gives bitwise the result of the uninterrupted run; SIGTERM writes a
// checkpoint and a second SIGINT kills at once, leaving the last checkpoint valid; a checkpoint
// of another commit is resumed with a warning and one of another format refused; SIGKILL at any
// moment leaves no result or a complete one, and a checkpoint that loads and resumes to the same
// result; damaged files give one-line errors.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "scratch_dir.hpp"
#include "runtime/io/checkpoint.hpp"
#include "runtime/io/config.hpp"
#include "runtime/io/result_io.hpp"
#include "runtime/run/run.hpp"

namespace fs = std::filesystem;
using tamp::ResultData;

namespace {

fs::path scratch() {
  static const fs::path d = tamp::test::unique_temp_dir("tamp_ckpt");
  return d;
}

fs::path fresh_dir(const std::string& name) {
  const fs::path d = scratch() / name;
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

// 100 spheres from a dense cloud, loose equilibrium criteria: every stage is short (FIRE about
// 30 000 steps in all, 0.4 s; dynamic about 95 000, 1.1 s; in a periodic cell about 27 000
// and 140 000).
std::string scene_toml(const std::string& method, const std::string& boundary = "walls") {
  return "[sample]\nfines_content = 0.30\npsr = 2.0\nparticles = 100\nseed = 3\n"
         "initial_solid_fraction = 0.55\nboundary = \"" + boundary + "\"\n"
         "[prepare]\nrelax_steps = 400\nunbalanced_ratio = 1.0e-3\nstress_tolerance = 1.0e-2\n"
         "method = \"" + method + "\"\n"
         "[output]\nprogress = false\nhistory_interval = 50\n";
}

fs::path write_config(const fs::path& dir, const std::string& method,
                      const std::string& boundary = "walls") {
  const fs::path p = dir / ("scene_" + method + "_" + boundary + ".toml");
  std::ofstream(p) << scene_toml(method, boundary);
  return p;
}

std::string slurp(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}

template <class T>
bool same_bits(const std::vector<T>& a, const std::vector<T>& b) {
  return a.size() == b.size() && (a.empty() || std::memcmp(a.data(), b.data(), a.size() * sizeof(T)) == 0);
}

// Bitwise equality of two result files, except wall-clock and CPU times and the thread count.
void expect_same_result(const ResultData& a, const ResultData& b, const std::string& what) {
  EXPECT_EQ(a.config_text, b.config_text) << what;
  ASSERT_EQ(a.scalars.size(), b.scalars.size()) << what;
  for (std::size_t k = 0; k < a.scalars.size(); ++k) {
    const auto& [name, va] = a.scalars[k];
    ASSERT_EQ(name, b.scalars[k].first) << what;
    if (name.rfind("wall_s", 0) == 0 || name == "cpu_s" || name == "threads") continue;
    EXPECT_EQ(std::memcmp(&va, &b.scalars[k].second, sizeof va), 0)
        << what << ": /results " << name << " " << va << " vs " << b.scalars[k].second;
  }
  EXPECT_EQ(a.strings, b.strings) << what;
  EXPECT_TRUE(same_bits(a.x, b.x) && same_bits(a.y, b.y) && same_bits(a.z, b.z)) << what;
  EXPECT_TRUE(same_bits(a.radius, b.radius) && same_bits(a.fraction, b.fraction)) << what;
  EXPECT_TRUE(same_bits(a.ci, b.ci) && same_bits(a.cj, b.cj)) << what;
  EXPECT_TRUE(same_bits(a.normal_force, b.normal_force)) << what;
  EXPECT_TRUE(same_bits(a.tangential_force, b.tangential_force)) << what;
  ASSERT_EQ(a.history.size(), b.history.size()) << what;
  for (std::size_t c = 0; c < a.history.size(); ++c)
    EXPECT_TRUE(same_bits(a.history[c].second, b.history[c].second))
        << what << ": /history/" << a.history[c].first;
  ASSERT_EQ(a.psd.size(), b.psd.size()) << what;
  for (std::size_t c = 0; c < a.psd.size(); ++c)
    EXPECT_TRUE(same_bits(a.psd[c].second, b.psd[c].second)) << what;
}

double scalar(const ResultData& r, const std::string& name) {
  for (const auto& [k, v] : r.scalars)
    if (k == name) return v;
  ADD_FAILURE() << "no /results " << name;
  return 0.0;
}

// `tamp ARGS` as a child process, stdout and stderr to files in dir. With file_size > 0, under
// RLIMIT_FSIZE of that many bytes and with SIGXFSZ ignored: a write past it fails with EFBIG
// ("File too large"), as one on a full disk fails with ENOSPC, whoever runs the test.
pid_t spawn(const std::vector<std::string>& args, const fs::path& dir, rlim_t file_size = 0) {
  std::vector<std::string> all = {TAMP_BINARY};
  all.insert(all.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (std::string& a : all) argv.push_back(a.data());
  argv.push_back(nullptr);
  const std::string out = (dir / "stdout").string(), err = (dir / "stderr").string();
  std::fflush(nullptr);  // else the child's freopen writes out the parent's buffered output
  const pid_t pid = ::fork();
  if (pid == 0) {
    if (!std::freopen(out.c_str(), "w", stdout) || !std::freopen(err.c_str(), "w", stderr)) ::_exit(126);
    if (file_size > 0) {
      const rlimit limit{file_size, file_size};
      if (::setrlimit(RLIMIT_FSIZE, &limit) != 0 || std::signal(SIGXFSZ, SIG_IGN) == SIG_ERR)
        ::_exit(125);
    }
    ::execv(argv[0], argv.data());
    ::_exit(127);
  }
  return pid;
}

// Exit status, or 128 + signal when killed.
int wait_for(pid_t pid) {
  int st = 0;
  ::waitpid(pid, &st, 0);
  return WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
}

int tamp_cli(const std::vector<std::string>& args, const fs::path& dir) {
  return wait_for(spawn(args, dir));
}

std::vector<std::string> run_args(const fs::path& config, const fs::path& out,
                                  std::vector<std::string> extra = {}) {
  std::vector<std::string> a = {"run", config.string(), "-o", out.string(), "--threads", "1"};
  a.insert(a.end(), extra.begin(), extra.end());
  return a;
}

}  // namespace

// ---- the checkpoint file ----------------------------------------------------------------------

TEST(StateIO, RoundTripsEveryRecordKindAndRefusesDamage) {
  const fs::path dir = fresh_dir("stateio");
  const std::string path = (dir / "a.ckpt").string();
  double d = -1.25e-7;
  long l = -42;
  bool b = true;
  std::array<double, 3> arr{1.0, 2.0, 3.0};
  std::vector<double> v{0.1, 0.2};
  std::vector<std::int32_t> empty;
  std::string text = "[sample]\npsr = 2.0\n";
  {
    tamp::StateIO a;
    EXPECT_TRUE(a.saving());
    a("d", d), a("l", l), a("b", b), a("arr", arr), a("v", v), a("empty", empty), a("text", text);
    a.write(path);
  }
  EXPECT_FALSE(fs::exists(path + ".tmp"));
  double d2 = 0;
  long l2 = 0;
  bool b2 = false;
  std::array<double, 3> arr2{};
  std::vector<double> v2{9.0, 9.0, 9.0};
  std::vector<std::int32_t> empty2{7};
  std::string text2;
  tamp::StateIO r = tamp::StateIO::load(path);
  EXPECT_FALSE(r.saving());
  r("d", d2), r("l", l2), r("b", b2), r("arr", arr2), r("v", v2), r("empty", empty2), r("text", text2);
  EXPECT_EQ(std::memcmp(&d, &d2, sizeof d), 0);
  EXPECT_EQ(l2, l);
  EXPECT_EQ(b2, b);
  EXPECT_EQ(arr2, arr);
  EXPECT_EQ(v2, v);
  EXPECT_TRUE(empty2.empty());
  EXPECT_EQ(text2, text);
  // Records are checked by name, element size and count.
  EXPECT_THROW(r("missing", d2), std::runtime_error);
  EXPECT_THROW(r("v", l2), std::runtime_error);    // two values into one
  std::int32_t i32 = 0;
  EXPECT_THROW(r("l", i32), std::runtime_error);   // 8-byte record into 4 bytes

  // Truncated, flipped anywhere, not a checkpoint: one-line errors naming the file.
  const std::string image = slurp(path);
  const auto expect_refused = [&](const std::string& bytes, const std::string& expect) {
    std::ofstream(dir / "bad.ckpt", std::ios::binary) << bytes;
    try {
      tamp::StateIO::load((dir / "bad.ckpt").string());
      ADD_FAILURE() << "accepted a damaged checkpoint (" << expect << ")";
    } catch (const std::runtime_error& e) {
      const std::string m = e.what();
      EXPECT_NE(m.find("bad.ckpt"), std::string::npos) << m;
      EXPECT_NE(m.find(expect), std::string::npos) << m;
      EXPECT_EQ(m.find('\n'), std::string::npos) << m;
    }
  };
  for (std::size_t cut : {image.size() - 1, image.size() / 2, std::size_t{20}})
    expect_refused(image.substr(0, cut), cut < 24 ? "not a tamp checkpoint" : "damaged");
  for (std::size_t at = 8; at < image.size(); at += 7) {
    std::string flipped = image;
    flipped[at] ^= 0x10;
    expect_refused(flipped, "damaged");
  }
  expect_refused("", "not a tamp checkpoint");
  EXPECT_THROW(tamp::StateIO::load((dir / "absent.ckpt").string()), std::runtime_error);
}

TEST(StateIO, CheckpointPathSitsBesideTheResult) {
  EXPECT_EQ(tamp::checkpoint_path("runs/a.h5"), "runs/a.ckpt");
  EXPECT_EQ(tamp::checkpoint_path("b"), "b.ckpt");
}

TEST(StateIO, CheckpointKeysAreValidatedAndDifferencesNamed) {
  EXPECT_THROW(tamp::parse_config("[output]\ncheckpoint_interval = -1.0\n", "c.toml"),
               tamp::ConfigError);
  EXPECT_THROW(tamp::parse_config("[output]\ncheckpoint_steps = 2.5\n", "c.toml"),
               tamp::ConfigError);
  const tamp::Config a = tamp::parse_config("", "a.toml");
  EXPECT_EQ(a.output.checkpoint_interval, 600.0);
  EXPECT_EQ(a.output.checkpoint_steps, 0);
  EXPECT_TRUE(tamp::differing_keys(a, a).empty());
  const tamp::Config b = tamp::parse_config(
      "[sample]\nseed = 7\n[prepare]\nmethod = \"dynamic\"\n[output]\ncheckpoint_steps = 10\n",
      "b.toml");
  EXPECT_EQ(tamp::differing_keys(a, b),
            (std::vector<std::string>{"sample.seed (1 vs 7)",
                                      "prepare.method (\"fire\" vs \"dynamic\")",
                                      "output.checkpoint_steps (0 vs 10)"}));
  // The assumed solid fraction of a "rev" sample is a difference only where a sample is "rev".
  const tamp::Config c = tamp::parse_config("[sample]\nrev_solid_fraction = 0.7\n", "c.toml");
  EXPECT_TRUE(tamp::differing_keys(a, c).empty());
  const tamp::Config rev = tamp::parse_config("[sample]\nparticles = \"rev\"\n", "r.toml");
  const tamp::Config rev_c = tamp::parse_config(
      "[sample]\nparticles = \"rev\"\nrev_solid_fraction = 0.7\n", "rc.toml");
  EXPECT_EQ(tamp::differing_keys(rev, rev_c),
            std::vector<std::string>{"sample.rev_solid_fraction (0.82 vs 0.7)"});
  EXPECT_EQ(tamp::differing_keys(a, rev_c).size(), 2u);  // particles, rev_solid_fraction
}

// ---- resume equals uninterrupted ---------------------------------------------------------------

class ResumeInEachStage : public ::testing::TestWithParam<const char*> {};

// Stops (as a signal would) at the generation (step 0), inside relaxation, inside compression,
// between compression and probe, and inside the probe; each resume (the last with 2 threads)
// gives bitwise the uninterrupted result. With walls and in a periodic cell (its edge lengths
// and strain rates, the cell servo's cap, FIRE's edge speeds).
TEST_P(ResumeInEachStage, BitwiseEqualToUninterrupted) {
  const std::string param = GetParam();  // METHOD or METHOD_periodic
  const std::size_t cut = param.find('_');
  const std::string method = param.substr(0, cut);
  const std::string boundary = cut == std::string::npos ? "walls" : param.substr(cut + 1);
  const fs::path dir = fresh_dir(std::string("stages_") + param);
  const tamp::Config cfg = tamp::load_config(write_config(dir, method, boundary).string());
  const std::string ref_path = (dir / "ref.h5").string();
  tamp::RunOptions plain;
  plain.threads = 1;
  tamp::run_protocol(cfg, ref_path, plain);
  const ResultData ref = tamp::read_result(ref_path);
  EXPECT_FALSE(fs::exists(tamp::checkpoint_path(ref_path)));
  const long relax = static_cast<long>(scalar(ref, "steps_relax"));
  const long compress = static_cast<long>(scalar(ref, "steps_compress"));
  const long probe = static_cast<long>(scalar(ref, "steps_probe"));
  ASSERT_GT(relax, 10);
  ASSERT_GT(compress, 10);
  ASSERT_GT(probe, 10);
  const std::vector<std::pair<const char*, long>> stops = {
      {"generation", 0},
      {"relax", relax / 2 + 1},  // not a multiple of any interval
      {"compress", relax + compress / 3},
      {"before probe", relax + compress},
      {"probe", relax + compress + probe / 2}};
  for (std::size_t k = 0; k < stops.size(); ++k) {
    const auto& [stage, step] = stops[k];
    const std::string out = (dir / (std::string("stop") + std::to_string(k) + ".h5")).string();
    const std::string ckpt = tamp::checkpoint_path(out);
    tamp::RunOptions stop = plain;
    stop.stop_at_step = step;
    EXPECT_THROW(tamp::run_protocol(cfg, out, stop), tamp::RunInterrupted) << stage;
    ASSERT_TRUE(fs::exists(ckpt)) << stage;
    EXPECT_FALSE(fs::exists(out)) << stage;
    tamp::RunOptions resume = plain;
    resume.resume = true;
    // The probe resume (the shortest tail) with 2 threads: the checkpoint is thread-neutral.
    resume.threads = k + 1 == stops.size() ? 2 : 1;
    tamp::run_protocol(cfg, out, resume);
    EXPECT_FALSE(fs::exists(ckpt)) << stage << ": the checkpoint outlived the result";
    expect_same_result(ref, tamp::read_result(out), param + ", stopped in " + stage);
  }
}

INSTANTIATE_TEST_SUITE_P(Methods, ResumeInEachStage,
                         ::testing::Values("fire", "dynamic", "fire_periodic", "dynamic_periodic"),
                         [](const auto& info) { return std::string(info.param); });

TEST(Resume, SigtermWritesCheckpointAndResumeGivesSameResult) {
  const fs::path dir = fresh_dir("sigterm");
  const fs::path cfg = write_config(dir, "fire");
  ASSERT_EQ(tamp_cli(run_args(cfg, dir / "ref.h5"), dir), 0) << slurp(dir / "stderr");
  // Periodic checkpoints show the run is under way; SIGTERM then lands mid-run.
  const fs::path out = dir / "term.h5", ckpt = tamp::checkpoint_path(out.string());
  const pid_t pid = spawn(run_args(cfg, out, {"--set", "output.checkpoint_steps=3000"}), dir);
  const auto t0 = std::chrono::steady_clock::now();
  while (!fs::exists(ckpt) && std::chrono::steady_clock::now() - t0 < std::chrono::seconds(60))
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  ::kill(pid, SIGTERM);
  const int status = wait_for(pid);
  const std::string err = slurp(dir / "stderr");
  ASSERT_EQ(status, 75) << err;
  EXPECT_NE(err.find("checkpoint"), std::string::npos) << err;
  EXPECT_EQ(std::count(err.begin(), err.end(), '\n'), 1) << err;
  EXPECT_TRUE(fs::exists(ckpt));
  EXPECT_FALSE(fs::exists(out));
  // Checkpoint settings change no result: the resumed run may drop them.
  ASSERT_EQ(tamp_cli(run_args(cfg, out, {"--resume"}), dir), 0) << slurp(dir / "stderr");
  EXPECT_NE(slurp(dir / "stderr").find("resuming"), std::string::npos);
  EXPECT_FALSE(fs::exists(ckpt));
  expect_same_result(tamp::read_result((dir / "ref.h5").string()), tamp::read_result(out.string()),
                     "SIGTERM and --resume");
}

namespace {

// Whether a live process catches sig (/proc/PID/status, SigCgt); false once it has exited.
// SA_RESETHAND drops the handler as the first signal is delivered.
bool catches(pid_t pid, int sig) {
  std::ifstream f("/proc/" + std::to_string(pid) + "/status");
  bool caught = false, alive = true;
  for (std::string line; std::getline(f, line);) {
    if (line.rfind("State:", 0) == 0) alive = line.find("zombie") == std::string::npos;
    if (line.rfind("SigCgt:", 0) == 0) caught = (std::stoull(line.substr(7), nullptr, 16) >> (sig - 1)) & 1;
  }
  return alive && caught;
}

// docs/reliability.md: "A second signal kills at once; the previous checkpoint is still valid."
// A run stopped by `first` (SIGINT or SIGTERM) is sent SIGINT once the first has been delivered
// (SIGINT's handler gone), while it finishes its step and writes its checkpoint. A run that got
// there first exits 75, so that race is tried up to 5 times; a run that handled the second
// signal like the first always would.
void expect_second_signal_kills(int first) {
  const fs::path dir = fresh_dir(first == SIGINT ? "sigint2" : "sigterm_int");
  const fs::path cfg = write_config(dir, "fire");
  ASSERT_EQ(tamp_cli(run_args(cfg, dir / "ref.h5"), dir), 0) << slurp(dir / "stderr");
  const fs::path out = dir / "int.h5", ckpt = tamp::checkpoint_path(out.string());
  int status = 0, attempts = 0;
  while (attempts < 5 && status != 128 + SIGINT) {
    ++attempts;
    fs::remove(ckpt);
    const pid_t pid = spawn(run_args(cfg, out, {"--set", "output.checkpoint_steps=3000"}), dir);
    const auto t0 = std::chrono::steady_clock::now();
    const auto waited = [&] { return std::chrono::steady_clock::now() - t0 > std::chrono::seconds(60); };
    while (!fs::exists(ckpt) && !waited()) std::this_thread::sleep_for(std::chrono::milliseconds(2));
    ASSERT_TRUE(catches(pid, SIGINT));
    ::kill(pid, first);
    while (catches(pid, SIGINT) && !waited()) {
    }
    const bool still_caught = catches(pid, SIGINT);
    if (still_caught) ::kill(pid, SIGKILL), wait_for(pid);
    ASSERT_FALSE(still_caught) << "SIGINT is still caught after the first signal";
    ::kill(pid, SIGINT);
    status = wait_for(pid);
    ASSERT_TRUE(status == 128 + SIGINT || status == 75) << status << ": " << slurp(dir / "stderr");
  }
  ASSERT_EQ(status, 128 + SIGINT) << "the second SIGINT did not kill the run";
  std::printf("killed by the second SIGINT at attempt %d\n", attempts);
  EXPECT_FALSE(fs::exists(out));
  ASSERT_TRUE(fs::exists(ckpt));
  EXPECT_NO_THROW(tamp::StateIO::load(ckpt.string()));
  ASSERT_EQ(tamp_cli(run_args(cfg, out, {"--resume"}), dir), 0) << slurp(dir / "stderr");
  EXPECT_NE(slurp(dir / "stderr").find("resuming"), std::string::npos);
  expect_same_result(tamp::read_result((dir / "ref.h5").string()), tamp::read_result(out.string()),
                     "second SIGINT and --resume");
}

}  // namespace

TEST(Resume, SecondSigintKillsAtOnceAndTheCheckpointStaysValid) {
  {
    SCOPED_TRACE("SIGINT, then SIGINT");
    expect_second_signal_kills(SIGINT);
  }
  SCOPED_TRACE("SIGTERM, then SIGINT");
  expect_second_signal_kills(SIGTERM);
}

// A step budget is no part of a run's identity: a run that stopped on prepare.max_steps keeps
// its last checkpoint; resumed under the same budget it stops again, under a larger one it
// goes on to the result of a run that had that budget from the start, bit for bit.
TEST(Resume, StoppedOnItsStepBudgetResumesUnderALargerOne) {
  const fs::path dir = fresh_dir("budget");
  const fs::path config = write_config(dir, "fire");
  const std::string ref_path = (dir / "ref.h5").string();
  tamp::RunOptions plain;
  plain.threads = 1;
  tamp::run_protocol(tamp::load_config(config.string()), ref_path, plain);
  const ResultData ref = tamp::read_result(ref_path);
  const long budget = static_cast<long>(scalar(ref, "steps_compress")) / 2;
  ASSERT_GT(budget, 2000);
  std::string text = scene_toml("fire");
  text.replace(text.find("[prepare]\n"), 10,
               "[prepare]\nmax_steps = " + std::to_string(budget) + "\n");
  text.replace(text.find("[output]\n"), 9, "[output]\ncheckpoint_steps = 1000\n");
  const fs::path small = dir / "small.toml";
  std::ofstream(small) << text;
  const std::string out = (dir / "out.h5").string();
  const std::string stop = "within prepare.max_steps = " + std::to_string(budget) + " steps";
  for (int attempt = 0; attempt < 2; ++attempt) {
    EXPECT_EQ(tamp_cli(run_args(small, out, {"--resume"}), dir), 1) << attempt;
    EXPECT_NE(slurp(dir / "stderr").find(stop), std::string::npos) << slurp(dir / "stderr");
    ASSERT_TRUE(fs::exists(tamp::checkpoint_path(out))) << attempt;
    EXPECT_FALSE(fs::exists(out)) << attempt;
  }
  ASSERT_EQ(tamp_cli(run_args(config, out, {"--resume"}), dir), 0) << slurp(dir / "stderr");
  EXPECT_NE(slurp(dir / "stderr").find("resuming"), std::string::npos) << slurp(dir / "stderr");
  expect_same_result(ref, tamp::read_result(out), "resumed under a larger step budget");
}

TEST(Resume, RefusesCheckpointOfAnotherConfigAndStartsFreshWithoutOne) {
  const fs::path dir = fresh_dir("mismatch");
  const tamp::Config cfg = tamp::load_config(write_config(dir, "fire").string());
  const std::string out = (dir / "m.h5").string();
  tamp::RunOptions stop;
  stop.threads = 1;
  stop.stop_at_step = 100;
  EXPECT_THROW(tamp::run_protocol(cfg, out, stop), tamp::RunInterrupted);
  const std::string ckpt = tamp::checkpoint_path(out);
  ASSERT_TRUE(fs::exists(ckpt));
  const fs::path config = write_config(dir, "fire");
  const int status = tamp_cli(run_args(config, out, {"--resume", "--set", "sample.psr=3.0",
                                                     "--set", "probe.shear_strain=2e-5"}),
                              dir);
  const std::string err = slurp(dir / "stderr");
  EXPECT_EQ(status, 1) << err;
  EXPECT_NE(err.find("m.ckpt"), std::string::npos) << err;
  EXPECT_NE(err.find("sample.psr (2.0 vs 3.0)"), std::string::npos) << err;
  EXPECT_NE(err.find("probe.shear_strain"), std::string::npos) << err;
  EXPECT_EQ(err.find("sample.seed"), std::string::npos) << err;
  EXPECT_EQ(std::count(err.begin(), err.end(), '\n'), 1) << err;
  EXPECT_TRUE(fs::exists(ckpt)) << "a refused checkpoint must be kept";
  EXPECT_FALSE(fs::exists(out));
  // A damaged checkpoint is refused too, never silently replaced.
  std::string bytes = slurp(ckpt);
  bytes[bytes.size() / 2] ^= 0x01;
  std::ofstream(ckpt, std::ios::binary) << bytes;
  EXPECT_EQ(tamp_cli(run_args(config, out, {"--resume"}), dir), 1);
  EXPECT_NE(slurp(dir / "stderr").find("damaged checkpoint"), std::string::npos);
  // --resume without a checkpoint starts afresh and says so.
  fs::remove(ckpt);
  ASSERT_EQ(tamp_cli(run_args(config, out, {"--resume"}), dir), 0) << slurp(dir / "stderr");
  EXPECT_NE(slurp(dir / "stderr").find("starting from the beginning"), std::string::npos);
  EXPECT_TRUE(fs::exists(out));
}

namespace {

// A checkpoint image with its trailing FNV-1a checksum (runtime/io/checkpoint.hpp) recomputed, as
// a build that wrote these bytes would have written it.
std::string resealed(std::string image) {
  std::uint64_t h = 14695981039346656037ull;
  for (std::size_t i = 0; i + 8 < image.size(); ++i) {
    h ^= static_cast<unsigned char>(image[i]);
    h *= 1099511628211ull;
  }
  std::memcpy(image.data() + image.size() - 8, &h, 8);
  return image;
}

}  // namespace

// docs/reliability.md: a checkpoint written by another tamp version or commit (here: its commit
// record edited) is resumed with a warning, to the uninterrupted run's result (bitwise here,
// since this build made both); one of another checkpoint format version is refused in one line,
// and kept.
TEST(Resume, CheckpointOfAnotherCommitOrFormat) {
  const fs::path dir = fresh_dir("version");
  const fs::path cfg = write_config(dir, "fire");
  ASSERT_EQ(tamp_cli(run_args(cfg, dir / "ref.h5"), dir), 0) << slurp(dir / "stderr");
  const fs::path out = dir / "v.h5";
  const std::string ckpt = tamp::checkpoint_path(out.string());
  tamp::RunOptions stop;
  stop.threads = 1;
  stop.stop_at_step = 1000;
  EXPECT_THROW(tamp::run_protocol(tamp::load_config(cfg.string()), out.string(), stop),
               tamp::RunInterrupted);
  const std::string image = slurp(ckpt);
  // The git_commit record: u32 name size, the name, u32 element size 1, u64 count, the text.
  const std::string name = "git_commit";
  const std::size_t at = image.find(name);
  ASSERT_NE(at, std::string::npos);
  std::uint32_t name_size = 0;
  std::memcpy(&name_size, image.data() + at - 4, 4);
  ASSERT_EQ(name_size, name.size());
  std::uint64_t count = 0;
  std::memcpy(&count, image.data() + at + name.size() + 4, 8);
  ASSERT_GT(count, 0u);
  std::string other = image;
  const std::size_t text = at + name.size() + 12;
  for (std::size_t k = 0; k < count; ++k) other[text + k] = other[text + k] == '0' ? '1' : '0';
  const std::string commit = other.substr(text, count);
  std::ofstream(ckpt, std::ios::binary) << resealed(other);
  ASSERT_EQ(tamp_cli(run_args(cfg, out, {"--resume"}), dir), 0) << slurp(dir / "stderr");
  const std::string err = slurp(dir / "stderr");
  EXPECT_NE(err.find("warning: " + ckpt + " was written by tamp " TAMP_VERSION " (commit " +
                     commit + ")"), std::string::npos) << err;
  expect_same_result(tamp::read_result((dir / "ref.h5").string()), tamp::read_result(out.string()),
                     "resumed from another commit's checkpoint");

  fs::remove(out);
  std::string format = image;
  const std::uint32_t version = 2;  // after the 8-byte magic
  std::memcpy(format.data() + 8, &version, 4);
  std::ofstream(ckpt, std::ios::binary) << resealed(format);
  EXPECT_EQ(tamp_cli(run_args(cfg, out, {"--resume"}), dir), 1);
  const std::string refused = slurp(dir / "stderr");
  EXPECT_NE(refused.find(ckpt + ": checkpoint format version 2, this tamp reads 1"),
            std::string::npos) << refused;
  EXPECT_EQ(std::count(refused.begin(), refused.end(), '\n'), 1) << refused;
  EXPECT_TRUE(fs::exists(ckpt)) << "a refused checkpoint must be kept";
  EXPECT_FALSE(fs::exists(out));
}

// ---- crash safety ------------------------------------------------------------------------------

// SIGKILL at 20 pseudo-random moments spread over a run that checkpoints often (and a little
// beyond its measured duration, to catch the result being written). After each:
// only the result (complete, equal to the reference), its .xdmf, the checkpoint (loads) and
// stale *.tmp files may exist; every fifth directory is resumed to the identical result.
TEST(CrashSafety, SigkillAtTwentyMomentsLeavesOnlyValidFiles) {
  const fs::path dir = fresh_dir("kill");
  const fs::path cfg = write_config(dir, "fire");
  const std::vector<std::string> every = {"--set", "output.checkpoint_steps=1500"};
  const auto t0 = std::chrono::steady_clock::now();
  ASSERT_EQ(tamp_cli(run_args(cfg, dir / "ref.h5", every), dir), 0) << slurp(dir / "stderr");
  const double run_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const ResultData ref = tamp::read_result((dir / "ref.h5").string());

  std::uint64_t lcg = 20251213;  // fixed seed: the same moments on every run of the test
  int with_result = 0, with_checkpoint = 0;
  for (int k = 0; k < 20; ++k) {
    lcg = lcg * 6364136223846793005ull + 1442695040888963407ull;
    const double u = static_cast<double>(lcg >> 11) / 9007199254740992.0;
    const fs::path d = fresh_dir("kill/" + std::to_string(k));
    const fs::path out = d / "k.h5";
    const std::string ckpt = tamp::checkpoint_path(out.string());
    const pid_t pid = spawn(run_args(cfg, out, every), d);
    std::this_thread::sleep_for(std::chrono::duration<double>(1.15 * run_s * u));
    ::kill(pid, SIGKILL);
    const int status = wait_for(pid);
    EXPECT_TRUE(status == 128 + SIGKILL || status == 0) << "kill " << k << ": status " << status;
    const std::set<std::string> allowed = {"k.h5", "k.xdmf", "k.ckpt", "k.h5.tmp", "k.xdmf.tmp",
                                           "k.ckpt.tmp", "stdout", "stderr"};
    for (const auto& e : fs::directory_iterator(d))
      EXPECT_TRUE(allowed.count(e.path().filename().string())) << "kill " << k << " left " << e.path();
    if (fs::exists(out)) {
      ++with_result;
      EXPECT_TRUE(fs::exists(d / "k.xdmf")) << "kill " << k;
      expect_same_result(ref, tamp::read_result(out.string()), "kill " + std::to_string(k));
    }
    if (fs::exists(ckpt)) {
      ++with_checkpoint;
      EXPECT_NO_THROW(tamp::StateIO::load(ckpt)) << "kill " << k;
    }
    if (k % 5 == 4) {
      std::vector<std::string> resume = every;
      resume.push_back("--resume");
      ASSERT_EQ(tamp_cli(run_args(cfg, out, resume), d), 0) << slurp(d / "stderr");
      expect_same_result(ref, tamp::read_result(out.string()), "resume after kill " + std::to_string(k));
    }
  }
  // The moments did cover the run: some kills found a checkpoint to resume from.
  EXPECT_GT(with_checkpoint, 5);
  std::printf("20 SIGKILLs over a %.2f s run: %d left a result, %d a checkpoint\n", run_s,
              with_result, with_checkpoint);
}

// The result cannot be written for want of space (a 16 KiB file size limit: the result and the
// checkpoint need about 110 and 130 KiB): one line naming the file and the OS reason, exit 1,
// no partial file. libhdf5 1.10.8 reported "cannot finish" without a reason and then died of
// SIGSEGV at exit. The checkpoint does not fit either, and the line says so.
TEST(FullDisk, ResultNotWrittenIsOneLineWithTheReasonAndLeavesNoFile) {
  const fs::path dir = fresh_dir("full_disk");
  const fs::path cfg = write_config(dir, "fire");
  const fs::path out = dir / "full.h5";
  const int status = wait_for(spawn(run_args(cfg, out), dir, 16 * 1024));
  const std::string err = slurp(dir / "stderr");
  EXPECT_EQ(status, 1) << err;
  EXPECT_EQ(std::count(err.begin(), err.end(), '\n'), 1) << err;
  EXPECT_EQ(err.rfind("tamp: " + out.string() + ": cannot write " + out.string() +
                          ".tmp: File too large; nor could the computed state be saved (",
                      0),
            0u)
      << err;
  std::set<std::string> left;
  for (const auto& e : fs::directory_iterator(dir)) left.insert(e.path().filename().string());
  EXPECT_EQ(left, (std::set<std::string>{cfg.filename().string(), "stdout", "stderr"}));
}

// When the result cannot be written but the checkpoint can (here OUT.h5.tmp is taken by a
// directory), the finished state is saved: --resume then only writes the result, the same as
// an uninterrupted run's.
TEST(FullDisk, FinishedStateKeptForResumeWhenTheResultCannotBeWritten) {
  const fs::path dir = fresh_dir("result_blocked");
  const fs::path cfg = write_config(dir, "fire");
  ASSERT_EQ(tamp_cli(run_args(cfg, dir / "ref.h5"), dir), 0) << slurp(dir / "stderr");
  const fs::path out = dir / "blocked.h5", ckpt = tamp::checkpoint_path(out.string());
  fs::create_directories(out.string() + ".tmp");
  std::ofstream(out.string() + ".tmp/keep") << "x";  // not empty: remove() leaves it
  ASSERT_EQ(tamp_cli(run_args(cfg, out), dir), 1);
  std::string err = slurp(dir / "stderr");
  EXPECT_EQ(err, "tamp: " + out.string() + ": cannot create " + out.string() +
                     ".tmp: Is a directory; the computed state is in " + ckpt.string() +
                     ": rerun with --resume to write the result\n");
  EXPECT_FALSE(fs::exists(out));
  EXPECT_FALSE(fs::exists(dir / "blocked.xdmf"));
  ASSERT_TRUE(fs::exists(ckpt));
  fs::remove_all(out.string() + ".tmp");
  ASSERT_EQ(tamp_cli(run_args(cfg, out, {"--resume"}), dir), 0) << slurp(dir / "stderr");
  err = slurp(dir / "stderr");
  EXPECT_NE(err.find("(every stage done: writing the result)"), std::string::npos) << err;
  EXPECT_FALSE(fs::exists(ckpt));
  const ResultData ref = tamp::read_result((dir / "ref.h5").string());
  const ResultData resumed = tamp::read_result(out.string());
  expect_same_result(ref, resumed, "result written on --resume after a failed write");
  EXPECT_EQ(scalar(resumed, "steps"), scalar(ref, "steps"));
}

// A truncated or byte-flipped result file gives `tamp info` one line naming it and a non-zero
// exit. Flips land in the /results attributes' object header, which HDF5 1.8 checksums.
TEST(CrashSafety, DamagedResultFileGivesCleanInfoError) {
  const fs::path dir = fresh_dir("damaged");
  const tamp::Config cfg = tamp::load_config(write_config(dir, "fire").string());
  const fs::path good = dir / "good.h5";
  tamp::RunOptions plain;
  plain.threads = 1;
  tamp::run_protocol(cfg, good.string(), plain);
  const std::string image = slurp(good);
  ASSERT_EQ(tamp_cli({"info", good.string()}, dir), 0);
  const auto expect_clean_error = [&](const std::string& bytes, const std::string& what) {
    const fs::path bad = dir / "bad.h5";
    std::ofstream(bad, std::ios::binary) << bytes;
    EXPECT_NE(tamp_cli({"info", bad.string()}, dir), 0) << what;
    const std::string err = slurp(dir / "stderr");
    EXPECT_NE(err.find("bad.h5"), std::string::npos) << what << ": " << err;
    EXPECT_EQ(std::count(err.begin(), err.end(), '\n'), 1) << what << ": " << err;
  };
  for (std::size_t cut : {image.size() / 2, image.size() / 10, std::size_t{100}})
    expect_clean_error(image.substr(0, cut), "truncated to " + std::to_string(cut));
  const std::size_t at = image.find("G0_contact");
  ASSERT_NE(at, std::string::npos);
  for (std::size_t offset : {std::size_t{0}, std::size_t{20}}) {
    std::string flipped = image;
    flipped[at + offset] ^= 0x20;
    expect_clean_error(flipped, "flipped at " + std::to_string(at + offset));
  }
}
