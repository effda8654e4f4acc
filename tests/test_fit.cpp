// The Cu^m analysis (runtime/analysis/fit.hpp, run_table.hpp, fit_report.hpp), `tamp fit`, `tamp predict`
// and tools/figures.py: exact recovery of known coefficients from synthetic runs, the paper's
// own numbers (Eq. (5), Table 2 -> Eqs. (8)-(9)), and clear errors instead of NaN tables.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cmath>
#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "scratch_dir.hpp"
#include "runtime/analysis/fit.hpp"
#include "runtime/analysis/fit_report.hpp"
#include "runtime/analysis/run_table.hpp"
#include "runtime/io/result_io.hpp"

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

fs::path scratch() {
  static const fs::path d = tamp::test::unique_temp_dir("tamp_fit");
  return d;
}

struct Result {
  int status;
  std::string out, err;
};
std::string slurp(const fs::path& p) {
  std::ifstream f(p);
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}
Result run(const std::string& program, const std::string& args) {
  const fs::path out = scratch() / "stdout", err = scratch() / "stderr";
  const std::string cmd = program + " " + args + " >" + out.string() + " 2>" + err.string();
  const int rc = std::system(cmd.c_str());
  return {WIFEXITED(rc) ? WEXITSTATUS(rc) : -1, slurp(out), slurp(err)};
}
Result tamp_cli(const std::string& args) { return run(TAMP_BINARY, args); }
int lines(const std::string& s) { return static_cast<int>(std::count(s.begin(), s.end(), '\n')); }

std::string fit_error(const std::function<void()>& f) {
  try {
    f();
  } catch (const tamp::FitError& e) {
    return e.what();
  }
  return "";
}

// Known coefficients of the synthetic runs: a = 5 ln PSR - 2, b = 6 ln PSR - 3 (Eqs. (8)-(9)
// in form), Cu_f = 1.41, Cu_c = 1.43, e falling with Cu^m.
constexpr double kA1 = 5.0, kA0 = -2.0, kB1 = 6.0, kB0 = -3.0, kCuF = 1.41, kCuC = 1.43;
double known_a(double psr) { return kA1 * std::log(psr) + kA0; }
double known_b(double psr) { return kB1 * std::log(psr) + kB0; }

// One run at (psr, fc) whose G0 makes Eq. (4) give Eq. (7)'s Cu^m exactly (SI units). seed
// scales G0 by (1 + noise x (seed - 1.5)), so two seeds scatter symmetrically.
tamp::RunRow synthetic_run(double psr, double fc, int seed = 1, double noise = 0.0) {
  tamp::RunRow r;
  r.source = "synthetic";
  r.psr = psr;
  r.fines_content = fc;
  r.CN_m = 4.5 + 0.8 * fc * (1.0 - fc) + 0.05 * std::log(psr);
  r.confining_stress = 150e3;  // not the paper's 200 kPa: the unit handling must hold in general
  r.shear_modulus_particle = 40e9;
  const double cu = tamp::cu_m_eq7(fc, known_a(psr), known_b(psr), kCuF, kCuC);
  r.G0 = tamp::g0_per_cbrt_sigma0_eq3(r.CN_m, cu, 40.0) * std::cbrt(150.0) * 1e6 *
         (1.0 + noise * (seed - 1.5));
  r.void_ratio = 1.2 - 0.15 * cu;
  r.seed = seed;
  if (fc > 0) r.cu_fines = kCuF;
  if (fc < 1) r.cu_coarse = kCuC;
  return r;
}

// FC 0, 0.1, ..., 1 (endpoints = false: 0.1 ... 0.9, where no two runs share a Cu^m).
std::vector<tamp::RunRow> synthetic_runs(const std::vector<double>& psrs, int seeds = 1, double noise = 0.0,
                                         bool endpoints = true) {
  std::vector<tamp::RunRow> rows;
  for (double psr : psrs)
    for (int k = endpoints ? 0 : 1; k <= (endpoints ? 10 : 9); ++k)
      for (int s = 1; s <= seeds; ++s) rows.push_back(synthetic_run(psr, 0.1 * k, s, noise));
  return rows;
}

// summary.csv as `tamp sweep` writes it: the varied keys, then summary fields (a quoted text
// field with a comma among them).
std::string summary_csv(const std::vector<tamp::RunRow>& rows) {
  std::string s = "sample.psr,sample.fines_content,sample.seed,G0,CN_m,void_ratio,warnings,psr,"
                  "fines_content,seed,confining_stress,shear_modulus_particle,Cu_coarse,Cu_fines,"
                  "Nc,Np,Np0,Np1\n";
  char buf[512];
  for (const auto& r : rows) {
    auto opt = [](const std::optional<double>& v) {
      char b[32];
      if (!v) return std::string();
      std::snprintf(b, sizeof b, "%.17g", *v);
      return std::string(b);
    };
    const double np = 400, np0 = 20 + 100 * r.fines_content * (1 - r.fines_content);
    std::snprintf(buf, sizeof buf, "%.17g,%.17g,%d,%.17g,%.17g,%.17g,\"a, b\",%.17g,%.17g,%d,%.17g,%.17g,",
                  r.psr, r.fines_content, int(*r.seed), r.G0, r.CN_m, r.void_ratio, r.psr,
                  r.fines_content, int(*r.seed), r.confining_stress, r.shear_modulus_particle);
    s += buf + opt(r.cu_coarse) + "," + opt(r.cu_fines);
    std::snprintf(buf, sizeof buf, ",%.17g,%.17g,%.17g,%.17g\n", 0.5 * r.CN_m * (np - np0), np, np0, 10.0);
    s += buf;
  }
  return s;
}

fs::path write_file(const fs::path& p, const std::string& text) {
  fs::create_directories(p.parent_path());
  std::ofstream(p) << text;
  return p;
}

}  // namespace

// ---- Eqs. (3)-(5) -----------------------------------------------------------------------------

