// libFuzzer harness for the sweep-grid reader: plan_sweep on the input as GRID (base.toml beside it), as `tamp sweep` calls it.
// Build and run: tools/fuzz.sh sweep SECONDS (docs/reliability.md, "Hostile input").
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <string_view>

#include "targets.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const std::filesystem::path dir = tamp::fuzz::scratch_dir();
  const std::string_view bytes(reinterpret_cast<const char*>(data), size);
  const std::string problem = tamp::fuzz::sweep_input(bytes, dir).problem;
  if (!problem.empty()) {
    std::fprintf(stderr, "fuzz_sweep: %s\n", problem.c_str());
    std::abort();
  }
  return 0;
}
