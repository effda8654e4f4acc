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

// pair_forces with the SIMD body where it applies, the scalar kernel for the tail.
template <class Model>
void pair_forces_fast(const PairList& list, const ParticleStore& ps, const Domain& domain,
                      const HertzMaterial& mat, double dt, PairState& st,
                      const char* isa = nullptr) {
  const std::int64_t done = pair_forces_simd<Model>(list, ps, domain, mat, dt, st, isa);
  pair_forces_range<Model, false>(done, list.size(), list, ps, domain, mat, dt, st);
}

}  // namespace tamp
