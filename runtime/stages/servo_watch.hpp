// Detects a stress servo that overcorrects (prepare.servo_gain too high for the sample): the
// stress error of a wall, or of a periodic cell edge, reversing sign every few steps at an
// amplitude that does not decay, instead of the smooth approach of a stable servo.
//
// Measured on configs/ci/tiny.toml's mixture (docs/methods.md, "Where methods fail"): at the
// default gain 0.5 the error never changes sign within a step window; from gain 1 up the
// walls chatter at a period of 3 to 6 steps between their speed caps with 10 % to 80 % stress
// error, and compression never converges.
#pragma once
#include <array>
#include <string>

#include "runtime/scene/scene.hpp"

namespace tamp {

class StateIO;

class ServoWatch {
 public:
  // Judged over windows of `window` steps: oscillating when, in two consecutive windows, one
  // channel reversed sign at least window / 10 times (a mean period of 20 steps or less), the
  // largest stress error seen at the checks stayed at or above amplitude_floor, and the second
  // window's is at least half the first's (not decaying).
  explicit ServoWatch(long window = 500, double amplitude_floor = 1e-2);
  // Every step, after the servo: each channel's command, whose sign is its stress error's.
  void step(const std::array<double, 6>& command);
  // At each convergence check: the largest relative stress error of the servoed walls.
  void check(double stress_error) { amplitude_ = std::max(amplitude_, stress_error); }
  bool oscillating() const { return channel_ >= 0; }
  // Once oscillating: which channel (0..5), its reversals in the last window, the amplitude.
  int channel() const { return channel_; }
  long reversals() const { return found_reversals_; }
  double amplitude() const { return found_amplitude_; }
  long window() const { return window_; }
  void io(StateIO& a, const std::string& prefix);

 private:
  long window_;
  double floor_;
  long steps_ = 0;
  std::array<int, 6> sign_{};
  std::array<long, 6> reversals_{};
  std::array<int, 6> chattered_{};  // 1: the previous window chattered on this channel
  double amplitude_ = 0.0, previous_amplitude_ = 0.0;
  int channel_ = -1;
  long found_reversals_ = 0;
  double found_amplitude_ = 0.0;
};

// The servo commands of a scene as ServoWatch reads them: the outward speed of each active wall
// (positive when its stress is above the target), or a periodic cell's three edge strain rates.
std::array<double, 6> servo_commands(const Scene& s, const std::array<bool, 6>& active);

// "servo oscillation ...: prepare.servo_gain = G is too high ...; lower prepare.servo_gain".
std::string servo_oscillation_message(const ServoWatch& w, const Scene& s, double servo_gain);

}  // namespace tamp
