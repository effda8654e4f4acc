// Resource limits (runtime/run/resources.hpp, docs/reliability.md "Resource limits"): the memory
// limit read from /proc/meminfo, cgroups and TAMP_MEMORY_LIMIT; the estimate of a run; and each
// refusal provoked through `tamp run`: too many particles, a packing whose header promises too
// many lines (refused before they are read), an absurd pair-list skin, a mixture the particle
// count cannot give, and the linear probe's solve. Also the cell grid of an extreme size ratio.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "cli_util.hpp"
#include "kernels/pair_list.hpp"
#include "runtime/run/resources.hpp"
#include "runtime/run/run.hpp"
#include "runtime/stages/compress.hpp"
#include "runtime/stages/linear_probe/linear_probe.hpp"
#include "sc_lattice.hpp"

namespace fs = std::filesystem;
using namespace tamp;
using test::run_tamp;
using test::scratch;
using test::write_scratch;

namespace {

const std::string kMeminfo =
    "MemTotal:       24683568 kB\nMemFree:        23152160 kB\nMemAvailable:   23197040 kB\n"
    "Buffers:            100 kB\nCached:           175756 kB\nSReclaimable:     186424 kB\n";

// A refusal of `tamp run`: non-zero exit, one line naming the config file, no output file.
void expect_refusal(const test::CliResult& r, const fs::path& cfg, const fs::path& out,
                    const std::vector<std::string>& fragments) {
  EXPECT_NE(r.status, 0);
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  EXPECT_NE(r.err.find(cfg.filename().string()), std::string::npos) << r.err;
  for (const std::string& f : fragments)
    EXPECT_NE(r.err.find(f), std::string::npos) << "'" << f << "' not in: " << r.err;
  EXPECT_FALSE(fs::exists(out));
  EXPECT_FALSE(fs::exists(fs::path(out).replace_extension(".ckpt")));
}

}  // namespace

TEST(MemoryLimit, FromMeminfoCgroupsAndEnvironment) {
  // MemAvailable already counts reclaimable cache and slab: taken as it is.
  MemoryLimit m = memory_limit_from(kMeminfo, {}, "", 0.0);
  EXPECT_DOUBLE_EQ(m.bytes, 23197040.0 * 1024);
  EXPECT_NE(m.source.find("MemAvailable"), std::string::npos);
  // Older kernels: MemFree + Cached + SReclaimable.
  m = memory_limit_from("MemTotal: 1000 kB\nMemFree: 100 kB\nCached: 20 kB\nSReclaimable: 3 kB\n",
                        {}, "", 0.0);
  EXPECT_DOUBLE_EQ(m.bytes, 123.0 * 1024);
  // A cgroup level below it wins, less what the group holds beyond reclaimable page cache; the
  // smallest of the levels counts, and a level without a limit does not.
  CgroupMemory job{4e9, 1.5e9, 0.5e9}, parent{16e9, 2e9, 0.0}, open{-1.0, 9e9, 0.0};
  m = memory_limit_from(kMeminfo, {job, parent, open}, "", 0.0);
  EXPECT_DOUBLE_EQ(m.bytes, 3e9);
  EXPECT_NE(m.source.find("cgroup"), std::string::npos);
  // TAMP_MEMORY_LIMIT replaces both; what this process holds already is subtracted.
  m = memory_limit_from(kMeminfo, {job}, "2G", 1e8);
  EXPECT_DOUBLE_EQ(m.bytes, 1.9e9);
  EXPECT_NE(m.source.find("TAMP_MEMORY_LIMIT=2G"), std::string::npos);
  EXPECT_DOUBLE_EQ(memory_limit_from("", {}, "512M", 0.0).bytes, 512e6);
  EXPECT_DOUBLE_EQ(memory_limit_from("", {}, "3e9", 0.0).bytes, 3e9);
  for (const char* bad : {"lots", "-1G", "0", "5X", "nan"})
    EXPECT_THROW(memory_limit_from("", {}, bad, 0.0), std::runtime_error) << bad;
  // Nothing readable: no refusal on a guess.
  EXPECT_TRUE(std::isinf(memory_limit_from("", {}, "", 0.0).bytes));
  // This machine: positive, at most its total memory.
  std::ifstream f("/proc/meminfo");
  std::string line;
  while (std::getline(f, line) && line.rfind("MemTotal:", 0) != 0) {
  }
  const double total = memory_limit_from(line + "\n", {}, "", 0.0).bytes;
  const MemoryLimit here = machine_memory_limit();
  EXPECT_GT(here.bytes, 0.0);
  if (!std::getenv("TAMP_MEMORY_LIMIT")) {
    EXPECT_LE(here.bytes, total) << here.source;
  }
}

