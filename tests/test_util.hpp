// Small scene builders shared by the tests.
#pragma once
#include <cmath>
#include <cstdint>
#include <random>
#include <vector>

#include "runtime/scene.hpp"

namespace tamp::test {

// Paper material (Table 1): G = 29 GPa, nu = 0.15, rho = 2650 kg/m^3.
inline Scene empty_scene(std::int64_t n, bool periodic, double box) {
  Scene s;
  s.ps.resize(n);
  s.domain.periodic = {periodic, periodic, periodic};
  s.domain.length = {box, box, box};
  s.skin = 0.0;
  s.reorder_every = 0;  // keep indices stable unless a test asks for reordering
  return s;
}

// Random polydisperse spheres (radii log-uniform over a size ratio) in a cube of edge L.
// std::mt19937_64 is specified by the standard, so the stream is portable; we only use raw
// draws scaled by hand (no std:: distributions).
inline void random_spheres(Scene& s, double L, double rmin, double size_ratio, std::uint64_t seed,
                           double margin = 0.0) {
  std::mt19937_64 g(seed);
  auto u = [&] { return (g() >> 11) * (1.0 / 9007199254740992.0); };
  for (std::int64_t i = 0; i < s.ps.n; ++i) {
    const double r = rmin * std::pow(size_ratio, u());
    s.ps.x[i] = margin + (L - 2 * margin) * u();
    s.ps.y[i] = margin + (L - 2 * margin) * u();
    s.ps.z[i] = margin + (L - 2 * margin) * u();
    s.ps.set_sphere(i, r, s.density);
  }
}

}  // namespace tamp::test
