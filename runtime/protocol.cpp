#include "runtime/protocol.hpp"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sstream>
#include <stdexcept>

#include "kernels/parallel.hpp"
#include "runtime/measure.hpp"

namespace tamp {

void History::record(const Scene& s, int stage, double gamma) {
  const auto ws = wall_stresses(s);
  const Mat3 lw = s.has_walls ? Mat3{} : love_weber_stress(s, false);
  const double row[16] = {static_cast<double>(s.step_count),
                          s.time,
                          static_cast<double>(stage),
                          s.dt,
                          s.has_walls ? 0.5 * (ws[0] + ws[1]) : lw[0][0],
                          s.has_walls ? 0.5 * (ws[2] + ws[3]) : lw[1][1],
                          s.has_walls ? 0.5 * (ws[4] + ws[5]) : lw[2][2],
                          unbalanced_ratio(s),
                          kinetic_energy(s),
                          s.walls.position[0],
                          s.walls.position[1],
                          s.walls.position[2],
                          s.walls.position[3],
                          s.walls.position[4],
                          s.walls.position[5],
                          gamma};
  for (int k = 0; k < 16; ++k) columns[k].push_back(row[k]);
}

Progress::Progress(bool enabled)
    : enabled_(enabled), tty_(isatty(2) != 0), start_(std::chrono::steady_clock::now()),
      stage_start_(start_), last_(start_) {}

void Progress::update(const char* stage, long step, double unbalanced, double stress_error,
                      double fraction_done) {
  if (!enabled_) return;
  const auto now = std::chrono::steady_clock::now();
  if (stage_ != stage) {
    stage_ = stage;
    stage_start_ = now;
  }
  const double since = std::chrono::duration<double>(now - last_).count();
  if (since < (tty_ ? 0.5 : 30.0)) return;
  last_ = now;
  const double elapsed = std::chrono::duration<double>(now - start_).count();
  const double in_stage = std::chrono::duration<double>(now - stage_start_).count();
  char eta[32] = "?";
  if (fraction_done > 0.0 && fraction_done <= 1.0)
    std::snprintf(eta, sizeof eta, "%.0fs", in_stage * (1.0 - fraction_done) / fraction_done);
  std::fprintf(stderr, "%s%-9s step %9ld  unbalanced %.2e  stress error %.2e  elapsed %.0fs  "
               "stage eta %s%s",
               tty_ ? "\r" : "", stage, step, unbalanced, stress_error, elapsed, eta,
               tty_ ? "   " : "\n");
  std::fflush(stderr);
}

void Progress::done() {
  if (enabled_ && tty_) std::fprintf(stderr, "\n");
}

std::array<double, 6> wall_stresses(const Scene& s) {
  std::array<double, 6> out{};
  if (!s.has_walls) return out;
  const auto f = wall_forces_total(s);
  for (int k = 0; k < 6; ++k) out[k] = f[k] / s.walls.area(k);
  return out;
}

std::array<double, 6> wall_stiffness(const Scene& s) {
  std::array<double, 6> k{};
  const double two_estar = 2.0 * s.material.effective_modulus();
  for (std::size_t c = 0; c < s.wall_cand.size(); ++c) {
    const double r = s.ps.radius[s.wall_cand[c]];
    for (int w = 0; w < 6; ++w) {
      const double ov = r - s.wall_gap[6 * c + w];
      if (ov > 0.0) k[w] += two_estar * std::sqrt(r * ov);
    }
  }
  return k;
}

void Servo::apply(Scene& s) const {
  const auto sig = wall_stresses(s);
  const auto kw = wall_stiffness(s);
  for (int w = 0; w < 6; ++w) {
    if (!active[w]) continue;
    double v = -v_max;  // outward speed; a wall touching nothing closes in at full speed
    if (kw[w] > 0.0) v = gain * s.walls.area(w) * (sig[w] - target) / (kw[w] * s.dt);
    v = std::clamp(v, -v_max, v_max);
    s.walls.velocity[w] = (w % 2 == 0) ? -v : v;
  }
}

namespace {
double min_radius(const Scene& s) {
  double rmin = 1e300;
  for (std::int64_t i = 0; i < s.ps.n; ++i) rmin = std::min(rmin, s.ps.radius[i]);
  return rmin;
}
}  // namespace

double reference_time_step(const Scene& s, double reference_stress) {
  // The lightest sphere with six contacts to a coarse neighbour (R* ~ r) under a contact force
  // of 4 sigma (2 r)^2: a floor on the stiffness that a sample at this stress will reach.
  const double rmin = min_radius(s);
  const double f = 4.0 * reference_stress * 4.0 * rmin * rmin;
  const double ov = std::pow(f / (s.material.normal_prefactor() * std::sqrt(rmin)), 2.0 / 3.0);
  double k = hertz_normal_stiffness(s.material, rmin, ov);
  if (s.tangential()) k += mindlin_tangential_stiffness(s.material, rmin, ov);
  const double m = s.density * 4.0 / 3.0 * M_PI * rmin * rmin * rmin;
  double dt = std::sqrt(m / (6.0 * k));
  if (s.tangential()) dt = std::min(dt, std::sqrt(0.4 * m * rmin * rmin / (6.0 * k * rmin * rmin)));
  return dt;
}

void update_time_step(Scene& s, double safety, double reference_stress) {
  s.dt = safety * std::min(critical_time_step(s), reference_time_step(s, reference_stress));
}

namespace {
double elapsed_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}
double max_stress_error(const Scene& s, double target, const std::array<bool, 6>& which) {
  const auto sig = wall_stresses(s);
  double e = 0.0;
  for (int w = 0; w < 6; ++w)
    if (which[w]) e = std::max(e, std::fabs(sig[w] - target) / target);
  return e;
}
}  // namespace