// Eq. (5) is Eq. (4) at 200 kPa and 29 GPa with its constants rounded to the printed digits:
// the intercept 1.22 / 0.17 rounds to 7.18 and the coefficient of (19.08 CN_m - 66.72) / G0 to
// 34.40 (half a unit in the last printed digit: 0.005). Eq. (4)'s printed 40.20 would give
// 34.36 and fail this.
TEST(FitEquations, Eq4ReducesToEq5AtThePapersStressAndModulus) {
  const double s0 = tamp::paper::sigma0_kpa, gp = tamp::paper::gp_gpa;
  const double cn0 = 66.72 / 19.08;  // (19.08 CN_m - 66.72) = 0
  const double intercept = tamp::cu_m_eq4(150.0, cn0, s0, gp);
  EXPECT_NEAR(intercept, tamp::paper::eq5_intercept, 0.005);
  for (double g0 : {80.0, 150.0, 400.0})
    for (double cn : {4.0, 5.0, 6.0}) {
      const double x = (19.08 * cn - 66.72) / g0;
      const double coefficient = (intercept - tamp::cu_m_eq4(g0, cn, s0, gp)) / x;
      EXPECT_NEAR(coefficient, tamp::paper::eq5_coefficient, 0.005) << "G0 " << g0 << " CN_m " << cn;
      const double eq5 = tamp::paper::eq5_intercept - tamp::paper::eq5_coefficient * x;
      EXPECT_NEAR(tamp::cu_m_eq4(g0, cn, s0, gp), eq5, 0.005 + 0.005 * std::abs(x));
    }
}

// Eq. (4) is the inverse of Eq. (3) for any stress and modulus (units: MPa, kPa, GPa).
TEST(FitEquations, Eq3InvertsEq4) {
  for (double s0 : {50.0, 200.0, 800.0})
    for (double gp : {10.0, 29.0, 70.0})
      for (double g0 : {60.0, 250.0}) {
        const double cu = tamp::cu_m_eq4(g0, 5.2, s0, gp);
        EXPECT_NEAR(tamp::g0_per_cbrt_sigma0_eq3(5.2, cu, gp) * std::cbrt(s0), g0, 1e-12 * g0);
      }
  EXPECT_NE(fit_error([] { tamp::cu_m_eq4(0.0, 5.0, 200, 29); }).find("G0 > 0"), std::string::npos);
  EXPECT_NE(fit_error([] { tamp::g0_per_cbrt_sigma0_eq3(5.0, 1.22 / 0.17, 29); }), "");
}

// ---- Eq. (7) --------------------------------------------------------------------------------

TEST(FitEq7, RecoversKnownAAndBExactly) {
  std::vector<double> fc, cu;
  for (int k = 0; k <= 10; ++k) fc.push_back(0.1 * k), cu.push_back(tamp::cu_m_eq7(0.1 * k, 3.97, 4.33, 1.412, 1.429));
  const tamp::Eq7Fit f = tamp::fit_eq7(fc, cu, 1.412, 1.429);
  EXPECT_NEAR(f.a, 3.97, 1e-10);
  EXPECT_NEAR(f.b, 4.33, 1e-10);
  EXPECT_NEAR(f.r2, 1.0, 1e-12);
  EXPECT_EQ(f.n, 11u);
}

// Cu_f and Cu_c are held, not fitted: the model takes them at FC = 1 and FC = 0 whatever a and
// b are; the points at FC = 0 and 1 do not move a and b (only R^2); and a ramp added to both
// the data and Cu_f leaves a and b unchanged (the held term carries it).
TEST(FitEq7, HoldsCuFAndCuC) {
  for (double a : {-2.0, 0.0, 9.57})
    for (double b : {0.78, 9.05}) {
      EXPECT_DOUBLE_EQ(tamp::cu_m_eq7(0.0, a, b, 1.412, 1.429), 1.429);
      EXPECT_NEAR(tamp::cu_m_eq7(1.0, a, b, 1.412, 1.429), 1.412, 1e-13);
    }
  std::vector<double> fc, cu;
  for (int k = 0; k <= 10; ++k) fc.push_back(0.1 * k), cu.push_back(tamp::cu_m_eq7(0.1 * k, 7.0, 6.51, 1.412, 1.429));
  std::vector<double> moved = cu;
  moved.front() += 0.3, moved.back() -= 0.2;
  const tamp::Eq7Fit f = tamp::fit_eq7(fc, moved, 1.412, 1.429);
  EXPECT_NEAR(f.a, 7.0, 1e-10);
  EXPECT_NEAR(f.b, 6.51, 1e-10);
  EXPECT_LT(f.r2, 0.999);
  std::vector<double> ramped = cu;
  for (std::size_t i = 0; i < fc.size(); ++i) ramped[i] += 0.25 * fc[i];
  const tamp::Eq7Fit g = tamp::fit_eq7(fc, ramped, 1.412 + 0.25, 1.429);
  EXPECT_NEAR(g.a, 7.0, 1e-10);
  EXPECT_NEAR(g.b, 6.51, 1e-10);
  const tamp::Eq7Fit wrong = tamp::fit_eq7(fc, ramped, 1.412, 1.429);  // ramp not held: a, b absorb it
  EXPECT_GT(std::abs(wrong.a - 7.0) + std::abs(wrong.b - 6.51), 0.1);
}

TEST(FitEq7, TooFewOrDegeneratePointsAreErrors) {
  auto fit = [](std::vector<double> fc) {
    std::vector<double> cu;
    for (double f : fc) cu.push_back(1.5 + f * (1 - f));
    return fit_error([&] { tamp::fit_eq7(fc, cu, 1.412, 1.429); });
  };
  EXPECT_NE(fit({0.2, 0.4}).find("at least 3 points, got 2"), std::string::npos);
  EXPECT_NE(fit({0.0, 1.0, 0.0, 1.0}).find("two distinct FC"), std::string::npos);
  EXPECT_NE(fit({0.0, 0.3, 0.3, 1.0}).find("two distinct FC"), std::string::npos);
  EXPECT_NE(fit({0.5, 0.5, 0.5}).find("two distinct FC"), std::string::npos);
  EXPECT_EQ(fit({0.0, 0.3, 0.5, 1.0}), "");
  // Constant Cu^m: R^2 is undefined.
  EXPECT_NE(fit_error([] { tamp::fit_eq7({0.0, 0.3, 0.7}, {1.5, 1.5, 1.5}, 1.5, 1.5); }).find("R^2"),
            std::string::npos);
}

// ---- Eqs. (8)-(9) from Table 2 ---------------------------------------------------------------

