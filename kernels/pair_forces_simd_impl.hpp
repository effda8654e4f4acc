// The body of pair_forces_simd for one xsimd architecture; included by simd_<arch>.cpp only.
// Lanes are pairs. Particle data are gathered lane by lane (hardware gathers with 32-bit
// indices do not fit xsimd's batch types, and are no faster on the CPUs measured), except a
// block's first members where FirstMembers can permute one contiguous load.
#pragma once
#include <array>
#include <cstdint>
#include <type_traits>
#include <utility>
#include <xsimd/xsimd.hpp>

#include "pair_forces.hpp"

namespace tamp::simd_detail {

template <class B, class F, std::size_t... L>
inline B make_batch(F&& f, std::index_sequence<L...>) {
  return B{f(L)...};
}

// The first members' data of a block of pairs. Pairs lie in row order, so a block's first
// members ascend, and where they span fewer than W consecutive particles (each row in the
// block holds one of its pairs; only rows without pairs between them widen the span) each
// array is one load of W consecutive values and one lane permutation, instead of W loads
// and inserts: the same values. Other blocks, and the other ISAs, load lane by lane (AVX2's
// permutation of 32-bit halves costs more than the loads it saves).
template <class Arch>
struct FirstMembers {
  using B = xsimd::batch<double, Arch>;
  static constexpr std::size_t W = B::size;
  const std::int32_t* I;
#if defined(__AVX512F__)
  static constexpr bool kPermute = std::is_same_v<Arch, xsimd::avx512f>;
  __m512i idx;  // lane l: I[l] - i0
#else
  static constexpr bool kPermute = false;
#endif
  std::int32_t i0 = 0;
  bool run = false;  // the block's first members lie in [i0, i0 + W)
  FirstMembers(const std::int32_t* first, std::int64_t n) : I(first) {
#if defined(__AVX512F__)
    if constexpr (kPermute) {
      i0 = I[0];
      run = I[W - 1] - i0 < static_cast<std::int32_t>(W) &&
            i0 + static_cast<std::int64_t>(W) <= n;
      if (run)
        idx = _mm512_sub_epi64(
            _mm512_cvtepi32_epi64(_mm256_loadu_si256(reinterpret_cast<const __m256i*>(I))),
            _mm512_set1_epi64(i0));
    }
#else
    (void)n;
#endif
  }
  B operator()(const double* a) const {
#if defined(__AVX512F__)
    if constexpr (kPermute)
      if (run) return B(_mm512_permutexvar_pd(idx, _mm512_loadu_pd(a + i0)));
#endif
    return make_batch<B>([&](std::size_t l) { return a[I[l]]; }, std::make_index_sequence<W>{});
  }
};

// The branch from the first to the second member of a block's pairs (gi, gj: the members'
// values of an array), the minimum image exactly as min_image() does it: below a quarter of
// the length floor gives 0, so every lane is pair_branch's to the bit.
template <class B, class GI, class GJ>
[[gnu::always_inline]] inline std::array<B, 3> block_branch(const GI& gi, const GJ& gj,
                                                            const double* x, const double* y,
                                                            const double* z, const MinImage& box) {
  const B half(0.5), lx(box.lx), ly(box.ly), lz(box.lz);
  B dx = gj(x) - gi(x);
  B dy = gj(y) - gi(y);
  B dz = gj(z) - gi(z);
  if (box.px) dx = dx - lx * xsimd::floor(dx / lx + half);
  if (box.py) dy = dy - ly * xsimd::floor(dy / ly + half);
  if (box.pz) dz = dz - lz * xsimd::floor(dz / lz + half);
  return {dx, dy, dz};
}

// Pairs ahead whose second members' particle data a block prefetches: far enough for the lines
// to arrive, near enough to stay cached. Only Hertz-Mindlin (ten arrays gathered per second
// member) above 4 MiB of gathered particle data (52 000 spheres): below that the data stay in
// cache and the hints only cost; frictionless (four arrays) gains nothing. Both measured:
// docs/performance.md, "Tuned constants".
inline constexpr std::int64_t kPrefetchPairs = 128;
inline constexpr std::size_t kPrefetchAboveBytes = std::size_t{4} << 20;

// One block of W pairs starting at p (a multiple of W): the kernel's arithmetic, with the
// torque factors and overlaps stored at index p - qoff of q[0..3] (the pair state's own arrays
// with qoff = 0, or the fused gather's chunk buffer).
template <class Arch, class Model>
struct BlockKernel {
  using B = xsimd::batch<double, Arch>;
  static constexpr std::int64_t W = static_cast<std::int64_t>(B::size);
  using Lanes = std::make_index_sequence<B::size>;
  const std::int32_t *pi, *pj;
  const double *x, *y, *z, *r, *vx, *vy, *vz, *wx, *wy, *wz;
  double *fx, *fy, *fz, *fn_out, *sx, *sy, *sz;
  MinImage box;
  double cn_, ct_, mu_, dt_;
  std::int64_t np_, n_;
  bool prefetch_;

