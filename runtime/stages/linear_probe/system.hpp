// The linear probe's parts (linear_probe.hpp is the interface): the contacts and their
// stiffness (contacts.cpp), the system K u = f on the load-bearing network (assemble.cpp), its
// solution (solve.cpp) and the strains and stresses it gives (measure.cpp).
#pragma once
#include <Eigen/Dense>
#include <Eigen/Sparse>
#include <Eigen/SparseCholesky>
#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "runtime/measure/reductions.hpp"
#include "runtime/stages/linear_probe/linear_probe.hpp"

namespace tamp::linear {

using Vec3 = Eigen::Vector3d;
using Mat12 = Eigen::Matrix<double, 12, 12>;
using SpMat = Eigen::SparseMatrix<double>;
using Vec = Eigen::VectorXd;

struct PairContact {
  std::int32_t i, j;
  Vec3 n, l;  // unit normal from i to j; branch x_j - x_i (nearest image), m
  double d, fn, kn, kt, ci, cj;  // m, N, N/m, N/m, lever arms m
  std::array<int, 3> shift;      // periodic image: l = x_j - x_i - shift L
};
struct WallContact {
  std::int32_t i;
  int wall;
  double fn, kw, gap;  // N, N/m, centre-to-wall distance m
};

// Contacts with positive overlap at the current positions and their tangent stiffness.
void gather_contacts(const Scene& s, bool tangential, std::vector<PairContact>& pairs,
                     std::vector<WallContact>& walls);
// The Hessian of one pair contact's energy on (u_i, theta_i, u_j, theta_j).
Mat12 pair_stiffness(const PairContact& c);
// Kept particles unstable on their own, neighbours held fixed (store indices).
std::vector<std::int32_t> unstable_particles(const std::vector<PairContact>& pairs,
                                             const std::vector<WallContact>& walls,
                                             const std::vector<std::int32_t>& idx,
                                             std::int64_t kept, double eps);
const char* wall_name(int w);
double outward(int w);  // d(edge length) / d(wall position)
std::string fmt(double v);

// What one solve needs that does not depend on which particles are kept.
struct ProbeInput {
  const Scene& s;
  const Config& c;  // probe.shear_strain, prepare.confining_stress
  const LinearProbeOptions& o;
  std::vector<PairContact> pairs;
  std::vector<WallContact> walls;
  std::array<double, 3> L{};  // m, box edges
};

// K u = f in the full numbering: 6 DOFs per kept particle (u, theta), then the four lateral
// walls (or the cell's edge strains e_x, e_y, extension positive), as triplets.
struct Assembly {
  std::int64_t np = 0, nfull = 0;  // particle DOFs; all DOFs
  std::array<double, 6> dw{};      // m, the prescribed axial wall moves
  double ez = 0.0;                 // the prescribed cell strain e_z
  std::vector<Eigen::Triplet<double>> trip;
  Vec f;                           // the probe's load
  double ds = 0.0;                 // Pa, the lateral stress increment of the drained cases
  std::array<Vec, 2> f_lateral;    // their loads: ds on the x, on the y walls (cell: edges)
};
// Assembles K u = f on the kept particles (idx: per particle, its index among them, or -1).
Assembly assemble(const ProbeInput& in, const std::vector<std::int32_t>& idx, std::int64_t kept);

// The system on the DOFs that have stiffness (in a cell, less the pinned translation), Jacobi
// scaled: A = S K S with S = diag(K)^-1/2 on them.
struct ScaledSystem {
  std::vector<int> red;  // per full DOF: its reduced index, or -1 (fixed at zero)
  int m = 0;             // reduced DOFs
  std::int64_t dofs_pinned = 0;
  Vec scale;             // S on the reduced DOFs
  SpMat A, A_reg;        // S K S, and S K S + eps I
};
// Throws when a lateral wall (cell: edge strain) has no stiffness (a mechanism). Frees a.trip.
ScaledSystem scale_system(Assembly& a, bool cell, const LinearProbeOptions& o);

// Negative pivots of the LDLT factorisation and where they sit.
struct Inertia {
  std::int64_t negative_pivots = -1;             // -1: CG (no factorisation)
  std::vector<std::int32_t> at_negative_pivots;  // particles (store index)
  bool wall_at_negative_pivot = false;
};

// Solves the scaled system for any load vector (full numbering), with one factorisation (LDLT)
// for every load case.
class ScaledSolver {
 public:
  using Ldlt = Eigen::SimplicialLDLT<SpMat, Eigen::Lower, Eigen::AMDOrdering<int>>;
  ScaledSolver(const ScaledSystem& sys, std::int64_t nfull, const LinearProbeOptions& o);
  ~ScaledSolver();
  // LDLT's negative pivots, mapped to particles through idx (np: the particle DOFs).
  Inertia inertia(const std::vector<std::int32_t>& idx, std::int64_t kept, std::int64_t np) const;
  // The scaled solution and its scaled residual vector; adds the iterations, sets the scaled
  // residual norm.
  std::pair<Vec, Vec> solve(const Vec& f_full, long& iterations, double& residual) const;
 private:
  const ScaledSystem& sys_;
  std::int64_t nfull_;
  const LinearProbeOptions& o_;
  std::unique_ptr<Ldlt> ldlt_;
};

// Throws (naming the worst DOF) unless the probe's scaled residual is within the tolerance.
void require_converged(const ProbeInput& in, const ScaledSystem& sys,
                       const std::vector<std::int32_t>& idx, std::int64_t np, const Vec& r,
                       double residual, long iterations);

// Strains and stresses of one solution as triaxial_probe() measures them.
struct Response {
  std::array<double, 3> eps{};  // compression positive
  double dsig_z = 0.0;          // Pa, axial wall stress (cell: contact stress)
  std::array<double, 3> dlw{};  // Pa, Love-Weber normal stresses
};
class ResponseMeasure {
 public:
  ResponseMeasure(const ProbeInput& in, const Assembly& a, const ScaledSystem& sys,
                  const std::vector<std::int32_t>& idx);
  // ys: a scaled solution; dw_case and ez_case: its prescribed axial wall moves and cell strain.
  Response operator()(const Vec& ys, std::array<double, 6> dw_case, double ez_case) const;
 private:
  const ProbeInput& in_;
  const ScaledSystem& sys_;
  const std::vector<std::int32_t>& idx_;
  std::int64_t np_, nfull_;
  std::array<double, 6> F0_;  // N, the walls' forces at the prepared state
  Mat3 lw0_;                  // Pa, its Love-Weber stress (walls included)
};

struct Solution {
  ProbeResult probe;
  DrainedStiffness stiffness;
  std::int64_t dofs = 0, dofs_pinned = 0;
  Inertia inertia;
  long iterations = 0;
  double residual = 0.0;
};
// The probe's result from its solution ax (scaled factor k = shear_strain / gamma).
ProbeResult probe_result(const Response& ax, double shear_strain);
// The drained stiffness from the probe's response and the two lateral cases.
DrainedStiffness drained_stiffness(const Response& ax, const Assembly& a,
                                   const ScaledSolver& solver, const ResponseMeasure& measure,
                                   double tolerance);

}  // namespace tamp::linear
