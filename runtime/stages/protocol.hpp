// The paper's protocol as small stage functions over one Scene and the shared time loop:
// relax overlaps -> isotropic compression by servo walls -> triaxial probe.
#pragma once
#include <array>
#include <chrono>
#include <functional>
#include <limits>
#include <string>
#include <vector>

#include "runtime/scene/scene.hpp"
#include "runtime/stages/servo_watch.hpp"

namespace tamp {

// Columns of /history, one row per recorded step.
struct History {
  std::vector<std::string> names{"step",           "time",          "stage",
                                 "dt",             "stress_xx",     "stress_yy",
                                 "stress_zz",      "unbalanced_ratio", "kinetic_energy",
                                 "wall_xlo",       "wall_xhi",      "wall_ylo",
                                 "wall_yhi",       "wall_zlo",      "wall_zhi",
                                 "gamma"};
  std::vector<std::vector<double>> columns = std::vector<std::vector<double>>(16);
  void record(const Scene& s, int stage, double gamma);
};

// Progress on stderr: a rewritten line on a terminal, else one line every 30 s.
class Progress {
 public:
  explicit Progress(bool enabled);
  void update(const char* stage, long step, double unbalanced, double stress_error,
              double fraction_done);
  void done();
 private:
  bool enabled_, tty_;
  std::chrono::steady_clock::time_point start_, stage_start_, last_;
  std::string stage_;
};

// Servo on a set of walls (PFC): each wall's outward speed follows its stress error,
//   v = alpha A (sigma - sigma_target) / (k_wall dt),
// so one step corrects a fraction alpha of the error through the wall's contact stiffness
// k_wall; the speed is capped by v_max (also the speed while the wall touches nothing).
struct Servo {
  std::array<bool, 6> active{true, true, true, true, true, true};
  double target = 200e3;  // Pa
  double gain = 0.5;      // alpha, dimensionless
  double v_max = 0.0;     // m/s
  void apply(Scene& s) const;
};

std::array<double, 6> wall_stresses(const Scene& s);   // Pa, normal force / current area
std::array<double, 6> wall_stiffness(const Scene& s);  // N/m, sum of contact kn per wall

// Servo on the edges of a periodic cell (Scene::periodic_cell): each edge's strain rate
// follows the stress error of the cell's Love-Weber (contact) stress,
//   rate_a = alpha (sigma_aa - sigma_target) / (C_a dt),
// where C_a = sum over the servo's edges b of C_ab, the stress change per unit affine strain of
// those edges together (cell_response), times (sigma_target / sigma_aa)^(1/3) below the target
// (Hertz contacts stiffen as the stress rises: k ~ sigma^(1/3)). The particles are mapped
// affinely, so the first response to a strain step is the affine one and one step corrects a
// fraction alpha of an error common to the edges, as the wall servo does. The rate is capped by
// rate_max (also the compression rate while the cell carries no contact).
struct CellServo {
  std::array<bool, 3> active{true, true, true};
  double target = 200e3;  // Pa
  double gain = 0.5;      // alpha, dimensionless
  double rate_max = 0.0;  // 1/s
  void apply(Scene& s) const;
};

// The cell's contact stress and its affine stiffness in one pass over the contacts:
//   stress_a = (1/V) sum f_a l_a (compression positive, Pa), and the change of stress_a per
//   unit affine strain of edge b,
//   C_ab = (1/V) sum [kn n_a n_b + kt (delta_ab - n_a n_b)] l_a l_b (Pa; kt only for Mindlin).
struct CellResponse {
  std::array<double, 3> stress{};
  std::array<std::array<double, 3>, 3> stiffness{};
};
CellResponse cell_response(const Scene& s);

struct StageTiming {
  std::string name;
  long steps = 0;
  double wall_s = 0.0;
};

struct PrepareSettings {
  double confining_stress = 200e3, unbalanced_ratio = 1e-5, stress_tolerance = 1e-3;
  double local_damping = 0.7, time_step_safety = 0.3, servo_gain = 0.5, max_wall_speed = 0.0;
  long relax_steps = 20000, relax_reset_interval = 10, max_steps = 2000000, check_interval = 100;
  long history_interval = 100;
  // FIRE: switch to masses proportional to the radius (set_inertia's `stiffness`) once the
  // unbalanced ratio is below this; 0: never.
  double stiffness_masses_below = 0.0;
};

// A protocol stage as an object whose loop state is explicit, so a run can stop at any step
// boundary (checkpoint) and re-enter the loop from saved state (resume) with bitwise the same
// future. begin() is the set-up on the stage's first entry (it may rebuild and compute forces
// but takes no step); step() runs one iteration of the loop and returns true when the stage is
// done (it throws std::runtime_error on a time-out); io() visits the loop state.
class Stage {
 public:
  explicit Stage(const char* name) { timing.name = name; }
  virtual ~Stage() = default;
  virtual void begin(Scene& s) = 0;
  virtual bool step(Scene& s, History& h, Progress& pr) = 0;
  virtual void io(StateIO& a) = 0;
  bool started = false;  // begin() has run
  StageTiming timing;    // steps so far (the loop counter) and wall time, s
};

// Runs a stage from wherever its state stands (begin() first if it has not started) to its
// end, calling at_boundary (if set) at every step boundary: before begin() and after each step
// but the last.
void run_stage(Stage& stage, Scene& s, History& h, Progress& pr,
               const std::function<void()>& at_boundary = {});

// Resets translational and angular velocities every `reset_interval` steps (walls fixed).
class RelaxStage : public Stage {
 public:
  explicit RelaxStage(const PrepareSettings& p) : Stage("relax"), p_(p) {}
  void begin(Scene& s) override;
  bool step(Scene& s, History& h, Progress& pr) override;
  void io(StateIO&) override {}  // the loop counter (timing.steps) is all its state
 private:
  PrepareSettings p_;
};

// Servo-controlled isotropic compression until both equilibrium criteria hold.
class CompressStage : public Stage {
 public:
  explicit CompressStage(const PrepareSettings& p);
  void begin(Scene& s) override;
  bool step(Scene& s, History& h, Progress& pr) override;
  void io(StateIO& a) override;
 private:
  void set_speed_cap(const Scene& s);
  PrepareSettings p_;
  Servo servo_;
  CellServo cell_servo_;  // instead of servo_ for a periodic cell
  double rmin_ = 0.0;  // m, smallest radius (automatic wall-speed cap)
  ServoWatch watch_;    // stops a servo that overcorrects (prepare.servo_gain too high)
};

// The same end state by FIRE energy minimisation (Bitzek et al. 2006, with the FIRE 2.0
// restart of Guenole et al. 2020) of the enthalpy U + sigma0 V: particles and the six walls are
// the degrees of freedom; a wall's generalised force is its contact force minus sigma0 A.
// For a periodic cell the three edge lengths L_a replace the walls (the particles mapped
// affinely as they change), with generalised force A_a (sigma_aa - sigma0), A_a = V / L_a and
// sigma the Love-Weber stress, and mass M / 12 (M the particles' mass): the dynamics of a pair
// of opposite walls of mass M / 6. Reaches the same two equilibrium criteria.
class FireStage : public Stage {
 public:
  explicit FireStage(const PrepareSettings& p) : Stage("compress"), p_(p) {}
  void begin(Scene& s) override;
  bool step(Scene& s, History& h, Progress& pr) override;
  void io(StateIO& a) override;
 private:
  PrepareSettings p_;
  double alpha_ = 0.0;       // velocity mixing
  long n_pos_ = 0;           // steps since the power last turned negative
  double dt_max_ = 0.0, dt_ = 0.0;  // s
  std::array<double, 6> wv_{};      // outward wall speeds (cell: the first 3, dL_a/dt), m/s
  double wall_mass_ = 0.0;          // kg, of a wall or a cell edge
  // max |x - xn|^2 (m^2) from the last update's own pass, for the positions of step
  // near_step_ and the near list of generation near_gen_ (Scene::update_lists' near_d2).
  double near_d2_ = -1.0;
  std::int64_t near_step_ = -1, near_gen_ = -1;
};

// Function forms: one stage from its start to its end. compress_* throw std::runtime_error on
// time-out.
StageTiming relax_overlaps(Scene& s, const PrepareSettings& p, History& h, Progress& pr);
StageTiming compress_isotropic(Scene& s, const PrepareSettings& p, History& h, Progress& pr);
StageTiming compress_fire(Scene& s, const PrepareSettings& p, History& h, Progress& pr);

struct ProbeSettings {
  double shear_strain = 1e-5, strain_rate = 0.0, confining_stress = 200e3, friction = 0.0;
  bool sliding = false;
  double servo_gain = 0.5, local_damping = 0.7;
  long max_steps = 2000000, history_interval = 100;
  double transit_times = 50.0;  // probe duration in elastic-wave transit times (automatic rate)
};

struct ProbeResult {
  double G0 = 0.0;          // Pa, d_sigma1 / (2 gamma), wall stresses (periodic cell: contact)
  double G0_contact = 0.0;  // Pa, same from the Love-Weber contact stress
  double gamma = 0.0, d_eps1 = 0.0, d_eps2 = 0.0, d_eps3 = 0.0, d_sigma1 = 0.0;
  double strain_rate = 0.0;          // 1/s, axial
  double max_kinetic_ratio = 0.0;    // max kinetic / elastic energy during the probe
  double max_unbalanced_ratio = 0.0;
  // Probe duration in elastic-wave transits of the sample (automatic rate: transit_times);
  // NaN for the static linear probe.
  double transit_times = std::numeric_limits<double>::quiet_NaN();
  bool quasi_static = true;
  StageTiming timing;
};
// Drained triaxial probe along z: axial walls strain at a constant rate, lateral walls hold
// the confining stress by servo, contacts switch to Hertz-Mindlin (springs start at zero;
// frictionless when sliding is allowed at zero friction: no springs, torques or rotations).
// A negative shear_strain probes in axial extension (the amplitude study of docs/methods.md).
// In a periodic cell the edge Lz strains at the rate and the cell servo holds sigma_xx and
// sigma_yy; sigma1 is the cell's Love-Weber stress, so G0 = G0_contact, and with no second
// stress measure the quasi-static flag rests on the kinetic energy alone.
class ProbeStage : public Stage {
 public:
  explicit ProbeStage(const ProbeSettings& p);
  void begin(Scene& s) override;
  bool step(Scene& s, History& h, Progress& pr) override;
  void io(StateIO& a) override;
  const ProbeResult& result() const { return res_; }  // complete once step() returned true
 private:
  void finish(Scene& s);
  ProbeSettings p_;
  ProbeResult res_;
  Servo servo_;
  CellServo cell_servo_;  // instead of servo_ for a periodic cell
  std::array<double, 3> L0_{};  // m, box lengths at the start
  double s1_0_ = 0.0;           // Pa, axial wall stress at the start
  double lw0_zz_ = 0.0;         // Pa, axial Love-Weber stress at the start
  double v_axial_ = 0.0;        // m/s
  double e_el0_ = 0.0;          // J, elastic energy at the start
};
ProbeResult triaxial_probe(Scene& s, const ProbeSettings& p, History& h, Progress& pr);

// Critical step of the lightest sphere with six contacts at the overlap that a stress of
// `reference_stress` gives it: the current stiffness underestimates it while overlaps are
// still growing (a sample just touching has k -> 0). With density scaling (s.mass_scaling = f)
// the sphere is the largest one at the floor mass, and the step grows by f^(1/3).
double reference_time_step(const Scene& s, double reference_stress);
// Sets s.dt = safety x min(current critical step, reference step).
void update_time_step(Scene& s, double safety, double reference_stress);

}  // namespace tamp
