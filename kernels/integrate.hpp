// PFC-style central difference with local non-viscous damping (Cundall 1987):
//   F_d = F - alpha |F| sign(v),  v(n+1/2) = v(n-1/2) + F_d / m dt,  x(n+1) = x(n) + v(n+1/2) dt
// applied per component to forces and, where rotation is modelled, to moments.
#pragma once
#include <cmath>
#include <cstdint>

#include "parallel.hpp"
#include "particles.hpp"

namespace tamp {

// Branch-free so the loop vectorises; sign(0) = 0 as in PFC.
inline double damped(double f, double v, double alpha) {
  const double d = v != 0.0 ? std::copysign(alpha * std::fabs(f), v) : 0.0;
  return f - d;
}

// The arrays of one integration step, and the update of particle i (an aggregate, so that a
// device loop builds it from its mapped pointers).
template <bool Rotation, bool Damped>
struct IntegrateArrays {
  double *x, *y, *z, *vx, *vy, *vz, *wx, *wy, *wz;
  const double *fx, *fy, *fz, *tx, *ty, *tz, *im, *ii;
  double dt, alpha;
  void operator()(std::int64_t i) const {
    translate(i);
    if constexpr (Rotation) rotate(i);
  }
  // v += F_d / m dt for one component (c = dt / m, or dt / I for a spin).
  static void kick(double& v, double f, double c, double alpha) {
    if constexpr (Damped) v += damped(f, v, alpha) * c;
    else v += f * c;
  }
  void translate(std::int64_t i) const {
    const double a = im[i] * dt;
    kick(vx[i], fx[i], a, alpha);
    kick(vy[i], fy[i], a, alpha);
    kick(vz[i], fz[i], a, alpha);
    x[i] += vx[i] * dt;
    y[i] += vy[i] * dt;
    z[i] += vz[i] * dt;
  }
  void rotate(std::int64_t i) const {
    const double b = ii[i] * dt;
    kick(wx[i], tx[i], b, alpha);
    kick(wy[i], ty[i], b, alpha);
    kick(wz[i], tz[i], b, alpha);
  }
};

template <bool Rotation, bool Damped = true>
void integrate_kernel(ParticleStore& ps, double dt, double alpha) {
  const std::int64_t n = ps.n;
  double *x = ps.x.data(), *y = ps.y.data(), *z = ps.z.data();
  double *vx = ps.vx.data(), *vy = ps.vy.data(), *vz = ps.vz.data();
  double *wx = ps.wx.data(), *wy = ps.wy.data(), *wz = ps.wz.data();
  const double *fx = ps.fx.data(), *fy = ps.fy.data(), *fz = ps.fz.data();
  const double *tx = ps.tx.data(), *ty = ps.ty.data(), *tz = ps.tz.data();
  const double *im = ps.inv_mass.data(), *ii = ps.inv_inertia.data();
  [[maybe_unused]] const std::int64_t nr = Rotation ? n : 0;
  TAMP_TARGET_FOR_SIMD(map(to : fx[0:n], fy[0:n], fz[0:n], tx[0:nr], ty[0:nr], tz[0:nr], im[0:n],
                      ii[0:nr])
                  map(tofrom : x[0:n], y[0:n], z[0:n], vx[0:n], vy[0:n], vz[0:n], wx[0:nr],
                      wy[0:nr], wz[0:nr]))
  for (std::int64_t i = 0; i < n; ++i)
    IntegrateArrays<Rotation, Damped>{x,  y,  z,  vx, vy, vz, wx, wy, wz, fx,
                                      fy, fz, tx, ty, tz, im, ii, dt, alpha}(i);
}

// The store's arrays for IntegrateArrays (host loops; a device loop maps its own pointers).
template <bool Rotation, bool Damped>
IntegrateArrays<Rotation, Damped> integrate_arrays(ParticleStore& ps, double dt, double alpha) {
  return {ps.x.data(),  ps.y.data(),  ps.z.data(),  ps.vx.data(), ps.vy.data(), ps.vz.data(),
          ps.wx.data(), ps.wy.data(), ps.wz.data(), ps.fx.data(), ps.fy.data(), ps.fz.data(),
          ps.tx.data(), ps.ty.data(), ps.tz.data(), ps.inv_mass.data(), ps.inv_inertia.data(),
          dt,           alpha};
}

// integrate_kernel for particles [i0, i1) on the calling thread (host): the same update,
// element by element, so the same bits in any split.
template <bool Rotation, bool Damped>
void integrate_range(ParticleStore& ps, double dt, double alpha, std::int64_t i0,
                     std::int64_t i1) {
  const auto f = integrate_arrays<Rotation, Damped>(ps, dt, alpha);
#if defined(_OPENMP)
#pragma omp simd
#endif
  for (std::int64_t i = i0; i < i1; ++i) f(i);
}

// Undamped scenes (alpha = 0) skip the damping arithmetic entirely.
template <bool Rotation>
void integrate(ParticleStore& ps, double dt, double alpha) {
  if (alpha > 0.0) integrate_kernel<Rotation, true>(ps, dt, alpha);
  else integrate_kernel<Rotation, false>(ps, dt, alpha);
}

// FIRE's update of particle i (Bitzek et al. 2006, with the FIRE 2.0 restart of Guenole et al.
// 2020), fused with its semi-implicit Euler step: with Mixing (the power was positive) the
// velocity turns towards the force, v <- keep v + mix F / m; without, the particle steps back
// half a step and stops. Then v += F / m dt, x += v dt. Returns |x - r|^2 at the new position
// (r: reference positions of the next list test, or x itself for none).
template <bool Mixing>
struct FireArrays {
  double *x, *y, *z, *vx, *vy, *vz;
  const double *fx, *fy, *fz, *im, *rx, *ry, *rz;
  double keep, mix, dt;
  double operator()(std::int64_t i) const {
    const double m = im[i];
    double ux = vx[i], uy = vy[i], uz = vz[i];
    if constexpr (Mixing) {
      ux = keep * ux + mix * m * fx[i];
      uy = keep * uy + mix * m * fy[i];
      uz = keep * uz + mix * m * fz[i];
    } else {
      x[i] -= 0.5 * dt * ux, y[i] -= 0.5 * dt * uy, z[i] -= 0.5 * dt * uz;
      ux = uy = uz = 0.0;
    }
    const double a = m * dt;
    ux += a * fx[i], uy += a * fy[i], uz += a * fz[i];
    vx[i] = ux, vy[i] = uy, vz[i] = uz;
    const double xi = x[i] + dt * ux, yi = y[i] + dt * uy, zi = z[i] + dt * uz;
    x[i] = xi, y[i] = yi, z[i] = zi;
    const double dx = xi - rx[i], dy = yi - ry[i], dz = zi - rz[i];
    return dx * dx + dy * dy + dz * dz;
  }
};

// One FIRE step of every particle (FireArrays; the branch a template argument, so the loop has
// no condition and vectorises): max |x - r|^2 over the particles, exact in any order.
template <bool Mixing>
double fire_integrate(ParticleStore& ps, double keep, double mix, double dt, const double* rx,
                      const double* ry, const double* rz) {
  const FireArrays<Mixing> f{ps.x.data(),  ps.y.data(),  ps.z.data(),  ps.vx.data(),
                             ps.vy.data(), ps.vz.data(), ps.fx.data(), ps.fy.data(),
                             ps.fz.data(), ps.inv_mass.data(), rx, ry, rz, keep, mix, dt};
  return parallel_for_simd_max(ps.n, f);
}

// Affine map of one coordinate of a periodic cell about its lower corner: p -> lo + f (p - lo).
inline void affine_map(double* p, std::int64_t n, double lo, double f) {
  TAMP_TARGET_FOR_SIMD(map(tofrom : p[0:n]))
  for (std::int64_t i = 0; i < n; ++i) p[i] = lo + f * (p[i] - lo);
}

}  // namespace tamp

