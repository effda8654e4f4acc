#include "runtime/stages/equilibrium.hpp"

#include <algorithm>
#include <cmath>

#include "runtime/measure/reductions.hpp"
#include "runtime/stages/servo.hpp"

namespace tamp {

double max_stress_error(const Scene& s, double target, const std::array<bool, 6>& which) {
  double e = 0.0;
  if (s.periodic_cell()) {
    const std::array<double, 3> lw = love_weber_normal_stresses(s);
    for (int a = 0; a < 3; ++a)
      if (which[2 * a] || which[2 * a + 1]) e = std::max(e, std::fabs(lw[a] - target) / target);
    return e;
  }
  const auto sig = wall_stresses(s);
  for (int w = 0; w < 6; ++w)
    if (which[w]) e = std::max(e, std::fabs(sig[w] - target) / target);
  return e;
}

bool criteria_hold_now(Scene& s, const PrepareConfig& p, const std::array<bool, 6>& which) {
  s.update_lists();
  s.compute_forces();
  return unbalanced_ratio(s) < p.unbalanced_ratio &&
         max_stress_error(s, p.confining_stress, which) < p.stress_tolerance;
}

double convergence_fraction(double ub, double target) {
  const double frac = ub > 0 ? std::clamp(std::log(ub) / std::log(target), 0.0, 1.0) : 1.0;
  return frac * frac;
}

}  // namespace tamp
