// Running the `tamp` executable from a test: a per-process scratch directory, the exit status
// and the captured stdout / stderr, and small file helpers.
#pragma once
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "scratch_dir.hpp"

namespace tamp::test {

struct CliResult {
  int status;
  std::string out, err;
};

// One directory per test process (ctest runs each test in its own process).
inline std::filesystem::path scratch() {
  static const std::filesystem::path d = unique_temp_dir("tamp_test");
  return d;
}

inline std::string slurp(const std::filesystem::path& p) {
  std::ifstream f(p);
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}

// One shell command line (a single command: the redirections apply to its last part).
inline CliResult run_command(const std::string& command_line) {
  const auto out = scratch() / "stdout", err = scratch() / "stderr";
  const std::string cmd = command_line + " >" + out.string() + " 2>" + err.string();
  const int rc = std::system(cmd.c_str());
  return {WIFEXITED(rc) ? WEXITSTATUS(rc) : -1, slurp(out), slurp(err)};
}

// `launcher` (e.g. "mpirun -np 2 ") goes in front of the executable.
inline CliResult run_tamp(const std::string& args, const std::string& launcher = "") {
  return run_command(launcher + std::string(TAMP_BINARY) + " " + args);
}

inline std::filesystem::path write_scratch(const std::string& name, const std::string& text) {
  const auto p = scratch() / name;
  std::ofstream(p) << text;
  return p;
}

}  // namespace tamp::test
