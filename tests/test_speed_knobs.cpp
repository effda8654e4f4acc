// Knobs of the speed-against-accuracy chart (docs/methods.md, "Speed against accuracy") and
// what a scene skips ("Model no more than a scene needs"): density scaling of the preparation
// (prepare.mass_scaling), the error a float pair kernel on double positions would make at the
// probe's strain (the kernels are double only), and the frictionless probe when sliding is
// allowed at zero friction.
#include <array>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "cli_util.hpp"
#include "runtime/io/checkpoint.hpp"
#include "runtime/io/config.hpp"
#include "runtime/io/result_io.hpp"
#include "runtime/run/run.hpp"
#include "runtime/scene/inertia.hpp"
#include "runtime/stages/fire.hpp"
#include "runtime/stages/probe.hpp"
#include "runtime/stages/relax.hpp"
#include "runtime/stages/time_step.hpp"
#include "test_util.hpp"

namespace fs = std::filesystem;
using namespace tamp;

namespace {

// Four spheres of radii 1, 1.5, 3 and 4 mm, far apart.
Scene four_spheres() {
  Scene s = test::empty_scene(4, true, 1.0);
  const double r[4] = {1e-3, 1.5e-3, 3e-3, 4e-3};
  for (int i = 0; i < 4; ++i) {
    s.ps.x[i] = 0.1 + 0.2 * i, s.ps.y[i] = s.ps.z[i] = 0.5;
    s.ps.set_sphere(i, r[i], s.density);
  }
  return s;
}

// The 100-sphere dense cloud of tests/test_checkpoint.cpp (PSR 2, FC 30 %), FIRE to loose
// criteria: a whole run in about a second.
Config dense_config(const std::vector<std::string>& overrides) {
  const std::string toml =
      "[sample]\nfines_content = 0.30\npsr = 2.0\nparticles = 100\nseed = 3\n"
      "initial_solid_fraction = 0.55\n"
      "[prepare]\nrelax_steps = 400\nunbalanced_ratio = 1.0e-3\nstress_tolerance = 1.0e-2\n"
      "method = \"fire\"\n[output]\nprogress = false\n";
  return parse_config(toml, "dense.toml", overrides);
}

// The 100-sphere dense cloud prepared by FIRE to loose criteria (as dense_config runs it).
Scene prepared_dense(int spheres = 100) {
  Scene s = test::walled_mixture(test::tiny_mixture(spheres, 0.55));
  History h;
  Progress pr(false);
  PrepareConfig p;
  p.relax_steps = 400;
  p.unbalanced_ratio = 1e-3;
  p.stress_tolerance = 1e-2;
  relax_overlaps(s, p, h, pr);
  compress_fire(s, p, h, pr);
  return s;
}

// Love-Weber stress component n.sigma.n (times the volume) of the Hertz normal forces of
// `pairs` after the probe's affine strain gamma along the unit vector n (axial 2/3 gamma,
// lateral -1/3 gamma: F = (1 + gamma / 3) I - gamma n n). The branch vectors come from double
// positions, as a mixed-precision kernel would keep them; the pair arithmetic runs in Real,
// with the overlap rsum - d in double first when overlap_in_double.
template <class Real>
double strained_stress(const Scene& s, const std::vector<std::int64_t>& pairs, double gamma,
                       bool overlap_in_double, const std::array<double, 3>& n) {
  const double cn = s.material.normal_prefactor();
  const double* pos[3] = {s.ps.x.data(), s.ps.y.data(), s.ps.z.data()};
  double sum = 0.0;
  for (const std::int64_t p : pairs) {
    const std::int32_t i = s.list.pair_i[p], j = s.list.pair_j[p];
    double b0[3], b[3];
    for (int a = 0; a < 3; ++a) b0[a] = pos[a][j] - pos[a][i];
    const double bn = b0[0] * n[0] + b0[1] * n[1] + b0[2] * n[2];
    for (int a = 0; a < 3; ++a) b[a] = (1.0 + gamma / 3.0) * b0[a] - gamma * bn * n[a];
    const double ri = s.ps.radius[i], rj = s.ps.radius[j];
    const Real rx = static_cast<Real>(b[0]), ry = static_cast<Real>(b[1]),
               rz = static_cast<Real>(b[2]);
    const Real rn = static_cast<Real>(b[0] * n[0] + b[1] * n[1] + b[2] * n[2]);
    const Real d = std::sqrt(rx * rx + ry * ry + rz * rz);
    const Real ov = overlap_in_double
                        ? static_cast<Real>(ri + rj - std::sqrt(b[0] * b[0] + b[1] * b[1] +
                                                                b[2] * b[2]))
                        : static_cast<Real>(ri + rj) - d;
    if (ov <= 0) continue;
    const Real reff = static_cast<Real>(ri * rj / (ri + rj));
    const Real f = static_cast<Real>(cn) * std::sqrt(reff) * ov * std::sqrt(ov);
    sum += static_cast<double>(f * rn * rn / d);
  }
  return sum;
}

// Relative error of the float stress increment, root mean square over 13 strain directions
// (the axes, the face and the body diagonals): the rounding error of one increment is one
// random draw (on the 100-sphere sample it moved from 1.4e-3 to 6.0e-3 at 1e-5 when a new
// particle order gave another sample), 13 draws give its typical size.
double float_increment_error(const Scene& s, const std::vector<std::int64_t>& pairs,
                             double gamma, bool overlap_in_double) {
  std::vector<std::array<double, 3>> dirs;
  for (int x = -1; x <= 1; ++x)
    for (int y = -1; y <= 1; ++y)
      for (int z = 0; z <= 1; ++z) {
        if (z == 0 && (y < 0 || (y == 0 && x <= 0))) continue;  // one of each +-n
        const double l = std::sqrt(double(x * x + y * y + z * z));
        dirs.push_back({x / l, y / l, z / l});
      }
  double sq = 0.0;
  for (const auto& n : dirs) {
    const double exact = strained_stress<double>(s, pairs, gamma, false, n) -
                         strained_stress<double>(s, pairs, 0.0, false, n);
    const double approx = strained_stress<float>(s, pairs, gamma, overlap_in_double, n) -
                          strained_stress<float>(s, pairs, 0.0, overlap_in_double, n);
    sq += (approx / exact - 1.0) * (approx / exact - 1.0);
  }
  return std::sqrt(sq / static_cast<double>(dirs.size()));
}

// dt of the last /history row of the preparation (stage 1).
double last_prepare_dt(const ResultData& r) {
  const std::vector<double>* stage = nullptr;
  const std::vector<double>* dt = nullptr;
  for (const auto& [name, col] : r.history) {
    if (name == "stage") stage = &col;
    if (name == "dt") dt = &col;
  }
  double last = 0.0;
  for (std::size_t k = 0; k < stage->size(); ++k)
    if ((*stage)[k] == 1.0) last = (*dt)[k];
  return last;
}

}  // namespace

