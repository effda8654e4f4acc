// Where methods fail (docs/methods.md, "Where methods fail"): each failure mode provoked on
// purpose, and asserted to be detected and reported (an error or a flag in the result), never
// a plausible wrong number: a time step above critical, a servo gain too high, FIRE started
// with too large a step, a probe driven too fast, a probe flagged for its kinetic energy or for
// its two stress measures apart, floating clusters, rattlers and collective instabilities in the
// linear probe, and float positions at the probe's strain (quantified).
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "cli_util.hpp"
#include "runtime/io/config.hpp"
#include "runtime/measure/reductions.hpp"
#include "runtime/run/run.hpp"
#include "runtime/stages/fire.hpp"
#include "runtime/stages/linear_probe/linear_probe.hpp"
#include "runtime/stages/probe.hpp"
#include "runtime/stages/relax.hpp"
#include "runtime/stages/servo.hpp"
#include "runtime/stages/time_step.hpp"
#include "test_util.hpp"

namespace fs = std::filesystem;
using namespace tamp;
using test::run_tamp;
using test::scratch;
using test::write_scratch;

namespace {

// 100 spheres from a dense cloud with loose criteria (the scene of tests/test_checkpoint.cpp):
// dynamic preparation in about 1 s, so a test can afford a whole `tamp run`.
std::string dense_toml(const std::string& method) {
  return "[sample]\nfines_content = 0.30\npsr = 2.0\nparticles = 100\nseed = 3\n"
         "initial_solid_fraction = 0.55\n"
         "[prepare]\nrelax_steps = 400\nunbalanced_ratio = 1.0e-3\nstress_tolerance = 1.0e-2\n"
         "method = \"" + method + "\"\n"
         "[output]\nprogress = false\n";
}

// `tamp run` refused: non-zero exit, one line, no result file.
void expect_stopped(const test::CliResult& r, const fs::path& out,
                    const std::vector<std::string>& fragments) {
  EXPECT_NE(r.status, 0);
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  for (const std::string& f : fragments)
    EXPECT_NE(r.err.find(f), std::string::npos) << "'" << f << "' not in: " << r.err;
  EXPECT_FALSE(fs::exists(out));
}

// A copy of s (walls, skin, material) with spheres (x, y, z, r) added or only some kept.
Scene copy_with(const Scene& s, const std::vector<std::int64_t>& keep,
                const std::vector<std::array<double, 4>>& extra) {
  const auto n = static_cast<std::int64_t>(keep.size() + extra.size());
  Scene t = test::empty_scene(n, false, 1.0);
  t.material = s.material;
  for (std::int64_t k = 0; k < n; ++k) {
    const bool old = k < static_cast<std::int64_t>(keep.size());
    const std::int64_t i = old ? keep[k] : -1;
    const auto& e = old ? std::array<double, 4>{} : extra[k - keep.size()];
    t.ps.x[k] = old ? s.ps.x[i] : e[0];
    t.ps.y[k] = old ? s.ps.y[i] : e[1];
    t.ps.z[k] = old ? s.ps.z[i] : e[2];
    t.ps.set_sphere(k, old ? s.ps.radius[i] : e[3], t.density);
  }
  t.has_walls = true;
  t.walls = s.walls;
  t.skin = s.skin;
  return t;
}

std::vector<std::int64_t> all_of(const Scene& s) {
  std::vector<std::int64_t> v(static_cast<std::size_t>(s.ps.n));
  for (std::int64_t i = 0; i < s.ps.n; ++i) v[i] = i;
  return v;
}

// The point of a 24^3 grid inside the walls farthest from every sphere surface and wall, and
// that distance.
std::array<double, 4> largest_void(const Scene& s) {
  std::array<double, 4> best{0, 0, 0, -1};
  const int g = 24;
  for (int a = 0; a < g; ++a)
    for (int b = 0; b < g; ++b)
      for (int c = 0; c < g; ++c) {
        const double p[3] = {s.walls.position[0] + (a + 0.5) / g * s.walls.length(0),
                             s.walls.position[2] + (b + 0.5) / g * s.walls.length(1),
                             s.walls.position[4] + (c + 0.5) / g * s.walls.length(2)};
        double clear = 1e300;
        for (int w = 0; w < 6; ++w)
          clear = std::min(clear, std::fabs(p[w / 2] - s.walls.position[w]));
        for (std::int64_t i = 0; i < s.ps.n; ++i)
          clear = std::min(clear, std::hypot(p[0] - s.ps.x[i], p[1] - s.ps.y[i],
                                             p[2] - s.ps.z[i]) - s.ps.radius[i]);
        if (clear > best[3]) best = {p[0], p[1], p[2], clear};
      }
  return best;
}

}  // namespace

