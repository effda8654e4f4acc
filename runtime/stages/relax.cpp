#include "runtime/stages/relax.hpp"

#include "runtime/measure/reductions.hpp"
#include "runtime/scene/inertia.hpp"
#include "runtime/stages/time_step.hpp"

namespace tamp {

StageTiming relax_overlaps(Scene& s, const PrepareConfig& p, History& h, Progress& pr) {
  return run_alone(RelaxStage(p), s, h, pr);
}

void RelaxStage::begin(Scene& s) {
  s.set_model(ContactModel::Frictionless);
  s.local_damping = p_.local_damping;
  for (int w = 0; w < 6; ++w) s.walls.velocity[w] = 0.0;
  s.domain.rate = {};
  s.rebuild();
  s.compute_forces();
}

bool RelaxStage::step(Scene& s, History& h, Progress& pr) {
  const long k = timing.steps;
  if (k >= p_.relax_steps) return true;
  if (k % p_.check_interval == 0) update_time_step(s, p_.time_step_safety, p_.confining_stress);
  s.step();
  if ((k + 1) % p_.relax_reset_interval == 0) s.zero_velocities();
  if ((k + 1) % p_.check_interval == 0) {
    stability_guard(s);
    pr.update("relax", s.step_count, unbalanced_ratio(s), 0.0,
              static_cast<double>(k + 1) / p_.relax_steps);
  }
  if (h.due(k + 1)) h.record(s, StageKind::Relax, 0.0);
  ++timing.steps;
  return timing.steps >= p_.relax_steps;
}

}  // namespace tamp
