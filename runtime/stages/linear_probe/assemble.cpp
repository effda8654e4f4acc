#include "runtime/stages/linear_probe/system.hpp"

#include <cmath>
#include <stdexcept>
#include <string>

namespace tamp::linear {

namespace {
// The pair contacts' stiffness; in a periodic cell also their coupling to the edge strains.
void assemble_pairs(const ProbeInput& in, const std::vector<std::int32_t>& idx, bool cell,
                    Assembly& A) {
  for (const auto& c : in.pairs) {
    if (idx[c.i] < 0 || idx[c.j] < 0) continue;
    const Mat12 K = pair_stiffness(c);
    const int base[2] = {6 * idx[c.i], 6 * idx[c.j]};
    for (int a = 0; a < 12; ++a)
      for (int b = 0; b < 12; ++b)
        if (K(a, b) != 0.0)
          A.trip.emplace_back(base[a / 6] + a % 6, base[b / 6] + b % 6, K(a, b));
    if (!cell) continue;
    // The cell's strain adds diag(l) e to du = u_j - u_i: the column of e_a is the u_j column
    // a times l_a (K C), and the e-e block is C^T K C.
    const Eigen::Matrix<double, 12, 3> KC = K.middleCols<3>(6) * c.l.asDiagonal();
    const Eigen::Matrix3d CKC = c.l.asDiagonal() * KC.middleRows<3>(6);
    for (int a = 0; a < 12; ++a) {
      const int row = base[a / 6] + a % 6;
      for (int e = 0; e < 2; ++e)
        if (KC(a, e) != 0.0) {
          A.trip.emplace_back(row, static_cast<int>(A.np) + e, KC(a, e));
          A.trip.emplace_back(static_cast<int>(A.np) + e, row, KC(a, e));
        }
      A.f[row] -= KC(a, 2) * A.ez;
    }
    for (int e = 0; e < 2; ++e) {
      for (int g = 0; g < 2; ++g)
        A.trip.emplace_back(static_cast<int>(A.np) + e, static_cast<int>(A.np) + g, CKC(e, g));
      A.f[A.np + e] -= CKC(e, 2) * A.ez;
    }
  }
}

// Wall springs: the overlap is r - s (x_a - w), so K = kw [1 -1; -1 1] on (u_a, w).
void assemble_walls(const ProbeInput& in, const std::vector<std::int32_t>& idx, Assembly& A) {
  for (const auto& c : in.walls) {
    if (idx[c.i] < 0) continue;
    const int u = 6 * idx[c.i] + c.wall / 2;
    A.trip.emplace_back(u, u, c.kw);
    if (c.wall < 4) {
      const int w = static_cast<int>(A.np) + c.wall;
      A.trip.emplace_back(u, w, -c.kw);
      A.trip.emplace_back(w, u, -c.kw);
      A.trip.emplace_back(w, w, c.kw);
    } else {
      A.f[u] += c.kw * A.dw[c.wall];
    }
  }
}

// Lateral walls at constant stress over the current area: the load potential sigma0 V,
// V = Lx Ly Lz, with d2V / dw_a dw_b = s_a s_b L_c for walls of different axes a, b, c.
// Cell: V = V0 (1 + e_x)(1 + e_y)(1 + e_z), d2V / de_a de_b = V0 for a != b.
void assemble_load_potential(const ProbeInput& in, bool cell, Assembly& A) {
  const double sigma0 = in.c.prepare.confining_stress;
  const auto& L = in.L;
  if (cell) {
    const double h = sigma0 * L[0] * L[1] * L[2];
    A.trip.emplace_back(static_cast<int>(A.np), static_cast<int>(A.np) + 1, h);
    A.trip.emplace_back(static_cast<int>(A.np) + 1, static_cast<int>(A.np), h);
    A.f[A.np] -= h * A.ez;
    A.f[A.np + 1] -= h * A.ez;
  }
  for (int a = 0; a < 4 && !cell; ++a)
    for (int b = 0; b < 6; ++b) {
      if (a / 2 == b / 2) continue;
      const double h = sigma0 * outward(a) * outward(b) * L[3 - a / 2 - b / 2];
      if (b < 4) A.trip.emplace_back(static_cast<int>(A.np) + a, static_cast<int>(A.np) + b, h);
      else A.f[A.np + a] -= h * A.dw[b];
    }
}
}  // namespace

Assembly assemble(const ProbeInput& in, const std::vector<std::int32_t>& idx, std::int64_t kept) {
  const double strain = in.c.probe.shear_strain;
  const auto& L = in.L;
  const bool cell = in.s.periodic_cell();
  Assembly A;
  A.np = 6 * kept;
  A.nfull = A.np + (cell ? 2 : 4);
  // Axial walls prescribed: the lower moves up, the upper down, d_eps1 = shear_strain; the
  // cell's edge strain e_z likewise.
  A.dw[4] = 0.5 * strain * L[2];
  A.dw[5] = -0.5 * strain * L[2];
  A.ez = -strain;
  A.trip.reserve(in.pairs.size() * (cell ? 196 : 144) + in.walls.size() * 4 + 16);
  A.f = Vec::Zero(A.nfull);
  assemble_pairs(in, idx, cell, A);
  assemble_walls(in, idx, A);
  assemble_load_potential(in, cell, A);

  // The drained stiffness's two other load cases, on the same matrix: a lateral stress
  // increment ds on the x or the y walls (cell: edges) with the axial walls (e_z) fixed. Its
  // work ds A_x dL_x gives the x walls the generalised force -ds s_w A_x; the cell's edge
  // strain e_x the force -ds V.
  A.ds = in.c.prepare.confining_stress * strain;
  const double ds = A.ds;
  A.f_lateral = {Vec::Zero(A.nfull), Vec::Zero(A.nfull)};
  for (int a = 0; a < 2; ++a) {
    if (cell) {
      A.f_lateral[a][A.np + a] = -ds * L[0] * L[1] * L[2];
    } else {
      const double area = L[0] * L[1] * L[2] / L[a];
      for (int w = 2 * a; w < 2 * a + 2; ++w)
        A.f_lateral[a][A.np + w] = -ds * outward(w) * area;
    }
  }
  return A;
}

ScaledSystem scale_system(Assembly& full, bool cell, const LinearProbeOptions& o) {
  const std::int64_t np = full.np, nfull = full.nfull;
  auto& trip = full.trip;
  ScaledSystem sys;
  // Particle DOFs with no stiffness at all decouple and carry nothing: fixed at zero.
  Vec diag = Vec::Zero(nfull);
  for (const auto& t : trip)
    if (t.row() == t.col()) diag[t.row()] += t.value();
  for (int w = 0; w < nfull - np; ++w)
    if (diag[np + w] <= 0.0)
      throw std::runtime_error(
          cell ? std::string("linear probe: the load-bearing network gives the periodic cell no "
                             "stiffness along ") + "xy"[w] + ": it cannot hold the confining "
                             "stress (a mechanism)"
               : std::string("linear probe: lateral wall ") + wall_name(w) +
                     " touches no load-bearing particle: it cannot hold the confining stress "
                     "(a mechanism)");
  // Periodic cell: the translation of the first kept particle is pinned, which removes the
  // rigid-body translation (a zero mode the load does not excite) from the system.
  std::vector<int>& red = sys.red;
  red.assign(static_cast<std::size_t>(nfull), -1);
  int m = 0;
  for (std::int64_t k = 0; k < nfull; ++k)
    if (diag[k] != 0.0 && !(cell && k < 3)) red[k] = m++;
    else ++sys.dofs_pinned;
  sys.m = m;
  // Jacobi scaling S = diag(K)^-1/2 makes the units of forces and torques comparable.
  Vec& scale = sys.scale;
  scale.resize(m);
  for (std::int64_t k = 0; k < nfull; ++k)
    if (red[k] >= 0) scale[red[k]] = 1.0 / std::sqrt(std::fabs(diag[k]));
  SpMat& A = sys.A;
  A.resize(m, m);
  {
    std::vector<Eigen::Triplet<double>> scaled;
    scaled.reserve(trip.size());
    for (const auto& t : trip) {
      const int r = red[t.row()], c = red[t.col()];
      if (r >= 0 && c >= 0) scaled.emplace_back(r, c, t.value() * scale[r] * scale[c]);
    }
    std::vector<Eigen::Triplet<double>>().swap(trip);
    A.setFromTriplets(scaled.begin(), scaled.end());
  }
  SpMat I(m, m);
  I.setIdentity();
  sys.A_reg = A + o.regularisation * I;
  return sys;
}

}  // namespace tamp::linear