// The paper's Table 2 through the same code as `tamp fit`: a = 5.96 ln(PSR) - 2.46 (R^2 0.988)
// and b = 6.13 ln(PSR) - 2.96 (R^2 0.982), the values quoted in the digest from an independent
// least-squares fit, to the printed digits. The printed Eqs. (8)-(9) have the slopes swapped.
TEST(FitLnPsr, TableTwoGivesTheLnFitsWithAAndBSwapped) {
  const tamp::CuModel m = tamp::cu_model_paper(false);
  EXPECT_NEAR(m.ln.a.slope, 5.96, 0.005);
  EXPECT_NEAR(m.ln.a.intercept, -2.46, 0.005);
  EXPECT_NEAR(m.ln.a.r2, 0.988, 0.0005);
  EXPECT_NEAR(m.ln.b.slope, 6.13, 0.005);
  EXPECT_NEAR(m.ln.b.intercept, -2.96, 0.005);
  EXPECT_NEAR(m.ln.b.r2, 0.982, 0.0005);
  EXPECT_EQ(m.ln.a.n, 5u);
  EXPECT_NEAR(m.ln.a.slope, tamp::paper::eq9_slope, 0.005);  // the swap
  EXPECT_NEAR(m.ln.b.slope, tamp::paper::eq8_slope, 0.005);
  EXPECT_GT(std::abs(m.ln.a.slope - tamp::paper::eq8_slope), 0.1);
}

TEST(FitLnPsr, NeedsThreePsrValues) {
  EXPECT_NE(fit_error([] { tamp::fit_ln_psr({7.5}, {9.57}, {9.05}); }).find("3 or more PSR values, got 1"),
            std::string::npos);
  EXPECT_NE(fit_error([] { tamp::fit_ln_psr({2, 7.5, 7.5}, {1, 9, 9}, {1, 9, 9}); }).find("got 2"),
            std::string::npos);
  const tamp::LnPsrFit f = tamp::fit_ln_psr({2, 3, 6}, {known_a(2), known_a(3), known_a(6)},
                                            {known_b(2), known_b(3), known_b(6)});
  EXPECT_NEAR(f.a.slope, kA1, 1e-12);
  EXPECT_NEAR(f.b.intercept, kB0, 1e-12);
  EXPECT_NEAR(f.a_at(9.0), known_a(9.0), 1e-12);
}

// ---- R^2, lines, ranks -------------------------------------------------------------------------

TEST(FitStatistics, RSquaredLineAndSpearman) {
  EXPECT_NEAR(tamp::r_squared({1, 2, 3, 4}, {1, 2, 3, 5}), 1.0 - 1.0 / 5.0, 1e-15);
  EXPECT_NE(fit_error([] { tamp::r_squared({2, 2, 2}, {1, 2, 3}); }), "");
  const tamp::LineFit l = tamp::fit_line({1, 2, 4}, {3, 5, 9});
  EXPECT_NEAR(l.slope, 2.0, 1e-14);
  EXPECT_NEAR(l.intercept, 1.0, 1e-14);
  EXPECT_NE(fit_error([] { tamp::fit_line({2, 2, 2}, {1, 2, 3}); }).find("distinct"), std::string::npos);
  EXPECT_NE(fit_error([] { tamp::fit_line({1, 2}, {1, 2}); }).find("at least 3"), std::string::npos);
  EXPECT_NEAR(tamp::pearson({1, 2, 3}, {2, 4, 7}), 15.0 / std::sqrt(228.0), 1e-15);
  EXPECT_NEAR(tamp::spearman({1, 2, 3, 4}, {1, 8, 27, 64}), 1.0, 1e-15);   // any monotone map
  EXPECT_NEAR(tamp::spearman({1, 2, 3, 4}, {9, 4, 1, 0}), -1.0, 1e-15);
  EXPECT_NEAR(tamp::spearman({1, 2, 2, 3}, {1, 2, 3, 4}), 4.5 / std::sqrt(22.5), 1e-15);  // mean ranks
  EXPECT_NE(fit_error([] { tamp::spearman({1, 1, 1}, {1, 2, 3}); }).find("constant"), std::string::npos);
}

// ---- fit_runs --------------------------------------------------------------------------------

TEST(FitRuns, RecoversKnownCoefficientsAndValidatesTheHeldOutPsr) {
  tamp::RunTable t;
  t.rows = synthetic_runs({2.0, 3.0, 4.45, 6.0, 7.5, 9.0});
  const json fit = tamp::fit_runs(t, {});
  EXPECT_NEAR(fit["Cu_f"].get<double>(), kCuF, 1e-14);
  EXPECT_NEAR(fit["Cu_c"].get<double>(), kCuC, 1e-14);
  ASSERT_EQ(fit["fits"].size(), 6u);
  for (const json& f : fit["fits"]) {
    const double psr = f["psr"];
    EXPECT_NEAR(f["a"].get<double>(), known_a(psr), 1e-9) << psr;
    EXPECT_NEAR(f["b"].get<double>(), known_b(psr), 1e-9) << psr;
    EXPECT_EQ(f["n"], 11);
    EXPECT_EQ(f["held_out"].get<bool>(), psr == 9.0);
  }
  EXPECT_NEAR(fit["ln_fit"]["a"]["slope"].get<double>(), kA1, 1e-9);
  EXPECT_NEAR(fit["ln_fit"]["a"]["intercept"].get<double>(), kA0, 1e-9);
  EXPECT_NEAR(fit["ln_fit"]["b"]["slope"].get<double>(), kB1, 1e-9);
  EXPECT_NEAR(fit["ln_fit"]["b"]["intercept"].get<double>(), kB0, 1e-9);
  EXPECT_EQ(fit["ln_fit"]["n"], 5);
  ASSERT_EQ(fit["validation"].size(), 1u);
  const json& v = fit["validation"][0];
  EXPECT_NEAR(v["r2"].get<double>(), 1.0, 1e-9);
  EXPECT_EQ(v["points"].size(), 11u);
  for (const json& p : v["points"])
    EXPECT_NEAR(p["predicted"].get<double>(), p["G0_per_cbrt_sigma0"].get<double>(), 1e-9);
  // e falls with Cu^m, but the runs at FC = 0 (and 1) share one Cu^m up to rounding: ties.
  EXPECT_LT(fit["e_vs_Cu_m"]["eq4"]["spearman"].get<double>(), -0.99);
  EXPECT_LT(fit["e_vs_Cu_m"]["eq7_9"]["spearman"].get<double>(), -0.99);
  EXPECT_EQ(fit["runs"].size(), 66u);
  const std::string md = tamp::fit_markdown(fit);
  EXPECT_NE(md.find("| 9 |"), std::string::npos);
  EXPECT_EQ(md.find("nan"), std::string::npos);
}

