// Reductions over a scene's particles, contacts and walls: contact counts, energies, the
// unbalanced-force ratio, the Love-Weber stress and the wall forces, each deterministic for any
// thread count (block_sum, kernels/parallel.hpp).
#pragma once
#include <array>
#include <cstdint>
#include <vector>

#include "runtime/scene/scene.hpp"

namespace tamp {

using Mat3 = std::array<std::array<double, 3>, 3>;

std::int64_t count_contacts(const Scene& s);  // particle-particle pairs with overlap > 0
double kinetic_energy(const Scene& s);        // J, translational + rotational
double elastic_energy(const Scene& s);        // J, Hertz normal (+ tangential springs)
// Mean |net force| over particles / mean |contact force| over contacts (PFC's definition).
double unbalanced_ratio(const Scene& s);
// Love-Weber stress, compression positive, Pa: (1/V) sum over contacts of f (x) branch.
Mat3 love_weber_stress(const Scene& s, bool include_walls);
// Its diagonal without the walls, equal to the bit to love_weber_stress(s, false)[a][a] in a
// third of the sums (FIRE's cell forces, every step).
std::array<double, 3> love_weber_normal_stresses(const Scene& s);
// Normal force on each wall from the particles, N (positive: pushed outwards).
std::array<double, 6> wall_forces_total(const Scene& s);
// The terms of that sum, candidate by candidate (k in [0, wall_cand.size())), for a caller's
// own block_sums: the six walls' forces on candidate k.
struct WallSum6 {
  double w[6] = {0, 0, 0, 0, 0, 0};
  WallSum6& operator+=(const WallSum6& o) {
    for (int k = 0; k < 6; ++k) w[k] += o.w[k];
    return *this;
  }
};
inline auto wall_force_terms(const Scene& s) {
  const double* fn = s.wall_fn.data();
  return [fn](std::int64_t k) {
    WallSum6 v;
    for (int w = 0; w < 6; ++w) v.w[w] = fn[6 * k + w];
    return v;
  };
}
// Per particle: number of particle-particle contacts (overlap > 0), in store order.
std::vector<std::int32_t> contacts_per_particle(const Scene& s);

}  // namespace tamp
