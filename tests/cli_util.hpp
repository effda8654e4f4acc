// Running the `tamp` executable from a test: a per-process scratch directory, the exit status
// and the captured stdout / stderr, and small file helpers.
#pragma once
#include <sys/wait.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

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

// summary.csv as rows of column -> cell (RFC 4180 quoting).
inline std::vector<std::map<std::string, std::string>> read_csv(const std::filesystem::path& p) {
  std::vector<std::vector<std::string>> records(1, std::vector<std::string>(1));
  const std::string text = slurp(p);
  bool quoted = false;
  for (std::size_t k = 0; k < text.size(); ++k) {
    const char c = text[k];
    if (quoted && c == '"' && k + 1 < text.size() && text[k + 1] == '"')
      records.back().back() += c, ++k;
    else if (c == '"')
      quoted = !quoted;
    else if (!quoted && c == ',')
      records.back().emplace_back();
    else if (!quoted && c == '\n')
      records.emplace_back(1);
    else
      records.back().back() += c;
  }
  if (records.back() == std::vector<std::string>(1)) records.pop_back();
  std::vector<std::map<std::string, std::string>> rows;
  for (std::size_t r = 1; r < records.size(); ++r) {
    EXPECT_EQ(records[r].size(), records[0].size()) << p << " row " << r;
    std::map<std::string, std::string> row;
    for (std::size_t c = 0; c < records[0].size() && c < records[r].size(); ++c)
      row[records[0][c]] = records[r][c];
    rows.push_back(row);
  }
  return rows;
}

}  // namespace tamp::test
