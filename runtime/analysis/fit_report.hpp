// `tamp fit` and `tamp predict`: the paper's Cu^m analysis (Eqs. (3)-(9), runtime/analysis/fit.hpp) over
// loaded runs, as the JSON of DESIGN.md "Fit output (contract)" and a Markdown report.
//
// Steps of fit_runs, all from the runs' own numbers (never the paper's constants):
//   1. Cu^m of each run by Eq. (4) from its G0, CN_m, sigma0 and Gp (SI in, paper units inside).
//   2. Cu_f, Cu_c: the given values, else the mean of the runs' Cu_fines / Cu_coarse,
//      weighted by each run's n_fines / n_coarse.
//   3. For each PSR, a and b of Eq. (7) with R^2; a PSR that cannot be fitted gets a
//      "skipped" reason instead of numbers.
//   4. a and b against ln(PSR), Eqs. (8)-(9), over the fitted PSR values not held out.
//   5. For each held-out PSR: Cu^m from Eqs. (7)-(9), G0 / sigma0^(1/3) from Eq. (3) with the
//      measured CN_m, and R^2 against the measured values.
//   6. Spearman's rank correlation of e against Cu^m (Eq. (4) and Eqs. (7)-(9)).
// Every number written is finite; what cannot be computed is a "skipped" reason or an error.
#pragma once
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "runtime/analysis/fit.hpp"
#include "runtime/analysis/run_table.hpp"

namespace tamp {

struct FitOptions {
  std::optional<double> cu_f, cu_c;     // override the measured means
  std::vector<double> holdout = {9.0};  // PSR values left out of Eqs. (8)-(9) and validated
};

// Throws FitError (one line) when no run can enter the fit, Cu_f or Cu_c is neither measured
// nor given, or no PSR has an Eq. (7) fit. With fewer than 3 PSR values (not held out) fitted,
// "ln_fit" is null and "ln_fit_skipped" says why; then "validation" is empty, with
// "validation_skipped", and e_vs_Cu_m.eq7_9 is skipped.
nlohmann::json fit_runs(const RunTable& table, const FitOptions& options);

// The report of a fit_runs result: tables of the fits, the validation, the rank correlation,
// the runs and the excluded runs.
std::string fit_markdown(const nlohmann::json& fit);

// Eqs. (7)-(9) coefficients for a prediction.
struct CuModel {
  LnPsrFit ln;
  double cu_f = 0, cu_c = 0;
  std::string source;  // where the coefficients come from, for the output
};
// printed = false: the ln(PSR) fit of the paper's Table 2 (by fit_ln_psr); printed = true:
// Eqs. (8)-(9) as printed. Cu_f, Cu_c: the paper's 1.412 and 1.429.
CuModel cu_model_paper(bool printed);
// From a `tamp fit` JSON file; throws std::runtime_error("PATH: key: problem").
CuModel cu_model_from_fit(const std::string& path);

// Cu^m (Eq. (7) with a, b from Eqs. (8)-(9)) and G0 (Eq. (3)) for one mixture. SI in and out:
// sigma0 and Gp in Pa, G0 in Pa; also G0 / sigma0^(1/3) in MPa / kPa^(1/3). Throws
// std::runtime_error naming the option for psr < 1, FC outside [0, 1], sigma0 or Gp <= 0 or
// any non-finite value.
nlohmann::json predict_g0(const CuModel& model, double psr, double fc, double cn_m,
                          double sigma0_pa, double gp_pa);

// Writes each (path, text) through PATH.tmp and renames them into place only once every one
// is written, so a failed write leaves no output (and no temporary) behind. Throws
// std::runtime_error("PATH: problem").
void write_text_files(const std::vector<std::pair<std::string, std::string>>& files);

}  // namespace tamp
