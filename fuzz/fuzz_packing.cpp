// libFuzzer harness for the packing-file reader: read_packing, as `tamp bench-scene` and sample.packing call it.
// Build and run: tools/fuzz.sh packing SECONDS (docs/reliability.md, "Hostile input").
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <string_view>

#include "targets.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const std::filesystem::path dir = tamp::fuzz::scratch_dir();
  const std::string_view bytes(reinterpret_cast<const char*>(data), size);
  const std::string problem = tamp::fuzz::packing_input(bytes, dir).problem;
  if (!problem.empty()) {
    std::fprintf(stderr, "fuzz_packing: %s\n", problem.c_str());
    std::abort();
  }
  return 0;
}
