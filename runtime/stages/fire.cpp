#include "runtime/stages/fire.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

#include "kernels/integrate.hpp"
#include "kernels/parallel.hpp"
#include "runtime/io/checkpoint.hpp"
#include "runtime/measure/reductions.hpp"
#include "runtime/scene/inertia.hpp"
#include "runtime/stages/equilibrium.hpp"
#include "runtime/stages/time_step.hpp"

namespace tamp {

StageTiming compress_fire(Scene& s, const PrepareConfig& p, History& h, Progress& pr) {
  return run_alone(FireStage(p), s, h, pr);
}

namespace {
// FIRE parameters (Bitzek et al. 2006, Table 1).
constexpr long kFireNMin = 5;
constexpr double kFireInc = 1.1, kFireDec = 0.5, kFireAlpha0 = 0.1, kFireAlphaDec = 0.99;
}  // namespace

void FireStage::begin(Scene& s) {
  s.set_model(ContactModel::Frictionless);
  s.rotation = false;
  if (s.list.n_particles != s.ps.n) s.rebuild();
  s.compute_forces();
  alpha_ = kFireAlpha0;
  n_pos_ = 0;
  update_time_step(s, 1.0, p_.confining_stress);
  dt_max_ = s.dt;  // one critical step: semi-implicit Euler is stable below 2/omega
  dt_ = p_.time_step_safety * dt_max_;
  wv_ = {};
  // Summed once, in the store order of the stage's start: a resumed run loads it.
  double total_mass = 0.0;
  for (std::int64_t i = 0; i < s.ps.n; ++i) total_mass += 1.0 / s.ps.inv_mass[i];
  wall_mass_ = total_mass / (s.periodic_cell() ? 12.0 : 6.0);
}

namespace {
// The power F . v and the squared norms |v|^2 and |F / m|^2 summed over the degrees of freedom.
struct Power {
  double p = 0, v2 = 0, a2 = 0;
  Power& operator+=(const Power& o) { p += o.p, v2 += o.v2, a2 += o.a2; return *this; }
};

// Moves the boundary outward by h[k] (walls: positions; cell: edge lengths, affinely).
void move_boundary(Scene& s, const std::array<double, 6>& h) {
  if (s.periodic_cell()) {
    std::array<double, 3> f{};
    for (int a = 0; a < 3; ++a) f[a] = 1.0 + h[a] / s.domain.length[a];
    s.deform_cell(f);
  } else {
    for (int w = 0; w < 6; ++w) s.walls.position[w] += (w % 2 == 0 ? -1.0 : 1.0) * h[w];
  }
}

// The boundary's generalised forces gw (outward; six walls, or a periodic cell's three edges)
// and the power sums of the particles and the boundary (speeds wv, mass wall_mass).
Power fire_power(const Scene& s, double sigma0, const std::array<double, 6>& wv,
                 double wall_mass, std::array<double, 6>& gw) {
  const ParticleStore& q = s.ps;
  const std::int64_t n = q.n;
  const bool cell = s.periodic_cell();
  const auto acc_terms = [&](std::int64_t i) {
    const double im = q.inv_mass[i];
    return Power{q.fx[i] * q.vx[i] + q.fy[i] * q.vy[i] + q.fz[i] * q.vz[i],
                 q.vx[i] * q.vx[i] + q.vy[i] * q.vy[i] + q.vz[i] * q.vz[i],
                 im * im * (q.fx[i] * q.fx[i] + q.fy[i] * q.fy[i] + q.fz[i] * q.fz[i])};
  };
  Power acc;
  if (cell) {
    const std::array<double, 3> lw = love_weber_normal_stresses(s);
    const double V = s.volume();
    for (int a = 0; a < 3; ++a) gw[a] = V / s.domain.length[a] * (lw[a] - sigma0);
    acc = block_sum<Power>(n, acc_terms);
  } else {
    // The walls' forces and the particles' power in one region (each sum to the bit).
    const auto [fw, a] = block_sums<WallSum6, Power>(
        static_cast<std::int64_t>(s.wall_cand.size()), wall_force_terms(s), n, acc_terms);
    for (int w = 0; w < 6; ++w) gw[w] = fw.w[w] - sigma0 * s.walls.area(w);
    acc = a;
  }
  for (int w = 0; w < (cell ? 3 : 6); ++w) {
    acc.p += gw[w] * wv[w];
    acc.v2 += wv[w] * wv[w];
    acc.a2 += gw[w] * gw[w] / (wall_mass * wall_mass);
  }
  return acc;
}
}  // namespace

bool FireStage::step(Scene& s, History& h, Progress& pr) {
  const long k = timing.steps;
  if (k > 0) {
    const bool known = near_step_ == s.step_count && near_gen_ == s.list_generation();
    s.update_lists(known ? near_d2_ : -1.0);
    s.compute_forces();
  }
  if (k % p_.check_interval == 0) {
    update_time_step(s, 1.0, p_.confining_stress);
    dt_max_ = s.dt;
    dt_ = std::min(dt_, dt_max_);
  }
  const bool cell = s.periodic_cell();
  const int nb = cell ? 3 : 6;
  std::array<double, 6> gw{};
  const Power acc = fire_power(s, p_.confining_stress, wv_, wall_mass_, gw);
  // The FIRE update, then the semi-implicit Euler step fused with it in one pass over the
  // particles: power positive, mix the velocities towards the forces; negative, step back half
  // a step and stop (FIRE 2.0). Either way the time step and mixing change before the step.
  const bool mixing = acc.p > 0.0;
  const double keep = 1 - alpha_;
  const double mix = mixing && acc.a2 > 0 ? alpha_ * std::sqrt(acc.v2 / acc.a2) : 0.0;
  if (mixing) {
    for (int w = 0; w < nb; ++w) wv_[w] = keep * wv_[w] + mix * gw[w] / wall_mass_;
    if (++n_pos_ > kFireNMin) {
      dt_ = std::min(dt_ * kFireInc, dt_max_);
      alpha_ *= kFireAlphaDec;
    }
  } else {
    n_pos_ = 0;
    dt_ *= kFireDec;
    alpha_ = kFireAlpha0;
    std::array<double, 6> back{};
    for (int w = 0; w < nb; ++w) back[w] = -0.5 * dt_ * wv_[w], wv_[w] = 0.0;
    move_boundary(s, back);
  }
  // The next step's near-list test reads max |x - xn|^2: measured in the update, on the new
  // positions while they are in registers, instead of in a pass (and a parallel region) of
  // its own. Not in a cell, whose move_boundary below maps the positions again.
  const double *xn = s.near_reference(0), *yn = s.near_reference(1), *zn = s.near_reference(2);
  const bool measure = xn && !cell;
  const double* rx = measure ? xn : s.ps.x.data();
  const double* ry = measure ? yn : s.ps.y.data();
  const double* rz = measure ? zn : s.ps.z.data();
  const double d2 = mixing ? fire_integrate<true>(s.ps, keep, mix, dt_, rx, ry, rz)
                           : fire_integrate<false>(s.ps, keep, mix, dt_, rx, ry, rz);
  near_d2_ = measure ? d2 : -1.0;
  near_gen_ = s.list_generation();
  std::array<double, 6> ahead{};
  for (int w = 0; w < nb; ++w) {
    wv_[w] += dt_ * gw[w] / wall_mass_;
    ahead[w] = dt_ * wv_[w];
  }
  move_boundary(s, ahead);
  s.dt = dt_;
  ++s.step_count;
  near_step_ = s.step_count;
  s.time += dt_;
  ++timing.steps;
  if (h.due(k + 1)) h.record(s, StageKind::Compress, 0.0);
  if ((k + 1) % p_.check_interval == 0 && converged(s, pr)) return true;
  if (timing.steps < p_.max_steps) return false;
  std::ostringstream msg;
  msg << "FIRE preparation did not reach equilibrium within prepare.max_steps = " << p_.max_steps
      << " steps (unbalanced ratio " << unbalanced_ratio(s) << " vs " << p_.unbalanced_ratio << ")";
  throw std::runtime_error(msg.str());
}

bool FireStage::converged(Scene& s, Progress& pr) {
  stability_guard(s, false);
  const double ub = unbalanced_ratio(s);
  // In the basin of its minimum the packing's end state no longer depends on the masses,
  // only the path to it: from here each sphere gets the mass its stiffness calls for.
  const double below = p_.masses == "stiffness" ? p_.stiffness_masses_below : 0.0;
  if (below > 0.0 && !s.stiffness_masses && ub < below) set_inertia(s, 1.0, true);
  const double se = max_stress_error(s, p_.confining_stress, {true, true, true, true, true, true});
  pr.update("fire", s.step_count, ub, se, convergence_fraction(ub, p_.unbalanced_ratio));
  if (!(ub < p_.unbalanced_ratio && se < p_.stress_tolerance &&
        criteria_hold_now(s, p_, {true, true, true, true, true, true})))
    return false;
  s.zero_velocities();
  for (int w = 0; w < 6; ++w) s.walls.velocity[w] = 0.0;
  s.domain.rate = {};
  update_time_step(s, p_.time_step_safety, p_.confining_stress);
  return true;
}

void FireStage::io(StateIO& a) {
  a("fire.alpha", alpha_);
  a("fire.n_pos", n_pos_);
  a("fire.dt_max", dt_max_);
  a("fire.dt", dt_);
  a("fire.wall_speed", wv_);
  a("fire.wall_mass", wall_mass_);
}

}  // namespace tamp
