// A protocol stage as an object whose loop state is explicit, so a run can stop at any step
// boundary (checkpoint) and re-enter the loop from saved state (resume) with bitwise the same
// future. The paper's protocol is relax overlaps -> isotropic compression (servo walls or
// FIRE) -> triaxial probe (dynamic or linear), one Stage each over one Scene and the shared
// time loop (docs/protocol.md).
#pragma once
#include <functional>
#include <nlohmann/json.hpp>
#include <string>

#include "runtime/scene/scene.hpp"
#include "runtime/stages/history.hpp"
#include "runtime/stages/progress.hpp"

namespace tamp {

struct StageTiming {
  std::string name;
  long steps = 0;
  double wall_s = 0.0;
};

// begin() is the set-up on the stage's first entry (it may rebuild and compute forces but takes
// no step); step() runs one iteration of the loop and returns true when the stage is done (it
// throws std::runtime_error on a time-out); io() visits the loop state; report() adds the
// stage's own result fields to a run's summary once it is done.
class Stage {
 public:
  Stage(StageKind kind, const char* name) : kind(kind) { timing.name = name; }
  virtual ~Stage() = default;
  virtual void begin(Scene& s) = 0;
  virtual bool step(Scene& s, History& h, Progress& pr) = 0;
  virtual void io(StateIO& a) = 0;
  virtual void report(nlohmann::json&) const {}  // most stages have no result fields
  const StageKind kind;
  bool started = false;  // begin() has run
  StageTiming timing;    // steps so far (the loop counter) and wall time, s
};

// Runs a stage from wherever its state stands (begin() first if it has not started) to its
// end, calling at_boundary (if set) at every step boundary: before begin() and after each step
// but the last.
void run_stage(Stage& stage, Scene& s, History& h, Progress& pr,
               const std::function<void()>& at_boundary = {});
// run_stage on a stage of its own, from its start to its end: its timing.
StageTiming run_alone(Stage&& stage, Scene& s, History& h, Progress& pr);

}  // namespace tamp
