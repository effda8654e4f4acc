// The simple cubic crystal between walls and its closed form (docs/protocol.md, "SC lattice"),
// shared by tests/test_lattice.cpp (dynamic probe) and tests/test_linear_probe.cpp; and in a
// periodic cell (tests/test_periodic.cpp).
//
// Along z the probe compresses a chain of n - 1 sphere-sphere contacts (R* = R/2) and two
// sphere-wall contacts (R* = R) in series; contacts along x and y see no relative
// displacement, so lateral strains vanish to O(delta/R) and
//   G0 = d_sigma1 / (2 gamma),  d_sigma1 = n^2 dF / L^2,
//   gamma = dL / L = [(n - 1) (delta(F + dF) - delta(F)) + 2 (delta_w(F + dF) - delta_w(F))] / L
// with F = sigma0 L^2 / n^2 the contact force and delta, delta_w the Hertz overlaps of a
// sphere-sphere (R* = R/2) and sphere-wall (R* = R) contact. This is the secant modulus over
// the probe (Hertz stiffens by ~1 % over gamma = 1e-5); the tangent is
//   G0_t = L / (2 (L^2 / n^2) ((n - 1)/kn + 2/kw)).
// The linear response (strain -> 0) adds the lateral walls' load sigma0 x current area: the
// axial strain shrinks their area, so they move out by d_eps2 = d_eps3 = -sigma0 / (2 G0_t +
// sigma0) d_eps1 (the lateral chain modulus is 2 G0_t), and the axial area grows with them:
//   G0_lin = (2 G0_t d_eps1 + 2 sigma0 d_eps2) / (2 (d_eps1 - d_eps2)).
#pragma once
#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

#include "runtime/stages/linear_probe/linear_probe.hpp"

#include "runtime/scene/scene.hpp"
#include "runtime/scene/scene_builder.hpp"
#include "test_util.hpp"

