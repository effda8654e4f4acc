// The TAMP_OFFLOAD build (OpenMP target regions; here on the host fallback, as no GPU is in CI)
// must give the same results as the default build: the kernels are the same arithmetic, the
// default build's SIMD path is bit-identical to the scalar one, so the comparison is bitwise.
// Runs when the offload executable exists at TAMP_OFFLOAD_BINARY (default build-offload/tamp,
// which `tools/setup.sh --offload` and so .ci/run build).
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

#include "scratch_dir.hpp"

namespace fs = std::filesystem;

namespace {
nlohmann::json last_json_line(const std::string& cmd, const fs::path& out) {
  const int rc = std::system((cmd + " >" + out.string() + " 2>/dev/null").c_str());
  EXPECT_TRUE(WIFEXITED(rc) && WEXITSTATUS(rc) == 0) << cmd;
  std::ifstream f(out);
  std::string line, last;
  while (std::getline(f, line))
    if (!line.empty()) last = line;
  return nlohmann::json::parse(last);
}

// Every number except timings and the kernel label, exactly.
void expect_same_numbers(const nlohmann::json& a, const nlohmann::json& b) {
  int compared = 0;
  for (auto& [k, v] : a.items()) {
    if (k.rfind("wall_s", 0) == 0 || k == "cpu_s" || k == "particle_steps_per_s" ||
        k == "kernel" || k == "threads")
      continue;
    ASSERT_TRUE(b.contains(k)) << k;
    EXPECT_EQ(v.dump(), b[k].dump()) << k;  // dump() prints doubles round-trip exactly
    ++compared;
  }
  EXPECT_GT(compared, 5);
}
}  // namespace

TEST(Offload, SameResultsAsHostBuild) {
  const std::string offload = TAMP_OFFLOAD_BINARY;
  if (offload.empty() || !fs::exists(offload))
    GTEST_SKIP() << "no offload build at '" << offload << "' (tools/setup.sh --offload builds it)";
  const fs::path dir = tamp::test::unique_temp_dir("tamp_offload");
  const std::string cfg = std::string(TAMP_SOURCE_DIR) + "/configs/ci/tiny.toml";
  for (const char* probe : {"", " --set probe.sliding=true --set material.friction=0.5"}) {
    const auto host = last_json_line(std::string(TAMP_BINARY) + " run " + cfg + probe + " -o " +
                                         (dir / "host.h5").string() + " --threads 2",
                                     dir / "host.out");
    const auto dev = last_json_line(offload + " run " + cfg + probe + " -o " +
                                        (dir / "dev.h5").string() + " --threads 2",
                                    dir / "dev.out");
    expect_same_numbers(host, dev);
  }
  // Plain DEM in a periodic box (bench-scene keeps the arrays resident between rebuilds).
  {
    std::ofstream p(dir / "pack.txt");
    const int k = 6;
    const double a = 1.98e-3;
    p << k * k * k << " " << k * a << " " << k * a << " " << k * a << "\n";
    for (int i = 0; i < k; ++i)
      for (int j = 0; j < k; ++j)
        for (int l = 0; l < k; ++l)
          p << (i + 0.5 + 0.01 * ((j + l) % 3)) * a << " " << (j + 0.5) * a << " "
            << (l + 0.5 - 0.01 * (i % 2)) * a << " " << 1e-3 * (1.0 + 0.02 * ((i + j + l) % 5))
            << "\n";
  }
  for (const char* mode : {"frictionless", "mindlin"}) {
    const std::string args = std::string(" bench-scene ") + (dir / "pack.txt").string() +
                             " --steps 300 --json --mode " + mode;
    expect_same_numbers(last_json_line(TAMP_BINARY + args, dir / "h.out"),
                        last_json_line(offload + args, dir / "d.out"));
  }
  fs::remove_all(dir);
}
