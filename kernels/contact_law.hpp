// Hertz-Mindlin contact law (Johnson 1985, Sec. 4.2 and 7.2; Mindlin 1949), in the form of
// PFC's "hertz" model, which is identical to the classical law for one material:
//   Fn = (4/3) E* sqrt(R*) delta^(3/2),   E* = G / (1 - nu),   R* = R1 R2 / (R1 + R2)
//   kn = dFn/d delta = 2 E* sqrt(R* delta)
//   kt = 4 G sqrt(R* delta) / (2 - nu)      (tangential stiffness, Mindlin, no micro-slip)
// A wall is the same material with R2 -> infinity, so R* = R1.
//
// Each law is written once, in namespace law, as a stateless function templated on the
// arithmetic type T: double (the scalar pair kernel, the wall kernel, energies, the Hessian,
// measurements) or an xsimd batch of doubles (the SIMD pair kernel, whose sqrt and select are
// found by argument-dependent lookup, so this header needs no xsimd). The build forbids FMA
// contraction (-ffp-contract=off), so each function is the same operations in the same order for
// every T, and every caller gets the kernels' values to the bit.
#pragma once
#include <cmath>
#include <type_traits>

namespace tamp {

struct HertzMaterial {
  double shear_modulus = 29.0e9;  // Pa
  double poisson_ratio = 0.15;
  double friction = 0.0;          // Coulomb coefficient (only used by the sliding model)
  double normal_damping = 0.0;    // viscous, fraction of critical (0 = off)
  double tangential_damping = 0.0;

  double effective_modulus() const { return shear_modulus / (1.0 - poisson_ratio); }
  // Prefactors of the contact radius a = sqrt(R* d), so the kernels do one multiply:
  // Fn = (cn a) d, kn = (2 E*) a, kt = ct a.
  double normal_prefactor() const { return 4.0 / 3.0 * effective_modulus(); }
  double stiffness_prefactor() const { return 2.0 * effective_modulus(); }
  double tangential_prefactor() const { return 4.0 * shear_modulus / (2.0 - poisson_ratio); }
};

namespace law {
using std::sqrt;  // for double; a batch's comes from its own namespace

// x, y, z *= f() where c holds. For double a branch, f evaluated only there; for a batch
// (xsimd::select) on every lane, times 1 where c fails: the same values.
template <class T, class C, class F>
inline void scale_where(const C& c, F&& f, T& x, T& y, T& z) {
  if constexpr (std::is_same_v<T, double>) {
    if (c) {
      const double k = f();
      x *= k;
      y *= k;
      z *= k;
    }
  } else {
    const T k = select(c, f(), T(1.0));
    x = x * k;
    y = y * k;
    z = z * k;
  }
}

template <class T>
inline T effective_radius(T r1, T r2) {
  return r1 * r2 / (r1 + r2);
}
// a = sqrt(R* d), the radius of the contact area: every stiffness below is proportional to it,
// so a contact takes one square root.
template <class T>
inline T contact_radius(T r_eff, T overlap) {
  return sqrt(r_eff * overlap);
}
// Fn = (cn a) d, cn = HertzMaterial::normal_prefactor().
template <class T>
inline T normal_force(T cn, T a, T overlap) {
  return cn * a * overlap;
}
// kn = (2 E*) a, 2 E* = HertzMaterial::stiffness_prefactor().
template <class T>
inline T normal_stiffness(T two_estar, T a) {
  return two_estar * a;
}
// kt = ct a, ct = HertzMaterial::tangential_prefactor().
template <class T>
inline T tangential_stiffness(T ct, T a) {
  return ct * a;
}

// The tangential spring s (the tangential force on the first member) carried into the tangent
// plane of the current normal n, its magnitude kept (it turns with the contact), then advanced
// by the step's tangential displacement: s += kt dt u_t (u_t: relative velocity of the contact
// points in the tangent plane, at the half step).
template <class T>
inline void tangential_spring(T& sx, T& sy, T& sz, T nx, T ny, T nz, T kt_dt, T ux, T uy,
                              T uz) {
  const T old2 = sx * sx + sy * sy + sz * sz;
  const T sn = sx * nx + sy * ny + sz * nz;
  sx = sx - sn * nx;
  sy = sy - sn * ny;
  sz = sz - sn * nz;
  const T new2 = sx * sx + sy * sy + sz * sz;
  scale_where(new2 > T(0.0), [&] { return sqrt(old2 / new2); }, sx, sy, sz);
  sx = sx + kt_dt * ux;
  sy = sy + kt_dt * uy;
  sz = sz + kt_dt * uz;
}

// Coulomb's limit |s| <= mu Fn (Fn elastic): a spring beyond it is scaled back onto it (the
// contact slides).
template <class T>
inline void coulomb_cap(T& sx, T& sy, T& sz, T mu, T fn) {
  const T cap = mu * fn;
  const T s2 = sx * sx + sy * sy + sz * sz;
  scale_where(s2 > cap * cap, [&] { return cap / sqrt(s2); }, sx, sy, sz);
}

// Viscous dashpot at a fraction beta of critical damping, c = 2 beta sqrt(m k), from the
// product m k as the caller rounds it (pairs: (m 2E*) a or (m ct) a; walls: (2E* a) / (1/m)).
template <class T>
inline T dashpot(T beta, T mk) {
  return T(2.0) * beta * sqrt(mk);
}

// Elastic energies: Hertz U = (2/5) Fn d; a tangential spring |s|^2 / (2 kt).
template <class T>
inline T normal_energy(T fn, T overlap) {
  return T(0.4) * fn * overlap;
}
template <class T>
inline T spring_energy(T sx, T sy, T sz, T kt) {
  return T(0.5) * (sx * sx + sy * sy + sz * sz) / kt;
}
}  // namespace law

// The laws for one material, zero where the spheres are apart (runtime callers).
inline double effective_radius(double r1, double r2) { return law::effective_radius(r1, r2); }
inline double hertz_normal_force(const HertzMaterial& m, double r_eff, double overlap) {
  return overlap > 0.0
             ? law::normal_force(m.normal_prefactor(), law::contact_radius(r_eff, overlap), overlap)
             : 0.0;
}
inline double hertz_normal_stiffness(const HertzMaterial& m, double r_eff, double overlap) {
  return overlap > 0.0
             ? law::normal_stiffness(m.stiffness_prefactor(), law::contact_radius(r_eff, overlap))
             : 0.0;
}
inline double mindlin_tangential_stiffness(const HertzMaterial& m, double r_eff, double overlap) {
  return overlap > 0.0 ? law::tangential_stiffness(m.tangential_prefactor(),
                                                   law::contact_radius(r_eff, overlap))
                       : 0.0;
}

// Rayleigh-wave time of a sphere of radius r (Li et al. 2005), the usual DEM time-step scale
// for Hertz contacts: T_R = pi r sqrt(rho / G) / (0.1631 nu + 0.8766).
inline double rayleigh_time(double radius, double density, double shear_modulus, double nu) {
  return M_PI * radius * std::sqrt(density / shear_modulus) / (0.1631 * nu + 0.8766);
}

}  // namespace tamp
