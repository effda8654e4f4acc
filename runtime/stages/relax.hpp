// The overlap relaxation (docs/protocol.md, step 2).
#pragma once
#include "runtime/io/config.hpp"
#include "runtime/stages/stage.hpp"

namespace tamp {

// Resets translational and angular velocities every `reset_interval` steps (walls fixed).
class RelaxStage : public Stage {
 public:
  explicit RelaxStage(const PrepareConfig& p) : Stage(StageKind::Relax, "relax"), p_(p) {}
  void begin(Scene& s) override;
  bool step(Scene& s, History& h, Progress& pr) override;
  void io(StateIO&) override {}  // the loop counter (timing.steps) is all its state
 private:
  PrepareConfig p_;
};

// RelaxStage from its start to its end.
StageTiming relax_overlaps(Scene& s, const PrepareConfig& p, History& h, Progress& pr);

}  // namespace tamp
