#include "scratch_dir.hpp"
// The TAMP_OFFLOAD build (OpenMP target regions; here on the host fallback, as no GPU is in CI)
#include "scratch_dir.hpp"
// must give the same results as the default build: the kernels are the same arithmetic, the
#include "scratch_dir.hpp"
// default build's SIMD path is bit-identical to the scalar one, so the comparison is bitwise.
#include "scratch_dir.hpp"
// Runs when the offload executable exists at TAMP_OFFLOAD_BINARY (default build-offload/tamp,
#include "scratch_dir.hpp"
// which `tools/setup.sh --offload` and so .ci/run build).
#include "scratch_dir.hpp"
#include <gtest/gtest.h>
#include "scratch_dir.hpp"
#include <sys/wait.h>
#include "scratch_dir.hpp"

#include "scratch_dir.hpp"
#include <cstdio>
#include "scratch_dir.hpp"
#include <filesystem>
#include "scratch_dir.hpp"
#include <fstream>
#include "scratch_dir.hpp"
#include <nlohmann/json.hpp>
#include "scratch_dir.hpp"
#include <sstream>
#include "scratch_dir.hpp"
#include <string>
#include "scratch_dir.hpp"

#include "scratch_dir.hpp"
namespace fs = std::filesystem;
#include "scratch_dir.hpp"

#include "scratch_dir.hpp"
namespace {
#include "scratch_dir.hpp"
nlohmann::json last_json_line(const std::string& cmd, const fs::path& out) {
#include "scratch_dir.hpp"
  const int rc = std::system((cmd + " >" + out.string() + " 2>/dev/null").c_str());
#include "scratch_dir.hpp"
  EXPECT_TRUE(WIFEXITED(rc) && WEXITSTATUS(rc) == 0) << cmd;
#include "scratch_dir.hpp"
  std::ifstream f(out);
#include "scratch_dir.hpp"
  std::string line, last;
#include "scratch_dir.hpp"
  while (std::getline(f, line))
#include "scratch_dir.hpp"
    if (!line.empty()) last = line;
#include "scratch_dir.hpp"
  return nlohmann::json::parse(last);
#include "scratch_dir.hpp"
}
#include "scratch_dir.hpp"

#include "scratch_dir.hpp"
// Every number except timings and the kernel label, exactly.
#include "scratch_dir.hpp"
void expect_same_numbers(const nlohmann::json& a, const nlohmann::json& b) {
#include "scratch_dir.hpp"
  int compared = 0;
#include "scratch_dir.hpp"
  for (auto& [k, v] : a.items()) {
#include "scratch_dir.hpp"
    if (k.rfind("wall_s", 0) == 0 || k == "cpu_s" || k == "particle_steps_per_s" ||
#include "scratch_dir.hpp"
        k == "kernel" || k == "threads")
#include "scratch_dir.hpp"
      continue;
#include "scratch_dir.hpp"
    ASSERT_TRUE(b.contains(k)) << k;
#include "scratch_dir.hpp"
    EXPECT_EQ(v.dump(), b[k].dump()) << k;  // dump() prints doubles round-trip exactly
#include "scratch_dir.hpp"
    ++compared;
#include "scratch_dir.hpp"
  }
#include "scratch_dir.hpp"
  EXPECT_GT(compared, 5);
#include "scratch_dir.hpp"
}
#include "scratch_dir.hpp"
}  // namespace
#include "scratch_dir.hpp"

#include "scratch_dir.hpp"
TEST(Offload, SameResultsAsHostBuild) {
#include "scratch_dir.hpp"
  const std::string offload = TAMP_OFFLOAD_BINARY;
#include "scratch_dir.hpp"
  if (offload.empty() || !fs::exists(offload))
#include "scratch_dir.hpp"
    GTEST_SKIP() << "no offload build at '" << offload << "' (tools/setup.sh --offload builds it)";
#include "scratch_dir.hpp"
  const fs::path dir = tamp::test::unique_temp_dir("tamp_offload");
#include "scratch_dir.hpp"
  const std::string cfg = std::string(TAMP_SOURCE_DIR) + "/configs/ci/tiny.toml";
#include "scratch_dir.hpp"
  for (const char* probe : {"", " --set probe.sliding=true --set material.friction=0.5"}) {
#include "scratch_dir.hpp"
    const auto host = last_json_line(std::string(TAMP_BINARY) + " run " + cfg + probe + " -o " +
#include "scratch_dir.hpp"
                                         (dir / "host.h5").string() + " --threads 2",
#include "scratch_dir.hpp"
                                     dir / "host.out");
#include "scratch_dir.hpp"
    const auto dev = last_json_line(offload + " run " + cfg + probe + " -o " +
#include "scratch_dir.hpp"
                                        (dir / "dev.h5").string() + " --threads 2",
#include "scratch_dir.hpp"
                                    dir / "dev.out");
#include "scratch_dir.hpp"
    expect_same_numbers(host, dev);
#include "scratch_dir.hpp"
  }
#include "scratch_dir.hpp"
  // Plain DEM in a periodic box (bench-scene keeps the arrays resident between rebuilds).
#include "scratch_dir.hpp"
  {
#include "scratch_dir.hpp"
    std::ofstream p(dir / "pack.txt");
#include "scratch_dir.hpp"
    const int k = 6;
#include "scratch_dir.hpp"
    const double a = 1.98e-3;
#include "scratch_dir.hpp"
    p << k * k * k << " " << k * a << " " << k * a << " " << k * a << "\n";
#include "scratch_dir.hpp"
    for (int i = 0; i < k; ++i)
#include "scratch_dir.hpp"
      for (int j = 0; j < k; ++j)
#include "scratch_dir.hpp"
        for (int l = 0; l < k; ++l)
#include "scratch_dir.hpp"
          p << (i + 0.5 + 0.01 * ((j + l) % 3)) * a << " " << (j + 0.5) * a << " "
#include "scratch_dir.hpp"
            << (l + 0.5 - 0.01 * (i % 2)) * a << " " << 1e-3 * (1.0 + 0.02 * ((i + j + l) % 5))
#include "scratch_dir.hpp"
            << "\n";
#include "scratch_dir.hpp"
  }
#include "scratch_dir.hpp"
  for (const char* mode : {"frictionless", "mindlin"}) {
#include "scratch_dir.hpp"
    const std::string args = std::string(" bench-scene ") + (dir / "pack.txt").string() +
#include "scratch_dir.hpp"
                             " --steps 300 --json --mode " + mode;
#include "scratch_dir.hpp"
    expect_same_numbers(last_json_line(TAMP_BINARY + args, dir / "h.out"),
#include "scratch_dir.hpp"
                        last_json_line(offload + args, dir / "d.out"));
#include "scratch_dir.hpp"
  }
#include "scratch_dir.hpp"
  fs::remove_all(dir);
#include "scratch_dir.hpp"
}
