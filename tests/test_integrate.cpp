// kernels/integrate.hpp on many bodies: the measured integration, energy conservation and its
// second-order convergence, momentum conservation.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>

#include "kernels/integrate.hpp"
#include "runtime/measure/reductions.hpp"
#include "runtime/scene/inertia.hpp"
#include "test_util.hpp"

using namespace tamp;

namespace {

// Energy at full steps: U(x^n) + K of v^n = (v^(n-1/2) + v^(n+1/2)) / 2.
double max_energy_error(double dt_factor, double t_end) {
  Scene s = test::cluster(ContactModel::Frictionless);
  s.dt = dt_factor * critical_time_step(s);
  const long steps = static_cast<long>(std::lround(t_end / s.dt));
  double e0 = 0.0, worst = 0.0;
  std::vector<double> vx0, vy0, vz0;
  for (long k = 0; k < steps; ++k) {
    if (s.needs_rebuild()) s.rebuild();
    const double u = elastic_energy(s);
    vx0.assign(s.ps.vx.begin(), s.ps.vx.end());
    vy0.assign(s.ps.vy.begin(), s.ps.vy.end());
    vz0.assign(s.ps.vz.begin(), s.ps.vz.end());
    s.step();
    double kin = 0.0;
    for (std::int64_t i = 0; i < s.ps.n; ++i) {
      const double vx = 0.5 * (vx0[i] + s.ps.vx[i]), vy = 0.5 * (vy0[i] + s.ps.vy[i]),
                   vz = 0.5 * (vz0[i] + s.ps.vz[i]);
      kin += 0.5 * (vx * vx + vy * vy + vz * vz) / s.ps.inv_mass[i];
    }
    const double e = u + kin;
    if (k == 0) e0 = e;
    worst = std::max(worst, std::fabs(e - e0) / e0);
  }
  return worst;
}

}  // namespace

// Scene::step's one-pass integration and measurement (integrate_range_measured) moves every
// particle to the bit as integrate_range does, and returns what max_squared_displacement_range
// finds afterwards, with and without rotation and damping, on any sub-range.
TEST(Dynamics, MeasuredIntegrationEqualsIntegrationThenMeasurement) {
  const Scene base = test::cluster(ContactModel::MindlinNoSlip);
  std::mt19937_64 g(11);
  std::vector<double> x0(base.ps.x.begin(), base.ps.x.end()), y0 = x0, z0 = x0;
  for (std::int64_t i = 0; i < base.ps.n; ++i) {
    x0[i] = base.ps.x[i] + 1e-6 * static_cast<double>(g() % 1000);
    y0[i] = base.ps.y[i] - 1e-6 * static_cast<double>(g() % 1000);
    z0[i] = base.ps.z[i];
  }
  const auto same = [](const AlignedVector<double>& a, const AlignedVector<double>& b) {
    return a.size() == b.size() &&
           std::memcmp(a.data(), b.data(), a.size() * sizeof(double)) == 0;
  };
  const std::int64_t n = base.ps.n;
  using Range = std::pair<std::int64_t, std::int64_t>;
  for (const auto& [i0, i1] : {Range{0, n}, Range{3, n - 5}, Range{7, 8}, Range{9, 9}}) {
    const auto check = [&](auto rotation, auto damped) {
      constexpr bool R = decltype(rotation)::value, D = decltype(damped)::value;
      ParticleStore a = base.ps, b = base.ps;
      integrate_range<R, D>(a, 3e-7, 0.7, i0, i1);
      const double want =
          max_squared_displacement_range(a, x0.data(), y0.data(), z0.data(), i0, i1);
      const double got =
          integrate_range_measured<R, D>(b, 3e-7, 0.7, x0.data(), y0.data(), z0.data(), i0, i1);
      EXPECT_EQ(got, want) << R << D << " " << i0 << " " << i1;
      if (i1 > i0) {
        EXPECT_GT(got, 0.0);
      }
      for (auto arr : {&ParticleStore::x, &ParticleStore::y, &ParticleStore::z,
                       &ParticleStore::vx, &ParticleStore::vy, &ParticleStore::vz,
                       &ParticleStore::wx, &ParticleStore::wy, &ParticleStore::wz})
        EXPECT_TRUE(same(a.*arr, b.*arr)) << R << D << " " << i0 << " " << i1;
      EXPECT_FALSE(same(a.x, base.ps.x) && i1 > i0);  // it moved something
    };
    check(std::true_type{}, std::true_type{});
    check(std::true_type{}, std::false_type{});
    check(std::false_type{}, std::true_type{});
    check(std::false_type{}, std::false_type{});
  }
}

