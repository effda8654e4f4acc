// Isotropic compression by stress servos on the walls or the periodic cell (docs/protocol.md,
// step 3).
#pragma once
#include "runtime/stages/servo.hpp"
#include "runtime/stages/servo_watch.hpp"
#include "runtime/io/config.hpp"
#include "runtime/stages/stage.hpp"

namespace tamp {

// Servo-controlled isotropic compression until both equilibrium criteria hold.
class CompressStage : public Stage {
 public:
  explicit CompressStage(const PrepareConfig& p);
  void begin(Scene& s) override;
  bool step(Scene& s, History& h, Progress& pr) override;
  void io(StateIO& a) override;
 private:
  void set_speed_cap(const Scene& s);
  PrepareConfig p_;
  Servo servo_;
  CellServo cell_servo_;  // instead of servo_ for a periodic cell
  double rmin_ = 0.0;  // m, smallest radius (automatic wall-speed cap)
  ServoWatch watch_;    // stops a servo that overcorrects (prepare.servo_gain too high)
};

// CompressStage from its start to its end; throws std::runtime_error on time-out.
StageTiming compress_isotropic(Scene& s, const PrepareConfig& p, History& h, Progress& pr);

}  // namespace tamp
