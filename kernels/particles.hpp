// Structure-of-arrays particle store. Every per-particle quantity is its own 64-byte aligned,
// SIMD-padded array; kernels take raw pointers to exactly the arrays they read and write.
#pragma once
#include <cmath>
#include <cstdint>
#include <vector>

#include "aligned.hpp"

namespace tamp {

// A solid sphere of radius r (m): mass rho (4/3) pi r^3 and moment of inertia (2/5) m r^2,
// each rounded left to right as written (the mass is not rho times sphere_volume's rounding).
inline double sphere_mass_coefficient(double density) { return density * 4.0 / 3.0 * M_PI; }
inline double sphere_mass(double r, double density) {
  return sphere_mass_coefficient(density) * r * r * r;
}
inline double sphere_inertia(double mass, double r) { return 0.4 * mass * r * r; }
inline double sphere_volume(double r) { return 4.0 / 3.0 * M_PI * r * r * r; }

struct ParticleStore {
  std::int64_t n = 0;
  AlignedVector<double> x, y, z;        // position, m
  AlignedVector<double> vx, vy, vz;     // velocity, m/s (central difference: at half steps)
  AlignedVector<double> wx, wy, wz;     // angular velocity, rad/s
  AlignedVector<double> fx, fy, fz;     // force, N
  AlignedVector<double> tx, ty, tz;     // torque, N m
  AlignedVector<double> radius;         // m
  AlignedVector<double> inv_mass;       // 1/kg
  AlignedVector<double> inv_inertia;    // 1/(kg m^2)
  AlignedVector<std::int32_t> fraction; // 0 coarse, 1 fines
  AlignedVector<std::int32_t> id;       // user's index: outputs are written in this order

  void resize(std::int64_t count) {
    n = count;
    const std::size_t p = padded_size(static_cast<std::size_t>(count));
    for (auto* a : double_arrays()) a->assign(p, 0.0);
    fraction.assign(p, 0);
    id.assign(p, 0);
    for (std::int64_t i = 0; i < count; ++i) id[i] = static_cast<std::int32_t>(i);
  }

  // Sets radius, mass and inertia of a solid sphere of the given density.
  void set_sphere(std::int64_t i, double r, double density) {
    radius[i] = r;
    const double m = sphere_mass(r, density);
    inv_mass[i] = 1.0 / m;
    inv_inertia[i] = 1.0 / sphere_inertia(m, r);
  }

  // New order: element k of the store becomes old element perm[k].
  void permute(const std::vector<std::int32_t>& perm) {
    AlignedVector<double> tmp(padded_size(static_cast<std::size_t>(n)), 0.0);
    for (auto* a : double_arrays()) {
      for (std::int64_t k = 0; k < n; ++k) tmp[k] = (*a)[perm[k]];
      a->swap(tmp);
    }
    AlignedVector<std::int32_t> itmp(padded_size(static_cast<std::size_t>(n)), 0);
    for (auto* a : {&fraction, &id}) {
      for (std::int64_t k = 0; k < n; ++k) itmp[k] = (*a)[perm[k]];
      a->swap(itmp);
    }
  }

  std::vector<AlignedVector<double>*> double_arrays() {
    return {&x, &y, &z, &vx, &vy, &vz, &wx, &wy, &wz, &fx, &fy, &fz,
            &tx, &ty, &tz, &radius, &inv_mass, &inv_inertia};
  }
};

}  // namespace tamp
