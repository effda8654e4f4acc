// MPI mode of `tamp sweep` (built with -DTAMP_MPI=ON): ranks take runs dynamically. MPI only
// hands out run indices; the results go through the shared filesystem like any sweep's.
#include <chrono>
#include <filesystem>
#include <iostream>
#include <optional>
#include <set>
#include <stdexcept>
#include <thread>

#include "runtime/sweep/sweep.hpp"

#ifdef TAMP_MPI
#include <mpi.h>
#endif

namespace tamp {

#ifndef TAMP_MPI

int run_sweep_mpi(const SweepPlan&, const SweepOptions&) {
  throw std::runtime_error(
      "sweep: started under MPI, but this tamp was built without MPI (configure with "
      "-DTAMP_MPI=ON), or run it without mpirun");
}

#else

namespace {
constexpr int kRequestTag = 1;  // worker -> rank 0: {finished run or -1, succeeded}
constexpr int kWorkTag = 2;     // rank 0 -> worker: run index, or kNoMore
constexpr int kNoMore = -1;

// Rank 0: runs its own share one at a time and answers the workers between polls. A worker
// that asks while nothing is to do waits for its answer while runs are in flight anywhere: a
// finished seed may make a [more_seeds] run needed.
int coordinate(const SweepPlan& plan, const SweepOptions& options, SweepRecord& record,
               int n_ranks) {
  std::set<std::size_t> started;  // each run once in this sweep
  const auto take = [&]() -> std::optional<std::size_t> {
    for (const std::size_t i : runs_to_do(plan, record, options.shard))
      if (started.insert(i).second) return i;
    return std::nullopt;
  };
  std::size_t finished = 0;
  int failed = 0, workers = n_ranks - 1;  // workers: not yet told kNoMore
  std::vector<int> idle;                  // workers waiting for an answer
  std::optional<ChildRun> own;
  const auto report = [&](std::size_t run, bool ok) {
    failed += !ok;
    record.refresh();
    ++finished;
    std::size_t planned = started.size();  // finished, in flight, and still to start
    for (const std::size_t i : runs_to_do(plan, record, options.shard))
      planned += !started.count(i);
    std::cerr << "tamp sweep: [" << finished << "/" << planned << "] " << record.describe(run)
              << std::endl;
  };
  while (true) {
    bool busy = false;
    if (!own)
      if (const auto run = take()) {
        own = start_run(plan, options, *run);
        busy = true;
      }
    int status = 0;
    if (own && child_ended(*own, status)) {
      report(own->run, finish_run(plan, *own, status));
      own.reset();
      busy = true;
      continue;  // its seeds may be needed now: rank 0 takes the next run first
    }
    int flag = 0;
    MPI_Status st;
    MPI_Iprobe(MPI_ANY_SOURCE, kRequestTag, MPI_COMM_WORLD, &flag, &st);
    if (flag) {
      int msg[2];
      MPI_Recv(msg, 2, MPI_INT, st.MPI_SOURCE, kRequestTag, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
      if (msg[0] >= 0) report(static_cast<std::size_t>(msg[0]), msg[1] != 0);
      idle.push_back(st.MPI_SOURCE);
      busy = true;
    }
    while (!idle.empty()) {
      const auto run = take();
      const bool in_flight = own || workers > static_cast<int>(idle.size());
      if (!run && in_flight) break;
      const int work = run ? static_cast<int>(*run) : kNoMore;
      MPI_Send(&work, 1, MPI_INT, idle.back(), kWorkTag, MPI_COMM_WORLD);
      idle.pop_back();
      workers -= work == kNoMore;
    }
    if (!own && workers == 0) break;
    // Idle rank 0 sleeps between polls, instead of spinning in a blocking MPI call.
    if (!busy) std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return failed;
}

void work(const SweepPlan& plan, const SweepOptions& options) {
  int msg[2] = {-1, 0};
  while (true) {
    MPI_Send(msg, 2, MPI_INT, 0, kRequestTag, MPI_COMM_WORLD);
    int run = kNoMore;
    MPI_Recv(&run, 1, MPI_INT, 0, kWorkTag, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
    if (run == kNoMore) return;
    const ChildRun child = start_run(plan, options, static_cast<std::size_t>(run));
    int status = 0;
    while (!child_ended(child, status)) std::this_thread::sleep_for(std::chrono::milliseconds(50));
    msg[0] = run;
    msg[1] = finish_run(plan, child, status) ? 1 : 0;
  }
}
}  // namespace

int run_sweep_mpi(const SweepPlan& plan, const SweepOptions& options) {
  if (options.jobs != 1)
    throw std::runtime_error(
        "--jobs: not used under MPI, where each rank runs one run at a time "
        "(start more ranks instead)");
  // Every rank reads the same files and fails the same way, before MPI starts.
  SweepRecord record(plan);
  record.scan();
  const std::size_t todo = runs_to_do(plan, record, options.shard).size();
  make_sweep_dir(plan);

  MPI_Init(nullptr, nullptr);
  int rank = 0, n_ranks = 1;
  MPI_Comm_rank(MPI_COMM_WORLD, &rank);
  MPI_Comm_size(MPI_COMM_WORLD, &n_ranks);
  int failed = 0;
  try {
    if (rank == 0) {
      record.update();
      std::cerr << "tamp sweep: " << todo << " runs to do over " << n_ranks << " MPI ranks, "
                << record.n_done() << " of " << plan.runs.size() << " done, in " << plan.dir
                << std::endl;
      failed = coordinate(plan, options, record, n_ranks);
      record.update();
      std::cerr << "tamp sweep: " << record.totals() << std::endl;
    } else {
      work(plan, options);
    }
  } catch (const std::exception& e) {
    // One rank cannot go on alone: the others would wait for it forever.
    std::cerr << "tamp: " << e.what() << std::endl;
    MPI_Abort(MPI_COMM_WORLD, 1);
  }
  MPI_Finalize();
  return failed;
}

#endif

}  // namespace tamp
