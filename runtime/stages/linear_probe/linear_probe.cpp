#include "runtime/stages/linear_probe/linear_probe.hpp"

#include <Eigen/Dense>
#include <Eigen/IterativeLinearSolvers>
#include <Eigen/Sparse>
#include <Eigen/SparseCholesky>
#include <algorithm>
#include <array>
#include <bit>
#include <chrono>
#include <cmath>
#include <memory>
#include <numeric>
#include <sstream>
#include <stdexcept>

#include "runtime/measure/measure.hpp"
#include "runtime/run/resources.hpp"

namespace tamp {

const char* solver_name(LinearSolver s) {
  switch (s) {
    case LinearSolver::LDLT: return "ldlt";
    case LinearSolver::CG: return "cg";
    case LinearSolver::CGIncompleteCholesky: return "cg_ichol";
  }
  return "?";
}

namespace {
// Periodic cell: per particle, whether its contact cluster (active particles) wraps around the
// cell. A breadth-first walk gives each particle the image it is reached in (a contact (i, j)
// with shift k puts j in image img_i - k); reaching a particle again in another image closes a
// loop around the cell.
std::vector<char> wrapping_clusters(std::int64_t n,
                                    const std::vector<std::pair<std::int32_t, std::int32_t>>& pairs,
                                    const std::vector<std::array<int, 3>>& shift,
                                    const std::vector<char>& active) {
  std::vector<std::int64_t> start(static_cast<std::size_t>(n + 1), 0);
  for (auto [i, j] : pairs)
    if (active[i] && active[j]) ++start[i + 1], ++start[j + 1];
  for (std::int64_t i = 0; i < n; ++i) start[i + 1] += start[i];
  struct Edge {
    std::int32_t to;
    std::array<int, 3> step;  // image of `to` minus the image of the particle it is listed at
  };
  std::vector<Edge> adj(static_cast<std::size_t>(start[n]));
  std::vector<std::int64_t> fill(start.begin(), start.end() - 1);
  for (std::size_t c = 0; c < pairs.size(); ++c) {
    const auto [i, j] = pairs[c];
    if (!active[i] || !active[j]) continue;
    const std::array<int, 3>& k = shift[c];
    adj[fill[i]++] = {j, {-k[0], -k[1], -k[2]}};
    adj[fill[j]++] = {i, k};
  }
  std::vector<std::array<int, 3>> img(static_cast<std::size_t>(n));
  std::vector<std::int32_t> cluster(static_cast<std::size_t>(n), -1), queue;
  std::vector<char> wraps_cluster, out(static_cast<std::size_t>(n), 0);
  for (std::int32_t seed = 0; seed < n; ++seed) {
    if (!active[seed] || cluster[seed] >= 0) continue;
    const auto id = static_cast<std::int32_t>(wraps_cluster.size());
    wraps_cluster.push_back(0);
    cluster[seed] = id;
    img[seed] = {0, 0, 0};
    queue.assign(1, seed);
    for (std::size_t q = 0; q < queue.size(); ++q) {
      const std::int32_t a = queue[q];
      for (std::int64_t e = start[a]; e < start[a + 1]; ++e) {
        const Edge& ed = adj[e];
        const std::array<int, 3> want = {img[a][0] + ed.step[0], img[a][1] + ed.step[1],
                                         img[a][2] + ed.step[2]};
        if (cluster[ed.to] < 0) {
          cluster[ed.to] = id, img[ed.to] = want, queue.push_back(ed.to);
        } else if (img[ed.to] != want) {
          wraps_cluster[id] = 1;
        }
      }
    }
  }
  for (std::int64_t i = 0; i < n; ++i)
    if (active[i]) out[i] = wraps_cluster[cluster[i]];
  return out;
}
}  // namespace

LoadNetwork load_network(std::int64_t n,
                         const std::vector<std::pair<std::int32_t, std::int32_t>>& pairs,
                         const std::vector<std::uint8_t>& wall_touch,
                         const std::vector<char>& excluded,
                         const std::vector<std::array<int, 3>>& image_shift) {
  LoadNetwork net;
  std::vector<char> active(static_cast<std::size_t>(n), 1);
  for (std::size_t i = 0; i < excluded.size(); ++i)
    if (excluded[i]) active[i] = 0, ++net.removed_unstable;
  // A particle with one contact cannot be in equilibrium under a non-zero force: it carries
  // none, and its free rolling about that contact would make K indefinite (geometric term).
  for (bool changed = true; changed;) {
    changed = false;
    std::vector<int> z(static_cast<std::size_t>(n), 0);
    for (std::int64_t i = 0; i < n; ++i) z[i] = std::popcount(static_cast<unsigned>(wall_touch[i]));
    for (auto [i, j] : pairs)
      if (active[i] && active[j]) ++z[i], ++z[j];
    for (std::int64_t i = 0; i < n; ++i)
      if (active[i] && z[i] < 2) active[i] = 0, changed = true, ++net.removed_few_contacts;
  }
  // Clusters (union-find over contacts of active particles). Wall forces push inwards along
  // the axes, so they balance only on a cluster touching both walls of an axis; an isolated
  // cluster of repulsive contacts holds no force at all (virial).
  std::vector<std::int32_t> root(static_cast<std::size_t>(n));
  std::iota(root.begin(), root.end(), 0);
  auto find = [&](std::int32_t a) {
    while (root[a] != a) a = root[a] = root[root[a]];
    return a;
  };
  for (auto [i, j] : pairs)
    if (active[i] && active[j]) root[find(i)] = find(j);
  std::vector<std::uint8_t> touch(static_cast<std::size_t>(n), 0);
  std::vector<std::int64_t> members(static_cast<std::size_t>(n), 0);
  for (std::int32_t i = 0; i < n; ++i)
    if (active[i]) touch[find(i)] |= wall_touch[i], ++members[find(i)];
  auto spans = [](std::uint8_t m) { return (m & 3) == 3 || (m & 12) == 12 || (m & 48) == 48; };
  std::vector<char> carries(static_cast<std::size_t>(n), 0);
  if (image_shift.empty()) {
    for (std::int32_t i = 0; i < n; ++i) carries[i] = active[i] && spans(touch[find(i)]);
  } else {
    carries = wrapping_clusters(n, pairs, image_shift, active);
  }
  for (std::int32_t i = 0; i < n; ++i)
    if (active[i] && find(i) == i && !carries[i])
      ++net.clusters_removed, net.removed_in_clusters += members[i];
  net.index.assign(static_cast<std::size_t>(n), -1);
  for (std::int32_t i = 0; i < n; ++i)
    if (carries[i]) net.index[i] = static_cast<std::int32_t>(net.kept++);
  return net;
}

namespace {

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

// What one solve needs that does not depend on which particles are kept.
struct ProbeInput {
  const Scene& s;
  const ProbeSettings& p;
  const LinearProbeOptions& o;
  std::vector<PairContact> pairs;
  std::vector<WallContact> walls;
  std::array<double, 3> L{};  // m, box edges
};

struct Solution {
  ProbeResult probe;
  DrainedStiffness stiffness;
  std::int64_t dofs = 0, dofs_pinned = 0, negative_pivots = -1;
  long iterations = 0;
  double residual = 0.0;
  std::vector<std::int32_t> at_negative_pivots;  // particles (store index), LDLT
  bool wall_at_negative_pivot = false;
};

// Assembles K u = f on the kept particles and the lateral walls (periodic cell: its strains
// e_x, e_y), solves it and measures the probe's strains and stresses with triaxial_probe()'s
// definitions.
Solution solve(const ProbeInput& in, const std::vector<std::int32_t>& idx, std::int64_t kept) {
  const Scene& s = in.s;
  const ProbeSettings& p = in.p;
  const LinearProbeOptions& o = in.o;
  const auto& L = in.L;
  const bool cell = s.periodic_cell();
  Solution sol;
  // Full DOF numbering: 6 per kept particle (u, theta), then the four lateral walls (or the
  // cell's edge strains e_x, e_y, extension positive).
  const std::int64_t np = 6 * kept, nfull = np + (cell ? 2 : 4);
  // Axial walls prescribed: the lower moves up, the upper down, d_eps1 = shear_strain; the
  // cell's edge strain e_z likewise.
  std::array<double, 6> dw{};
  dw[4] = 0.5 * p.shear_strain * L[2];
  dw[5] = -0.5 * p.shear_strain * L[2];
  const double ez = -p.shear_strain;
  std::vector<Eigen::Triplet<double>> trip;
  trip.reserve(in.pairs.size() * (cell ? 196 : 144) + in.walls.size() * 4 + 16);
  Vec f = Vec::Zero(nfull);
  for (const auto& c : in.pairs) {
    if (idx[c.i] < 0 || idx[c.j] < 0) continue;
    const Mat12 K = pair_stiffness(c);
    const int base[2] = {6 * idx[c.i], 6 * idx[c.j]};
    for (int a = 0; a < 12; ++a)
      for (int b = 0; b < 12; ++b)
        if (K(a, b) != 0.0) trip.emplace_back(base[a / 6] + a % 6, base[b / 6] + b % 6, K(a, b));
    if (!cell) continue;
    // The cell's strain adds diag(l) e to du = u_j - u_i: the column of e_a is the u_j column
    // a times l_a (K C), and the e-e block is C^T K C.
    const Eigen::Matrix<double, 12, 3> KC = K.middleCols<3>(6) * c.l.asDiagonal();
    const Eigen::Matrix3d CKC = c.l.asDiagonal() * KC.middleRows<3>(6);
    for (int a = 0; a < 12; ++a) {
      const int row = base[a / 6] + a % 6;
      for (int e = 0; e < 2; ++e)
        if (KC(a, e) != 0.0) {
          trip.emplace_back(row, static_cast<int>(np) + e, KC(a, e));
          trip.emplace_back(static_cast<int>(np) + e, row, KC(a, e));
        }
      f[row] -= KC(a, 2) * ez;
    }
    for (int e = 0; e < 2; ++e) {
      for (int g = 0; g < 2; ++g)
        trip.emplace_back(static_cast<int>(np) + e, static_cast<int>(np) + g, CKC(e, g));
      f[np + e] -= CKC(e, 2) * ez;
    }
  }
  // Wall springs: the overlap is r - s (x_a - w), so K = kw [1 -1; -1 1] on (u_a, w).
  for (const auto& c : in.walls) {
    if (idx[c.i] < 0) continue;
    const int u = 6 * idx[c.i] + c.wall / 2;
    trip.emplace_back(u, u, c.kw);
    if (c.wall < 4) {
      const int w = static_cast<int>(np) + c.wall;
      trip.emplace_back(u, w, -c.kw);
      trip.emplace_back(w, u, -c.kw);
      trip.emplace_back(w, w, c.kw);
    } else {
      f[u] += c.kw * dw[c.wall];
    }
  }
  // Lateral walls at constant stress over the current area: the load potential sigma0 V,
  // V = Lx Ly Lz, with d2V / dw_a dw_b = s_a s_b L_c for walls of different axes a, b, c.
  // Cell: V = V0 (1 + e_x)(1 + e_y)(1 + e_z), d2V / de_a de_b = V0 for a != b.
  if (cell) {
    const double h = p.confining_stress * L[0] * L[1] * L[2];
    trip.emplace_back(static_cast<int>(np), static_cast<int>(np) + 1, h);
    trip.emplace_back(static_cast<int>(np) + 1, static_cast<int>(np), h);
    f[np] -= h * ez;
    f[np + 1] -= h * ez;
  }
  for (int a = 0; a < 4 && !cell; ++a)
    for (int b = 0; b < 6; ++b) {
      if (a / 2 == b / 2) continue;
      const double h = p.confining_stress * outward(a) * outward(b) * L[3 - a / 2 - b / 2];
      if (b < 4) trip.emplace_back(static_cast<int>(np) + a, static_cast<int>(np) + b, h);
      else f[np + a] -= h * dw[b];
    }

  // The drained stiffness's two other load cases, on the same matrix: a lateral stress
  // increment ds on the x or the y walls (cell: edges) with the axial walls (e_z) fixed. Its
  // work ds A_x dL_x gives the x walls the generalised force -ds s_w A_x; the cell's edge
  // strain e_x the force -ds V.
  const double ds = p.confining_stress * p.shear_strain;
  std::array<Vec, 2> f_lateral = {Vec::Zero(nfull), Vec::Zero(nfull)};
  for (int a = 0; a < 2; ++a) {
    if (cell) {
      f_lateral[a][np + a] = -ds * L[0] * L[1] * L[2];
    } else {
      const double area = L[0] * L[1] * L[2] / L[a];
      for (int w = 2 * a; w < 2 * a + 2; ++w) f_lateral[a][np + w] = -ds * outward(w) * area;
    }
  }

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
  std::vector<int> red(static_cast<std::size_t>(nfull), -1);
  int m = 0;
  for (std::int64_t k = 0; k < nfull; ++k)
    if (diag[k] != 0.0 && !(cell && k < 3)) red[k] = m++;
    else ++sol.dofs_pinned;
  sol.dofs = m;
  // Jacobi scaling S = diag(K)^-1/2 makes the units of forces and torques comparable.
  Vec scale(m);
  for (std::int64_t k = 0; k < nfull; ++k)
    if (red[k] >= 0) scale[red[k]] = 1.0 / std::sqrt(std::fabs(diag[k]));
  SpMat A(m, m);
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
  const SpMat A_reg = A + o.regularisation * I;

  using Ldlt = Eigen::SimplicialLDLT<SpMat, Eigen::Lower, Eigen::AMDOrdering<int>>;
  std::unique_ptr<Ldlt> ldlt;  // one factorisation for every load case
  if (o.solver == LinearSolver::LDLT) {
    ldlt = std::make_unique<Ldlt>(A_reg);
    if (ldlt->info() != Eigen::Success)
      throw std::runtime_error("linear probe: LDLT factorisation failed (zero pivot)");
    // Inertia: each negative pivot is an unstable direction; note where it sits.
    const auto& D = ldlt->vectorD();
    sol.negative_pivots = (D.array() < 0.0).count();
    if (sol.negative_pivots > 0) {
      std::vector<int> dof_of(static_cast<std::size_t>(m));
      for (std::int64_t k = 0; k < nfull; ++k)
        if (red[k] >= 0) dof_of[red[k]] = static_cast<int>(k);
      std::vector<std::int32_t> particle_of(static_cast<std::size_t>(kept));
      for (std::size_t i = 0; i < idx.size(); ++i)
        if (idx[i] >= 0) particle_of[idx[i]] = static_cast<std::int32_t>(i);
      const auto& perm = ldlt->permutationPinv().indices();  // factor position -> row
      for (int k = 0; k < m; ++k) {
        if (D[k] >= 0.0) continue;
        const int dof = dof_of[perm[k]];
        if (dof >= np) sol.wall_at_negative_pivot = true;
        else sol.at_negative_pivots.push_back(particle_of[dof / 6]);
      }
    }
  }
  // Solves the scaled system for one load vector (full numbering); gives the scaled solution
  // and its scaled residual, counting iterations.
  auto solve_scaled = [&](const Vec& f_full, long& iterations, double& residual) {
    Vec b(m);
    for (std::int64_t k = 0; k < nfull; ++k)
      if (red[k] >= 0) b[red[k]] = f_full[k];
    b = b.cwiseProduct(scale);
    const double bnorm = b.norm();
    Vec y = Vec::Zero(m);
    if (ldlt) {
      // Refinement against the unregularised matrix: each step shrinks the regularisation's
      // bias on a mode of stiffness lambda by eps / (lambda + eps); zero modes are never excited.
      Vec r = b;
      double prev = bnorm;
      for (int it = 0; it < 100; ++it) {
        y += ldlt->solve(r);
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
        cg.preconditioner().compute(A_reg);  // the zero modes leave A itself only semi-definite
        run_cg(cg);
      }
    }
    const Vec r = b - A * y;
    residual = bnorm > 0 ? r.norm() / bnorm : 0.0;
    return std::make_pair(y, r);
  };
  const auto [y, r] = solve_scaled(f, sol.iterations, sol.residual);
  if (!(sol.residual <= std::max(1e-6, 10.0 * o.tolerance))) {
    Eigen::Index worst = 0;
    r.cwiseAbs().maxCoeff(&worst);
    std::string where;
    for (std::int64_t k = 0; k < nfull; ++k)
      if (red[k] == worst) {
        if (k >= np)
          where = cell ? std::string("cell strain e_") + "xy"[k - np]
                       : std::string("wall ") + wall_name(static_cast<int>(k - np));
        for (std::size_t i = 0; i < idx.size() && where.empty(); ++i)
          if (idx[i] == k / 6) where = "particle " + std::to_string(s.ps.id[i]);
      }
    throw std::runtime_error("linear probe: the stiffness matrix is singular under the probe's "
                             "load (a mechanism): scaled residual " + fmt(sol.residual) +
                             " after " + std::to_string(sol.iterations) + " " +
                             solver_name(o.solver) + " iterations, largest at " + where);
  }

  // Strains and stresses of one solution as triaxial_probe() measures them; dw_case and
  // ez_case are the case's prescribed axial wall moves and cell strain.
  const auto F0 = wall_forces_total(s);
  const auto lw0 = love_weber_stress(s, true);
  struct Response {
    std::array<double, 3> eps{};  // compression positive
    double dsig_z = 0.0;          // Pa, axial wall stress (cell: contact stress)
    std::array<double, 3> dlw{};  // Pa, Love-Weber normal stresses
  };
  auto measure = [&](const Vec& ys, std::array<double, 6> dw_case, double ez_case) {
    Vec u = Vec::Zero(nfull);
    for (std::int64_t k = 0; k < nfull; ++k)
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
    for (int w = 4; w < 6; ++w) out.dsig_z += 0.5 * (dF[w] / Az - F0[w] * dAz / (Az * Az));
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
      out.dlw[a] = (lw_pairs[a] + lw_walls[a]) / V - lw0[a][a] * dV_over_V;
    if (cell) out.dsig_z = out.dlw[2];  // the cell's only stress is the contact stress
    return out;
  };

  const Response ax = measure(y, dw, ez);
  ProbeResult& pr = sol.probe;
  const auto& eps = ax.eps;
  const double gamma = eps[2] - 0.5 * (eps[0] + eps[1]);
  if (!(std::fabs(gamma) > 0.0) || !std::isfinite(gamma))
    throw std::runtime_error("linear probe: the solved shear strain is " + fmt(gamma));
  const double k = p.shear_strain / gamma;  // the response at gamma = shear_strain
  pr.d_eps1 = k * eps[2], pr.d_eps2 = k * eps[0], pr.d_eps3 = k * eps[1];
  pr.gamma = p.shear_strain;
  pr.d_sigma1 = k * ax.dsig_z;
  pr.G0 = ax.dsig_z / (2.0 * gamma);
  pr.G0_contact = ax.dlw[2] / (2.0 * gamma);

  // The drained stiffness: each case gives a strain vector and the stress vector that went
  // with it (lateral stresses as loaded: the walls or edges hold them exactly), so the three
  // give C = Sigma E^-1 and the compliance S = E Sigma^-1.
  Eigen::Matrix3d E, Sig;
  E.col(0) = Vec3(eps[0], eps[1], eps[2]);
  Sig.col(0) = Vec3(0.0, 0.0, ax.dsig_z);
  double worst = 0.0;
  for (int a = 0; a < 2; ++a) {
    long iterations = 0;
    double residual = 0.0;
    const Vec ya = solve_scaled(f_lateral[a], iterations, residual).first;
    worst = std::max(worst, residual);
    const Response la = measure(ya, {}, 0.0);
    E.col(1 + a) = Vec3(la.eps[0], la.eps[1], la.eps[2]);
    Sig.col(1 + a) = Vec3(a == 0 ? ds : 0.0, a == 1 ? ds : 0.0, la.dsig_z);
    sol.stiffness.lateral_contact_stress[a] = la.dlw[a] / ds;
  }
  sol.stiffness.residual = worst;
  sol.stiffness.valid = worst <= std::max(1e-6, 10.0 * o.tolerance);
  const Eigen::Matrix3d C = Sig * E.inverse(), S = E * Sig.inverse();
  for (int a = 0; a < 3; ++a)
    for (int b = 0; b < 3; ++b) sol.stiffness.C[a][b] = C(a, b);
  for (int a = 0; a < 3; ++a) {
    // The triaxial probe along axis a: unit stress increment on a, the others held.
    const int b = (a + 1) % 3, c = (a + 2) % 3;
    sol.stiffness.G0_axis[a] = 1.0 / (2.0 * (S(a, a) - 0.5 * (S(b, a) + S(c, a))));
  }
  sol.stiffness.bulk_modulus = 1.0 / S.sum();
  sol.stiffness.young_modulus = 1.0 / S(2, 2);
  sol.stiffness.poisson_ratio = -0.5 * (S(0, 2) + S(1, 2)) / S(2, 2);
  return sol;
}

}  // namespace

LinearProbeResult linear_probe(Scene& s, const ProbeSettings& p, const LinearProbeOptions& o) {
  const auto t0 = std::chrono::steady_clock::now();
  const bool cell = s.periodic_cell();
  const bool any_periodic = s.domain.periodic[0] || s.domain.periodic[1] || s.domain.periodic[2];
  if (!cell && (!s.has_walls || any_periodic))
    throw std::runtime_error("linear probe: needs six walls or a periodic cell on every axis "
                             "(sample.boundary)");
  s.update_lists();
  s.compute_forces();  // fresh overlaps and wall gaps at the prepared positions
  ProbeInput in{s, p, o, {}, {}, s.box_lengths()};
  // Sliding with zero friction is a frictionless probe; with mu > 0 no contact slides at first
  // order (|Ft| = O(strain) < mu Fn), so the elastic limit is the no-slip model.
  gather_contacts(s, !(p.sliding && p.friction == 0.0), in.pairs, in.walls);
  const std::int64_t n = s.ps.n;
  std::vector<std::pair<std::int32_t, std::int32_t>> ij;
  std::vector<std::array<int, 3>> shifts;  // periodic cell only: the images in contact
  for (const auto& c : in.pairs) {
    ij.emplace_back(c.i, c.j);
    if (cell) shifts.push_back(c.shift);
  }
  std::vector<std::uint8_t> touch(static_cast<std::size_t>(n), 0);
  for (const auto& c : in.walls) touch[c.i] |= static_cast<std::uint8_t>(1u << c.wall);

  // The network that carries load: the contact-graph rules, then recursively without the
  // particles unstable on their own.
  std::vector<char> excluded(static_cast<std::size_t>(n), 0);
  auto network = [&] {
    for (;;) {
      LoadNetwork net = load_network(n, ij, touch, excluded, shifts);
      const auto bad = unstable_particles(in.pairs, in.walls, net.index, net.kept, o.regularisation);
      if (bad.empty()) return net;
      for (std::int32_t i : bad) excluded[i] = 1;
    }
  };
  LinearProbeResult res;
  res.solver = o.solver;
  res.network = network();
  if (cell) {
    double kz = 0.0;  // affine stiffness of the network along z
    for (const auto& c : in.pairs)
      if (res.network.index[c.i] >= 0 && res.network.index[c.j] >= 0)
        kz += c.kn * c.n.z() * c.n.z() * c.l.z() * c.l.z();
    if (!(kz > 0.0))
      throw std::runtime_error("linear probe: no load-bearing network wraps around the periodic "
                               "cell along z: the probe has no load path");
  }
  for (int w = 4; w < 6 && !cell; ++w) {
    bool loaded = false;
    for (const auto& c : in.walls) loaded |= c.wall == w && res.network.index[c.i] >= 0;
    if (!loaded)
      throw std::runtime_error(std::string("linear probe: axial wall ") + wall_name(w) +
                               " touches no load-bearing particle: the probe has no load path");
  }
  {
    std::int64_t contacts = 0;
    for (const auto& c : in.pairs)
      contacts += res.network.index[c.i] >= 0 && res.network.index[c.j] >= 0;
    const MemoryLimit limit =
        o.memory_limit > 0 ? MemoryLimit{o.memory_limit, "LinearProbeOptions::memory_limit"}
                           : machine_memory_limit();
    check_memory("linear probe: the stiffness matrix of " + std::to_string(res.network.kept) +
                     " load-bearing particles and " + std::to_string(contacts) + " contacts",
                 linear_probe_memory(res.network.kept, contacts,
                                     static_cast<std::int64_t>(in.pairs.size())),
                 limit, "use probe.method = \"dynamic\"");
  }
  Solution sol = solve(in, res.network.index, res.network.kept);
  // Collective unstable modes (negative pivots) left: remove the particles where they sit
  // and solve again. Harmless when G0 does not notice; otherwise the probe's load drives an
  // instability and the prepared sample is no stable equilibrium to probe.
  const double G0_first = sol.probe.G0;
  std::int64_t rounds = 0;
  while (sol.negative_pivots > 0) {
    if (sol.wall_at_negative_pivot || sol.at_negative_pivots.empty() || ++rounds > 10)
      throw std::runtime_error("linear probe: the prepared sample is not a stable equilibrium (" +
                               std::to_string(sol.negative_pivots) +
                               " negative pivots of the stiffness matrix that removing loose "
                               "particles does not cure); prepare it tighter");
    for (std::int32_t i : sol.at_negative_pivots) excluded[i] = 1;
    res.network = network();
    sol = solve(in, res.network.index, res.network.kept);
  }
  // What the unstable particles held, against the mean contact force.
  double sum = 0.0, held = 0.0;
  std::vector<double> fmax(static_cast<std::size_t>(n), 0.0);
  for (const auto& c : in.pairs) {
    sum += c.fn;
    fmax[c.i] = std::max(fmax[c.i], c.fn), fmax[c.j] = std::max(fmax[c.j], c.fn);
  }
  for (const auto& c : in.walls) sum += c.fn, fmax[c.i] = std::max(fmax[c.i], c.fn);
  for (std::int64_t i = 0; i < n; ++i)
    if (excluded[i]) held = std::max(held, fmax[i]);
  res.unstable_force_ratio = held / (sum / static_cast<double>(in.pairs.size() + in.walls.size()));
  res.unstable_change = std::fabs(sol.probe.G0 / G0_first - 1.0);
  if (!(res.unstable_force_ratio <= o.max_unstable_force_ratio))
    throw std::runtime_error("linear probe: the prepared sample is not a stable equilibrium under "
                             "the probe's load: an unstable particle (on its own or at a negative "
                             "pivot) holds " +
                             fmt(res.unstable_force_ratio) + " x the mean contact force (limit " +
                             fmt(o.max_unstable_force_ratio) + "); prepare it tighter");
  if (!(res.unstable_change <= o.max_unstable_change))
    throw std::runtime_error("linear probe: the prepared sample is not a stable equilibrium under "
                             "the probe's load: removing the particles at negative pivots of the "
                             "stiffness matrix changes G0 by " + fmt(res.unstable_change) +
                             " (limit " + fmt(o.max_unstable_change) + "); prepare it tighter");
  res.probe = sol.probe;
  res.stiffness = sol.stiffness;
  res.dofs = sol.dofs;
  res.dofs_pinned = sol.dofs_pinned;
  res.negative_pivots = sol.negative_pivots;
  res.unstable_rounds = rounds;
  res.iterations = sol.iterations;
  res.residual = sol.residual;
  ProbeResult& pr = res.probe;
  pr.strain_rate = 0.0;  // static
  pr.max_kinetic_ratio = 0.0;
  pr.max_unbalanced_ratio = unbalanced_ratio(s);  // of the state the response is taken about
  pr.quasi_static = true;  // the static limit; a state it cannot hold statically is refused above
  pr.timing.name = "probe";
  pr.timing.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return res;
}

bool LinearProbeStage::step(Scene& s, History&, Progress& pr) {
  pr.update("probe", s.step_count, 0.0, 0.0, 0.0);
  res_ = linear_probe(s, p_, o_);
  return true;
}

nlohmann::json linear_probe_summary(const LinearProbeResult& r) {
  nlohmann::json j;
  j["linear_solver"] = solver_name(r.solver);
  j["linear_dofs"] = r.dofs;
  j["linear_dofs_pinned"] = r.dofs_pinned;
  j["linear_particles_kept"] = r.network.kept;
  j["linear_particles_removed"] =
      r.network.removed_few_contacts + r.network.removed_in_clusters + r.network.removed_unstable;
  j["linear_particles_unstable"] = r.network.removed_unstable;
  j["linear_clusters_removed"] = r.network.clusters_removed;
  j["linear_unstable_rounds"] = r.unstable_rounds;
  j["linear_unstable_change"] = r.unstable_change;
  j["linear_iterations"] = r.iterations;
  j["linear_residual"] = r.residual;
  const DrainedStiffness& k = r.stiffness;
  j["linear_stiffness_residual"] = k.residual;
  auto field = [&](double v) { return k.valid ? nlohmann::json(v) : nlohmann::json(nullptr); };
  j["G0_x"] = field(k.G0_axis[0]);
  j["G0_y"] = field(k.G0_axis[1]);
  j["G0_z"] = field(k.G0_axis[2]);
  const auto [lo, hi] = std::minmax_element(k.G0_axis.begin(), k.G0_axis.end());
  j["G0_anisotropy"] = field((*hi - *lo) / ((k.G0_axis[0] + k.G0_axis[1] + k.G0_axis[2]) / 3.0));
  j["bulk_modulus"] = field(k.bulk_modulus);
  j["young_modulus"] = field(k.young_modulus);
  j["poisson_ratio"] = field(k.poisson_ratio);
  return j;
}

}  // namespace tamp