// Beside tamp's numbers the paper's: Table 2's a and b at its PSR values, its ln(PSR) lines, and
// the held-out PSR predicted with them. Each Table 2 prediction is `tamp predict`'s (another
// code path) and the R^2 is recomputed here from the points.
TEST(FitRuns, ThePapersNumbersBesideTampsAndItsValidation) {
  tamp::RunTable t;
  t.rows = synthetic_runs({2.0, 3.0, 4.45, 6.0, 7.5, 9.0});
  const json fit = tamp::fit_runs(t, {});
  for (const json& f : fit["fits"]) {
    const double psr = f["psr"];
    const auto it = std::find(tamp::paper::table2_psr.begin(), tamp::paper::table2_psr.end(), psr);
    if (it == tamp::paper::table2_psr.end()) {
      EXPECT_FALSE(f.contains("table2_a")) << psr;
      continue;
    }
    const auto i = it - tamp::paper::table2_psr.begin();
    EXPECT_EQ(f["table2_a"].get<double>(), tamp::paper::table2_a[i]) << psr;
    EXPECT_EQ(f["table2_b"].get<double>(), tamp::paper::table2_b[i]) << psr;
  }
  EXPECT_EQ(fit["fits"][1]["table2_a"], 3.97);  // PSR 3, as printed in Table 2
  const json& paper = fit["paper"];
  EXPECT_EQ(paper["table2"].size(), 5u);
  EXPECT_EQ(paper["table2"][4]["b"], 9.05);
  EXPECT_NEAR(paper["ln_fit_table2"]["a"]["slope"].get<double>(), 5.96, 0.005);
  EXPECT_EQ(paper["eqs8_9_printed"]["a"]["slope"], 6.13);
  EXPECT_EQ(paper["validation_r2_psr9"], 0.936);

  const json& v = fit["validation"][0];
  const json& t2 = v["table2"];
  const tamp::CuModel m = tamp::cu_model_paper(false);
  EXPECT_EQ(t2["a"].get<double>(), m.ln.a_at(9.0));
  EXPECT_EQ(t2["b"].get<double>(), m.ln.b_at(9.0));
  std::vector<double> measured, predicted;
  for (const json& p : v["points"]) {
    const double fc = p["fines_content"], cn = p["CN_m"];
    const json g = tamp::predict_g0(m, 9.0, fc, cn, 150e3, 40e9);
    EXPECT_NEAR(p["predicted_table2"].get<double>(), g["G0_per_cbrt_sigma0"].get<double>(),
                1e-12 * std::abs(g["G0_per_cbrt_sigma0"].get<double>()))
        << fc;
    measured.push_back(p["G0_per_cbrt_sigma0"]);
    predicted.push_back(p["predicted_table2"]);
  }
  double mean = 0, ss_res = 0, ss_tot = 0;
  for (double x : measured) mean += x / measured.size();
  for (std::size_t k = 0; k < measured.size(); ++k)
    ss_res += std::pow(measured[k] - predicted[k], 2), ss_tot += std::pow(measured[k] - mean, 2);
  EXPECT_NEAR(t2["r2"].get<double>(), 1.0 - ss_res / ss_tot, 1e-12);
  EXPECT_LT(t2["r2"].get<double>(), 0.99);  // the synthetic runs' law is not the paper's
  EXPECT_NEAR(v["r2"].get<double>(), 1.0, 1e-9);

  const std::string md = tamp::fit_markdown(fit);
  EXPECT_NE(md.find("| 11 | 1.6 | 0.78 |"), std::string::npos) << md;  // PSR 2: n, Table 2's a, b
  EXPECT_NE(md.find("| a, the paper's Table 2 | 5.96"), std::string::npos) << md;
  EXPECT_NE(md.find("the paper's R^2 at PSR 9: 0.936"), std::string::npos) << md;
}

TEST(FitRuns, RankCorrelationOfVoidRatioAgainstCuM) {
  tamp::RunTable t;
  t.rows = synthetic_runs({2.0, 3.0, 6.0}, 1, 0.0, false);
  json r = tamp::fit_runs(t, {})["e_vs_Cu_m"];
  EXPECT_NEAR(r["eq4"]["spearman"].get<double>(), -1.0, 1e-12);
  EXPECT_TRUE(r["eq4"]["monotonic_decreasing"].get<bool>());
  EXPECT_EQ(r["eq4"]["n"], 27);
  std::swap(t.rows[2].void_ratio, t.rows[20].void_ratio);  // one pair out of order
  r = tamp::fit_runs(t, {})["e_vs_Cu_m"];
  EXPECT_GT(r["eq4"]["spearman"].get<double>(), -0.999);
  EXPECT_FALSE(r["eq4"]["monotonic_decreasing"].get<bool>());
}

// Noise on G0 lowers R^2 below 1 but keeps every number finite; options override Cu_f / Cu_c.
TEST(FitRuns, NoisySeedsAndOverrides) {
  tamp::RunTable t;
  t.rows = synthetic_runs({2.0, 3.0, 7.5, 9.0}, 2, 0.05);
  tamp::FitOptions o;
  o.cu_f = 1.5;
  const json fit = tamp::fit_runs(t, o);
  EXPECT_EQ(fit["Cu_f"], 1.5);
  EXPECT_NE(fit["Cu_f_source"].get<std::string>().find("--cu-f"), std::string::npos);
  EXPECT_EQ(fit["fits"][0]["n"], 22);
  EXPECT_LT(fit["fits"][0]["r2"].get<double>(), 1.0);
  EXPECT_LT(fit["validation"][0]["r2"].get<double>(), 1.0);
  EXPECT_EQ(fit.dump().find(":null"), std::string::npos);
}

// Cu_f and Cu_c default to the runs' values weighted by their sphere counts: a sample with two
// coarse spheres (Cu_coarse ~1) barely moves the coarse grading's Cu; without counts, a plain mean.
TEST(FitRuns, FractionCuWeightedBySphereCount) {
  tamp::RunTable t;
  t.rows = synthetic_runs({2.0, 3.0, 7.5, 9.0});
  for (auto& r : t.rows) {
    r.n_coarse = 1000.0 * (1.0 - r.fines_content);
    r.n_fines = 1000.0 * r.fines_content;
  }
  t.rows[9].cu_coarse = 1.0;  // PSR 2, FC 0.9: 100 coarse spheres with a Cu of 1
  double sw = 0.0, swc = 0.0, plain = 0.0;
  int n = 0;
  for (const auto& r : t.rows)
    if (r.cu_coarse) sw += *r.n_coarse, swc += *r.n_coarse * *r.cu_coarse, plain += *r.cu_coarse, ++n;
  json fit = tamp::fit_runs(t, {});
  EXPECT_NEAR(fit["Cu_c"].get<double>(), swc / sw, 1e-12);
  EXPECT_NE(fit["Cu_c_source"].get<std::string>().find("weighted by n_coarse"), std::string::npos);
  EXPECT_NEAR(fit["Cu_f"].get<double>(), kCuF, 1e-12);
  t.rows[3].n_coarse.reset();  // a run without its count: the plain mean of every run
  fit = tamp::fit_runs(t, {});
  EXPECT_NEAR(fit["Cu_c"].get<double>(), plain / n, 1e-12);
  EXPECT_EQ(fit["Cu_c_source"].get<std::string>().find("weighted"), std::string::npos);
}