// Spheres lighter than f x the lightest get that mass (and 0.4 m r^2 with it); the others keep
// theirs; f = 1 gives back set_sphere's values bit for bit.
TEST(DensityScaling, FloorsTheLightSpheresAndRestoresTheTrueMasses) {
  Scene s = four_spheres();
  set_inertia(s, 8.0);
  const double floor = 8.0 * sphere_mass(1e-3, s.density);
  EXPECT_DOUBLE_EQ(s.mass_scaling, 8.0);
  for (int i = 0; i < 2; ++i) {  // 1 and 1.5 mm: below 2 mm, so floored
    EXPECT_DOUBLE_EQ(1.0 / s.ps.inv_mass[i], floor) << i;
    EXPECT_DOUBLE_EQ(1.0 / s.ps.inv_inertia[i], 0.4 * floor * s.ps.radius[i] * s.ps.radius[i]);
  }
  for (int i = 2; i < 4; ++i)  // 3 and 4 mm: heavier than the floor
    EXPECT_DOUBLE_EQ(1.0 / s.ps.inv_mass[i], sphere_mass(s.ps.radius[i], s.density)) << i;
  set_inertia(s, 1.0);
  const Scene t = four_spheres();
  EXPECT_DOUBLE_EQ(s.mass_scaling, 1.0);
  for (int i = 0; i < 4; ++i) {
    EXPECT_EQ(s.ps.inv_mass[i], t.ps.inv_mass[i]) << i;
    EXPECT_EQ(s.ps.inv_inertia[i], t.ps.inv_inertia[i]) << i;
  }
}

