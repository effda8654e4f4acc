// Portable seeded random numbers: the same stream on every platform, compiler and standard
// library, so that a scene generated from a seed is reproducible bit for bit.
//
// Generator: xoshiro256** 1.0 (Blackman & Vigna 2018, "Scrambled linear pseudorandom number
// generators", public domain, https://prng.di.unimi.it/xoshiro256starstar.c). The 256-bit state is
// filled from the 64-bit seed by four successive outputs of splitmix64 (Steele, Lea & Flood 2014;
// https://prng.di.unimi.it/splitmix64.c), as Vigna recommends; splitmix64 is a bijection of its
// counter, so four consecutive outputs are never all zero.
//
// uniform() uses the top 53 bits only (u = (next() >> 11) * 2^-53), the construction given beside
// the reference code; std::uniform_real_distribution is not used because its algorithm is
// implementation-defined.
#pragma once
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <stdexcept>

namespace tamp {

class Rng {
 public:
  using State = std::array<std::uint64_t, 4>;

  explicit Rng(std::uint64_t seed) {
    std::uint64_t sm = seed;
    for (auto& word : s_) word = splitmix64(sm);
  }

  // Next raw 64-bit output of xoshiro256**.
  std::uint64_t next() {
    const std::uint64_t result = rotl(s_[1] * 5, 7) * 9;
    const std::uint64_t t = s_[1] << 17;
    s_[2] ^= s_[0];
    s_[3] ^= s_[1];
    s_[1] ^= s_[2];
    s_[0] ^= s_[3];
    s_[2] ^= t;
    s_[3] = rotl(s_[3], 45);
    return result;
  }

  // Uniform in [0, 1), a multiple of 2^-53.
  double uniform() { return static_cast<double>(next() >> 11) * 0x1.0p-53; }

  // Uniform in [a, b] for a <= b; b itself is reached only through rounding, and the clamp keeps
  // rounding from stepping past it (callers such as particle placement rely on the bound).
  // The explicit, exactly rounded std::fma gives the same bits whether or not the compiler would
  // contract a + (b - a) * u into an FMA (-march with FMA, GCC's default -ffp-contract=fast).
  double uniform(double a, double b) { return std::min(b, std::fma(b - a, uniform(), a)); }

  // Checkpointing: the full generator state.
  State state() const { return s_; }
  void set_state(const State& s) {
    if (s[0] == 0 && s[1] == 0 && s[2] == 0 && s[3] == 0)
      throw std::invalid_argument("rng: the all-zero xoshiro256** state is invalid");
    s_ = s;
  }

  // One step of splitmix64 on counter `x` (advanced in place); exposed for tests.
  static std::uint64_t splitmix64(std::uint64_t& x) {
    std::uint64_t z = (x += 0x9e3779b97f4a7c15ULL);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    return z ^ (z >> 31);
  }

 private:
  static std::uint64_t rotl(std::uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }
  State s_{};
};

}  // namespace tamp