// Bad data: a clear error or a per-PSR "skipped" reason, never a NaN.
TEST(FitRuns, TooFewPointsSinglePsrAndBadRunsAreReported) {
  // One PSR: its Eq. (7) fit stands; the ln(PSR) fit and what rests on it say why they are not.
  tamp::RunTable single;
  single.rows = synthetic_runs({7.5});
  const json one = tamp::fit_runs(single, {});
  ASSERT_EQ(one["fits"].size(), 1u);
  EXPECT_NEAR(one["fits"][0]["a"].get<double>(), known_a(7.5), 1e-9);
  EXPECT_TRUE(one["ln_fit"].is_null());
  const std::string why = one["ln_fit_skipped"];
  EXPECT_NE(why.find("3 or more PSR values, got 1 (fitted, not held out: PSR 7.5)"), std::string::npos) << why;
  EXPECT_TRUE(one["validation"].empty());
  EXPECT_NE(one["validation_skipped"].get<std::string>().find("ln(PSR) fit"), std::string::npos);
  EXPECT_TRUE(one["e_vs_Cu_m"]["eq7_9"].contains("skipped"));
  EXPECT_TRUE(one["e_vs_Cu_m"]["eq4"].contains("spearman"));
  // No PSR with an Eq. (7) fit: nothing to write.
  tamp::RunTable none;
  none.rows = {synthetic_run(2, 0.3), synthetic_run(2, 0.5), synthetic_run(6, 0.3)};
  const std::string e = fit_error([&] { tamp::fit_runs(none, {}); });
  EXPECT_EQ(e.rfind("no PSR has an Eq. (7) fit; PSR 2 skipped: ", 0), 0u) << e;
  EXPECT_NE(e.find("; PSR 6 skipped: "), std::string::npos) << e;

  tamp::RunTable t;
  t.rows = synthetic_runs({2.0, 3.0, 6.0, 7.5});
  t.rows.push_back(synthetic_run(4.45, 0.3));
  t.rows.push_back(synthetic_run(4.45, 0.6));
  t.rows.push_back(synthetic_run(3.0, 0.5));
  t.rows.back().G0 = -1.0;
  t.skipped.push_back({"x.csv:9", "null CN_m"});
  const json fit = tamp::fit_runs(t, {});
  const json& f445 = fit["fits"][2];
  EXPECT_EQ(f445["psr"], 4.45);
  EXPECT_NE(f445["skipped"].get<std::string>().find("at least 3 points"), std::string::npos);
  EXPECT_FALSE(f445.contains("a"));
  EXPECT_EQ(fit["ln_fit"]["n"], 4);
  EXPECT_EQ(fit["excluded"].size(), 2u);
  EXPECT_NE(fit["validation"][0]["skipped"].get<std::string>().find("no runs"), std::string::npos);
  EXPECT_EQ(fit.dump().find(":null"), std::string::npos);
  EXPECT_NE(tamp::fit_markdown(fit).find("skipped"), std::string::npos);

  tamp::RunTable no_cu;
  no_cu.rows = synthetic_runs({2.0, 3.0, 6.0});
  for (auto& r : no_cu.rows) r.cu_fines.reset();
  EXPECT_NE(fit_error([&] { tamp::fit_runs(no_cu, {}); }).find("--cu-f"), std::string::npos);
}

// ---- loading ---------------------------------------------------------------------------------

