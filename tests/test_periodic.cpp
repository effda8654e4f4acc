// The periodic cell under stress control (sample.boundary = "periodic"; docs/methods.md,
// "Periodic cell"): a lattice under an isotropic cell strain gives the analytic stress and
// moves homogeneously; the cell servo (damped dynamics and FIRE) reaches the target stress;
// the simple cubic crystal's G0 from the dynamic and the linear probe against its closed form
// (tests/sc_lattice.hpp); linear and dynamic G0 agree at strain 1e-6 on a mixture; the load
// network of a periodic cell; `tamp run` with a periodic cell, and its refusal of a cell too
// small for the pair list.
#include <gtest/gtest.h>
#include <unistd.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <stdexcept>
#include <string>
#include <vector>

#include "kernels/pair_forces_simd.hpp"
#include "scratch_dir.hpp"
#include "runtime/io/result_io.hpp"
#include "runtime/measure/measure.hpp"
#include "runtime/measure/reductions.hpp"
#include "runtime/run/run.hpp"
#include "runtime/scene/inertia.hpp"
#include "runtime/stages/compress.hpp"
#include "runtime/stages/fire.hpp"
#include "runtime/stages/linear_probe/linear_probe.hpp"
#include "runtime/stages/probe.hpp"
#include "runtime/stages/relax.hpp"
#include "runtime/stages/time_step.hpp"
#include "sc_lattice.hpp"
#include "test_util.hpp"

using namespace tamp;

namespace {

constexpr double kSigma0 = 200e3;
constexpr double kR = 1e-3;

double hertz_sc_stress(const Scene& s, double a) {  // sigma of the lattice at spacing a
  return hertz_normal_force(s.material, kR / 2, 2 * kR - a) / (a * a);
}

// Largest distance of a sphere from its lattice site (i + 1/2) a, over the lattice.
double off_lattice(const Scene& s, int n, double a) {
  double worst = 0.0;
  for (std::int64_t k = 0; k < s.ps.n; ++k) {
    const int ix = static_cast<int>(k / (n * n)), iy = static_cast<int>(k / n % n),
              iz = static_cast<int>(k % n);
    worst = std::max({worst, std::fabs(s.ps.x[k] - (ix + 0.5) * a),
                      std::fabs(s.ps.y[k] - (iy + 0.5) * a),
                      std::fabs(s.ps.z[k] - (iz + 0.5) * a)});
  }
  return worst;
}

Config probe(double strain) {
  Config q;
  q.prepare.confining_stress = kSigma0;
  q.probe.shear_strain = strain;
  return q;
}

}  // namespace

// The contact stress of the crystal is F(2R - a) / a^2 on every axis; an isotropic strain
// imposed by the cell's rate maps every sphere with the cell (it stays on its lattice site, as
// its forces balance) and the stress follows the analytic value at the new spacing.
TEST(PeriodicCell, LatticeUnderIsotropicStrainGivesAnalyticStress) {
  const int n = 4;
  const double a0 = 2 * kR * (1 - 2e-4);
  Scene s = test::sc_periodic_crystal(n, kR, a0);
  s.rebuild();
  s.compute_forces();
  const double sig0 = hertz_sc_stress(s, a0);
  Mat3 lw = love_weber_stress(s, false);
  for (int a = 0; a < 3; ++a) {
    EXPECT_NEAR(lw[a][a] / sig0, 1.0, 1e-12) << "axis " << a;
    for (int b = 0; b < 3; ++b) {
      if (b != a) {
        EXPECT_LT(std::fabs(lw[a][b]), 1e-9 * sig0);
      }
    }
  }
  EXPECT_EQ(count_contacts(s), 3 * n * n * n);
  // Compress isotropically by 1e-4 through the rate, undamped dynamics.
  s.dt = 0.3 * critical_time_step(s);
  const long steps = 400;
  const double rate = -1e-4 / (steps * s.dt);
  s.domain.rate = {rate, rate, rate};
  for (long k = 0; k < steps; ++k) s.step();
  s.domain.rate = {};
  const double a1 = s.domain.length[0] / n;
  EXPECT_NEAR(a1 / a0, std::pow(1 + rate * s.dt, steps), 1e-14);
  EXPECT_LT(a1 / a0, 1 - 0.99e-4);
  EXPECT_EQ(s.domain.length[1], s.domain.length[0]);
  EXPECT_EQ(s.domain.length[2], s.domain.length[0]);
  EXPECT_LT(off_lattice(s, n, a1), 1e-12 * a1) << "the motion is not homogeneous";
  s.compute_forces();
  lw = love_weber_stress(s, false);
  const double sig1 = hertz_sc_stress(s, a1);
  ASSERT_GT(sig1 / sig0, 1.5);  // the strain is a fair share of the overlap
  for (int a = 0; a < 3; ++a) EXPECT_NEAR(lw[a][a] / sig1, 1.0, 1e-9) << "axis " << a;
}

