// Two-sphere verification of the Hertz-Mindlin kernels against closed forms written here
// independently of kernels/contact_law.hpp (Johnson 1985 notation: E, nu -> E*, G*).
#include <gtest/gtest.h>

#include <cmath>

#include "test_util.hpp"

using namespace tamp;

namespace {
const double G = 29e9, NU = 0.15;
const double E = 2 * G * (1 + NU);                  // Young's modulus
const double ESTAR = E / (2 * (1 - NU * NU));       // 1/E* = 2 (1 - nu^2) / E
const double GSTAR = G / (2 * (2 - NU));            // 1/G* = 2 (2 - nu) / G

// Two spheres on the x axis: i at the origin, j at distance r1 + r2 - overlap.
Scene pair_scene(double r1, double r2, double overlap, ContactModel m) {
  Scene s = test::empty_scene(2, false, 1.0);
  s.ps.set_sphere(0, r1, s.density);
  s.ps.set_sphere(1, r2, s.density);
  s.ps.x[1] = r1 + r2 - overlap;
  s.skin = 0.1 * r2;
  s.set_model(m);
  s.dt = 1e-7;
  s.rebuild();
  return s;
}
double rel(double a, double b) { return std::fabs(a - b) / std::fabs(b); }
}  // namespace

class HertzPair : public ::testing::TestWithParam<std::tuple<double, double>> {};

TEST_P(HertzPair, NormalForceAndStiffnessMatchClosedForm) {
  const auto [ratio, rel_overlap] = GetParam();
  const double r1 = 1e-3 * ratio, r2 = 1e-3;  // size ratio r1 / r2
  const double rstar = r1 * r2 / (r1 + r2);
  const double delta = rel_overlap * r2;
  Scene s = pair_scene(r1, r2, delta, ContactModel::Frictionless);
  s.compute_forces();
  // The kernel's overlap is r1 + r2 - |x_j - x_i|: use the exact same double.
  const double d_used = r1 + r2 - (s.ps.x[1] - s.ps.x[0]);
  const double fn_exact = 4.0 / 3.0 * ESTAR * std::sqrt(rstar) * std::pow(d_used, 1.5);
  EXPECT_LE(rel(s.ps.fx[1], fn_exact), 1e-12);
  EXPECT_LE(rel(-s.ps.fx[0], fn_exact), 1e-12);
  // Stiffness: closed form 2 E* a, a = sqrt(R* delta) (Johnson Eq. 4.22), against the law.
  EXPECT_LE(rel(hertz_normal_stiffness(s.material, rstar, d_used),
                2 * ESTAR * std::sqrt(rstar * d_used)), 1e-12);
  // And the stiffness is the derivative of the force (central difference, O(h^2)).
  const double h = 1e-4 * d_used;
  const double fd = (hertz_normal_force(s.material, rstar, d_used + h) -
                     hertz_normal_force(s.material, rstar, d_used - h)) / (2 * h);
  EXPECT_LE(rel(fd, hertz_normal_stiffness(s.material, rstar, d_used)), 1e-7);
  // The law function is the kernels' own rounding: energies, Hessians and measurements that
  // recompute a force get the kernel's value to the bit (pairs, scalar and SIMD, and walls).
  const double fn_law = hertz_normal_force(s.material, rstar, d_used);
  EXPECT_EQ(s.state.fn[0], fn_law);
  s.simd = false;
  s.compute_forces();
  EXPECT_EQ(s.state.fn[0], fn_law);
  Scene w = test::empty_scene(1, false, 1.0);
  w.has_walls = true;
  w.walls.position = {0.0, 1.0, 0.0, 1.0, 0.0, 1.0};
  w.ps.set_sphere(0, r1, w.density);
  w.ps.x[0] = r1 - delta;  // against the x_lo wall
  w.ps.y[0] = w.ps.z[0] = 0.5;
  w.skin = 0.1 * r1;
  w.set_model(ContactModel::Frictionless);
  w.rebuild();
  w.compute_forces();
  const double gap = w.ps.x[0] - w.walls.position[0];
  EXPECT_EQ(w.ps.fx[0], hertz_normal_force(w.material, r1, r1 - gap));
}