TEST(FitLoad, CsvAndH5RowsAndTheirErrors) {
  const fs::path dir = scratch() / "load";
  const fs::path csv = write_file(dir / "summary.csv", summary_csv(synthetic_runs({2.0})));
  tamp::RunTable t = tamp::load_runs({dir.string()});
  ASSERT_EQ(t.rows.size(), 11u);
  EXPECT_EQ(t.rows[3].source, csv.string() + ":5");
  EXPECT_DOUBLE_EQ(t.rows[3].G0, synthetic_run(2.0, 0.3).G0);
  EXPECT_FALSE(t.rows[0].cu_fines.has_value());  // FC = 0: empty cell
  EXPECT_TRUE(t.rows[0].cu_coarse.has_value());

  auto load_error = [](const fs::path& p) {
    try {
      tamp::load_runs({p.string()});
    } catch (const std::runtime_error& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  const std::string text = slurp(csv);
  std::string no_cn = text;
  no_cn.replace(no_cn.find(",CN_m,"), 6, ",CNm,");
  EXPECT_EQ(load_error(write_file(dir / "no_cn.csv", no_cn)), (dir / "no_cn.csv").string() + ": no column 'CN_m'");
  const std::string header = text.substr(0, text.find('\n') + 1);
  EXPECT_NE(load_error(write_file(dir / "word.csv", header + "2,0.3,1,abc,5,0.6,x,2,0.3,1,2e5,2.9e10,1.4,1.4,1,2,3,4\n"))
                .find("word.csv:2: column G0: 'abc' is not a number"),
            std::string::npos);
  EXPECT_NE(load_error(write_file(dir / "fc.csv", header + "2,0.3,1,1e8,5,0.6,x,2,1.5,1,2e5,2.9e10,1.4,1.4,1,2,3,4\n"))
                .find("fc.csv:2: fines_content = 1.5 is outside [0, 1]"),
            std::string::npos);
  EXPECT_NE(load_error(write_file(dir / "short.csv", header + "2,0.3\n")).find("short.csv:2: 2 fields"),
            std::string::npos);
  EXPECT_NE(load_error(write_file(dir / "quote.csv", header + "2,\"0.3\n")).find("unterminated"), std::string::npos);
  EXPECT_NE(load_error(dir / "missing.csv").find("no such file"), std::string::npos);
  fs::create_directories(dir / "empty");
  EXPECT_NE(load_error(dir / "empty").find("neither summary.csv nor .h5"), std::string::npos);
  const tamp::RunTable nulls = tamp::load_runs(
      {write_file(dir / "null.csv", header + "2,0.3,1,1e8,,0.6,\"x\ny\",2,0.3,1,2e5,2.9e10,1.4,1.4,1,2,3,4\n").string()});
  ASSERT_EQ(nulls.skipped.size(), 1u);
  EXPECT_EQ(nulls.skipped[0].reason, "null CN_m");

  // .h5: the /results attributes, NaN as null.
  tamp::ResultData r;
  r.version = "test";
  r.scalars = {{"psr", 3.0}, {"fines_content", 0.4}, {"G0", 2e8}, {"CN_m", 5.1}, {"void_ratio", 0.5},
               {"confining_stress", 2e5}, {"shear_modulus_particle", 2.9e10}, {"Cu_fines", std::nan("")}};
  fs::create_directories(dir / "h5");
  tamp::write_result((dir / "h5" / "a.h5").string(), r);
  t = tamp::load_runs({(dir / "h5").string()});
  ASSERT_EQ(t.rows.size(), 1u);
  EXPECT_EQ(t.rows[0].CN_m, 5.1);
  EXPECT_FALSE(t.rows[0].cu_fines.has_value());
  r.scalars.erase(r.scalars.begin() + 3);  // CN_m
  tamp::write_result((dir / "b.h5").string(), r);
  EXPECT_EQ(load_error(dir / "b.h5"), (dir / "b.h5").string() + ": /results has no attribute CN_m");
}

// ---- the command line --------------------------------------------------------------------------

TEST(FitCli, FitsASyntheticSummaryAndWritesJsonAndMarkdown) {
  const fs::path dir = scratch() / "sweep";
  write_file(dir / "summary.csv", summary_csv(synthetic_runs({2.0, 3.0, 4.45, 6.0, 7.5, 9.0})));
  const Result r = tamp_cli("fit " + dir.string());
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NE(r.out.find("## Eq. (7) per PSR"), std::string::npos);
  const json fit = json::parse(slurp(dir / "fit.json"));
  for (const json& f : fit["fits"]) {
    EXPECT_NEAR(f["a"].get<double>(), known_a(f["psr"]), 1e-9);
    EXPECT_NEAR(f["b"].get<double>(), known_b(f["psr"]), 1e-9);
  }
  EXPECT_NEAR(fit["ln_fit"]["b"]["slope"].get<double>(), kB1, 1e-9);
  EXPECT_NEAR(fit["validation"][0]["r2"].get<double>(), 1.0, 1e-9);
  EXPECT_EQ(slurp(dir / "fit.md"), r.out);
  EXPECT_FALSE(fs::exists(dir / "fit.json.tmp"));

  const fs::path out = scratch() / "held" / "fit2.json";
  fs::create_directories(out.parent_path());
  const Result h = tamp_cli("fit " + (dir / "summary.csv").string() + " --holdout 2 9 --cu-c 1.5 -o " + out.string());
  ASSERT_EQ(h.status, 0) << h.err;
  const json fit2 = json::parse(slurp(out));
  EXPECT_EQ(fit2["validation"].size(), 2u);
  EXPECT_EQ(fit2["ln_fit"]["n"], 4);
  EXPECT_EQ(fit2["Cu_c"], 1.5);
  EXPECT_TRUE(fs::exists(scratch() / "held" / "fit2.md"));
}

TEST(FitCli, BadInputIsOneLineAndWritesNothing) {
  const fs::path dir = scratch() / "bad";
  auto expect_error = [&](const std::string& args, const std::string& what) {
    const Result r = tamp_cli(args);
    EXPECT_EQ(r.status, 1) << args;
    EXPECT_NE(r.err.find(what), std::string::npos) << r.err;
    EXPECT_EQ(lines(r.err), 1) << r.err;
    EXPECT_FALSE(fs::exists(dir / "fit.json")) << args;
    EXPECT_FALSE(fs::exists(dir / "fit.md")) << args;
  };
  std::string csv = summary_csv(synthetic_runs({7.5}));
  csv.replace(csv.find(",void_ratio,"), 12, ",porosity,");
  write_file(dir / "summary.csv", csv);
  expect_error("fit " + dir.string(), "summary.csv: no column 'void_ratio'");
  write_file(dir / "summary.csv", summary_csv({synthetic_run(2, 0.3), synthetic_run(3, 0.3), synthetic_run(6, 0.3)}));
  expect_error("fit " + dir.string(), "no PSR has an Eq. (7) fit; PSR 2 skipped: the Eq. (7) fit needs at least 3 points, got 1");
  expect_error("fit " + (dir / "nothing.h5").string() + " -o " + (dir / "fit.json").string(), "nothing.h5: no such file");
}

// A sweep of two PSR values: the per-PSR Eq. (7) fits are written (exit 0); fit.json, fit.md
// and stderr say that the ln(PSR) fit and the validation could not be computed, and why.
// tamp predict refuses the file, naming the reason; figures.py draws a and b without lines.
TEST(FitCli, TwoPsrValuesWriteThePerPsrFitsAndSayWhatIsMissing) {
  const fs::path dir = scratch() / "two_psr";
  write_file(dir / "summary.csv", summary_csv(synthetic_runs({2.0, 3.0})));
  const Result r = tamp_cli("fit " + dir.string());
  ASSERT_EQ(r.status, 0) << r.err;
  const json fit = json::parse(slurp(dir / "fit.json"));
  ASSERT_EQ(fit["fits"].size(), 2u);
  for (const json& f : fit["fits"]) {
    EXPECT_NEAR(f["a"].get<double>(), known_a(f["psr"]), 1e-9);
    EXPECT_NEAR(f["b"].get<double>(), known_b(f["psr"]), 1e-9);
  }
  const std::string ln_why =
      "the ln(PSR) fit of Eqs. (8)-(9) needs Eq. (7) fits at 3 or more PSR values, got 2 "
      "(fitted, not held out: PSR 2, 3)";
  const std::string validation_why = "it predicts from the ln(PSR) fit of Eqs. (8)-(9), not computed";
  EXPECT_TRUE(fit["ln_fit"].is_null());
  EXPECT_EQ(fit["ln_fit_skipped"], ln_why);
  EXPECT_EQ(fit["validation"], json::array());
  EXPECT_EQ(fit["validation_skipped"], validation_why);
  EXPECT_EQ(r.err, "tamp fit: ln_fit not computed: " + ln_why + "\ntamp fit: validation not computed: " +
                       validation_why + "\n");
  const std::string md = slurp(dir / "fit.md");
  EXPECT_EQ(md, r.out);
  char row[64];
  std::snprintf(row, sizeof row, "| 3 | %.4g | %.4g |", known_a(3), known_b(3));
  EXPECT_NE(md.find(row), std::string::npos) << md;
  EXPECT_NE(md.find("Not computed: " + ln_why + "."), std::string::npos) << md;
  EXPECT_NE(md.find("Not computed: " + validation_why + "."), std::string::npos) << md;

  const Result p = tamp_cli("predict --fit " + (dir / "fit.json").string() + " --psr 4 --fc 0.4 --cn 5.5");
  EXPECT_EQ(p.status, 1);
  EXPECT_EQ(p.err, "tamp: " + (dir / "fit.json").string() + ": /ln_fit: not computed (" + ln_why +
                       "); a prediction needs it\n");
  const Result f = run("MPLBACKEND=Agg /usr/bin/python3", std::string(TAMP_SOURCE_DIR) + "/tools/figures.py " +
                                                              dir.string() + " -o " + (dir / "figs").string());
  ASSERT_EQ(f.status, 0) << f.err;
  EXPECT_TRUE(fs::exists(dir / "figs" / "fig11_ab_vs_PSR.png"));
  EXPECT_NE(f.err.find("no validated (held-out) PSR"), std::string::npos) << f.err;
}

// The output is checked before the runs are read and fitted: one line naming it and the OS reason.
TEST(FitCli, UnwritableOutputIsOneLineAndWritesNothing) {
  const fs::path dir = scratch() / "unwritable";
  write_file(dir / "summary.csv", summary_csv(synthetic_runs({2.0, 3.0, 4.45, 6.0, 7.5, 9.0})));
  const fs::path file = write_file(dir / "plain_file", "x");
  for (const auto& [out, reason] : {std::pair{dir / "missing" / "fit.json", "No such file or directory"},
                                    std::pair{file / "fit.json", "Not a directory"}}) {
    const Result r = tamp_cli("fit " + dir.string() + " -o " + out.string());
    EXPECT_EQ(r.status, 1) << out;
    EXPECT_NE(r.err.find(out.string() + ": cannot create a file in " + out.parent_path().string() +
                         ": " + reason),
              std::string::npos)
        << r.err;
    EXPECT_EQ(lines(r.err), 1) << r.err;
    EXPECT_EQ(r.out, "");
  }
  EXPECT_FALSE(fs::exists(dir / "fit.json"));
  EXPECT_FALSE(fs::exists(dir / "fit.md"));
}

TEST(PredictCli, PaperCoefficientsAndAFitFile) {
  Result r = tamp_cli("predict --psr 9 --fc 0.3 --cn 5.0");
  ASSERT_EQ(r.status, 0) << r.err;
  json p = json::parse(r.out);
  const tamp::CuModel m = tamp::cu_model_paper(false);
  const double cu = tamp::cu_m_eq7(0.3, m.ln.a_at(9), m.ln.b_at(9), 1.412, 1.429);
  EXPECT_NEAR(p["Cu_m"].get<double>(), cu, 1e-12);
  // G0 in Pa at the defaults 200 kPa and 29 GPa: Eq. (4) of it gives Cu^m back.
  EXPECT_NEAR(tamp::cu_m_eq4(p["G0"].get<double>() / 1e6, 5.0, 200, 29), cu, 1e-12);
  EXPECT_NEAR(p["G0_per_cbrt_sigma0"].get<double>() * std::cbrt(200.0) * 1e6, p["G0"].get<double>(),
              1e-12 * p["G0"].get<double>());

  r = tamp_cli("predict --psr 9 --fc 0.3 --cn 5.0 --printed");
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_NEAR(json::parse(r.out)["a"].get<double>(), 6.13 * std::log(9.0) - 2.98, 1e-12);

  const fs::path dir = scratch() / "predict";
  write_file(dir / "summary.csv", summary_csv(synthetic_runs({2.0, 3.0, 6.0})));
  ASSERT_EQ(tamp_cli("fit " + dir.string()).status, 0);
  r = tamp_cli("predict --fit " + (dir / "fit.json").string() + " --psr 4 --fc 0.4 --cn 5.5 --sigma0 150e3 --gp 40e9");
  ASSERT_EQ(r.status, 0) << r.err;
  p = json::parse(r.out);
  EXPECT_NEAR(p["a"].get<double>(), known_a(4.0), 1e-9);
  // At one Cu^m, sigma0 and Gp, Eq. (3) scales G0 with (19.08 CN_m - 66.72).
  const tamp::RunRow at4 = synthetic_run(4.0, 0.4);
  const double g0 = at4.G0 * (19.08 * 5.5 - 66.72) / (19.08 * at4.CN_m - 66.72);
  EXPECT_NEAR(p["G0"].get<double>(), g0, 1e-8 * g0);

  r = tamp_cli("predict --psr 9 --fc 1.5 --cn 5");
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find("--fc: 1.5 is outside [0, 1]"), std::string::npos) << r.err;
  r = tamp_cli("predict --fit " + write_file(dir / "broken.json", "{\"Cu_f\": 1.4}").string() + " --psr 9 --fc 0.3 --cn 5");
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.err.find("broken.json: /ln_fit/a/slope: missing"), std::string::npos) << r.err;
}

