#include "runtime/stages/servo_watch.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "runtime/io/checkpoint.hpp"

namespace tamp {

ServoWatch::ServoWatch(long window, double amplitude_floor)
    : window_(std::max(window, 10L)), floor_(amplitude_floor) {}

void ServoWatch::step(const std::array<double, 6>& command) {
  for (int c = 0; c < 6; ++c) {
    const int sign = (command[c] > 0) - (command[c] < 0);
    if (sign != 0 && sign_[c] != 0 && sign != sign_[c]) ++reversals_[c];
    if (sign != 0) sign_[c] = sign;
  }
  if (++steps_ % window_ != 0) return;
  const bool loud = amplitude_ >= floor_;
  for (int c = 0; c < 6 && channel_ < 0; ++c) {
    const bool chatters = loud && reversals_[c] >= window_ / 10;
    if (chatters && chattered_[c] && amplitude_ >= 0.5 * previous_amplitude_) {
      channel_ = c;
      found_reversals_ = reversals_[c];
      found_amplitude_ = amplitude_;
    }
  }
  for (int c = 0; c < 6; ++c) chattered_[c] = loud && reversals_[c] >= window_ / 10;
  reversals_ = {};
  previous_amplitude_ = amplitude_;
  amplitude_ = 0.0;
}

void ServoWatch::io(StateIO& a, const std::string& prefix) {
  a(prefix + ".steps", steps_);
  a(prefix + ".sign", sign_);
  a(prefix + ".reversals", reversals_);
  a(prefix + ".chattered", chattered_);
  a(prefix + ".amplitude", amplitude_);
  a(prefix + ".previous_amplitude", previous_amplitude_);
}

std::array<double, 6> servo_commands(const Scene& s, const std::array<bool, 6>& active) {
  std::array<double, 6> c{};
  if (s.periodic_cell()) {
    for (int a = 0; a < 3; ++a) c[a] = s.domain.rate[a];
    return c;
  }
  for (int w = 0; w < 6; ++w)
    if (active[w]) c[w] = (w % 2 == 0 ? -1.0 : 1.0) * s.walls.velocity[w];
  return c;
}

std::string servo_oscillation_message(const ServoWatch& w, const Scene& s, double servo_gain) {
  static const char* walls[6] = {"x_lo", "x_hi", "y_lo", "y_hi", "z_lo", "z_hi"};
  static const char* edges[3] = {"x", "y", "z"};
  std::ostringstream m;
  m << "servo oscillation at step " << s.step_count << ": the stress error of ";
  if (s.periodic_cell()) m << "the cell's " << edges[w.channel() % 3] << " edge";
  else m << "wall " << walls[w.channel()];
  m << " changed sign " << w.reversals() << " times in the last " << w.window()
    << " steps at up to " << std::round(100.0 * w.amplitude()) << " % of the target, not "
    << "decaying: prepare.servo_gain = " << servo_gain
    << " is too high for this sample (each step overcorrects the error); lower "
       "prepare.servo_gain";
  return m.str();
}

}  // namespace tamp
