#include "runtime/analysis/fit.hpp"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <string>

namespace tamp {
namespace {

// Constants of Eq. (1) (Gong et al. 2024) as the paper prints them.
constexpr double kCnSlope = 19.08, kCnOffset = 66.72;
constexpr double kGpScale = 22.54, kGpExponent = 0.67, kGpOffset = 21.05;
constexpr double kDenScale = 236.2, kCuOffset = 1.22, kCuSlope = 0.17;

double gp_factor(double gp_gpa) { return kGpScale * std::pow(gp_gpa, kGpExponent) + kGpOffset; }

double mean(const std::vector<double>& v) {
  return std::accumulate(v.begin(), v.end(), 0.0) / static_cast<double>(v.size());
}

void require_pairs(const std::vector<double>& x, const std::vector<double>& y, std::size_t min_n,
                   const char* what) {
  if (x.size() != y.size())
    throw FitError(std::string(what) + ": " + std::to_string(x.size()) + " abscissae but " +
                   std::to_string(y.size()) + " values");
  if (x.size() < min_n)
    throw FitError(std::string(what) + " needs at least " + std::to_string(min_n) +
                   " points, got " + std::to_string(x.size()));
}

// Mean ranks, 1-based, ties sharing the mean of the ranks they span.
std::vector<double> ranks(const std::vector<double>& v) {
  std::vector<std::size_t> order(v.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](std::size_t i, std::size_t j) { return v[i] < v[j]; });
  std::vector<double> r(v.size());
  for (std::size_t k = 0; k < order.size();) {
    std::size_t e = k;
    while (e + 1 < order.size() && v[order[e + 1]] == v[order[k]]) ++e;
    const double mean_rank = 0.5 * static_cast<double>(k + e) + 1.0;
    for (std::size_t m = k; m <= e; ++m) r[order[m]] = mean_rank;
    k = e + 1;
  }
  return r;
}

}  // namespace

double g0_per_cbrt_sigma0_eq3(double cn_m, double cu_m, double gp_gpa) {
  const double den = kDenScale * (kCuOffset - kCuSlope * cu_m);
  if (den == 0.0)
    throw FitError("Eq. (3): Cu^m = " + std::to_string(cu_m) +
                   " makes 1.22 - 0.17 Cu^m vanish; no G0 follows");
  return (kCnSlope * cn_m - kCnOffset) * gp_factor(gp_gpa) / den;
}

double cu_m_eq4(double g0_mpa, double cn_m, double sigma0_kpa, double gp_gpa) {
  if (!(g0_mpa > 0.0) || !std::isfinite(g0_mpa))
    throw FitError("Eq. (4) needs G0 > 0, got " + std::to_string(g0_mpa) + " MPa");
  const double numerator = (kCnSlope * cn_m - kCnOffset) * gp_factor(gp_gpa) * std::cbrt(sigma0_kpa);
  return kCuOffset / kCuSlope - numerator / (kCuSlope * kDenScale * g0_mpa);
}

double cu_m_eq7(double fc, double a, double b, double cu_f, double cu_c) {
  const double fc2 = fc * fc;
  return 2.0 * a * fc2 * fc - (3.0 * a + b) * fc2 + (a + b + cu_f - cu_c) * fc + cu_c;
}

double r_squared(const std::vector<double>& measured, const std::vector<double>& predicted) {
  require_pairs(measured, predicted, 2, "R^2");
  const double m = mean(measured);
  double ss_res = 0.0, ss_tot = 0.0;
  for (std::size_t i = 0; i < measured.size(); ++i) {
    ss_res += (measured[i] - predicted[i]) * (measured[i] - predicted[i]);
    ss_tot += (measured[i] - m) * (measured[i] - m);
  }
  if (!(ss_tot > 0.0)) throw FitError("R^2 is undefined: the measured values are all equal");
  return 1.0 - ss_res / ss_tot;
}