// tools/figures.py on a small synthetic sweep: exits 0 and writes every figure as a PNG.
TEST(Figures, ScriptDrawsEveryFigureFromASyntheticSweep) {
  const fs::path dir = scratch() / "figs";
  const auto rows = synthetic_runs({2.0, 3.0, 7.5, 9.0}, 2, 0.03);
  write_file(dir / "summary.csv", summary_csv(rows));
  for (double fc : {0.0, 0.3, 1.0}) {  // PSD curves of a few runs, as `tamp run` stores them
    tamp::ResultData r;
    r.version = "test";
    r.scalars = {{"psr", 7.5}, {"fines_content", fc}, {"seed", 1}};
    std::vector<double> d, pass;
    for (int i = 0; i < 50; ++i) {
      const bool fine = i < 50 * fc;
      d.push_back((fine ? 0.002 : 0.015) * (0.67 + 0.0133 * i));
      pass.push_back((i + 1) / 50.0);
    }
    std::sort(d.begin(), d.end());
    r.psd = {{"diameter", d}, {"passing", pass}};
    tamp::write_result((dir / ("run_fc" + std::to_string(int(fc * 10)) + ".h5")).string(), r);
  }
  ASSERT_EQ(tamp_cli("fit " + dir.string()).status, 0);
  const fs::path out = scratch() / "figs_out";
  const Result r = run("MPLBACKEND=Agg /usr/bin/python3", std::string(TAMP_SOURCE_DIR) + "/tools/figures.py " +
                                                              dir.string() + " -o " + out.string());
  ASSERT_EQ(r.status, 0) << r.err;
  for (const char* name : {"fig02_psd", "fig04_G0_vs_FC", "fig05_CNm_vs_FC", "fig06_counts_vs_FC",
                           "fig07_G0_vs_CNm", "fig08_e_vs_FC", "fig09_Cum_vs_FC", "fig10_Cum_fits",
                           "fig11_ab_vs_PSR", "fig12_predicted_vs_measured", "fig14_e_vs_Cum"}) {
    const fs::path png = out / (std::string(name) + ".png");
    ASSERT_TRUE(fs::exists(png)) << png;
    EXPECT_GT(fs::file_size(png), 5000u) << png;
    EXPECT_EQ(slurp(png).substr(1, 3), "PNG") << png;
  }
  // The summary named as a CSV file: the same figures but Fig. 2, which needs the runs' files.
  const fs::path out_csv = scratch() / "figs_out_csv";
  const Result c = run("MPLBACKEND=Agg /usr/bin/python3", std::string(TAMP_SOURCE_DIR) + "/tools/figures.py " +
                                                              (dir / "summary.csv").string() + " -o " + out_csv.string());
  ASSERT_EQ(c.status, 0) << c.err;
  EXPECT_FALSE(fs::exists(out_csv / "fig02_psd.png"));
  EXPECT_NE(c.err.find("skipped: Fig. 2: no sweep directory"), std::string::npos) << c.err;
  for (const char* name : {"fig04_G0_vs_FC", "fig11_ab_vs_PSR", "fig12_predicted_vs_measured"})
    EXPECT_EQ(slurp(out_csv / (std::string(name) + ".png")).substr(1, 3), "PNG") << name;
}