TEST(Dynamics, UndampedEnergyConservedWithSecondOrderConvergence) {
  const double t_end = 400 * 0.2 * critical_time_step(test::cluster(ContactModel::Frictionless));
  const double e1 = max_energy_error(0.2, t_end);
  const double e2 = max_energy_error(0.1, t_end);
  const double e3 = max_energy_error(0.05, t_end);
  EXPECT_LT(e1, 1e-3);
  // Second order: halving dt divides the error by ~4.
  EXPECT_GT(e1 / e2, 3.0);
  EXPECT_LT(e1 / e2, 5.0);
  EXPECT_GT(e2 / e3, 3.0);
  EXPECT_LT(e2 / e3, 5.0);
}

TEST(Dynamics, LinearAndAngularMomentumConserved) {
  Scene s = test::cluster(ContactModel::MindlinNoSlip, true);
  s.dt = 0.2 * critical_time_step(s);
  auto momenta = [&] {
    std::array<double, 6> p{};
    for (std::int64_t i = 0; i < s.ps.n; ++i) {
      const double m = 1 / s.ps.inv_mass[i], I = 1 / s.ps.inv_inertia[i];
      p[0] += m * s.ps.vx[i];
      p[1] += m * s.ps.vy[i];
      p[2] += m * s.ps.vz[i];
      // L = sum x x m v + I w; x at n, v at n-1/2: use x at the half step for exactness.
      const double hx = s.ps.x[i] - 0.5 * s.dt * s.ps.vx[i], hy = s.ps.y[i] - 0.5 * s.dt * s.ps.vy[i],
                   hz = s.ps.z[i] - 0.5 * s.dt * s.ps.vz[i];
      p[3] += m * (hy * s.ps.vz[i] - hz * s.ps.vy[i]) + I * s.ps.wx[i];
      p[4] += m * (hz * s.ps.vx[i] - hx * s.ps.vz[i]) + I * s.ps.wy[i];
      p[5] += m * (hx * s.ps.vy[i] - hy * s.ps.vx[i]) + I * s.ps.wz[i];
    }
    return p;
  };
  const auto p0 = momenta();
  double pscale = 0.0, lscale = 0.0;
  for (std::int64_t i = 0; i < s.ps.n; ++i) {
    const double m = 1 / s.ps.inv_mass[i];
    pscale += m * std::hypot(s.ps.vx[i], s.ps.vy[i], s.ps.vz[i]);
    lscale += m * 0.03 * std::hypot(s.ps.vx[i], s.ps.vy[i], s.ps.vz[i]);
  }
  ASSERT_GT(count_contacts(s), 200);  // a loaded, spinning cluster: forces and torques act
  for (int k = 0; k < 300; ++k) s.step();
  const auto p1 = momenta();
  for (int a = 0; a < 3; ++a) EXPECT_NEAR(p1[a], p0[a], 1e-12 * pscale) << "axis " << a;
  // Angular momentum: exact for the pair torques; the half-step position is O(dt^2).
  for (int a = 3; a < 6; ++a) EXPECT_NEAR(p1[a], p0[a], 1e-6 * lscale) << "axis " << a - 3;
}
