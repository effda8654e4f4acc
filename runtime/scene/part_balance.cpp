#include "runtime/scene/part_balance.hpp"

#include <algorithm>
#include <cmath>
#include <utility>

#include "kernels/pair_forces_simd.hpp"

namespace tamp {

namespace {
std::int64_t parts_of(const PairList& list) {
  return list.part_start.size() >= 2 ? static_cast<std::int64_t>(list.part_start.size()) - 1 : 0;
}
}  // namespace

double* PartBalance::seconds(const PairList& list) {
  const std::int64_t T = parts_of(list);
  if (T < 2) return nullptr;
  if (seconds_.size() != static_cast<std::size_t>(T * kPartSecondsStride)) {
    seconds_.assign(static_cast<std::size_t>(T * kPartSecondsStride), 0.0);
    restart();
  }
  return seconds_.data();
}

void PartBalance::restart() {
  std::fill(seconds_.begin(), seconds_.end(), 0.0);
  steps_ = 0;
  pending_ = -1;
}

void PartBalance::after_step(PairList& list) {
  const std::int64_t T = parts_of(list);
  if (T < 2 || seconds_.size() != static_cast<std::size_t>(T * kPartSecondsStride)) return;
  if (++steps_ < kWindow) return;
  std::vector<double>& tau = current_;  // reused: no allocation per window
  tau.resize(static_cast<std::size_t>(T));
  double sum = 0.0;
  std::int64_t slowest = 0;
  for (std::int64_t t = 0; t < T; ++t) {
    tau[t] = seconds_[t * kPartSecondsStride];
    sum += tau[t];
    if (tau[t] > tau[slowest]) slowest = t;
  }
  std::fill(seconds_.begin(), seconds_.end(), 0.0);
  steps_ = 0;
  const double mean = sum / static_cast<double>(T);
  const bool over = mean > 0.0 && std::isfinite(sum) && tau[slowest] > mean * (1.0 + kTolerance);
  // One window can be slow on one core for reasons that do not recur (the VM's other
  // tenants, an interrupt): the boundaries move only when the same part was the slowest by
  // over the tolerance in two windows in a row, at the rates of both windows together.
  if (!over || slowest != pending_ || previous_.size() != tau.size()) {
    pending_ = over ? slowest : -1;
    std::swap(previous_, current_);
    return;
  }
  pending_ = -1;
  // Time per pair of each part; a part without pairs gets the mean rate of the others.
  PartCost c;
  c.start = list.part_start;
  c.rate.assign(static_cast<std::size_t>(T), 0.0);
  double rate_sum = 0.0;
  int rated = 0;
  for (std::int64_t t = 0; t < T; ++t) {
    const std::int64_t pairs = list.row_start[c.start[t + 1]] - list.row_start[c.start[t]];
    if (pairs > 0) {
      c.rate[t] = (tau[t] + previous_[t]) / static_cast<double>(pairs);
      rate_sum += c.rate[t];
      ++rated;
    }
  }
  if (rated == 0 || !(rate_sum > 0.0)) return;
  for (std::int64_t t = 0; t < T; ++t)
    if (!(c.rate[t] > 0.0)) c.rate[t] = rate_sum / rated;
  cost_ = std::move(c);
  build_gather_parts(list, static_cast<int>(T), &cost_);
  ++moves_;
}

const PartCost* PartBalance::cost(std::int64_t particles) const {
  const bool ok = cost_.rate.size() + 1 == cost_.start.size() && !cost_.rate.empty() &&
                  cost_.start.back() == particles;
  return ok ? &cost_ : nullptr;
}

void PartBalance::reset() {
  cost_ = PartCost{};
  restart();
}

}  // namespace tamp
