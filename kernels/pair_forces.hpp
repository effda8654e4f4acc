// Pair force kernels, one per contact model (contact_models.hpp), chosen at compile time. Each
// pays only for what it models: Frictionless has no tangential state, torques or rotation.
//
// Time levels (central difference, PFC): positions are at step n, velocities at n - 1/2.
// The tangential increment uses v(n-1/2) dt, which is exactly the relative displacement of
// the contact points from step n-1 to n, so half-step and full-step quantities are never
// mixed (the pitfall LAMMPS fixed with `synchronized_verlet`).
#pragma once
#include <algorithm>
#include <cmath>
#include <cstdint>

#include "aligned.hpp"
#include "contact_law.hpp"
#include "contact_models.hpp"
#include "pair_list.hpp"
#include "parallel.hpp"
#include "particles.hpp"

namespace tamp {

// Per-pair state and outputs, aligned with the pair list.
struct PairState {
  AlignedVector<double> fx, fy, fz;     // contact force on the pair's first member, N
  // n x (tangential force on the first member), N, and the overlap, m: the gather turns them
  // into the torques (r_i - overlap / 2) q on the first member and (r_j - overlap / 2) q on the
  // second, the very products the kernel would form, so storing 4 doubles instead of the 6
  // torque components changes no bit of any result. Read by the gathers only: after the fused
  // kernel (pair_forces_gathered) they hold just the pairs gathered across a part boundary.
  AlignedVector<double> qx, qy, qz;
  AlignedVector<double> ov;
  // Elastic normal force, N: >= 0 for a pair that touches; -0.0 (0, with the sign bit set)
  // where the kernel found the pair apart and wrote zeros to all its outputs, which the gather
  // may then skip. Only the kernels write -0.0; a zeroed state (+0) reads as touching.
  AlignedVector<double> fn;
  AlignedVector<double> sx, sy, sz;     // tangential spring = tangential force on first, N
  void resize(std::int64_t npairs, bool tangential) {
    const std::size_t p = padded_size(static_cast<std::size_t>(npairs));
    for (auto* a : {&fx, &fy, &fz, &fn}) a->assign(p, 0.0);
    for (auto* a : {&qx, &qy, &qz, &ov, &sx, &sy, &sz}) a->assign(tangential ? p : 0, 0.0);
  }
};

// Kernel-side view of the periodic box: lengths, flags and the cell's strain rates.
struct MinImage {
  double lx, ly, lz;
  bool px, py, pz;
  double ex, ey, ez;  // 1/s, Domain::rate
  bool deforming;     // any rate non-zero: relative velocities gain the mean flow's part
  explicit MinImage(const Domain& d)
      : lx(d.length[0]), ly(d.length[1]), lz(d.length[2]),
        px(d.periodic[0]), py(d.periodic[1]), pz(d.periodic[2]),
        ex(d.rate[0]), ey(d.rate[1]), ez(d.rate[2]),
        deforming(d.rate[0] != 0.0 || d.rate[1] != 0.0 || d.rate[2] != 0.0) {}
};

// Computes the force of pairs [p_begin, p_end) and, for Mindlin models, advances their
// tangential springs. The scalar reference; pair_forces_simd.hpp does the same arithmetic in
// the same order over SIMD lanes. On the host it runs on the calling thread (pair_forces
// splits a whole list over the threads): the SIMD kernels call it for the few pairs off their
// lanes inside a parallel region, where a nested region would cost more than those pairs.
template <class Model, bool Viscous = false>
void pair_forces_range(std::int64_t p_begin, std::int64_t p_end, const PairList& list,
                       const ParticleStore& ps, const Domain& domain, const HertzMaterial& mat,
                       double dt, PairState& st) {
  const std::int64_t np = list.size();
  const std::int32_t* pi = list.pair_i.data();
  const std::int32_t* pj = list.pair_j.data();
  const double *x = ps.x.data(), *y = ps.y.data(), *z = ps.z.data(), *r = ps.radius.data();
  const double *vx = ps.vx.data(), *vy = ps.vy.data(), *vz = ps.vz.data();
  const double *wx = ps.wx.data(), *wy = ps.wy.data(), *wz = ps.wz.data();
  const double* im = ps.inv_mass.data();
  double *fx = st.fx.data(), *fy = st.fy.data(), *fz = st.fz.data(), *fn_out = st.fn.data();
  double *qxo = st.qx.data(), *qyo = st.qy.data(), *qzo = st.qz.data(), *ovo = st.ov.data();
  double *sx = st.sx.data(), *sy = st.sy.data(), *sz = st.sz.data();
  const MinImage box(domain);
  const double cn = mat.normal_prefactor(), ct = mat.tangential_prefactor();
  const double two_estar = mat.stiffness_prefactor(), mu = mat.friction;
  const double beta_n = mat.normal_damping, beta_t = mat.tangential_damping;
  const std::int64_t n = ps.n;
  [[maybe_unused]] const std::int64_t nv = (Model::tangential || Viscous) ? n : 0;  // velocities read
  [[maybe_unused]] const std::int64_t nw = Model::tangential ? n : 0;               // angular velocities read
  [[maybe_unused]] const std::int64_t nm = Viscous ? n : 0;                         // inverse masses read
  [[maybe_unused]] const std::int64_t nt = Model::tangential ? np : 0;              // tangential pair state

#if defined(TAMP_OFFLOAD)
  TAMP_TARGET_FOR(map(to : pi[0:np], pj[0:np], x[0:n], y[0:n], z[0:n], r[0:n], vx[0:nv],
                      vy[0:nv], vz[0:nv], wx[0:nw], wy[0:nw], wz[0:nw], im[0:nm])
                  map(tofrom : fx[0:np], fy[0:np], fz[0:np], fn_out[0:np], qxo[0:nt],
                      qyo[0:nt], qzo[0:nt], ovo[0:nt], sx[0:nt], sy[0:nt], sz[0:nt]))
#endif
  for (std::int64_t p = p_begin; p < p_end; ++p) {
    const std::int32_t i = pi[p], j = pj[p];
    double dx = min_image(x[j] - x[i], box.lx, box.px);
    double dy = min_image(y[j] - y[i], box.ly, box.py);
    double dz = min_image(z[j] - z[i], box.lz, box.pz);
    const double rsum = r[i] + r[j];
    const double d2 = dx * dx + dy * dy + dz * dz;
    if (d2 >= rsum * rsum) {
      fx[p] = fy[p] = fz[p] = 0.0;
      fn_out[p] = -0.0;  // apart: every output zero
      if constexpr (Model::tangential) {
        qxo[p] = qyo[p] = qzo[p] = ovo[p] = 0.0;
        sx[p] = sy[p] = sz[p] = 0.0;
      }
      continue;
    }
    const double d = std::sqrt(d2), inv_d = 1.0 / d;
    const double nx = dx * inv_d, ny = dy * inv_d, nz = dz * inv_d;  // from i to j
    const double overlap = rsum - d;
    const double sq = law::contact_radius(law::effective_radius(r[i], r[j]), overlap);
    const double fe = law::normal_force(cn, sq, overlap);  // elastic normal force
    double fn = fe;
    double m_eff = 0.0;
    if constexpr (Viscous) m_eff = 1.0 / (im[i] + im[j]);
    if constexpr (Viscous) {
      double vn = (vx[j] - vx[i]) * nx + (vy[j] - vy[i]) * ny + (vz[j] - vz[i]) * nz;
      if (box.deforming) vn += box.ex * dx * nx + box.ey * dy * ny + box.ez * dz * nz;
      fn -= law::dashpot(beta_n, m_eff * two_estar * sq) * vn;  // approaching: vn < 0
    }
    double Fx = -fn * nx, Fy = -fn * ny, Fz = -fn * nz;
    if constexpr (Model::tangential) {
      const double ci = r[i] - 0.5 * overlap, cj = r[j] - 0.5 * overlap;  // centre to contact
      // Relative velocity of j's contact point with respect to i's.
      const double wsx = ci * wx[i] + cj * wx[j], wsy = ci * wy[i] + cj * wy[j],
                   wsz = ci * wz[i] + cj * wz[j];
      double ux = vx[j] - vx[i] - (wsy * nz - wsz * ny);
      double uy = vy[j] - vy[i] - (wsz * nx - wsx * nz);
      double uz = vz[j] - vz[i] - (wsx * ny - wsy * nx);
      if (box.deforming) {  // the cell's mean flow: relative velocity rate_a l_a
        ux += box.ex * dx;
        uy += box.ey * dy;
        uz += box.ez * dz;
      }
      const double un = ux * nx + uy * ny + uz * nz;
      ux -= un * nx;
      uy -= un * ny;
      uz -= un * nz;
      double s_x = sx[p], s_y = sy[p], s_z = sz[p];
      law::tangential_spring(s_x, s_y, s_z, nx, ny, nz, law::tangential_stiffness(ct, sq) * dt,
                             ux, uy, uz);
      if constexpr (Model::sliding) law::coulomb_cap(s_x, s_y, s_z, mu, fe);
      sx[p] = s_x;
      sy[p] = s_y;
      sz[p] = s_z;
      double ftx = s_x, fty = s_y, ftz = s_z;
      if constexpr (Viscous) {
        const double c = law::dashpot(beta_t, m_eff * ct * sq);
        ftx += c * ux;
        fty += c * uy;
        ftz += c * uz;
      }
      Fx += ftx;
      Fy += fty;
      Fz += ftz;
      const double qx = ny * ftz - nz * fty, qy = nz * ftx - nx * ftz, qz = nx * fty - ny * ftx;
      qxo[p] = qx;
      qyo[p] = qy;
      qzo[p] = qz;
      ovo[p] = overlap;
    }
    fx[p] = Fx;
    fy[p] = Fy;
    fz[p] = Fz;
    fn_out[p] = fe;
  }
}

template <class Model, bool Viscous = false>
void pair_forces(const PairList& list, const ParticleStore& ps, const Domain& domain,
                 const HertzMaterial& mat, double dt, PairState& st) {
#if defined(TAMP_OFFLOAD)
  pair_forces_range<Model, Viscous>(0, list.size(), list, ps, domain, mat, dt, st);
#else
  // Contiguous blocks of pairs over the threads (static schedule), each pair once.
  constexpr std::int64_t kBlock = 1024;
  const std::int64_t np = list.size();
  parallel_for((np + kBlock - 1) / kBlock, [&](std::int64_t b) {
    pair_forces_range<Model, Viscous>(b * kBlock, std::min(np, (b + 1) * kBlock), list, ps,
                                      domain, mat, dt, st);
  });
#endif
}

// Sums pair forces into particle forces: rows (first member, +) then the transposed list
// (second member, -), in a fixed order per particle. Overwrites the particle force arrays.
// The offload build's gather (one independent sum per particle); the host uses
// gather_forces_parts, the same sums in the same order.
template <bool Torques>
void gather_forces_transposed(const PairList& list, const PairState& st, ParticleStore& ps) {
  const std::int64_t n = ps.n;
  const std::int64_t* rs = list.row_start.data();
  const std::int64_t* ts = list.trow_start.data();
  const std::int32_t* tp = list.tpair.data();
  const double *fx = st.fx.data(), *fy = st.fy.data(), *fz = st.fz.data();
  const double *qx = st.qx.data(), *qy = st.qy.data(), *qz = st.qz.data(), *ov = st.ov.data();
  const double* rad = ps.radius.data();
  double *Fx = ps.fx.data(), *Fy = ps.fy.data(), *Fz = ps.fz.data();
  double *Tx = ps.tx.data(), *Ty = ps.ty.data(), *Tz = ps.tz.data();
  [[maybe_unused]] const std::int64_t np = list.size(), nt = Torques ? np : 0, na = Torques ? n : 0;
  TAMP_TARGET_FOR(map(to : rs[0:n + 1], ts[0:n + 1], tp[0:np], fx[0:np], fy[0:np], fz[0:np],
                      qx[0:nt], qy[0:nt], qz[0:nt], ov[0:nt], rad[0:na])
                  map(tofrom : Fx[0:n], Fy[0:n], Fz[0:n], Tx[0:na], Ty[0:na], Tz[0:na]))
  for (std::int64_t a = 0; a < n; ++a) {
    double gx = 0, gy = 0, gz = 0, hx = 0, hy = 0, hz = 0;
    for (std::int64_t p = rs[a]; p < rs[a + 1]; ++p) {
      gx += fx[p];
      gy += fy[p];
      gz += fz[p];
      if constexpr (Torques) {
        const double c = rad[a] - 0.5 * ov[p];  // the kernel's ci, to the bit
        hx += c * qx[p];
        hy += c * qy[p];
        hz += c * qz[p];
      }
    }
    for (std::int64_t k = ts[a]; k < ts[a + 1]; ++k) {
      const std::int32_t p = tp[k];
      gx -= fx[p];
      gy -= fy[p];
      gz -= fz[p];
      if constexpr (Torques) {
        const double c = rad[a] - 0.5 * ov[p];  // the kernel's cj: a is the second member
        hx += c * qx[p];
        hy += c * qy[p];
        hz += c * qz[p];
      }
    }
    Fx[a] = gx;
    Fy[a] = gy;
    Fz[a] = gz;
    if constexpr (Torques) {
      Tx[a] = hx;
      Ty[a] = hy;
      Tz[a] = hz;
    }
  }
}

// gather_forces_transposed's sums in its order, arranged for a CPU: each part of the partition
// (list.part_start, one per thread) writes its rows' sums, then walks the pairs whose second
// member it owns in pair order (its own rows, filtered, between the foreign pairs before and
// after them) and subtracts. Per particle that is the rows, then its transposed list in pair
// order, exactly as the transposed gather does it; but the second pass streams through the
// pair outputs where the transposed one jumps to each pair (its loads latency-bound).
// OnePass, for a backward list only (list.backward: each pair in the row of its member of
// higher index, so no part has foreign pairs before its rows): each row's pairs are subtracted
// from their second members while the row is summed (lower indices: their rows are already
// written). The same operations in the same order, so the same bits; each pair output is read
// once instead of twice, which pays when the outputs do not stay in cache between two passes
// (gather_forces picks it by their size).
namespace detail {
// A pair the kernel found apart (fn = -0.0): all its outputs are zero.
inline bool apart(const double* fn, std::int64_t p) { return std::signbit(fn[p]); }

// Fewer touching pairs than particles: the pair-order walk of gather_parts beats the row loop,
// whose cost is per row (docs/performance.md, "Tuned constants"). Counted on every 64th
// pair: the choice changes no bit, only the time. Counted as fn > 0, so that a state just
// rebuilt (+0 for pairs not known to touch, 1 for kept springs) predicts the next step's
// count (pair_forces_gathered decides before its kernel runs).
inline bool sparse_part(const double* fn, std::int64_t p0, std::int64_t p1,
                        std::int64_t particles) {
  constexpr std::int64_t kStride = 64;
  std::int64_t c = 0;
  for (std::int64_t p = p0; p < p1; p += kStride) c += fn[p] > 0.0 ? 1 : 0;
  return c * kStride < particles;
}

// The arrays one part of the host gather reads and writes.
struct GatherView {
  const std::int64_t *rs, *fs;
  const std::int32_t *pi, *pj, *fg;
  const double *fn, *fx, *fy, *fz, *qx, *qy, *qz, *ov, *rad;
  double *Fx, *Fy, *Fz, *Tx, *Ty, *Tz;
  GatherView(const PairList& l, const PairState& st, ParticleStore& ps)
      : rs(l.row_start.data()), fs(l.foreign_start.data()), pi(l.pair_i.data()),
        pj(l.pair_j.data()), fg(l.foreign.data()), fn(st.fn.data()), fx(st.fx.data()),
        fy(st.fy.data()), fz(st.fz.data()), qx(st.qx.data()), qy(st.qy.data()),
        qz(st.qz.data()), ov(st.ov.data()), rad(ps.radius.data()), Fx(ps.fx.data()),
        Fy(ps.fy.data()), Fz(ps.fz.data()), Tx(ps.tx.data()), Ty(ps.ty.data()),
        Tz(ps.tz.data()) {}

