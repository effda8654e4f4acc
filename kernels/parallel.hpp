// Loop and reduction helpers shared by all kernels.
//
// Determinism: results must not depend on the number of threads. Every kernel writes only
// its own slot (pair, particle or block), and every reduction sums fixed-size blocks whose
// boundaries do not depend on the thread count, then adds the block sums serially.
#pragma once
#include <cstddef>
#include <cstdint>
#include <type_traits>
#include <utility>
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

// Wall-clock seconds from an arbitrary origin (0 without OpenMP).
inline double wall_seconds() {
#if defined(_OPENMP)
  return omp_get_wtime();
#else
  return 0.0;
#endif
}

// f(i) for i in [0, n) on the OpenMP threads (static schedule), or inline on one thread: an
// OpenMP region costs a futex system call even with one thread (docs/performance.md, "Tuned
// constants"). Each thread runs its own copy of f: with captures by value, the copy is a local
// the loop's stores cannot alias, so its constants stay in registers (a shared closure is
// reloaded after every store to a double).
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

// The calling thread's number in its team (0 outside a parallel region or without OpenMP).
inline int thread_num() {
#if defined(_OPENMP)
  return omp_get_thread_num();
#else
  return 0;
#endif
}

namespace detail {
struct NoRanges {  // two_loops' default third stage: none
  void operator()(std::int64_t, std::int64_t) const {}
};

// Thread t's share [i0, i1) of [0, n) in libgomp's split for schedule(static).
inline void static_share(std::int64_t n, std::int64_t nt, std::int64_t t, std::int64_t& i0,
                         std::int64_t& i1) {
  const std::int64_t q = n / nt, extra = n % nt;
  i0 = t * q + (t < extra ? t : extra);
  i1 = i0 + q + (t < extra);
}

// f(i) for i in [0, n), then g(j) for j in [0, m): two static loops in one parallel region,
// with a barrier between them if g depends on f; then, if H is not NoRanges, a barrier and
// h(i0, i1) on each thread for its share of [0, k).
template <bool Barrier, class F, class G, class H = NoRanges>
void two_loops(std::int64_t n, const F& f, std::int64_t m, const G& g, std::int64_t k = 0,
               const H& h = {}) {
  constexpr bool third = !std::is_same_v<H, NoRanges>;
#if defined(_OPENMP)
  if ((n > 1 || m > 1 || k > 1) && omp_get_max_threads() > 1) {
#pragma omp parallel
    {
      F f1 = f;
      G g1 = g;
#pragma omp for schedule(static) nowait
      for (std::int64_t i = 0; i < n; ++i) f1(i);
      if constexpr (Barrier) {
#pragma omp barrier
      }
#pragma omp for schedule(static)
      for (std::int64_t j = 0; j < m; ++j) g1(j);
      if constexpr (third) {
        std::int64_t i0, i1;
        static_share(k, omp_get_num_threads(), omp_get_thread_num(), i0, i1);
        h(i0, i1);
      }
    }
    return;
  }
#endif
  F f1 = f;
  G g1 = g;
  for (std::int64_t i = 0; i < n; ++i) f1(i);
  for (std::int64_t j = 0; j < m; ++j) g1(j);
  if constexpr (third) h(std::int64_t{0}, k);
}
}  // namespace detail

// f(i) for every i in [0, n), then g(i) for every i: two loops in one parallel region, the
// barrier between them instead of a second region.
template <class F, class G>
void parallel_for_then(std::int64_t n, const F& f, const G& g) {
  detail::two_loops<true>(n, f, n, g);
}

// parallel_for_then, and after a further barrier h(i0, i1) on each thread for its share of
// [0, k) (the split of a static loop over k): a third stage that needs all of g done, in the
// same region.
template <class F, class G, class H>
void parallel_for_then_ranges(std::int64_t n, const F& f, const G& g, std::int64_t k,
                              const H& h) {
  detail::two_loops<true>(n, f, n, g, k, h);
}

