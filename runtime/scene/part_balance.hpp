// Balances the gather parts of the fused pair region (pair_forces_gathered) by measured time.
//
// The region's threads meet at one barrier after each has computed its part's pairs and rows,
// so a step waits for the slowest part. Parts of equal pair counts need not take equal time:
// blocks of skin pairs are skipped, rows whose partners another core wrote cost cache
// transfers, and the two cores of a VM do not run at the same speed. Each part's time before
// the barrier is summed over windows of kWindow steps; when the same part was the slowest, by
// over kTolerance of the mean, in two windows in a row, the boundaries move so that the rows
// cost the same at each part's measured time per pair. Which thread sums which particle is
// all that changes: forces keep their bits (FusedGather tests), so a run's results do not
// depend on these timings.
#pragma once
#include <cstdint>
#include <vector>

#include "kernels/aligned.hpp"
#include "kernels/pair_list.hpp"

namespace tamp {

class PartBalance {
 public:
  static constexpr int kWindow = 16;          // steps a measurement sums
  static constexpr double kTolerance = 0.03;  // slowest / mean - 1 that moves the boundaries

  // The kernel's per-part accumulator for `list` (pair_forces_gathered's part_seconds);
  // null where there is one part.
  double* seconds(const PairList& list);
  // After a step's forces: counts the step, and at the end of a window moves the boundaries
  // of `list` if its parts took unequal times.
  void after_step(PairList& list);
  // The last measured rates, for a new list of these `particles` in the same order (a
  // rebuild or near refresh; build_pair_list's parts_cost); null if there are none.
  const PartCost* cost(std::int64_t particles) const;
  // A new list was made: a new window.
  void new_list() { restart(); }
  // The particles were reordered (or loaded): the measured rates no longer apply.
  void reset();
  std::int64_t moves() const { return moves_; }

 private:
  AlignedVector<double> seconds_;  // kPartSecondsStride per part
  int steps_ = 0;
  std::int64_t pending_ = -1;      // the slowest part of the last window if it was over, else -1
  std::vector<double> current_, previous_;  // this and the last window's times per part, s
  PartCost cost_;                  // the last measured rates and the parts they were timed on
  std::int64_t moves_ = 0;
  void restart();
};

}  // namespace tamp