  // A pair's outputs subtracted from (and its torque added to) its second member j.
  template <bool Torques>
  void second(std::int32_t j, double fxp, double fyp, double fzp, double qxp, double qyp,
              double qzp, double ovp) const {
    Fx[j] -= fxp;
    Fy[j] -= fyp;
    Fz[j] -= fzp;
    if constexpr (Torques) {
      const double c = rad[j] - 0.5 * ovp;  // the kernel's cj
      Tx[j] += c * qxp;
      Ty[j] += c * qyp;
      Tz[j] += c * qzp;
    }
  }
  template <bool Torques>
  void second(std::int64_t p) const {
    if constexpr (Torques)
      second<true>(pj[p], fx[p], fy[p], fz[p], qx[p], qy[p], qz[p], ov[p]);
    else
      second<false>(pj[p], fx[p], fy[p], fz[p], 0, 0, 0, 0);
  }

  // Part t of `parts`, owning particles [b0, b1): each row summed in registers, written, then
  // the second members (in the same sweep for OnePass).
  template <bool Torques, bool OnePass, bool Foreign = true>
  void rows(std::int64_t t, std::int64_t parts, std::int64_t b0, std::int64_t b1) const {
    for (std::int64_t a = b0; a < b1; ++a) {
      double gx = 0, gy = 0, gz = 0, hx = 0, hy = 0, hz = 0;
      for (std::int64_t p = rs[a]; p < rs[a + 1]; ++p) {
        gx += fx[p];
        gy += fy[p];
        gz += fz[p];
        if constexpr (Torques) {
          const double c = rad[a] - 0.5 * ov[p];  // the kernel's ci, to the bit
          hx += c * qx[p];
          hy += c * qy[p];
          hz += c * qz[p];
        }
        // j < a: j's row is written; this part owns j exactly when j >= b0.
        if constexpr (OnePass)
          if (parts == 1 || pj[p] >= b0) second<Torques>(p);
      }
      Fx[a] = gx;
      Fy[a] = gy;
      Fz[a] = gz;
      if constexpr (Torques) {
        Tx[a] = hx;
        Ty[a] = hy;
        Tz[a] = hz;
      }
    }
    if constexpr (!OnePass) {
      for (std::int64_t k = fs[2 * t]; k < fs[2 * t + 1]; ++k) second<Torques>(fg[k]);
      if (parts == 1) {
        for (std::int64_t p = rs[b0]; p < rs[b1]; ++p) second<Torques>(p);
      } else {
        for (std::int64_t p = rs[b0]; p < rs[b1]; ++p)
          if (pj[p] >= b0 && pj[p] < b1) second<Torques>(p);
      }
    }
    if constexpr (Foreign)  // else left to the caller, after the other parts' rows are done
      for (std::int64_t k = fs[2 * t + 1]; k < fs[2 * t + 2]; ++k) second<Torques>(fg[k]);
  }

