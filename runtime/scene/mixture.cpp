#include "runtime/scene/mixture.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <numbers>
#include <stdexcept>

#include "runtime/scene/rng.hpp"

namespace tamp {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kGapRatio = 1.2;            // neighbour diameter ratio that marks a gap
constexpr double kPlateauTolerance = 0.005;  // 0.5 %-points of passing

void validate(const MixtureSpec& s) {
  auto check = [](bool ok, const char* rule, double value) {
    if (!ok)
      throw std::invalid_argument(std::string("mixture spec: ") + rule + " (got " +
                                  std::to_string(value) + ")");
  };
  // Written so that NaN fails every check.
  check(s.fines_content >= 0.0 && s.fines_content <= 1.0, "fines_content must be in [0, 1]",
        s.fines_content);
  check(s.psr >= 1.0 && std::isfinite(s.psr), "psr must be finite and >= 1", s.psr);
  check(s.particles >= 2, "particles must be >= 2", static_cast<double>(s.particles));
  check(s.coarse_diameter > 0.0 && std::isfinite(s.coarse_diameter),
        "coarse_diameter must be finite and > 0", s.coarse_diameter);
  check(s.size_lo > 0.0, "size_lo must be > 0", s.size_lo);
  check(s.size_hi >= s.size_lo && std::isfinite(s.size_hi), "size_hi must be finite and >= size_lo",
        s.size_hi);
  check(s.initial_solid_fraction > 0.0 && s.initial_solid_fraction < 0.74,
        "initial_solid_fraction must be in (0, 0.74)", s.initial_solid_fraction);
}

std::vector<double> draw_diameters(Rng& rng, long n, double mean, double lo, double hi) {
  std::vector<double> d(static_cast<std::size_t>(n));
  for (double& di : d) di = mean * rng.uniform(lo, hi);
  return d;
}

// prefix[k] = sum of d^3 over the first k entries.
std::vector<double> cube_prefix(const std::vector<double>& d) {
  std::vector<double> prefix(d.size() + 1, 0.0);
  // Explicit fma: the same bits whether or not the compiler contracts multiply-adds.
  for (std::size_t i = 0; i < d.size(); ++i) prefix[i + 1] = std::fma(d[i] * d[i], d[i], prefix[i]);
  return prefix;
}

// d_x on the mass-passing curve by linear interpolation; no gap rule (see psd_stats).
double passing_diameter(const std::vector<double>& d, const std::vector<double>& p, double x) {
  const auto it = std::lower_bound(p.begin(), p.end(), x);
  if (it == p.begin()) return d.front();
  if (it == p.end()) return d.back();
  const std::size_t k = static_cast<std::size_t>(it - p.begin());
  const double w = (x - p[k - 1]) / (p[k] - p[k - 1]);
  return std::fma(w, d[k] - d[k - 1], d[k - 1]);  // explicit fma: see cube_prefix
}

std::string format_m(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.4g", v);
  return buf;
}

std::string percent(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.1f %%", 100.0 * v);
  return buf;
}

}  // namespace

