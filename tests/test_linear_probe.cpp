// Linear-response G0 (runtime/stages/linear_probe/linear_probe.hpp, docs/methods.md "Linear-response G0"): the
// simple cubic crystal's closed form with every solver, agreement with the dynamic probe on a
// small mixture at strain 1e-6, and the failure modes: what carries no load (rattlers, dangling
// particles, isolated clusters, particles unstable on their own) is removed and counted, and
// mechanisms are refused with one-line errors.
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>
#include <vector>

#include "runtime/run/run.hpp"
#include "runtime/stages/compress.hpp"
#include "runtime/stages/linear_probe/linear_probe.hpp"
#include "runtime/stages/probe.hpp"
#include "sc_lattice.hpp"
#include "test_util.hpp"

using namespace tamp;

namespace {

constexpr double kSigma0 = 200e3;

// The crystal of tests/test_lattice.cpp prepared the same way (servo compression).
Scene prepared_crystal(int n, double R) {
  Scene s = test::sc_crystal(n, R);
  History h;
  Progress pr(false);
  PrepareConfig p;
  p.confining_stress = kSigma0;
  p.unbalanced_ratio = 1e-6;
  p.stress_tolerance = 1e-4;
  p.max_steps = 400000;
  compress_isotropic(s, p, h, pr);
  return s;
}

Config probe(double strain) {
  Config q;
  q.prepare.confining_stress = kSigma0;
  q.probe.shear_strain = strain;
  return q;
}

// A copy of s with spheres (x, y, z, r) appended.
Scene with_spheres(const Scene& s, const std::vector<std::array<double, 4>>& extra) {
  const std::int64_t n = s.ps.n, m = n + static_cast<std::int64_t>(extra.size());
  Scene t = test::empty_scene(m, false, 1.0);
  for (std::int64_t i = 0; i < m; ++i) {
    const bool old = i < n;
    t.ps.x[i] = old ? s.ps.x[i] : extra[i - n][0];
    t.ps.y[i] = old ? s.ps.y[i] : extra[i - n][1];
    t.ps.z[i] = old ? s.ps.z[i] : extra[i - n][2];
    t.ps.set_sphere(i, old ? s.ps.radius[i] : extra[i - n][3], t.density);
  }
  t.has_walls = true;
  t.walls = s.walls;
  t.skin = s.skin;
  return t;
}

// Sphere (ix, iy, iz) of the crystal (index n^2 ix + n iy + iz), and the centre of the void
// among the 8 spheres from (ix, iy, iz) to (ix + 1, iy + 1, iz + 1).
std::array<double, 3> lattice_site(const Scene& s, int n, int ix, int iy, int iz) {
  const int k = n * n * ix + n * iy + iz;
  return {s.ps.x[k], s.ps.y[k], s.ps.z[k]};
}
std::array<double, 3> void_centre(const Scene& s, int n, int ix, int iy, int iz) {
  std::array<double, 3> c{};
  for (int d = 0; d < 8; ++d) {
    const auto p = lattice_site(s, n, ix + (d & 1), iy + (d >> 1 & 1), iz + (d >> 2));
    for (int a = 0; a < 3; ++a) c[a] += p[a] / 8;
  }
  return c;
}
// A sphere of radius 0.45 R in void (2, 0, 1), overlapping by `overlap` the two spheres of the
// void's edge along x at its lower y and z, off their axis: two contacts at an angle, so it
// rolls out of the edge (unstable on its own).
std::array<double, 4> wedged(const Scene& s, int n, double R, double overlap) {
  const auto c = void_centre(s, n, 2, 0, 1), a = lattice_site(s, n, 2, 0, 1),
             b = lattice_site(s, n, 3, 0, 1);
  const double r = 0.45 * R, half = 0.5 * (b[0] - a[0]), dist = R + r - overlap;
  const double off = std::sqrt(dist * dist - half * half);
  const double my = 0.5 * (a[1] + b[1]), mz = 0.5 * (a[2] + b[2]);
  const double dn = std::hypot(c[1] - my, c[2] - mz);
  return {0.5 * (a[0] + b[0]), my + off * (c[1] - my) / dn, mz + off * (c[2] - mz) / dn, r};
}

std::string error_of(Scene& s, const Config& q) {
  try {
    linear_probe(s, q);
  } catch (const std::runtime_error& e) {
    return e.what();
  }
  return "";
}

}  // namespace