StageTiming relax_overlaps(Scene& s, const PrepareSettings& p, History& h, Progress& pr) {
  const auto t0 = std::chrono::steady_clock::now();
  StageTiming t{"relax", 0, 0.0};
  s.set_model(ContactModel::Frictionless);
  s.local_damping = p.local_damping;
  for (int w = 0; w < 6; ++w) s.walls.velocity[w] = 0.0;
  s.rebuild();
  s.compute_forces();
  for (long k = 0; k < p.relax_steps; ++k) {
    if (k % p.check_interval == 0) update_time_step(s, p.time_step_safety, p.confining_stress);
    s.step();
    if ((k + 1) % p.relax_reset_interval == 0) s.zero_velocities();
    if ((k + 1) % p.check_interval == 0) {
      stability_guard(s);
      pr.update("relax", s.step_count, unbalanced_ratio(s), 0.0,
                static_cast<double>(k + 1) / p.relax_steps);
    }
    if ((k + 1) % p.history_interval == 0) h.record(s, 0, 0.0);
    ++t.steps;
  }
  t.wall_s = elapsed_since(t0);
  return t;
}

StageTiming compress_isotropic(Scene& s, const PrepareSettings& p, History& h, Progress& pr) {
  const auto t0 = std::chrono::steady_clock::now();
  StageTiming t{"compress", 0, 0.0};
  s.set_model(ContactModel::Frictionless);
  s.local_damping = p.local_damping;
  if (s.list.n_particles != s.ps.n) s.rebuild();
  s.compute_forces();
  update_time_step(s, p.time_step_safety, p.confining_stress);
  Servo servo;
  servo.target = p.confining_stress;
  servo.gain = p.servo_gain;
  // Automatic speed cap: a wall moves at most 1e-3 of the smallest radius per step.
  const double rmin = min_radius(s);
  servo.v_max = p.max_wall_speed > 0 ? p.max_wall_speed : 1e-3 * rmin / s.dt;
  for (long k = 0; k < p.max_steps; ++k) {
    if (k % p.check_interval == 0) {
      update_time_step(s, p.time_step_safety, p.confining_stress);
      if (p.max_wall_speed <= 0) servo.v_max = 1e-3 * rmin / s.dt;
    }
    servo.apply(s);
    s.step();
    ++t.steps;
    if ((k + 1) % p.history_interval == 0) h.record(s, 1, 0.0);
    if ((k + 1) % p.check_interval == 0) {
      stability_guard(s);
      const double ub = unbalanced_ratio(s);
      const double se = max_stress_error(s, p.confining_stress, servo.active);
      // Progress towards the unbalanced-ratio criterion on a log scale.
      const double frac = ub > 0 ? std::clamp(std::log(ub) / std::log(p.unbalanced_ratio), 0.0, 1.0) : 1.0;
      pr.update("compress", s.step_count, ub, se, frac * frac);
      if (ub < p.unbalanced_ratio && se < p.stress_tolerance) {
        for (int w = 0; w < 6; ++w) s.walls.velocity[w] = 0.0;
        t.wall_s = elapsed_since(t0);
        return t;
      }
    }
  }
  std::ostringstream msg;
  msg << "preparation did not reach equilibrium within prepare.max_steps = " << p.max_steps
      << " steps (unbalanced ratio " << unbalanced_ratio(s) << " vs " << p.unbalanced_ratio
      << ", wall stress error " << max_stress_error(s, p.confining_stress, servo.active)
      << " vs " << p.stress_tolerance << ")";
  throw std::runtime_error(msg.str());
}

