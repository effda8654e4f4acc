// Loop and reduction helpers shared by all kernels.
//
// Determinism: results must not depend on the number of threads. Every kernel writes only
// its own slot (pair, particle or block), and every reduction sums fixed-size blocks whose
// boundaries do not depend on the thread count, then adds the block sums serially.
#pragma once
#include <cstddef>
#include <cstdint>
#include <vector>

#if defined(_OPENMP)
#include <omp.h>
#endif

// TAMP_TARGET_FOR(clauses) marks a hot loop. With TAMP_OFFLOAD it is an OpenMP target region
// whose map clauses name every array the loop touches: an array already resident on the device
// (target enter data, see device.hpp) is not copied, one that is not is copied in and out, so
// the loop is correct either way. Without offload it is a plain static-schedule host loop.
#if defined(TAMP_OFFLOAD)
#define TAMP_PRAGMA(...) _Pragma(#__VA_ARGS__)
#define TAMP_TARGET_FOR(...) TAMP_PRAGMA(omp target teams distribute parallel for __VA_ARGS__)
#define TAMP_TARGET_FOR_SIMD(...) TAMP_TARGET_FOR(__VA_ARGS__)
#define TAMP_TARGET_FOR_MAX(var, ...) \
  TAMP_PRAGMA(omp target teams distribute parallel for reduction(max : var) __VA_ARGS__)
#elif defined(_OPENMP)
#define TAMP_PRAGMA(...) _Pragma(#__VA_ARGS__)
#define TAMP_TARGET_FOR(...) TAMP_PRAGMA(omp parallel for schedule(static))
// Element-wise loops (each iteration reads and writes only its own index): vectorised on the
// host, which the compiler does not do by itself past a few arrays that might overlap.
// Element-wise arithmetic is exact in any lane, so results keep every bit.
#define TAMP_TARGET_FOR_SIMD(...) TAMP_PRAGMA(omp parallel for simd schedule(static))
#define TAMP_TARGET_FOR_MAX(var, ...) TAMP_PRAGMA(omp parallel for simd reduction(max : var))
#else
#define TAMP_TARGET_FOR(...)
#define TAMP_TARGET_FOR_SIMD(...)
#define TAMP_TARGET_FOR_MAX(var, ...)
#endif

#if defined(_OPENMP)
#define TAMP_HOST_PARALLEL_FOR _Pragma("omp parallel for schedule(static)")
#else
#define TAMP_HOST_PARALLEL_FOR
#endif

namespace tamp {

inline constexpr std::int64_t kReduceBlock = 2048;

// Threads a parallel region would get (1 without OpenMP).
inline int max_threads() {
#if defined(_OPENMP)
  return omp_get_max_threads();
#else
  return 1;
#endif
}

// f(i) for i in [0, n) on the OpenMP threads (static schedule), or inline on one thread: an
// OpenMP region costs a futex system call even with one thread (2-7 us on the 2-core VM, a few
// per cent of a FIRE step at 8000 spheres). Each thread runs its own copy of f: with captures
// by value, the copy is a local the loop's stores cannot alias, so its constants stay in
// registers (a shared closure is reloaded after every store to a double).
template <class F>
void parallel_for(std::int64_t n, const F& f) {
#if defined(_OPENMP)
  if (n > 1 && omp_get_max_threads() > 1) {
#pragma omp parallel
    {
      F g = f;
#pragma omp for schedule(static)
      for (std::int64_t i = 0; i < n; ++i) g(i);
    }
    return;
  }
#endif
  F g = f;
  for (std::int64_t i = 0; i < n; ++i) g(i);
}

// f(i) for every i in [0, n), then g(i) for every i: two loops in one parallel region, the
// barrier between them instead of a second region.
template <class F, class G>
void parallel_for_then(std::int64_t n, const F& f, const G& g) {
#if defined(_OPENMP)
  if (n > 1 && omp_get_max_threads() > 1) {
#pragma omp parallel
    {
      F f1 = f;
      G g1 = g;
#pragma omp for schedule(static)
      for (std::int64_t i = 0; i < n; ++i) f1(i);
#pragma omp for schedule(static)
      for (std::int64_t i = 0; i < n; ++i) g1(i);
    }
    return;
  }
#endif
  F f1 = f;
  G g1 = g;
  for (std::int64_t i = 0; i < n; ++i) f1(i);
  for (std::int64_t i = 0; i < n; ++i) g1(i);
}

// parallel_for for element-wise bodies (f(i) reads and writes only index i), vectorised too.
template <class F>
void parallel_for_simd(std::int64_t n, const F& f) {
#if defined(_OPENMP)
  if (n > 1 && omp_get_max_threads() > 1) {
#pragma omp parallel
    {
      F g = f;
#pragma omp for simd schedule(static)
      for (std::int64_t i = 0; i < n; ++i) g(i);
    }
    return;
  }
#endif
  F g = f;
#if defined(_OPENMP)
#pragma omp simd
#endif
  for (std::int64_t i = 0; i < n; ++i) g(i);
}

// Deterministic sum of f(i) over [0, n) for a value type with += (double or small struct).
template <class T, class F>
T block_sum(std::int64_t n, F&& f) {
  const std::int64_t nb = (n + kReduceBlock - 1) / kReduceBlock;
  std::vector<T> partial(static_cast<std::size_t>(nb > 0 ? nb : 1), T{});
  parallel_for(nb, [&](std::int64_t b) {
    T s{};
    const std::int64_t e = (b + 1) * kReduceBlock < n ? (b + 1) * kReduceBlock : n;
    for (std::int64_t i = b * kReduceBlock; i < e; ++i) s += f(i);
    partial[static_cast<std::size_t>(b)] = s;
  });
  T total{};
  for (std::int64_t b = 0; b < nb; ++b) total += partial[static_cast<std::size_t>(b)];
  return total;
}

// Deterministic max of f(i) over [0, n).
template <class F>
double block_max(std::int64_t n, F&& f) {
  const std::int64_t nb = (n + kReduceBlock - 1) / kReduceBlock;
  std::vector<double> partial(static_cast<std::size_t>(nb > 0 ? nb : 1), 0.0);
  parallel_for(nb, [&](std::int64_t b) {
    double s = 0.0;
    const std::int64_t e = (b + 1) * kReduceBlock < n ? (b + 1) * kReduceBlock : n;
    for (std::int64_t i = b * kReduceBlock; i < e; ++i) {
      double v = f(i);
      s = v > s ? v : s;
    }
    partial[static_cast<std::size_t>(b)] = s;
  });
  double m = 0.0;
  for (double v : partial) m = v > m ? v : m;
  return m;
}

}  // namespace tamp