// The crystal's linear response in closed form (tests/sc_lattice.hpp): the tangent G0 of the
// z chains, corrected for the lateral walls' constant-stress load on the current area. The
// tolerance 1e-4 is the preparation's: contact forces within the stress tolerance 1e-4 and
// kn ~ F^(1/3). The plain tangent lies 3e-4 away, so the test sees the area term. The drained
// stiffness follows from the same two facts (test::expect_sc_stiffness).
TEST(LinearProbe, SimpleCubicMatchesClosedFormWithEverySolver) {
  const int n = 6;
  const double R = 1e-3;
  Scene s = prepared_crystal(n, R);
  const test::ScClosedForm cf = test::sc_closed_form(n, R, kSigma0, 1e-6, s.material);
  ASSERT_GT(cf.G0_tangent / cf.G0_linear - 1.0, 2e-4);
  for (LinearSolver solver :
       {LinearSolver::LDLT, LinearSolver::CG, LinearSolver::CGIncompleteCholesky}) {
    LinearProbeOptions o;
    o.solver = solver;
    const LinearProbeResult r = linear_probe(s, probe(1e-6), o);
    EXPECT_NEAR(r.probe.G0 / cf.G0_linear, 1.0, 1e-4) << solver_name(solver);
    EXPECT_NEAR(r.probe.G0_contact / r.probe.G0, 1.0, 1e-6) << solver_name(solver);
    // Lateral strain from the area term alone: -sigma0 / (2 G0_t + sigma0) per axial strain.
    EXPECT_NEAR(r.probe.d_eps2 / r.probe.d_eps1 / (-kSigma0 / (2 * cf.G0_tangent + kSigma0)),
                1.0, 1e-3);
    // The strains reported are the response at the requested gamma: their combination gives it.
    EXPECT_NEAR((r.probe.d_eps1 - 0.5 * (r.probe.d_eps2 + r.probe.d_eps3)) / 1e-6, 1.0, 1e-12);
    test::expect_sc_stiffness(r.stiffness, 2 * cf.G0_tangent, kSigma0, cf.G0_linear, 1e-4,
                              solver_name(solver));
    EXPECT_EQ(r.network.kept, n * n * n);
    EXPECT_EQ(r.dofs, 6 * n * n * n + 4);
    EXPECT_LT(r.residual, 1e-9);
    std::printf("SC crystal, %s: G0 %.7e closed form %.7e (ratio %.7f), %ld iterations\n",
                solver_name(solver), r.probe.G0, cf.G0_linear, r.probe.G0 / cf.G0_linear,
                r.iterations);
  }
}

