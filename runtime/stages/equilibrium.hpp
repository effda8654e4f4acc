// The preparation's equilibrium criteria (docs/protocol.md): the unbalanced ratio and the
// stress error of the servoed walls or cell edges, each below its tolerance.
#pragma once
#include <array>

#include "runtime/scene/scene.hpp"
#include "runtime/io/config.hpp"

namespace tamp {

// Over the walls in `which`; for a periodic cell over the axes of those walls, from the cell's
// Love-Weber stress.
double max_stress_error(const Scene& s, double target, const std::array<bool, 6>& which);
// Whether both equilibrium criteria hold at the current positions. A stage's convergence test
// reads the forces its last step computed before moving the particles (and the walls or the
// cell), so a pass is confirmed at fresh forces before the stage reports equilibrium.
bool criteria_hold_now(Scene& s, const PrepareConfig& p, const std::array<bool, 6>& which);
// Progress towards the unbalanced-ratio criterion on a log scale.
double convergence_fraction(double ub, double target);

}  // namespace tamp