Mixture generate_mixture(const MixtureSpec& spec) {
  validate(spec);
  const long n = spec.particles;
  const double dc = spec.coarse_diameter, df = spec.coarse_diameter / spec.psr;
  Rng rng(spec.seed);
  const std::vector<double> coarse = draw_diameters(rng, n, dc, spec.size_lo, spec.size_hi);
  const std::vector<double> fines = draw_diameters(rng, n, df, spec.size_lo, spec.size_hi);
  const std::vector<double> pc = cube_prefix(coarse), pf = cube_prefix(fines);

  // FC(n_f) rises strictly with n_f from 0 (n_f = 0) to 1 (n_f = N); scan for the closest.
  long best_nf = 0;
  double best_err = std::numeric_limits<double>::infinity(), best_fc = 0.0;
  for (long nf = 0; nf <= n; ++nf) {
    const double mf = pf[static_cast<std::size_t>(nf)], mc = pc[static_cast<std::size_t>(n - nf)];
    const double fc = mf / (mf + mc);
    const double err = std::abs(fc - spec.fines_content);
    if (err < best_err) best_err = err, best_nf = nf, best_fc = fc;
  }

  Mixture m;
  m.n_fines = best_nf;
  m.n_coarse = n - best_nf;
  m.achieved_fc = best_fc;
  const auto nc = static_cast<std::size_t>(m.n_coarse), nf = static_cast<std::size_t>(m.n_fines);
  m.radius.reserve(nc + nf);
  m.fraction.reserve(nc + nf);
  for (std::size_t i = 0; i < nc; ++i) m.radius.push_back(0.5 * coarse[i]), m.fraction.push_back(0);
  for (std::size_t i = 0; i < nf; ++i) m.radius.push_back(0.5 * fines[i]), m.fraction.push_back(1);

  const double solid_volume = std::numbers::pi / 6.0 * (pc[nc] + pf[nf]);
  m.box_edge = std::cbrt(solid_volume / spec.initial_solid_fraction);
  const double r_max = *std::max_element(m.radius.begin(), m.radius.end());
  if (m.box_edge < 2.0 * r_max)
    throw std::invalid_argument("mixture spec: box edge " + format_m(m.box_edge) +
                                " m is smaller than the largest sphere; lower "
                                "initial_solid_fraction or raise particles");

  const std::size_t total = nc + nf;
  m.x.resize(total), m.y.resize(total), m.z.resize(total);
  for (std::size_t i = 0; i < total; ++i) {
    const double r = m.radius[i], hi = m.box_edge - r;
    m.x[i] = rng.uniform(r, hi);
    m.y[i] = rng.uniform(r, hi);
    m.z[i] = rng.uniform(r, hi);
  }
  return m;
}

long rev_particles(const MixtureSpec& spec, const RevCriteria& rev, double solid_fraction) {
  MixtureSpec checked = spec;
  checked.particles = 2;
  validate(checked);
  if (!(solid_fraction > 0.0 && solid_fraction < 1.0))
    throw std::invalid_argument("mixture spec: the expected solid fraction must be in (0, 1) "
                                "(got " + std::to_string(solid_fraction) + ")");
  const double fc = spec.fines_content, lo = spec.size_lo, hi = spec.size_hi;
  const double dc = spec.coarse_diameter, df = dc / spec.psr;
  // Mass passing of one fraction, diameters uniform by number in [lo, hi] x mean: mass ~ d^3, so
  // the passing mass grows as (u^4 - lo^4) / (hi^4 - lo^4) with u = d / mean.
  const auto fraction_passing = [&](double d, double mean) {
    const double u = d / mean;
    if (u <= lo) return 0.0;
    if (u >= hi) return 1.0;
    return (std::pow(u, 4) - std::pow(lo, 4)) / (std::pow(hi, 4) - std::pow(lo, 4));
  };
  const auto passing = [&](double d) {
    return fc * fraction_passing(d, df) + (1.0 - fc) * fraction_passing(d, dc);
  };
  // Bisection for the smallest d with passing(d) > 1/2.
  double a = lo * df, b = hi * dc;
  for (int k = 0; k < 200 && b - a > 1e-12 * b; ++k) {
    const double mid = 0.5 * (a + b);
    (passing(mid) > 0.5 ? b : a) = mid;
  }
  const double d50 = b;
  const double d_max = hi * (fc < 1.0 ? dc : df);
  const double edge = std::max(rev.box_dmax * d_max, rev.box_d50 * d50);
  // Mean sphere volume of a fraction: pi/6 mean^3 <u^3>, <u^3> = (hi^4 - lo^4) / (4 (hi - lo)).
  const double u3 = hi > lo ? (std::pow(hi, 4) - std::pow(lo, 4)) / (4.0 * (hi - lo)) : lo * lo * lo;
  const double vc = std::numbers::pi / 6.0 * dc * dc * dc * u3, vf = vc / std::pow(spec.psr, 3);
  const double solid = solid_fraction * edge * edge * edge;
  const double n = (1.0 - fc) * solid / vc + fc * solid / vf;
  if (!(n <= 5e7)) {
    char text[160];
    std::snprintf(text, sizeof text,
                  "a representative sample of this mixture needs %.3g spheres, more than the "
                  "5e7 tamp allows",
                  n);
    throw std::invalid_argument(text);
  }
  return std::max(2L, static_cast<long>(std::ceil(n)));
}

