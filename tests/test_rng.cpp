// Tests for runtime/scene/rng.hpp: the generator's streams against the reference code.
#include <gtest/gtest.h>

#include <array>
#include <cstdint>
#include <stdexcept>

#include "runtime/scene/rng.hpp"

namespace tamp {
namespace {

// ---------------------------------------------------------------------------------------------
// RNG. Expected values come from Vigna's public-domain reference C code
// (https://prng.di.unimi.it/splitmix64.c and xoshiro256starstar.c), compiled with gcc -O2:
//
//   static uint64_t x;  /* splitmix64 */
//   uint64_t sm_next(void) { uint64_t z = (x += 0x9e3779b97f4a7c15);
//     z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9; z = (z ^ (z >> 27)) * 0x94d049bb133111eb;
//     return z ^ (z >> 31); }
//   static uint64_t s[4];  /* xoshiro256** */
//   uint64_t next(void) { const uint64_t result = rotl(s[1] * 5, 7) * 9;
//     const uint64_t t = s[1] << 17; s[2] ^= s[0]; s[3] ^= s[1]; s[1] ^= s[2]; s[0] ^= s[3];
//     s[2] ^= t; s[3] = rotl(s[3], 45); return result; }
//   main: x = 1; for (i = 0; i < 4; i++) s[i] = sm_next(); then print next() six times.
//
// The {1, 2, 3, 4} vector also matches the published test vector of the Rust rand_xoshiro crate.
// ---------------------------------------------------------------------------------------------

TEST(Rng, Splitmix64MatchesReference) {
  std::uint64_t x = 0;
  EXPECT_EQ(Rng::splitmix64(x), 0xe220a8397b1dcdafULL);
}

TEST(Rng, SeedOneMatchesReference) {
  Rng rng(1);
  const Rng::State expected_state = {0x910a2dec89025cc1ULL, 0xbeeb8da1658eec67ULL,
                                     0xf893a2eefb32555eULL, 0x71c18690ee42c90bULL};
  EXPECT_EQ(rng.state(), expected_state);
  const std::uint64_t expected[] = {12966619160104079557ULL, 9600361134598540522ULL,
                                    10590380919521690900ULL, 7218738570589545383ULL,
                                    12860671823995680371ULL, 2648436617965840162ULL};
  for (std::uint64_t e : expected) EXPECT_EQ(rng.next(), e);
}

TEST(Rng, StateOneTwoThreeFourMatchesReference) {
  Rng rng(0);
  rng.set_state({1, 2, 3, 4});
  const std::uint64_t expected[] = {11520ULL,
                                    0ULL,
                                    1509978240ULL,
                                    1215971899390074240ULL,
                                    1216172134540287360ULL,
                                    607988272756665600ULL,
                                    16172922978634559625ULL,
                                    8476171486693032832ULL,
                                    10595114339597558777ULL,
                                    2904607092377533576ULL};
  for (std::uint64_t e : expected) EXPECT_EQ(rng.next(), e);
}

TEST(Rng, UniformUsesTop53Bits) {
  Rng rng(1);
  EXPECT_EQ(rng.uniform(), static_cast<double>(12966619160104079557ULL >> 11) * 0x1.0p-53);
  for (int i = 0; i < 10000; ++i) {
    const double u = rng.uniform();
    ASSERT_GE(u, 0.0);
    ASSERT_LT(u, 1.0);
    const double v = rng.uniform(-2.5, 3.0);
    ASSERT_GE(v, -2.5);
    ASSERT_LE(v, 3.0);
  }
}

TEST(Rng, StateRoundTripRestartsTheStream) {
  Rng rng(42);
  rng.next();
  const Rng::State saved = rng.state();
  std::vector<std::uint64_t> first, again;
  for (int i = 0; i < 8; ++i) first.push_back(rng.next());
  Rng other(7);
  other.set_state(saved);
  for (int i = 0; i < 8; ++i) again.push_back(other.next());
  EXPECT_EQ(first, again);
  EXPECT_THROW(other.set_state({0, 0, 0, 0}), std::invalid_argument);
}

}  // namespace
}  // namespace tamp
