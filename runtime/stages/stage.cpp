#include "runtime/stages/stage.hpp"

#include <chrono>

namespace tamp {

namespace {
double elapsed_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}
}  // namespace

void run_stage(Stage& stage, Scene& s, History& h, Progress& pr,
               const std::function<void()>& at_boundary) {
  const auto t0 = std::chrono::steady_clock::now();
  const double before = stage.timing.wall_s;  // from earlier sessions of a resumed run
  const auto boundary = [&] {
    stage.timing.wall_s = before + elapsed_since(t0);
    if (at_boundary) at_boundary();
  };
  if (!stage.started) {
    boundary();
    stage.begin(s);
    stage.started = true;
  }
  while (!stage.step(s, h, pr)) boundary();
  stage.timing.wall_s = before + elapsed_since(t0);
}

StageTiming run_alone(Stage&& stage, Scene& s, History& h, Progress& pr) {
  run_stage(stage, s, h, pr);
  return stage.timing;
}

}  // namespace tamp