  // The same part of a backward list with few touching pairs: its sums zeroed, then each
  // touching pair in pair order added to its row's member and subtracted from its second
  // member. A particle's row comes before every pair that has it as second member, so each sum
  // gets the row pass's terms in their order, from +0, then the second pass's.
  template <bool Torques>
  void touching(std::int64_t t, std::int64_t parts, std::int64_t b0, std::int64_t b1) const {
    touching_rows<Torques>(parts, b0, b1);
    touching_foreign<Torques>(t);
  }
  // Its rows' touching pairs (the part's own pairs only).
  template <bool Torques>
  void touching_rows(std::int64_t parts, std::int64_t b0, std::int64_t b1) const {
    for (double* a : {Fx, Fy, Fz}) std::fill(a + b0, a + b1, 0.0);
    if constexpr (Torques)
      for (double* a : {Tx, Ty, Tz}) std::fill(a + b0, a + b1, 0.0);
    // The touching pairs of each chunk, listed without branches (a branch per pair is
    // mispredicted wherever touching and apart pairs mix).
    constexpr std::int64_t kChunk = 256;
    std::int32_t live[kChunk];
    for (std::int64_t q0 = rs[b0]; q0 < rs[b1]; q0 += kChunk) {
      const std::int64_t q1 = std::min(q0 + kChunk, rs[b1]);
      std::int64_t m = 0;
      for (std::int64_t p = q0; p < q1; ++p) {
        live[m] = static_cast<std::int32_t>(p - q0);
        m += apart(fn, p) ? 0 : 1;
      }
      for (std::int64_t k = 0; k < m; ++k) {
        const std::int64_t p = q0 + live[k];
        const std::int32_t i = pi[p];
        Fx[i] += fx[p];
        Fy[i] += fy[p];
        Fz[i] += fz[p];
        if constexpr (Torques) {
          const double c = rad[i] - 0.5 * ov[p];  // the kernel's ci
          Tx[i] += c * qx[p];
          Ty[i] += c * qy[p];
          Tz[i] += c * qz[p];
        }
        if (parts == 1 || pj[p] >= b0) second<Torques>(p);
      }
    }
  }
  // The touching pairs of later parts whose second member part t owns, in pair order.
  template <bool Torques>
  void touching_foreign(std::int64_t t) const {
    touching_foreign<Torques>(fs[2 * t + 1], fs[2 * t + 2]);
  }
  // The touching pairs of foreign[k0, k1) (a part's, or a slice of them: PairList::foreign_cut).
  template <bool Torques>
  void touching_foreign(std::int64_t k0, std::int64_t k1) const {
    for (std::int64_t k = k0; k < k1; ++k)
      if (!apart(fn, fg[k])) second<Torques>(fg[k]);
  }
};

// The rows of one part summed as the fused kernel (pair_forces_gathered) produces their
// outputs, a stretch of pairs at a time: the one-pass gather's operations in its order, so the
// same bits, with a row's running sums kept across stretches. The torque factors of a stretch
// are read at index p - qoff of q (the kernel's chunk buffer, or the pair state itself).
template <bool Torques, std::int64_t Stride = 0>
struct RowWalk {
  GatherView v;
  std::int64_t a, b0, b1, parts;  // a: the row being summed
  double g[6] = {0, 0, 0, 0, 0, 0};  // its running force and torque sums
  RowWalk(const GatherView& view, std::int64_t first, std::int64_t last, std::int64_t n_parts)
      : v(view), a(first), b0(first), b1(last), parts(n_parts) {}