// The cell servo compresses a touching crystal to sigma0: both preparation methods reach the
// two equilibrium criteria, the cell stays cubic, the spacing is the closed form's, and there
// is no wall and no wall contact anywhere.
class PeriodicServo : public ::testing::TestWithParam<const char*> {};

TEST_P(PeriodicServo, ReachesTargetStressOnLattice) {
  const int n = 4;
  Scene s = test::sc_periodic_crystal(n, kR, 2 * kR);
  History h;
  Progress pr(false);
  PrepareConfig p;
  p.confining_stress = kSigma0;
  p.unbalanced_ratio = 1e-6;
  p.stress_tolerance = 1e-4;
  p.max_steps = 400000;
  h.interval = 10;
  const StageTiming t = std::string(GetParam()) == "fire" ? compress_fire(s, p, h, pr)
                                                            : compress_isotropic(s, p, h, pr);
  EXPECT_GT(t.steps, 0);
  const Mat3 lw = love_weber_stress(s, false);
  for (int a = 0; a < 3; ++a) EXPECT_NEAR(lw[a][a] / kSigma0, 1.0, p.stress_tolerance);
  EXPECT_LT(unbalanced_ratio(s), p.unbalanced_ratio);
  const test::ScPeriodicClosedForm cf =
      test::sc_periodic_closed_form(kR, kSigma0, 1e-6, s.material);
  // sigma ~ overlap^1.5 and overlap / a ~ 1e-3: a stress error of 1e-4 moves a by ~1e-7.
  for (int a = 0; a < 3; ++a) EXPECT_NEAR(s.domain.length[a] / n / cf.a, 1.0, 1e-6);
  EXPECT_EQ(s.domain.rate, (std::array<double, 3>{}));
  EXPECT_FALSE(s.has_walls);
  EXPECT_TRUE(s.wall_cand.empty());
  EXPECT_TRUE(s.wall_fn.empty());
  EXPECT_EQ(contact_counts(s).nc, 3 * n * n * n);
  EXPECT_NEAR(sample_state(s).void_ratio / cf.e, 1.0, 1e-5);
  ASSERT_GT(h.columns[0].size(), 2u);
  // The history's wall columns hold the cell's faces.
  EXPECT_EQ(h.columns[10].back(), h.columns[9].back() + s.domain.length[0]);
}

// The same on a mixture (100 spheres, PSR 2, FC 30 %, from a dense cloud: damped dynamics
// takes about 200 000 steps) with the default criteria: the cell's stress within the
// tolerance on every axis, the cell smaller, and no wall contact.
TEST_P(PeriodicServo, ReachesTargetStressOnMixture) {
  Scene s = test::periodic_mixture(test::tiny_mixture(100, 0.55));
  History h;
  Progress pr(false);
  PrepareConfig p;
  p.relax_steps = 400;
  relax_overlaps(s, p, h, pr);
  const double L0 = s.domain.length[0];
  const StageTiming t = std::string(GetParam()) == "fire" ? compress_fire(s, p, h, pr)
                                                            : compress_isotropic(s, p, h, pr);
  const Mat3 lw = love_weber_stress(s, false);
  for (int a = 0; a < 3; ++a) EXPECT_NEAR(lw[a][a] / p.confining_stress, 1.0, p.stress_tolerance);
  EXPECT_LT(unbalanced_ratio(s), p.unbalanced_ratio);
  EXPECT_LT(s.volume(), 0.9 * L0 * L0 * L0);  // the cell did the compressing
  EXPECT_TRUE(s.wall_cand.empty());
  const auto wf = wall_forces_total(s);
  for (double f : wf) EXPECT_EQ(f, 0.0);
  std::printf("periodic mixture, %s: %ld steps, %.2f s, e = %.4f\n", GetParam(), t.steps,
              t.wall_s, sample_state(s).void_ratio);
}

INSTANTIATE_TEST_SUITE_P(Methods, PeriodicServo, ::testing::Values("dynamic", "fire"),
                         [](const auto& info) { return std::string(info.param); });

