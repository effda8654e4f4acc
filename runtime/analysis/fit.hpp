// The paper's Cu^m analysis as pure functions: Eq. (3) (G0 from CN_m and Cu^m), Eq. (4) (its
// inverse, Cu^m from a measured G0), Eq. (7) (Yu-Standish form of Cu^m against FC) and the
// least-squares fits of Eqs. (7)-(9), with R^2 and Spearman's rank correlation.
//
// Units: the empirical equations are dimensional and use the PAPER's units, G0 in MPa,
// sigma0 in kPa and Gp in GPa (paper, after Eq. (3)); G0 / sigma0^(1/3) is in MPa / kPa^(1/3).
// FC is the fines' mass fraction, 0..1. The callers convert from SI (fit_report.cpp).
#pragma once
#include <array>
#include <stdexcept>
#include <vector>

namespace tamp {

// Input that cannot be fitted (too few points, degenerate abscissae, constant data). One line.
struct FitError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// Eq. (3) (Eq. (1) of Gong et al. 2024 with Cu -> Cu^m), in the multiplied form of Eq. (1):
//   G0 / sigma0^(1/3) = (19.08 CN_m - 66.72) (22.54 Gp^0.67 + 21.05) / [236.2 (1.22 - 0.17 Cu^m)]
// (the paper prints '/' before the Gp factor; Eqs. (4)-(5) follow only from the product).
// Throws FitError when Cu^m = 1.22 / 0.17, where the denominator vanishes.
double g0_per_cbrt_sigma0_eq3(double cn_m, double cu_m, double gp_gpa);

// Eq. (4): Cu^m from a measured G0 (MPa), the exact algebraic inverse of Eq. (3):
//   Cu^m = 1.22 / 0.17 - (19.08 CN_m - 66.72)(22.54 Gp^0.67 + 21.05) sigma0^(1/3) / (0.17 x 236.2 G0)
// The paper prints the constants rounded as 7.18 and 40.20; 0.17 x 236.2 = 40.154 is the value
// that gives Eq. (5)'s 34.40 at 200 kPa and 29 GPa (40.20 would give 34.36), so Eq. (5) and the
// round trip Eq. (4) -> Eq. (3) both hold. Throws FitError unless G0 > 0.
double cu_m_eq4(double g0_mpa, double cn_m, double sigma0_kpa, double gp_gpa);

// Eq. (7): Cu^m = 2a FC^3 - (3a + b) FC^2 + (a + b + Cu_f - Cu_c) FC + Cu_c.
// It equals Cu_c at FC = 0 and Cu_f at FC = 1 whatever a and b are.
double cu_m_eq7(double fc, double a, double b, double cu_f, double cu_c);

// Coefficient of determination 1 - SS_res / SS_tot of predicted against measured values.
// Throws FitError for fewer than 2 points, different lengths, or constant measured values.
double r_squared(const std::vector<double>& measured, const std::vector<double>& predicted);

// Eq. (7) fitted to (FC, Cu^m) by linear least squares in a and b with Cu_f and Cu_c held:
// Cu^m - Cu_c - (Cu_f - Cu_c) FC = a u + b v, u = FC (2 FC - 1)(FC - 1), v = FC (1 - FC).
// Since u = (1 - 2 FC) v, the 2x2 normal equations are regular exactly when two distinct FC
// lie strictly between 0 and 1; points at FC = 0 or 1 do not move a or b but count in R^2.
// Needs n >= 3 (more points than parameters, so R^2 measures something): FitError otherwise.
struct Eq7Fit {
  double a = 0, b = 0, r2 = 0;
  std::size_t n = 0;
};
Eq7Fit fit_eq7(const std::vector<double>& fc, const std::vector<double>& cu_m, double cu_f,
               double cu_c);

// Straight line y = slope x + intercept by least squares, with R^2. Needs n >= 3 points and
// at least two distinct x (FitError otherwise, naming what is missing).
struct LineFit {
  double slope = 0, intercept = 0, r2 = 0;
  std::size_t n = 0;
};
LineFit fit_line(const std::vector<double>& x, const std::vector<double>& y);

// Eqs. (8)-(9): a and b of Eq. (7) against ln(PSR), each a straight line in ln(PSR).
struct LnPsrFit {
  LineFit a, b;
  double a_at(double psr) const;
  double b_at(double psr) const;
};
// Throws FitError for fewer than 3 distinct PSR values or a PSR <= 0.
LnPsrFit fit_ln_psr(const std::vector<double>& psr, const std::vector<double>& a,
                    const std::vector<double>& b);

// Pearson's correlation coefficient r. Throws FitError for fewer than 2 pairs or when either
// variable is constant.
double pearson(const std::vector<double>& x, const std::vector<double>& y);

// Spearman's rank correlation (Pearson's r of the ranks, ties given their mean rank).
// Throws FitError for fewer than 3 pairs or when either variable is constant.
double spearman(const std::vector<double>& x, const std::vector<double>& y);

// The paper's published numbers, kept in this one place (Sec. "Cu^m ...", Table 2 and
// Eqs. (8)-(9) of the 2025 paper in ../shared/reference/). `tamp fit` never uses them; they
// are `tamp predict`'s default coefficients and the tests' reference data.
namespace paper {
inline constexpr double cu_f = 1.412;  // C_uf, pure fines, held in the Eq. (7) fits
inline constexpr double cu_c = 1.429;  // C_uc, pure coarse
inline constexpr double sigma0_kpa = 200.0, gp_gpa = 29.0;  // the paper's samples (Table 1)
// Table 2: a and b of Eq. (7) fitted per PSR.
inline constexpr std::array<double, 5> table2_psr = {2.0, 3.0, 4.45, 6.0, 7.5};
inline constexpr std::array<double, 5> table2_a = {1.60, 3.97, 7.00, 7.84, 9.57};
inline constexpr std::array<double, 5> table2_b = {0.78, 4.33, 6.51, 8.00, 9.05};
// Eqs. (8)-(9) as printed: a = 6.13 ln(PSR) - 2.98, b = 5.96 ln(PSR) - 2.47. A fit of
// Table 2 gives these lines with a and b swapped (tests/test_fit.cpp).
inline constexpr double eq8_slope = 6.13, eq8_intercept = -2.98;
inline constexpr double eq9_slope = 5.96, eq9_intercept = -2.47;
// R^2 of the validation at PSR 9 (Eq. (3) with Cu^m from Eqs. (7)-(9) against PFC3D's G0).
inline constexpr double validation_r2_psr9 = 0.936;
// Eq. (5)'s rounded constants at 200 kPa and 29 GPa: Cu^m = 7.18 - 34.40 (19.08 CN_m - 66.72) / G0.
inline constexpr double eq5_intercept = 7.18, eq5_coefficient = 34.40;
}  // namespace paper

}  // namespace tamp
