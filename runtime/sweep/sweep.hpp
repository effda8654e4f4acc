// `tamp sweep`: a grid of `tamp run`s (DESIGN.md "Sweep grid (contract)").
//
// The per-run result files are the source of truth: a run is finished iff DIR/NAME.h5 exists
// and reads back (`tamp run` writes it by rename only at its end). Everything else is derived
// from what is on disk: DIR/manifest.json (every run with its parameters and status) and, once
// every run is present (or, of [more_seeds], not needed), DIR/summary.csv. A failed run leaves
// DIR/NAME.failed.json (why) and DIR/NAME.log (its stdout and stderr); a rerun retries it. So a sweep can be killed at any
// moment (it loses the runs in flight), rerun, split into shards on a shared filesystem, or
// spread over MPI ranks, and no two processes ever write the same file, except the manifest
// and summary, which are rewritten whole (temp + rename) under a lock on DIR/.sweep.lock.
#pragma once
#include <sys/types.h>

#include <chrono>
#include <cstddef>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <utility>
#include <vector>

#include "runtime/io/config.hpp"

namespace tamp {

struct SweepRun {
  std::size_t index = 0;               // position in the grid's expansion (last axis fastest)
  std::vector<std::string> overrides;  // "key=value": [set] first, then one per axis
  std::vector<std::pair<std::string, std::string>> parameters;  // varied key, TOML literal
  std::string name;         // file stem, unique within the sweep
  std::string config_text;  // the config the child `tamp run` will run (canonical)
  // A [more_seeds] run: the runs of its point's [grid] seeds, whose G0 decide whether it is run;
  // empty for a [grid] run.
  std::vector<std::size_t> point_seeds;
};

struct SweepPlan {
  std::string grid_path;
  std::string base_path;  // absolute, so that children and results do not depend on the cwd
  std::string dir;        // output directory
  std::vector<std::string> fixed;        // [set]
  std::vector<std::string> varied_keys;  // [grid] keys, in file order
  // The [grid]'s runs, then each point's [more_seeds] runs (point by point, in grid order).
  std::vector<SweepRun> runs;
  std::vector<std::string> more_seeds;  // [more_seeds] "sample.seed" values
  double g0_spread = 0;                 // [more_seeds] g0_spread
};

// The spread of G0 over a point's seeds that [more_seeds] compares with g0_spread:
// (max - min) / |mean|; infinite where a value is not finite or the mean is 0 (cannot tell).
double seed_spread(const std::vector<double>& g0);

// Reads and validates the grid and every run's config (base + overrides), so that bad input
// fails before anything runs or is written. dir empty: the grid file's path without extension.
SweepPlan plan_sweep(const std::string& grid_path, const std::string& dir);

// File stem from the varied parameters: "KEY=VALUE" joined by '_', KEY the last part of the
// dotted key (the full dotted key when two varied keys share it), VALUE the canonical literal
// with quotes, brackets and spaces dropped ("[0.5, 1.5]" -> "0.5,1.5") and any character
// outside [A-Za-z0-9.,+-] written as %XX. Injective for the values of one key. No
// parameters: "run".
std::string run_name(const std::vector<std::pair<std::string, std::string>>& parameters);

// --shard I/N: shard I (1-based) of N takes the runs with index % N == I - 1.
struct Shard {
  int index = 1, count = 1;
};
Shard parse_shard(const std::string& text);  // throws std::runtime_error, one line
bool in_shard(std::size_t run_index, const Shard& shard);

struct SweepOptions {
  std::string executable;   // the tamp binary the runs are started with
  int jobs = 1;             // runs at once on this machine (local mode)
  int threads_per_run = 1;  // `tamp run --threads`
  Shard shard;
};

// What is on disk for each run, kept current by update(); writes manifest.json and summary.csv.
class SweepRecord {
 public:
  explicit SweepRecord(const SweepPlan& plan) : plan_(plan) {}
  // Rescans the runs not yet known to be done. A result made with another config than the
  // run's is an error (one line naming the file and the first differing key): reusing it
  // would be wrong and overwriting it would lose it.
  void scan();
  bool done(std::size_t run) const { return done_.count(run) > 0; }
  // Whether a run is to be run, as of the last scan: a [grid] run always; a [more_seeds] run
  // once its point's seeds are all done, where their G0 spread by more than plan.g0_spread.
  enum class Need { yes, no, undecided };
  Need need(std::size_t run) const;
  // Every run done or not needed: summary.csv is written.
  bool complete() const;
  // "done", "failed" (DIR/NAME.failed.json, no result), "interrupted" (the sidecar says the run
  // exited 75 after writing DIR/NAME.ckpt: a rerun resumes it), "pending", and for a
  // [more_seeds] run not done "waiting" (its point's seeds are not all done) or "not_needed"
  // (their G0 agree within g0_spread); as of the last scan.
  std::string status(std::size_t run) const;
  // scan(), then rewrites manifest.json, and summary.csv when complete(); under the
  // directory lock, so that concurrent shards leave the newest state behind.
  void update();
  // update() between runs: a manifest or summary that cannot be written is a warning on stderr
  // (both are derived from the runs' files, and the next update rewrites them), so that the
  // runs in flight go on; the sweep's last update() throws.
  void refresh();
  // One line for a finished run: "NAME: done in 3.2 s (G0 = ...)" or "NAME: FAILED ...".
  std::string describe(std::size_t run) const;
  std::size_t n_done() const { return done_.size(); }
  std::size_t n_failed() const { return n_with("failed"); }
  std::size_t n_interrupted() const { return n_with("interrupted"); }
  // "3 of 4 runs done, 1 failed; summary.csv waits for the rest" (with [more_seeds], the runs
  // not needed are left out of the count, and those waiting named).
  std::string totals() const;