  BlockKernel(const PairList& list, const ParticleStore& ps, const Domain& domain,
              const HertzMaterial& mat, double dt, PairState& st)
      : pi(list.pair_i.data()), pj(list.pair_j.data()), x(ps.x.data()), y(ps.y.data()),
        z(ps.z.data()), r(ps.radius.data()), vx(ps.vx.data()), vy(ps.vy.data()),
        vz(ps.vz.data()), wx(ps.wx.data()), wy(ps.wy.data()), wz(ps.wz.data()),
        fx(st.fx.data()), fy(st.fy.data()), fz(st.fz.data()), fn_out(st.fn.data()),
        sx(st.sx.data()), sy(st.sy.data()), sz(st.sz.data()), box(domain),
        cn_(mat.normal_prefactor()), ct_(mat.tangential_prefactor()), mu_(mat.friction),
        dt_(dt), np_(list.size()), n_(ps.n),
        prefetch_(Model::tangential && ps.n * 10 * sizeof(double) > kPrefetchAboveBytes) {}

  [[gnu::always_inline]] void operator()(std::int64_t p, double* qxo, double* qyo, double* qzo,
                                         double* ovo, std::int64_t qoff) const {
    const B cn(cn_), ct(ct_), mu(mu_);
    const B zero(0.0), one(1.0), half(0.5), dtb(dt_), apart(-0.0);  // fn of a pair apart
    const std::int64_t pq = p - qoff;
    const std::int32_t* I = pi + p;
    const std::int32_t* J = pj + p;
    // The second members' data of the pairs kPrefetchPairs ahead, for the first, middle and
    // last lane: they lie up to a slab of cells back, where at 10^5 spheres a line has left
    // L2 since its last use, and no hardware prefetcher follows gathered indices. The i side
    // streams and needs none. (Hints only: no value changes.)
    if (prefetch_ && p + kPrefetchPairs + W <= np_) {
      const std::int32_t* Jp = J + kPrefetchPairs;
      for (const std::int32_t j : {Jp[0], Jp[W / 2], Jp[W - 1]})
        for (const double* a : {x, y, z, r, vx, vy, vz, wx, wy, wz}) __builtin_prefetch(a + j);
    }
    const FirstMembers<Arch> gi(I, n_);
    auto gj = [&](const double* a) {
      return make_batch<B>([&](std::size_t l) { return a[J[l]]; }, Lanes{});
    };
    const auto [dx, dy, dz] = block_branch<B>(gi, gj, x, y, z, box);
    const B ri = gi(r);
    const B rj = gj(r);
    const B rsum = ri + rj;
    const B d2 = dx * dx + dy * dy + dz * dz;
    const auto touching = d2 < rsum * rsum;
    if (xsimd::none(touching)) {  // skin pairs only: zero outputs, springs reset
      zero.store_aligned(fx + p), zero.store_aligned(fy + p), zero.store_aligned(fz + p);
      apart.store_aligned(fn_out + p);
      if constexpr (Model::tangential) {
        for (double* a : {sx, sy, sz}) zero.store_aligned(a + p);
        for (double* a : {qxo, qyo, qzo, ovo}) zero.store_aligned(a + pq);
      }
      return;
    }
    // Lanes not touching compute garbage (sqrt of a negative overlap): masked at the stores.
    const B d = xsimd::sqrt(d2), inv_d = one / d;
    const B nx = dx * inv_d, ny = dy * inv_d, nz = dz * inv_d;
    const B overlap = rsum - d;
    const B sq = law::contact_radius(law::effective_radius(ri, rj), overlap);
    const B fe = law::normal_force(cn, sq, overlap);
    B Fx = -fe * nx, Fy = -fe * ny, Fz = -fe * nz;
    if constexpr (Model::tangential) {
      const B ci = ri - half * overlap, cj = rj - half * overlap;
      const B wsx = ci * gi(wx) + cj * gj(wx), wsy = ci * gi(wy) + cj * gj(wy),
              wsz = ci * gi(wz) + cj * gj(wz);
      B ux = (gj(vx) - gi(vx)) - (wsy * nz - wsz * ny);
      B uy = (gj(vy) - gi(vy)) - (wsz * nx - wsx * nz);
      B uz = (gj(vz) - gi(vz)) - (wsx * ny - wsy * nx);
      if (box.deforming) {
        ux = ux + B(box.ex) * dx;
        uy = uy + B(box.ey) * dy;
        uz = uz + B(box.ez) * dz;
      }
      const B un = ux * nx + uy * ny + uz * nz;
      ux = ux - un * nx;
      uy = uy - un * ny;
      uz = uz - un * nz;
      B s_x = B::load_aligned(sx + p), s_y = B::load_aligned(sy + p),
        s_z = B::load_aligned(sz + p);
      law::tangential_spring(s_x, s_y, s_z, nx, ny, nz, law::tangential_stiffness(ct, sq) * dtb,
                             ux, uy, uz);
      if constexpr (Model::sliding) law::coulomb_cap(s_x, s_y, s_z, mu, fe);
      s_x = xsimd::select(touching, s_x, zero);
      s_y = xsimd::select(touching, s_y, zero);
      s_z = xsimd::select(touching, s_z, zero);
      s_x.store_aligned(sx + p), s_y.store_aligned(sy + p), s_z.store_aligned(sz + p);
      Fx = Fx + s_x;
      Fy = Fy + s_y;
      Fz = Fz + s_z;
      const B qx = ny * s_z - nz * s_y, qy = nz * s_x - nx * s_z, qz = nx * s_y - ny * s_x;
      xsimd::select(touching, qx, zero).store_aligned(qxo + pq);
      xsimd::select(touching, qy, zero).store_aligned(qyo + pq);
      xsimd::select(touching, qz, zero).store_aligned(qzo + pq);
      xsimd::select(touching, overlap, zero).store_aligned(ovo + pq);
    }
    xsimd::select(touching, Fx, zero).store_aligned(fx + p);
    xsimd::select(touching, Fy, zero).store_aligned(fy + p);
    xsimd::select(touching, Fz, zero).store_aligned(fz + p);
    xsimd::select(touching, fe, apart).store_aligned(fn_out + p);
  }
};

template <class Arch, class Model>
std::int64_t pair_forces_blocks(const PairList& list, const ParticleStore& ps,
                                const Domain& domain, const HertzMaterial& mat, double dt,
                                PairState& st) {
  using K = BlockKernel<Arch, Model>;
  const K k(list, ps, domain, mat, dt, st);
  const std::int64_t nb = list.size() / K::W;
  double *qx = st.qx.data(), *qy = st.qy.data(), *qz = st.qz.data(), *ov = st.ov.data();
  parallel_for(nb, [=](std::int64_t b) { k(b * K::W, qx, qy, qz, ov, 0); });
  return nb * K::W;
}

// Blocks [s0, s1) (multiples of W) on the calling thread, torque factors to q[k][p - qoff].
template <class Arch, class Model>
void pair_forces_blocks_range(const PairList& list, const ParticleStore& ps,
                              const Domain& domain, const HertzMaterial& mat, double dt,
                              PairState& st, std::int64_t s0, std::int64_t s1,
                              double* const* q, std::int64_t qoff) {
  using K = BlockKernel<Arch, Model>;
  const K k(list, ps, domain, mat, dt, st);
  for (std::int64_t p = s0; p < s1; p += K::W) k(p, q[0], q[1], q[2], q[3], qoff);
}

// virial_terms_simd's blocks for one architecture: the branch as BlockKernel computes it.
template <class Arch>
void virial_terms_blocks(const PairList& list, const ParticleStore& ps, const Domain& domain,
                         const PairState& st, std::int64_t s0, std::int64_t s1,
                         double* const* t) {
  using B = xsimd::batch<double, Arch>;
  constexpr std::int64_t W = static_cast<std::int64_t>(B::size);
  using Lanes = std::make_index_sequence<B::size>;
  const MinImage box(domain);
  const double *x = ps.x.data(), *y = ps.y.data(), *z = ps.z.data();
  const double *fx = st.fx.data(), *fy = st.fy.data(), *fz = st.fz.data(), *fn = st.fn.data();
  const B zero(0.0);
  for (std::int64_t p = s0; p < s1; p += W) {
    const FirstMembers<Arch> gi(list.pair_i.data() + p, ps.n);
    const std::int32_t* J = list.pair_j.data() + p;
    auto gj = [&](const double* a) {
      return make_batch<B>([&](std::size_t l) { return a[J[l]]; }, Lanes{});
    };
    const auto [dx, dy, dz] = block_branch<B>(gi, gj, x, y, z, box);
    const std::int64_t k = p - s0;
    const auto touching = B::load_unaligned(fn + p) > zero;
    xsimd::select(touching, (-B::load_unaligned(fx + p)) * dx, zero).store_unaligned(t[0] + k);
    xsimd::select(touching, (-B::load_unaligned(fy + p)) * dy, zero).store_unaligned(t[1] + k);
    xsimd::select(touching, (-B::load_unaligned(fz + p)) * dz, zero).store_unaligned(t[2] + k);
  }
}

}  // namespace tamp::simd_detail

