// A scratch directory no other process can be given: mkdtemp's, not one named after the pid.
// PIDs come round again (CI runs the suite twice, once per build type), and a directory left
// by an earlier process with the same pid handed a test its finished sweep (SweepRun.TwoJobs,
// "0 runs to do"). The creating process removes it when it exits; a forked child that leaves
// by _exit does not.
#pragma once
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

namespace tamp::test {

namespace detail {
struct RemovedAtExit {
  std::filesystem::path path;
  pid_t owner = ::getpid();
  ~RemovedAtExit() {
    std::error_code ec;
    if (::getpid() == owner) std::filesystem::remove_all(path, ec);
  }
};
}  // namespace detail

// `prefix` names the test file, for whoever lists /tmp.
inline std::filesystem::path unique_temp_dir(const std::string& prefix) {
  static std::vector<std::unique_ptr<detail::RemovedAtExit>> made;
  std::string templ = (std::filesystem::temp_directory_path() / (prefix + "_XXXXXX")).string();
  if (!::mkdtemp(templ.data())) throw std::runtime_error("mkdtemp failed for " + templ);
  made.push_back(std::make_unique<detail::RemovedAtExit>());
  made.back()->path = templ;
  return templ;
}

}  // namespace tamp::test