TEST(MemoryEstimate, ScalesWithParticlesPairsAndCheckpoints) {
  const RunMemory a = run_memory(1000000, 4.5, false), b = run_memory(2000000, 4.5, false);
  EXPECT_NEAR((b.total() - a.total()) / 1e6, a.scene / 1e6 + a.transient / 1e6, 1e-6);
  // The checkpoint's records, as large as the scene, come on top of it.
  EXPECT_DOUBLE_EQ(run_memory(1000000, 4.5, true).transient, std::max(a.transient, a.scene));
  // The automatic skin (0.1 of the smallest diameter) gives the base density; a skin of one
  // diameter (2 / 1.1)^3 times it; never more than every other particle.
  EXPECT_DOUBLE_EQ(pair_list_density(100000, 1e-3, 1e-4), 4.5);
  EXPECT_NEAR(pair_list_density(100000, 1e-3, 1e-3), 4.5 * std::pow(2.0 / 1.1, 3), 1e-12);
  EXPECT_DOUBLE_EQ(pair_list_density(400, 1e-3, 1.0), 199.5);
  // The linear probe's model against its measurement (docs/reliability.md): 8000 spheres at
  // PSR 2, 6411 carrying load with about 18 000 contacts, peak RSS 234 MB against 24 MB for
  // the dynamic probe: the solve held about 210 MB. The model is meant to be above it, not far.
  const double solve = linear_probe_memory(6411, 18031, 18031);
  EXPECT_GT(solve, 210e6);
  EXPECT_LT(solve, 1.3 * 210e6);
}

TEST(MemoryRefusal, TooManyParticles) {
  const fs::path cfg = write_scratch("huge.toml", "[sample]\nparticles = 50000000\n");
  const fs::path out = scratch() / "huge.h5";
  const auto r = run_tamp("run " + cfg.string() + " -o " + out.string(), "TAMP_MEMORY_LIMIT=4G ");
  expect_refusal(r, cfg, out,
                 {"sample.particles = 50000000 needs about ", " GB (estimate), this machine allows ",
                  "(TAMP_MEMORY_LIMIT=4G); lower sample.particles"});
  // The machine's own limit, where it is below the estimate (a large machine would run it).
  const double need = run_memory(50000000, 4.5, true).total();
  if (machine_memory_limit().bytes >= need) GTEST_SKIP() << "this machine allows " << need << " B";
  const auto m = run_tamp("run " + cfg.string() + " -o " + out.string());
  expect_refusal(m, cfg, out, {"sample.particles = 50000000 needs about ", "this machine allows"});
}

TEST(MemoryRefusal, RevSampleNamesItsCount) {
  // PSR 9, FC 30 %: a box of 11.5 d50 at solid fraction 0.82 holds 485 771 spheres.
  const fs::path cfg = write_scratch(
      "rev.toml", "[sample]\nparticles = \"rev\"\npsr = 9.0\nfines_content = 0.3\n");
  const fs::path out = scratch() / "rev.h5";
  const auto r = run_tamp("run " + cfg.string() + " -o " + out.string(), "TAMP_MEMORY_LIMIT=100M ");
  expect_refusal(r, cfg, out,
                 {"sample.particles = \"rev\" (N = 485771 for a box of 5.8 d_max and 11.5 d50) "
                  "needs about ",
                  "(TAMP_MEMORY_LIMIT=100M); give sample.particles a count that fits"});
}

TEST(MemoryRefusal, PackingHeaderCheckedBeforeItsLinesAreRead) {
  // The header promises 4e7 spheres and the file holds two: refused on the promise, before the
  // lines are read (reading them would end in "found 2 particle lines").
  const fs::path pack = write_scratch("promise.txt",
                                      "40000000 1 1 1\n0.2 0.2 0.2 0.01\n0.5 0.5 0.5 0.01\n");
  const fs::path cfg =
      write_scratch("promise.toml", "[sample]\npacking = \"" + pack.filename().string() + "\"\n");
  const fs::path out = scratch() / "promise.h5";
  const auto r = run_tamp("run " + cfg.string() + " -o " + out.string(), "TAMP_MEMORY_LIMIT=2G ");
  expect_refusal(r, cfg, out,
                 {"sample.packing = \"", "promise.txt\" (N = 40000000 on its line 1) needs about ",
                  "use a smaller packing"});
  EXPECT_EQ(r.err.find("particle lines"), std::string::npos) << r.err;
}

