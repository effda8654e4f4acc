#include "runtime/analysis/fit_report.hpp"

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <optional>
#include <sstream>
#include <stdexcept>

#include "runtime/io/result_io.hpp"

namespace tamp {
namespace {

using json = nlohmann::json;

// SI -> the paper's units of Eqs. (3)-(5).
constexpr double kPaPerMPa = 1e6, kPaPerKPa = 1e3, kPaPerGPa = 1e9;

// PSR values closer than this (relative) are one PSR: CSV text may round the last digits.
bool same_psr(double a, double b) { return std::abs(a - b) <= 1e-6 * std::max(std::abs(a), std::abs(b)); }

std::string num(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.4g", v);
  return buf;
}

// A run that enters the fit, with the quantities of the paper's equations.
struct Point {
  const RunRow* row;
  double cu_m;            // Eq. (4)
  double g0_per_cbrt_s0;  // measured G0 / sigma0^(1/3), MPa / kPa^(1/3)
  double gp_gpa;
};

struct PsrGroup {
  double psr;
  std::vector<const Point*> points;
};

std::vector<PsrGroup> group_by_psr(const std::vector<Point>& pts) {
  std::vector<PsrGroup> groups;
  for (const Point& p : pts) {
    auto g = std::find_if(groups.begin(), groups.end(), [&](const PsrGroup& g) { return same_psr(g.psr, p.row->psr); });
    if (g == groups.end()) groups.push_back({p.row->psr, {&p}});
    else g->points.push_back(&p);
  }
  std::sort(groups.begin(), groups.end(), [](const PsrGroup& a, const PsrGroup& b) { return a.psr < b.psr; });
  return groups;
}

// The given value, else the mean of the runs' value of one fraction.
std::pair<double, std::string> fraction_cu(const std::optional<double>& given, const char* option,
                                           const std::vector<Point>& pts,
                                           std::optional<double> RunRow::*field,
                                           std::optional<double> RunRow::*count, const char* column,
                                           const char* count_column) {
  if (given) return {*given, std::string("given (") + option + ")"};
  // Weighted by the spheres of that fraction: a high-PSR sample with one or two coarse spheres
  // has a Cu of ~1 that says nothing about the fraction's grading, a pure sample of 2000
  // spheres a Cu within 1 % of the generator's. Unweighted when any run lacks the count.
  bool counted = true;
  for (const Point& p : pts)
    if (p.row->*field && !(p.row->*count && *(p.row->*count) > 0.0)) counted = false;
  double sum = 0.0, weight = 0.0;
  std::size_t n = 0;
  for (const Point& p : pts)
    if (p.row->*field) {
      const double w = counted ? *(p.row->*count) : 1.0;
      sum += w * *(p.row->*field), weight += w, ++n;
    }
  if (n == 0)
    throw FitError(std::string("no run has ") + column + " (Cu of that fraction alone); give " + option);
  return {sum / weight, "mean of " + std::to_string(n) + " runs' " + column +
                            (counted ? std::string(" weighted by ") + count_column : std::string())};
}

// e against Cu^m: Spearman's rho and whether e falls strictly as Cu^m rises (every pair).
json rank_entry(const std::vector<double>& cu_m, const std::vector<double>& e) {
  json j;
  j["n"] = cu_m.size();
  try {
    j["spearman"] = spearman(cu_m, e);
  } catch (const FitError& err) {
    j["skipped"] = err.what();
    return j;
  }
  bool monotonic = true;
  for (std::size_t i = 0; i < cu_m.size() && monotonic; ++i)
    for (std::size_t k = 0; k < cu_m.size(); ++k)
      if (cu_m[i] < cu_m[k] && !(e[i] > e[k])) monotonic = false;
  j["monotonic_decreasing"] = monotonic;
  return j;
}

json validate_psr(const PsrGroup& g, const LnPsrFit& ln, double cu_f, double cu_c) {
  json v;
  v["psr"] = g.psr;
  v["n"] = g.points.size();
  const double a = ln.a_at(g.psr), b = ln.b_at(g.psr);
  v["a"] = a;
  v["b"] = b;
  std::vector<double> measured, predicted;
  json points = json::array();
  try {
    for (const Point* p : g.points) {
      const double cu = cu_m_eq7(p->row->fines_content, a, b, cu_f, cu_c);
      const double pred = g0_per_cbrt_sigma0_eq3(p->row->CN_m, cu, p->gp_gpa);
      measured.push_back(p->g0_per_cbrt_s0);
      predicted.push_back(pred);
      points.push_back({{"source", p->row->source},
                        {"fines_content", p->row->fines_content},
                        {"CN_m", p->row->CN_m},
                        {"Cu_m", cu},
                        {"G0_per_cbrt_sigma0", p->g0_per_cbrt_s0},
                        {"predicted", pred}});
    }
    v["r2"] = r_squared(measured, predicted);
    const double r = pearson(measured, predicted);
    v["r2_linear"] = r * r;
  } catch (const FitError& e) {
    v["skipped"] = e.what();
  }
  v["points"] = points;
  return v;
}

// Safety net for the contract "never a NaN": names the first non-finite number.
void require_finite(const json& j, const std::string& path) {
  if (j.is_number_float() && !std::isfinite(j.get<double>()))
    throw std::logic_error("tamp fit: internal error: non-finite value at " + path);
  if (j.is_object())
    for (const auto& [k, v] : j.items()) require_finite(v, path + "." + k);
  if (j.is_array())
    for (std::size_t i = 0; i < j.size(); ++i) require_finite(j[i], path + "[" + std::to_string(i) + "]");
}

std::string psr_list(const std::vector<double>& v) {
  std::string s;
  for (double p : v) s += (s.empty() ? "" : ", ") + num(p);
  return s.empty() ? "none" : s;
}

json line_json(const LineFit& l) { return json{{"slope", l.slope}, {"intercept", l.intercept}, {"r2", l.r2}}; }

// The paper's numbers, for the reader to set beside tamp's: never used by the fits.
json paper_numbers() {
  json table2 = json::array();
  for (std::size_t i = 0; i < paper::table2_psr.size(); ++i)
    table2.push_back({{"psr", paper::table2_psr[i]}, {"a", paper::table2_a[i]}, {"b", paper::table2_b[i]}});
  const CuModel t2 = cu_model_paper(false);
  return {{"Cu_f", paper::cu_f},
          {"Cu_c", paper::cu_c},
          {"table2", table2},
          {"ln_fit_table2", {{"a", line_json(t2.ln.a)}, {"b", line_json(t2.ln.b)}}},
          {"eqs8_9_printed",
           {{"a", {{"slope", paper::eq8_slope}, {"intercept", paper::eq8_intercept}}},
            {"b", {{"slope", paper::eq9_slope}, {"intercept", paper::eq9_intercept}}}}},
          {"validation_r2_psr9", paper::validation_r2_psr9}};
}

// Table 2's entry at this PSR, if it has one.
std::optional<std::size_t> table2_index(double psr) {
  for (std::size_t i = 0; i < paper::table2_psr.size(); ++i)
    if (same_psr(paper::table2_psr[i], psr)) return i;
  return std::nullopt;
}

// The validation of one held-out PSR with tamp's coefficients, and beside it with the paper's
// (the ln(PSR) fit of Table 2, Cu,f and Cu,c of the paper): "table2" and each point's
// "predicted_table2".
json validate_psr_both(const PsrGroup& g, const LnPsrFit& ln, double cu_f, double cu_c) {
  json v = validate_psr(g, ln, cu_f, cu_c);
  const CuModel t2 = cu_model_paper(false);
  json p = validate_psr(g, t2.ln, t2.cu_f, t2.cu_c);
  json t = {{"coefficients", t2.source + ", Cu_f " + num(t2.cu_f) + ", Cu_c " + num(t2.cu_c)},
            {"a", p["a"]},
            {"b", p["b"]}};
  for (const char* k : {"r2", "r2_linear", "skipped"})
    if (p.contains(k)) t[k] = p[k];
  v["table2"] = t;
  for (std::size_t i = 0; i < v["points"].size() && i < p["points"].size(); ++i)
    v["points"][i]["predicted_table2"] = p["points"][i]["predicted"];
  return v;
}

}  // namespace

json fit_runs(const RunTable& table, const FitOptions& opt) {
  json out;
  json excluded = json::array();
  for (const SkippedRun& s : table.skipped) excluded.push_back({{"source", s.source}, {"reason", s.reason}});
  std::vector<Point> pts;
  for (const RunRow& r : table.rows) {
    const double gp = r.shear_modulus_particle / kPaPerGPa, s0 = r.confining_stress / kPaPerKPa;
    try {
      pts.push_back({&r, cu_m_eq4(r.G0 / kPaPerMPa, r.CN_m, s0, gp), r.G0 / kPaPerMPa / std::cbrt(s0), gp});
    } catch (const FitError& e) {
      excluded.push_back({{"source", r.source}, {"reason", e.what()}});
    }
  }
  if (pts.empty())
    throw FitError("no run can enter the fit" +
                   (excluded.empty() ? std::string()
                                     : " (" + excluded[0]["source"].get<std::string>() + ": " +
                                           excluded[0]["reason"].get<std::string>() + ")"));

  const auto [cu_f, cu_f_source] = fraction_cu(opt.cu_f, "--cu-f", pts, &RunRow::cu_fines, &RunRow::n_fines,
                                             "Cu_fines", "n_fines");
  const auto [cu_c, cu_c_source] = fraction_cu(opt.cu_c, "--cu-c", pts, &RunRow::cu_coarse, &RunRow::n_coarse,
                                             "Cu_coarse", "n_coarse");
  out["Cu_f"] = cu_f;
  out["Cu_c"] = cu_c;
  out["Cu_f_source"] = cu_f_source;
  out["Cu_c_source"] = cu_c_source;
  out["units"] = {{"G0", "Pa"},
                  {"confining_stress", "Pa"},
                  {"shear_modulus_particle", "Pa"},
                  {"G0_per_cbrt_sigma0", "MPa/kPa^(1/3) (the paper's units)"},
                  {"fines_content", "mass fraction 0..1"}};

  json runs = json::array();
  for (const Point& p : pts) {
    json r = {{"source", p.row->source},       {"psr", p.row->psr},
              {"fines_content", p.row->fines_content}, {"G0", p.row->G0},
              {"CN_m", p.row->CN_m},           {"void_ratio", p.row->void_ratio},
              {"confining_stress", p.row->confining_stress},
              {"shear_modulus_particle", p.row->shear_modulus_particle},
              {"G0_per_cbrt_sigma0", p.g0_per_cbrt_s0}, {"Cu_m", p.cu_m}};
    if (p.row->seed) r["seed"] = *p.row->seed;
    runs.push_back(r);
  }
  out["runs"] = runs;

  const std::vector<PsrGroup> groups = group_by_psr(pts);
  auto held_out = [&](double psr) {
    return std::any_of(opt.holdout.begin(), opt.holdout.end(), [&](double h) { return same_psr(h, psr); });
  };
  json fits = json::array();
  std::vector<double> fit_psr, fit_a, fit_b;
  std::string skipped_note;
  for (const PsrGroup& g : groups) {
    json f = {{"psr", g.psr}, {"n", g.points.size()}, {"held_out", held_out(g.psr)}};
    if (const auto i = table2_index(g.psr)) f["table2_a"] = paper::table2_a[*i], f["table2_b"] = paper::table2_b[*i];
    std::vector<double> fc, cu;
    for (const Point* p : g.points) fc.push_back(p->row->fines_content), cu.push_back(p->cu_m);
    try {
      const Eq7Fit e = fit_eq7(fc, cu, cu_f, cu_c);
      f["a"] = e.a;
      f["b"] = e.b;
      f["r2"] = e.r2;
      if (!held_out(g.psr)) fit_psr.push_back(g.psr), fit_a.push_back(e.a), fit_b.push_back(e.b);
    } catch (const FitError& e) {
      f["skipped"] = e.what();
      skipped_note += "; PSR " + num(g.psr) + " skipped: " + e.what();
    }
    fits.push_back(f);
  }
  out["fits"] = fits;
  if (std::none_of(fits.begin(), fits.end(), [](const json& f) { return f.contains("a"); }))
    throw FitError("no PSR has an Eq. (7) fit" + skipped_note);

  // The per-PSR fits stand on their own: without 3 PSR values the ln(PSR) fit, and what is
  // built on it, is null or empty with its reason, and the rest is still written.
  std::optional<LnPsrFit> ln;
  try {
    ln = fit_ln_psr(fit_psr, fit_a, fit_b);
    out["ln_fit"] = {{"a", line_json(ln->a)}, {"b", line_json(ln->b)}, {"n", fit_psr.size()}, {"psr", fit_psr}};
  } catch (const FitError& e) {
    out["ln_fit"] = nullptr;
    out["ln_fit_skipped"] = std::string(e.what()) + " (fitted, not held out: PSR " + psr_list(fit_psr) + ")";
  }

  json validation = json::array();
  if (!ln && !opt.holdout.empty()) {
    out["validation_skipped"] = "it predicts from the ln(PSR) fit of Eqs. (8)-(9), not computed";
  } else {
    for (double h : opt.holdout) {
      const auto g = std::find_if(groups.begin(), groups.end(), [&](const PsrGroup& g) { return same_psr(g.psr, h); });
      if (g == groups.end()) validation.push_back({{"psr", h}, {"n", 0}, {"skipped", "no runs at this PSR"}});
      else validation.push_back(validate_psr_both(*g, *ln, cu_f, cu_c));
    }
  }
  out["validation"] = validation;

  std::vector<double> cu_measured, cu_model, e;
  for (const Point& p : pts) {
    cu_measured.push_back(p.cu_m);
    if (ln) cu_model.push_back(cu_m_eq7(p.row->fines_content, ln->a_at(p.row->psr), ln->b_at(p.row->psr), cu_f, cu_c));
    e.push_back(p.row->void_ratio);
  }
  out["e_vs_Cu_m"] = {{"eq4", rank_entry(cu_measured, e)},
                      {"eq7_9", ln ? rank_entry(cu_model, e)
                                   : json{{"n", 0}, {"skipped", "no ln(PSR) fit of Eqs. (8)-(9)"}}}};
  out["excluded"] = excluded;
  out["paper"] = paper_numbers();
  require_finite(out, "fit");
  return out;
}

std::string fit_markdown(const json& fit) {
  std::ostringstream m;
  auto cell = [](const json& j, const char* key) { return j.contains(key) ? num(j[key].get<double>()) : "-"; };
  auto text = [](const std::string& s) {  // a '|' in a cell would end it
    std::string out;
    for (char c : s) out += c == '|' ? std::string("\\|") : std::string(1, c);
    return out;
  };
  m << "# tamp fit\n\n"
    << fit["runs"].size() << " runs, " << fit["excluded"].size() << " excluded. "
    << "Cu,f = " << num(fit["Cu_f"]) << " (" << fit["Cu_f_source"].get<std::string>() << "), "
    << "Cu,c = " << num(fit["Cu_c"]) << " (" << fit["Cu_c_source"].get<std::string>() << ").\n\n"
    << "## Eq. (7) per PSR\n\n| PSR | a | b | R^2 | n | Table 2 a | Table 2 b | note |\n"
    << "|---|---|---|---|---|---|---|---|\n";
  for (const json& f : fit["fits"]) {
    std::string note = f["held_out"].get<bool>() ? "held out of Eqs. (8)-(9)" : "";
    if (f.contains("skipped")) note = "skipped: " + f["skipped"].get<std::string>();
    m << "| " << num(f["psr"]) << " | " << cell(f, "a") << " | " << cell(f, "b") << " | " << cell(f, "r2")
      << " | " << f["n"].get<std::size_t>() << " | " << cell(f, "table2_a") << " | " << cell(f, "table2_b")
      << " | " << text(note) << " |\n";
  }
  const json& paper = fit["paper"];
  const auto paper_lines = [&] {
    for (const char* k : {"a", "b"})
      m << "| " << k << ", the paper's Table 2 | " << num(paper["ln_fit_table2"][k]["slope"]) << " | "
        << num(paper["ln_fit_table2"][k]["intercept"]) << " | " << num(paper["ln_fit_table2"][k]["r2"]) << " |\n";
    for (const char* k : {"a", "b"})
      m << "| " << k << ", the paper's Eqs. (8)-(9) as printed | " << num(paper["eqs8_9_printed"][k]["slope"])
        << " | " << num(paper["eqs8_9_printed"][k]["intercept"]) << " | - |\n";
  };
  const json& ln = fit["ln_fit"];
  if (ln.is_null()) {
    m << "\n## Eqs. (8)-(9): a, b = slope ln(PSR) + intercept\n\nNot computed: "
      << text(fit["ln_fit_skipped"]) << ". The paper's:\n\n| | slope | intercept | R^2 |\n|---|---|---|---|\n";
    paper_lines();
  } else {
    m << "\n## Eqs. (8)-(9): a, b = slope ln(PSR) + intercept (" << ln["n"].get<std::size_t>()
      << " PSR values)\n\n| | slope | intercept | R^2 |\n|---|---|---|---|\n";
    for (const char* k : {"a", "b"})
      m << "| " << k << " | " << num(ln[k]["slope"]) << " | " << num(ln[k]["intercept"]) << " | "
        << num(ln[k]["r2"]) << " |\n";
    paper_lines();
  }
  m << "\n## Validation: Eqs. (7)-(9) and (3) at held-out PSR\n";
  if (fit.contains("validation_skipped"))
    m << "\nNot computed: " << text(fit["validation_skipped"]) << ".\n";
  else if (fit["validation"].empty())
    m << "\nNo PSR held out.\n";
  for (const json& v : fit["validation"]) {
    m << "\n### PSR " << num(v["psr"]);
    if (v.contains("skipped")) {
      m << ": skipped, " << text(v["skipped"]) << "\n";
      if (!v.contains("points") || v["points"].empty()) continue;
    } else {
      m << ": a = " << num(v["a"]) << ", b = " << num(v["b"]) << ", R^2 = " << num(v["r2"])
        << " (about y = x; " << num(v["r2_linear"]) << " about the regression line), n = "
        << v["n"].get<std::size_t>() << "\n";
    }
    if (v.contains("table2")) {
      const json& t = v["table2"];
      m << "\nWith the paper's coefficients (" << text(t["coefficients"]) << "): a = " << num(t["a"])
        << ", b = " << num(t["b"]) << ", "
        << (t.contains("skipped") ? "R^2 not computed: " + text(t["skipped"])
                                  : "R^2 = " + num(t["r2"]) + " (" + num(t["r2_linear"]) +
                                        " about the regression line)")
        << "; the paper's R^2 at PSR 9: " << num(paper["validation_r2_psr9"]) << ".\n";
    }
    m << "\n| FC | CN_m | Cu^m | G0/sigma0^(1/3) measured | predicted | predicted, Table 2 |\n"
      << "|---|---|---|---|---|---|\n";
    for (const json& p : v["points"])
      m << "| " << num(p["fines_content"]) << " | " << num(p["CN_m"]) << " | " << num(p["Cu_m"]) << " | "
        << num(p["G0_per_cbrt_sigma0"]) << " | " << num(p["predicted"]) << " | "
        << cell(p, "predicted_table2") << " |\n";
  }
  m << "\n## e against Cu^m (Spearman rank correlation)\n\n| Cu^m from | rho | n | e falls monotonically |\n"
    << "|---|---|---|---|\n";
  for (const auto& [key, label] : {std::pair{"eq4", "Eq. (4), measured G0"}, std::pair{"eq7_9", "Eqs. (7)-(9)"}}) {
    const json& r = fit["e_vs_Cu_m"][key];
    m << "| " << label << " | " << (r.contains("skipped") ? "skipped: " + text(r["skipped"]) : num(r["spearman"]))
      << " | " << r["n"].get<std::size_t>() << " | "
      << (r.contains("monotonic_decreasing") ? (r["monotonic_decreasing"].get<bool>() ? "yes" : "no") : "-") << " |\n";
  }
  m << "\n## Runs (G0/sigma0^(1/3) in MPa/kPa^(1/3))\n\n"
    << "| source | PSR | FC | seed | G0 (MPa) | CN_m | e | G0/sigma0^(1/3) | Cu^m (Eq. 4) |\n"
    << "|---|---|---|---|---|---|---|---|---|\n";
  for (const json& r : fit["runs"])
    m << "| " << text(r["source"]) << " | " << num(r["psr"]) << " | " << num(r["fines_content"]) << " | "
      << cell(r, "seed") << " | " << num(r["G0"].get<double>() / kPaPerMPa) << " | " << num(r["CN_m"]) << " | "
      << num(r["void_ratio"]) << " | " << num(r["G0_per_cbrt_sigma0"]) << " | " << num(r["Cu_m"]) << " |\n";
  if (!fit["excluded"].empty()) {
    m << "\n## Excluded runs\n\n| source | reason |\n|---|---|\n";
    for (const json& x : fit["excluded"])
      m << "| " << text(x["source"]) << " | " << text(x["reason"]) << " |\n";
  }
  return m.str();
}

CuModel cu_model_paper(bool printed) {
  CuModel m;
  m.cu_f = paper::cu_f;
  m.cu_c = paper::cu_c;
  if (printed) {
    m.ln.a = {paper::eq8_slope, paper::eq8_intercept, 0.0, 0};
    m.ln.b = {paper::eq9_slope, paper::eq9_intercept, 0.0, 0};
    m.source = "the paper's Eqs. (8)-(9) as printed";
  } else {
    const std::vector<double> psr(paper::table2_psr.begin(), paper::table2_psr.end());
    m.ln = fit_ln_psr(psr, {paper::table2_a.begin(), paper::table2_a.end()},
                      {paper::table2_b.begin(), paper::table2_b.end()});
    m.source = "ln(PSR) fit of the paper's Table 2";
  }
  return m;
}

CuModel cu_model_from_fit(const std::string& path) {
  std::ifstream f(path);
  if (!f) throw std::runtime_error(path + ": cannot open fit file");
  json j;
  try {
    j = json::parse(f);
  } catch (const json::exception&) {
    throw std::runtime_error(path + ": not a JSON file");
  }
  auto get = [&](const json::json_pointer& p) {
    if (!j.contains(p) || !j[p].is_number()) throw std::runtime_error(path + ": " + p.to_string() + ": missing or not a number");
    return j[p].get<double>();
  };
  if (j.contains("ln_fit") && j["ln_fit"].is_null())
    throw std::runtime_error(path + ": /ln_fit: not computed (" +
                             j.value("ln_fit_skipped", std::string("no reason given")) +
                             "); a prediction needs it");
  CuModel m;
  m.ln.a = {get(json::json_pointer("/ln_fit/a/slope")), get(json::json_pointer("/ln_fit/a/intercept")), 0.0, 0};
  m.ln.b = {get(json::json_pointer("/ln_fit/b/slope")), get(json::json_pointer("/ln_fit/b/intercept")), 0.0, 0};
  m.cu_f = get(json::json_pointer("/Cu_f"));
  m.cu_c = get(json::json_pointer("/Cu_c"));
  m.source = path;
  return m;
}

json predict_g0(const CuModel& model, double psr, double fc, double cn_m, double sigma0_pa, double gp_pa) {
  auto bad = [](const char* option, double v, const char* range) {
    throw std::runtime_error(std::string(option) + ": " + num(v) + " is outside " + range);
  };
  if (!(psr >= 1.0) || !std::isfinite(psr)) bad("--psr", psr, "[1, inf)");
  if (!(fc >= 0.0 && fc <= 1.0)) bad("--fc", fc, "[0, 1] (a mass fraction)");
  if (!std::isfinite(cn_m) || !(cn_m > 0.0)) bad("--cn", cn_m, "(0, inf)");
  if (!(sigma0_pa > 0.0) || !std::isfinite(sigma0_pa)) bad("--sigma0", sigma0_pa, "(0, inf) Pa");
  if (!(gp_pa > 0.0) || !std::isfinite(gp_pa)) bad("--gp", gp_pa, "(0, inf) Pa");
  const double a = model.ln.a_at(psr), b = model.ln.b_at(psr);
  const double cu = cu_m_eq7(fc, a, b, model.cu_f, model.cu_c);
  const double s0_kpa = sigma0_pa / kPaPerKPa;
  const double ratio = g0_per_cbrt_sigma0_eq3(cn_m, cu, gp_pa / kPaPerGPa);
  json j = {{"psr", psr},     {"fines_content", fc},   {"CN_m", cn_m},
            {"confining_stress", sigma0_pa}, {"shear_modulus_particle", gp_pa},
            {"a", a},         {"b", b},                {"Cu_f", model.cu_f},
            {"Cu_c", model.cu_c}, {"Cu_m", cu},        {"G0", ratio * std::cbrt(s0_kpa) * kPaPerMPa},
            {"G0_per_cbrt_sigma0", ratio},             {"coefficients", model.source}};
  require_finite(j, "predict");
  return j;
}

void write_text_files(const std::vector<std::pair<std::string, std::string>>& files) {
  std::vector<std::string> temps;
  auto cleanup = [&] {
    for (const auto& t : temps) std::remove(t.c_str());
  };
  // Each staged whole and synced as PATH.tmp first; the renames into place come last.
  for (const auto& [path, text] : files) {
    temps.push_back(path + ".tmp");
    try {
      write_file_atomically(temps.back(), text, temps.back() + ".part");
    } catch (const std::runtime_error&) {
      cleanup();
      throw;  // "PATH.tmp: cannot write PATH.tmp.part: <OS reason>"
    }
  }
  for (std::size_t i = 0; i < files.size(); ++i)
    if (std::rename(temps[i].c_str(), files[i].first.c_str()) != 0) {
      const int error = errno;
      cleanup();
      throw std::runtime_error(files[i].first + ": cannot rename " + temps[i] +
                               " into place: " + std::strerror(error));
    }
}

}  // namespace tamp