Eq7Fit fit_eq7(const std::vector<double>& fc, const std::vector<double>& cu_m, double cu_f,
               double cu_c) {
  require_pairs(fc, cu_m, 3, "the Eq. (7) fit");
  double suu = 0.0, suv = 0.0, svv = 0.0, suy = 0.0, svy = 0.0;
  for (std::size_t i = 0; i < fc.size(); ++i) {
    const double f = fc[i];
    const double v = f * (1.0 - f), u = (1.0 - 2.0 * f) * v;
    const double y = cu_m[i] - cu_c - (cu_f - cu_c) * f;
    suu += u * u, suv += u * v, svv += v * v, suy += u * y, svy += v * y;
  }
  // Relative test: det is Suu Svv (1 - cos^2) for the angle between the u and v columns.
  const double det = suu * svv - suv * suv;
  if (!(det > 1e-12 * suu * svv) || !(svv > 0.0))
    throw FitError("the Eq. (7) fit needs at least two distinct FC strictly between 0 and 1");
  Eq7Fit f;
  f.a = (svv * suy - suv * svy) / det;
  f.b = (suu * svy - suv * suy) / det;
  f.n = fc.size();
  std::vector<double> pred(fc.size());
  for (std::size_t i = 0; i < fc.size(); ++i) pred[i] = cu_m_eq7(fc[i], f.a, f.b, cu_f, cu_c);
  f.r2 = r_squared(cu_m, pred);
  return f;
}

LineFit fit_line(const std::vector<double>& x, const std::vector<double>& y) {
  require_pairs(x, y, 3, "a straight-line fit");
  const auto [lo, hi] = std::minmax_element(x.begin(), x.end());
  if (*lo == *hi) throw FitError("a straight-line fit needs at least two distinct abscissae");
  const double mx = mean(x), my = mean(y);
  double sxx = 0.0, sxy = 0.0;
  for (std::size_t i = 0; i < x.size(); ++i) {
    sxx += (x[i] - mx) * (x[i] - mx);
    sxy += (x[i] - mx) * (y[i] - my);
  }
  LineFit f;
  f.slope = sxy / sxx;
  f.intercept = my - f.slope * mx;
  f.n = x.size();
  std::vector<double> pred(x.size());
  for (std::size_t i = 0; i < x.size(); ++i) pred[i] = f.slope * x[i] + f.intercept;
  f.r2 = r_squared(y, pred);
  return f;
}

double LnPsrFit::a_at(double psr) const { return a.slope * std::log(psr) + a.intercept; }
double LnPsrFit::b_at(double psr) const { return b.slope * std::log(psr) + b.intercept; }

LnPsrFit fit_ln_psr(const std::vector<double>& psr, const std::vector<double>& a,
                    const std::vector<double>& b) {
  std::vector<double> sorted = psr;
  std::sort(sorted.begin(), sorted.end());
  const auto distinct = std::unique(sorted.begin(), sorted.end()) - sorted.begin();
  if (distinct < 3)
    throw FitError("the ln(PSR) fit of Eqs. (8)-(9) needs Eq. (7) fits at 3 or more PSR values, got " +
                   std::to_string(distinct));
  std::vector<double> ln_psr(psr.size());
  for (std::size_t i = 0; i < psr.size(); ++i) {
    if (!(psr[i] > 0.0)) throw FitError("the ln(PSR) fit needs PSR > 0, got " + std::to_string(psr[i]));
    ln_psr[i] = std::log(psr[i]);
  }
  return {fit_line(ln_psr, a), fit_line(ln_psr, b)};
}

double pearson(const std::vector<double>& x, const std::vector<double>& y) {
  require_pairs(x, y, 2, "Pearson's correlation");
  const double mx = mean(x), my = mean(y);
  double sxy = 0.0, sxx = 0.0, syy = 0.0;
  for (std::size_t i = 0; i < x.size(); ++i) {
    sxy += (x[i] - mx) * (y[i] - my);
    sxx += (x[i] - mx) * (x[i] - mx);
    syy += (y[i] - my) * (y[i] - my);
  }
  if (!(sxx > 0.0) || !(syy > 0.0)) throw FitError("the correlation is undefined: one variable is constant");
  return sxy / std::sqrt(sxx * syy);
}

double spearman(const std::vector<double>& x, const std::vector<double>& y) {
  require_pairs(x, y, 3, "Spearman's rank correlation");
  return pearson(ranks(x), ranks(y));
}

}  // namespace tamp