// tools/rev_table.py on a synthetic summary of two PSR: it names each row below the size and
// equilibrium criteria and each FC short of seeds, exits 1 for them, and prints the seeds' G0;
// on complete rows it exits 0 and --cut writes exactly that PSR's rows.
TEST(RevTable, ChecksCriteriaAndCoverageAndCutsOnePsr) {
  const auto summary = [](bool complete) {
    std::string s = "sample.psr,sample.fines_content,sample.seed,G0,void_ratio,CN_m,Np,box_over_dmax,"
                    "box_over_d50,unbalanced_ratio,warnings,probe_quasi_static,cpu_s\n";
    char buf[256];
    for (double psr : {3.0, 4.45})
      for (int k = 0; k <= 10; ++k)
        for (int seed = 1; seed <= 2; ++seed) {
          const bool short_box = !complete && psr == 3.0 && k == 4 && seed == 2;
          // FC 70 %: seeds 16 MPa apart, 7.4 % of their mean (a third wanted), unless complete
          const double g0 = 200e6 + 1e6 * k + (seed == 2 ? (!complete && k == 7 ? 16e6 : 2e6) : 0.0);
          std::snprintf(buf, sizeof buf, "%g,%.1f,%d,%.17g,0.5,5.5,%d,%g,12.0,9.9e-06,,1,3600\n", psr,
                        0.1 * k, seed, g0, 1000 + k, short_box ? 5.7 : 6.0);
          s += buf;
        }
    return s;
  };
  const fs::path dir = scratch() / "rev_table";
  const std::string script = "/usr/bin/python3 " + std::string(TAMP_SOURCE_DIR) + "/tools/rev_table.py ";
  write_file(dir / "bad.csv", summary(false));
  Result r = run(script, (dir / "bad.csv").string() + " --psr 3");
  EXPECT_EQ(r.status, 1) << r.err;
  EXPECT_NE(r.err.find("walls FC 0.4 seed 2: box/d_max 5.70 < 5.8"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("walls FC 0.7: seeds differ by 7.4 % in G0, a third wanted"), std::string::npos) << r.err;
  EXPECT_EQ(lines(r.err), 2) << r.err;
  EXPECT_NE(r.out.find("| 70 | 1007 | 6.00 | 12.00 | 207.0/223.0 |"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("walls: 22 runs, 22.00 CPU h"), std::string::npos) << r.out;

  write_file(dir / "good.csv", summary(true));
  r = run(script, (dir / "good.csv").string() + " --psr 4.45 --cut " + (dir / "cut.csv").string());
  EXPECT_EQ(r.status, 0) << r.err;
  EXPECT_EQ(r.err, "");
  std::string expect = summary(true);
  const std::string header = expect.substr(0, expect.find('\n') + 1);
  expect = header + expect.substr(expect.find("\n4.45,") + 1);  // the PSR 4.45 rows, in order
  EXPECT_EQ(slurp(dir / "cut.csv"), expect);
  // --png draws the PSR beside another summary; a path it cannot write is one line and exit 2.
  r = run("MPLBACKEND=Agg " + script, (dir / "good.csv").string() + " --psr 3 --periodic " +
                                          (dir / "good.csv").string() + " --png " + (dir / "psr3.png").string());
  EXPECT_EQ(r.status, 0) << r.err;
  ASSERT_TRUE(fs::exists(dir / "psr3.png"));
  EXPECT_GT(fs::file_size(dir / "psr3.png"), 5000u);
  EXPECT_EQ(slurp(dir / "psr3.png").substr(1, 3), "PNG");
  r = run("MPLBACKEND=Agg " + script, (dir / "good.csv").string() + " --psr 3 --png " +
                                          (dir / "no_such_dir" / "psr3.png").string());
  EXPECT_EQ(r.status, 2);
  EXPECT_EQ(lines(r.err), 1) << r.err;
  EXPECT_NE(r.err.find("psr3.png: cannot write"), std::string::npos) << r.err;
  r = run(script, (dir / "good.csv").string() + " --psr 9");
  EXPECT_EQ(r.status, 2);
  EXPECT_NE(r.err.find("no row at PSR 9"), std::string::npos) << r.err;
}
