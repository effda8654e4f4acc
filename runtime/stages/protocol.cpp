#include "runtime/stages/protocol.hpp"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sstream>
#include <stdexcept>
#include <type_traits>

#include "kernels/parallel.hpp"
#include "runtime/io/checkpoint.hpp"
#include "runtime/measure/measure.hpp"

namespace tamp {

void History::record(const Scene& s, int stage, double gamma) {
  const auto ws = wall_stresses(s);
  const Mat3 lw = s.has_walls ? Mat3{} : love_weber_stress(s, false);
  // A periodic cell's faces stand in the wall columns: lo and lo + length per axis.
  std::array<double, 6> faces = s.walls.position;
  if (s.periodic_cell())
    for (int a = 0; a < 3; ++a)
      faces[2 * a] = s.domain.lo[a], faces[2 * a + 1] = s.domain.lo[a] + s.domain.length[a];
  const double row[16] = {static_cast<double>(s.step_count),
                          s.time,
                          static_cast<double>(stage),
                          s.dt,
                          s.has_walls ? 0.5 * (ws[0] + ws[1]) : lw[0][0],
                          s.has_walls ? 0.5 * (ws[2] + ws[3]) : lw[1][1],
                          s.has_walls ? 0.5 * (ws[4] + ws[5]) : lw[2][2],
                          unbalanced_ratio(s),
                          kinetic_energy(s),
                          faces[0],
                          faces[1],
                          faces[2],
                          faces[3],
                          faces[4],
                          faces[5],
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
  for (std::size_t c = 0; c < s.wall_cand.size(); ++c) {
    const double r = s.ps.radius[s.wall_cand[c]];
    for (int w = 0; w < 6; ++w) {
      const double ov = r - s.wall_gap[6 * c + w];
      if (ov > 0.0) k[w] += hertz_normal_stiffness(s.material, r, ov);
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

CellResponse cell_response(const Scene& s) {
  struct Sum9 {
    double m[9] = {};  // stress_a, then C_ab for ab = xx, yy, zz, xy, xz, yz
    Sum9& operator+=(const Sum9& o) {
      for (int k = 0; k < 9; ++k) m[k] += o.m[k];
      return *this;
    }
  };
  static constexpr int kA[6] = {0, 1, 2, 0, 0, 1}, kB[6] = {0, 1, 2, 1, 2, 2};
  const ParticleStore& ps = s.ps;
  const PairState& st = s.state;
  const MinImage box(s.domain);
  const bool tangential = s.tangential();
  const Sum9 t = block_sum<Sum9>(s.list.size(), [&](std::int64_t p) {
    Sum9 r;
    if (st.fn[p] <= 0.0) return r;
    const std::int32_t i = s.list.pair_i[p], j = s.list.pair_j[p];
    const std::array<double, 3> l = pair_branch(s, box, p);
    const double f[3] = {-st.fx[p], -st.fy[p], -st.fz[p]};  // force on j
    const double d = std::sqrt(l[0] * l[0] + l[1] * l[1] + l[2] * l[2]);
    const double ov = ps.radius[i] + ps.radius[j] - d;
    double kn = 0.0, kt = 0.0;
    if (ov > 0.0) {  // the forces are a step old: the pair may have just separated
      const double reff = effective_radius(ps.radius[i], ps.radius[j]);
      kn = hertz_normal_stiffness(s.material, reff, ov);
      if (tangential) kt = mindlin_tangential_stiffness(s.material, reff, ov);
    }
    for (int a = 0; a < 3; ++a) r.m[a] = f[a] * l[a];
    for (int k = 0; k < 6; ++k) {
      const int a = kA[k], b = kB[k];
      const double nn = l[a] * l[b] / (d * d);
      r.m[3 + k] = (kn * nn + kt * ((a == b ? 1.0 : 0.0) - nn)) * l[a] * l[b];
    }
    return r;
  });
  const double v = s.volume();
  CellResponse out;
  for (int a = 0; a < 3; ++a) out.stress[a] = t.m[a] / v;
  for (int k = 0; k < 6; ++k)
    out.stiffness[kA[k]][kB[k]] = out.stiffness[kB[k]][kA[k]] = t.m[3 + k] / v;
  return out;
}

namespace {
// The stiffness a servo divides its stress error by: the tangent one, and below the target that
// times (target / stress)^(1/3). Hertz contacts stiffen as the stress rises (k ~ delta^(1/2) ~
// sigma^(1/3)), so from far below the target the tangent stiffness would ask for a correction
// many times too large (a crystal, whose contacts all close at once, then oscillates about the
// target); with the factor, a correction from below never overshoots.
double servo_stiffness(double tangent, double stress, double target) {
  return stress > 0.0 && stress < target ? tangent * std::cbrt(target / stress) : tangent;
}
}  // namespace

void CellServo::apply(Scene& s) const {
  const CellResponse c = cell_response(s);
  for (int a = 0; a < 3; ++a) {
    if (!active[a]) continue;
    // The edges the servo moves together: an error common to them (compression is one) is
    // answered by the sum of their stiffnesses, twice C_aa in an FCC crystal.
    double k = 0.0;
    for (int b = 0; b < 3; ++b)
      if (active[b]) k += c.stiffness[a][b];
    double rate = -rate_max;  // extension positive; a cell carrying nothing shrinks at full rate
    if (k > 0.0)
      rate = gain * (c.stress[a] - target) / (servo_stiffness(k, c.stress[a], target) * s.dt);
    s.domain.rate[a] = std::clamp(rate, -rate_max, rate_max);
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
  double r = rmin, m = sphere_mass(rmin, s.density);
  if (s.stiffness_masses) {
    // Every sphere has the largest one's period (set_inertia): its true mass, its stiffness.
    for (std::int64_t i = 0; i < s.ps.n; ++i) r = std::max(r, s.ps.radius[i]);
    m = sphere_mass(r, s.density);
  } else if (s.mass_scaling > 1.0) {
    // Density scaling (set_inertia): every sphere up to rmin cbrt(f) weighs f m(rmin), and the
    // largest of them is the stiffest at that mass (this stiffness grows as r).
    double rmax = 0.0;
    for (std::int64_t i = 0; i < s.ps.n; ++i) rmax = std::max(rmax, s.ps.radius[i]);
    r = std::min(rmin * std::cbrt(s.mass_scaling), rmax);
    m *= s.mass_scaling;
  }
  const double f = 4.0 * reference_stress * 4.0 * r * r;
  const double ov = std::pow(f / (s.material.normal_prefactor() * std::sqrt(r)), 2.0 / 3.0);
  double k = hertz_normal_stiffness(s.material, r, ov);
  if (s.tangential()) k += mindlin_tangential_stiffness(s.material, r, ov);
  double dt = std::sqrt(m / (6.0 * k));
  if (s.tangential()) dt = std::min(dt, std::sqrt(sphere_inertia(m, r) / (6.0 * k * r * r)));
  return dt;
}

void update_time_step(Scene& s, double safety, double reference_stress) {
  s.dt = safety * std::min(critical_time_step(s), reference_time_step(s, reference_stress));
}

namespace {
double elapsed_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}
// Over the walls in `which`; for a periodic cell over the axes of those walls, from the cell's
// Love-Weber stress.
double max_stress_error(const Scene& s, double target, const std::array<bool, 6>& which) {
  double e = 0.0;
  if (s.periodic_cell()) {
    const Mat3 lw = love_weber_stress(s, false);
    for (int a = 0; a < 3; ++a)
      if (which[2 * a] || which[2 * a + 1])
        e = std::max(e, std::fabs(lw[a][a] - target) / target);
    return e;
  }
  const auto sig = wall_stresses(s);
  for (int w = 0; w < 6; ++w)
    if (which[w]) e = std::max(e, std::fabs(sig[w] - target) / target);
  return e;
}

// Whether both equilibrium criteria hold at the current positions. A stage's convergence test
// reads the forces its last step computed before moving the particles (and the walls or the
// cell), so a pass is confirmed at fresh forces before the stage reports equilibrium.
bool criteria_hold_now(Scene& s, const PrepareSettings& p, const std::array<bool, 6>& which) {
  s.update_lists();
  s.compute_forces();
  return unbalanced_ratio(s) < p.unbalanced_ratio &&
         max_stress_error(s, p.confining_stress, which) < p.stress_tolerance;
}
}  // namespace

void run_stage(Stage& stage, Scene& s, History& h, Progress& pr,
               const std::function<void()>& at_boundary) {
  const auto t0 = std::chrono::steady_clock::now();
  const double before = stage.timing.wall_s;  // from earlier sessions of a resumed run
  const auto boundary = [&] {
    stage.timing.wall_s = before + elapsed_since(t0);
    if (at_boundary) at_boundary();
  };
  if (!stage.started) {
    boundary();
    stage.begin(s);
    stage.started = true;
  }
  while (!stage.step(s, h, pr)) boundary();
  stage.timing.wall_s = before + elapsed_since(t0);
}

namespace {
StageTiming run_alone(Stage&& stage, Scene& s, History& h, Progress& pr) {
  run_stage(stage, s, h, pr);
  return stage.timing;
}
}  // namespace

StageTiming relax_overlaps(Scene& s, const PrepareSettings& p, History& h, Progress& pr) {
  return run_alone(RelaxStage(p), s, h, pr);
}
StageTiming compress_isotropic(Scene& s, const PrepareSettings& p, History& h, Progress& pr) {
  return run_alone(CompressStage(p), s, h, pr);
}
StageTiming compress_fire(Scene& s, const PrepareSettings& p, History& h, Progress& pr) {
  return run_alone(FireStage(p), s, h, pr);
}
ProbeResult triaxial_probe(Scene& s, const ProbeSettings& p, History& h, Progress& pr) {
  ProbeStage stage(p);
  run_stage(stage, s, h, pr);
  ProbeResult r = stage.result();
  r.timing = stage.timing;  // with the wall time up to the stage's very end
  return r;
}

// ---- relaxation ----------------------------------------------------------------------------

void RelaxStage::begin(Scene& s) {
  s.set_model(ContactModel::Frictionless);
  s.local_damping = p_.local_damping;
  for (int w = 0; w < 6; ++w) s.walls.velocity[w] = 0.0;
  s.domain.rate = {};
  s.rebuild();
  s.compute_forces();
}

bool RelaxStage::step(Scene& s, History& h, Progress& pr) {
  const long k = timing.steps;
  if (k >= p_.relax_steps) return true;
  if (k % p_.check_interval == 0) update_time_step(s, p_.time_step_safety, p_.confining_stress);
  s.step();
  if ((k + 1) % p_.relax_reset_interval == 0) s.zero_velocities();
  if ((k + 1) % p_.check_interval == 0) {
    stability_guard(s);
    pr.update("relax", s.step_count, unbalanced_ratio(s), 0.0,
              static_cast<double>(k + 1) / p_.relax_steps);
  }
  if ((k + 1) % p_.history_interval == 0) h.record(s, 0, 0.0);
  ++timing.steps;
  return timing.steps >= p_.relax_steps;
}

// ---- servo compression ---------------------------------------------------------------------

namespace {
// Progress towards the unbalanced-ratio criterion on a log scale.
double convergence_fraction(double ub, double target) {
  const double frac = ub > 0 ? std::clamp(std::log(ub) / std::log(target), 0.0, 1.0) : 1.0;
  return frac * frac;
}
}  // namespace

CompressStage::CompressStage(const PrepareSettings& p)
    : Stage("compress"), p_(p), watch_(5 * p.check_interval, 10.0 * p.stress_tolerance) {
  servo_.target = cell_servo_.target = p.confining_stress;
  servo_.gain = cell_servo_.gain = p.servo_gain;
}

void CompressStage::set_speed_cap(const Scene& s) {
  // Automatic: a wall moves at most 1e-3 of the smallest radius per step. A cell edge strains
  // at most as fast as a pair of opposite walls at that speed.
  servo_.v_max = p_.max_wall_speed > 0 ? p_.max_wall_speed : 1e-3 * rmin_ / s.dt;
  const auto L = s.box_lengths();
  cell_servo_.rate_max = 2.0 * servo_.v_max / std::max({L[0], L[1], L[2]});
}

void CompressStage::begin(Scene& s) {
  s.set_model(ContactModel::Frictionless);
  s.local_damping = p_.local_damping;
  if (s.list.n_particles != s.ps.n) s.rebuild();
  s.compute_forces();
  update_time_step(s, p_.time_step_safety, p_.confining_stress);
  rmin_ = min_radius(s);
  set_speed_cap(s);
}

bool CompressStage::step(Scene& s, History& h, Progress& pr) {
  const long k = timing.steps;
  if (k % p_.check_interval == 0) {
    update_time_step(s, p_.time_step_safety, p_.confining_stress);
    set_speed_cap(s);
  }
  if (s.periodic_cell()) cell_servo_.apply(s);
  else servo_.apply(s);
  watch_.step(servo_commands(s, servo_.active));
  s.step();
  ++timing.steps;
  if ((k + 1) % p_.history_interval == 0) h.record(s, 1, 0.0);
  if ((k + 1) % p_.check_interval == 0) {
    stability_guard(s);
    const double ub = unbalanced_ratio(s);
    const double se = max_stress_error(s, p_.confining_stress, servo_.active);
    watch_.check(se);
    if (watch_.oscillating())
      throw std::runtime_error(servo_oscillation_message(watch_, s, p_.servo_gain));
    pr.update("compress", s.step_count, ub, se, convergence_fraction(ub, p_.unbalanced_ratio));
    if (ub < p_.unbalanced_ratio && se < p_.stress_tolerance &&
        criteria_hold_now(s, p_, servo_.active)) {
      for (int w = 0; w < 6; ++w) s.walls.velocity[w] = 0.0;
      s.domain.rate = {};
      return true;
    }
  }
  if (timing.steps < p_.max_steps) return false;
  std::ostringstream msg;
  msg << "preparation did not reach equilibrium within prepare.max_steps = " << p_.max_steps
      << " steps (unbalanced ratio " << unbalanced_ratio(s) << " vs " << p_.unbalanced_ratio
      << ", " << (s.periodic_cell() ? "cell" : "wall") << " stress error "
      << max_stress_error(s, p_.confining_stress, servo_.active)
      << " vs " << p_.stress_tolerance << ")";
  throw std::runtime_error(msg.str());
}

void CompressStage::io(StateIO& a) {
  a("compress.v_max", servo_.v_max);
  a("compress.rmin", rmin_);
  watch_.io(a, "compress.servo_watch");
  if (a.saving() || a.has("compress.rate_max")) a("compress.rate_max", cell_servo_.rate_max);
}

// ---- FIRE compression ----------------------------------------------------------------------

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

bool FireStage::step(Scene& s, History& h, Progress& pr) {
  const long k = timing.steps;
  ParticleStore& q = s.ps;
  const std::int64_t n = q.n;
  double& alpha = alpha_;
  double& dt = dt_;
  if (k > 0) {
    const bool known = near_step_ == s.step_count && near_gen_ == s.list_generation();
    s.update_lists(known ? near_d2_ : -1.0);
    s.compute_forces();
  }
  if (k % p_.check_interval == 0) {
    update_time_step(s, 1.0, p_.confining_stress);
    dt_max_ = s.dt;
    dt = std::min(dt, dt_max_);
  }
  // Boundary degrees of freedom: six walls, or a periodic cell's three edges.
  const bool cell = s.periodic_cell();
  const int nb = cell ? 3 : 6;
  std::array<double, 6> gw{};  // generalised forces, outward
  struct Acc {
    double p = 0, v2 = 0, a2 = 0;
    Acc& operator+=(const Acc& o) { p += o.p, v2 += o.v2, a2 += o.a2; return *this; }
  };
  const auto acc_terms = [&](std::int64_t i) {
    const double im = q.inv_mass[i];
    return Acc{q.fx[i] * q.vx[i] + q.fy[i] * q.vy[i] + q.fz[i] * q.vz[i],
               q.vx[i] * q.vx[i] + q.vy[i] * q.vy[i] + q.vz[i] * q.vz[i],
               im * im * (q.fx[i] * q.fx[i] + q.fy[i] * q.fy[i] + q.fz[i] * q.fz[i])};
  };
  Acc acc;
  if (cell) {
    const Mat3 lw = love_weber_stress(s, false);
    const double V = s.volume();
    for (int a = 0; a < 3; ++a)
      gw[a] = V / s.domain.length[a] * (lw[a][a] - p_.confining_stress);
    acc = block_sum<Acc>(n, acc_terms);
  } else {
    // The walls' forces and the particles' power in one region (each sum to the bit).
    const auto [fw, a] = block_sums<WallSum6, Acc>(static_cast<std::int64_t>(s.wall_cand.size()),
                                                    wall_force_terms(s), n, acc_terms);
    for (int w = 0; w < 6; ++w) gw[w] = fw.w[w] - p_.confining_stress * s.walls.area(w);
    acc = a;
  }
  // Moves the boundary outward by h[k] (walls: positions; cell: edge lengths, affinely).
  const auto move_boundary = [&](const std::array<double, 6>& h) {
    if (cell) {
      std::array<double, 3> f{};
      for (int a = 0; a < 3; ++a) f[a] = 1.0 + h[a] / s.domain.length[a];
      s.deform_cell(f);
    } else {
      for (int w = 0; w < 6; ++w) s.walls.position[w] += (w % 2 == 0 ? -1.0 : 1.0) * h[w];
    }
  };
  const double wall_mass = wall_mass_;
  std::array<double, 6>& wv = wv_;
  for (int w = 0; w < nb; ++w) {
    acc.p += gw[w] * wv[w];
    acc.v2 += wv[w] * wv[w];
    acc.a2 += gw[w] * gw[w] / (wall_mass * wall_mass);
  }
  // The FIRE update and the semi-implicit Euler step, fused into one pass over the particles:
  // power positive, mix the velocities towards the forces; negative, step back half a step and
  // stop (FIRE 2.0). Either way the time step and mixing change before the integration.
  const bool mixing = acc.p > 0.0;
  const double keep = 1 - alpha;
  const double mix = mixing && acc.a2 > 0 ? alpha * std::sqrt(acc.v2 / acc.a2) : 0.0;
  if (mixing) {
    for (int w = 0; w < nb; ++w) wv[w] = keep * wv[w] + mix * gw[w] / wall_mass;
    if (++n_pos_ > kFireNMin) {
      dt = std::min(dt * kFireInc, dt_max_);
      alpha *= kFireAlphaDec;
    }
  } else {
    n_pos_ = 0;
    dt *= kFireDec;
    alpha = kFireAlpha0;
    std::array<double, 6> back{};
    for (int w = 0; w < nb; ++w) back[w] = -0.5 * dt * wv[w], wv[w] = 0.0;
    move_boundary(back);
  }
  const double step_dt = dt;
  double *x = q.x.data(), *y = q.y.data(), *z = q.z.data();
  double *vxa = q.vx.data(), *vya = q.vy.data(), *vza = q.vz.data();
  const double *fx = q.fx.data(), *fy = q.fy.data(), *fz = q.fz.data();
  const double* inv_mass = q.inv_mass.data();
  // The next step's near-list test reads max |x - xn|^2: measured here, on the new positions
  // while they are in registers, instead of in a pass (and a parallel region) of its own.
  const double *xn = s.near_reference(0), *yn = s.near_reference(1), *zn = s.near_reference(2);
  const bool measure = xn && !cell;  // a cell's move_boundary below maps the positions again
  const double* rx = measure ? xn : x;
  const double* ry = measure ? yn : y;
  const double* rz = measure ? zn : z;
  // The branch is a template argument, so each loop has no condition and vectorises.
  const auto update = [=](auto mixing_c) {
    return [=](std::int64_t i) {
      const double im = inv_mass[i];
      double vx = vxa[i], vy = vya[i], vz = vza[i];
      if constexpr (decltype(mixing_c)::value) {
        vx = keep * vx + mix * im * fx[i];
        vy = keep * vy + mix * im * fy[i];
        vz = keep * vz + mix * im * fz[i];
      } else {
        x[i] -= 0.5 * step_dt * vx, y[i] -= 0.5 * step_dt * vy, z[i] -= 0.5 * step_dt * vz;
        vx = vy = vz = 0.0;
      }
      const double a = im * step_dt;
      vx += a * fx[i], vy += a * fy[i], vz += a * fz[i];
      vxa[i] = vx, vya[i] = vy, vza[i] = vz;
      const double xi = x[i] + step_dt * vx, yi = y[i] + step_dt * vy, zi = z[i] + step_dt * vz;
      x[i] = xi, y[i] = yi, z[i] = zi;
      const double dx = xi - rx[i], dy = yi - ry[i], dz = zi - rz[i];
      return dx * dx + dy * dy + dz * dz;
    };
  };
  const double d2 = mixing ? parallel_for_simd_max(n, update(std::true_type{}))
                           : parallel_for_simd_max(n, update(std::false_type{}));
  near_d2_ = measure ? d2 : -1.0;
  near_gen_ = s.list_generation();
  std::array<double, 6> ahead{};
  for (int w = 0; w < nb; ++w) {
    wv[w] += dt * gw[w] / wall_mass;
    ahead[w] = dt * wv[w];
  }
  move_boundary(ahead);
  s.dt = dt;
  ++s.step_count;
  near_step_ = s.step_count;
  s.time += dt;
  ++timing.steps;
  if ((k + 1) % p_.history_interval == 0) h.record(s, 1, 0.0);
  if ((k + 1) % p_.check_interval == 0) {
    stability_guard(s);
    const double ub = unbalanced_ratio(s);
    // In the basin of its minimum the packing's end state no longer depends on the masses,
    // only the path to it: from here each sphere gets the mass its stiffness calls for.
    const double below = p_.stiffness_masses_below;
    if (below > 0.0 && !s.stiffness_masses && ub < below) set_inertia(s, 1.0, true);
    const double se = max_stress_error(s, p_.confining_stress, {true, true, true, true, true, true});
    pr.update("fire", s.step_count, ub, se, convergence_fraction(ub, p_.unbalanced_ratio));
    if (ub < p_.unbalanced_ratio && se < p_.stress_tolerance &&
        criteria_hold_now(s, p_, {true, true, true, true, true, true})) {
      s.zero_velocities();
      for (int w = 0; w < 6; ++w) s.walls.velocity[w] = 0.0;
      s.domain.rate = {};
      update_time_step(s, p_.time_step_safety, p_.confining_stress);
      return true;
    }
  }
  if (timing.steps < p_.max_steps) return false;
  std::ostringstream msg;
  msg << "FIRE preparation did not reach equilibrium within prepare.max_steps = " << p_.max_steps
      << " steps (unbalanced ratio " << unbalanced_ratio(s) << " vs " << p_.unbalanced_ratio << ")";
  throw std::runtime_error(msg.str());
}

void FireStage::io(StateIO& a) {
  a("fire.alpha", alpha_);
  a("fire.n_pos", n_pos_);
  a("fire.dt_max", dt_max_);
  a("fire.dt", dt_);
  a("fire.wall_speed", wv_);
  a("fire.wall_mass", wall_mass_);
}

// ---- triaxial probe ------------------------------------------------------------------------

ProbeStage::ProbeStage(const ProbeSettings& p) : Stage("probe"), p_(p) {
  servo_.active = {true, true, true, true, false, false};
  cell_servo_.active = {true, true, false};
  servo_.target = cell_servo_.target = p.confining_stress;
  servo_.gain = cell_servo_.gain = p.servo_gain;
}

void ProbeStage::begin(Scene& s) {
  s.material.friction = p_.friction;
  // Sliding at zero friction caps every tangential spring at zero: without a tangential dashpot
  // that is the frictionless model, which needs no springs, torques or rotations.
  const bool frictionless =
      p_.sliding && p_.friction == 0.0 && s.material.tangential_damping == 0.0;
  s.set_model(frictionless ? ContactModel::Frictionless
              : p_.sliding ? ContactModel::MindlinSliding
                           : ContactModel::MindlinNoSlip);
  s.local_damping = p_.local_damping;
  s.compute_forces();
  const bool cell = s.periodic_cell();
  L0_ = s.box_lengths();
  const auto sig0 = wall_stresses(s);
  lw0_zz_ = love_weber_stress(s, true)[2][2];
  s1_0_ = cell ? lw0_zz_ : 0.5 * (sig0[4] + sig0[5]);
  // Automatic rate: the probe lasts `transit_times` elastic-wave transits of the sample,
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
    if (p_.strain_rate <= 0.0) rate = p_.shear_strain / (p_.transit_times * lmax / c);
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
  if ((k + 1) % p_.history_interval == 0 || finished) h.record(s, 2, res_.gamma);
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