// Linear G0 is the elastic limit of the dynamic probe, on a mixture prepared with the default
// criteria (configs/ci/tiny.toml's sample as `tamp run` builds it: 400 spheres, PSR 2, FC 30 %,
// FIRE). At +-1e-6 each sign carries the noise floor of the preparation's residuals, a fixed
// stress offset, so opposite in sign and 1/strain in size: measured -0.78 % / +1.03 % here
// (-0.61 % / +0.58 % on another realisation; docs/methods.md, amplitude study), hence 2 % per
// sign. Their mean cancels it and leaves the methods' own difference (measured +0.13 %): 0.5 %.
TEST(LinearProbe, AgreesWithDynamicProbeOnMixtureAtStrain1e6) {
  Scene s = test::fire_prepared(test::walled_mixture(test::tiny_mixture()));
  History h;
  Progress pr(false);
  Scene lin = s, ext = s;
  const LinearProbeResult r = linear_probe(lin, probe(1e-6));
  const ProbeResult d = triaxial_probe(s, probe(1e-6), h, pr);
  const ProbeResult e = triaxial_probe(ext, probe(-1e-6), h, pr);  // axial extension
  EXPECT_TRUE(d.quasi_static);
  EXPECT_TRUE(e.quasi_static);
  EXPECT_NEAR(d.G0 / r.probe.G0, 1.0, 0.02) << "linear " << r.probe.G0 << " dynamic " << d.G0;
  EXPECT_NEAR(e.G0 / r.probe.G0, 1.0, 0.02) << "linear " << r.probe.G0 << " extension " << e.G0;
  EXPECT_NEAR(0.5 * (d.G0 + e.G0) / r.probe.G0, 1.0, 0.005)
      << "linear " << r.probe.G0 << ", mean of +-1e-6 " << 0.5 * (d.G0 + e.G0);
  EXPECT_LT(e.gamma, -1e-6 * 0.999);
  EXPECT_NEAR(r.probe.G0_contact / r.probe.G0, 1.0, 1e-3);
  EXPECT_GT(r.network.removed_few_contacts, 0);  // this sample has rattlers (Np0 = 116)
  EXPECT_LT(r.residual, 1e-9);
  std::printf("mixture: linear G0 %.6e, dynamic G0 at +1e-6 %.6e, at -1e-6 %.6e\n", r.probe.G0,
              d.G0, e.G0);
}

// The drained stiffness of a mixture (tiny.toml's sample, FIRE, walls and periodic cell): its
// probe along x and along y is the probe of the sample turned so that that axis lies along z,
// to the solver's tolerance (scaled residual 1e-10; measured 1.9-3.3e-9 between walls, where a
// wrong load case would be off by sigma0 / G0 ~ 1e-3); each lateral case's contact stress is
// the stress applied (the prepared state is an equilibrium: Love-Weber = boundary stress); C is
// symmetric (reciprocity) up to the pre-stress's deviation from isotropy.
class DrainedStiffnessOnMixture : public ::testing::TestWithParam<bool> {};
TEST_P(DrainedStiffnessOnMixture, EachAxisIsTheProbeOfTheTurnedSample) {
  const Scene s = test::fire_prepared(test::mixture_scene(test::tiny_mixture(), GetParam()));
  Scene z = s;
  const LinearProbeResult r = linear_probe(z, probe(1e-6));
  const DrainedStiffness& k = r.stiffness;
  ASSERT_TRUE(k.valid) << k.residual;
  EXPECT_NEAR(k.G0_axis[2] / r.probe.G0, 1.0, 1e-12);
  Scene x = test::turned(s);  // x along z
  Scene y = test::turned(x);  // y along z
  const double G0x = linear_probe(x, probe(1e-6)).probe.G0;
  const double G0y = linear_probe(y, probe(1e-6)).probe.G0;
  EXPECT_NEAR(G0x / k.G0_axis[0], 1.0, 1e-7);
  EXPECT_NEAR(G0y / k.G0_axis[1], 1.0, 1e-7);
  for (int a = 0; a < 2; ++a) EXPECT_NEAR(k.lateral_contact_stress[a], 1.0, 1e-3) << a;
  for (int a = 0; a < 3; ++a)
    for (int b = a + 1; b < 3; ++b)
      EXPECT_NEAR(k.C[a][b] / k.C[b][a], 1.0, 1e-3) << a << b;
  std::printf("drained stiffness (%s): G0 x %.6e y %.6e z %.6e, turned %.6e %.6e, K %.6e, "
              "nu %.4f, C_xy/C_yx - 1 %.2e, C_xz/C_zx - 1 %.2e, contact stress %.6f %.6f\n",
              GetParam() ? "periodic" : "walls", k.G0_axis[0], k.G0_axis[1], k.G0_axis[2], G0x,
              G0y, k.bulk_modulus, k.poisson_ratio, k.C[0][1] / k.C[1][0] - 1,
              k.C[0][2] / k.C[2][0] - 1, k.lateral_contact_stress[0], k.lateral_contact_stress[1]);
}
INSTANTIATE_TEST_SUITE_P(Boundaries, DrainedStiffnessOnMixture, ::testing::Values(false, true),
                         [](const auto& info) { return info.param ? "Periodic" : "Walls"; });