// The crystal at its exact equilibrium spacing: the linear probe with periodic boundary
// conditions gives the closed form's linear G0 (tangent of the z chains with the lateral
// sigma0 over the shrinking area) with every solver, the dynamic probe its secant at 1e-5.
TEST(PeriodicCell, SimpleCubicG0MatchesClosedForm) {
  const int n = 4;
  const HertzMaterial m;
  const test::ScPeriodicClosedForm cf = test::sc_periodic_closed_form(kR, kSigma0, 1e-5, m);
  ASSERT_GT(cf.G0_tangent / cf.G0_linear - 1.0, 2e-4);  // the area term is resolved
  ASSERT_GT(cf.G0 / cf.G0_linear - 1.0, 2e-3);          // the secant is told apart
  Scene s = test::sc_periodic_crystal(n, kR, cf.a);
  s.rebuild();
  s.compute_forces();
  update_time_step(s, 0.3, kSigma0);
  for (LinearSolver solver : {LinearSolver::CG, LinearSolver::CGIncompleteCholesky}) {
    Scene t = s;
    LinearProbeOptions o;
    o.solver = solver;
    EXPECT_NEAR(linear_probe(t, probe(1e-6), o).probe.G0 / cf.G0_linear, 1.0, 1e-8)
        << solver_name(solver);
  }
  Scene lin = s;
  const LinearProbeResult r = linear_probe(lin, probe(1e-6));  // LDLT
  EXPECT_NEAR(r.probe.G0 / cf.G0_linear, 1.0, 1e-9);
  EXPECT_NEAR(r.probe.G0_contact / cf.G0_linear, 1.0, 1e-9);
  EXPECT_NEAR(r.probe.d_eps2 / r.probe.d_eps1 / cf.eps2_over_eps1, 1.0, 1e-6);
  EXPECT_NEAR(r.probe.d_eps3 / r.probe.d_eps2, 1.0, 1e-9);
  EXPECT_EQ(r.network.kept, n * n * n);
  test::expect_sc_stiffness(r.stiffness, 2 * cf.G0_tangent, kSigma0, cf.G0_linear, 1e-8,
                            "periodic, ldlt");
  EXPECT_EQ(r.dofs, 6 * n * n * n + 2 - 3);  // two free edges; one translation pinned
  EXPECT_EQ(r.dofs_pinned, 3);
  EXPECT_LT(r.residual, 1e-9);
  History h;
  Progress pr(false);
  const ProbeResult d = triaxial_probe(s, probe(1e-5), h, pr);
  EXPECT_TRUE(d.quasi_static) << "kinetic ratio " << d.max_kinetic_ratio;
  EXPECT_NEAR(d.G0 / cf.G0, 1.0, 5e-4) << "dynamic " << d.G0 << " secant " << cf.G0;
  EXPECT_NEAR(d.G0_contact / cf.G0, 1.0, 5e-4) << "dynamic, contact stress " << d.G0_contact;
  std::printf("periodic SC: linear G0 %.7e (closed form %.7e), dynamic G0 %.7e (secant %.7e), "
              "%ld probe steps\n", r.probe.G0, cf.G0_linear, d.G0, cf.G0, d.timing.steps);
}

// The bar for the periodic cell: linear and dynamic G0 within 1 % at strain +-1e-6 on
// a mixture prepared by FIRE with the default criteria (configs/ci/tiny.toml's sample in a
// periodic cell: 400 spheres, PSR 2, FC 30 %).
TEST(PeriodicCell, LinearAgreesWithDynamicProbeOnMixtureAtStrain1e6) {
  const PrepareConfig p = test::fire_settings();
  Scene s = test::fire_prepared(test::periodic_mixture(test::tiny_mixture()), p);
  History h;
  Progress pr(false);
  const Mat3 lw = love_weber_stress(s, false);
  for (int a = 0; a < 3; ++a) EXPECT_NEAR(lw[a][a] / p.confining_stress, 1.0, p.stress_tolerance);
  EXPECT_TRUE(s.wall_cand.empty());
  Scene lin = s, ext = s;
  const LinearProbeResult r = linear_probe(lin, probe(1e-6));
  const ProbeResult d = triaxial_probe(s, probe(1e-6), h, pr);
  const ProbeResult e = triaxial_probe(ext, probe(-1e-6), h, pr);
  EXPECT_TRUE(d.quasi_static);
  EXPECT_TRUE(e.quasi_static);
  EXPECT_NEAR(r.probe.G0 / d.G0, 1.0, 0.01) << "linear " << r.probe.G0 << " dynamic " << d.G0;
  EXPECT_NEAR(r.probe.G0 / e.G0, 1.0, 0.01) << "linear " << r.probe.G0 << " extension " << e.G0;
  EXPECT_LT(r.residual, 1e-9);
  EXPECT_GT(r.network.kept, 200);
  std::printf("periodic mixture: linear G0 %.6e, dynamic at +1e-6 %.6e, at -1e-6 %.6e; "
              "kept %lld of 400\n", r.probe.G0, d.G0, e.G0, static_cast<long long>(r.network.kept));
}

