// What the stages read from a run's config.
#pragma once

namespace tamp {

struct PrepareSettings {
  double confining_stress = 200e3, unbalanced_ratio = 1e-5, stress_tolerance = 1e-3;
  double local_damping = 0.7, time_step_safety = 0.3, servo_gain = 0.5, max_wall_speed = 0.0;
  long relax_steps = 20000, relax_reset_interval = 10, max_steps = 2000000, check_interval = 100;
  long history_interval = 100;
  // FIRE: switch to masses proportional to the radius (set_inertia's `stiffness`) once the
  // unbalanced ratio is below this; 0: never.
  double stiffness_masses_below = 0.0;
};

struct ProbeSettings {
  double shear_strain = 1e-5, strain_rate = 0.0, confining_stress = 200e3, friction = 0.0;
  bool sliding = false;
  double servo_gain = 0.5, local_damping = 0.7;
  long max_steps = 2000000, history_interval = 100;
  double transit_times = 50.0;  // probe duration in elastic-wave transit times (automatic rate)
};

}  // namespace tamp
