#include "runtime/stages/probe.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "runtime/io/checkpoint.hpp"
#include "runtime/measure/reductions.hpp"
#include "runtime/scene/inertia.hpp"

namespace tamp {

ProbeResult triaxial_probe(Scene& s, const Config& c, History& h, Progress& pr) {
  ProbeStage stage(c);
  run_stage(stage, s, h, pr);
  ProbeResult r = stage.result();
  r.timing = stage.timing;  // with the wall time up to the stage's very end
  return r;
}

void report_probe(const ProbeResult& pr, nlohmann::json& j) {
  j["G0"] = pr.G0;
  j["G0_contact"] = pr.G0_contact;
  j["gamma"] = pr.gamma;
  j["d_sigma1"] = pr.d_sigma1;
  j["d_eps1"] = pr.d_eps1;
  j["d_eps2"] = pr.d_eps2;
  j["d_eps3"] = pr.d_eps3;
  j["probe_strain_rate"] = pr.strain_rate;
  j["probe_max_kinetic_ratio"] = pr.max_kinetic_ratio;
  j["probe_max_unbalanced_ratio"] = pr.max_unbalanced_ratio;
  j["probe_transit_times"] = pr.transit_times;
  j["probe_quasi_static"] = pr.quasi_static;
}

void ProbeStage::report(nlohmann::json& summary) const { report_probe(res_, summary); }

ProbeStage::ProbeStage(const Config& c)
    : Stage(StageKind::Probe, "probe"),
      p_(c.probe),
      prepare_(c.prepare),
      friction_(c.material.friction) {
  servo_.active = {true, true, true, true, false, false};
  cell_servo_.active = {true, true, false};
  servo_.target = cell_servo_.target = prepare_.confining_stress;
  servo_.gain = cell_servo_.gain = prepare_.servo_gain;
}

void ProbeStage::begin(Scene& s) {
  s.material.friction = friction_;
  // Sliding at zero friction caps every tangential spring at zero: without a tangential dashpot
  // that is the frictionless model, which needs no springs, torques or rotations.
  const bool frictionless =
      p_.sliding && friction_ == 0.0 && s.material.tangential_damping == 0.0;
  s.set_model(frictionless ? ContactModel::Frictionless
              : p_.sliding ? ContactModel::MindlinSliding
                           : ContactModel::MindlinNoSlip);
  s.local_damping = prepare_.local_damping;
  s.compute_forces();
  const bool cell = s.periodic_cell();
  L0_ = s.box_lengths();
  const auto sig0 = wall_stresses(s);
  lw0_zz_ = love_weber_stress(s, true)[2][2];
  s1_0_ = cell ? lw0_zz_ : 0.5 * (sig0[4] + sig0[5]);
  // Automatic rate: the probe lasts kProbeTransitTimes elastic-wave transits of the sample,
  // with the wave speed from a Voigt estimate C11 = (1/V) sum kn l^2 / 5.
  double rate = std::copysign(p_.strain_rate, p_.shear_strain);  // negative: extension
  {
    double sum = 0.0, solid = 0.0;
    const MinImage box(s.domain);
    for (std::int64_t q = 0; q < s.list.size(); ++q) {
      if (s.state.fn[q] <= 0.0) continue;
      const std::int32_t i = s.list.pair_i[q], j = s.list.pair_j[q];
      const auto [dx, dy, dz] = pair_branch(s, box, q);
      const double d = std::sqrt(dx * dx + dy * dy + dz * dz);
      const double ov = s.ps.radius[i] + s.ps.radius[j] - d;
      sum += hertz_normal_stiffness(s.material, effective_radius(s.ps.radius[i], s.ps.radius[j]), ov) * d * d;
    }
    // pow(r, 3), not sphere_volume's r r r: a different rounding, and this sum sets the rate.
    for (std::int64_t i = 0; i < s.ps.n; ++i) solid += 4.0 / 3.0 * M_PI * std::pow(s.ps.radius[i], 3);
    const double V = s.volume();
    const double c11 = sum / V / 5.0, rho_bulk = s.density * solid / V;
    const double c = std::sqrt(std::max(c11, 1.0) / rho_bulk);
    const double lmax = std::max({L0_[0], L0_[1], L0_[2]});
    if (p_.strain_rate <= 0.0) rate = p_.shear_strain / (kProbeTransitTimes * lmax / c);
    res_.transit_times = std::fabs(p_.shear_strain / rate) / (lmax / c);
  }
  res_.strain_rate = rate;
  v_axial_ = 0.5 * rate * L0_[2];
  servo_.v_max = 10.0 * std::fabs(v_axial_) + 1e-12;
  cell_servo_.rate_max = 10.0 * std::fabs(rate);
  if (cell) {
    s.domain.rate[2] = -rate;  // compression shortens Lz
  } else {
    s.walls.velocity[4] = v_axial_;
    s.walls.velocity[5] = -v_axial_;
  }
  e_el0_ = elastic_energy(s);
}

bool ProbeStage::step(Scene& s, History& h, Progress& pr) {
  const long k = timing.steps;
  if (s.periodic_cell()) cell_servo_.apply(s);
  else servo_.apply(s);
  s.step();
  ++timing.steps;
  const auto L = s.box_lengths();
  const double e1 = -(L[2] - L0_[2]) / L0_[2];
  const double e2 = -(L[0] - L0_[0]) / L0_[0];
  const double e3 = -(L[1] - L0_[1]) / L0_[1];
  res_.gamma = e1 - 0.5 * (e2 + e3);
  res_.d_eps1 = e1, res_.d_eps2 = e2, res_.d_eps3 = e3;
  const bool finished =
      p_.shear_strain > 0 ? res_.gamma >= p_.shear_strain : res_.gamma <= p_.shear_strain;
  if ((k + 1) % 50 == 0 || finished) {
    const double ke = kinetic_energy(s), ub = unbalanced_ratio(s);
    res_.max_kinetic_ratio = std::max(res_.max_kinetic_ratio, ke / std::max(e_el0_, 1e-300));
    res_.max_unbalanced_ratio = std::max(res_.max_unbalanced_ratio, ub);
    pr.update("probe", s.step_count, ub, res_.gamma, res_.gamma / p_.shear_strain);
  }
  if ((k + 1) % 500 == 0) stability_guard(s);
  if (h.due(k + 1) || finished) h.record(s, StageKind::Probe, res_.gamma);
  if (finished) {
    finish(s);
    return true;
  }
  if (timing.steps < p_.max_steps) return false;
  for (int w = 0; w < 6; ++w) s.walls.velocity[w] = 0.0;
  s.domain.rate = {};
  throw std::runtime_error("probe did not reach probe.shear_strain within probe.max_steps = " +
                           std::to_string(p_.max_steps) + " steps");
}

void ProbeStage::finish(Scene& s) {
  for (int w = 0; w < 6; ++w) s.walls.velocity[w] = 0.0;
  s.domain.rate = {};
  const bool cell = s.periodic_cell();
  const auto sig1 = wall_stresses(s);
  const double lw_zz = love_weber_stress(s, true)[2][2];
  res_.d_sigma1 = (cell ? lw_zz : 0.5 * (sig1[4] + sig1[5])) - s1_0_;
  res_.G0 = res_.d_sigma1 / (2.0 * res_.gamma);
  res_.G0_contact = (lw_zz - lw0_zz_) / (2.0 * res_.gamma);
  // Quasi-static: the probe lasts kMinTransits elastic-wave transits or more (the kinetic
  // energy stays ~1e-6 of the elastic one up to 30 x the automatic rate, while G0 is already
  // 5 % high at 12 transits and 18 % at 3: docs/methods.md, "Where methods fail"), kinetic
  // energy a negligible
  // share of the stored elastic energy, and the two independent stress measures agree (a
  // periodic cell has only the contact stress).
  constexpr double kMinTransits = 20.0;
  res_.quasi_static = res_.transit_times >= kMinTransits && res_.max_kinetic_ratio < 1e-4 &&
                      (cell || std::fabs(res_.G0 - res_.G0_contact) < 0.05 * std::fabs(res_.G0));
  res_.timing = timing;
}

void ProbeStage::io(StateIO& a) {
  a("probe.L0", L0_);
  a("probe.s1_0", s1_0_);
  a("probe.lw0_zz", lw0_zz_);
  a("probe.v_axial", v_axial_);
  a("probe.v_max", servo_.v_max);
  if (a.saving() || a.has("probe.rate_max")) a("probe.rate_max", cell_servo_.rate_max);
  a("probe.e_el0", e_el0_);
  a("probe.strain_rate", res_.strain_rate);
  a("probe.transit_times", res_.transit_times);
  a("probe.gamma", res_.gamma);
  a("probe.d_eps1", res_.d_eps1);
  a("probe.d_eps2", res_.d_eps2);
  a("probe.d_eps3", res_.d_eps3);
  a("probe.max_kinetic_ratio", res_.max_kinetic_ratio);
  a("probe.max_unbalanced_ratio", res_.max_unbalanced_ratio);
}

}  // namespace tamp
