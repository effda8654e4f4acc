// Run-time choice of the SIMD pair kernel: the widest ISA this CPU supports among those built.
#include <string>
#include <xsimd/xsimd.hpp>

#include "kernels/pair_forces_simd.hpp"

namespace tamp {
namespace simd_detail {
#define TAMP_SIMD_DECLARE(fn_name)                                                       \
  template <class Model>                                                                \
  std::int64_t fn_name(const PairList&, const ParticleStore&, const Domain&,            \
                       const HertzMaterial&, double, PairState&);                       \
  template <class Model>                                                                \
  void fn_name##_range(const PairList&, const ParticleStore&, const Domain&,            \
                       const HertzMaterial&, double, PairState&, std::int64_t,          \
                       std::int64_t, double* const*, std::int64_t);                     \
  std::int64_t fn_name##_lanes();                                                        \
  void fn_name##_virial(const PairList&, const ParticleStore&, const Domain&,            \
                        const PairState&, std::int64_t, std::int64_t, double* const*);
TAMP_SIMD_DECLARE(blocks_sse2)
TAMP_SIMD_DECLARE(blocks_avx2)
TAMP_SIMD_DECLARE(blocks_avx512f)
#undef TAMP_SIMD_DECLARE

enum class Isa { sse2, avx2, avx512f };
Isa best_isa() {
  static const Isa isa = [] {
    const auto a = xsimd::available_architectures();
    if (a.avx512f) return Isa::avx512f;
    if (a.avx2) return Isa::avx2;
    return Isa::sse2;
  }();
  return isa;
}
}  // namespace simd_detail

namespace {
simd_detail::Isa isa_from_name(const char* name) {
  using simd_detail::Isa;
  if (name == nullptr || *name == 0) return simd_detail::best_isa();
  const std::string n(name);
  const Isa want = n == "avx512f" ? Isa::avx512f : n == "avx2" ? Isa::avx2 : Isa::sse2;
  // Never run an ISA the CPU lacks: fall back to the best one available.
  return static_cast<int>(want) <= static_cast<int>(simd_detail::best_isa()) ? want
                                                                             : simd_detail::best_isa();
}
}  // namespace

bool simd_arch_available(const char* name) {
  const auto a = xsimd::available_architectures();
  const std::string n(name);
  return n == "sse2" ? a.sse2 != 0 : n == "avx2" ? a.avx2 != 0 : n == "avx512f" ? a.avx512f != 0 : false;
}

// Automatic choice skips SSE2: two lanes do not pay for the lane-by-lane gathers (slower than
// the scalar kernel, docs/performance.md, "Where a step's time goes"); it runs only when asked
// for by name.
bool automatic_scalar(const char* requested) {
  return (requested == nullptr || *requested == 0) && simd_detail::best_isa() == simd_detail::Isa::sse2;
}

const char* simd_arch_name(const char* requested) {
  if (automatic_scalar(requested)) return "scalar";
  switch (isa_from_name(requested)) {
    case simd_detail::Isa::avx512f: return "avx512f";
    case simd_detail::Isa::avx2: return "avx2";
    case simd_detail::Isa::sse2: return "sse2";
  }
  return "?";
}

template <class Model>
std::int64_t pair_forces_simd(const PairList& l, const ParticleStore& ps, const Domain& d,
                              const HertzMaterial& m, double dt, PairState& st,
                              const char* isa) {
  if (automatic_scalar(isa)) return 0;
  switch (isa_from_name(isa)) {
    case simd_detail::Isa::avx512f: return simd_detail::blocks_avx512f<Model>(l, ps, d, m, dt, st);
    case simd_detail::Isa::avx2: return simd_detail::blocks_avx2<Model>(l, ps, d, m, dt, st);
    case simd_detail::Isa::sse2: return simd_detail::blocks_sse2<Model>(l, ps, d, m, dt, st);
  }
  return 0;
}

std::int64_t simd_lanes(const char* isa) {
  if (automatic_scalar(isa)) return 0;
  switch (isa_from_name(isa)) {
    case simd_detail::Isa::avx512f: return simd_detail::blocks_avx512f_lanes();
    case simd_detail::Isa::avx2: return simd_detail::blocks_avx2_lanes();
    case simd_detail::Isa::sse2: return simd_detail::blocks_sse2_lanes();
  }
  return 0;
}

template <class Model>
void pair_forces_simd_range(const PairList& l, const ParticleStore& ps, const Domain& d,
                            const HertzMaterial& m, double dt, PairState& st, std::int64_t s0,
                            std::int64_t s1, double* const* q, std::int64_t qoff,
                            const char* isa) {
  switch (isa_from_name(isa)) {
    case simd_detail::Isa::avx512f:
      return simd_detail::blocks_avx512f_range<Model>(l, ps, d, m, dt, st, s0, s1, q, qoff);
    case simd_detail::Isa::avx2:
      return simd_detail::blocks_avx2_range<Model>(l, ps, d, m, dt, st, s0, s1, q, qoff);
    case simd_detail::Isa::sse2:
      return simd_detail::blocks_sse2_range<Model>(l, ps, d, m, dt, st, s0, s1, q, qoff);
  }
}

void virial_terms_simd(const PairList& l, const ParticleStore& ps, const Domain& d,
                       const PairState& st, std::int64_t s0, std::int64_t s1, double* const* t,
                       const char* isa) {
  switch (isa_from_name(isa)) {
    case simd_detail::Isa::avx512f: return simd_detail::blocks_avx512f_virial(l, ps, d, st, s0, s1, t);
    case simd_detail::Isa::avx2: return simd_detail::blocks_avx2_virial(l, ps, d, st, s0, s1, t);
    case simd_detail::Isa::sse2: return simd_detail::blocks_sse2_virial(l, ps, d, st, s0, s1, t);
  }
}

#define TAMP_SIMD_MODEL(Model, ...)                                                          \
  template void pair_forces_simd_range<Model>(const PairList&, const ParticleStore&,        \
                                              const Domain&, const HertzMaterial&, double,  \
                                              PairState&, std::int64_t, std::int64_t,      \
                                              double* const*, std::int64_t, const char*);  \
  template std::int64_t pair_forces_simd<Model>(const PairList&, const ParticleStore&,      \
                                                const Domain&, const HertzMaterial&, double, \
                                                PairState&, const char*);
TAMP_CONTACT_MODELS(TAMP_SIMD_MODEL)
#undef TAMP_SIMD_MODEL

}  // namespace tamp