// The reference step's stiffness grows as r (Hertz at a contact force ~ sigma r^2), so at a
// floor mass f m(rmin) the largest floored sphere, of radius rmin f^(1/3), sets the step:
// f^(1/3) times the unscaled one; when the floor covers every sphere (f > (rmax / rmin)^3) it
// is the largest sphere: sqrt(f rmin / rmax) times.
TEST(DensityScaling, ReferenceStepGrowsByTheCubeRootOfTheFactor) {
  Scene s = four_spheres();
  const double dt1 = reference_time_step(s, 200e3);
  set_inertia(s, 8.0);
  EXPECT_NEAR(reference_time_step(s, 200e3) / dt1, 2.0, 1e-12);
  set_inertia(s, 27.0);
  EXPECT_NEAR(reference_time_step(s, 200e3) / dt1, 3.0, 1e-12);
  set_inertia(s, 1000.0);  // floor above the 4 mm sphere's mass (64 m(rmin))
  EXPECT_NEAR(reference_time_step(s, 200e3) / dt1, std::sqrt(1000.0 / 4.0), 1e-12);
  set_inertia(s, 1.0);
  EXPECT_EQ(reference_time_step(s, 200e3), dt1);
}

// A run with mass scaling prepares at a larger step (the light spheres are heavier), then
// probes with the true masses: the probe's step is the unscaled run's (to the difference
// between the two prepared states), and the results report the material's density.
TEST(DensityScaling, RunPreparesScaledAndProbesWithTheTrueMasses) {
  const fs::path dir = test::scratch();
  const std::string plain = (dir / "plain.h5").string(), scaled = (dir / "scaled.h5").string();
  const auto a = run_protocol(dense_config({}), plain, 1);
  const auto b = run_protocol(dense_config({"prepare.mass_scaling=8"}), scaled, 1);
  EXPECT_EQ(a["mass_scaling"].get<double>(), 1.0);
  EXPECT_EQ(b["mass_scaling"].get<double>(), 8.0);
  EXPECT_EQ(b["density"].get<double>(), 2650.0);
  EXPECT_EQ(result_summary(scaled)["density"].get<double>(), 2650.0);
  // Preparation: FIRE's step ends at about one critical step, which the floor of 8 x the
  // lightest mass raises by 8^(1/3) = 2 (the reference step) up to sqrt(8) (no sphere's mass
  // grows more than 8 x), to within the difference between the two prepared states.
  const double prep_ratio =
      last_prepare_dt(read_result(scaled)) / last_prepare_dt(read_result(plain));
  EXPECT_GT(prep_ratio, 1.5);
  EXPECT_LT(prep_ratio, std::sqrt(8.0) * 1.2);
  // Probe: the true masses' step. Left scaled, it would be the 1.5x-2.8x larger one above.
  const double probe_ratio = b["dt"].get<double>() / a["dt"].get<double>();
  EXPECT_GT(probe_ratio, 0.85);
  EXPECT_LT(probe_ratio, 1.15);
  // The same equilibrium criteria, reached by another path: both at the confining stress.
  for (const char* k : {"stress_xx", "stress_yy", "stress_zz"})
    EXPECT_NEAR(b[k].get<double>() / 200e3, 1.0, 1e-2) << k;
  EXPECT_TRUE(b["probe_quasi_static"].get<bool>());
}

// The scaled masses and their factor are saved in a checkpoint: stopped in the middle of the
// scaled FIRE compression and resumed, the run ends bitwise where an uninterrupted one does.
TEST(DensityScaling, ResumedInTheScaledCompressionBitwise) {
  const fs::path dir = test::scratch();
  const Config cfg = dense_config({"prepare.mass_scaling=8"});
  const std::string whole = (dir / "whole.h5").string(), parts = (dir / "parts.h5").string();
  const auto a = run_protocol(cfg, whole, 1);
  RunOptions stop;
  stop.threads = 1;
  stop.stop_at_step = 900;  // relax ends at 400
  EXPECT_THROW(run_protocol(cfg, parts, stop), RunInterrupted);
  ASSERT_TRUE(fs::exists(checkpoint_path(parts)));
  RunOptions resume;
  resume.threads = 1;
  resume.resume = true;
  const auto b = run_protocol(cfg, parts, resume);
  int compared = 0;
  for (const auto& [k, v] : a.items()) {
    if (k.rfind("wall_s", 0) == 0 || k == "cpu_s") continue;
    EXPECT_EQ(v.dump(), b[k].dump()) << k;
    ++compared;
  }
  EXPECT_GT(compared, 20);
  EXPECT_GT(a["steps_compress"].get<long>(), 500);  // the stop fell inside the compression
}