// prepare.time_step_safety = 2 runs the servo compression at twice the critical-step estimate:
// the integration diverges and the stability guard stops the run, naming the time step.
TEST(FailureModes, TimeStepAboveCriticalStopsTheRun) {
  const fs::path cfg = write_scratch("dt.toml", dense_toml("dynamic")), out = scratch() / "dt.h5";
  const auto r = run_tamp("run " + cfg.string() + " --threads 1 --set prepare.time_step_safety=2 -o " +
                          out.string());
  expect_stopped(r, out, {"time step", "critical", "prepare.time_step_safety"});
}

// A servo gain that overcorrects makes the walls chatter between their speed caps: detected
// within two 500-step windows and reported naming prepare.servo_gain, for gains from the
// measured onset (1) up; the default gain on the same sample raises no alarm.
TEST(FailureModes, ServoGainTooHighIsDetected) {
  const fs::path cfg = write_scratch("gain.toml", dense_toml("dynamic"));
  const fs::path out = scratch() / "gain.h5";
  for (const std::string gain : {"1", "5", "50"}) {
    SCOPED_TRACE(gain);
    const auto r = run_tamp("run " + cfg.string() + " --threads 1 --set prepare.servo_gain=" +
                            gain + " -o " + out.string());
    expect_stopped(r, out, {"servo oscillation", "prepare.servo_gain = " + gain + " is too high",
                            "lower prepare.servo_gain"});
  }
  const auto ok = run_tamp("run " + cfg.string() + " --threads 1 -o " + out.string());
  ASSERT_EQ(ok.status, 0) << ok.err;
  EXPECT_TRUE(fs::exists(out));
}

// FIRE started at twice the critical step (the largest prepare.time_step_safety) never takes
// one above the critical step: its step is capped before the first move and only grows up to
// the cap, and it still reaches both equilibrium criteria.
TEST(FailureModes, FireTooLargeStepIsCappedAtTheCriticalStep) {
  Scene s = test::walled_mixture(test::tiny_mixture());
  History h;
  Progress pr(false);
  PrepareConfig p;
  p.relax_steps = 1000;
  p.unbalanced_ratio = 1e-4;
  relax_overlaps(s, p, h, pr);
  p.time_step_safety = 2.0;
  h.interval = 1;  // every step's dt
  const std::size_t first = h.columns[0].size();
  compress_fire(s, p, h, pr);
  // FIRE's cap is min(critical, reference step), so never above the reference step.
  const double cap = reference_time_step(s, p.confining_stress);
  const auto& dt = h.columns[3];
  ASSERT_GT(dt.size(), first + 100);
  const double largest = *std::max_element(dt.begin() + first, dt.end());
  EXPECT_LE(largest, cap * (1 + 1e-12)) << "FIRE stepped at " << largest / cap << " x the cap";
  EXPECT_GT(largest, 0.5 * cap);  // the cap is reached: FIRE is not merely slow
  EXPECT_LT(unbalanced_ratio(s), p.unbalanced_ratio);
  for (double w : wall_stresses(s)) EXPECT_NEAR(w / p.confining_stress, 1.0, p.stress_tolerance);
}

// FIRE's velocity mixing hands each sphere a share of the whole sample's speed, so in a large
// sample a light fine in free flight can cross a tenth of the smallest radius in one step: the
// paper's PSR 7.5 FC 10 % mixture at 16 000 spheres was stopped as a "velocity blow-up" at step
// 21 700, 1 700 steps into FIRE, though FIRE's step stays below the critical one and, run on,
// the sample meets the paper's criteria (G0 163 MPa). FIRE's stability check looks for a
// non-finite state only, and 3 300 FIRE steps past that point the run stops only for the test's
// own step limit.
TEST(FailureModes, FireToleratesFastSpheresInFreeFlight) {
  const fs::path out = scratch() / "free_flight.h5";
  const auto r = run_tamp("run " + std::string(TAMP_SOURCE_DIR) + "/configs/paper/base.toml" +
                          " --threads 1 -o " + out.string() +
                          " --set sample.particles=16000 --set sample.psr=7.5"
                          " --set sample.fines_content=0.1 --set prepare.max_steps=5000");
  expect_stopped(r, out, {"did not reach equilibrium within prepare.max_steps = 5000"});
  EXPECT_EQ(r.err.find("blow-up"), std::string::npos) << r.err;
}

