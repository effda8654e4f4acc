// A result file holds the prepared state with the box it belongs to (docs/manual.md, "HDF5
// layout"): the unbalanced ratio, the contact stress and the contact count recomputed from the
// file alone (positions, radii, the stored box, the material of the root attribute `config`,
// the Hertz law) reproduce the summary's, for a periodic cell and for walls, with either probe;
// for the dynamic probe the end state's box and /contacts give back its gamma and its G0.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <ostream>
#include <string>
#include <vector>

#include "scratch_dir.hpp"
#include "runtime/io/config.hpp"
#include "runtime/io/result_io.hpp"
#include "runtime/measure/reductions.hpp"
#include "runtime/run/run.hpp"
#include "runtime/scene/scene.hpp"

using namespace tamp;

namespace {

struct Recomputed {
  double unbalanced = 0.0;
  Mat3 contact_stress{};                 // Pa, Love-Weber over pairs and wall contacts
  std::array<double, 3> wall_stress{};   // Pa, mean of each pair of opposite walls
  std::array<double, 3> wall_terms{};    // Pa, the wall contacts' share of contact_stress[a][a]
  long nc = 0;                           // sphere-sphere contacts
};

// Everything from the arguments: Fn = (4/3) E* sqrt(R*) delta^1.5, E* = G / (1 - nu), R* = R
// against a wall; periodic: minimum image with the box's edges; else six walls at the box's
// faces.
Recomputed recompute(const std::vector<double>& x, const std::vector<double>& y,
                     const std::vector<double>& z, const std::vector<double>& r,
                     const StateBox& box, bool periodic, const MaterialConfig& m) {
  const double estar = m.shear_modulus / (1.0 - m.poisson_ratio);
  const auto hertz = [&](double rs, double d) { return 4.0 / 3.0 * estar * std::sqrt(rs) * std::pow(d, 1.5); };
  const std::size_t n = x.size();
  const std::array<const std::vector<double>*, 3> pos{&x, &y, &z};
  std::vector<std::array<double, 3>> net(n, {0.0, 0.0, 0.0});
  Recomputed out;
  double force_sum = 0.0;
  long contacts = 0;
  for (std::size_t i = 0; i < n; ++i)
    for (std::size_t j = i + 1; j < n; ++j) {
      double l[3], d2 = 0.0;
      for (int a = 0; a < 3; ++a) {
        l[a] = (*pos[a])[j] - (*pos[a])[i];
        if (periodic) l[a] -= box.length[a] * std::round(l[a] / box.length[a]);
        d2 += l[a] * l[a];
      }
      const double d = std::sqrt(d2), ov = r[i] + r[j] - d;
      if (ov <= 0.0) continue;
      const double fn = hertz(r[i] * r[j] / (r[i] + r[j]), ov);
      for (int a = 0; a < 3; ++a) {
        net[i][a] -= fn * l[a] / d;
        net[j][a] += fn * l[a] / d;
        for (int b = 0; b < 3; ++b) out.contact_stress[a][b] += fn * l[a] / d * l[b];
      }
      force_sum += fn, ++contacts, ++out.nc;
    }
  const double volume = box.length[0] * box.length[1] * box.length[2];
  if (!periodic)
    for (int a = 0; a < 3; ++a) {
      const double area = box.length[(a + 1) % 3] * box.length[(a + 2) % 3];
      for (std::size_t i = 0; i < n; ++i)
        for (int side = 0; side < 2; ++side) {
          const double gap = side == 0 ? (*pos[a])[i] - box.lo[a]
                                       : box.lo[a] + box.length[a] - (*pos[a])[i];
          if (r[i] - gap <= 0.0) continue;
          const double fw = hertz(r[i], r[i] - gap);
          net[i][a] += side == 0 ? fw : -fw;
          out.contact_stress[a][a] += fw * gap;
          out.wall_terms[a] += fw * gap / volume;
          out.wall_stress[a] += 0.5 * fw / area;
          force_sum += fw, ++contacts;
        }
    }
  for (auto& row : out.contact_stress)
    for (double& v : row) v /= volume;
  double net_sum = 0.0;
  for (const auto& f : net) net_sum += std::sqrt(f[0] * f[0] + f[1] * f[1] + f[2] * f[2]);
  out.unbalanced = (net_sum / n) / (force_sum / contacts);
  return out;
}

double scalar(const ResultData& r, const std::string& name) {
  for (const auto& [k, v] : r.scalars)
    if (k == name) return v;
  ADD_FAILURE() << "no /results attribute " << name;
  return std::nan("");
}

// The box of the history's last row (its wall columns: a cell's lo and lo + length).
StateBox last_history_box(const ResultData& r) {
  StateBox b;
  const char* lo[3] = {"wall_xlo", "wall_ylo", "wall_zlo"};
  const char* hi[3] = {"wall_xhi", "wall_yhi", "wall_zhi"};
  for (const auto& [name, col] : r.history)
    for (int a = 0; a < 3; ++a) {
      if (name == lo[a]) b.lo[a] = col.back();
      if (name == hi[a]) b.length[a] = col.back();
    }
  for (int a = 0; a < 3; ++a) b.length[a] -= b.lo[a];
  return b;
}

void expect_rel(double got, double want, double tol, const std::string& what) {
  EXPECT_NEAR(got / want, 1.0, tol) << what << ": recomputed " << got << ", summary " << want;
}

// A dynamic probe's strain and G0 from the file's two states: gamma from the boxes of
// /prepared and /particles (eps_a = -dL_a / L_a); the axial contact stress at the end from
// /contacts (the force on j: fn n - s) with /particles' branch vectors, plus the walls' Hertz
// terms at /particles; and the walls' own stress. /contacts is the probe's last force
// evaluation, as the summary's end stress is; the walls' forces here are one step later, which
// moves their share of the increment by about 1 / steps_probe (measured on tiny.toml: 8.6e-5 of
// G0, 1.6e-5 of G0_contact; 1.5e-8 in the periodic cell, which has no walls).
void expect_probe_from_states(const ResultData& r, const Recomputed& prepared, bool periodic,
                              const Config& cfg) {
  double gamma = 0.0;
  for (int a = 0; a < 3; ++a)
    gamma += (a == 2 ? -1.0 : 0.5) * (r.box.length[a] - r.prepared_box.length[a]) /
             r.prepared_box.length[a];
  expect_rel(gamma, scalar(r, "gamma"), 1e-12, "gamma from the boxes");
  // The probe stops at its first step past the target: less than two mean steps beyond it.
  const double steps = scalar(r, "steps_probe");
  EXPECT_GE(gamma, cfg.probe.shear_strain);
  EXPECT_LT(gamma - cfg.probe.shear_strain, 2.0 * cfg.probe.shear_strain / steps);

  const Recomputed end = recompute(r.x, r.y, r.z, r.radius, r.box, periodic, cfg.material);
  const std::array<const std::vector<double>*, 3> pos{&r.x, &r.y, &r.z};
  double pairs_zz = 0.0;
  for (std::size_t k = 0; k < r.ci.size(); ++k) {
    double l[3], d2 = 0.0;
    for (int a = 0; a < 3; ++a) {
      l[a] = (*pos[a])[r.cj[k]] - (*pos[a])[r.ci[k]];
      if (periodic) l[a] -= r.box.length[a] * std::round(l[a] / r.box.length[a]);
      d2 += l[a] * l[a];
    }
    pairs_zz += (r.normal_force[k] * l[2] / std::sqrt(d2) - r.tangential_force[3 * k + 2]) * l[2];
  }
  const double volume = r.box.length[0] * r.box.length[1] * r.box.length[2];
  const double contact_zz = pairs_zz / volume + end.wall_terms[2];
  const double g0_contact = (contact_zz - prepared.contact_stress[2][2]) / (2.0 * gamma);
  if (periodic) {
    expect_rel(g0_contact, scalar(r, "G0"), 1e-6, "G0 of the cell's contact stress");
  } else {
    expect_rel(g0_contact, scalar(r, "G0_contact"), 3.0 / steps, "G0_contact");
    expect_rel((end.wall_stress[2] - prepared.wall_stress[2]) / (2.0 * gamma), scalar(r, "G0"),
               3.0 / steps, "G0 of the axial walls");
  }
}

struct Case {
  const char* boundary;
  const char* probe;
};
void PrintTo(const Case& c, std::ostream* os) { *os << c.boundary << ", " << c.probe; }

class ResultState : public ::testing::TestWithParam<Case> {};

// The summary's prepared-state fields from the file's prepared state: exactly what was measured
// (relative 1e-6 on the unbalanced ratio, a ratio of sums of about 1e3 terms each computed here
// in another order and formula; 1e-9 on the stresses; the contact count exactly).
TEST_P(ResultState, FileReproducesTheSummary) {
  const Case c = GetParam();
  const std::string out =
      (test::unique_temp_dir("tamp_result_state") / "run.h5").string();
  const Config cfg = load_config(std::string(TAMP_SOURCE_DIR) + "/configs/ci/tiny.toml",
                                 {std::string("sample.boundary=\"") + c.boundary + "\"",
                                  std::string("probe.method=\"") + c.probe + "\""});
  run_protocol(cfg, out, 1);
  const ResultData r = read_result(out);
  const Config run_cfg = parse_config(r.config_text, out + " (config)");
  const bool periodic = std::string(c.boundary) == "periodic";
  const bool linear = std::string(c.probe) == "linear";

  EXPECT_FALSE(r.prepared_x.empty()) << "no /prepared";
  EXPECT_TRUE(r.prepared_box.stored) << "no box of /prepared";
  EXPECT_TRUE(r.box.stored) << "no box of /particles";
  EXPECT_EQ(r.state, linear ? "prepared" : "probe_end");
  // Where the file lacks them, what the manual offered before: /particles and the history.
  const bool have = !r.prepared_x.empty() && r.prepared_box.stored;
  const StateBox box = have ? r.prepared_box : last_history_box(r);
  const Recomputed p = recompute(have ? r.prepared_x : r.x, have ? r.prepared_y : r.y,
                                 have ? r.prepared_z : r.z, r.radius, box, periodic,
                                 run_cfg.material);

  expect_rel(p.unbalanced, scalar(r, "unbalanced_ratio"), 1e-6, "unbalanced_ratio");
  const char* names[3] = {"stress_xx", "stress_yy", "stress_zz"};
  for (int a = 0; a < 3; ++a)
    expect_rel(periodic ? p.contact_stress[a][a] : p.wall_stress[a], scalar(r, names[a]), 1e-9,
               names[a]);
  expect_rel((p.contact_stress[0][0] + p.contact_stress[1][1] + p.contact_stress[2][2]) / 3.0,
             scalar(r, "contact_mean_stress"), 1e-9, "contact_mean_stress");
  EXPECT_EQ(p.nc, static_cast<long>(scalar(r, "Nc")));
  // The state the file holds meets the criteria the preparation reported, recomputed here.
  EXPECT_LT(p.unbalanced, run_cfg.prepare.unbalanced_ratio);
  for (int a = 0; a < 3; ++a) {
    const double sigma = periodic ? p.contact_stress[a][a] : p.wall_stress[a];
    EXPECT_LT(std::fabs(sigma / run_cfg.prepare.confining_stress - 1.0),
              run_cfg.prepare.stress_tolerance) << names[a];
  }
  const char* edges[3] = {"box_lx", "box_ly", "box_lz"};
  for (int a = 0; a < 3; ++a) EXPECT_EQ(box.length[a], scalar(r, edges[a])) << edges[a];

  // The sample-size fields from the prepared box and the radii: the shortest edge over the
  // largest diameter, and over d50 (linear in the inclusive mass-passing curve), one warning per
  // criterion missed (tiny.toml's 400 spheres miss at least the d50 one).
  std::vector<double> d;
  for (double rad : r.radius) d.push_back(2.0 * rad);
  std::sort(d.begin(), d.end());
  std::vector<double> passing;
  double mass = 0.0, total = 0.0;
  for (double di : d) total += di * di * di;
  for (double di : d) passing.push_back((mass += di * di * di) / total);
  const std::size_t k = std::lower_bound(passing.begin(), passing.end(), 0.5) - passing.begin();
  const double d50 = k == 0 ? d[0]
                            : d[k - 1] + (0.5 - passing[k - 1]) / (passing[k] - passing[k - 1]) *
                                             (d[k] - d[k - 1]);
  const double edge = std::min({box.length[0], box.length[1], box.length[2]});
  expect_rel(edge / d.back(), scalar(r, "box_over_dmax"), 1e-12, "box_over_dmax");
  expect_rel(edge / d50, scalar(r, "box_over_d50"), 1e-12, "box_over_d50");
  std::string warnings;
  for (const auto& [key, text] : r.strings)
    if (key == "warnings") warnings = text;
  std::size_t count = 0;
  for (auto at = warnings.find("G0 may depend on the sample size"); at != std::string::npos;
       at = warnings.find("G0 may depend on the sample size", at + 1))
    ++count;
  EXPECT_EQ(count, static_cast<std::size_t>(edge < run_cfg.sample.rev_box_dmax * d.back()) +
                       static_cast<std::size_t>(edge < run_cfg.sample.rev_box_d50 * d50))
      << warnings;
  EXPECT_GE(count, 1u) << warnings;

  // The void ratio of the prepared box and the radii, and the shear-wave velocity from it, the
  // summary's G0 and the config's density.
  double solids = 0.0;
  for (double rad : r.radius) solids += 4.0 / 3.0 * M_PI * rad * rad * rad;
  const double e = box.length[0] * box.length[1] * box.length[2] / solids - 1.0;
  expect_rel(e, scalar(r, "void_ratio"), 1e-12, "void_ratio");
  expect_rel(std::sqrt(scalar(r, "G0") * (1.0 + e) / run_cfg.material.density), scalar(r, "Vs"),
             1e-12, "Vs");

  if (linear) {
    // /particles is the prepared state itself, and /contacts its contacts.
    EXPECT_TRUE(r.x == r.prepared_x && r.y == r.prepared_y && r.z == r.prepared_z)
        << "/particles differs from /prepared";
    EXPECT_EQ(static_cast<long>(r.ci.size()), p.nc);
  } else if (r.box.stored && r.prepared_box.stored) {
    // The probe shortened the sample along z: /particles has the box of its own state.
    EXPECT_LT(r.box.length[2], r.prepared_box.length[2]);
    expect_probe_from_states(r, p, periodic, run_cfg);
  }
}

INSTANTIATE_TEST_SUITE_P(BoundariesAndProbes, ResultState,
                         ::testing::Values(Case{"periodic", "linear"}, Case{"periodic", "dynamic"},
                                           Case{"walls", "linear"}, Case{"walls", "dynamic"}),
                         [](const auto& info) {
                           return std::string(info.param.boundary) + "_" + info.param.probe;
                         });

}  // namespace
