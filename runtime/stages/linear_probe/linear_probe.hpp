// Linear-response G0 (`probe.method = "linear"`): the triaxial probe of triaxial_probe() in its
// elastic limit (strain -> 0, sliding forbidden, tangential springs starting at zero), solved
// as one sparse linear system K u = f on the prepared sample instead of a time loop.
// K is the Hessian of U + sigma0 V: per contact Hertz kn n n^T and Mindlin kt on the relative
// contact-point displacement (rotations times lever arms), minus the geometric term fn/d
// (I - n n^T) on the relative centre displacement; frictionless Hertz wall springs; sigma0 V for
// the lateral walls held at constant stress over the current area. The axial walls are
// prescribed. In a periodic cell the cell's edge strains replace the walls: e_z prescribed,
// e_x and e_y free under sigma0 V, every contact's relative displacement gaining the affine
// part diag(l) e; one particle's translation is pinned (the rigid-body translation).
// Derivation and checks: docs/methods.md, "Linear-response G0".
#pragma once
#include <array>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "runtime/stages/probe.hpp"
#include "runtime/stages/stage.hpp"

namespace tamp {

// Eigen's solvers, all on the Jacobi-scaled system S K S (S = diag(K)^-1/2):
//   LDLT: SimplicialLDLT (AMD ordering) of S K S + eps I, then iterative refinement on S K S;
//   CG: conjugate gradient, Jacobi preconditioned (the scaling);
//   CGIncompleteCholesky: conjugate gradient preconditioned by IncompleteCholesky(S K S + eps I).
enum class LinearSolver { LDLT, CG, CGIncompleteCholesky };
const char* solver_name(LinearSolver s);

struct LinearProbeOptions {
  LinearSolver solver = LinearSolver::LDLT;
  // Relative regularisation eps of the scaled system: lifts the zero modes that carry no load
  // (twist of a particle between two collinear contacts, counter-rotating "gear" modes);
  // iterative refinement removes its effect on everything else.
  double regularisation = 1e-10;
  double tolerance = 1e-10;  // scaled residual |S (f - K u)| / |S f| to reach
  // Particles unstable on their own, or at negative pivots (LDLT), are removed while they hold
  // at most this fraction of the mean contact force and their removal changes G0 by at most
  // max_unstable_change; beyond, the probe's load drives an instability and it is refused.
  double max_unstable_force_ratio = 1e-2;
  double max_unstable_change = 1e-3;
  // Bytes the solve may allocate; <= 0: what the machine allows (runtime/run/resources.hpp). A solve
  // estimated above it is refused before assembly.
  double memory_limit = 0.0;
};

// Particles that carry load in the linearised probe: recursively drop those with fewer than two
// contacts (walls counted), then every contact cluster that does not touch both walls of some
// axis (repulsive contacts cannot hold a force otherwise). In a periodic cell (image_shift
// given) a cluster carries load when it wraps around the cell on some axis instead: a finite
// cluster of repulsive contacts holds no force. Pure function of the contact graph.
struct LoadNetwork {
  std::vector<std::int32_t> index;  // per particle: index among the kept ones, or -1
  std::int64_t kept = 0;
  std::int64_t removed_few_contacts = 0;  // fewer than two contacts (recursively)
  std::int64_t removed_in_clusters = 0;   // in clusters that span no pair of opposite walls
  std::int64_t removed_unstable = 0;      // excluded by the caller (unstable on their own)
  std::int64_t clusters_removed = 0;
};
// wall_touch: per particle, a bit mask of the walls it touches (bit k: wall k); excluded: per
// particle, removed beforehand (empty: none); image_shift: per pair (i, j), periodic cell only,
// the k with x_j - x_i - k L the touching image (empty: walls).
LoadNetwork load_network(std::int64_t n, const std::vector<std::pair<std::int32_t, std::int32_t>>& pairs,
                         const std::vector<std::uint8_t>& wall_touch,
                         const std::vector<char>& excluded = {},
                         const std::vector<std::array<int, 3>>& image_shift = {});

// The sample's drained elastic response to normal stresses, from the probe's factorisation and
// two more load cases (a lateral stress increment on x, on y, axial strain held): the 3 x 3
// tangent C with d sigma_a = C_ab d eps_b (compression positive; stresses as the probe
// measures them: walls' force over current area, or the cell's contact stress) and what follows
// from its inverse S. Shear of the box itself is not probed (frictionless walls hold no shear).
struct DrainedStiffness {
  std::array<std::array<double, 3>, 3> C{};  // Pa
  // The triaxial probe's G0 with the axial direction along x, y, z (Pa): a unit stress on a,
  // the others held, G0_a = 1 / (2 (S_aa - (S_ba + S_ca) / 2)); G0_axis[2] is G0.
  std::array<double, 3> G0_axis{};
  double bulk_modulus = 0.0;   // Pa, isotropic stress increment: 1 / sum S_ab
  double young_modulus = 0.0;  // Pa, along z with the lateral stresses held: 1 / S_zz
  double poisson_ratio = 0.0;  // along z: -(S_xz + S_yz) / (2 S_zz)
  // Per lateral case: the Love-Weber contact stress increment over the applied one (walls:
  // also the particles' and walls' contact terms), 1 where the system is in equilibrium.
  std::array<double, 2> lateral_contact_stress{};
  double residual = 0.0;  // worst scaled residual of the two lateral cases
  bool valid = false;     // both lateral cases converged
};

struct LinearProbeResult {
  ProbeResult probe;  // same fields and definitions as the dynamic probe (strain_rate 0)
  DrainedStiffness stiffness;
  LinearSolver solver = LinearSolver::LDLT;
  std::int64_t dofs = 0;                 // unknowns of the solved system
  std::int64_t dofs_pinned = 0;          // particle DOFs with no stiffness at all (fixed at 0),
                                         // and in a periodic cell the pinned translation (3)
  LoadNetwork network;
  std::int64_t negative_pivots = -1;     // LDLT: negative entries of D at the end (-1: CG)
  std::int64_t unstable_rounds = 0;      // solves repeated after removing particles at them
  double unstable_change = 0.0;          // relative change of G0 over those rounds
  double unstable_force_ratio = 0.0;     // largest contact force of a particle removed as
                                         // unstable / the mean contact force
  long iterations = 0;                   // refinement steps (LDLT) or CG iterations
  double residual = 0.0;                 // final scaled residual
};

// Throws std::runtime_error (one line) when the system is singular under the probe's load (a
// mechanism: a lateral wall touching no load-bearing particle, axial walls carrying nothing, a
// residual that does not converge) or not a stable equilibrium under the probe's load (an
// unstable particle that holds load, or negative pivots whose removal changes G0). The CG
// solvers do not see the inertia: only LDLT (the default) checks collective stability.
LinearProbeResult linear_probe(Scene& s, const Config& c,
                               const LinearProbeOptions& o = {});

// The linear probe as the probe stage of `tamp run`: one step, the solve (nothing to resume
// inside it; a checkpoint before it redoes it).
class LinearProbeStage : public Stage {
 public:
  explicit LinearProbeStage(const Config& c, const LinearProbeOptions& o = {})
      : Stage(StageKind::Probe, "probe"), c_(c), o_(o) {}
  void begin(Scene&) override {}
  bool step(Scene& s, History& h, Progress& pr) override;
  void io(StateIO&) override {}
  const LinearProbeResult& result() const { return res_; }  // complete once step() returned
  void report(nlohmann::json& summary) const override;  // the probe's fields and linear_*
 private:
  Config c_;  // the sections triaxial_probe() reads
  LinearProbeOptions o_;
  LinearProbeResult res_;
};

// The solver diagnostics as extra summary fields (`linear_*`, docs/manual.md "Summary fields").
nlohmann::json linear_probe_summary(const LinearProbeResult& r);

}  // namespace tamp
