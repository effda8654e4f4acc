// Head-on elastic collisions without damping against Hertz's analytic solution.
// Contact duration t_c = 2 (delta_max / v) * (2/5) B(2/5, 1/2), delta_max = (5 m* v^2/(4 K))^(2/5),
// K = (4/3) E* sqrt(R*), v the approach speed (Johnson 1985, Sec. 11.4).
#include <gtest/gtest.h>

#include <cmath>

#include "test_util.hpp"

using namespace tamp;

namespace {
double beta_fn(double a, double b) { return std::tgamma(a) * std::tgamma(b) / std::tgamma(a + b); }
double hertz_duration(double m_eff, double r_eff, double v, double estar) {
  const double K = 4.0 / 3.0 * estar * std::sqrt(r_eff);
  const double dmax = std::pow(5.0 * m_eff * v * v / (4.0 * K), 0.4);
  return 2.0 * dmax / v * 0.4 * beta_fn(0.4, 0.5);
}
}  // namespace

class HeadOn : public ::testing::TestWithParam<double> {};

TEST_P(HeadOn, RestitutionOneAndHertzDuration) {
  const double ratio = GetParam();
  const double r1 = 1e-3 * ratio, r2 = 1e-3, v = 0.5;  // each sphere at v/2... see below
  Scene s = test::empty_scene(2, false, 1.0);
  s.ps.set_sphere(0, r1, s.density);
  s.ps.set_sphere(1, r2, s.density);
  s.ps.x[1] = r1 + r2 + 1e-6;
  s.ps.vx[0] = 0.0;
  s.ps.vx[1] = -v;  // approach speed v
  s.skin = 0.5 * r2;
  s.set_model(ContactModel::Frictionless);
  const double m1 = 1 / s.ps.inv_mass[0], m2 = 1 / s.ps.inv_mass[1];
  const double m_eff = m1 * m2 / (m1 + m2), r_eff = r1 * r2 / (r1 + r2);
  const double tc = hertz_duration(m_eff, r_eff, v, s.material.effective_modulus());
  s.dt = tc / 4000.0;
  long contact_steps = 0;
  for (long k = 0; k < 200000; ++k) {
    s.step();
    if (s.list.size() > 0 && s.state.fn[0] > 0.0) ++contact_steps;
    else if (contact_steps > 0) break;
  }
  const double rel_speed = s.ps.vx[1] - s.ps.vx[0];
  EXPECT_NEAR(rel_speed / v, 1.0, 1e-6);                       // restitution
  EXPECT_NEAR(contact_steps * s.dt / tc, 1.0, 0.005);          // duration within 0.5 %
  const double p = m1 * s.ps.vx[0] + m2 * s.ps.vx[1];
  EXPECT_NEAR(p, -m2 * v, 1e-12 * m2 * v);                      // momentum
}

INSTANTIATE_TEST_SUITE_P(SizeRatios, HeadOn, ::testing::Values(1.0, 3.0, 9.0));

TEST(HeadOn, SphereWallRestitutionAndDuration) {
  const double r = 1e-3, v = 0.3;
  Scene s = test::empty_scene(1, false, 1.0);
  s.ps.set_sphere(0, r, s.density);
  s.has_walls = true;
  s.walls.position = {0.0, 0.1, 0.0, 0.1, 0.0, 0.1};
  s.ps.x[0] = r + 1e-6;
  s.ps.y[0] = s.ps.z[0] = 0.05;
  s.ps.vx[0] = -v;
  s.skin = 0.5 * r;
  s.set_model(ContactModel::Frictionless);
  const double m = 1 / s.ps.inv_mass[0];
  const double tc = hertz_duration(m, r, v, s.material.effective_modulus());  // R* = R, m* = m
  s.dt = tc / 4000.0;
  long contact_steps = 0;
  for (long k = 0; k < 200000; ++k) {
    s.step();
    if (s.wall_fn.size() >= 1 && s.wall_fn[0] > 0.0) ++contact_steps;
    else if (contact_steps > 0) break;
  }
  EXPECT_NEAR(s.ps.vx[0] / v, 1.0, 1e-6);
  EXPECT_NEAR(contact_steps * s.dt / tc, 1.0, 0.005);
}
