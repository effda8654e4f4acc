#include "runtime/sweep/sweep.hpp"

#include <fcntl.h>
#include <signal.h>
#include <sys/file.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <limits>
#include <set>
#include <stdexcept>
#include <thread>

#include "runtime/io/checkpoint.hpp"
#include "runtime/io/result_io.hpp"
#include "runtime/run/run.hpp"
#include "tamp_git_commit.hpp"

namespace tamp {
namespace fs = std::filesystem;
namespace {

// Children run quietly: their stderr goes to the log, where a progress line is noise. First,
// so that the grid's own [set] may turn it back on.
std::vector<std::string> child_overrides(const SweepRun& run) {
  std::vector<std::string> o = {"output.progress=false"};
  o.insert(o.end(), run.overrides.begin(), run.overrides.end());
  return o;
}

std::string result_path(const SweepPlan& p, std::size_t run) {
  return (fs::path(p.dir) / (p.runs[run].name + ".h5")).string();
}
std::string failure_path(const SweepPlan& p, std::size_t run) {
  return (fs::path(p.dir) / (p.runs[run].name + ".failed.json")).string();
}
std::string log_path(const SweepPlan& p, std::size_t run) {
  return (fs::path(p.dir) / (p.runs[run].name + ".log")).string();
}

// A TOML literal as JSON: numbers, booleans, arrays and basic strings share the syntax.
nlohmann::ordered_json literal_json(const std::string& literal) {
  try {
    return nlohmann::ordered_json::parse(literal);
  } catch (const nlohmann::json::exception&) {
    return literal;
  }
}

std::string encode_value(const std::string& literal) {
  std::string v = literal;
  if (v.size() >= 2 && v.front() == '"' && v.back() == '"') {
    v = v.substr(1, v.size() - 2);
  } else if (!v.empty() && v.front() == '[') {
    std::erase_if(v, [](char c) { return c == '[' || c == ']' || c == ' '; });
  }
  std::string out;
  for (const unsigned char c : v) {
    if (std::isalnum(c) || c == '.' || c == ',' || c == '+' || c == '-') {
      out += static_cast<char>(c);
    } else {
      char buf[4];
      std::snprintf(buf, sizeof buf, "%%%02X", static_cast<unsigned>(c));
      out += buf;
    }
  }
  return out;
}

// Manifest and summary: a temporary unique to this process, since where the filesystem has no
// locks two shards may write them at once.
void write_shared(const std::string& path, const std::string& text) {
  write_file_atomically(path, text, path + ".tmp." + std::to_string(::getpid()));
}

// Exclusive flock on DIR/.sweep.lock for the scope. Where the filesystem has no locks the
// update goes ahead unlocked: the files it writes are still whole, only possibly not newest.
class DirLock {
 public:
  explicit DirLock(const std::string& dir) {
    const std::string path = (fs::path(dir) / ".sweep.lock").string();
    fd_ = ::open(path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
    if (fd_ >= 0)
      while (::flock(fd_, LOCK_EX) != 0 && errno == EINTR) {
      }
  }
  ~DirLock() {
    if (fd_ >= 0) ::close(fd_);
  }
  DirLock(const DirLock&) = delete;
  DirLock& operator=(const DirLock&) = delete;

 private:
  int fd_ = -1;
};

std::string csv_field(const std::string& s) {
  if (s.find_first_of(",\"\n\r") == std::string::npos) return s;
  std::string out = "\"";
  for (const char c : s) out += c == '"' ? std::string("\"\"") : std::string(1, c);
  return out + "\"";
}
template <class Json>
std::string csv_value(const Json& v) {
  if (v.is_null()) return "";
  if (v.is_string()) return csv_field(v.template get<std::string>());
  return csv_field(v.dump());  // numbers round-trip exactly
}

std::string last_line(const std::string& path) {
  std::ifstream f(path);
  std::string line, last;
  while (std::getline(f, line))
    if (line.find_first_not_of(" \t\r") != std::string::npos) last = line;
  if (last.size() > 400) last = last.substr(0, 400) + "...";
  return last.empty() ? "no output" : last;
}

std::string exit_text(int wait_status) {
  if (wait_status == -1) return "lost (not a child of this process)";
  if (WIFEXITED(wait_status)) return "exit " + std::to_string(WEXITSTATUS(wait_status));
  if (WIFSIGNALED(wait_status)) {
    const int sig = WTERMSIG(wait_status);
    const char* name = ::strsignal(sig);
    return "killed by signal " + std::to_string(sig) + (name ? std::string(" (") + name + ")" : "");
  }
  return "status " + std::to_string(wait_status);
}

}  // namespace

std::string run_name(const std::vector<std::pair<std::string, std::string>>& parameters) {
  if (parameters.empty()) return "run";
  const auto short_key = [](const std::string& k) { return k.substr(k.rfind('.') + 1); };
  std::string name;
  for (const auto& [key, literal] : parameters) {
    std::size_t sharing = 0;
    for (const auto& other : parameters) sharing += short_key(other.first) == short_key(key);
    if (!name.empty()) name += '_';
    name += (sharing > 1 ? key : short_key(key)) + "=" + encode_value(literal);
  }
  return name;
}

namespace {
// Appends each point's [more_seeds] runs: a point is a combination of the other axes' values,
// its runs those of the [grid] seeds; a [more_seeds] run is its first run with another seed.
void add_more_seeds(SweepPlan& plan, std::size_t n_fixed) {
  if (plan.more_seeds.empty()) return;
  const std::size_t axis =
      std::find(plan.varied_keys.begin(), plan.varied_keys.end(), "sample.seed") -
      plan.varied_keys.begin();
  std::vector<std::vector<std::size_t>> points;
  std::map<std::vector<std::string>, std::size_t> point_of;  // other axes' values -> point
  for (const SweepRun& r : plan.runs) {
    std::vector<std::string> others;
    for (std::size_t a = 0; a < r.parameters.size(); ++a)
      if (a != axis) others.push_back(r.parameters[a].second);
    const auto [it, added] = point_of.emplace(others, points.size());
    if (added) points.emplace_back();
    points[it->second].push_back(r.index);
  }
  for (const std::vector<std::size_t>& seeds : points)
    for (const std::string& seed : plan.more_seeds) {
      SweepRun r = plan.runs[seeds.front()];
      r.index = plan.runs.size();
      r.parameters[axis].second = seed;
      r.overrides[n_fixed + axis] = "sample.seed=" + seed;
      r.point_seeds = seeds;
      plan.runs.push_back(std::move(r));
    }
}
}  // namespace

double seed_spread(const std::vector<double>& g0) {
  if (g0.empty()) return 0.0;
  double lo = g0.front(), hi = g0.front(), sum = 0.0;
  for (const double g : g0) {
    if (!std::isfinite(g)) return std::numeric_limits<double>::infinity();
    lo = std::min(lo, g);
    hi = std::max(hi, g);
    sum += g;
  }
  const double mean = std::abs(sum / static_cast<double>(g0.size()));
  return mean > 0.0 ? (hi - lo) / mean : std::numeric_limits<double>::infinity();
}

SweepPlan plan_sweep(const std::string& grid_path, const std::string& dir) {
  const SweepGrid grid = load_sweep_grid(grid_path);
  SweepPlan plan;
  plan.grid_path = grid_path;
  plan.base_path = fs::absolute(grid.base_path).lexically_normal().string();
  // Default: beside the grid file, named like it ("paper.toml" -> "paper/"), as `tamp run`
  // puts CONFIG.h5 beside CONFIG.toml.
  const fs::path g(grid_path);
  const std::string stem = g.stem().string() + (g.has_extension() ? "" : "_sweep");
  plan.dir = dir.empty() ? (g.parent_path() / stem).string() : dir;
  plan.fixed = grid.fixed;
  for (const auto& [key, values] : grid.axes) {
    plan.varied_keys.push_back(key);
    // Equal values would give two runs one file name; they are a typo in the grid.
    std::set<std::string> seen;
    for (const std::string& v : values)
      if (!seen.insert(v).second)
        throw ConfigError(grid_path + ": grid." + key + ": value " + v + " given twice");
  }
  const auto expanded = expand_grid(grid);
  for (std::size_t i = 0; i < expanded.size(); ++i) {
    SweepRun r;
    r.index = i;
    r.overrides = expanded[i];
    for (std::size_t a = 0; a < grid.axes.size(); ++a) {
      const std::string& o = r.overrides[grid.fixed.size() + a];
      const auto eq = o.find('=');
      r.parameters.emplace_back(o.substr(0, eq), o.substr(eq + 1));
    }
    plan.runs.push_back(std::move(r));
  }
  plan.more_seeds = grid.more_seeds;
  plan.g0_spread = grid.g0_spread;
  add_more_seeds(plan, grid.fixed.size());
  for (SweepRun& r : plan.runs) {
    r.name = run_name(r.parameters);
    // Room for ".failed.json" within the usual 255-byte file name limit.
    if (r.name.size() > 240)
      throw ConfigError(grid_path + ": grid: run file name \"" + r.name.substr(0, 60) +
                        "...\" is longer than 240 characters; vary fewer keys");
    r.config_text = load_config(plan.base_path, child_overrides(r)).text;
  }
  return plan;
}

Shard parse_shard(const std::string& text) {
  const auto number = [](const std::string& s, int& out) {
    if (s.empty() || s.size() > 9 || s.find_first_not_of("0123456789") != std::string::npos)
      return false;
    out = std::stoi(s);
    return true;
  };
  Shard s;
  const auto slash = text.find('/');
  if (slash == std::string::npos || !number(text.substr(0, slash), s.index) ||
      !number(text.substr(slash + 1), s.count) || s.count < 1 || s.index < 1 || s.index > s.count)
    throw std::runtime_error("--shard " + text + ": expected I/N with 1 <= I <= N (shard I of N)");
  return s;
}

bool in_shard(std::size_t run_index, const Shard& shard) {
  return run_index % static_cast<std::size_t>(shard.count) ==
         static_cast<std::size_t>(shard.index - 1);
}

namespace {
// The step budgets of `want` that the finished run r went past ("" if none), for an error.
std::string over_budget(const ResultData& r, const Config& want) {
  std::string out;
  const auto check = [&](const std::string& field, const char* key, long budget) {
    for (const auto& [name, steps] : r.scalars)
      if (name == field && steps > static_cast<double>(budget))
        out += (out.empty() ? "" : ", ") + field + " = " +
               std::to_string(static_cast<long>(steps)) + " > " + key + " = " +
               std::to_string(budget);
  };
  check("steps_compress", "prepare.max_steps", want.prepare.max_steps);
  check("steps_probe", "probe.max_steps", want.probe.max_steps);
  return out;
}
}  // namespace

void SweepRecord::scan() {
  for (std::size_t i = 0; i < plan_.runs.size(); ++i) {
    if (done_.count(i)) continue;
    const std::string path = result_path(plan_, i);
    if (!fs::exists(path)) continue;
    ResultData r;
    try {
      r = read_result(path, false);
    } catch (const std::exception&) {
      continue;  // unreadable: not finished, run it again
    }
    std::string file_config;
    try {
      file_config = parse_config(r.config_text, path).text;  // today's schema and defaults
    } catch (const std::exception& e) {
      throw std::runtime_error(path + ": its config does not read back (" + e.what() +
                               "); use another -o DIR or remove the file");
    }
    if (file_config != plan_.runs[i].config_text) {
      const Config want = parse_config(plan_.runs[i].config_text, path);
      std::string differ;
      for (const std::string& d : differing_keys(parse_config(file_config, path), want))
        if (!is_step_budget(d)) differ += (differ.empty() ? "" : ", ") + d;
      if (!differ.empty())
        throw std::runtime_error(path + ": made with another config: " + differ +
                                 " (file vs this sweep); use another -o DIR or remove the file");
      // Only the step budgets differ: the same result, if the run finished within this
      // sweep's (a sweep may raise its budgets without rerunning what converged).
      const std::string over = over_budget(r, want);
      if (!over.empty())
        throw std::runtime_error(path + ": took more steps than this sweep allows: " + over +
                                 "; use another -o DIR or remove the file");
    }
    done_[i] = result_summary(path);
  }
}

nlohmann::json SweepRecord::failure(std::size_t run) const {
  std::ifstream f(failure_path(plan_, run));
  if (!f) return nullptr;
  try {
    return nlohmann::json::parse(f);
  } catch (const nlohmann::json::exception&) {
    return nlohmann::json{{"error", "unreadable failure record"}};
  }
}

SweepRecord::Need SweepRecord::need(std::size_t run) const {
  const std::vector<std::size_t>& seeds = plan_.runs[run].point_seeds;
  if (seeds.empty()) return Need::yes;
  std::vector<double> g0;
  for (const std::size_t s : seeds) {
    const auto it = done_.find(s);
    if (it == done_.end()) return Need::undecided;
    const nlohmann::json v = it->second.value("G0", nlohmann::json(nullptr));
    g0.push_back(v.is_number() ? v.get<double>() : std::nan(""));
  }
  return seed_spread(g0) > plan_.g0_spread ? Need::yes : Need::no;
}

bool SweepRecord::complete() const {
  for (std::size_t i = 0; i < plan_.runs.size(); ++i)
    if (!done(i) && need(i) != Need::no) return false;
  return true;
}

std::string SweepRecord::status(std::size_t run) const {
  if (done(run)) return "done";
  if (const Need n = need(run); n != Need::yes) return n == Need::no ? "not_needed" : "waiting";
  const nlohmann::json f = failure(run);
  return f.is_null() ? "pending" : f.value("status", std::string("failed"));
}

std::size_t SweepRecord::n_with(const std::string& status_name) const {
  std::size_t n = 0;
  for (std::size_t i = 0; i < plan_.runs.size(); ++i) n += status(i) == status_name;
  return n;
}

void SweepRecord::update() {
  DirLock lock(plan_.dir);
  scan();
  nlohmann::ordered_json runs = nlohmann::ordered_json::array();
  std::size_t n_failed = 0, n_interrupted = 0, n_waiting = 0, n_not_needed = 0;
  for (std::size_t i = 0; i < plan_.runs.size(); ++i) {
    const SweepRun& r = plan_.runs[i];
    nlohmann::ordered_json e;
    e["index"] = r.index;
    e["name"] = r.name;
    e["file"] = r.name + ".h5";
    nlohmann::ordered_json params = nlohmann::ordered_json::object();
    for (const auto& [k, v] : r.parameters) params[k] = literal_json(v);
    e["parameters"] = params;
    e["overrides"] = r.overrides;
    if (!r.point_seeds.empty()) e["point_seeds"] = r.point_seeds;  // a [more_seeds] run
    // Done: from the result file; failed or interrupted: from the sidecar; otherwise nothing
    // known yet.
    e["status"] = status(i);
    const bool sidecar = e["status"] == "failed" || e["status"] == "interrupted";
    const nlohmann::json from = e["status"] == "done" ? done_.at(i)
                                : sidecar             ? failure(i)
                                                      : nlohmann::json::object();
    for (const char* k : {"wall_s", "git_commit", "error"})
      e[k] = from.value(k, nlohmann::json(nullptr));
    n_failed += e["status"] == "failed";
    n_interrupted += e["status"] == "interrupted";
    n_waiting += e["status"] == "waiting";
    n_not_needed += e["status"] == "not_needed";
    runs.push_back(std::move(e));
  }
  const bool complete = this->complete();
  // The summary first, so that the manifest names it only once it is there.
  const std::string summary = (fs::path(plan_.dir) / "summary.csv").string();
  // The runs done so far, for a grid that takes weeks; summary.csv replaces it at the end.
  const std::string partial = (fs::path(plan_.dir) / "summary_partial.csv").string();
  const bool partial_rows = !complete && !done_.empty();
  std::string summary_error;
  // Under the lock and with results only ever added, this view is the newest one: a summary
  // left from another grid in this DIR would be stale.
  if (!complete) fs::remove(summary);
  if (!partial_rows) fs::remove(partial);
  try {
    if (complete) write_shared(summary, summary_csv());
    if (partial_rows) write_shared(partial, summary_csv());
  } catch (const std::runtime_error& e) {
    summary_error = e.what();
  }
  nlohmann::ordered_json m;
  m["grid"] = plan_.grid_path;
  m["base"] = plan_.base_path;
  m["set"] = plan_.fixed;
  m["varied"] = plan_.varied_keys;
  m["runs_total"] = plan_.runs.size();
  m["runs_done"] = done_.size();
  m["runs_failed"] = n_failed;
  m["runs_interrupted"] = n_interrupted;
  m["runs_waiting"] = n_waiting;
  m["runs_not_needed"] = n_not_needed;
  m["runs_pending"] =
      plan_.runs.size() - done_.size() - n_failed - n_interrupted - n_waiting - n_not_needed;
  if (!plan_.more_seeds.empty()) {
    nlohmann::ordered_json more;
    more["sample.seed"] = nlohmann::ordered_json::array();
    for (const std::string& seed : plan_.more_seeds)
      more["sample.seed"].push_back(literal_json(seed));
    more["g0_spread"] = plan_.g0_spread;
    m["more_seeds"] = std::move(more);
  }
  m["summary"] = complete && summary_error.empty() ? nlohmann::ordered_json("summary.csv")
                                                    : nlohmann::ordered_json(nullptr);
  m["summary_partial"] = partial_rows && summary_error.empty()
                             ? nlohmann::ordered_json("summary_partial.csv")
                             : nlohmann::ordered_json(nullptr);
  m["runs"] = std::move(runs);
  write_shared((fs::path(plan_.dir) / "manifest.json").string(), m.dump(2) + "\n");
  if (!summary_error.empty()) throw std::runtime_error(summary_error);
}

void SweepRecord::refresh() {
  try {
    update();
  } catch (const std::runtime_error& e) {
    std::cerr << "tamp sweep: warning: " << e.what() << std::endl;
  }
}

std::string SweepRecord::summary_csv() const {
  std::vector<std::string> fields;
  for (const auto& [i, j] : done_)
    for (const auto& [k, v] : j.items())
      if (std::find(fields.begin(), fields.end(), k) == fields.end()) fields.push_back(k);
  std::string csv;
  for (const std::string& k : plan_.varied_keys) csv += csv_field(k) + ",";
  for (const std::string& k : fields) csv += csv_field(k) + ",";
  csv.back() = '\n';
  for (const auto& [i, j] : done_) {
    std::string row;
    for (const auto& [k, v] : plan_.runs[i].parameters) row += csv_value(literal_json(v)) + ",";
    for (const std::string& k : fields)
      row += (j.contains(k) ? csv_value(j[k]) : std::string()) + ",";
    row.back() = '\n';
    csv += row;
  }
  return csv;
}

std::string SweepRecord::describe(std::size_t run) const {
  const std::string& name = plan_.runs[run].name;
  char buf[160];
  if (const auto it = done_.find(run); it != done_.end()) {
    const auto num = [&](const char* k) {
      const auto v = it->second.value(k, nlohmann::json(nullptr));
      return v.is_number() ? v.get<double>() : std::nan("");
    };
    std::snprintf(buf, sizeof buf, ": done in %.1f s (G0 = %.4g Pa, e = %.4f)", num("wall_s"),
                  num("G0"), num("void_ratio"));
    return name + buf;
  }
  const nlohmann::json f = failure(run);
  if (f.is_null()) return name + ": not finished";
  if (f.value("status", std::string()) == "interrupted")
    return name + ": INTERRUPTED (" + f.value("exit", std::string("?")) +
           "), checkpoint written; a rerun resumes it (log: " + log_path(plan_, run) + ")";
  return name + ": FAILED (" + f.value("exit", std::string("?")) +
         "): " + f.value("error", std::string("?")) + " (log: " + log_path(plan_, run) + ")";
}

std::string SweepRecord::totals() const {
  const std::size_t not_needed = n_with("not_needed"), waiting = n_with("waiting");
  std::string more;
  if (!plan_.more_seeds.empty())
    more = " (" + std::to_string(not_needed) + " [more_seeds] runs not needed, " +
           std::to_string(waiting) + " waiting for their points' seeds)";
  return std::to_string(n_done()) + " of " + std::to_string(plan_.runs.size() - not_needed) +
         " runs done" + more + ", " + std::to_string(n_failed()) + " failed" +
         (n_interrupted() ? ", " + std::to_string(n_interrupted()) + " interrupted" : "") + "; " +
         (complete()       ? "wrote summary.csv"
          : n_done() > 0 ? "summary.csv waits for the rest (summary_partial.csv has the runs done)"
                         : "summary.csv waits for the rest");
}

std::vector<std::size_t> runs_to_do(const SweepPlan& plan, const SweepRecord& record,
                                    const Shard& shard) {
  std::vector<std::pair<std::size_t, std::size_t>> keyed;  // (place in the order, run)
  for (std::size_t i = 0; i < plan.runs.size(); ++i) {
    if (!in_shard(i, shard) || record.done(i) || record.need(i) != SweepRecord::Need::yes)
      continue;
    const std::vector<std::size_t>& seeds = plan.runs[i].point_seeds;
    keyed.emplace_back(seeds.empty() ? i : *std::max_element(seeds.begin(), seeds.end()), i);
  }
  std::sort(keyed.begin(), keyed.end());  // a [more_seeds] run's index is above every seed's
  std::vector<std::size_t> todo;
  for (const auto& [place, i] : keyed) todo.push_back(i);
  return todo;
}

std::vector<std::string> run_command(const SweepPlan& plan, const SweepOptions& options,
                                     std::size_t run) {
  // --resume: a checkpoint left by an interrupted run is continued; without one it starts afresh.
  std::vector<std::string> args = {options.executable, "run", plan.base_path, "--resume"};
  args.insert(args.end(),
              {"-o", result_path(plan, run), "--threads", std::to_string(options.threads_per_run)});
  for (const std::string& o : child_overrides(plan.runs[run])) {
    args.push_back("--set");
    args.push_back(o);
  }
  return args;
}

ChildRun start_run(const SweepPlan& plan, const SweepOptions& options, std::size_t run) {
  std::vector<std::string> args = run_command(plan, options, run);
  std::vector<char*> argv;
  for (std::string& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  // The child keeps the log open, and with it an flock on the log: a run orphaned by a killed
  // sweep may still be writing its checkpoint, and must end before the run starts again.
  const std::string log = log_path(plan, run);
  const int out = ::open(log.c_str(), O_WRONLY | O_CREAT | O_CLOEXEC, 0644);
  if (out < 0) throw std::runtime_error(log + ": cannot create: " + std::strerror(errno));
  if (::flock(out, LOCK_EX | LOCK_NB) != 0 && errno == EWOULDBLOCK) {
    std::cerr << "tamp sweep: waiting for an earlier " << plan.runs[run].name
              << " to end (it holds " << log << ")" << std::endl;
    while (::flock(out, LOCK_EX) != 0 && errno == EINTR) {
    }
  }
  const pid_t parent = ::getpid();

  ChildRun c;
  c.run = run;
  c.start = std::chrono::steady_clock::now();
  c.pid = ::fork();
  if (c.pid < 0) {
    const std::string why = std::strerror(errno);
    ::close(out);
    throw std::runtime_error("cannot start a run: fork: " + why);
  }
  if (c.pid == 0) {
    // Only async-signal-safe calls between fork and exec. SIGTERM, not SIGKILL: the run writes
    // its checkpoint at the next step and exits, so that a rerun resumes it.
    ::prctl(PR_SET_PDEATHSIG, SIGTERM);
    if (::getppid() != parent) ::_exit(127);  // the sweep died before prctl took effect
    const int in = ::open("/dev/null", O_RDONLY);
    if (in < 0 || ::ftruncate(out, 0) != 0) ::_exit(126);
    ::dup2(in, 0);
    ::dup2(out, 1);
    ::dup2(out, 2);
    ::execv(argv[0], argv.data());
    const char msg[] = "tamp sweep: cannot execute the tamp binary\n";
    [[maybe_unused]] const ssize_t n = ::write(2, msg, sizeof msg - 1);
    ::_exit(127);
  }
  ::close(out);  // the child's stdout and stderr hold the lock now
  return c;
}

bool child_ended(const ChildRun& child, int& wait_status) {
  const pid_t r = ::waitpid(child.pid, &wait_status, WNOHANG);
  if (r == child.pid) return true;
  if (r < 0 && errno != EINTR) {
    wait_status = -1;
    return true;
  }
  return false;
}

bool finish_run(const SweepPlan& plan, const ChildRun& child, int wait_status) {
  const double wall_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - child.start).count();
  const std::string result = result_path(plan, child.run);
  std::string error;
  const bool interrupted =
      wait_status != -1 && WIFEXITED(wait_status) && WEXITSTATUS(wait_status) == kExitInterrupted;
  if (wait_status != -1 && WIFEXITED(wait_status) && WEXITSTATUS(wait_status) == 0) {
    try {
      read_result(result, false);
    } catch (const std::exception& e) {
      error = std::string("exited 0 but its result does not read back: ") + e.what();
    }
  } else {
    error = last_line(log_path(plan, child.run));
  }
  if (error.empty()) {
    fs::remove(failure_path(plan, child.run));
    return true;
  }
  nlohmann::ordered_json f;
  f["name"] = plan.runs[child.run].name;
  f["status"] = interrupted ? "interrupted" : "failed";
  f["exit"] = exit_text(wait_status);
  f["error"] = error;
  f["wall_s"] = wall_s;
  f["log"] = plan.runs[child.run].name + ".log";
  f["git_commit"] = TAMP_GIT_COMMIT;
  write_file_atomically(failure_path(plan, child.run), f.dump(2) + "\n");
  return false;
}

void make_sweep_dir(const SweepPlan& plan) {
  std::error_code ec;
  fs::create_directories(plan.dir, ec);
  if (ec) throw std::runtime_error(plan.dir + ": cannot create the directory: " + ec.message());
  check_can_write((fs::path(plan.dir) / "manifest.json").string());
}

int run_sweep(const SweepPlan& plan, const SweepOptions& options) {
  SweepRecord record(plan);
  record.scan();
  make_sweep_dir(plan);
  record.update();
  // Each run once in this process (a failed one waits for a rerun); the list is taken again as
  // runs finish, since a finished seed may make a [more_seeds] run needed.
  std::set<std::size_t> started;
  const auto to_start = [&] {
    std::vector<std::size_t> todo;
    for (const std::size_t i : runs_to_do(plan, record, options.shard))
      if (!started.count(i)) todo.push_back(i);
    return todo;
  };
  std::cerr << "tamp sweep: " << to_start().size() << " runs to do, " << record.n_done() << " of "
            << plan.runs.size() << " done, in " << plan.dir << std::endl;
  std::vector<ChildRun> running;
  std::size_t finished = 0;
  int failed = 0;
  while (true) {
    while (static_cast<int>(running.size()) < options.jobs) {
      const std::vector<std::size_t> todo = to_start();
      if (todo.empty()) break;
      started.insert(todo.front());
      running.push_back(start_run(plan, options, todo.front()));
    }
    if (running.empty()) break;
    bool ended = false;
    for (auto it = running.begin(); it != running.end();) {
      int status = 0;
      if (!child_ended(*it, status)) {
        ++it;
        continue;
      }
      if (!finish_run(plan, *it, status)) ++failed;
      record.refresh();
      ++finished;
      const std::size_t planned = finished + running.size() - 1 + to_start().size();
      std::cerr << "tamp sweep: [" << finished << "/" << planned << "] " << record.describe(it->run)
                << std::endl;
      it = running.erase(it);
      ended = true;
    }
    // Runs last seconds to hours: polling at 20 Hz costs nothing and keeps one loop for all.
    if (!ended) std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  record.update();
  std::cerr << "tamp sweep: " << record.totals() << std::endl;
  return failed;
}

bool launched_by_mpi() {
  for (const char* var : {"OMPI_COMM_WORLD_SIZE", "PMI_SIZE", "PMIX_SIZE"}) {
    const char* v = std::getenv(var);
    if (v && std::atoi(v) > 1) return true;
  }
  return false;
}

}  // namespace tamp