namespace tamp {

// |x_i - x0_i|^2: the term of every displacement test, so that all of them give the same bits.
inline double squared_displacement(const double* x, const double* y, const double* z,
                                   const double* x0, const double* y0, const double* z0,
                                   std::int64_t i) {
  const double dx = x[i] - x0[i], dy = y[i] - y0[i], dz = z[i] - z0[i];
  return dx * dx + dy * dy + dz * dz;
}

// max_squared_displacement over particles [i0, i1) on the calling thread (host): the same
// terms, and a max is exact in any order, so the same bits as a part of the full pass.
inline double max_squared_displacement_range(const ParticleStore& ps, const double* x0,
                                             const double* y0, const double* z0,
                                             std::int64_t i0, std::int64_t i1) {
  const double *x = ps.x.data(), *y = ps.y.data(), *z = ps.z.data();
  double m = 0.0;
#if defined(_OPENMP)
#pragma omp simd reduction(max : m)
#endif
  for (std::int64_t i = i0; i < i1; ++i) {
    const double d2 = squared_displacement(x, y, z, x0, y0, z0, i);
    m = d2 > m ? d2 : m;
  }
  return m;
}

// integrate_range that also returns max |x - x0|^2 over [i0, i1) at the new positions (the
// next list test's, Scene::step): the translation and the measurement in one pass (13 arrays
// streamed, where the whole update and then a measurement pass stream 17 and 6), the rotation
// in a second (7). Each particle gets the same operations as in integrate_range, and a max is
// exact in any order: the same bits.
template <bool Rotation, bool Damped>
double integrate_range_measured(ParticleStore& ps, double dt, double alpha, const double* x0,
                                const double* y0, const double* z0, std::int64_t i0,
                                std::int64_t i1) {
  const auto f = integrate_arrays<Rotation, Damped>(ps, dt, alpha);
  const double *x = f.x, *y = f.y, *z = f.z;
  double m = 0.0;
#if defined(_OPENMP)
#pragma omp simd reduction(max : m)
#endif
  for (std::int64_t i = i0; i < i1; ++i) {
    f.translate(i);
    const double d2 = squared_displacement(x, y, z, x0, y0, z0, i);
    m = d2 > m ? d2 : m;
  }
  if constexpr (Rotation) {
#if defined(_OPENMP)
#pragma omp simd
#endif
    for (std::int64_t i = i0; i < i1; ++i) f.rotate(i);
  }
  return m;
}

// Largest squared displacement since the reference positions (pair-list skin check). A max is
// exact in any order, so the reduction is deterministic.
inline double max_squared_displacement(const ParticleStore& ps, const double* x0,
                                       const double* y0, const double* z0) {
  const std::int64_t n = ps.n;
  const double *x = ps.x.data(), *y = ps.y.data(), *z = ps.z.data();
  double m = 0.0;
  TAMP_TARGET_FOR_MAX(m, map(to : x[0:n], y[0:n], z[0:n], x0[0:n], y0[0:n], z0[0:n]))
  for (std::int64_t i = 0; i < n; ++i) {
    const double d2 = squared_displacement(x, y, z, x0, y0, z0, i);
    m = d2 > m ? d2 : m;
  }
  return m;
}

// Both largest squared displacements, from (x0, y0, z0) and from (x1, y1, z1), in one pass:
// the Verlet and the near list checks of every step.
inline void max_squared_displacements(const ParticleStore& ps, const double* x0,
                                      const double* y0, const double* z0, const double* x1,
                                      const double* y1, const double* z1, double& m0,
                                      double& m1) {
#if defined(TAMP_OFFLOAD)
  // Two passes on the device: gcc 12's nvptx reduction of two doubles needs a 16-byte atomic
  // compare-exchange that libgomp's nvptx runtime does not have.
  m0 = max_squared_displacement(ps, x0, y0, z0);
  m1 = max_squared_displacement(ps, x1, y1, z1);
#else
  const std::int64_t n = ps.n;
  const double *x = ps.x.data(), *y = ps.y.data(), *z = ps.z.data();
  double a = 0.0, b = 0.0;
#if defined(_OPENMP)
  TAMP_PRAGMA(omp parallel for simd reduction(max : a, b))
#endif
  for (std::int64_t i = 0; i < n; ++i) {
    const double d2 = squared_displacement(x, y, z, x0, y0, z0, i);
    const double e2 = squared_displacement(x, y, z, x1, y1, z1, i);
    a = d2 > a ? d2 : a;
    b = e2 > b ? e2 : b;
  }
  m0 = a;
  m1 = b;
#endif
}

// Largest squared displacement from the affine map x -> o[a] + s[a] (x0 - o0[a]) imposed since
// the last rebuild (by the walls, or by a deforming periodic cell): what the rebuild test needs
// when the whole packing is being squeezed (absolute displacements large, non-affine ones small).
inline double max_squared_nonaffine_displacement(const ParticleStore& ps, const double* x0,
                                                 const double* y0, const double* z0,
                                                 const double o0[3], const double o[3],
                                                 const double sc[3]) {
  const std::int64_t n = ps.n;
  const double *x = ps.x.data(), *y = ps.y.data(), *z = ps.z.data();
  const double ox0 = o0[0], oy0 = o0[1], oz0 = o0[2], ox = o[0], oy = o[1], oz = o[2];
  const double sx = sc[0], sy = sc[1], sz = sc[2];
  double m = 0.0;
  TAMP_TARGET_FOR_MAX(m, map(to : x[0:n], y[0:n], z[0:n], x0[0:n], y0[0:n], z0[0:n]))
  for (std::int64_t i = 0; i < n; ++i) {
    const double dx = x[i] - (ox + sx * (x0[i] - ox0));
    const double dy = y[i] - (oy + sy * (y0[i] - oy0));
    const double dz = z[i] - (oz + sz * (z0[i] - oz0));
    const double d2 = dx * dx + dy * dy + dz * dz;
    m = d2 > m ? d2 : m;
  }
  return m;
}

}  // namespace tamp
