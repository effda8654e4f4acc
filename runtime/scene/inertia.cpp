#include "runtime/scene/inertia.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <vector>

#include "kernels/contact_law.hpp"
#include "kernels/parallel.hpp"

namespace tamp {

double critical_time_step(const Scene& s) {
  const ParticleStore& ps = s.ps;
  const MinImage box(s.domain);
  const std::int64_t n = ps.n;
  std::vector<double> kn(static_cast<std::size_t>(n), 0.0), kt(static_cast<std::size_t>(n), 0.0),
      kr(static_cast<std::size_t>(n), 0.0);
  for (std::int64_t p = 0; p < s.list.size(); ++p) {
    const std::int32_t i = s.list.pair_i[p], j = s.list.pair_j[p];
    const auto [dx, dy, dz] = pair_branch(s, box, p);
    const double ov = ps.radius[i] + ps.radius[j] - std::sqrt(dx * dx + dy * dy + dz * dz);
    if (ov <= 0.0) continue;
    const double reff = effective_radius(ps.radius[i], ps.radius[j]);
    const double k = hertz_normal_stiffness(s.material, reff, ov);
    kn[i] += k;
    kn[j] += k;
    if (s.tangential()) {
      const double t = mindlin_tangential_stiffness(s.material, reff, ov);
      kt[i] += t;
      kt[j] += t;
      kr[i] += t * ps.radius[i] * ps.radius[i];
      kr[j] += t * ps.radius[j] * ps.radius[j];
    }
  }
  for (std::size_t k = 0; k < s.wall_cand.size(); ++k)
    for (int w = 0; w < 6; ++w) {
      const std::int32_t i = s.wall_cand[k];
      const double ov = ps.radius[i] - s.wall_gap[6 * k + w];
      if (ov > 0.0) kn[i] += hertz_normal_stiffness(s.material, ps.radius[i], ov);
    }
  double dt = 1e300;
  for (std::int64_t i = 0; i < n; ++i) {
    const double k = kn[i] + kt[i];
    if (k > 0.0) dt = std::min(dt, std::sqrt(1.0 / (ps.inv_mass[i] * k)));
    if (kr[i] > 0.0) dt = std::min(dt, std::sqrt(1.0 / (ps.inv_inertia[i] * kr[i])));
  }
  return dt;
}

void set_inertia(Scene& s, double mass_scaling, bool stiffness) {
  ParticleStore& ps = s.ps;
  double rmin = 1e300, rmax = 0.0;
  for (std::int64_t i = 0; i < ps.n; ++i)
    rmin = std::min(rmin, ps.radius[i]), rmax = std::max(rmax, ps.radius[i]);
  // Density scaling: the lightest sphere at mass_scaling times the density.
  const double floor = sphere_mass(rmin, mass_scaling * s.density);
  const double per_radius = sphere_mass_coefficient(s.density) * rmax * rmax;  // kg/m
  for (std::int64_t i = 0; i < ps.n; ++i) {
    const double r = ps.radius[i];
    ps.set_sphere(i, r, s.density);
    const double m = stiffness ? per_radius * r : floor;
    if ((stiffness || mass_scaling > 1.0) && 1.0 / ps.inv_mass[i] < m) {
      ps.inv_mass[i] = 1.0 / m;
      ps.inv_inertia[i] = 1.0 / sphere_inertia(m, r);
    }
  }
  s.mass_scaling = stiffness ? 1.0 : mass_scaling;
  s.stiffness_masses = stiffness;
}

void stability_guard(const Scene& s, bool speeds) {
  const ParticleStore& ps = s.ps;
  double rmin = 1e300;
  for (std::int64_t i = 0; i < ps.n; ++i) rmin = std::min(rmin, ps.radius[i]);
  const double bad = block_max(ps.n, [&](std::int64_t i) {
    const double v[6] = {ps.x[i], ps.y[i], ps.z[i], ps.vx[i], ps.vy[i], ps.vz[i]};
    for (double q : v)
      if (!std::isfinite(q)) return 1e300;
    return std::sqrt(ps.vx[i] * ps.vx[i] + ps.vy[i] * ps.vy[i] + ps.vz[i] * ps.vz[i]);
  });
  std::ostringstream msg;
  if (bad >= 1e300) {
    msg << "non-finite particle state at step " << s.step_count
        << ": the integration diverged (likely cause: time step " << s.dt
        << " s above the critical step; lower prepare.time_step_safety)";
    throw InstabilityError(msg.str());
  }
  if (speeds && bad * s.dt > 0.1 * rmin) {
    const double dtc = critical_time_step(s);
    msg << "velocity blow-up at step " << s.step_count << ": a particle moved "
        << bad * s.dt / rmin << " of the smallest radius in one step (time step " << s.dt
        << " s, critical estimate " << dtc << " s";
    msg << (s.dt > dtc ? "; likely cause: time step above critical: lower "
                         "prepare.time_step_safety)"
                       : ")");
    throw InstabilityError(msg.str());
  }
}

}  // namespace tamp
