#include "runtime/stages/servo.hpp"

#include <algorithm>
#include <cmath>

#include "kernels/parallel.hpp"
#include "runtime/measure/reductions.hpp"

namespace tamp {

std::array<double, 6> wall_stresses(const Scene& s) {
  std::array<double, 6> out{};
  if (!s.has_walls) return out;
  const auto f = wall_forces_total(s);
  for (int k = 0; k < 6; ++k) out[k] = f[k] / s.walls.area(k);
  return out;
}

std::array<double, 6> wall_stiffness(const Scene& s) {
  std::array<double, 6> k{};
  for (std::size_t c = 0; c < s.wall_cand.size(); ++c) {
    const double r = s.ps.radius[s.wall_cand[c]];
    for (int w = 0; w < 6; ++w) {
      const double ov = r - s.wall_gap[6 * c + w];
      if (ov > 0.0) k[w] += hertz_normal_stiffness(s.material, r, ov);
    }
  }
  return k;
}

void Servo::apply(Scene& s) const {
  const auto sig = wall_stresses(s);
  const auto kw = wall_stiffness(s);
  for (int w = 0; w < 6; ++w) {
    if (!active[w]) continue;
    double v = -v_max;  // outward speed; a wall touching nothing closes in at full speed
    if (kw[w] > 0.0) v = gain * s.walls.area(w) * (sig[w] - target) / (kw[w] * s.dt);
    v = std::clamp(v, -v_max, v_max);
    s.walls.velocity[w] = (w % 2 == 0) ? -v : v;
  }
}

CellResponse cell_response(const Scene& s) {
  struct Sum9 {
    double m[9] = {};  // stress_a, then C_ab for ab = xx, yy, zz, xy, xz, yz
    Sum9& operator+=(const Sum9& o) {
      for (int k = 0; k < 9; ++k) m[k] += o.m[k];
      return *this;
    }
  };
  static constexpr int kA[6] = {0, 1, 2, 0, 0, 1}, kB[6] = {0, 1, 2, 1, 2, 2};
  const ParticleStore& ps = s.ps;
  const PairState& st = s.state;
  const MinImage box(s.domain);
  const bool tangential = s.tangential();
  const Sum9 t = block_sum<Sum9>(s.list.size(), [&](std::int64_t p) {
    Sum9 r;
    if (st.fn[p] <= 0.0) return r;
    const std::int32_t i = s.list.pair_i[p], j = s.list.pair_j[p];
    const std::array<double, 3> l = pair_branch(s, box, p);
    const double f[3] = {-st.fx[p], -st.fy[p], -st.fz[p]};  // force on j
    const double d = std::sqrt(l[0] * l[0] + l[1] * l[1] + l[2] * l[2]);
    const double ov = ps.radius[i] + ps.radius[j] - d;
    double kn = 0.0, kt = 0.0;
    if (ov > 0.0) {  // the forces are a step old: the pair may have just separated
      const double reff = effective_radius(ps.radius[i], ps.radius[j]);
      kn = hertz_normal_stiffness(s.material, reff, ov);
      if (tangential) kt = mindlin_tangential_stiffness(s.material, reff, ov);
    }
    for (int a = 0; a < 3; ++a) r.m[a] = f[a] * l[a];
    for (int k = 0; k < 6; ++k) {
      const int a = kA[k], b = kB[k];
      const double nn = l[a] * l[b] / (d * d);
      r.m[3 + k] = (kn * nn + kt * ((a == b ? 1.0 : 0.0) - nn)) * l[a] * l[b];
    }
    return r;
  });
  const double v = s.volume();
  CellResponse out;
  for (int a = 0; a < 3; ++a) out.stress[a] = t.m[a] / v;
  for (int k = 0; k < 6; ++k)
    out.stiffness[kA[k]][kB[k]] = out.stiffness[kB[k]][kA[k]] = t.m[3 + k] / v;
  return out;
}

namespace {
// The stiffness a servo divides its stress error by: the tangent one, and below the target that
// times (target / stress)^(1/3). Hertz contacts stiffen as the stress rises (k ~ delta^(1/2) ~
// sigma^(1/3)), so from far below the target the tangent stiffness would ask for a correction
// many times too large (a crystal, whose contacts all close at once, then oscillates about the
// target); with the factor, a correction from below never overshoots.
double servo_stiffness(double tangent, double stress, double target) {
  return stress > 0.0 && stress < target ? tangent * std::cbrt(target / stress) : tangent;
}
}  // namespace

void CellServo::apply(Scene& s) const {
  const CellResponse c = cell_response(s);
  for (int a = 0; a < 3; ++a) {
    if (!active[a]) continue;
    // The edges the servo moves together: an error common to them (compression is one) is
    // answered by the sum of their stiffnesses, twice C_aa in an FCC crystal.
    double k = 0.0;
    for (int b = 0; b < 3; ++b)
      if (active[b]) k += c.stiffness[a][b];
    double rate = -rate_max;  // extension positive; a cell carrying nothing shrinks at full rate
    if (k > 0.0)
      rate = gain * (c.stress[a] - target) / (servo_stiffness(k, c.stress[a], target) * s.dt);
    s.domain.rate[a] = std::clamp(rate, -rate_max, rate_max);
  }
}

}  // namespace tamp