// A ring of contacts that closes through the cell's boundary wraps around it and carries load;
// the same ring closing inside the cell is a finite cluster and is removed, as is a dangling
// particle hanging on the wrapping ring.
TEST(PeriodicCell, LoadNetworkKeepsWhatWrapsAroundTheCell) {
  const std::vector<std::pair<std::int32_t, std::int32_t>> pairs = {
      {0, 1}, {1, 2}, {2, 3}, {3, 0},  // ring A, closing through the x boundary
      {4, 5}, {5, 6}, {6, 7}, {7, 4},  // ring B, closing inside the cell
      {1, 8}};                         // particle 8 dangles on ring A
  std::vector<std::array<int, 3>> shift(pairs.size(), std::array<int, 3>{0, 0, 0});
  shift[3] = {-1, 0, 0};
  const std::vector<std::uint8_t> no_walls(9, 0);
  const LoadNetwork net = load_network(9, pairs, no_walls, {}, shift);
  for (int i = 0; i < 9; ++i) EXPECT_EQ(net.index[i] >= 0, i <= 3) << "particle " << i;
  EXPECT_EQ(net.kept, 4);
  EXPECT_EQ(net.removed_few_contacts, 1);
  EXPECT_EQ(net.clusters_removed, 1);
  EXPECT_EQ(net.removed_in_clusters, 4);
  // With no shift anywhere nothing wraps.
  const LoadNetwork none = load_network(9, pairs, no_walls, {},
                                        std::vector<std::array<int, 3>>(pairs.size()));
  EXPECT_EQ(none.kept, 0);
}

// `tamp run` with sample.boundary = "periodic": the prepared cell's stress is the target, the
// summary and the result file record the cell, and the probe is quasi-static.
TEST(PeriodicCell, RunProtocolRecordsTheCell) {
  const std::string out = (tamp::test::unique_temp_dir("tamp_periodic") / "run.h5").string();
  const Config cfg = load_config(std::string(TAMP_SOURCE_DIR) + "/configs/ci/tiny.toml",
                                 {"sample.boundary=\"periodic\"", "output.history_interval=50"});
  const nlohmann::json j = run_protocol(cfg, out, 1);
  EXPECT_EQ(j["boundary"], "periodic");
  for (const char* k : {"stress_xx", "stress_yy", "stress_zz"})
    EXPECT_NEAR(j[k].get<double>() / cfg.prepare.confining_stress, 1.0,
                cfg.prepare.stress_tolerance) << k;
  EXPECT_NEAR(j["mean_stress"].get<double>() / cfg.prepare.confining_stress, 1.0,
              cfg.prepare.stress_tolerance);
  EXPECT_TRUE(j["probe_quasi_static"].get<bool>());
  EXPECT_GT(j["G0"].get<double>(), 0.0);  // and G0 from the file's states: test_result_state.cpp
  const ResultData r = read_result(out);
  std::filesystem::remove(out);
  std::filesystem::remove(std::filesystem::path(out).replace_extension(".xdmf"));
  double lx = 0.0, e = 0.0, solid = 0.0;
  for (const auto& [k, v] : r.scalars) {
    if (k == "box_lx") lx = v;
    if (k == "void_ratio") e = v;
  }
  for (double rad : r.radius) solid += 4.0 / 3.0 * M_PI * rad * rad * rad;
  ASSERT_GT(lx, 0.0);
  EXPECT_EQ(lx, j["box_lx"].get<double>());
  const double v = lx * j["box_ly"].get<double>() * j["box_lz"].get<double>();
  EXPECT_NEAR(v / solid - 1.0, e, 1e-12);
  // The history's wall columns are the cell's faces: x_lo stays at 0, x_hi follows the edge.
  for (const auto& [name, col] : r.history) {
    if (name == "wall_xlo") {
      EXPECT_EQ(col.back(), 0.0);
    } else if (name == "wall_xhi") {
      EXPECT_NEAR(col.back() / lx, 1.0, 1e-4);
    }
  }
}

TEST(PeriodicCell, RefusesCellTooSmallForThePairList) {
  const Config cfg = load_config(std::string(TAMP_SOURCE_DIR) + "/configs/ci/tiny.toml",
                                 {"sample.boundary=\"periodic\"", "sample.particles=20"});
  try {
    run_protocol(cfg, "", 1);
    FAIL() << "a 20-sphere periodic cell was accepted";
  } catch (const std::runtime_error& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("tiny.toml: sample.boundary"), std::string::npos) << m;
    EXPECT_NE(m.find("sample.particles"), std::string::npos) << m;
    EXPECT_EQ(m.find('\n'), std::string::npos) << m;
  }
}