MixtureSpec mixture_spec(const SampleConfig& sc) {
  MixtureSpec spec;
  spec.fines_content = sc.fines_content;
  spec.psr = sc.psr;
  spec.coarse_diameter = sc.coarse_diameter;
  spec.size_lo = sc.size_range[0];
  spec.size_hi = sc.size_range[1];
  spec.particles = sc.particles;
  spec.seed = static_cast<std::uint64_t>(sc.seed);
  spec.initial_solid_fraction = sc.initial_solid_fraction;
  if (sc.particles == kRevParticles)
    spec.particles = rev_particles(spec, {sc.rev_box_dmax, sc.rev_box_d50}, sc.rev_solid_fraction);
  return spec;
}

SampleSize sample_size(const std::vector<double>& diameters, const std::array<double, 3>& box,
                       const RevCriteria& rev) {
  SampleSize out;
  if (diameters.empty()) return out;
  const double l = std::min({box[0], box[1], box[2]});
  const double d_max = *std::max_element(diameters.begin(), diameters.end());
  const PsdStats psd = psd_stats(diameters);
  const double d50 = passing_diameter(psd.diameter, psd.passing, 0.5);
  out.box_over_dmax = l / d_max;
  out.box_over_d50 = l / d50;
  const auto check = [&](double ratio, double d, const char* name) {
    char buf[64];
    std::snprintf(buf, sizeof buf, "%g", ratio);
    if (l < ratio * d)
      out.warnings.push_back("box edge L = " + format_m(l) + " m is below " + buf + " " + name +
                             " (" + buf + " x " + format_m(d) + " m = " + format_m(ratio * d) +
                             " m): G0 may depend on the sample size");
  };
  check(rev.box_dmax, d_max, "d_max");
  check(rev.box_d50, d50, "d50");
  return out;
}

PsdStats psd_stats(const std::vector<double>& diameters) {
  PsdStats s{{}, {}, kNaN, kNaN, kNaN, kNaN, kNaN, false, {}};
  if (diameters.empty()) {
    s.cu_note = "no particles";
    return s;
  }
  for (double d : diameters)
    if (!(d > 0.0) || !std::isfinite(d))
      throw std::invalid_argument("psd_stats: diameters must be finite and > 0");

  s.diameter = diameters;
  std::sort(s.diameter.begin(), s.diameter.end());
  const std::vector<double> prefix = cube_prefix(s.diameter);
  const double total = prefix.back();
  const std::size_t n = s.diameter.size();
  s.passing.resize(n);
  for (std::size_t i = 0; i < n; ++i) s.passing[i] = prefix[i + 1] / total;
  s.passing.back() = 1.0;

  // Each d_x: NaN when x lies on a gap's plateau (rule in the header), with the reason added to
  // `why` (only d10 and d60 enter Cu, so only their reasons reach cu_note).
  auto d_at = [&](double x, const char* name, std::string* why) {
    for (std::size_t i = 0; i + 1 < n; ++i) {
      if (s.diameter[i + 1] <= kGapRatio * s.diameter[i]) continue;
      const double plateau = s.passing[i];
      const double tol = std::max(kPlateauTolerance, s.passing[i + 1] - s.passing[i]);
      if (std::abs(x - plateau) <= tol) {
        if (why)
          *why += std::string(why->empty() ? "" : "; ") + name + " falls in the gap between " +
                  format_m(s.diameter[i]) + " m and " + format_m(s.diameter[i + 1]) +
                  " m (the passing curve is flat at " + percent(plateau) + ")";
        return kNaN;
      }
    }
    return passing_diameter(s.diameter, s.passing, x);
  };
  std::string why;
  s.d10 = d_at(0.10, "d10", &why);
  s.d30 = d_at(0.30, "d30", nullptr);
  s.d50 = d_at(0.50, "d50", nullptr);
  s.d60 = d_at(0.60, "d60", &why);

  s.cu_defined = !std::isnan(s.d10) && !std::isnan(s.d60);
  if (s.cu_defined)
    s.cu = s.d60 / s.d10;
  else
    s.cu_note = why;
  return s;
}

}  // namespace tamp
