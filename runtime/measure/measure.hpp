// Measurements of a prepared sample (the paper's Sec. 3): void ratio, contact counts and the
// mechanical coordination number of Thornton (2000), Eq. (2) of the paper:
//   CN_m = (2 Nc - Np1) / (Np - Np0 - Np1)
// with Nc the particle-particle contacts (wall contacts excluded), Np0 / Np1 the particles
// with zero / one contact.
#pragma once
#include <array>
#include <cstdint>
#include <vector>

#include "runtime/measure/reductions.hpp"
#include "runtime/scene/scene.hpp"

namespace tamp {

struct ContactCounts {
  std::int64_t nc = 0, np = 0, np0 = 0, np1 = 0;
  std::array<std::int64_t, 2> np0_by_fraction{}, np1_by_fraction{};  // 0 coarse, 1 fines
  std::int64_t coarse_coarse = 0, coarse_fine = 0, fine_fine = 0;
  double cn_m = 0.0;            // Eq. (2); NaN when every particle has < 2 contacts
  // Mean force-bearing contacts (walls included) per particle after recursive removal of
  // particles with < 4 of them; a wall contact holds a particle like any other, so boundary
  // particles are not stripped and the removal does not eat the sample from its faces.
  double cn_rattler_free = 0.0;
  std::int64_t n_rattlers = 0;
};

// Counts from a list of contacts (i, j) among n particles with fractions; pure function so
// hand-built configurations can be checked directly.
// wall_contacts: per particle, its number of wall contacts (empty: none).
ContactCounts count_from_pairs(std::int64_t n, const std::vector<std::int32_t>& fraction,
                               const std::vector<std::pair<std::int32_t, std::int32_t>>& pairs,
                               const std::vector<std::int32_t>& wall_contacts = {});
ContactCounts contact_counts(const Scene& s);

struct SampleState {
  double void_ratio = 0.0;
  double solid_volume = 0.0, box_volume = 0.0;  // m^3
  std::array<double, 3> wall_stress{};           // Pa, mean of the two walls per axis
  double mean_stress = 0.0;                      // Pa, from the walls
  Mat3 contact_stress{};                         // Pa, Love-Weber incl. wall contacts
  double unbalanced_ratio = 0.0;
  double kinetic_energy = 0.0, elastic_energy = 0.0;
};
SampleState sample_state(const Scene& s);

}  // namespace tamp
