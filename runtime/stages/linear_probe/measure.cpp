#include "runtime/stages/linear_probe/system.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace tamp::linear {

ResponseMeasure::ResponseMeasure(const ProbeInput& in, const Assembly& a, const ScaledSystem& sys,
                                 const std::vector<std::int32_t>& idx)
    : in_(in),
      sys_(sys),
      idx_(idx),
      np_(a.np),
      nfull_(a.nfull),
      F0_(wall_forces_total(in.s)),
      lw0_(love_weber_stress(in.s, true)) {}

Response ResponseMeasure::operator()(const Vec& ys, std::array<double, 6> dw_case,
                                     double ez_case) const {
  const ProbeInput& in = in_;
  const std::vector<std::int32_t>& idx = idx_;
  const std::vector<int>& red = sys_.red;
  const Vec& scale = sys_.scale;
  const std::int64_t np = np_;
  const auto& L = in.L;
  const bool cell = in.s.periodic_cell();
  Vec u = Vec::Zero(nfull_);
  for (std::int64_t k = 0; k < nfull_; ++k)
    if (red[k] >= 0) u[k] = ys[red[k]] * scale[red[k]];
  auto trans = [&](std::int32_t i) { return Vec3(u.segment<3>(6 * idx[i])); };
  auto rot = [&](std::int32_t i) { return Vec3(u.segment<3>(6 * idx[i] + 3)); };
  Response out;
  std::array<double, 3> dL{};
  const Vec3 e_cell = cell ? Vec3(u[np], u[np + 1], ez_case) : Vec3::Zero();
  if (!cell) for (int w = 0; w < 4; ++w) dw_case[w] = u[np + w];
  for (int a = 0; a < 3; ++a) {
    dL[a] = cell ? e_cell[a] * L[a] : dw_case[2 * a + 1] - dw_case[2 * a];
    out.eps[a] = -dL[a] / L[a];
  }
  // Axial wall stress: force over current area, d(F / A) = dF / A - F dA / A^2.
  std::array<double, 6> dF{};
  std::array<double, 3> lw_walls{};  // increments of the walls' terms (fn x gap), Love-Weber
  for (const auto& c : in.walls) {
    if (idx[c.i] < 0) continue;
    const int a = c.wall / 2;
    const double dgap = -outward(c.wall) * (u[6 * idx[c.i] + a] - dw_case[c.wall]);
    dF[c.wall] -= c.kw * dgap;
    lw_walls[a] += -c.kw * dgap * c.gap + c.fn * dgap;
  }
  const double Az = L[0] * L[1], dAz = dL[0] * L[1] + L[0] * dL[1];
  for (int w = 4; w < 6; ++w) out.dsig_z += 0.5 * (dF[w] / Az - F0_[w] * dAz / (Az * Az));
  // Love-Weber: d[(1/V) sum f_j,a l_a], f_j = fn n - Ft the force on j (Ft starts at 0).
  std::array<double, 3> lw_pairs{};
  for (const auto& c : in.pairs) {
    if (idx[c.i] < 0 || idx[c.j] < 0) continue;
    const Vec3 du = trans(c.j) - trans(c.i) + c.l.cwiseProduct(e_cell),
               du_t = du - c.n * c.n.dot(du);
    const Vec3 g = du_t + c.n.cross(c.ci * rot(c.i) + c.cj * rot(c.j));
    const Vec3 df_i = c.kn * c.n.dot(du) * c.n - (c.fn / c.d) * du_t + c.kt * g;
    for (int a = 0; a < 3; ++a) lw_pairs[a] += -df_i[a] * c.l[a] + c.fn * c.n[a] * du[a];
  }
  const double V = L[0] * L[1] * L[2], dV_over_V = -(out.eps[0] + out.eps[1] + out.eps[2]);
  for (int a = 0; a < 3; ++a)
    out.dlw[a] = (lw_pairs[a] + lw_walls[a]) / V - lw0_[a][a] * dV_over_V;
  if (cell) out.dsig_z = out.dlw[2];  // the cell's only stress is the contact stress
  return out;
}

ProbeResult probe_result(const Response& ax, double shear_strain) {
  ProbeResult pr;
  const auto& eps = ax.eps;
  const double gamma = eps[2] - 0.5 * (eps[0] + eps[1]);
  if (!(std::fabs(gamma) > 0.0) || !std::isfinite(gamma))
    throw std::runtime_error("linear probe: the solved shear strain is " + fmt(gamma));
  const double k = shear_strain / gamma;  // the response at gamma = shear_strain
  pr.d_eps1 = k * eps[2], pr.d_eps2 = k * eps[0], pr.d_eps3 = k * eps[1];
  pr.gamma = shear_strain;
  pr.d_sigma1 = k * ax.dsig_z;
  pr.G0 = ax.dsig_z / (2.0 * gamma);
  pr.G0_contact = ax.dlw[2] / (2.0 * gamma);
  return pr;
}

// Each case gives a strain vector and the stress vector that went with it (lateral stresses as
// loaded: the walls or edges hold them exactly), so the three give C = Sigma E^-1 and the
// compliance S = E Sigma^-1.
DrainedStiffness drained_stiffness(const Response& ax, const Assembly& full,
                                   const ScaledSolver& solver, const ResponseMeasure& measure,
                                   double tolerance) {
  DrainedStiffness K;
  const auto& eps = ax.eps;
  const double ds = full.ds;
  Eigen::Matrix3d E, Sig;
  E.col(0) = Vec3(eps[0], eps[1], eps[2]);
  Sig.col(0) = Vec3(0.0, 0.0, ax.dsig_z);
  double worst = 0.0;
  for (int a = 0; a < 2; ++a) {
    long iterations = 0;
    double residual = 0.0;
    const Vec ya = solver.solve(full.f_lateral[a], iterations, residual).first;
    worst = std::max(worst, residual);
    const Response la = measure(ya, {}, 0.0);
    E.col(1 + a) = Vec3(la.eps[0], la.eps[1], la.eps[2]);
    Sig.col(1 + a) = Vec3(a == 0 ? ds : 0.0, a == 1 ? ds : 0.0, la.dsig_z);
    K.lateral_contact_stress[a] = la.dlw[a] / ds;
  }
  K.residual = worst;
  K.valid = worst <= std::max(1e-6, 10.0 * tolerance);
  const Eigen::Matrix3d C = Sig * E.inverse(), S = E * Sig.inverse();
  for (int a = 0; a < 3; ++a)
    for (int b = 0; b < 3; ++b) K.C[a][b] = C(a, b);
  for (int a = 0; a < 3; ++a) {
    // The triaxial probe along axis a: unit stress increment on a, the others held.
    const int b = (a + 1) % 3, c = (a + 2) % 3;
    K.G0_axis[a] = 1.0 / (2.0 * (S(a, a) - 0.5 * (S(b, a) + S(c, a))));
  }
  K.bulk_modulus = 1.0 / S.sum();
  K.young_modulus = 1.0 / S(2, 2);
  K.poisson_ratio = -0.5 * (S(0, 2) + S(1, 2)) / S(2, 2);
  return K;
}

}  // namespace tamp::linear