// A probe too fast for quasi-static is flagged, in the JSON and the HDF5 result. At 4 x and
// 17 x the automatic rate (12 and 3 elastic-wave transits instead of 50) this sample's G0 comes
// out 5 % and 18 % high while the kinetic energy stays ~1e-6 of the elastic one and the wall
// and contact stresses agree within 5 %: the flag rests on the probe's duration in transits
// (at least 20) as well.
TEST(FailureModes, ProbeTooFastIsFlagged) {
  const fs::path cfg = write_scratch("fast.toml", dense_toml("fire")), out = scratch() / "fast.h5";
  auto probe = [&](const std::string& rate) {
    const auto r = run_tamp("run " + cfg.string() + " --threads 1 --set probe.strain_rate=" +
                            rate + " -o " + out.string());
    EXPECT_EQ(r.status, 0) << r.err;
    return nlohmann::json::parse(r.out.substr(r.out.rfind('{')));
  };
  const auto slow = probe("0");  // automatic
  EXPECT_TRUE(slow["probe_quasi_static"].get<bool>());
  EXPECT_NEAR(slow["probe_transit_times"].get<double>(), 50.0, 1e-9);
  for (const std::string rate : {"0.0066", "0.026", "5.0"}) {
    SCOPED_TRACE(rate);
    const auto fast = probe(rate);
    EXPECT_FALSE(fast["probe_quasi_static"].get<bool>());
    EXPECT_LT(fast["probe_transit_times"].get<double>(), 20.0);
    std::printf("  strain rate %s 1/s: %.2g transits, G0 %+.1f %% against the automatic rate, "
                "kinetic / elastic energy %.1e, G0_contact / G0 - 1 = %+.1f %%\n",
                rate.c_str(), fast["probe_transit_times"].get<double>(),
                100.0 * (fast["G0"].get<double>() / slow["G0"].get<double>() - 1.0),
                fast["probe_max_kinetic_ratio"].get<double>(),
                100.0 * (fast["G0_contact"].get<double>() / fast["G0"].get<double>() - 1.0));
    const auto info = run_tamp("info --json " + out.string());
    ASSERT_EQ(info.status, 0) << info.err;
    EXPECT_EQ(nlohmann::json::parse(info.out)["probe_quasi_static"].get<double>(), 0.0);
  }
}

// The flag's other two criteria, each provoked alone on configs/ci/tiny.toml's sample at the
// automatic rate (50 transits, so the duration criterion passes).
// Kinetic energy: a periodic cell (no wall G0 to compare) prepared only to an unbalanced ratio
// and stress error of 0.1 and probed without local damping; its out-of-balance forces set the
// spheres moving (measured: kinetic / elastic energy 3e-3, G0 403 MPa against 286 MPa for the
// sample prepared to tiny.toml's criteria).
// Wall against contact G0: the walls' sample at a shear strain of 1e-7, where the prepared
// state's residual imbalance (unbalanced ratio 9e-5) moves the stresses as much as the strain
// does (measured: G0_contact 16 % above G0, kinetic / elastic energy 4e-9).
TEST(FailureModes, ProbeQuasiStaticFlagsKineticEnergyAndStressMeasuresApart) {
  const std::string tiny = std::string(TAMP_SOURCE_DIR) + "/configs/ci/tiny.toml";
  const nlohmann::json moving = run_protocol(
      load_config(tiny, {"sample.boundary=\"periodic\"", "prepare.unbalanced_ratio=0.1",
                         "prepare.stress_tolerance=0.1", "prepare.local_damping=0"}),
      "", 1);
  EXPECT_GE(moving["probe_transit_times"].get<double>(), 20.0);
  EXPECT_EQ(moving["G0"], moving["G0_contact"]);  // the cell's one stress measure
  EXPECT_GT(moving["probe_max_kinetic_ratio"].get<double>(), 1e-4);
  EXPECT_FALSE(moving["probe_quasi_static"].get<bool>());

  const nlohmann::json small = run_protocol(load_config(tiny, {"probe.shear_strain=1e-7"}), "", 1);
  EXPECT_GE(small["probe_transit_times"].get<double>(), 20.0);
  EXPECT_LT(small["probe_max_kinetic_ratio"].get<double>(), 1e-4);
  EXPECT_GT(std::fabs(small["G0_contact"].get<double>() / small["G0"].get<double>() - 1.0), 0.05);
  EXPECT_FALSE(small["probe_quasi_static"].get<bool>());
  std::printf("  kinetic / elastic energy %.1e (periodic, loose preparation, undamped probe); "
              "G0_contact / G0 - 1 = %+.1f %% at strain 1e-7\n",
              moving["probe_max_kinetic_ratio"].get<double>(),
              100.0 * (small["G0_contact"].get<double>() / small["G0"].get<double>() - 1.0));
}