// Stiffness masses: m = m(rmax) r / rmax, so every sphere has the largest one's period
// sqrt(m / k) at the reference stress (k ~ r); the reference step is that sphere's with its
// true mass, and set_inertia(s, 1) gives back the true masses bit for bit.
TEST(StiffnessMasses, EverySphereHasTheLargestOnesPeriod) {
  Scene s = four_spheres();
  Scene largest = four_spheres();
  for (int i = 0; i < 4; ++i) largest.ps.set_sphere(i, 4e-3, largest.density);
  set_inertia(s, 1.0, true);
  EXPECT_TRUE(s.stiffness_masses);
  for (int i = 0; i < 4; ++i) {
    const double m = 1.0 / s.ps.inv_mass[i], r = s.ps.radius[i];
    EXPECT_NEAR(m / r, sphere_mass(4e-3, s.density) / 4e-3, 1e-12 * m / r) << i;
    EXPECT_NEAR(1.0 / s.ps.inv_inertia[i], 0.4 * m * r * r, 1e-12 * m * r * r) << i;
  }
  EXPECT_NEAR(reference_time_step(s, 200e3) / reference_time_step(largest, 200e3), 1.0, 1e-12);
  set_inertia(s, 1.0);
  const Scene t = four_spheres();
  EXPECT_FALSE(s.stiffness_masses);
  for (int i = 0; i < 4; ++i) EXPECT_EQ(s.ps.inv_mass[i], t.ps.inv_mass[i]) << i;
}

// prepare.masses = "stiffness": FIRE switches to stiffness masses once the unbalanced ratio is
// below prepare.stiffness_masses_below, so it ends at a larger step than with the true masses
// (the PSR 2 mixture's radii span 4x); the probe runs with the true masses; the criteria hold.
TEST(StiffnessMasses, FireSwitchesInTheBasinAndProbesWithTheTrueMasses) {
  const fs::path dir = test::scratch();
  const std::string plain = (dir / "plain.h5").string(), stiff = (dir / "stiff.h5").string();
  const auto a = run_protocol(dense_config({}), plain, 1);
  const auto b = run_protocol(dense_config({"prepare.masses=\"stiffness\"",
                                            "prepare.stiffness_masses_below=0.1"}), stiff, 1);
  EXPECT_EQ(b["masses"].get<std::string>(), "stiffness");
  const double prep_ratio =
      last_prepare_dt(read_result(stiff)) / last_prepare_dt(read_result(plain));
  EXPECT_GT(prep_ratio, 1.5);
  const double probe_ratio = b["dt"].get<double>() / a["dt"].get<double>();
  EXPECT_GT(probe_ratio, 0.85);
  EXPECT_LT(probe_ratio, 1.15);
  EXPECT_LT(b["unbalanced_ratio"].get<double>(), 1e-3);
  for (const char* k : {"stress_xx", "stress_yy", "stress_zz"})
    EXPECT_NEAR(b[k].get<double>() / 200e3, 1.0, 1e-2) << k;
  EXPECT_THROW(run_protocol(dense_config({"prepare.masses=\"stiffness\"",
                                          "prepare.method=\"dynamic\""}), "", 1),
               std::runtime_error);
}

// The switch is part of the saved state: a run stopped after it and resumed, and a run on two
// threads, end bitwise where the one-thread run does.
TEST(StiffnessMasses, ResumedAndTwoThreadsBitwise) {
  const fs::path dir = test::scratch();
  const Config cfg = dense_config({"prepare.masses=\"stiffness\"",
                                   "prepare.stiffness_masses_below=0.1"});
  const std::string whole = (dir / "whole.h5").string(), parts = (dir / "parts.h5").string();
  const auto a = run_protocol(cfg, whole, 1);
  RunOptions stop;
  stop.threads = 1;
  stop.stop_at_step = 400 + a["steps_compress"].get<long>() / 2;  // relax ends at 400
  EXPECT_THROW(run_protocol(cfg, parts, stop), RunInterrupted);
  RunOptions resume;
  resume.threads = 1;
  resume.resume = true;
  const auto b = run_protocol(cfg, parts, resume);
  const auto c = run_protocol(cfg, (dir / "two.h5").string(), 2);
  int compared = 0;
  for (const auto& [k, v] : a.items()) {
    if (k.rfind("wall_s", 0) == 0 || k == "cpu_s") continue;
    EXPECT_EQ(v.dump(), b[k].dump()) << k;
    if (k != "threads") {
      EXPECT_EQ(v.dump(), c[k].dump()) << k;
    }
    ++compared;
  }
  EXPECT_GT(compared, 20);
}

