// Physics that a prepared sample must obey whatever tamp computed before: checks of the result
// file's prepared state against mechanics alone (docs/methods.md, "Physics checks"). Each
// mixture is prepared once per test and every check runs on it; contacts, forces and
// stiffnesses are recomputed here from positions, radii, the box and the material (Hertz,
// Mindlin), not read from tamp's measurements.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <ostream>
#include <string>
#include <vector>

#include "scratch_dir.hpp"
#include "runtime/io/config.hpp"
#include "runtime/io/packing.hpp"
#include "runtime/io/result_io.hpp"
#include "runtime/run/run.hpp"

using namespace tamp;

namespace {

double scalar(const ResultData& r, const std::string& name) {
  for (const auto& [k, v] : r.scalars)
    if (k == name) return v;
  ADD_FAILURE() << "no /results attribute " << name;
  return std::nan("");
}

struct PairContact {
  int i, j;
  std::array<double, 3> l;  // branch x_j - x_i (nearest image), m
  double d, fn, kn, kt;     // centre distance (m), normal force (N), stiffnesses (N/m)
};
struct WallContact {
  int i, axis, side;  // side 0: lower wall, 1: upper
  double gap, fn, kn;  // centre-to-wall distance (m), force (N), stiffness (N/m)
};

// The prepared state of a result file with its contacts and forces, from the file alone:
// Fn = (4/3) E* sqrt(R*) delta^1.5, kn = 2 E* sqrt(R* delta), E* = G / (1 - nu) (Johnson 1985,
// Eq. 4.22); Mindlin's kt = 4 G sqrt(R* delta) / (2 - nu) for two spheres of one material
// (Johnson 1985, Eq. 7.30); R* = r against a wall.
struct State {
  bool periodic = false;
  std::vector<std::array<double, 3>> x;
  std::vector<double> r;
  StateBox box;
  double volume = 0.0, sigma0 = 0.0;
  std::vector<PairContact> pairs;
  std::vector<WallContact> walls;
  std::vector<std::array<double, 3>> net;  // net contact force on each particle, N
  double mean_force = 0.0;                 // over pair and wall contacts, N
};

State contact_state(std::vector<std::array<double, 3>> x, std::vector<double> r,
                    const StateBox& box, bool periodic, const MaterialConfig& mat, double sigma0) {
  State s;
  s.periodic = periodic;
  s.box = box;
  s.sigma0 = sigma0;
  const std::size_t n = r.size();
  s.r = std::move(r);
  s.x = std::move(x);
  s.volume = s.box.length[0] * s.box.length[1] * s.box.length[2];
  const double g = mat.shear_modulus, nu = mat.poisson_ratio;
  const double estar = g / (1.0 - nu);
  s.net.assign(n, {0.0, 0.0, 0.0});
  double force_sum = 0.0;
  for (std::size_t i = 0; i < n; ++i)
    for (std::size_t j = i + 1; j < n; ++j) {
      PairContact c{static_cast<int>(i), static_cast<int>(j), {}, 0.0, 0.0, 0.0, 0.0};
      double d2 = 0.0;
      for (int a = 0; a < 3; ++a) {
        c.l[a] = s.x[j][a] - s.x[i][a];
        if (s.periodic) c.l[a] -= s.box.length[a] * std::round(c.l[a] / s.box.length[a]);
        d2 += c.l[a] * c.l[a];
      }
      c.d = std::sqrt(d2);
      const double ov = s.r[i] + s.r[j] - c.d;
      if (ov <= 0.0) continue;
      const double rs = s.r[i] * s.r[j] / (s.r[i] + s.r[j]);
      c.fn = 4.0 / 3.0 * estar * std::sqrt(rs) * std::pow(ov, 1.5);
      c.kn = 2.0 * estar * std::sqrt(rs * ov);
      c.kt = 4.0 * g * std::sqrt(rs * ov) / (2.0 - nu);
      for (int a = 0; a < 3; ++a) {
        s.net[i][a] -= c.fn * c.l[a] / c.d;
        s.net[j][a] += c.fn * c.l[a] / c.d;
      }
      force_sum += c.fn;
      s.pairs.push_back(c);
    }
  if (!s.periodic)
    for (std::size_t i = 0; i < n; ++i)
      for (int a = 0; a < 3; ++a)
        for (int side = 0; side < 2; ++side) {
          const double gap = side == 0 ? s.x[i][a] - s.box.lo[a]
                                       : s.box.lo[a] + s.box.length[a] - s.x[i][a];
          const double ov = s.r[i] - gap;
          if (ov <= 0.0) continue;
          WallContact w{static_cast<int>(i), a, side, gap,
                        4.0 / 3.0 * estar * std::sqrt(s.r[i]) * std::pow(ov, 1.5),
                        2.0 * estar * std::sqrt(s.r[i] * ov)};
          s.net[i][a] += side == 0 ? w.fn : -w.fn;
          force_sum += w.fn;
          s.walls.push_back(w);
        }
  s.mean_force = force_sum / static_cast<double>(s.pairs.size() + s.walls.size());
  return s;
}

State prepared_state(const ResultData& res, const Config& cfg) {
  std::vector<std::array<double, 3>> x;
  for (std::size_t i = 0; i < res.radius.size(); ++i)
    x.push_back({res.prepared_x[i], res.prepared_y[i], res.prepared_z[i]});
  return contact_state(std::move(x), res.radius, res.prepared_box,
                       cfg.sample.boundary == "periodic", cfg.material,
                       cfg.prepare.confining_stress);
}

// Rattlers: recursively, particles with fewer than 4 contacts (walls counted), the d + 1 a
// frictionless sphere needs to be held in 3D; the rest is the load-bearing skeleton.
std::vector<char> skeleton(const State& s) {
  const std::size_t n = s.r.size();
  std::vector<int> count(n, 0);
  for (const auto& c : s.pairs) ++count[c.i], ++count[c.j];
  for (const auto& w : s.walls) ++count[w.i];
  std::vector<char> kept(n, 1);
  for (bool changed = true; changed;) {
    changed = false;
    for (std::size_t i = 0; i < n; ++i)
      if (kept[i] && count[i] < 4) {
        kept[i] = 0, changed = true;
        for (const auto& c : s.pairs)
          if (static_cast<std::size_t>(c.i) == i || static_cast<std::size_t>(c.j) == i)
            --count[c.i == static_cast<int>(i) ? c.j : c.i];
      }
  }
  return kept;
}

// The Hessian of the enthalpy U + sigma0 V that the frictionless preparation minimises, over
// the skeleton's translations and the boundary: per contact kn n n^T - (fn / d)(I - n n^T) on
// the relative displacement (the second term: the normal force turning with the branch);
// walls: kn on (x_a - w) per wall contact and the six wall positions; periodic cell: the three
// edge strains e_a, which add diag(l) e to every branch. sigma0 V: d2V/dw_a dw_b = s_a s_b L_c
// (walls of different axes), d2V/de_a de_b = V (a != b). Rattlers and their contacts are left
// out (they carry no load of the skeleton). Returned Jacobi-scaled, D^-1/2 H D^-1/2 (the
// dofs have different units).
Eigen::MatrixXd enthalpy_hessian(const State& s, const std::vector<char>& kept) {
  std::vector<int> index(s.r.size(), -1);
  int m = 0;
  for (std::size_t i = 0; i < s.r.size(); ++i)
    if (kept[i]) index[i] = m++;
  const int boundary = s.periodic ? 3 : 6, nd = 3 * m + boundary, b0 = 3 * m;
  Eigen::MatrixXd h = Eigen::MatrixXd::Zero(nd, nd);
  for (const auto& c : s.pairs) {
    if (!kept[c.i] || !kept[c.j]) continue;
    Eigen::Vector3d n(c.l[0] / c.d, c.l[1] / c.d, c.l[2] / c.d);
    const Eigen::Matrix3d p = Eigen::Matrix3d::Identity() - n * n.transpose();
    const Eigen::Matrix3d k = c.kn * n * n.transpose() - c.fn / c.d * p;
    // Relative displacement u_j - u_i (+ diag(l) e in the cell): blocks B_x at dof offsets.
    std::array<int, 3> at{3 * index[c.i], 3 * index[c.j], b0};
    std::array<Eigen::Matrix3d, 3> b{-Eigen::Matrix3d::Identity(), Eigen::Matrix3d::Identity(),
                                     Eigen::Vector3d(c.l[0], c.l[1], c.l[2]).asDiagonal()};
    const int blocks = s.periodic ? 3 : 2;
    for (int x = 0; x < blocks; ++x)
      for (int y = 0; y < blocks; ++y)
        h.block<3, 3>(at[x], at[y]) += b[x].transpose() * k * b[y];
  }
  for (const auto& w : s.walls) {
    if (!kept[w.i]) continue;
    const int p = 3 * index[w.i] + w.axis, q = b0 + 2 * w.axis + w.side;
    h(p, p) += w.kn, h(q, q) += w.kn, h(p, q) -= w.kn, h(q, p) -= w.kn;
  }
  for (int a = 0; a < 3; ++a)
    for (int b = 0; b < 3; ++b) {
      if (a == b) continue;
      const int c = 3 - a - b;
      if (s.periodic) {
        h(b0 + a, b0 + b) += s.sigma0 * s.volume;
      } else {
        for (int sa = 0; sa < 2; ++sa)
          for (int sb = 0; sb < 2; ++sb)
            h(b0 + 2 * a + sa, b0 + 2 * b + sb) +=
                s.sigma0 * (sa == sb ? 1.0 : -1.0) * s.box.length[c];
      }
    }
  Eigen::VectorXd scale(nd);
  for (int k = 0; k < nd; ++k) scale[k] = h(k, k) > 0.0 ? 1.0 / std::sqrt(h(k, k)) : 1.0;
  return scale.asDiagonal() * h * scale.asDiagonal();
}

// Eigenvalues of the scaled Hessian below `zero` in magnitude are zero modes; below -zero,
// instabilities. zero: 1e-9, between roundoff (the lowest eigenvalue, a zero mode, is -4e-15
// or above on the prepared samples below, entries of order 1) and the smallest positive
// eigenvalue there (2.2e-5 or above); a state short of equilibrium goes to -1e-3.
struct Spectrum {
  int negative = 0, zero = 0;
  double lowest = 0.0, lowest_positive = 0.0;
};
Spectrum spectrum(const Eigen::MatrixXd& h, double zero = 1e-9) {
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(h, Eigen::EigenvaluesOnly);
  const Eigen::VectorXd& ev = es.eigenvalues();
  Spectrum sp;
  sp.lowest = ev[0];
  sp.lowest_positive = ev[ev.size() - 1];
  for (int k = 0; k < ev.size(); ++k) {
    if (ev[k] < -zero) ++sp.negative;
    else if (ev[k] < zero) ++sp.zero;
    else sp.lowest_positive = std::min(sp.lowest_positive, ev[k]);
  }
  return sp;
}

// The affine (Voigt) energy of a homogeneous strain e (extension positive, per axis) with
// the probe's contact law (Hertz kn, Mindlin kt with sliding forbidden, the geometric term),
// the wall contacts and sigma0 V: e^T K_ee e, the Hessian of U + sigma0 V restricted to affine
// motions (particles and walls follow the strain, no rotation). Every contact counts: kt > fn/d
// makes each one's share positive, so a contact the probe leaves out only raises it.
Eigen::Matrix3d affine_stiffness(const State& s) {
  Eigen::Matrix3d k = Eigen::Matrix3d::Zero();
  for (const auto& c : s.pairs) {
    Eigen::Vector3d n(c.l[0] / c.d, c.l[1] / c.d, c.l[2] / c.d);
    const Eigen::Matrix3d p = Eigen::Matrix3d::Identity() - n * n.transpose();
    const Eigen::Matrix3d kc = c.kn * n * n.transpose() + (c.kt - c.fn / c.d) * p;
    const Eigen::Matrix3d dl = Eigen::Vector3d(c.l[0], c.l[1], c.l[2]).asDiagonal();
    k += dl * kc * dl;
  }
  for (const auto& w : s.walls) k(w.axis, w.axis) += w.kn * w.gap * w.gap;
  for (int a = 0; a < 3; ++a)
    for (int b = 0; b < 3; ++b)
      if (a != b) k(a, b) += s.sigma0 * s.volume;
  return k;
}

struct Mixture {
  const char* name;
  double psr, fc;
  int particles;  // PSR 3, FC 50 %: 300 spheres' cell would shrink below the pair list's limit
  const char* boundary;
};
void PrintTo(const Mixture& m, std::ostream* os) { *os << m.name << ", " << m.boundary; }

// A run of configs/ci/tiny.toml's protocol (FIRE, the paper's criteria) with the linear probe.
ResultData prepare(const std::string& out, const std::vector<std::string>& overrides) {
  std::vector<std::string> all = {"prepare.unbalanced_ratio=1e-5", "probe.method=\"linear\""};
  all.insert(all.end(), overrides.begin(), overrides.end());
  run_protocol(load_config(std::string(TAMP_SOURCE_DIR) + "/configs/ci/tiny.toml", all), out, 1);
  return read_result(out);
}

class PhysicsChecks : public ::testing::TestWithParam<Mixture> {};

TEST_P(PhysicsChecks, PreparedStateObeysMechanics) {
  const Mixture mix = GetParam();
  const std::string dir = test::unique_temp_dir("tamp_physics").string();
  const ResultData res = prepare(dir + "/run.h5",
                                 {"sample.particles=" + std::to_string(mix.particles),
                                  "sample.psr=" + std::to_string(mix.psr),
                                  "sample.fines_content=" + std::to_string(mix.fc),
                                  std::string("sample.boundary=\"") + mix.boundary + "\""});
  const Config cfg = parse_config(res.config_text, dir + " (config)");
  ASSERT_TRUE(res.prepared_box.stored);
  const State s = prepared_state(res, cfg);
  const std::vector<char> kept = skeleton(s);
  const int n_kept = static_cast<int>(std::count(kept.begin(), kept.end(), 1));

  // 1. Isostaticity. Check 3 finds the Hessian H positive definite off the 3 rigid
  // translations, on D = 3 n_kept dimensions in the cell (3 n_kept translations - 3 + 3 edge
  // strains) and D = 3 n_kept + 3 between walls (+ 6 walls - 3). Its geometric term is
  // negative semi-definite, so H <= sum_c kn b_c b_c^T + sigma0 H_V, of rank at most the
  // number of contacts (one b_c each, wall contacts N_w included) + 1 (H_V has one positive
  // eigenvalue: in the edges' coordinates its diagonal is zero, its off-diagonal positive).
  // Cell: N_c >= 3 n_kept - 1 (Z >= 6 - 2 / n_kept); walls: N_c + N_w >= 3 n_kept + 2.
  long nc = 0, nw = 0;
  for (const auto& c : s.pairs) nc += kept[c.i] && kept[c.j];
  for (const auto& w : s.walls) nw += kept[w.i];
  if (s.periodic) EXPECT_GE(nc, 3L * n_kept - 1);
  else EXPECT_GE(nc + nw, 3L * n_kept + 2);
  const double z = (2.0 * nc + nw) / n_kept;
  EXPECT_NEAR(z, scalar(res, "CN_rattler_free"), 1e-12);
  EXPECT_EQ(static_cast<double>(s.r.size() - n_kept), scalar(res, "n_rattlers"));

  // 2. Contact stress against the boundary. Walls: for each axis V (sigma_LW - sigma_wall)
  // = sum_i (x_i - c) F_i (virial; c the box centre, F_i the net force), so an equilibrium
  // within the preparation's unbalanced ratio (mean |F_i| <= ratio x mean contact force)
  // bounds the difference by L_a / 2 n ratio mean_force / V. Cell: the servo's target within
  // the stress tolerance.
  Eigen::Matrix3d lw = Eigen::Matrix3d::Zero();
  for (const auto& c : s.pairs)
    for (int a = 0; a < 3; ++a)
      for (int b = 0; b < 3; ++b) lw(a, b) += c.fn * c.l[a] / c.d * c.l[b] / s.volume;
  for (const auto& w : s.walls) lw(w.axis, w.axis) += w.fn * w.gap / s.volume;
  std::array<double, 3> boundary{};
  for (int a = 0; a < 3; ++a) {
    if (s.periodic) {
      EXPECT_LT(std::fabs(lw(a, a) / s.sigma0 - 1.0), cfg.prepare.stress_tolerance) << "axis " << a;
      continue;
    }
    const double area = s.volume / s.box.length[a];
    for (const auto& w : s.walls)
      if (w.axis == a) boundary[a] += 0.5 * w.fn / area;
    const double bound = 0.5 * s.box.length[a] * static_cast<double>(s.r.size()) *
                         cfg.prepare.unbalanced_ratio * s.mean_force / s.volume;
    EXPECT_LT(std::fabs(lw(a, a) - boundary[a]), bound) << "axis " << a;
    std::printf("[physics] axis %d: contact %.6g Pa, walls %.6g Pa, bound %.3g Pa\n", a,
                lw(a, a), boundary[a], bound);
  }

  // 3. A local minimum of U + sigma0 V: no negative eigenvalue on the skeleton, and exactly
  // the 3 zero modes of the rigid translations.
  const Spectrum sp = spectrum(enthalpy_hessian(s, kept));
  EXPECT_EQ(sp.negative, 0) << "lowest eigenvalue " << sp.lowest;
  EXPECT_EQ(sp.zero, 3);

  // 4. G0 between bounds. The probe's solution q minimises q^T K q / 2 over its free dofs at
  // the prescribed axial strain, and q^T K q = V d_sigma1 d_eps1 = 2 V G0 gamma d_eps1 (up to
  // terms in sigma_zz - sigma0, within the stress tolerance: at most tolerance x sigma0 / G0 of
  // it, 1e-6), so any affine trial with the same d_eps1 bounds it: G0 <= min over (e_x, e_y) of
  // e^T K_ee e / (2 V gamma d_eps1). The lower bound is G0 > 0 only (a stable skeleton): no
  // statically admissible force field is built here, and the geometric term makes the
  // contacts' stiffness indefinite, so a series-spring (Reuss) sum is no bound.
  const Eigen::Matrix3d kee = affine_stiffness(s);
  for (const auto& c : s.pairs) EXPECT_GT(c.kt, c.fn / c.d);
  const double g0 = scalar(res, "G0"), gamma = scalar(res, "gamma");
  const double e1 = scalar(res, "d_eps1");
  const Eigen::Vector2d lat = -kee.block<2, 2>(0, 0).ldlt().solve(kee.block<2, 1>(0, 2) * e1);
  const Eigen::Vector3d e(lat[0], lat[1], e1);
  const double g_voigt = e.dot(kee * e) / (2.0 * s.volume * gamma * e1);
  EXPECT_GT(g0, 0.0);
  EXPECT_LE(g0, g_voigt);
  std::printf("[physics] %s %s: n_kept %d of %zu, Z %.4f (count %ld >= %ld), "
              "lowest eigenvalue %.3g, lowest positive %.3g, zero modes %d, "
              "G0 %.4g MPa, Voigt %.4g MPa (%.3f)\n",
              mix.name, mix.boundary, n_kept, s.r.size(), z, s.periodic ? nc : nc + nw,
              s.periodic ? 3L * n_kept - 1 : 3L * n_kept + 2, sp.lowest, sp.lowest_positive,
              sp.zero, g0 / 1e6, g_voigt / 1e6, g0 / g_voigt);
}

INSTANTIATE_TEST_SUITE_P(
    Mixtures, PhysicsChecks,
    ::testing::Values(Mixture{"psr2_fc30", 2.0, 0.3, 300, "walls"},
                      Mixture{"psr2_fc30", 2.0, 0.3, 300, "periodic"},
                      Mixture{"psr3_fc50", 3.0, 0.5, 500, "walls"},
                      Mixture{"psr3_fc50", 3.0, 0.5, 500, "periodic"},
                      Mixture{"fc0", 2.0, 0.0, 300, "walls"},
                      Mixture{"fc0", 2.0, 0.0, 300, "periodic"}),
    [](const auto& info) { return std::string(info.param.name) + "_" + info.param.boundary; });

// FC 0 and FC 100 % of one PSR are one mixture at two scales: every sphere of FC 100 % is a
// fine, diameters uniform in [2/3, 4/3] x Dc / PSR, those of FC 0 the same x Dc. Hertz forces
// scale as L^2, masses as L^3, the time step as L and stresses not at all, so the protocol is
// scale-free and G0 depends on the packing's shape only. Exactly: FC 0's prepared packing and
// the same packing scaled by 1 / PSR, each run again from the file, give the same G0, void
// ratio and step count, up to the rounding of the scaled coordinates (1e-16 relative, grown
// by the steps the preparation takes again; tolerance below).
TEST(FcZeroAndFcHundred, OnePackingAtTwoScalesGivesOneG0) {
  const double psr = 3.0;
  const std::string dir = test::unique_temp_dir("tamp_physics_scale").string();
  const ResultData res = prepare(dir + "/fc0.h5", {"sample.particles=300", "sample.psr=3.0",
                                       "sample.fines_content=0.0", "sample.boundary=\"periodic\""});
  std::array<double, 3> g0{}, e{}, steps{};
  for (int k = 0; k < 2; ++k) {
    const double f = k == 0 ? 1.0 : 1.0 / psr;
    Packing p;
    const std::array<const std::vector<double>*, 3> pos{&res.prepared_x, &res.prepared_y,
                                                        &res.prepared_z};
    std::array<std::vector<double>*, 3> out{&p.x, &p.y, &p.z};
    for (int a = 0; a < 3; ++a) {
      const double l = res.prepared_box.length[a];
      p.box[a] = f * l;
      for (double v : *pos[a]) {
        const double u = v - res.prepared_box.lo[a];
        out[a]->push_back(f * (u - l * std::floor(u / l)));
      }
    }
    for (double r : res.radius) p.r.push_back(f * r);
    const std::string packing = dir + "/scaled" + std::to_string(k) + ".txt";
    write_packing(packing, p);
    const ResultData run = prepare(dir + "/scaled" + std::to_string(k) + ".h5",
                                   {"sample.packing=\"" + packing + "\"",
                                    "sample.boundary=\"periodic\""});
    g0[k] = scalar(run, "G0"), e[k] = scalar(run, "void_ratio"), steps[k] = scalar(run, "steps");
  }
  std::printf("[physics] G0 %.15g / %.15g Pa (%.3g), e %.15g / %.15g, steps %g / %g\n", g0[0],
              g0[1], g0[1] / g0[0] - 1.0, e[0], e[1], steps[0], steps[1]);
  EXPECT_EQ(steps[0], steps[1]);
  // Measured 1.3e-13 on G0 and 2e-15 on e (100 steps); 1e-11 leaves room for another ISA's
  // kernel, still far below any physical effect of scale.
  EXPECT_NEAR(g0[1] / g0[0], 1.0, 1e-11);
  EXPECT_NEAR(e[1] / e[0], 1.0, 1e-11);
}

// The stability check on two crystals in equilibrium at sigma0 in a periodic cell, nearest
// neighbours in contact: the simple cubic one is a saddle (a plane of frictionless spheres
// slides over the next, only the geometric term -fn/d resisting: negative), the FCC one a
// minimum with the 3 translations as its only zero modes.
TEST(StabilityCheck, SimpleCubicIsUnstableFccIsStable) {
  const MaterialConfig mat;
  const double radius = 1e-3, sigma0 = 200e3, estar = mat.shear_modulus / (1.0 - mat.poisson_ratio);
  for (const bool fcc : {false, true}) {
    // Spacing d of touching neighbours at sigma0: sigma0 = fn / d^2 (SC), 4 sqrt(2) fn / c^2
    // with the cube edge c = sqrt(2) d (FCC); fixed point of d = 2 R - delta(fn(d)).
    const int cells = 4;
    double d = 2.0 * radius;
    for (int it = 0; it < 100; ++it) {
      const double fn = fcc ? sigma0 * 2.0 * d * d / (4.0 * std::sqrt(2.0)) : sigma0 * d * d;
      d = 2.0 * radius - std::pow(fn / (4.0 / 3.0 * estar * std::sqrt(radius / 2.0)), 2.0 / 3.0);
    }
    const double c = fcc ? std::sqrt(2.0) * d : d;
    std::vector<std::array<double, 3>> x;
    using Sites = std::vector<std::array<double, 3>>;
    const Sites basis = fcc ? Sites{{0, 0, 0}, {0.5, 0.5, 0}, {0.5, 0, 0.5}, {0, 0.5, 0.5}}
                            : Sites{{0, 0, 0}};
    for (int i = 0; i < cells; ++i)
      for (int j = 0; j < cells; ++j)
        for (int k = 0; k < cells; ++k)
          for (const auto& b : basis) x.push_back({(i + b[0]) * c, (j + b[1]) * c, (k + b[2]) * c});
    StateBox box;
    box.length = {cells * c, cells * c, cells * c};
    const std::size_t n = x.size();
    const State s =
        contact_state(std::move(x), std::vector<double>(n, radius), box, true, mat, sigma0);
    ASSERT_EQ(s.pairs.size(), n * (fcc ? 6 : 3));
    const Spectrum sp = spectrum(enthalpy_hessian(s, skeleton(s)));
    std::printf("[physics] %s: lowest eigenvalue %.3g, negative %d, zero %d\n", fcc ? "FCC" : "SC",
                sp.lowest, sp.negative, sp.zero);
    if (fcc) {
      EXPECT_EQ(sp.negative, 0);
      EXPECT_EQ(sp.zero, 3);
    } else {
      EXPECT_GT(sp.negative, 0);
    }
  }
}

// The generator's FC 0 and FC 100 % samples of one PSR draw different random numbers (coarse
// candidates first, then fines: runtime/scene/mixture.hpp), so they are the same mixture in
// distribution only: their G0 over seeds must agree within the seed scatter. Two-sample t
// test, pooled variance, n seeds each: |t| below the two-sided 0.1 % point of Student's t with
// 2 n - 2 = 6 degrees of freedom, 5.959.
TEST(FcZeroAndFcHundred, GeneratedSamplesAgreeWithinSeedScatter) {
  const int seeds = 4;
  const std::string dir = test::unique_temp_dir("tamp_physics_fc").string();
  std::array<std::vector<double>, 2> g0;
  for (int k = 0; k < 2; ++k)
    for (int seed = 1; seed <= seeds; ++seed) {
      const ResultData run =
          prepare(dir + "/fc" + std::to_string(k) + "_" + std::to_string(seed) + ".h5",
                  {"sample.particles=300", "sample.psr=3.0",
                   std::string("sample.fines_content=") + (k == 0 ? "0.0" : "1.0"),
                   "sample.seed=" + std::to_string(seed), "sample.boundary=\"periodic\""});
      EXPECT_EQ(scalar(run, k == 0 ? "n_coarse" : "n_fines"), 300.0);
      g0[k].push_back(scalar(run, "G0"));
    }
  std::array<double, 2> mean{}, var{};
  for (int k = 0; k < 2; ++k) {
    for (double g : g0[k]) mean[k] += g / seeds;
    for (double g : g0[k]) var[k] += (g - mean[k]) * (g - mean[k]) / (seeds - 1);
  }
  const double pooled = std::sqrt(0.5 * (var[0] + var[1]) * 2.0 / seeds);
  const double t = (mean[1] - mean[0]) / pooled;
  std::printf("[physics] FC 0: G0 %.5g +- %.3g MPa, FC 100: %.5g +- %.3g MPa (seeds 1-%d), "
              "t %.3f\n",
              mean[0] / 1e6, std::sqrt(var[0]) / 1e6, mean[1] / 1e6, std::sqrt(var[1]) / 1e6,
              seeds, t);
  EXPECT_LT(std::fabs(t), 5.959);
}

}  // namespace