// A collective instability the linear probe refuses (docs/methods.md, "Linear-response G0",
// step 5): tiny.toml's mixture at PSR 3 with 300 spheres, seed 11, prepared to an unbalanced
// ratio of 1e-5 (found by trying seeds 1-20), has negative pivots of the stiffness matrix at
// particles that hold under 1 % of the mean contact force, and removing them moves G0 by
// 2.8e-3, above the limit 1e-3: one line, exit 1, no result.
TEST(FailureModes, LinearProbeRefusesNegativePivotsThatMoveG0) {
  const fs::path out = scratch() / "pivots.h5";
  const auto r = run_tamp("run " + std::string(TAMP_SOURCE_DIR) + "/configs/ci/tiny.toml" +
                          " --threads 1 -o " + out.string() +
                          " --set probe.method=\\\"linear\\\" --set sample.psr=3.0"
                          " --set sample.particles=300 --set sample.seed=11"
                          " --set prepare.unbalanced_ratio=1e-5");
  expect_stopped(r, out, {"not a stable equilibrium", "negative pivots",
                          "changes G0 by ", "(limit 0.001)"});
  const std::size_t at = r.err.find("changes G0 by ");
  ASSERT_NE(at, std::string::npos);
  EXPECT_GT(std::stod(r.err.substr(at + 14)), 1e-3) << r.err;
}

// A rattler-dominated mixture with a floating, overlapping triangle added in its largest void:
// the linear probe's system is singular on the floaters and rattlers; it removes them, and G0 is
// finite and that of the same sample without the triangle, and that of the sample reduced to
// the particles it kept.
TEST(FailureModes, LinearProbeRemovesFloatersAndRattlers) {
  const Scene s = test::prepared_tiny();
  const auto v = largest_void(s);
  ASSERT_GT(v[3], 0.0);
  // Three spheres of radius rho, centres 1.8 rho apart (pairwise overlap 0.2 rho), within the
  // void's clearance: circumradius 1.8 / sqrt(3) rho, so they reach 2.04 rho from its centre.
  const double rho = v[3] / 2.2, c = 1.8 * rho / std::sqrt(3.0);
  std::vector<std::array<double, 4>> triangle;
  for (int k = 0; k < 3; ++k)
    triangle.push_back({v[0] + c * std::cos(2 * M_PI * k / 3), v[1] + c * std::sin(2 * M_PI * k / 3),
                        v[2], rho});
  Config q;
  q.probe.shear_strain = 1e-6;
  Scene plain = copy_with(s, all_of(s), {}), floating = copy_with(s, all_of(s), triangle);
  const LinearProbeResult a = linear_probe(plain, q), b = linear_probe(floating, q);
  ASSERT_TRUE(std::isfinite(b.probe.G0));
  EXPECT_GT(b.probe.G0, 0.0);
  EXPECT_EQ(b.network.clusters_removed, a.network.clusters_removed + 1);
  EXPECT_EQ(b.network.removed_in_clusters, a.network.removed_in_clusters + 3);
  EXPECT_EQ(b.network.kept, a.network.kept);
  EXPECT_NEAR(b.probe.G0 / a.probe.G0, 1.0, 1e-9);
  // Rattler-dominated: a fifth of the spheres or more carry no load.
  const std::int64_t removed = s.ps.n - a.network.kept;
  EXPECT_GT(removed, s.ps.n / 5);
  std::printf("  %lld of %lld spheres removed (%lld with few contacts, %lld unstable), "
              "G0 = %.6g Pa\n", static_cast<long long>(removed), static_cast<long long>(s.ps.n),
              static_cast<long long>(a.network.removed_few_contacts),
              static_cast<long long>(a.network.removed_unstable), a.probe.G0);
  // The sample reduced to what carried load: nothing more to remove, the same G0 up to the
  // removed spheres' share of the wall forces in the area term (d(F/A) = dF/A - F dA/A^2).
  std::vector<std::int64_t> kept;
  for (std::int64_t i = 0; i < s.ps.n; ++i)
    if (a.network.index[i] >= 0) kept.push_back(i);
  Scene bare = copy_with(s, kept, {});
  const LinearProbeResult c0 = linear_probe(bare, q);
  EXPECT_EQ(c0.network.kept, bare.ps.n);
  EXPECT_NEAR(c0.probe.G0 / a.probe.G0, 1.0, 1e-6);
}