// The kernels are double only (DESIGN.md's templated real type is not implemented). What a
// float pair kernel on double positions would cost at the probe: float rounds the centre
// distance d to ~6e-8 d, which is ~1e-3 of a contact overlap (~1e-3 d at 200 kPa), and the
// probe's increment of the overlap is ~gamma d, so the contact stress increment carries an
// error ~ 6e-8 / gamma per contact, averaged down over the contacts: small at the paper's
// 1e-5, growing as 1 / gamma. Computing the overlap rsum - d in double and only the rest in
// float removes it (relative error ~6e-8 of the force, 1e-6 of the increment at 1e-5).
// docs/methods.md quotes the numbers this prints.
TEST(FloatPairArithmetic, StressIncrementErrorAtTheProbeStrain) {
  const Scene s = prepared_dense(400);
  std::vector<std::int64_t> pairs;
  for (std::int64_t p = 0; p < s.list.size(); ++p)
    if (s.state.fn[p] > 0.0) pairs.push_back(p);
  ASSERT_GT(pairs.size(), 100u);
  const double e5 = float_increment_error(s, pairs, 1e-5, false);
  const double e6 = float_increment_error(s, pairs, 1e-6, false);
  const double e7 = float_increment_error(s, pairs, 1e-7, false);
  const double d5 = float_increment_error(s, pairs, 1e-5, true);
  const double d7 = float_increment_error(s, pairs, 1e-7, true);
  std::printf("contacts %zu; float pair arithmetic: stress increment error %.2e at 1e-5, %.2e at "
              "1e-6, %.2e at 1e-7; overlap in double: %.2e at 1e-5, %.2e at 1e-7\n",
              pairs.size(), e5, e6, e7, d5, d7);
  // Measured on this sample (400 spheres, 716 contacts): 1.67e-3, 1.98e-2, 9.5e-2; 1.25e-6,
  // 1.22e-4. The error of a sum of independent roundings falls as 1 / sqrt(contacts): the
  // 100-sphere sample's 143 contacts give 6.4e-3 at 1e-5, a paper-size sample far less.
  EXPECT_LT(e5, 5e-3);        // well inside the 1 % bar at the paper's strain ...
  EXPECT_GT(e7, 0.05);        // ... unusable at 1e-7,
  EXPECT_GT(e7, 10.0 * e5);   // growing as 1 / gamma: rounding, not the strain
  EXPECT_LT(d5, 1e-5);        // the overlap in double removes it
  EXPECT_LT(d7, 1e-3);
}

// Sliding at zero friction caps every tangential spring at zero: the probe runs frictionless
// (no tangential state, no rotation) and gives the G0 of the sliding model with a vanishing
// friction coefficient, which still carries the springs.
TEST(FrictionlessProbe, SlidingAtZeroFrictionSkipsTangentialState) {
  const Scene prepared = prepared_dense();
  History h;
  Progress pr(false);
  Config q;
  q.probe.sliding = true;
  q.material.friction = 0.0;
  Scene skip = prepared;
  const ProbeResult a = triaxial_probe(skip, q, h, pr);
  EXPECT_EQ(skip.model, ContactModel::Frictionless);
  EXPECT_FALSE(skip.rotation);
  EXPECT_TRUE(skip.state.sx.empty());

  q.material.friction = 1e-300;  // the sliding model, springs carried and capped at ~0
  Scene full = prepared;
  const ProbeResult b = triaxial_probe(full, q, h, pr);
  EXPECT_EQ(full.model, ContactModel::MindlinSliding);
  EXPECT_FALSE(full.state.sx.empty());
  EXPECT_EQ(a.timing.steps, b.timing.steps);
  EXPECT_NEAR(a.G0 / b.G0, 1.0, 1e-9);
  EXPECT_NEAR(a.G0_contact / b.G0_contact, 1.0, 1e-9);
}