TEST_P(HertzPair, MindlinTangentialResponseMatchesClosedForm) {
  const auto [ratio, rel_overlap] = GetParam();
  const double r1 = 1e-3 * ratio, r2 = 1e-3;
  const double rstar = r1 * r2 / (r1 + r2);
  Scene s = pair_scene(r1, r2, rel_overlap * r2, ContactModel::MindlinNoSlip);
  const double d_used = r1 + r2 - (s.ps.x[1] - s.ps.x[0]);
  const double kt_exact = 8 * GSTAR * std::sqrt(rstar * d_used);  // Mindlin 1949
  // Sphere j slides by u along y in one step: spring = kt u, force on i along +y.
  const double u = 1e-3 * d_used;
  s.ps.vy[1] = u / s.dt;
  s.compute_forces();
  EXPECT_LE(rel(s.ps.fy[0], kt_exact * u), 1e-12);
  EXPECT_LE(rel(-s.ps.fy[1], kt_exact * u), 1e-12);
  // Torques: lever arms are the centre-to-contact distances r - delta/2.
  const double ci = r1 - 0.5 * d_used, cj = r2 - 0.5 * d_used;
  EXPECT_LE(rel(s.ps.tz[0], ci * kt_exact * u), 1e-12);
  EXPECT_LE(rel(s.ps.tz[1], cj * kt_exact * u), 1e-12);
}

INSTANTIATE_TEST_SUITE_P(RatiosAndOverlaps, HertzPair,
                         ::testing::Combine(::testing::Values(1.0, 2.0, 4.45, 7.5, 9.0),
                                            ::testing::Values(1e-6, 1e-5, 1e-4, 1e-3, 1e-2)));

TEST(Mindlin, CoulombCapLimitsTangentialForce) {
  const double r = 1e-3, delta = 1e-5;
  Scene s = pair_scene(r, r, delta, ContactModel::MindlinSliding);
  s.material.friction = 0.5;
  s.ps.vy[1] = 1e3;  // far beyond the elastic limit in one step
  s.compute_forces();
  const double fn = s.ps.fx[1];
  EXPECT_NEAR(std::fabs(s.ps.fy[0]), 0.5 * fn, 1e-12 * fn);
  // Without sliding the same step gives kt u, far above the cap.
  Scene t = pair_scene(r, r, delta, ContactModel::MindlinNoSlip);
  t.ps.vy[1] = 1e3;
  t.compute_forces();
  EXPECT_GT(std::fabs(t.ps.fy[0]), 10 * fn);
}

// Size ratio 9: the spring must equal kt times the relative displacement of the two contact
// points, built from each sphere's own lever arm, when both spin (positions fixed).
TEST(Mindlin, SpringFollowsContactPointDisplacementAtSizeRatio9) {
  const double r1 = 9e-3, r2 = 1e-3, delta = 2e-6;
  Scene s = pair_scene(r1, r2, delta, ContactModel::MindlinNoSlip);
  const double d_used = r1 + r2 - (s.ps.x[1] - s.ps.x[0]);
  const double rstar = r1 * r2 / (r1 + r2);
  const double kt = 8 * GSTAR * std::sqrt(rstar * d_used);
  const double wi = 3.0, wj = -7.0;  // rad/s about z
  s.ps.wz[0] = wi;
  s.ps.wz[1] = wj;
  const int steps = 50;
  for (int k = 0; k < steps; ++k) s.compute_forces();
  // Contact point velocity of i: wi z x (ci x) = ci wi y; of j: wj z x (-cj x) = -cj wj y.
  const double ci = r1 - 0.5 * d_used, cj = r2 - 0.5 * d_used;
  const double u = (-cj * wj - ci * wi) * s.dt * steps;  // displacement of j's point rel. to i's
  EXPECT_LE(rel(s.ps.fy[0], kt * u), 1e-12);
  EXPECT_LE(rel(s.ps.tz[0], ci * kt * u), 1e-12);
  EXPECT_LE(rel(s.ps.tz[1], cj * kt * u), 1e-12);
}

TEST(Mindlin, SpringRotatesIntoTangentPlaneKeepingMagnitude) {
  const double r = 1e-3, delta = 1e-5;
  Scene s = pair_scene(r, r, delta, ContactModel::MindlinNoSlip);
  s.ps.vy[1] = 1e-3 * delta / s.dt;
  s.compute_forces();
  const double mag = std::hypot(s.state.sx[0], s.state.sy[0], s.state.sz[0]);
  s.ps.vy[1] = 0.0;
  // Rotate the pair about z by 0.1 rad (keep the distance): the spring must follow.
  const double d = s.ps.x[1], th = 0.1;
  s.ps.x[1] = d * std::cos(th);
  s.ps.y[1] = d * std::sin(th);
  s.compute_forces();
  const double nx = std::cos(th), ny = std::sin(th);
  EXPECT_NEAR(s.state.sx[0] * nx + s.state.sy[0] * ny, 0.0, 1e-12 * mag);
  EXPECT_NEAR(std::hypot(s.state.sx[0], s.state.sy[0], s.state.sz[0]), mag, 1e-12 * mag);
}
