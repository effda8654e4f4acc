#include "runtime/stages/linear_probe/system.hpp"

#include <Eigen/IterativeLinearSolvers>
#include <algorithm>
#include <stdexcept>
#include <string>

namespace tamp::linear {

ScaledSolver::ScaledSolver(const ScaledSystem& sys, std::int64_t nfull,
                           const LinearProbeOptions& o)
    : sys_(sys), nfull_(nfull), o_(o) {
  if (o.solver != LinearSolver::LDLT) return;
  ldlt_ = std::make_unique<Ldlt>(sys.A_reg);
  if (ldlt_->info() != Eigen::Success)
    throw std::runtime_error("linear probe: LDLT factorisation failed (zero pivot)");
}

ScaledSolver::~ScaledSolver() = default;

Inertia ScaledSolver::inertia(const std::vector<std::int32_t>& idx, std::int64_t kept,
                              std::int64_t np) const {
  Inertia in;
  if (!ldlt_) return in;
  const std::vector<int>& red = sys_.red;
  const int m = sys_.m;
  // Inertia: each negative pivot is an unstable direction; note where it sits.
  const auto& D = ldlt_->vectorD();
  in.negative_pivots = (D.array() < 0.0).count();
  if (in.negative_pivots == 0) return in;
  std::vector<int> dof_of(static_cast<std::size_t>(m));
  for (std::int64_t k = 0; k < nfull_; ++k)
    if (red[k] >= 0) dof_of[red[k]] = static_cast<int>(k);
  std::vector<std::int32_t> particle_of(static_cast<std::size_t>(kept));
  for (std::size_t i = 0; i < idx.size(); ++i)
    if (idx[i] >= 0) particle_of[idx[i]] = static_cast<std::int32_t>(i);
  const auto& perm = ldlt_->permutationPinv().indices();  // factor position -> row
  for (int k = 0; k < m; ++k) {
    if (D[k] >= 0.0) continue;
    const int dof = dof_of[perm[k]];
    if (dof >= np) in.wall_at_negative_pivot = true;
    else in.at_negative_pivots.push_back(particle_of[dof / 6]);
  }
  return in;
}

std::pair<Vec, Vec> ScaledSolver::solve(const Vec& f_full, long& iterations,
                                        double& residual) const {
  const std::vector<int>& red = sys_.red;
  const int m = sys_.m;
  const SpMat& A = sys_.A;
  const LinearProbeOptions& o = o_;
  Vec b(m);
  for (std::int64_t k = 0; k < nfull_; ++k)
    if (red[k] >= 0) b[red[k]] = f_full[k];
  b = b.cwiseProduct(sys_.scale);
  const double bnorm = b.norm();
  Vec y = Vec::Zero(m);
  if (ldlt_) {
    // Refinement against the unregularised matrix: each step shrinks the regularisation's
    // bias on a mode of stiffness lambda by eps / (lambda + eps); zero modes are never excited.
    Vec r = b;
    double prev = bnorm;
    for (int it = 0; it < 100; ++it) {
      y += ldlt_->solve(r);
      r = b - A * y;
      ++iterations;
      const double rn = r.norm();
      if (rn <= o.tolerance * bnorm || rn > 0.9 * prev) break;
      prev = rn;
    }
  } else {
    auto run_cg = [&](auto& cg) {
      cg.setTolerance(o.tolerance);
      cg.setMaxIterations(std::max(1000, 10 * m));
      y = cg.solve(b);
      iterations += cg.iterations();
    };
    if (o.solver == LinearSolver::CG) {
      Eigen::ConjugateGradient<SpMat, Eigen::Lower | Eigen::Upper> cg(A);
      run_cg(cg);
    } else {
      Eigen::ConjugateGradient<SpMat, Eigen::Lower | Eigen::Upper,
                               Eigen::IncompleteCholesky<double, Eigen::Lower, Eigen::AMDOrdering<int>>>
          cg;
      cg.compute(A);
      cg.preconditioner().compute(sys_.A_reg);  // the zero modes leave A only semi-definite
      run_cg(cg);
    }
  }
  const Vec r = b - A * y;
  residual = bnorm > 0 ? r.norm() / bnorm : 0.0;
  return std::make_pair(y, r);
}

void require_converged(const ProbeInput& in, const ScaledSystem& sys,
                       const std::vector<std::int32_t>& idx, std::int64_t np, const Vec& r,
                       double residual, long iterations) {
  if (residual <= std::max(1e-6, 10.0 * in.o.tolerance)) return;
  const bool cell = in.s.periodic_cell();
  Eigen::Index worst = 0;
  r.cwiseAbs().maxCoeff(&worst);
  std::string where;
  for (std::int64_t k = 0; k < static_cast<std::int64_t>(sys.red.size()); ++k)
    if (sys.red[k] == worst) {
      if (k >= np)
        where = cell ? std::string("cell strain e_") + "xy"[k - np]
                     : std::string("wall ") + wall_name(static_cast<int>(k - np));
      for (std::size_t i = 0; i < idx.size() && where.empty(); ++i)
        if (idx[i] == k / 6) where = "particle " + std::to_string(in.s.ps.id[i]);
    }
  throw std::runtime_error("linear probe: the stiffness matrix is singular under the probe's "
                           "load (a mechanism): scaled residual " + fmt(residual) +
                           " after " + std::to_string(iterations) + " " +
                           solver_name(in.o.solver) + " iterations, largest at " + where);
}

}  // namespace tamp::linear
