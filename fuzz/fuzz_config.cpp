// libFuzzer harness for the config parser: parse_config (TOML text, then "%%" and --set items), as `tamp run` calls it.
// Build and run: tools/fuzz.sh config SECONDS (docs/reliability.md, "Hostile input").
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <string_view>

#include "targets.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view bytes(reinterpret_cast<const char*>(data), size);
  const std::string problem = tamp::fuzz::config_input(bytes).problem;
  if (!problem.empty()) {
    std::fprintf(stderr, "fuzz_config: %s\n", problem.c_str());
    std::abort();
  }
  return 0;
}
