// `tamp run`: one config from a mixture (or a packing file) to G0, with every measurement,
// written to the HDF5 contract file and summarised as one JSON object.
#pragma once
#include <csignal>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>

#include "runtime/io/config.hpp"

namespace tamp {

// How a run is driven beyond its config.
struct RunOptions {
  int threads = 0;  // OpenMP threads; 0: OpenMP's default
  // Continue from checkpoint_path(out_path) when it exists (refused, naming the keys, when its
  // config differs in a key that changes the result); start afresh, saying so, when it does not.
  bool resume = false;
  // Polled at every step boundary; once non-zero the run writes a checkpoint and throws
  // RunInterrupted. The app points it at the flag that its SIGTERM/SIGINT handler sets.
  const volatile std::sig_atomic_t* stop = nullptr;
  // Stop likewise at the first step boundary with step count >= this (tests); < 0: never.
  long stop_at_step = -1;
  // A line for stderr once every input has been checked and the run begins (the app's note on
  // busy cores): a refused run prints only its error.
  std::string start_notice;
  // > 0: once the sample is known, at most one thread per this many spheres (tamp run without
  // --threads), saying so in place of start_notice when that lowers the count.
  std::int64_t spheres_per_thread = 0;
};

// tamp run's default: below about 3000 spheres a thread, a whole run's steps are too short for
// a second thread to pay for its barriers (docs/performance.md, "Threads").
inline constexpr std::int64_t kSpheresPerThread = 3000;

// The threads for a sample of `spheres` on at most `threads`: one per `per` spheres, at least 1.
inline int threads_for_size(std::int64_t spheres, int threads, std::int64_t per) {
  const std::int64_t k = per > 0 ? spheres / per : threads;
  return static_cast<int>(k < 1 ? 1 : (k < threads ? k : threads));
}

// A run stopped on request at a step boundary; its checkpoint is written and complete.
// Exit status of `tamp run` stopped by SIGTERM/SIGINT after writing its checkpoint (EX_TEMPFAIL:
// try again later, with --resume).
inline constexpr int kExitInterrupted = 75;
struct RunInterrupted : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// Runs the whole protocol. Writes out_path (and its .xdmf) only when the run finishes, then
// removes its checkpoint; a failed run throws (std::runtime_error, one line) and leaves no
// output file. With an out_path, checkpoints go to checkpoint_path(out_path) (config keys
// output.checkpoint_interval and output.checkpoint_steps); see docs/reliability.md.
nlohmann::json run_protocol(const Config& cfg, const std::string& out_path,
                            const RunOptions& options);
nlohmann::json run_protocol(const Config& cfg, const std::string& out_path, int threads);

// Summary of a result file, as `tamp info` prints it.
nlohmann::json result_summary(const std::string& path);

}  // namespace tamp