// An FCC crystal (500 equal spheres, just apart) compressed to the target stress in the
// periodic cell: all its contacts close at once and stiffen as the stress rises, which a servo
// dividing by the tangent stiffness of each edge alone overcorrects into an oscillation
// (stopped by the servo watch at step 1000). The damped servo and FIRE must reach the same
// crystal: the same contacts and the same G0 from the linear probe.
TEST(PeriodicServo, FccCrystalReachesTheTargetWithDynamicsAndFire) {
  const std::filesystem::path dir = tamp::test::unique_temp_dir("tamp_fcc");
  const std::string packing = (dir / "fcc500.txt").string();
  {
    const double r = 0.005, a = 2.0 * std::sqrt(2.0) * r * 1.0005;  // 0.05 % apart
    const int n = 5;
    std::FILE* f = std::fopen(packing.c_str(), "w");
    ASSERT_NE(f, nullptr);
    std::fprintf(f, "%d %.17g %.17g %.17g\n", 4 * n * n * n, n * a, n * a, n * a);
    const double basis[4][3] = {{0, 0, 0}, {0.5, 0.5, 0}, {0.5, 0, 0.5}, {0, 0.5, 0.5}};
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < n; ++j)
        for (int k = 0; k < n; ++k)
          for (const auto& b : basis)
            std::fprintf(f, "%.17g %.17g %.17g %.17g\n", (i + b[0] + 0.25) * a,
                         (j + b[1] + 0.25) * a, (k + b[2] + 0.25) * a, r);
    std::fclose(f);
  }
  nlohmann::json j[2];
  const char* methods[2] = {"dynamic", "fire"};
  for (int m = 0; m < 2; ++m) {
    const Config cfg = load_config(
        std::string(TAMP_SOURCE_DIR) + "/configs/ci/tiny.toml",
        {"sample.packing=\"" + packing + "\"", "sample.boundary=\"periodic\"",
         std::string("prepare.method=\"") + methods[m] + "\"", "probe.method=\"linear\""});
    j[m] = run_protocol(cfg, "", 1);
    for (const char* k : {"stress_xx", "stress_yy", "stress_zz"})
      EXPECT_NEAR(j[m][k].get<double>() / 200e3, 1.0, 1e-3) << methods[m] << " " << k;
    EXPECT_EQ(j[m]["Nc"].get<long>(), 6 * 500) << methods[m];  // 12 neighbours each
  }
  EXPECT_NEAR(j[0]["G0"].get<double>() / j[1]["G0"].get<double>(), 1.0, 1e-4);
  std::filesystem::remove_all(dir);
}

// The cell's FIRE forces read the contact stress's diagonal every step from its own loop
// (love_weber_normal_stresses): it must be the full tensor's diagonal to the bit, on random
// overlapping mixtures whose lists hold touching and apart pairs, in the cell and between
// walls, for both contact models.
TEST(PeriodicCell, NormalStressesAreTheStressTensorsDiagonalToTheBit) {
  for (const bool periodic : {true, false})
    for (const ContactModel m : {ContactModel::Frictionless, ContactModel::MindlinNoSlip})
      for (const std::uint64_t seed : {1u, 2u}) {
        Scene s = test::random_mixture(periodic, seed, m);
        s.dt = 1e-8;
        s.rebuild();
        s.compute_forces();
        std::int64_t touching = 0;
        for (const double fn : s.state.fn) touching += fn > 0.0;
        ASSERT_GT(touching, 100);
        ASSERT_LT(touching, s.list.size() - 100);  // apart pairs too
        const Mat3 full = love_weber_stress(s, false);
        // Its terms from each SIMD kernel this CPU runs, and from the scalar loop alone.
        for (const char* isa : {"", "sse2", "avx2", "avx512f", "scalar"}) {
          if (*isa && std::string(isa) != "scalar" && !simd_arch_available(isa)) continue;
          s.simd = std::string(isa) != "scalar";
          s.simd_isa = s.simd ? isa : "";
          const std::array<double, 3> diag = love_weber_normal_stresses(s);
          for (int a = 0; a < 3; ++a) {
            EXPECT_NE(diag[a], 0.0);
            EXPECT_EQ(diag[a], full[a][a]) << "axis " << a << ", periodic " << periodic
                                           << ", seed " << seed << ", isa '" << isa << "'";
          }
        }
      }
}