 private:
  nlohmann::json failure(std::size_t run) const;  // the sidecar, or null
  std::string summary_csv() const;                // of the done runs, varied keys first
  std::size_t n_with(const std::string& status_name) const;
  const SweepPlan& plan_;
  std::map<std::size_t, nlohmann::json> done_;  // run index -> result summary
};

// The runs of this shard that are needed and not done: in index order, but each [more_seeds] run
// right after the last of its point's seeds, so that it follows them while the grid goes on.
// A shard's [more_seeds] run waits for its point's seeds in other shards: rerun the shard once
// they are done.
std::vector<std::size_t> runs_to_do(const SweepPlan& plan, const SweepRecord& record,
                                    const Shard& shard);

// The command line of one run: EXE run BASE -o DIR/NAME.h5 --threads T --set KEY=VALUE...
// (output.progress=false first, then the run's overrides).
std::vector<std::string> run_command(const SweepPlan& plan, const SweepOptions& options,
                                     std::size_t run);

// One run as a child process (`tamp run --resume`), stdout and stderr to DIR/NAME.log. The child
// gets SIGTERM when the sweep dies (PR_SET_PDEATHSIG): it writes its checkpoint and exits 75.
// Until it has, it holds an flock on its log, on which a rerun's start_run waits, so that no
// two processes ever write one run's files.
struct ChildRun {
  pid_t pid = -1;
  std::size_t run = 0;
  std::chrono::steady_clock::time_point start;
};
ChildRun start_run(const SweepPlan& plan, const SweepOptions& options, std::size_t run);
// Non-blocking: true once the child has ended, with its wait status.
bool child_ended(const ChildRun& child, int& wait_status);
// Records the outcome: removes DIR/NAME.failed.json on success, writes it on failure or
// interruption (exit 75). Returns true on success (exit 0 and a result that reads back).
bool finish_run(const SweepPlan& plan, const ChildRun& child, int wait_status);

// Creates DIR (plan.dir) and checks that files can be written in it, before any run starts;
// throws "DIR: ..." naming the OS reason.
void make_sweep_dir(const SweepPlan& plan);

// Runs this shard's unfinished runs, options.jobs at a time, each once, and the [more_seeds] runs
// that the finished ones make needed; one status line per finished run on stderr. Returns the
// number of runs of this shard that failed.
int run_sweep(const SweepPlan& plan, const SweepOptions& options);

// True when started by an MPI launcher with more than one process (Open MPI, MPICH, Slurm PMI).
bool launched_by_mpi();
// MPI mode: rank 0 hands out run indices dynamically and runs them too; every rank runs one at
// a time. Rank 0 writes the manifest and summary and returns the number of failed runs; the
// other ranks return 0. Throws when tamp was built without TAMP_MPI.
int run_sweep_mpi(const SweepPlan& plan, const SweepOptions& options);

}  // namespace tamp