// `tamp run` with probe.method = "linear": the probe stage is the solve (no time steps) and
// the summary carries its diagnostics. G0 within the 5 % tolerance of the dynamic regression
// value of this sample (tests/test_cli.cpp; measured: 0.5 % below, the secant at 1e-5).
// tiny.toml at seed 1, probed both ways. A sample whose negative pivots move G0 by more than
// 1e-3 is refused instead (FailureModes.LinearProbeRefusesNegativePivotsThatMoveG0).
TEST(LinearProbe, RunProtocolWithMethodLinear) {
  const std::string path = std::string(TAMP_SOURCE_DIR) + "/configs/ci/tiny.toml";
  const Config cfg = load_config(path, {"probe.method=\"linear\"", "sample.seed=1"});
  const nlohmann::json j = run_protocol(cfg, "", 1);
  const nlohmann::json g = run_protocol(load_config(path, {"sample.seed=1"}), "", 1);
  EXPECT_NEAR(j["G0"].get<double>() / g["G0"].get<double>(), 1.0, 0.05);
  EXPECT_NEAR(j["G0_contact"].get<double>() / j["G0"].get<double>(), 1.0, 1e-3);
  const double gamma = j["d_eps1"].get<double>() -
                       0.5 * (j["d_eps2"].get<double>() + j["d_eps3"].get<double>());
  EXPECT_NEAR(gamma / cfg.probe.shear_strain, 1.0, 1e-12);
  EXPECT_NEAR(j["d_sigma1"].get<double>() / (2.0 * gamma) / j["G0"].get<double>(), 1.0, 1e-12);
  EXPECT_EQ(j["steps_probe"], 0);
  EXPECT_EQ(j["linear_solver"], "ldlt");
  EXPECT_GT(j["linear_dofs"].get<long>(), 6 * 200);
  EXPECT_LT(j["linear_residual"].get<double>(), 1e-9);
  EXPECT_EQ(j["linear_particles_kept"].get<long>() + j["linear_particles_removed"].get<long>(),
            j["Np"].get<long>());
}

// Pure graph rules: recursive removal below two contacts, clusters spanning no pair of
// opposite walls.
TEST(LinearProbe, LoadNetworkRemovesWhatCannotCarryLoad) {
  constexpr std::uint8_t xlo = 1, xhi = 2, ylo = 4;
  std::vector<std::uint8_t> walls(13, 0);
  walls[0] = xlo, walls[3] = xhi;     // chain 0-1-2-3 spans x: kept
  walls[5] = xlo, walls[6] = ylo;     // pair 5-6 touches two adjacent walls: removed
  const std::vector<std::pair<std::int32_t, std::int32_t>> pairs = {
      {0, 1}, {1, 2}, {2, 3}, {1, 4},    // 4: one contact
      {5, 6},                            // corner cluster
      {7, 8}, {8, 9}, {9, 7},            // floating triangle
      {3, 11}, {11, 12}};                // dangling chain: 12 then 11 go; 10 has none
  const LoadNetwork net = load_network(13, pairs, walls);
  EXPECT_EQ(net.kept, 4);
  EXPECT_EQ(net.removed_few_contacts, 4);  // 4, 10, 12, then 11
  EXPECT_EQ(net.clusters_removed, 2);
  EXPECT_EQ(net.removed_in_clusters, 5);
  for (int i = 0; i < 13; ++i) EXPECT_EQ(net.index[i] >= 0, i <= 3) << "particle " << i;
  const LoadNetwork without = load_network(13, pairs, walls, std::vector<char>{0, 0, 1});
  EXPECT_EQ(without.removed_unstable, 1);
  EXPECT_EQ(without.kept, 0);  // the chain is cut: nothing spans the box
}

