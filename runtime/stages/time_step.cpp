#include "runtime/stages/time_step.hpp"

#include <algorithm>
#include <cmath>

#include "runtime/scene/inertia.hpp"

namespace tamp {

double min_radius(const Scene& s) {
  double rmin = 1e300;
  for (std::int64_t i = 0; i < s.ps.n; ++i) rmin = std::min(rmin, s.ps.radius[i]);
  return rmin;
}

double reference_time_step(const Scene& s, double reference_stress) {
  // The lightest sphere with six contacts to a coarse neighbour (R* ~ r) under a contact force
  // of 4 sigma (2 r)^2: a floor on the stiffness that a sample at this stress will reach.
  const double rmin = min_radius(s);
  double r = rmin, m = sphere_mass(rmin, s.density);
  if (s.stiffness_masses) {
    // Every sphere has the largest one's period (set_inertia): its true mass, its stiffness.
    for (std::int64_t i = 0; i < s.ps.n; ++i) r = std::max(r, s.ps.radius[i]);
    m = sphere_mass(r, s.density);
  } else if (s.mass_scaling > 1.0) {
    // Density scaling (set_inertia): every sphere up to rmin cbrt(f) weighs f m(rmin), and the
    // largest of them is the stiffest at that mass (this stiffness grows as r).
    double rmax = 0.0;
    for (std::int64_t i = 0; i < s.ps.n; ++i) rmax = std::max(rmax, s.ps.radius[i]);
    r = std::min(rmin * std::cbrt(s.mass_scaling), rmax);
    m *= s.mass_scaling;
  }
  const double f = 4.0 * reference_stress * 4.0 * r * r;
  const double ov = std::pow(f / (s.material.normal_prefactor() * std::sqrt(r)), 2.0 / 3.0);
  double k = hertz_normal_stiffness(s.material, r, ov);
  if (s.tangential()) k += mindlin_tangential_stiffness(s.material, r, ov);
  double dt = std::sqrt(m / (6.0 * k));
  if (s.tangential()) dt = std::min(dt, std::sqrt(sphere_inertia(m, r) / (6.0 * k * r * r)));
  return dt;
}

void update_time_step(Scene& s, double safety, double reference_stress) {
  s.dt = safety * std::min(critical_time_step(s), reference_time_step(s, reference_stress));
}

}  // namespace tamp