StageTiming compress_fire(Scene& s, const PrepareSettings& p, History& h, Progress& pr) {
  const auto t0 = std::chrono::steady_clock::now();
  StageTiming t{"compress", 0, 0.0};
  s.set_model(ContactModel::Frictionless);
  s.rotation = false;
  if (s.list.n_particles != s.ps.n) s.rebuild();
  s.compute_forces();
  // FIRE parameters (Bitzek et al. 2006, Table 1).
  const long n_min = 5;
  const double f_inc = 1.1, f_dec = 0.5, alpha0 = 0.1, f_alpha = 0.99;
  double alpha = alpha0;
  long n_pos = 0;
  update_time_step(s, 1.0, p.confining_stress);
  double dt_max = s.dt;  // one critical step: semi-implicit Euler is stable below 2/omega
  double dt = p.time_step_safety * dt_max;
  std::array<double, 6> wv{};  // outward wall speeds
  double total_mass = 0.0;
  for (std::int64_t i = 0; i < s.ps.n; ++i) total_mass += 1.0 / s.ps.inv_mass[i];
  const double wall_mass = total_mass / 6.0;
  ParticleStore& q = s.ps;
  const std::int64_t n = q.n;
  for (long k = 0; k < p.max_steps; ++k) {
    if (k > 0) {
      if (s.needs_rebuild()) s.rebuild();
      s.compute_forces();
    }
    if (k % p.check_interval == 0) {
      update_time_step(s, 1.0, p.confining_stress);
      dt_max = s.dt;
      dt = std::min(dt, dt_max);
    }
    const auto fw = wall_forces_total(s);
    std::array<double, 6> gw{};  // generalised wall forces, outward
    for (int w = 0; w < 6; ++w) gw[w] = fw[w] - p.confining_stress * s.walls.area(w);
    struct Acc {
      double p = 0, v2 = 0, a2 = 0;
      Acc& operator+=(const Acc& o) { p += o.p, v2 += o.v2, a2 += o.a2; return *this; }
    };
    Acc acc = block_sum<Acc>(n, [&](std::int64_t i) {
      const double im = q.inv_mass[i];
      return Acc{q.fx[i] * q.vx[i] + q.fy[i] * q.vy[i] + q.fz[i] * q.vz[i],
                 q.vx[i] * q.vx[i] + q.vy[i] * q.vy[i] + q.vz[i] * q.vz[i],
                 im * im * (q.fx[i] * q.fx[i] + q.fy[i] * q.fy[i] + q.fz[i] * q.fz[i])};
    });
    for (int w = 0; w < 6; ++w) {
      acc.p += gw[w] * wv[w];
      acc.v2 += wv[w] * wv[w];
      acc.a2 += gw[w] * gw[w] / (wall_mass * wall_mass);
    }
    if (acc.p > 0.0) {
      const double mix = acc.a2 > 0 ? alpha * std::sqrt(acc.v2 / acc.a2) : 0.0;
      TAMP_HOST_PARALLEL_FOR
      for (std::int64_t i = 0; i < n; ++i) {
        const double im = q.inv_mass[i];
        q.vx[i] = (1 - alpha) * q.vx[i] + mix * im * q.fx[i];
        q.vy[i] = (1 - alpha) * q.vy[i] + mix * im * q.fy[i];
        q.vz[i] = (1 - alpha) * q.vz[i] + mix * im * q.fz[i];
      }
      for (int w = 0; w < 6; ++w) wv[w] = (1 - alpha) * wv[w] + mix * gw[w] / wall_mass;
      if (++n_pos > n_min) {
        dt = std::min(dt * f_inc, dt_max);
        alpha *= f_alpha;
      }
    } else {
      n_pos = 0;
      dt *= f_dec;
      alpha = alpha0;
      // FIRE 2.0: step back half a step, then stop.
      TAMP_HOST_PARALLEL_FOR
      for (std::int64_t i = 0; i < n; ++i) {
        q.x[i] -= 0.5 * dt * q.vx[i], q.y[i] -= 0.5 * dt * q.vy[i], q.z[i] -= 0.5 * dt * q.vz[i];
        q.vx[i] = q.vy[i] = q.vz[i] = 0.0;
      }
      for (int w = 0; w < 6; ++w) {
        s.walls.position[w] -= (w % 2 == 0 ? -1.0 : 1.0) * 0.5 * dt * wv[w];
        wv[w] = 0.0;
      }
    }
    // Semi-implicit Euler.
    TAMP_HOST_PARALLEL_FOR
    for (std::int64_t i = 0; i < n; ++i) {
      const double a = q.inv_mass[i] * dt;
      q.vx[i] += a * q.fx[i], q.vy[i] += a * q.fy[i], q.vz[i] += a * q.fz[i];
      q.x[i] += dt * q.vx[i], q.y[i] += dt * q.vy[i], q.z[i] += dt * q.vz[i];
    }
    for (int w = 0; w < 6; ++w) {
      wv[w] += dt * gw[w] / wall_mass;
      s.walls.position[w] += (w % 2 == 0 ? -1.0 : 1.0) * dt * wv[w];
    }
    s.dt = dt;
    ++s.step_count;
    s.time += dt;
    ++t.steps;
    if ((k + 1) % p.history_interval == 0) h.record(s, 1, 0.0);
    if ((k + 1) % p.check_interval == 0) {
      stability_guard(s);
      const double ub = unbalanced_ratio(s);
      const double se = max_stress_error(s, p.confining_stress, {true, true, true, true, true, true});
      const double frac = ub > 0 ? std::clamp(std::log(ub) / std::log(p.unbalanced_ratio), 0.0, 1.0) : 1.0;
      pr.update("fire", s.step_count, ub, se, frac * frac);
      if (ub < p.unbalanced_ratio && se < p.stress_tolerance) {
        s.zero_velocities();
        for (int w = 0; w < 6; ++w) s.walls.velocity[w] = 0.0;
        update_time_step(s, p.time_step_safety, p.confining_stress);
        t.wall_s = elapsed_since(t0);
        return t;
      }
    }
  }
  std::ostringstream msg;
  msg << "FIRE preparation did not reach equilibrium within prepare.max_steps = " << p.max_steps
      << " steps (unbalanced ratio " << unbalanced_ratio(s) << " vs " << p.unbalanced_ratio << ")";
  throw std::runtime_error(msg.str());
}