// A rattler, a particle hanging on one contact, one wedged between two spheres at an angle
// (unstable on its own) and a floating, overlapping triangle, in the voids of the crystal:
// all removed and counted, and G0 is that of the crystal alone.
TEST(LinearProbe, RemovesRattlersDanglingUnstableAndIsolatedClusters) {
  const int n = 4;
  const double R = 1e-3;
  Scene s = prepared_crystal(n, R);
  std::vector<std::array<double, 4>> extra;
  const auto c0 = void_centre(s, n, 0, 0, 0);
  extra.push_back({c0[0], c0[1], c0[2], 0.3 * R});  // rattler
  // Dangling: on the diagonal of void (1, 1, 1), overlapping its lower corner sphere only.
  const auto c1 = void_centre(s, n, 1, 1, 1), k1 = lattice_site(s, n, 1, 1, 1);
  const double rd = 0.5 * R, t = (R + rd - 0.01 * R) / (std::sqrt(3.0) * (c1[0] - k1[0]));
  extra.push_back({k1[0] + t * (c1[0] - k1[0]), k1[1] + t * (c1[1] - k1[1]),
                   k1[2] + t * (c1[2] - k1[2]), rd});
  extra.push_back(wedged(s, n, R, 1e-7 * R));  // holds a vanishing force
  // Floating triangle in void (0, 2, 2): radius 0.25 R at 0.27 R from the centre overlap.
  const auto c3 = void_centre(s, n, 0, 2, 2);
  for (int k = 0; k < 3; ++k) {
    const double phi = 2.0 * M_PI * k / 3.0;
    extra.push_back({c3[0] + 0.27 * R * std::cos(phi), c3[1] + 0.27 * R * std::sin(phi), c3[2],
                     0.25 * R});
  }
  Scene plain = with_spheres(s, {});
  Scene loaded = with_spheres(s, extra);
  const LinearProbeResult r0 = linear_probe(plain, probe(1e-6));
  const LinearProbeResult r = linear_probe(loaded, probe(1e-6));
  EXPECT_EQ(r.network.removed_few_contacts, 2);  // the rattler and the dangling sphere
  EXPECT_EQ(r.network.removed_unstable, 1);      // the wedged sphere
  EXPECT_EQ(r.network.clusters_removed, 1);
  EXPECT_EQ(r.network.removed_in_clusters, 3);
  EXPECT_EQ(r.network.kept, n * n * n);
  EXPECT_EQ(r.negative_pivots, 0);
  EXPECT_NEAR(r.probe.G0 / r0.probe.G0, 1.0, 1e-9);
  const nlohmann::json j = linear_probe_summary(r);
  EXPECT_EQ(j["linear_particles_removed"], 6);
  EXPECT_EQ(j["linear_particles_kept"], n * n * n);
}

// Mechanisms: a lateral wall that touches nothing cannot hold the confining stress, and axial
// walls that touch nothing leave no load path; both are refused, naming the wall.
TEST(LinearProbe, RefusesWallsThatTouchNothing) {
  const double R = 1e-3;
  Scene s = prepared_crystal(4, R);
  Scene lateral = s, axial = s;
  lateral.walls.position[1] += 0.1 * R;
  axial.walls.position[5] += 0.1 * R;
  const std::string e1 = error_of(lateral, probe(1e-6)), e2 = error_of(axial, probe(1e-6));
  EXPECT_NE(e1.find("lateral wall x_hi"), std::string::npos) << e1;
  EXPECT_NE(e1.find("mechanism"), std::string::npos) << e1;
  EXPECT_NE(e2.find("axial wall z_hi"), std::string::npos) << e2;
  EXPECT_NE(e2.find("no load path"), std::string::npos) << e2;
}

// The same wedged sphere pressed in hard (overlap 0.01 R, some 30 x the crystal's contact
// force) is a loaded instability: it would roll out and unload the edge, so no G0 is returned.
TEST(LinearProbe, RefusesUnstableParticleThatHoldsLoad) {
  const int n = 4;
  const double R = 1e-3;
  Scene s = prepared_crystal(n, R);
  Scene t = with_spheres(s, {wedged(s, n, R, 0.01 * R)});
  const std::string e = error_of(t, probe(1e-6));
  EXPECT_NE(e.find("not a stable equilibrium under the probe's load"), std::string::npos) << e;
  EXPECT_NE(e.find("an unstable particle"), std::string::npos) << e;
}
