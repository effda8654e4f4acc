// The time step of the preparation and the probe: the critical step at the current contacts,
// floored by the one a sample at the reference stress will reach.
#pragma once
#include "runtime/scene/scene.hpp"

namespace tamp {

double min_radius(const Scene& s);  // m, smallest sphere

// Critical step of the lightest sphere with six contacts at the overlap that a stress of
// `reference_stress` gives it: the current stiffness underestimates it while overlaps are
// still growing (a sample just touching has k -> 0). With density scaling (s.mass_scaling = f)
// the sphere is the largest one at the floor mass, and the step grows by f^(1/3).
double reference_time_step(const Scene& s, double reference_stress);
// Sets s.dt = safety x min(current critical step, reference step).
void update_time_step(Scene& s, double safety, double reference_stress);

}  // namespace tamp
