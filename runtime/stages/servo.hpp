// Stress servos: the walls' (PFC) and a periodic cell's edges', and the stresses and
// stiffnesses they read.
#pragma once
#include <array>

#include "runtime/scene/scene.hpp"

namespace tamp {

// Servo on a set of walls (PFC): each wall's outward speed follows its stress error,
//   v = alpha A (sigma - sigma_target) / (k_wall dt),
// so one step corrects a fraction alpha of the error through the wall's contact stiffness
// k_wall; the speed is capped by v_max (also the speed while the wall touches nothing).
struct Servo {
  std::array<bool, 6> active{true, true, true, true, true, true};
  double target = 200e3;  // Pa
  double gain = 0.5;      // alpha, dimensionless
  double v_max = 0.0;     // m/s
  void apply(Scene& s) const;
};

std::array<double, 6> wall_stresses(const Scene& s);   // Pa, normal force / current area
std::array<double, 6> wall_stiffness(const Scene& s);  // N/m, sum of contact kn per wall

// Servo on the edges of a periodic cell (Scene::periodic_cell): each edge's strain rate
// follows the stress error of the cell's Love-Weber (contact) stress,
//   rate_a = alpha (sigma_aa - sigma_target) / (C_a dt),
// where C_a = sum over the servo's edges b of C_ab, the stress change per unit affine strain of
// those edges together (cell_response), times (sigma_target / sigma_aa)^(1/3) below the target
// (Hertz contacts stiffen as the stress rises: k ~ sigma^(1/3)). The particles are mapped
// affinely, so the first response to a strain step is the affine one and one step corrects a
// fraction alpha of an error common to the edges, as the wall servo does. The rate is capped by
// rate_max (also the compression rate while the cell carries no contact).
struct CellServo {
  std::array<bool, 3> active{true, true, true};
  double target = 200e3;  // Pa
  double gain = 0.5;      // alpha, dimensionless
  double rate_max = 0.0;  // 1/s
  void apply(Scene& s) const;
};

// The cell's contact stress and its affine stiffness in one pass over the contacts:
//   stress_a = (1/V) sum f_a l_a (compression positive, Pa), and the change of stress_a per
//   unit affine strain of edge b,
//   C_ab = (1/V) sum [kn n_a n_b + kt (delta_ab - n_a n_b)] l_a l_b (Pa; kt only for Mindlin).
struct CellResponse {
  std::array<double, 3> stress{};
  std::array<std::array<double, 3>, 3> stiffness{};
};
CellResponse cell_response(const Scene& s);

}  // namespace tamp