// Explicit instantiations for one architecture, in that architecture's translation unit:
// fn_name (whole list), fn_name##_range (blocks of one fused-gather chunk) and fn_name##_lanes,
// for every model of TAMP_CONTACT_MODELS.
#define TAMP_SIMD_INSTANTIATE_MODEL(Model, name, tangential, sliding, Arch, fn_name)          \
  template std::int64_t fn_name<Model>(const PairList&, const ParticleStore&, const Domain&, \
                                       const HertzMaterial&, double, PairState&);            \
  template void fn_name##_range<Model>(const PairList&, const ParticleStore&, const Domain&, \
                                       const HertzMaterial&, double, PairState&,             \
                                       std::int64_t, std::int64_t, double* const*,           \
                                       std::int64_t);
#define TAMP_SIMD_INSTANTIATE(Arch, fn_name)                                                   \
  namespace tamp::simd_detail {                                                               \
  template <class Model>                                                                      \
  std::int64_t fn_name(const PairList& l, const ParticleStore& ps, const Domain& d,           \
                       const HertzMaterial& m, double dt, PairState& st) {                    \
    return pair_forces_blocks<Arch, Model>(l, ps, d, m, dt, st);                              \
  }                                                                                           \
  template <class Model>                                                                      \
  void fn_name##_range(const PairList& l, const ParticleStore& ps, const Domain& d,           \
                       const HertzMaterial& m, double dt, PairState& st, std::int64_t s0,     \
                       std::int64_t s1, double* const* q, std::int64_t qoff) {                \
    pair_forces_blocks_range<Arch, Model>(l, ps, d, m, dt, st, s0, s1, q, qoff);              \
  }                                                                                           \
  std::int64_t fn_name##_lanes() {                                                            \
    return static_cast<std::int64_t>(xsimd::batch<double, Arch>::size);                       \
  }                                                                                           \
  void fn_name##_virial(const PairList& l, const ParticleStore& ps, const Domain& d,          \
                        const PairState& st, std::int64_t s0, std::int64_t s1,                \
                        double* const* t) {                                                   \
    virial_terms_blocks<Arch>(l, ps, d, st, s0, s1, t);                                       \
  }                                                                                           \
  TAMP_CONTACT_MODELS(TAMP_SIMD_INSTANTIATE_MODEL, Arch, fn_name)                             \
  }