ProbeResult triaxial_probe(Scene& s, const ProbeSettings& p, History& h, Progress& pr) {
  const auto t0 = std::chrono::steady_clock::now();
  ProbeResult res;
  res.timing.name = "probe";
  s.material.friction = p.friction;
  s.set_model(p.sliding ? ContactModel::MindlinSliding : ContactModel::MindlinNoSlip);
  s.local_damping = p.local_damping;
  s.compute_forces();
  const std::array<double, 3> L0{s.walls.length(0), s.walls.length(1), s.walls.length(2)};
  const auto sig0 = wall_stresses(s);
  const double s1_0 = 0.5 * (sig0[4] + sig0[5]);
  const Mat3 lw0 = love_weber_stress(s, true);
  // Automatic rate: the probe lasts `transit_times` elastic-wave transits of the sample,
  // with the wave speed from a Voigt estimate C11 = (1/V) sum kn l^2 / 5.
  double rate = p.strain_rate;
  if (rate <= 0.0) {
    const MinImage box(s.domain);
    double sum = 0.0, solid = 0.0;
    for (std::int64_t q = 0; q < s.list.size(); ++q) {
      if (s.state.fn[q] <= 0.0) continue;
      const std::int32_t i = s.list.pair_i[q], j = s.list.pair_j[q];
      const double dx = s.ps.x[j] - s.ps.x[i], dy = s.ps.y[j] - s.ps.y[i],
                   dz = s.ps.z[j] - s.ps.z[i];
      const double d = std::sqrt(dx * dx + dy * dy + dz * dz);
      const double ov = s.ps.radius[i] + s.ps.radius[j] - d;
      sum += hertz_normal_stiffness(s.material, effective_radius(s.ps.radius[i], s.ps.radius[j]), ov) * d * d;
    }
    for (std::int64_t i = 0; i < s.ps.n; ++i) solid += 4.0 / 3.0 * M_PI * std::pow(s.ps.radius[i], 3);
    const double V = s.volume();
    const double c11 = sum / V / 5.0, rho_bulk = s.density * solid / V;
    const double c = std::sqrt(std::max(c11, 1.0) / rho_bulk);
    const double lmax = std::max({L0[0], L0[1], L0[2]});
    rate = p.shear_strain / (p.transit_times * lmax / c);
  }
  res.strain_rate = rate;
  const double v_axial = 0.5 * rate * L0[2];
  Servo servo;
  servo.active = {true, true, true, true, false, false};
  servo.target = p.confining_stress;
  servo.gain = p.servo_gain;
  servo.v_max = 10.0 * v_axial + 1e-12;
  s.walls.velocity[4] = v_axial;
  s.walls.velocity[5] = -v_axial;
  double gamma = 0.0;
  const double e_el0 = elastic_energy(s);
  for (long k = 0; k < p.max_steps; ++k) {
    servo.apply(s);
    s.step();
    ++res.timing.steps;
    const double e1 = -(s.walls.length(2) - L0[2]) / L0[2];
    const double e2 = -(s.walls.length(0) - L0[0]) / L0[0];
    const double e3 = -(s.walls.length(1) - L0[1]) / L0[1];
    gamma = e1 - 0.5 * (e2 + e3);
    res.d_eps1 = e1, res.d_eps2 = e2, res.d_eps3 = e3;
    const bool finished = gamma >= p.shear_strain;
    if ((k + 1) % 50 == 0 || finished) {
      const double ke = kinetic_energy(s), ub = unbalanced_ratio(s);
      res.max_kinetic_ratio = std::max(res.max_kinetic_ratio, ke / std::max(e_el0, 1e-300));
      res.max_unbalanced_ratio = std::max(res.max_unbalanced_ratio, ub);
      pr.update("probe", s.step_count, ub, gamma, gamma / p.shear_strain);
    }
    if ((k + 1) % 500 == 0) stability_guard(s);
    if ((k + 1) % p.history_interval == 0 || finished) h.record(s, 2, gamma);
    if (finished) break;
  }
  for (int w = 0; w < 6; ++w) s.walls.velocity[w] = 0.0;
  if (gamma < p.shear_strain)
    throw std::runtime_error("probe did not reach probe.shear_strain within probe.max_steps = " +
                             std::to_string(p.max_steps) + " steps");
  const auto sig1 = wall_stresses(s);
  res.gamma = gamma;
  res.d_sigma1 = 0.5 * (sig1[4] + sig1[5]) - s1_0;
  res.G0 = res.d_sigma1 / (2.0 * gamma);
  const Mat3 lw1 = love_weber_stress(s, true);
  res.G0_contact = (lw1[2][2] - lw0[2][2]) / (2.0 * gamma);
  // Quasi-static: kinetic energy a negligible share of the stored elastic energy, and the two
  // independent stress measures agree.
  res.quasi_static = res.max_kinetic_ratio < 1e-4 &&
                     std::fabs(res.G0 - res.G0_contact) < 0.05 * std::fabs(res.G0);
  res.timing.wall_s = elapsed_since(t0);
  return res;
}

}  // namespace tamp
