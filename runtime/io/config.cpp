#include "runtime/io/config.hpp"

#include <toml.hpp>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <sstream>
#include <string_view>
#include <tuple>
#include <variant>

#include "runtime/io/utf8.hpp"

namespace tamp {
namespace {

namespace fs = std::filesystem;
constexpr double inf = std::numeric_limits<double>::infinity();

// Allowed values of a numeric key (for size_range, of each entry).
struct Limits {
  double lo = -inf, hi = inf;
  bool lo_open = false, hi_open = false;
};
constexpr Limits above(double lo) { return {lo, inf, true, false}; }
constexpr Limits at_least(double lo) { return {lo, inf, false, false}; }
constexpr Limits closed(double lo, double hi) { return {lo, hi, false, false}; }
constexpr Limits open_interval(double lo, double hi) { return {lo, hi, true, true}; }

using Field = std::variant<double*, long*, bool*, std::string*, std::array<double, 2>*>;

struct Key {
  std::string_view section, name;
  Field (*field)(Config&);
  Limits limits = {};
  std::vector<std::string_view> choices = {};  // allowed strings; empty: any string
  std::string_view word = {};  // integer keys: a string accepted instead, stored as 0
};

// Names the member once, so the TOML key cannot drift from it.
#define TAMP_KEY(sec, key) #sec, #key, [](Config& c) -> Field { return &c.sec.key; }

// The schema: every key, in the order config_to_toml writes them. Ranges as in config.hpp.
const std::vector<Key>& schema() {
  static const std::vector<Key> keys = {
      {TAMP_KEY(material, density), above(0)},
      {TAMP_KEY(material, shear_modulus), above(0)},
      {TAMP_KEY(material, poisson_ratio), open_interval(-1, 0.5)},
      {TAMP_KEY(material, friction), at_least(0)},
      {TAMP_KEY(material, normal_damping), closed(0, 1)},
      {TAMP_KEY(material, tangential_damping), closed(0, 1)},
      {TAMP_KEY(sample, fines_content), closed(0, 1)},
      {TAMP_KEY(sample, psr), at_least(1)},
      {TAMP_KEY(sample, coarse_diameter), above(0)},
      {TAMP_KEY(sample, size_range), above(0)},
      {TAMP_KEY(sample, particles), closed(2, 5e7), {}, "rev"},
      {TAMP_KEY(sample, seed), at_least(0)},
      {TAMP_KEY(sample, boundary), {}, {"walls", "periodic"}},
      {TAMP_KEY(sample, packing)},
      {TAMP_KEY(sample, initial_solid_fraction), open_interval(0, 0.74)},
      {TAMP_KEY(sample, rev_box_dmax), above(0)},
      {TAMP_KEY(sample, rev_box_d50), above(0)},
      {TAMP_KEY(sample, rev_solid_fraction), open_interval(0, 1)},
      {TAMP_KEY(prepare, confining_stress), above(0)},
      {TAMP_KEY(prepare, local_damping), {0, 1, false, true}},
      {TAMP_KEY(prepare, unbalanced_ratio), above(0)},
      {TAMP_KEY(prepare, stress_tolerance), above(0)},
      {TAMP_KEY(prepare, relax_steps), at_least(0)},
      {TAMP_KEY(prepare, relax_reset_interval), at_least(1)},
      {TAMP_KEY(prepare, time_step_safety), {0, 2, true, false}},
      {TAMP_KEY(prepare, mass_scaling), at_least(1)},
      {TAMP_KEY(prepare, masses), {}, {"true", "stiffness"}},
      {TAMP_KEY(prepare, stiffness_masses_below), open_interval(0, 1)},
      {TAMP_KEY(prepare, max_steps), at_least(1)},
      {TAMP_KEY(prepare, servo_gain), above(0)},
      {TAMP_KEY(prepare, max_wall_speed), at_least(0)},
      {TAMP_KEY(prepare, skin), at_least(0)},
      {TAMP_KEY(prepare, method), {}, {"dynamic", "fire"}},
      {TAMP_KEY(prepare, check_interval), at_least(1)},
      {TAMP_KEY(probe, shear_strain), open_interval(0, 0.01)},
      {TAMP_KEY(probe, sliding)},
      {TAMP_KEY(probe, strain_rate), at_least(0)},
      {TAMP_KEY(probe, method), {}, {"dynamic", "linear"}},
      {TAMP_KEY(probe, max_steps), at_least(1)},
      {TAMP_KEY(output, history_interval), at_least(1)},
      {TAMP_KEY(output, progress)},
      {TAMP_KEY(output, checkpoint_interval), at_least(0)},
      {TAMP_KEY(output, checkpoint_steps), at_least(0)},
  };
  return keys;
}
#undef TAMP_KEY

bool is_section(std::string_view name) {
  const auto& keys = schema();
  return std::any_of(keys.begin(), keys.end(), [&](const Key& k) { return k.section == name; });
}

const Key* find_key(std::string_view section, std::string_view name) {
  for (const Key& k : schema())
    if (k.section == section && k.name == name) return &k;
  return nullptr;
}

// Looks up "section.key"; on failure returns nullptr and sets problem.
const Key* find_dotted(std::string_view dotted, std::string& problem) {
  const auto dot = dotted.find('.');
  if (dot == std::string_view::npos) {
    problem = is_section(dotted) ? "expected section.key" : "unknown key";
    return nullptr;
  }
  const Key* k = find_key(dotted.substr(0, dot), dotted.substr(dot + 1));
  if (!k) problem = is_section(dotted.substr(0, dot)) ? "unknown key" : "unknown section";
  return k;
}

// Messages must stay one line even when a file name or key holds control characters.
[[noreturn]] void fail(const std::string& message) {
  std::string line;
  for (char ch : message) line += ch == '\n' ? "\\n" : ch == '\r' ? "\\r" : std::string(1, ch);
  throw ConfigError(line);
}
[[noreturn]] void fail(const std::string& source, const std::string& key,
                       const std::string& problem) {
  fail(source + ": " + key + ": " + problem);
}

// ---- text of values -------------------------------------------------------------------------

// Shortest text that reads back to the same double; plain digits for moderate magnitudes
// (200000, 0.001), exponent form otherwise (2.9e+10, 1e-05), as %g would choose.
std::string number_text(double x) {
  char buf[64];
  const auto sci = std::to_chars(buf, buf + sizeof buf, x, std::chars_format::scientific).ptr;
  const char* e = std::find(buf, sci, 'e');
  int exponent = 0;  // stays 0 for inf and nan, which have no 'e'
  if (e != sci) std::from_chars(e + (e[1] == '+' ? 2 : 1), sci, exponent);
  if (exponent < -4 || exponent >= 7) return std::string(buf, sci);
  return std::string(buf, std::to_chars(buf, buf + sizeof buf, x, std::chars_format::fixed).ptr);
}

std::string toml_literal(double x) {
  std::string s = number_text(x);
  if (s.find_first_of(".en") == std::string::npos) s += ".0";  // keep it a TOML float
  return s;
}
std::string toml_literal(long x) { return std::to_string(x); }
std::string toml_literal(bool x) { return x ? "true" : "false"; }
std::string toml_literal(const std::array<double, 2>& x) {
  return "[" + toml_literal(x[0]) + ", " + toml_literal(x[1]) + "]";
}
// TOML basic string with the escapes TOML requires.
std::string toml_literal(const std::string& s) {
  std::string out = "\"";
  for (const unsigned char ch : s) {
    if (ch == '"' || ch == '\\') {
      out += '\\';
      out += static_cast<char>(ch);
    } else if (ch < 0x20 || ch == 0x7f) {
      char buf[8];
      std::snprintf(buf, sizeof buf, "\\u%04X", static_cast<unsigned>(ch));
      out += buf;
    } else {
      out += static_cast<char>(ch);
    }
  }
  return out + "\"";
}

std::string field_literal(const Key& key, Config& c) {
  const Field f = key.field(c);
  if (!key.word.empty() && *std::get<long*>(f) == 0) return toml_literal(std::string(key.word));
  return std::visit([](auto* field) { return toml_literal(*field); }, f);
}

std::string type_name(const toml::value& v) {
  switch (v.type()) {
    case toml::value_t::boolean: return "boolean";
    case toml::value_t::integer: return "integer";
    case toml::value_t::floating: return "float";
    case toml::value_t::string: return "string";
    case toml::value_t::array: return "array";
    case toml::value_t::table: return "table";
    default: return "date/time";
  }
}

std::string describe(const Limits& l, bool integer) {
  const auto num = [&](double x) {
    return integer ? std::to_string(static_cast<long long>(x)) : number_text(x);
  };
  if (l.lo == -inf) return (l.hi_open ? "< " : "<= ") + num(l.hi);
  if (l.hi == inf) return (l.lo_open ? "> " : ">= ") + num(l.lo);
  return std::string("in ") + (l.lo_open ? "(" : "[") + num(l.lo) + ", " + num(l.hi) +
         (l.hi_open ? ")" : "]");
}

bool contains(const Limits& l, double x) {
  return (l.lo_open ? x > l.lo : x >= l.lo) && (l.hi_open ? x < l.hi : x <= l.hi);
}

// ---- reading one value into its field; each returns the problem, or "" ---------------------

// Integers are accepted where a double is expected: "density = 2650" is meant as 2650.0.
std::string read_number(const toml::value& v, double& out) {
  if (v.is_floating()) out = v.as_floating();
  else if (v.is_integer()) out = static_cast<double>(v.as_integer());
  else return "expected a number, got " + type_name(v);
  return std::isfinite(out) ? "" : "must be finite";
}

std::string read(const Key& k, const toml::value& v, double& out) {
  double x = 0;
  if (auto problem = read_number(v, x); !problem.empty()) return problem;
  if (!contains(k.limits, x))
    return "must be " + describe(k.limits, false) + ", got " + number_text(x);
  out = x;
  return "";
}

std::string read(const Key& k, const toml::value& v, long& out) {
  if (v.is_floating() && !std::isfinite(v.as_floating())) return "must be finite";
  if (!k.word.empty() && v.is_string() && v.as_string().str == k.word) {
    out = 0;
    return "";
  }
  const std::string alternative = k.word.empty() ? "" : " or " + toml_literal(std::string(k.word));
  if (!v.is_integer()) return "expected an integer" + alternative + ", got " + type_name(v);
  const auto x = v.as_integer();
  if (!contains(k.limits, static_cast<double>(x)))
    return "must be " + describe(k.limits, true) + ", got " + std::to_string(x);
  out = static_cast<long>(x);
  return "";
}

std::string read(const Key&, const toml::value& v, bool& out) {
  if (!v.is_boolean()) return "expected a boolean, got " + type_name(v);
  out = v.as_boolean();
  return "";
}

std::string read(const Key& k, const toml::value& v, std::string& out) {
  if (!v.is_string()) return "expected a string, got " + type_name(v);
  const std::string& s = v.as_string().str;
  // A --set value taken as is can hold any bytes; the config as run is TOML, which is UTF-8.
  if (!is_utf8(s)) return "must be UTF-8 text";
  if (!k.choices.empty() && std::find(k.choices.begin(), k.choices.end(), s) == k.choices.end()) {
    std::string allowed;
    for (std::size_t i = 0; i < k.choices.size(); ++i)
      allowed += (i == 0 ? "" : i + 1 == k.choices.size() ? " or " : ", ") +
                 toml_literal(std::string(k.choices[i]));
    return "must be " + allowed + ", got " + toml_literal(s);
  }
  out = s;
  return "";
}

std::string read(const Key& k, const toml::value& v, std::array<double, 2>& out) {
  const std::string expected = "expected an array of 2 numbers [lo, hi], got ";
  if (!v.is_array()) return expected + type_name(v);
  if (v.as_array().size() != 2)
    return expected + "an array of " + std::to_string(v.as_array().size());
  std::array<double, 2> x{};
  for (std::size_t i = 0; i < 2; ++i)
    if (auto problem = read_number(v.as_array()[i], x[i]); !problem.empty())
      return "entry " + std::to_string(i + 1) + ": " + problem;
  if (!contains(k.limits, x[0]) || !contains(k.limits, x[1]))
    return "entries must be " + describe(k.limits, false) + ", got " + toml_literal(x);
  if (x[0] > x[1]) return "must have lo <= hi, got " + toml_literal(x);
  out = x;
  return "";
}

std::string assign(const Key& key, Config& c, const toml::value& v) {
  return std::visit([&](auto* field) { return read(key, v, *field); }, key.field(c));
}

// ---- TOML documents -------------------------------------------------------------------------

using Entries = std::vector<std::pair<std::string, const toml::value*>>;

// toml11 3.x tables are unordered; file order makes the first error reported the first one a
// reader meets, and gives the sweep axes their order.
void sort_in_file_order(Entries& entries) {
  const auto position = [](const std::pair<std::string, const toml::value*>& e) {
    const auto loc = e.second->location();
    return std::make_tuple(loc.line(), loc.column(), e.first);
  };
  std::sort(entries.begin(), entries.end(),
            [&](const auto& a, const auto& b) { return position(a) < position(b); });
}

Entries in_file_order(const toml::value& table) {
  Entries entries;
  for (const auto& [k, v] : table.as_table()) entries.emplace_back(k, &v);
  sort_in_file_order(entries);
  return entries;
}

// Leaves of a table with dotted names, so "sample.psr" = ... and sample.psr = ... (or a
// [grid.sample] table) read the same.
void collect_leaves(const toml::value& table, const std::string& prefix, Entries& out) {
  for (const auto& [k, v] : table.as_table()) {
    if (v.is_table()) collect_leaves(v, prefix + k + ".", out);
    else out.emplace_back(prefix + k, &v);
  }
}
Entries leaves_in_file_order(const toml::value& table) {
  Entries entries;
  collect_leaves(table, "", entries);
  sort_in_file_order(entries);
  return entries;
}

// toml11's message is several lines with a source excerpt; keep its first line, less the
// "[error] toml::parse_xxx: " prefix.
std::string first_line(std::string what) {
  what = what.substr(0, what.find('\n'));
  if (what.rfind("[error] ", 0) == 0) what.erase(0, 8);
  if (what.rfind("toml::", 0) == 0) {
    const auto colon = what.find(": ");
    if (colon != std::string::npos) what.erase(0, colon + 2);
  }
  return what;
}

toml::value parse_toml(const std::string& text, const std::string& source) {
  // TOML is UTF-8; checked here because toml11 3.7 reads past its buffer on some invalid
  // sequences (in a literal string, 'x\xff').
  if (const auto at = invalid_utf8_at(text); at != std::string::npos)
    fail(source + ":" + std::to_string(1 + std::count(text.begin(), text.begin() + at, '\n')) +
         ": not UTF-8 text (byte " + std::to_string(at + 1) + ")");
  std::istringstream in(text);
  try {
    return toml::parse(in, source);
  } catch (const toml::exception& e) {
    fail(source + ":" + std::to_string(e.location().line()) +
         ": TOML syntax error: " + first_line(e.what()));
  } catch (const std::exception& e) {
    fail(source + ": TOML syntax error: " + first_line(e.what()));
  }
}

std::string read_file(const std::string& path, const std::string& what) {
  std::ifstream f(path, std::ios::binary);
  std::error_code ec;
  if (!f || fs::is_directory(path, ec)) fail(path + ": cannot open " + what);
  std::string text{std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>()};
  if (f.bad()) fail(path + ": cannot read " + what);
  return text;
}

std::string trim(const std::string& s) {
  const auto b = s.find_first_not_of(" \t");
  if (b == std::string::npos) return "";
  return s.substr(b, s.find_last_not_of(" \t") - b + 1);
}

// A --set value is a TOML value when it parses as one, else the text itself as a string.
toml::value override_value(const std::string& text) {
  if (!is_utf8(text)) return toml::value(text);  // refused as a string; see parse_toml
  std::istringstream in("v = " + text);
  try {
    const auto doc = toml::parse(in, "--set");
    if (doc.as_table().size() == 1 && doc.contains("v")) return doc.at("v");
  } catch (const std::exception&) {
    // not TOML: a bare word or a path
  }
  return toml::value(text);
}

void apply_override(Config& c, const std::string& item) {
  const std::string where = "--set " + item;
  const auto eq = item.find('=');
  if (eq == std::string::npos) fail(where + ": expected section.key=value");
  std::string problem;
  const Key* key = find_dotted(trim(item.substr(0, eq)), problem);
  if (!key) fail(where + ": " + problem);
  problem = assign(*key, c, override_value(trim(item.substr(eq + 1))));
  if (!problem.empty()) fail(where + ": " + problem);
}

void apply_document(Config& c, const toml::value& doc, const std::string& source) {
  for (const auto& [section, table] : in_file_order(doc)) {
    // A sweep grid given where a run config belongs (tamp run, or a grid's base).
    if (section == "base" && doc.contains("grid"))
      fail(source, section, "this is a sweep grid, not a run config (`tamp sweep` runs it; a "
                            "grid's base must be a run config)");
    if (!is_section(section))
      fail(source, section, table->is_table() ? "unknown section" : "unknown key");
    if (!table->is_table()) fail(source, section, "expected a table, got " + type_name(*table));
    for (const auto& [name, value] : in_file_order(*table)) {
      const Key* key = find_key(section, name);
      if (!key) fail(source, section + "." + name, "unknown key");
      if (auto problem = assign(*key, c, *value); !problem.empty())
        fail(source, section + "." + name, problem);
    }
  }
}

// Checks one [set] or [grid] value against the schema; returns its canonical literal.
std::string grid_literal(const std::string& source, const std::string& where,
                         const std::string& dotted, const toml::value& v) {
  std::string problem;
  const Key* key = find_dotted(dotted, problem);
  if (!key) fail(source, where + dotted, problem);
  Config scratch;
  problem = assign(*key, scratch, v);
  if (!problem.empty()) fail(source, where + dotted, problem);
  return field_literal(*key, scratch);
}

// [more_seeds]: "sample.seed" = [list], g0_spread = number > 0.
void read_more_seeds(const std::string& path, const toml::value& v, SweepGrid& grid) {
  if (!v.is_table()) fail(path, "more_seeds", "expected a table, got " + type_name(v));
  bool spread = false;
  for (const auto& [dotted, value] : leaves_in_file_order(v)) {
    if (dotted == "sample.seed") {
      if (!value->is_array() || value->as_array().empty())
        fail(path, "more_seeds.sample.seed", "expected a non-empty list of seeds");
      for (const auto& item : value->as_array())
        grid.more_seeds.push_back(grid_literal(path, "more_seeds.", dotted, item));
    } else if (dotted == "g0_spread") {
      double x = 0;
      if (const std::string problem = read_number(*value, x); !problem.empty())
        fail(path, "more_seeds.g0_spread", problem);
      if (!(x > 0)) fail(path, "more_seeds.g0_spread", "must be > 0, got " + number_text(x));
      grid.g0_spread = x;
      spread = true;
    } else {
      fail(path, "more_seeds." + dotted,
           "unknown key (expected \"sample.seed\" = [seeds] and g0_spread = number)");
    }
  }
  if (grid.more_seeds.empty())
    fail(path, "more_seeds.sample.seed", "missing (the seeds to add where G0 spreads)");
  if (!spread) fail(path, "more_seeds.g0_spread", "missing (the spread of G0 that adds them)");
}

// The seeds of [more_seeds] against the [grid] seeds they are added to; `runs`: the [grid]'s.
void check_more_seeds(const std::string& path, const SweepGrid& grid, std::size_t runs) {
  const auto axis = std::find_if(grid.axes.begin(), grid.axes.end(),
                                 [](const auto& a) { return a.first == "sample.seed"; });
  if (axis == grid.axes.end() || axis->second.size() < 2)
    fail(path, "more_seeds", "needs at least two seeds in grid.\"sample.seed\" to compare");
  std::vector<std::string> seen = axis->second;
  for (const std::string& s : grid.more_seeds) {
    if (std::find(seen.begin(), seen.end(), s) != seen.end())
      fail(path, "more_seeds.sample.seed",
           "seed " + s + " given twice (in [grid] or in [more_seeds])");
    seen.push_back(s);
  }
  const std::size_t points = runs / axis->second.size();
  if (grid.more_seeds.size() > (kMaxSweepRuns - runs) / points)
    fail(path, "more_seeds", "more than " + std::to_string(kMaxSweepRuns) +
                                 " runs with the [grid]'s; split the sweep");
}

}  // namespace

Config parse_config(const std::string& text, const std::string& source_name,
                    const std::vector<std::string>& overrides, const std::string& base_dir) {
  Config c;
  apply_document(c, parse_toml(text, source_name), source_name);
  if (!c.sample.packing.empty())
    c.sample.packing = (fs::path(base_dir) / c.sample.packing).lexically_normal().string();
  for (const std::string& item : overrides) apply_override(c, item);
  c.source = source_name;
  c.text = config_to_toml(c);
  return c;
}

Config load_config(const std::string& path, const std::vector<std::string>& overrides) {
  const std::string text = read_file(path, "config file");
  // Absolute, so the packing path in Config::text still resolves when replayed elsewhere.
  const fs::path dir = fs::absolute(path).parent_path();
  return parse_config(text, path, overrides, dir.string());
}

std::string config_to_toml(const Config& config) {
  Config c = config;  // the schema's field accessors take a mutable Config
  std::string out;
  std::string_view section;
  for (const Key& key : schema()) {
    if (key.section != section) {
      out += (out.empty() ? "[" : "\n[") + std::string(key.section) + "]\n";
      section = key.section;
    }
    out += std::string(key.name) + " = " + field_literal(key, c) + "\n";
  }
  return out;
}

std::vector<std::string> differing_keys(const Config& a, const Config& b) {
  Config ca = a, cb = b;  // the schema's field accessors take a mutable Config
  std::vector<std::string> out;
  // The assumed solid fraction sizes a "rev" sample and nothing else: between two samples of
  // given counts it makes no difference (so a default change does not disown their results).
  const bool counts = a.sample.particles != kRevParticles && b.sample.particles != kRevParticles;
  for (const Key& key : schema()) {
    if (counts && key.section == "sample" && key.name == "rev_solid_fraction") continue;
    const std::string va = field_literal(key, ca), vb = field_literal(key, cb);
    if (va != vb)
      out.push_back(std::string(key.section) + "." + std::string(key.name) + " (" + va + " vs " +
                    vb + ")");
  }
  return out;
}

bool is_step_budget(const std::string& difference) {
  for (const char* key : {"prepare.max_steps ", "probe.max_steps "})
    if (difference.rfind(key, 0) == 0) return true;
  return false;
}

SweepGrid load_sweep_grid(const std::string& path) {
  const toml::value doc = parse_toml(read_file(path, "sweep grid file"), path);
  SweepGrid grid;
  for (const auto& [name, v] : in_file_order(doc)) {
    if (name == "base") {
      if (!v->is_string()) fail(path, name, "expected a string, got " + type_name(*v));
      if (v->as_string().str.empty()) fail(path, name, "must not be empty");
      const fs::path base = fs::path(path).parent_path() / v->as_string().str;
      grid.base_path = base.lexically_normal().string();
    } else if (name == "set" || name == "grid") {
      if (!v->is_table()) fail(path, name, "expected a table, got " + type_name(*v));
      for (const auto& [dotted, value] : leaves_in_file_order(*v)) {
        if (name == "set") {
          grid.fixed.push_back(dotted + "=" + grid_literal(path, "set.", dotted, *value));
          continue;
        }
        if (!value->is_array() || value->as_array().empty())
          fail(path, "grid." + dotted, "expected a non-empty list of values");
        std::vector<std::string> literals;
        for (const auto& item : value->as_array())
          literals.push_back(grid_literal(path, "grid.", dotted, item));
        grid.axes.emplace_back(dotted, std::move(literals));
      }
    } else if (name == "more_seeds") {
      read_more_seeds(path, *v, grid);
    } else {
      fail(path, name, v->is_table() ? "unknown section" : "unknown key");
    }
  }
  if (grid.base_path.empty()) fail(path, "base", "missing (the config file the grid varies)");
  // Expanding a hostile product (30 axes of 2 values) would exhaust memory before anything runs;
  // a real sweep of samples of minutes to hours each is far below the limit.
  std::size_t runs = 1;
  for (const auto& [key, values] : grid.axes) {
    if (values.size() > kMaxSweepRuns / runs)
      fail(path, "grid", "more than " + std::to_string(kMaxSweepRuns) +
                             " runs (the product of the value lists); split the sweep");
    runs *= values.size();
  }
  // A key both fixed and varied, or varied twice, is almost surely a mistake in the grid file.
  for (std::size_t a = 0; a < grid.axes.size(); ++a) {
    const std::string& key = grid.axes[a].first;
    for (const std::string& f : grid.fixed)
      if (f.compare(0, key.size() + 1, key + "=") == 0) fail(path, "grid." + key, "also in [set]");
    for (std::size_t b = 0; b < a; ++b)
      if (grid.axes[b].first == key) fail(path, "grid." + key, "given twice");
  }
  if (!grid.more_seeds.empty()) check_more_seeds(path, grid, runs);
  return grid;
}

std::vector<std::vector<std::string>> expand_grid(const SweepGrid& grid) {
  std::vector<std::vector<std::string>> runs = {grid.fixed};
  for (const auto& [key, values] : grid.axes) {
    std::vector<std::vector<std::string>> next;
    next.reserve(runs.size() * values.size());
    for (const auto& run : runs)
      for (const std::string& value : values) {
        next.push_back(run);
        next.back().push_back(key + "=" + value);
      }
    runs = std::move(next);
  }
  return runs;
}

}  // namespace tamp
