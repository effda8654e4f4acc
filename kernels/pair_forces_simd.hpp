// SIMD pair forces (xsimd), chosen at run time for the best instruction set the CPU has
// (SSE2, AVX2 or AVX-512F; each compiled in its own translation unit with that ISA's flags, so
// the default build runs on any x86-64). Non-viscous models only: the viscous variants keep the
// scalar kernel (default off, and not worth a second code path until measured).
//
// Same arithmetic in the same order as the scalar pair_forces_range, and the build forbids
// FMA contraction (-ffp-contract=off): every lane gives the bit-identical result of the scalar
// kernel, so results do not depend on the SIMD width, the CPU or the thread count.
#pragma once
#include <cstdint>

#include "pair_forces.hpp"

namespace tamp {

// The kernel a request resolves to on this CPU: "avx512f", "avx2", "sse2" or "scalar". An
// empty or null request (the default) means the best of AVX-512F and AVX2, else the scalar
// kernel; a named ISA the CPU lacks falls back to the best available.
const char* simd_arch_name(const char* requested = nullptr);
bool simd_arch_available(const char* name);

// Forces of pairs [0, k W) in SIMD batches of W lanes, k W the largest multiple of W <= the
// pair count; returns k W (0 when the scalar kernel is the choice). Callers finish the tail
// with pair_forces_range.
template <class Model>
std::int64_t pair_forces_simd(const PairList& list, const ParticleStore& ps, const Domain& domain,
                              const HertzMaterial& mat, double dt, PairState& st,
                              const char* isa = nullptr);

// Lanes of the kernel `isa` resolves to (0: the scalar kernel).
std::int64_t simd_lanes(const char* isa = nullptr);

// SIMD blocks [s0, s1) (multiples of simd_lanes(isa)) on the calling thread, the torque
// factors and overlaps (Mindlin models) written to q[0..3] at index p - qoff, where
// p - qoff is a multiple of the lanes for each block start p.
template <class Model>
void pair_forces_simd_range(const PairList& list, const ParticleStore& ps, const Domain& domain,
                            const HertzMaterial& mat, double dt, PairState& st, std::int64_t s0,
                            std::int64_t s1, double* const* q, std::int64_t qoff,
                            const char* isa = nullptr);

// The diagonal terms of the contact virial of pairs [s0, s1) (multiples of simd_lanes(isa),
// which must be > 0): t[a][p - s0] = -f_a l_a for a touching pair (st.fn > 0), +0 for the
// others; f the pair's stored force (st.fx, fy, fz) and l the branch from its first to its
// second member with the minimum image, lane by lane the scalar pair_branch and product, so
// the same bits (runtime/measure/reductions.cpp sums them).
void virial_terms_simd(const PairList& list, const ParticleStore& ps, const Domain& domain,
                       const PairState& st, std::int64_t s0, std::int64_t s1, double* const* t,
                       const char* isa = nullptr);

// pair_forces with the SIMD body where it applies, the scalar kernel for the tail.
template <class Model>
void pair_forces_fast(const PairList& list, const ParticleStore& ps, const Domain& domain,
                      const HertzMaterial& mat, double dt, PairState& st,
                      const char* isa = nullptr) {
  const std::int64_t done = pair_forces_simd<Model>(list, ps, domain, mat, dt, st, isa);
  pair_forces_range<Model, false>(done, list.size(), list, ps, domain, mat, dt, st);
}

inline constexpr std::int64_t kFusedChunk = 256;  // pairs: ~23 kB of outputs and springs

// Adds the seconds from its construction to its destruction to *out (if not null).
struct PartClock {
  double* out;
  double t0;
  explicit PartClock(double* o) : out(o), t0(o ? wall_seconds() : 0.0) {}
  ~PartClock() {
    if (out) *out += wall_seconds() - t0;
  }
  PartClock(const PartClock&) = delete;
  PartClock& operator=(const PartClock&) = delete;
};

struct NoPartAfter {  // pair_forces_gathered's default: nothing after a part
  void operator()(std::int64_t, std::int64_t) const {}
};

// The pair forces and their gather into particle forces (and torques) in one parallel region
// (host, SIMD, non-viscous), for a list with the host gather partition (list.backward); each
// part's thread computes the part's own pairs and sums its rows; after the barrier, thread u
// adds slice u of every part's foreign pairs (those of later parts whose second member the
// part owns, PairList::foreign_cut), so that no thread waits while another adds them all.
// A chunk of pairs at a time, the chunk's rows summed while its outputs are in L1: the sums
// read no pair output back from memory, and the torque factors of the Mindlin models never go
// there (only those of pairs gathered across a part boundary). A part that had fewer
// touching pairs than particles at the last step (detail::sparse_part on the previous fn)
// computes its pairs and then sums only the touching ones, as gather_forces does. Pair
// forces, springs and fn are stored as by pair_forces_fast.
// Same kernel, same sums in the same order: the bits of pair_forces_fast + gather_forces.
// Returns false (and does nothing) where it does not apply: no SIMD kernel on this CPU, or a
// list without the partition for these particles.
// `part_done(b0, b1)` runs on a slice's thread once the pair sums of the slice's particles
// [b0, b1) are final (after their foreign pairs): what else adds to those particles' forces
// (the walls) joins the region instead of opening its own.
// `part_seconds` (optional, kPartSecondsStride doubles per part) gains each part's wall time
// before the barrier, what the other parts wait for (Scene balances the parts with it).
// `all_done(i0, i1)` (optional) runs after a further barrier, when every force is final, on
// each thread for its even share of the particles (Scene::step's integration: parts balanced
// by pair cost can hold very different numbers of particles).
inline constexpr std::int64_t kPartSecondsStride = 8;  // one cache line a part: no false sharing
template <class Model, class After = NoPartAfter, class All = detail::NoRanges>
bool pair_forces_gathered(const PairList& list, ParticleStore& ps, const Domain& domain,
                          const HertzMaterial& mat, double dt, PairState& st,
                          const char* isa = nullptr, const After& part_done = {},
                          double* part_seconds = nullptr, const All& all_done = {}) {
  constexpr bool T = Model::tangential;
  const std::int64_t W = simd_lanes(isa);
  const bool parts_ok = list.part_start.size() >= 2 && list.part_start.back() == ps.n &&
                        list.backward && list.pair_i.size() == list.pair_j.size() &&
                        static_cast<std::int64_t>(list.row_start.size()) == ps.n + 1 &&
                        st.fn.size() >= static_cast<std::size_t>(list.size()) &&
                        list.foreign_cut.size() == list.part_start.size() *
                                                       (list.part_start.size() - 1) &&
                        list.foreign_split.size() == list.foreign_cut.size();
  if (W <= 0 || !parts_ok || kFusedChunk % W != 0) return false;
  const detail::GatherView v(list, st, ps);
  const std::int64_t* ps0 = list.part_start.data();
  const std::int64_t parts = static_cast<std::int64_t>(list.part_start.size()) - 1;
  double* const keep[4] = {st.qx.data(), st.qy.data(), st.qz.data(), st.ov.data()};
  const PairList* lp = &list;
  const ParticleStore* pp = &ps;
  const Domain* dp = &domain;
  const HertzMaterial* mp = &mat;
  PairState* sp = &st;
  const auto own = [=](std::int64_t t) {
        const std::int64_t b0 = ps0[t], b1 = ps0[t + 1];
        if (b0 == b1) return;
        const PartClock clock(part_seconds ? part_seconds + kPartSecondsStride * t : nullptr);
        const std::int64_t P0 = v.rs[b0], P1 = v.rs[b1];
        // Pairs [p0, p1): the SIMD blocks inside, the scalar kernel for the ends.
        auto kernel = [&](std::int64_t p0, std::int64_t p1, double* const* q,
                          std::int64_t qoff, auto&& after) {
          const std::int64_t s0 = std::min(p1, (p0 + W - 1) / W * W);
          const std::int64_t s1 = std::max(s0, p1 / W * W);
          if (p0 < s0) {
            pair_forces_range<Model, false>(p0, s0, *lp, *pp, *dp, *mp, dt, *sp);
            after(p0, s0, keep, 0, nullptr);
          }
          if (s0 < s1) {
            pair_forces_simd_range<Model>(*lp, *pp, *dp, *mp, dt, *sp, s0, s1, q, qoff, isa);
            after(s0, s1, q, qoff, keep);
          }
          if (s1 < p1) {
            pair_forces_range<Model, false>(s1, p1, *lp, *pp, *dp, *mp, dt, *sp);
            after(s1, p1, keep, 0, nullptr);
          }
        };
        if (detail::sparse_part(v.fn, P0, P1, b1 - b0)) {
          kernel(P0, P1, keep, 0, [](auto...) {});
          v.touching_rows<T>(parts, b0, b1);
          return;
        }
        constexpr std::int64_t kBuf = kFusedChunk + 64;
        // Torque factors and overlaps, rows kBuf apart: the walk reads all four from one
        // base register (Mindlin models; the frictionless kernel leaves them alone).
        alignas(64) double buf[4][kBuf];
        double* const q[4] = {buf[0], buf[1], buf[2], buf[3]};
        detail::RowWalk<T, kBuf> w(v, b0, b1, parts);
        auto walk = [&](std::int64_t p0, std::int64_t p1, const double* const* qq,
                        std::int64_t qoff, double* const* kp) { w.pairs(p0, p1, qq, qoff, kp); };
        for (std::int64_t q0 = P0, q1; q0 < P1; q0 = q1) {
          q1 = std::min(P1, (q0 / kFusedChunk + 1) * kFusedChunk);
          kernel(q0, q1, q, q0 / 64 * 64, walk);
        }
        w.finish();
      };
  // Slice u of every part's foreign pairs, then what else adds to the slice's particles.
  const std::int64_t* cut = list.foreign_cut.data();
  const std::int64_t* split = list.foreign_split.data();
  const auto foreign = [=](std::int64_t u) {
    for (std::int64_t t = 0, o = u; t < parts; ++t, o += parts + 1) {
      v.touching_foreign<T>(cut[o], cut[o + 1]);
      if (split[o] < split[o + 1]) part_done(split[o], split[o + 1]);
    }
  };
  if constexpr (std::is_same_v<All, detail::NoRanges>) parallel_for_then(parts, own, foreign);
  else parallel_for_then_ranges(parts, own, foreign, ps.n, all_done);
  return true;
}

}  // namespace tamp
