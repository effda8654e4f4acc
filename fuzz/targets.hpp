// The hostile-input checks behind the libFuzzer harnesses (fuzz/fuzz_*.cpp) and their
// regression test (tests/test_fuzz_regressions.cpp): each function feeds one input through a
// reader exactly as the `tamp` command line calls it, and checks what a user would see.
//
// Each returns an Outcome: accepted (and what was read is consistent), or refused with a clean
// error: the documented exception type, one line, naming the file (or the --set item). Anything
// else is its `problem`; the harness aborts on it (a libFuzzer finding), the test fails with it.
// Crashes, leaks and undefined behaviour are for the sanitizers to catch.
#pragma once
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>
#include <string>
#include <string_view>
#include <vector>

#include "runtime/analysis/fit_report.hpp"
#include "runtime/analysis/run_table.hpp"
#include "runtime/io/config.hpp"
#include "runtime/io/packing.hpp"
#include "runtime/io/result_io.hpp"
#include "runtime/run/run.hpp"
#include "runtime/sweep/sweep.hpp"

namespace tamp::fuzz {

namespace fs = std::filesystem;

struct Outcome {
  bool accepted = false;
  std::string problem;  // empty: a clean acceptance or refusal
};
inline Outcome accepted() { return {true, ""}; }
inline Outcome problem(std::string what) { return {false, std::move(what)}; }

// A scratch directory per process for the readers that take a path.
inline fs::path scratch_dir() {
  const fs::path d = fs::temp_directory_path() / ("tamp_fuzz_" + std::to_string(::getpid()));
  fs::create_directories(d);
  return d;
}

inline fs::path write_input(const fs::path& path, std::string_view bytes) {
  std::ofstream(path, std::ios::binary | std::ios::trunc).write(bytes.data(), bytes.size());
  return path;
}

// A refusal: clean when `what` is one non-empty line starting with one of the prefixes.
inline Outcome refusal(const std::string& what, const std::vector<std::string>& prefixes) {
  if (what.empty()) return problem("empty error message");
  if (what.find('\n') != std::string::npos) return problem("error message of several lines: " + what);
  for (const std::string& p : prefixes)
    if (what.compare(0, p.size(), p) == 0) return {};
  return problem("error message does not name the source (" + prefixes.front() + "): " + what);
}

// The config target's input: TOML text, then optionally a line "%%" and one --set item per line.
struct ConfigInput {
  std::string text;
  std::vector<std::string> overrides;
};
inline ConfigInput split_config_input(std::string_view bytes) {
  ConfigInput in;
  const std::string_view mark = "\n%%\n";
  const auto at = bytes.find(mark);
  in.text = std::string(bytes.substr(0, at));
  if (at == std::string_view::npos) return in;
  std::string_view rest = bytes.substr(at + mark.size());
  while (!rest.empty()) {
    const auto end = rest.find('\n');
    in.overrides.emplace_back(rest.substr(0, end));
    rest = end == std::string_view::npos ? std::string_view() : rest.substr(end + 1);
  }
  return in;
}

// parse_config, as `tamp run CONFIG --set ...` (load_config) calls it. An accepted config's
// canonical TOML (the config as run, stored in results and checkpoints) must read back to the
// same values: resume compares configs through it.
inline Outcome config_input(std::string_view bytes) {
  const ConfigInput in = split_config_input(bytes);
  Config c;
  try {
    c = parse_config(in.text, "fuzz.toml", in.overrides, ".");
  } catch (const ConfigError& e) {
    return refusal(e.what(), {"fuzz.toml", "--set "});
  } catch (const std::exception& e) {
    return problem(std::string("not a ConfigError: ") + e.what());
  }
  Config again;
  try {
    again = parse_config(c.text, "canonical.toml", {}, ".");
  } catch (const std::exception& e) {
    return problem(std::string("canonical TOML of an accepted config is refused: ") + e.what());
  }
  if (const auto d = differing_keys(c, again); !d.empty())
    return problem("canonical TOML reads back differently: " + d.front());
  if (again.text != c.text) return problem("canonical TOML is not a fixed point");
  return accepted();
}

// A small valid base config for the sweep target, beside the grid (base = "base.toml").
inline constexpr std::string_view kSweepBase =
    "[sample]\nparticles = 400\npsr = 2.0\nfines_content = 0.3\n[output]\nprogress = false\n";

// plan_sweep, as `tamp sweep GRID` calls it (grid, base and every run's config are read and
// checked). The runs must be the product of the axes, with distinct file names, and each run's
// config must hold its axis values.
inline Outcome sweep_input(std::string_view bytes, const fs::path& dir) {
  if (!fs::exists(dir / "base.toml")) write_input(dir / "base.toml", kSweepBase);
  const std::string grid = write_input(dir / "grid.toml", bytes).string();
  SweepPlan plan;
  try {
    plan = plan_sweep(grid, (dir / "out").string());
  } catch (const std::runtime_error& e) {   // ConfigError is one
    return refusal(e.what(), {grid, "/"});  // the grid or the (absolute) base
  } catch (const std::exception& e) {
    return problem(std::string("not a std::runtime_error: ") + e.what());
  }
  std::size_t product = 1;
  for (const auto& axis : load_sweep_grid(grid).axes) product *= axis.second.size();
  if (plan.runs.size() != product)
    return problem(std::to_string(plan.runs.size()) + " runs, the axes give " +
                   std::to_string(product));
  std::set<std::string> names;
  for (const SweepRun& r : plan.runs) {
    if (!names.insert(r.name).second) return problem("two runs share the file name " + r.name);
    for (const auto& [key, literal] : r.parameters) {
      const auto dot = key.find('.');
      // Appended, not "[" + ...: gcc 12 warns falsely (-Wrestrict) on const char* + string&&.
      const std::string header = std::string("[").append(key, 0, dot).append("]\n");
      const auto section = r.config_text.find(header);
      const std::string line =
          std::string("\n").append(key, dot + 1).append(" = ").append(literal).append("\n");
      if (section == std::string::npos ||
          r.config_text.find(line, section + header.size() - 1) == std::string::npos)
        return problem("run " + r.name + ": its config does not hold " + key + " = " + literal);
    }
  }
  return accepted();
}

// read_packing, as `tamp bench-scene PACKING` and sample.packing call it.
inline Outcome packing_input(std::string_view bytes, const fs::path& dir) {
  const std::string path = write_input(dir / "packing.txt", bytes).string();
  Packing p;
  try {
    p = read_packing(path);
  } catch (const std::runtime_error& e) {
    return refusal(e.what(), {path + ":"});
  } catch (const std::exception& e) {
    return problem(std::string("not a std::runtime_error: ") + e.what());
  }
  if (p.x.size() != p.size() || p.y.size() != p.size() || p.z.size() != p.size())
    return problem("coordinate arrays of different lengths");
  for (std::size_t i = 0; i < p.size(); ++i)
    if (!(std::isfinite(p.x[i]) && std::isfinite(p.y[i]) && std::isfinite(p.z[i]) &&
          std::isfinite(p.r[i]) && p.r[i] > 0))
      return problem("accepted a non-finite value or a non-positive radius, particle " +
                     std::to_string(i));
  return accepted();
}

// The readers of a result file: `tamp info` (result_summary, printed as JSON), `tamp fit`
// (load_runs, then fit_runs) and read_result with the arrays (the library reader of the
// contract). Accepted: `tamp info` and `tamp fit` read the file (it may lack the arrays).
inline Outcome result_input(std::string_view bytes, const fs::path& dir) {
  const std::string path = write_input(dir / "result.h5", bytes).string();
  const std::vector<std::string> from_path = {path + ": "};
  Outcome info, fit, arrays;
  try {
    const nlohmann::json j = result_summary(path);
    (void)j.dump();                                                 // `tamp info --json`
    for (const auto& item : j.items()) (void)item.value().dump();  // `tamp info`
    info = accepted();
  } catch (const std::runtime_error& e) {
    info = refusal(e.what(), from_path);
  } catch (const std::exception& e) {
    info = problem(std::string("tamp info: not a std::runtime_error: ") + e.what());
  }
  try {
    const RunTable table = load_runs({path});
    fit = accepted();
    try {
      (void)fit_runs(table, FitOptions{}).dump();
    } catch (const FitError& e) {  // a single run cannot be fitted: fine, if said in one line
      fit = refusal(e.what(), {""});
      fit.accepted = fit.problem.empty();
    }
  } catch (const std::runtime_error& e) {
    fit = refusal(e.what(), from_path);
  } catch (const std::exception& e) {
    fit = problem(std::string("tamp fit: not a std::runtime_error: ") + e.what());
  }
  try {
    (void)read_result(path, true);
    arrays = accepted();
  } catch (const std::runtime_error& e) {
    arrays = refusal(e.what(), from_path);
  } catch (const std::exception& e) {
    arrays = problem(std::string("read_result: not a std::runtime_error: ") + e.what());
  }
  for (const Outcome* o : {&info, &fit, &arrays})
    if (!o->problem.empty()) return *o;
  return {info.accepted && fit.accepted, ""};
}

}  // namespace tamp::fuzz
