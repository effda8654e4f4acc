// MPI mode of `tamp sweep` (built with -DTAMP_MPI=ON): ranks take runs dynamically. MPI only
// hands out run indices; the results go through the shared filesystem like any sweep's.
#include <chrono>
#include <filesystem>
#include <iostream>
#include <optional>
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

// Rank 0: runs its own share one at a time and answers the workers between polls.
int coordinate(const SweepPlan& plan, const SweepOptions& options, SweepRecord& record,
               const std::vector<std::size_t>& todo, int n_ranks) {
  std::size_t next = 0, finished = 0;
  int failed = 0, workers = n_ranks - 1;
  std::optional<ChildRun> own;
  const auto report = [&](std::size_t run, bool ok) {
    failed += !ok;
    record.refresh();
    std::cerr << "tamp sweep: [" << ++finished << "/" << todo.size() << "] " << record.describe(run)
              << std::endl;
  };
  while (workers > 0 || own || next < todo.size()) {
    bool busy = false;
    if (!own && next < todo.size()) {
      own = start_run(plan, options, todo[next++]);
      busy = true;
    }
    int status = 0;
    if (own && child_ended(*own, status)) {
      report(own->run, finish_run(plan, *own, status));
      own.reset();
      busy = true;
    }
    int flag = 0;
    MPI_Status st;
    MPI_Iprobe(MPI_ANY_SOURCE, kRequestTag, MPI_COMM_WORLD, &flag, &st);
    if (flag) {
      int msg[2];
      MPI_Recv(msg, 2, MPI_INT, st.MPI_SOURCE, kRequestTag, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
      if (msg[0] >= 0) report(static_cast<std::size_t>(msg[0]), msg[1] != 0);
      const int work = next < todo.size() ? static_cast<int>(todo[next++]) : kNoMore;
      MPI_Send(&work, 1, MPI_INT, st.MPI_SOURCE, kWorkTag, MPI_COMM_WORLD);
      workers -= work == kNoMore;
      busy = true;
    }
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
  const std::vector<std::size_t> todo = runs_to_do(plan, record, options.shard);
  make_sweep_dir(plan);

  MPI_Init(nullptr, nullptr);
  int rank = 0, n_ranks = 1;
  MPI_Comm_rank(MPI_COMM_WORLD, &rank);
  MPI_Comm_size(MPI_COMM_WORLD, &n_ranks);
  int failed = 0;
  try {
    if (rank == 0) {
      record.update();
      std::cerr << "tamp sweep: " << todo.size() << " runs to do over " << n_ranks << " MPI ranks, "
                << record.n_done() << " of " << plan.runs.size() << " done, in " << plan.dir
                << std::endl;
      failed = coordinate(plan, options, record, todo, n_ranks);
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