TEST(MemoryRefusal, AbsurdSkinNamesTheSkin) {
  // A 1 m skin around 15 mm spheres lists every pair of 20 000: some 10^4 per particle.
  const fs::path cfg = write_scratch("skin.toml", "[sample]\nparticles = 20000\n[prepare]\nskin = 1.0\n");
  const fs::path out = scratch() / "skin.h5";
  const auto r = run_tamp("run " + cfg.string() + " -o " + out.string(), "TAMP_MEMORY_LIMIT=2G ");
  expect_refusal(r, cfg, out, {"sample.particles = 20000 with prepare.skin = ", "lower prepare.skin"});
}

TEST(MemoryRefusal, BadLimitVariableIsAnError) {
  const fs::path cfg = write_scratch("ok.toml", "[sample]\nparticles = 100\n");
  const auto r = run_tamp("run " + cfg.string() + " -o " + (scratch() / "ok.h5").string(),
                          "TAMP_MEMORY_LIMIT=lots ");
  EXPECT_NE(r.status, 0);
  EXPECT_NE(r.err.find("TAMP_MEMORY_LIMIT=lots: expected a size"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(scratch() / "ok.h5"));
}

// PSR 10^6 with 400 particles: one coarse sphere outweighs 10^18 fines, so the closest sample
// to FC = 0.3 is 399 specks of dust (FC ~ 4e-16). The request is refused; the grid itself must
// also hold such a level without overflowing its cell count (next test).
TEST(MemoryRefusal, MixtureTheParticleCountCannotGive) {
  const fs::path cfg = write_scratch("dust.toml", "[sample]\nparticles = 400\npsr = 1.0e6\n");
  const fs::path out = scratch() / "dust.h5";
  const auto r = run_tamp("run " + cfg.string() + " -o " + out.string());
  expect_refusal(r, cfg, out,
                 {"sample.fines_content = 0.3 cannot be reached with sample.particles = 400 at "
                  "sample.psr = 1e+06", "raise sample.particles or lower sample.psr"});
}

// The cell grid of a size ratio of 10^7 (one 1 cm sphere among 1 nm ones, 1 pm skin): the fine
// level's cells would number 10^25; capped at about two per particle, with the pairs of the
// O(N^2) search.
TEST(MemoryRefusal, CellGridOfExtremeSizeRatioStaysSmall) {
  const int n = 60;
  std::vector<double> x(n), y(n), z(n), r(n, 1e-9);
  r[0] = 1e-2;
  x[0] = y[0] = z[0] = 0.025;
  for (int i = 1; i < n; ++i) {
    // Dust in pairs 1.5 nm apart, one pair touching the big sphere's surface.
    const int k = (i - 1) / 2;
    x[i] = 0.001 + 0.0007 * k + (i % 2) * 1.5e-9;
    y[i] = 0.002 + 0.0003 * k;
    z[i] = 0.003;
  }
  x[n - 1] = 0.025 + 1e-2 + 0.5e-9, y[n - 1] = z[n - 1] = 0.025;
  Domain dom;
  PairList list;
  build_pair_list(n, x.data(), y.data(), z.data(), r.data(), dom, 1e-12, GridOptions{}, list);
  const auto brute = brute_force_pairs(n, x.data(), y.data(), z.data(), r.data(), dom, 1e-12);
  EXPECT_EQ(list.size(), static_cast<std::int64_t>(brute.size()));
  EXPECT_GE(brute.size(), 29u);
}

// The linear probe checks its own solve once it knows which particles carry load.
TEST(MemoryRefusal, LinearProbeSolveAboveTheLimit) {
  Scene s = test::sc_crystal(4, 1e-3);
  History h;
  Progress pr(false);
  PrepareConfig p;
  p.unbalanced_ratio = 1e-6;
  p.stress_tolerance = 1e-4;
  compress_isotropic(s, p, h, pr);
  Config q;
  q.probe.shear_strain = 1e-6;
  LinearProbeOptions o;
  o.memory_limit = 1e5;  // bytes: below the 64 spheres' solve
  std::string e;
  try {
    linear_probe(s, q, o);
  } catch (const std::runtime_error& err) {
    e = err.what();
  }
  EXPECT_NE(e.find("linear probe: the stiffness matrix of 64 load-bearing particles"),
            std::string::npos) << e;
  EXPECT_NE(e.find("needs about"), std::string::npos) << e;
  EXPECT_NE(e.find("use probe.method = \"dynamic\""), std::string::npos) << e;
  o.memory_limit = 1e9;
  EXPECT_TRUE(std::isfinite(linear_probe(s, q, o).probe.G0));
}

// The default thread count: the allowed CPUs less the cores' worth of busy time those CPUs
// had between two /proc/stat samples (iowait counts as idle), rounded, at least one.
TEST(FreeCores, AllowedLessTheirBusyCores) {
  // Per CPU: user nice system idle iowait irq softirq steal; 100 jiffies between samples.
  const auto cpu = [](int n, int busy, int idle, int iowait) {
    return "cpu" + std::to_string(n) + " " + std::to_string(500 + busy) + " 0 0 " +
           std::to_string(500 + idle) + " " + std::to_string(iowait) + " 0 0 0 0 0\n";
  };
  const std::string t0 = "cpu  1000 0 0 1000 0 0 0 0 0 0\n" + cpu(0, 0, 0, 0) + cpu(1, 0, 0, 0) +
                         cpu(2, 0, 0, 0) + cpu(3, 0, 0, 0) + "intr 1 2 3\n";
  const auto later = [&](int b0, int b1, int w1) {
    return "cpu  0 0 0 0 0 0 0 0 0 0\n" + cpu(0, b0, 100 - b0, 0) + cpu(1, b1, 100 - b1 - w1, w1) +
           cpu(2, 100, 0, 0) + cpu(3, 100, 0, 0);
  };
  EXPECT_EQ(free_cores_from(t0, later(0, 0, 0), {0, 1}), 2);     // idle (2 and 3 are not ours)
  EXPECT_EQ(free_cores_from(t0, later(100, 0, 0), {0, 1}), 1);   // one core busy
  EXPECT_EQ(free_cores_from(t0, later(100, 100, 0), {0, 1}), 1); // both busy: still one
  EXPECT_EQ(free_cores_from(t0, later(30, 10, 0), {0, 1}), 2);   // 0.4 cores: rounds to none
  EXPECT_EQ(free_cores_from(t0, later(0, 0, 100), {0, 1}), 2);   // waiting on I/O holds no core
  EXPECT_EQ(free_cores_from(t0, later(0, 0, 0), {0, 1, 2, 3}), 2);
  EXPECT_EQ(free_cores_from("", later(100, 0, 0), {0, 1}), 2);   // unreadable: all free
  EXPECT_EQ(free_cores_from(t0, t0, {0, 1}), 2);                  // no time passed
  const int n = free_cores(0.02);
  EXPECT_GE(n, 1);
}

// tamp run's default also caps the threads by the sample: one per kSpheresPerThread spheres.
TEST(FreeCores, SmallSamplesGetFewerThreads) {
  EXPECT_EQ(threads_for_size(2934, 2, kSpheresPerThread), 1);
  EXPECT_EQ(threads_for_size(400, 16, kSpheresPerThread), 1);
  EXPECT_EQ(threads_for_size(8000, 2, kSpheresPerThread), 2);
  EXPECT_EQ(threads_for_size(9000, 16, kSpheresPerThread), 3);
  EXPECT_EQ(threads_for_size(485771, 16, kSpheresPerThread), 16);
  EXPECT_EQ(threads_for_size(0, 4, kSpheresPerThread), 1);
  EXPECT_EQ(threads_for_size(100, 4, 0), 4);  // no cap
  // Through tamp run, without --threads and OMP_NUM_THREADS (ctest sets it): 400 spheres run on
  // one thread whatever the machine, and say why when the cores would have given more.
  const auto out = tamp::test::scratch() / "tiny_threads.h5";
  const auto r = tamp::test::run_command("env -u OMP_NUM_THREADS " + std::string(TAMP_BINARY) +
                                         " run " + std::string(TAMP_SOURCE_DIR) +
                                         "/configs/ci/tiny.toml -o " + out.string());
  ASSERT_EQ(r.status, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out.substr(r.out.rfind('{')));
  EXPECT_EQ(j["threads"].get<int>(), 1);
  if (r.err.find("cores busy") == std::string::npos && free_cores(0.02) > 1)
    EXPECT_NE(r.err.find("tamp: 400 spheres: running on 1 thread, at most one per 3000 spheres"),
              std::string::npos) << r.err;
  // --threads is the user's: it is not capped.
  const auto r2 = tamp::test::run_tamp("run " + std::string(TAMP_SOURCE_DIR) +
                                       "/configs/ci/tiny.toml --threads 2 -o " + out.string());
  ASSERT_EQ(r2.status, 0) << r2.err;
  EXPECT_EQ(nlohmann::json::parse(r2.out.substr(r2.out.rfind('{')))["threads"].get<int>(), 2);
  EXPECT_EQ(r2.err.find("spheres: running on"), std::string::npos) << r2.err;
}
