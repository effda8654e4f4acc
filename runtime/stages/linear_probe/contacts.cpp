#include "runtime/stages/linear_probe/system.hpp"

#include <cmath>
#include <sstream>

namespace tamp::linear {

// Contacts with positive overlap at the current positions and their tangent stiffness.
void gather_contacts(const Scene& s, bool tangential, std::vector<PairContact>& pairs,
                     std::vector<WallContact>& walls) {
  const ParticleStore& ps = s.ps;
  const MinImage box(s.domain);
  for (std::int64_t p = 0; p < s.list.size(); ++p) {
    const std::int32_t i = s.list.pair_i[p], j = s.list.pair_j[p];
    const Vec3 raw(ps.x[j] - ps.x[i], ps.y[j] - ps.y[i], ps.z[j] - ps.z[i]);
    const Vec3 l(min_image(raw.x(), box.lx, box.px), min_image(raw.y(), box.ly, box.py),
                 min_image(raw.z(), box.lz, box.pz));
    const double d = l.norm(), ov = ps.radius[i] + ps.radius[j] - d;
    if (ov <= 0.0) continue;
    const double reff = effective_radius(ps.radius[i], ps.radius[j]);
    std::array<int, 3> shift{};
    for (int a = 0; a < 3; ++a)
      if (s.domain.periodic[a])
        shift[a] = static_cast<int>(std::lround((raw[a] - l[a]) / s.domain.length[a]));
    pairs.push_back({i, j, l / d, l, d, hertz_normal_force(s.material, reff, ov),
                     hertz_normal_stiffness(s.material, reff, ov),
                     tangential ? mindlin_tangential_stiffness(s.material, reff, ov) : 0.0,
                     ps.radius[i] - 0.5 * ov, ps.radius[j] - 0.5 * ov, shift});
  }
  for (std::size_t c = 0; c < s.wall_cand.size(); ++c) {
    const std::int32_t i = s.wall_cand[c];
    for (int w = 0; w < 6; ++w) {
      const double gap = s.wall_gap[6 * c + w], ov = ps.radius[i] - gap;
      if (ov > 0.0)
        walls.push_back({i, w, hertz_normal_force(s.material, ps.radius[i], ov),
                         hertz_normal_stiffness(s.material, ps.radius[i], ov), gap});
    }
  }
}

Eigen::Matrix3d cross_matrix(const Vec3& v) {  // cross_matrix(v) a = v x a
  Eigen::Matrix3d m;
  m << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return m;
}

// The generalised displacements of one pair, q = (u_i, theta_i, u_j, theta_j), give
//   normal N q = n . du,  tangential T q = P du + n x (c_i theta_i + c_j theta_j),  Q q = P du
// with du = u_j - u_i, P = I - n n^T (the kernel's relative contact-point displacement), and
//   K_c = kn N^T N + kt T^T T - (fn / d) Q^T Q,
// the Hessian of the contact's energy: the last term is the normal force turning with the
// branch, which softens under compression.
Mat12 pair_stiffness(const PairContact& c) {
  const Eigen::Matrix3d P = Eigen::Matrix3d::Identity() - c.n * c.n.transpose();
  const Eigen::Matrix3d X = cross_matrix(c.n);
  Eigen::Matrix<double, 1, 12> N;
  Eigen::Matrix<double, 3, 12> T, Q;
  N << -c.n.transpose(), Eigen::RowVector3d::Zero(), c.n.transpose(), Eigen::RowVector3d::Zero();
  T << -P, c.ci * X, P, c.cj * X;
  Q << -P, Eigen::Matrix3d::Zero(), P, Eigen::Matrix3d::Zero();
  return c.kn * N.transpose() * N + c.kt * T.transpose() * T - (c.fn / c.d) * Q.transpose() * Q;
}

// Kept particles unstable on their own, neighbours held fixed: their 6 x 6 block scaled by its
// diagonal has an eigenvalue below -eps (the geometric term outweighs the springs, as for a
// sphere between a flat frictionless wall and one sphere, or between two spheres at an angle).
// In equilibrium such a particle holds only a vanishing force.
std::vector<std::int32_t> unstable_particles(const std::vector<PairContact>& pairs,
                                             const std::vector<WallContact>& walls,
                                             const std::vector<std::int32_t>& idx,
                                             std::int64_t kept, double eps) {
  using Mat6 = Eigen::Matrix<double, 6, 6>;
  std::vector<Mat6> block(static_cast<std::size_t>(kept), Mat6::Zero());
  for (const auto& c : pairs) {
    if (idx[c.i] < 0 || idx[c.j] < 0) continue;
    const Mat12 K = pair_stiffness(c);
    block[idx[c.i]] += K.topLeftCorner<6, 6>();
    block[idx[c.j]] += K.bottomRightCorner<6, 6>();
  }
  for (const auto& c : walls)
    if (idx[c.i] >= 0) block[idx[c.i]](c.wall / 2, c.wall / 2) += c.kw;
  std::vector<std::int32_t> out;
  for (std::size_t i = 0; i < idx.size(); ++i) {
    if (idx[i] < 0) continue;
    const Mat6& K = block[idx[i]];
    Eigen::Matrix<double, 6, 1> sc;
    for (int a = 0; a < 6; ++a) sc[a] = K(a, a) != 0.0 ? 1.0 / std::sqrt(std::fabs(K(a, a))) : 1.0;
    const Mat6 B = sc.asDiagonal() * K * sc.asDiagonal();
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 6, 6>> es(B, Eigen::EigenvaluesOnly);
    if (es.eigenvalues()[0] < -eps) out.push_back(static_cast<std::int32_t>(i));
  }
  return out;
}

const char* wall_name(int w) {
  static const char* names[6] = {"x_lo", "x_hi", "y_lo", "y_hi", "z_lo", "z_hi"};
  return names[w];
}
double outward(int w) { return w % 2 == 0 ? -1.0 : 1.0; }  // d(edge length) / d(wall position)

std::string fmt(double v) {
  std::ostringstream o;
  o << v;
  return o.str();
}

}  // namespace tamp::linear
