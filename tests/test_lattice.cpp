// A simple cubic crystal of n^3 equal spheres between servo walls, prepared to 200 kPa and
// probed: G0, CN_m, Nc and e against the closed form of docs/protocol.md ("SC lattice"),
// tests/sc_lattice.hpp.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "runtime/measure/measure.hpp"
#include "runtime/measure/reductions.hpp"
#include "runtime/stages/compress.hpp"
#include "runtime/stages/probe.hpp"
#include "runtime/stages/servo.hpp"
#include "sc_lattice.hpp"

using namespace tamp;
using test::sc_closed_form;
using test::sc_crystal;

TEST(Lattice, SimpleCubicBetweenServoWallsMatchesClosedForm) {
  const int n = 6;
  const double R = 1e-3, sigma0 = 200e3;
  Scene s = sc_crystal(n, R);
  History h;
  Progress pr(false);
  PrepareConfig p;
  p.confining_stress = sigma0;
  p.unbalanced_ratio = 1e-6;
  p.stress_tolerance = 1e-4;
  p.max_steps = 400000;
  compress_isotropic(s, p, h, pr);
  const ContactCounts c = contact_counts(s);
  const SampleState st = sample_state(s);
  EXPECT_EQ(c.nc, 3 * n * n * (n - 1));
  EXPECT_EQ(c.np0, 0);
  EXPECT_EQ(c.np1, 0);
  EXPECT_NEAR(c.cn_m, 6.0 * (n - 1) / n, 1e-12);
  Config q;
  q.prepare.confining_stress = sigma0;
  q.probe.shear_strain = 1e-5;
  ProbeResult r = triaxial_probe(s, q, h, pr);
  const test::ScClosedForm cf = sc_closed_form(n, R, sigma0, r.gamma, s.material);
  EXPECT_NEAR(st.void_ratio / cf.e, 1.0, 1e-3);
  // The secant and tangent differ by more than the tolerance: the test can tell them apart.
  ASSERT_GT(cf.G0 / cf.G0_tangent - 1.0, 0.003);
  EXPECT_NEAR(r.G0 / cf.G0, 1.0, 0.005) << "G0 " << r.G0 << " closed form " << cf.G0;
  RecordProperty("G0_over_closed_form", std::to_string(r.G0 / cf.G0));
  std::printf("SC lattice: G0 %.6e closed form %.6e (ratio %.5f), contact-stress G0 %.6e, steps %ld\n", r.G0, cf.G0, r.G0 / cf.G0, r.G0_contact, r.timing.steps);
  EXPECT_TRUE(r.quasi_static) << "kinetic ratio " << r.max_kinetic_ratio;
}

// Servo: the wall stress of the crystal approaches the target without oscillating (after
// first coming within 5 % it overshoots by less than 1 % and crosses the target at most
// twice), and the equilibrium criteria hold when compression reports success.
// The oscillation at larger gains is a stiff-sample effect (wall contact stiffness stands in
// for the sample's): detecting it in general belongs to the methods issue.
TEST(Servo, WallStressConvergesWithoutOscillation) {
  const int n = 5;
  const double R = 1e-3, sigma0 = 200e3;
  Scene s = sc_crystal(n, R);
  History h;
  Progress pr(false);
  PrepareConfig p;
  p.confining_stress = sigma0;
  p.unbalanced_ratio = 1e-6;
  p.stress_tolerance = 1e-4;
  h.interval = 10;
  // Measured on this crystal: gain 0.5 overshoots by 2.5 % and crosses the target 13 times
  // before settling, 0.2 by 1.8 % (16 crossings); 0.1 and 0.05 approach monotonically.
  p.servo_gain = 0.1;
  compress_isotropic(s, p, h, pr);
  const auto& szz = h.columns[6];
  ASSERT_GT(szz.size(), 10u);
  std::size_t first = 0;
  while (first < szz.size() && std::fabs(szz[first] - sigma0) > 0.05 * sigma0) ++first;
  ASSERT_LT(first, szz.size());
  int crossings = 0;
  double overshoot = 0.0;
  for (std::size_t i = first; i < szz.size(); ++i) {
    overshoot = std::max(overshoot, (szz[i] - sigma0) / sigma0);
    if (i > first && (szz[i] - sigma0) * (szz[i - 1] - sigma0) < 0) ++crossings;
  }
  EXPECT_LT(overshoot, 0.01);
  EXPECT_LE(crossings, 2);
  const auto ws = wall_stresses(s);
  for (double w : ws) EXPECT_NEAR(w / sigma0, 1.0, p.stress_tolerance);
  EXPECT_LT(unbalanced_ratio(s), p.unbalanced_ratio);
}
