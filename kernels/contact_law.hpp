// Hertz-Mindlin contact law (Johnson 1985, Sec. 4.2 and 7.2; Mindlin 1949), in the form of
// PFC's "hertz" model, which is identical to the classical law for one material:
//   Fn = (4/3) E* sqrt(R*) delta^(3/2),   E* = G / (1 - nu),   R* = R1 R2 / (R1 + R2)
//   kn = dFn/d delta = 2 E* sqrt(R* delta)
//   kt = 4 G sqrt(R* delta) / (2 - nu)      (tangential stiffness, Mindlin, no micro-slip)
// A wall is the same material with R2 -> infinity, so R* = R1.
#pragma once
#include <cmath>

namespace tamp {

struct HertzMaterial {
  double shear_modulus = 29.0e9;  // Pa
  double poisson_ratio = 0.15;
  double friction = 0.0;          // Coulomb coefficient (only used by the sliding model)
  double normal_damping = 0.0;    // viscous, fraction of critical (0 = off)
  double tangential_damping = 0.0;

  double effective_modulus() const { return shear_modulus / (1.0 - poisson_ratio); }
  // Prefactors so the kernels do one multiply: Fn = cn sqrt(R* d) d, kt = ct sqrt(R* d).
  double normal_prefactor() const { return 4.0 / 3.0 * effective_modulus(); }
  double tangential_prefactor() const { return 4.0 * shear_modulus / (2.0 - poisson_ratio); }
};

inline double effective_radius(double r1, double r2) { return r1 * r2 / (r1 + r2); }

// In the pair and wall kernels' rounding, (cn sqrt(R* d)) d, so that a force recomputed here
// (energy, Hessian, measurements) equals the kernels' to the bit.
inline double hertz_normal_force(const HertzMaterial& m, double r_eff, double overlap) {
  return overlap > 0.0 ? m.normal_prefactor() * std::sqrt(r_eff * overlap) * overlap : 0.0;
}
inline double hertz_normal_stiffness(const HertzMaterial& m, double r_eff, double overlap) {
  return overlap > 0.0 ? 2.0 * m.effective_modulus() * std::sqrt(r_eff * overlap) : 0.0;
}
inline double mindlin_tangential_stiffness(const HertzMaterial& m, double r_eff, double overlap) {
  return overlap > 0.0 ? m.tangential_prefactor() * std::sqrt(r_eff * overlap) : 0.0;
}

// Rayleigh-wave time of a sphere of radius r (Li et al. 2005), the usual DEM time-step scale
// for Hertz contacts: T_R = pi r sqrt(rho / G) / (0.1631 nu + 0.8766).
inline double rayleigh_time(double radius, double density, double shear_modulus, double nu) {
  return M_PI * radius * std::sqrt(density / shear_modulus) / (0.1631 * nu + 0.8766);
}

}  // namespace tamp