// Float (32-bit) positions at the probe's strain: the overlap of each contact of the prepared
// sample before and after the probe's strain of 1e-5 (affine), from
// positions rounded to float against the double ones. A float stores a coordinate to a
// relative 2^-24 (6e-8 of up to the box edge, ~5e-9 m here), which is small against the
// overlaps (1e-6 m) but not against their increments (strain x branch, ~1e-7 m). The numbers
// are in docs/methods.md; the test holds them to that reading.
TEST(FailureModes, FloatPositionsAtTheProbeStrainQuantified) {
  const Scene s = test::prepared_tiny();
  const double gamma = 1e-5;
  // The probe's deformation, affine: axial strain 2/3 gamma, lateral -1/3 gamma each (so
  // e1 - (e2 + e3) / 2 = gamma), about the box centre.
  std::array<double, 3> centre{}, strain_of{-1.0 / 3.0, -1.0 / 3.0, 2.0 / 3.0};
  for (int a = 0; a < 3; ++a)
    centre[a] = 0.5 * (s.walls.position[2 * a] + s.walls.position[2 * a + 1]);
  auto overlap = [&](std::int32_t i, std::int32_t j, bool single, double strain) {
    const double* pos[3] = {s.ps.x.data(), s.ps.y.data(), s.ps.z.data()};
    double d2 = 0.0;
    for (int a = 0; a < 3; ++a) {
      auto moved = [&](std::int32_t k) {
        const double v = centre[a] + (pos[a][k] - centre[a]) * (1.0 - strain_of[a] * strain);
        return single ? static_cast<double>(static_cast<float>(v)) : v;
      };
      d2 += (moved(j) - moved(i)) * (moved(j) - moved(i));
    }
    return s.ps.radius[i] + s.ps.radius[j] - std::sqrt(d2);
  };
  std::vector<double> e_overlap, e_increment;
  for (std::int64_t p = 0; p < s.list.size(); ++p) {
    const std::int32_t i = s.list.pair_i[p], j = s.list.pair_j[p];
    const double d0 = overlap(i, j, false, 0.0), d1 = overlap(i, j, false, gamma);
    if (d0 <= 0.0 || std::fabs(d1 - d0) < 1e-3 * gamma * (s.ps.radius[i] + s.ps.radius[j]))
      continue;  // no contact, or one nearly normal to z that the strain hardly loads
    const double f0 = overlap(i, j, true, 0.0), f1 = overlap(i, j, true, gamma);
    e_overlap.push_back(std::fabs(f0 - d0) / d0);
    e_increment.push_back(std::fabs((f1 - f0) - (d1 - d0)) / std::fabs(d1 - d0));
  }
  ASSERT_GT(e_increment.size(), 100u);
  auto quantile = [](std::vector<double> v, double q) {
    std::sort(v.begin(), v.end());
    return v[static_cast<std::size_t>(q * static_cast<double>(v.size() - 1))];
  };
  const double ov50 = quantile(e_overlap, 0.5), ov90 = quantile(e_overlap, 0.9);
  const double in50 = quantile(e_increment, 0.5), in90 = quantile(e_increment, 0.9);
  std::printf("  %zu contacts; float positions: overlap error median %.2g, 90 %% %.2g; "
              "increment at strain %.0e: median %.2g, 90 %% %.2g\n",
              e_increment.size(), ov50, ov90, gamma, in50, in90);
  // Overlaps survive (below 1 %), their increments at the probe's strain do not (above 1 % at
  // the median): G0 needs double positions, or positions relative to a nearby origin.
  EXPECT_LT(ov90, 1e-2);
  EXPECT_GT(in50, 1e-2);
  EXPECT_LT(in50, 1.0);
  // Worse in a time loop: the axial wall's move per step at the automatic probe rate is below
  // the spacing of floats at its position, so a float position update would round it away.
  Scene t = s;
  Config q;
  q.probe.shear_strain = gamma;
  ProbeStage probe(q);
  probe.begin(t);
  const double per_step = std::fabs(t.walls.velocity[5]) * t.dt;
  const auto zhi = static_cast<float>(t.walls.position[5]);
  const double spacing = std::nextafter(zhi, 2.0f * zhi) - zhi;
  std::printf("  probe: the axial wall moves %.2g m per step; floats at z = %.3g m are %.2g m "
              "apart\n", per_step, t.walls.position[5], spacing);
  EXPECT_LT(per_step, 0.5 * spacing);
}