// f(i) for i in [0, n) and g(j) for j in [0, m), independent of each other: two static
// loops in one parallel region, with no barrier between them.
template <class F, class G>
void parallel_for_both(std::int64_t n, const F& f, std::int64_t m, const G& g) {
  detail::two_loops<false>(n, f, m, g);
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

// parallel_for_simd that also returns the largest of the values f(i) returns (0 if none is
// larger): a max is exact in any order, so the result does not depend on the threads.
template <class F>
double parallel_for_simd_max(std::int64_t n, const F& f) {
  double m = 0.0;
#if defined(_OPENMP)
  if (n > 1 && omp_get_max_threads() > 1) {
#pragma omp parallel reduction(max : m)
    {
      F g = f;
      // libgomp's split for schedule(static): the same particles on the same thread as in the
      // other loops (a reduction clause cannot name this region's private m on an omp for).
      std::int64_t i0, i1;
      detail::static_share(n, omp_get_num_threads(), omp_get_thread_num(), i0, i1);
      double mt = 0.0;
#pragma omp simd reduction(max : mt)
      for (std::int64_t i = i0; i < i1; ++i) {
        const double v = g(i);
        mt = v > mt ? v : mt;
      }
      m = mt > m ? mt : m;
    }
    return m;
  }
#endif
  F g = f;
#if defined(_OPENMP)
#pragma omp simd reduction(max : m)
#endif
  for (std::int64_t i = 0; i < n; ++i) {
    const double v = g(i);
    m = v > m ? v : m;
  }
  return m;
}

namespace detail {
inline std::int64_t reduce_blocks(std::int64_t n) { return (n + kReduceBlock - 1) / kReduceBlock; }
// Sum of f(i) over block b of [0, n), in index order.
template <class T, class F>
T block_partial(F& f, std::int64_t b, std::int64_t n) {
  T s{};
  const std::int64_t e = (b + 1) * kReduceBlock < n ? (b + 1) * kReduceBlock : n;
  for (std::int64_t i = b * kReduceBlock; i < e; ++i) s += f(i);
  return s;
}
template <class T>
T add_in_order(const std::vector<T>& partial, std::int64_t nb) {
  T total{};
  for (std::int64_t b = 0; b < nb; ++b) total += partial[static_cast<std::size_t>(b)];
  return total;
}
}  // namespace detail

// Deterministic sum of f(i) over [0, n) for a value type with += (double or small struct).
template <class T, class F>
T block_sum(std::int64_t n, F&& f) {
  const std::int64_t nb = detail::reduce_blocks(n);
  std::vector<T> partial(static_cast<std::size_t>(nb > 0 ? nb : 1), T{});
  parallel_for(nb, [&](std::int64_t b) {
    partial[static_cast<std::size_t>(b)] = detail::block_partial<T>(f, b, n);
  });
  return detail::add_in_order(partial, nb);
}

// block_sum<T>(n, f) and block_sum<U>(m, g) in one parallel region, each to the bit.
template <class T, class U, class F, class G>
std::pair<T, U> block_sums(std::int64_t n, F&& f, std::int64_t m, G&& g) {
  const std::int64_t nb = detail::reduce_blocks(n), mb = detail::reduce_blocks(m);
  std::vector<T> pf(static_cast<std::size_t>(nb > 0 ? nb : 1), T{});
  std::vector<U> pg(static_cast<std::size_t>(mb > 0 ? mb : 1), U{});
  T* a = pf.data();
  U* c = pg.data();
  parallel_for_both(
      nb, [&](std::int64_t b) { a[b] = detail::block_partial<T>(f, b, n); },
      mb, [&](std::int64_t b) { c[b] = detail::block_partial<U>(g, b, m); });
  return {detail::add_in_order(pf, nb), detail::add_in_order(pg, mb)};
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