  // Pairs [p0, p1), the next of this part's pairs. A pair whose second member belongs to an
  // earlier part is left to that part's pass over its foreign pairs; where its torque factors
  // are only in q, they are copied to `keep` (the pair state's arrays) for that pass.
  // With `keep`, q is the kernel's chunk buffer (Stride > 0): its four rows, Stride doubles
  // apart, are read from one base register (the walk spills registers at 10^5 spheres).
  void pairs(std::int64_t p0, std::int64_t p1, const double* const* q, std::int64_t qoff,
             double* const* keep) {
    if (Stride > 0 && keep) walk<true>(p0, p1, q, qoff, keep);
    else walk<false>(p0, p1, q, qoff, keep);
  }
  // Everything in locals: stores through the double pointers could alias members, which the
  // compiler would then reload after each store.
  template <bool Buffer>
  void walk(std::int64_t p0, std::int64_t p1, const double* const* q, std::int64_t qoff,
            double* const* keep) {
    const GatherView u = v;
    const double* const qb = q[0] - qoff;  // Buffer: row k of pair p at qb[p + k Stride]
    const double *qx = q[0], *qy = q[1], *qz = q[2], *ov = q[3];
    const std::int64_t lo = parts == 1 ? 0 : b0, last = b1;
    std::int64_t r = a;
    double gx = g[0], gy = g[1], gz = g[2], hx = g[3], hy = g[4], hz = g[5];
    std::int64_t p = p0;
    while (r < last) {
      const std::int64_t end = u.rs[r + 1], e = std::min(end, p1);
      const double rad = u.rad[r];
      for (; p < e; ++p) {
        const double fxp = u.fx[p], fyp = u.fy[p], fzp = u.fz[p];
        gx += fxp;
        gy += fyp;
        gz += fzp;
        double qxp = 0, qyp = 0, qzp = 0, ovp = 0;
        if constexpr (Torques) {
          if constexpr (Buffer) {
            qxp = qb[p], qyp = qb[p + Stride], qzp = qb[p + 2 * Stride], ovp = qb[p + 3 * Stride];
          } else {
            const std::int64_t k = p - qoff;
            qxp = qx[k], qyp = qy[k], qzp = qz[k], ovp = ov[k];
          }
          const double c = rad - 0.5 * ovp;  // the kernel's ci, to the bit
          hx += c * qxp;
          hy += c * qyp;
          hz += c * qzp;
        }
        const std::int32_t j = u.pj[p];
        if (j >= lo) {
          u.second<Torques>(j, fxp, fyp, fzp, qxp, qyp, qzp, ovp);
        } else if constexpr (Torques) {
          if (keep) keep[0][p] = qxp, keep[1][p] = qyp, keep[2][p] = qzp, keep[3][p] = ovp;
        }
      }
      if (e < end) break;  // the row goes on in the next stretch
      u.Fx[r] = gx, u.Fy[r] = gy, u.Fz[r] = gz;
      if constexpr (Torques) u.Tx[r] = hx, u.Ty[r] = hy, u.Tz[r] = hz;
      gx = gy = gz = hx = hy = hz = 0;
      ++r;
    }
    a = r;
    g[0] = gx, g[1] = gy, g[2] = gz, g[3] = hx, g[4] = hy, g[5] = hz;
  }
  // Rows past the last pair (none of their own).
  void finish() {
    const double zero[4] = {0, 0, 0, 0};
    const double* const q[4] = {zero, zero, zero, zero};
    pairs(v.rs[b1], v.rs[b1], q, 0, nullptr);
  }
};

template <bool Torques, bool OnePass, bool Skip>
void gather_parts(const PairList& list, const PairState& st, ParticleStore& ps) {
  const GatherView v(list, st, ps);
  const std::int64_t* ps0 = list.part_start.data();
  const bool backward = list.backward && list.pair_i.size() == list.pair_j.size();
  const std::int64_t parts = static_cast<std::int64_t>(list.part_start.size()) - 1;
  parallel_for(parts, [=](std::int64_t t) {
    const std::int64_t b0 = ps0[t], b1 = ps0[t + 1];
    if (Skip && backward && sparse_part(v.fn, v.rs[b0], v.rs[b1], b1 - b0))
      v.touching<Torques>(t, parts, b0, b1);
    else
      v.rows<Torques, OnePass>(t, parts, b0, b1);
  });
}
}  // namespace detail

// Where a part holds fewer touching pairs than particles (a packing of rattling fines), the
// pairs the kernel found apart are skipped, and every sum is still the same to the bit: a sum
// that starts at +0 is never -0 (x - x is +0 when rounding to nearest), and adding or
// subtracting a signed zero leaves any other value unchanged.
template <bool Torques, bool OnePass = false>
void gather_forces_parts(const PairList& list, const PairState& st, ParticleStore& ps) {
  if (st.fn.size() >= static_cast<std::size_t>(list.size()))
    detail::gather_parts<Torques, OnePass, true>(list, st, ps);
  else
    detail::gather_parts<Torques, OnePass, false>(list, st, ps);
}

// Pair outputs (bytes) above which the host gather reads them in one pass: about where the
// outputs stop staying in cache between two passes (below it two passes are faster;
// docs/performance.md, "Tuned constants").
inline constexpr double kGatherOnePassBytes = 8.0 * (1 << 20);
inline bool gather_one_pass(const PairList& list, bool torques) {
  const double bytes = static_cast<double>(list.size()) * (torques ? 7 : 3) * sizeof(double);
  return list.backward && bytes > kGatherOnePassBytes;
}

template <bool Torques>
void gather_forces(const PairList& list, const PairState& st, ParticleStore& ps) {
#if defined(TAMP_OFFLOAD)
  gather_forces_transposed<Torques>(list, st, ps);
#else
  // A list without a partition for these particles (made by hand, or read from a
  // checkpoint) takes the transposed gather: the same result.
  if (list.part_start.size() >= 2 && list.part_start.back() == ps.n) {
    if (gather_one_pass(list, Torques))
      gather_forces_parts<Torques, true>(list, st, ps);
    else
      gather_forces_parts<Torques>(list, st, ps);
  } else
    gather_forces_transposed<Torques>(list, st, ps);
#endif
}

}  // namespace tamp