namespace tamp::test {

struct ScClosedForm {
  double G0, G0_tangent, G0_linear, e, L;
};

inline ScClosedForm sc_closed_form(int n, double R, double sigma0, double gamma,
                                   const HertzMaterial& m) {
  const double es = m.effective_modulus();
  auto overlap = [&](double F, double rstar) {
    return std::pow(F / (4.0 / 3.0 * es * std::sqrt(rstar)), 2.0 / 3.0);
  };
  double L = 2 * R * n;  // box edge; iterate F = sigma0 L^2 / n^2 to self-consistency
  for (int it = 0; it < 100; ++it)
    L = (n - 1) * (2 * R - overlap(sigma0 * L * L / (n * n), R / 2)) +
        2 * (R - overlap(sigma0 * L * L / (n * n), R));
  const double F = sigma0 * L * L / (n * n);
  auto dL = [&](double dF) {
    return (n - 1) * (overlap(F + dF, R / 2) - overlap(F, R / 2)) +
           2 * (overlap(F + dF, R) - overlap(F, R));
  };
  double lo = 0, hi = F;  // bisection for dF with dL(dF) = gamma L
  for (int it = 0; it < 200; ++it) {
    const double mid = 0.5 * (lo + hi);
    (dL(mid) < gamma * L ? lo : hi) = mid;
  }
  const double dF = 0.5 * (lo + hi);
  const double G0 = n * n * dF / (L * L) / (2 * gamma);
  const double kn = 2 * es * std::sqrt(R / 2 * overlap(F, R / 2));
  const double kw = 2 * es * std::sqrt(R * overlap(F, R));
  const double G0t = L / (2 * (L * L / (n * n)) * ((n - 1) / kn + 2 / kw));
  const double e2 = -sigma0 / (2 * G0t + sigma0);  // per unit d_eps1
  const double G0lin = (2 * G0t + 2 * sigma0 * e2) / (2 * (1 - e2));
  const double vs = n * n * n * 4.0 / 3.0 * M_PI * R * R * R;
  return {G0, G0t, G0lin, L * L * L / vs - 1, L};
}

// Spheres of radius R at the lattice sites (site[ix], site[iy], site[iz]) in a box of the given
// edge, in the scene the builder makes of them: a fixed skin of 0.05 R, no near list, and the
// store never reordered (the tests address spheres by index).
inline Scene sc_lattice_scene(const std::vector<double>& site, double edge, double R,
                              Boundary boundary) {
  const std::size_t n = site.size(), count = n * n * n;
  std::vector<double> x(count), y(count), z(count), r(count, R);
  std::size_t k = 0;
  for (std::size_t ix = 0; ix < n; ++ix)
    for (std::size_t iy = 0; iy < n; ++iy)
      for (std::size_t iz = 0; iz < n; ++iz, ++k) x[k] = site[ix], y[k] = site[iy], z[k] = site[iz];
  return fixed_skin_scene({x, y, z, r}, edge, boundary, 0.05 * R);
}

// n^3 touching spheres of radius R in a simple cubic lattice, walls touching the outer layer.
inline Scene sc_crystal(int n, double R) {
  std::vector<double> site(static_cast<std::size_t>(n));
  for (int i = 0; i < n; ++i) site[i] = R + 2 * R * i;
  return sc_lattice_scene(site, 2 * R * n, R, Boundary::Walls);
}

// The same crystal in a periodic cell (tests/test_periodic.cpp): every contact is a
// sphere-sphere one (R* = R/2) at the lattice spacing a, so the cell's contact stress is
// sigma_aa = F(2R - a_a) / (a_b a_c) exactly. At the isotropic stress sigma0, a solves
// F(2R - a) = sigma0 a^2. The probe shortens a_z to a (1 - eps1) while the cell servo holds
// sigma_xx = sigma_yy = sigma0, i.e. F(2R - b) = sigma0 b a_z for the lateral spacing b; then
//   gamma = eps1 - eps2 (eps2 = 1 - b / a),  G0 = (F(2R - a_z) / b^2 - sigma0) / (2 gamma)
// is the secant modulus. In the limit (linear response) the tangent of the z chains is
//   G0_t = kn / (2 a)
// and the lateral spacing's response to sigma0 over the shrinking area gives, as between walls,
//   eps2 = -sigma0 / (2 G0_t + sigma0) eps1,  G0_lin = (2 G0_t + 2 sigma0 e2) / (2 (1 - e2)).
struct ScPeriodicClosedForm {
  double a, G0, G0_tangent, G0_linear, e, eps2_over_eps1;
};

inline ScPeriodicClosedForm sc_periodic_closed_form(double R, double sigma0, double gamma,
                                                    const HertzMaterial& m) {
  const double es = m.effective_modulus();
  auto force = [&](double a) {  // F(2R - a), R* = R/2
    const double ov = 2 * R - a;
    return ov > 0 ? 4.0 / 3.0 * es * std::sqrt(R / 2) * std::pow(ov, 1.5) : 0.0;
  };
  // Root of g(x) in [lo, hi], g increasing, by bisection to the last bit.
  auto root = [](auto&& g, double lo, double hi) {
    for (int it = 0; it < 200; ++it) {
      const double mid = 0.5 * (lo + hi);
      (g(mid) < 0 ? lo : hi) = mid;
    }
    return 0.5 * (lo + hi);
  };
  const double a = root([&](double x) { return sigma0 * x * x - force(x); }, R, 2 * R);
  // Lateral spacing held at sigma0 for an axial spacing az, and the shear strain it gives.
  auto lateral = [&](double az) {
    return root([&](double b) { return sigma0 * b * az - force(b); }, R, 2 * R);
  };
  auto gamma_of = [&](double eps1) { return eps1 - (1 - lateral(a * (1 - eps1)) / a); };
  const double eps1 = root([&](double x) { return gamma_of(x) - gamma; }, 0.0, 4 * gamma);
  const double az = a * (1 - eps1), b = lateral(az);
  const double G0 = (force(az) / (b * b) - sigma0) / (2 * gamma);
  const double kn = 2 * es * std::sqrt(R / 2 * (2 * R - a));
  const double G0t = kn / (2 * a);
  const double e2 = -sigma0 / (2 * G0t + sigma0);  // per unit d_eps1
  const double G0lin = (2 * G0t + 2 * sigma0 * e2) / (2 * (1 - e2));
  const double e = a * a * a / (4.0 / 3.0 * M_PI * R * R * R) - 1;
  return {a, G0, G0t, G0lin, e, e2};
}

// n^3 spheres of radius R on a simple cubic lattice of spacing a filling a periodic cell of
// edge n a (sites at (i + 1/2) a).
inline Scene sc_periodic_crystal(int n, double R, double a) {
  std::vector<double> site(static_cast<std::size_t>(n));
  for (int i = 0; i < n; ++i) site[i] = (i + 0.5) * a;
  return sc_lattice_scene(site, n * a, R, Boundary::PeriodicCell);
}

// The drained stiffness of a simple cubic crystal: a chain's stress changes only with its own
// strain, by the chain modulus M = 2 G0_t, and the stress over the current area by sigma0 per
// unit lateral strain, so C_aa = M and C_ab = sigma0 (a != b), K = (M + 2 sigma0) / 3,
// nu = sigma0 / (M + sigma0), and the probe along every axis gives the linear G0; the same in
// the periodic cell (its contact stress F / (a_b a_c) changes with a_b and a_c likewise). tol:
// the contact forces' relative deviation from the target (C_ab to 10 tol, as sigma0 << M).
inline void expect_sc_stiffness(const DrainedStiffness& k, double M, double sigma0,
                                double G0_linear, double tol, const std::string& what) {
  ASSERT_TRUE(k.valid) << what;
  for (int a = 0; a < 3; ++a) {
    for (int b = 0; b < 3; ++b)
      EXPECT_NEAR(k.C[a][b] / (a == b ? M : sigma0), 1.0, a == b ? tol : 10 * tol)
          << what << " C_" << a << b;
    EXPECT_NEAR(k.G0_axis[a] / G0_linear, 1.0, tol) << what << " axis " << a;
  }
  EXPECT_NEAR(k.bulk_modulus / ((M + 2 * sigma0) / 3), 1.0, tol) << what;
  EXPECT_NEAR(k.poisson_ratio / (sigma0 / (M + sigma0)), 1.0, 10 * tol) << what;
  EXPECT_LT(k.residual, 1e-9) << what;
}

}  // namespace tamp::test
