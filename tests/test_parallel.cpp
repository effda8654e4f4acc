// kernels/parallel.hpp: block sums and the parallel max to the bit on any thread count.
#include <gtest/gtest.h>
#include <omp.h>

#include <cmath>
#include <cstring>

#include "kernels/parallel.hpp"
#include "test_util.hpp"

using namespace tamp;

// block_sums gives each sum the bits of its own block_sum, and parallel_for_simd_max the
// exact max, on 1, 2 and 3 threads; the sums are of terms of mixed magnitude, so any other
// order of addition would show in the last bits.
TEST(ParallelHelpers, BlockSumsAndMaxMatchSeparatePasses) {
  std::mt19937_64 g(3);
  const std::int64_t n = 10000, m = 5003;
  std::vector<double> a(n), b(m);
  for (auto& v : a) v = std::ldexp(static_cast<double>(g() >> 11), -static_cast<int>(g() % 60));
  for (auto& v : b) v = static_cast<double>(g() >> 11) * 0x1p-40 - 4096.0;
  const int saved = omp_get_max_threads();
  for (int threads : {1, 2, 3}) {
    omp_set_num_threads(threads);
    const double sa = block_sum<double>(n, [&](std::int64_t i) { return a[i]; });
    const double sb = block_sum<double>(m, [&](std::int64_t i) { return b[i]; });
    const auto [ta, tb] = block_sums<double, double>(
        n, [&](std::int64_t i) { return a[i]; }, m, [&](std::int64_t i) { return b[i]; });
    EXPECT_EQ(std::memcmp(&sa, &ta, sizeof sa), 0) << threads;
    EXPECT_EQ(std::memcmp(&sb, &tb, sizeof sb), 0) << threads;
    std::vector<double> twice(n, 0.0);
    double* tw = twice.data();
    const double* pa = a.data();
    const double mx = parallel_for_simd_max(n, [=](std::int64_t i) {
      tw[i] = 2.0 * pa[i];  // the element-wise work still happens for every index
      return pa[i];
    });
    EXPECT_EQ(mx, *std::max_element(a.begin(), a.end())) << threads;
    for (std::int64_t i = 0; i < n; ++i) ASSERT_EQ(twice[i], 2.0 * a[i]);
  }
  omp_set_num_threads(saved);
  EXPECT_EQ(parallel_for_simd_max(0, [](std::int64_t) { return 1.0; }), 0.0);
}
