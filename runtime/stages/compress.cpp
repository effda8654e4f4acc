#include "runtime/stages/compress.hpp"

#include <algorithm>
#include <sstream>
#include <stdexcept>

#include "runtime/io/checkpoint.hpp"
#include "runtime/measure/reductions.hpp"
#include "runtime/scene/inertia.hpp"
#include "runtime/stages/equilibrium.hpp"
#include "runtime/stages/time_step.hpp"

namespace tamp {

StageTiming compress_isotropic(Scene& s, const PrepareConfig& p, History& h, Progress& pr) {
  return run_alone(CompressStage(p), s, h, pr);
}

CompressStage::CompressStage(const PrepareConfig& p)
    : Stage(StageKind::Compress, "compress"),
      p_(p),
      watch_(5 * p.check_interval, 10.0 * p.stress_tolerance) {
  servo_.target = cell_servo_.target = p.confining_stress;
  servo_.gain = cell_servo_.gain = p.servo_gain;
}

void CompressStage::set_speed_cap(const Scene& s) {
  // Automatic: a wall moves at most 1e-3 of the smallest radius per step. A cell edge strains
  // at most as fast as a pair of opposite walls at that speed.
  servo_.v_max = p_.max_wall_speed > 0 ? p_.max_wall_speed : 1e-3 * rmin_ / s.dt;
  const auto L = s.box_lengths();
  cell_servo_.rate_max = 2.0 * servo_.v_max / std::max({L[0], L[1], L[2]});
}

void CompressStage::begin(Scene& s) {
  s.set_model(ContactModel::Frictionless);
  s.local_damping = p_.local_damping;
  if (s.list.n_particles != s.ps.n) s.rebuild();
  s.compute_forces();
  update_time_step(s, p_.time_step_safety, p_.confining_stress);
  rmin_ = min_radius(s);
  set_speed_cap(s);
}

bool CompressStage::step(Scene& s, History& h, Progress& pr) {
  const long k = timing.steps;
  if (k % p_.check_interval == 0) {
    update_time_step(s, p_.time_step_safety, p_.confining_stress);
    set_speed_cap(s);
  }
  if (s.periodic_cell()) cell_servo_.apply(s);
  else servo_.apply(s);
  watch_.step(servo_commands(s, servo_.active));
  s.step();
  ++timing.steps;
  if (h.due(k + 1)) h.record(s, StageKind::Compress, 0.0);
  if ((k + 1) % p_.check_interval == 0) {
    stability_guard(s);
    const double ub = unbalanced_ratio(s);
    const double se = max_stress_error(s, p_.confining_stress, servo_.active);
    watch_.check(se);
    if (watch_.oscillating())
      throw std::runtime_error(servo_oscillation_message(watch_, s, p_.servo_gain));
    pr.update("compress", s.step_count, ub, se, convergence_fraction(ub, p_.unbalanced_ratio));
    if (ub < p_.unbalanced_ratio && se < p_.stress_tolerance &&
        criteria_hold_now(s, p_, servo_.active)) {
      for (int w = 0; w < 6; ++w) s.walls.velocity[w] = 0.0;
      s.domain.rate = {};
      return true;
    }
  }
  if (timing.steps < p_.max_steps) return false;
  std::ostringstream msg;
  msg << "preparation did not reach equilibrium within prepare.max_steps = " << p_.max_steps
      << " steps (unbalanced ratio " << unbalanced_ratio(s) << " vs " << p_.unbalanced_ratio
      << ", " << (s.periodic_cell() ? "cell" : "wall") << " stress error "
      << max_stress_error(s, p_.confining_stress, servo_.active)
      << " vs " << p_.stress_tolerance << ")";
  throw std::runtime_error(msg.str());
}

void CompressStage::io(StateIO& a) {
  a("compress.v_max", servo_.v_max);
  a("compress.rmin", rmin_);
  watch_.io(a, "compress.servo_watch");
  if (a.saving() || a.has("compress.rate_max")) a("compress.rate_max", cell_servo_.rate_max);
}

}  // namespace tamp
