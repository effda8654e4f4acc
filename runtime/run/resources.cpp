#include "runtime/run/resources.hpp"

#include <sched.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <sstream>
#include <stdexcept>
#include <thread>

#include "runtime/io/packing.hpp"
#include "runtime/scene/mixture.hpp"

namespace tamp {
namespace {

namespace fs = std::filesystem;
constexpr double kInf = std::numeric_limits<double>::infinity();

// ---- the model (docs/reliability.md, "Resource limits") --------------------------------------
// Bytes held per particle: ParticleStore (18 doubles, fraction, id), the rebuild check's
// reference positions, the pair list's two row-start arrays.
constexpr double kParticleBytes = 18 * 8 + 2 * 4 + 3 * 8 + 2 * 8;
// Per pair-list entry: pair_i, pair_j, the transposed index; PairState's forces, fn, tangential
// springs and the torque factors (n x tangential force, overlap): 11 doubles.
constexpr double kPairBytes = 3 * 4 + 11 * 8;
// Transients on top, per particle and per pair: a rebuild (cell grids, cell-order keys and the
// permutation buffer; the found pairs, 8 bytes each while they are moved to the rows of their
// higher-index members, and the tangential history kept across it), the
// generation (candidate diameters, prefix sums, the PSD, the copies into the store) and the
// result file (copies in user order, contacts, PSD).
constexpr double kRebuildParticle = 72, kRebuildPair = 8 + 32;
constexpr double kGenerationParticle = 16 + 16 + 36 + 32 + 36;
constexpr double kResultParticle = 36 + 64, kResultPair = 40;
// Allocations that do not scale with the sample: HDF5 buffers, thread stacks, the history.
constexpr double kFixedBytes = 16e6;
// Pair-list entries per particle at the automatic skin (0.1 of the smallest diameter): 2.2 to
// 2.7 measured after preparation (PSR 2 to 7.5); 4.5 allows for denser samples.
constexpr double kPairsPerParticle = 4.5, kAutomaticSkin = 0.1;
// Linear probe: PairContact per contact; 144 triplets of 16 bytes per kept contact, twice
// (assembled and scaled); 12 bytes per stored non-zero (value, index) of the matrix, its
// regularised copy and setFromTriplets' transpose; the LDLT factor's non-zeros
// kFill unknowns^1.75, fitted to 8530 and 38470 unknowns (PSR 2 samples of 2000 and 8000).
constexpr double kContactBytes = 104, kTripletBytes = 2 * 144 * 16, kNonZeroBytes = 12;
constexpr double kFill = 0.137, kFillExponent = 1.75;

// ---- reading the limit -----------------------------------------------------------------------

// "Key:   123 kB" lines of /proc/meminfo, in bytes.
std::map<std::string, double> meminfo_fields(const std::string& text) {
  std::map<std::string, double> out;
  std::istringstream in(text);
  std::string line;
  while (std::getline(in, line)) {
    const auto colon = line.find(':');
    if (colon == std::string::npos) continue;
    std::istringstream v(line.substr(colon + 1));
    double kb = 0;
    if (v >> kb) out[line.substr(0, colon)] = 1024.0 * kb;
  }
  return out;
}

// "8e9", "512M", "16G": bytes; NaN when it is not a positive, finite size.
double parse_size(const std::string& s) {
  char* end = nullptr;
  double v = std::strtod(s.c_str(), &end);
  if (end == s.c_str()) return std::nan("");
  const std::string suffix(end);
  const std::string units = "KMGT";
  if (suffix.size() == 1 && units.find(static_cast<char>(std::toupper(suffix[0]))) != std::string::npos)
    v *= std::pow(1000.0, 1 + static_cast<double>(units.find(static_cast<char>(std::toupper(suffix[0])))));
  else if (!suffix.empty())
    return std::nan("");
  return std::isfinite(v) && v > 0 ? v : std::nan("");
}

std::string slurp(const fs::path& p) {
  std::ifstream f(p);
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}

// A cgroup file holding one number ("max" or none: -1).
double number_in(const fs::path& p) {
  std::ifstream f(p);
  double v = -1;
  if (!(f >> v)) return -1;
  return v;
}

double stat_field(const fs::path& p, const std::string& key) {
  std::istringstream in(slurp(p));
  std::string k;
  double v = 0;
  while (in >> k >> v)
    if (k == key) return v;
  return 0.0;
}

// Levels from root / path up to root that hold a limit file.
void cgroup_walk(const fs::path& root, const std::string& path, const char* max_file,
                 const char* current_file, const char* inactive_key,
                 std::vector<CgroupMemory>& out) {
  std::error_code ec;
  if (!fs::is_directory(root, ec)) return;
  fs::path rel = fs::path(path).relative_path();
  for (;;) {
    const fs::path dir = root / rel;
    if (fs::exists(dir / max_file, ec)) {
      CgroupMemory c;
      c.max = number_in(dir / max_file);
      if (c.max >= 0x1p60) c.max = -1;  // v1 writes "no limit" as a page-aligned 2^63 - 1
      c.current = std::max(0.0, number_in(dir / current_file));
      c.inactive_file = stat_field(dir / "memory.stat", inactive_key);
      if (c.max >= 0) out.push_back(c);
    }
    if (rel.empty()) break;
    rel = rel.parent_path();
  }
}

std::vector<CgroupMemory> cgroup_levels() {
  std::vector<CgroupMemory> out;
  std::istringstream in(slurp("/proc/self/cgroup"));
  std::string line;
  while (std::getline(in, line)) {
    // "hierarchy-id:controllers:path"; v2 is "0::path".
    const auto a = line.find(':'), b = line.find(':', a + 1);
    if (a == std::string::npos || b == std::string::npos) continue;
    const std::string id = line.substr(0, a), controllers = line.substr(a + 1, b - a - 1),
                      path = line.substr(b + 1);
    if (id == "0" && controllers.empty()) {
      for (const char* root : {"/sys/fs/cgroup", "/sys/fs/cgroup/unified"})
        cgroup_walk(root, path, "memory.max", "memory.current", "inactive_file", out);
    } else if (("," + controllers + ",").find(",memory,") != std::string::npos) {
      cgroup_walk("/sys/fs/cgroup/memory", path, "memory.limit_in_bytes", "memory.usage_in_bytes",
                  "total_inactive_file", out);
    }
  }
  return out;
}

double own_resident_bytes() {
  std::ifstream f("/proc/self/statm");
  double pages_total = 0, pages_resident = 0;
  if (!(f >> pages_total >> pages_resident)) return 0.0;
  return pages_resident * static_cast<double>(::sysconf(_SC_PAGESIZE));
}

}  // namespace

MemoryLimit memory_limit_from(const std::string& meminfo, const std::vector<CgroupMemory>& cgroups,
                              const std::string& env_limit, double own_rss) {
  if (!env_limit.empty()) {
    const double v = parse_size(env_limit);
    if (std::isnan(v))
      throw std::runtime_error("TAMP_MEMORY_LIMIT=" + env_limit +
                               ": expected a size in bytes, e.g. 8e9, 512M or 16G");
    return {std::max(0.0, v - own_rss), "TAMP_MEMORY_LIMIT=" + env_limit};
  }
  const auto f = meminfo_fields(meminfo);
  const auto field = [&](const char* k) { return f.count(k) ? f.at(k) : std::nan(""); };
  MemoryLimit m{kInf, "no limit found"};
  if (f.count("MemAvailable")) {
    m = {field("MemAvailable"), "MemAvailable in /proc/meminfo"};
  } else if (f.count("MemFree")) {
    double v = field("MemFree");
    for (const char* k : {"Cached", "SReclaimable"})
      if (f.count(k)) v += field(k);
    m = {v, "MemFree + Cached + SReclaimable in /proc/meminfo"};
  }
  if (f.count("MemTotal") && field("MemTotal") < m.bytes) m = {field("MemTotal"), "MemTotal in /proc/meminfo"};
  for (const CgroupMemory& c : cgroups) {
    if (c.max < 0) continue;
    const double left = std::max(0.0, c.max - std::max(0.0, c.current - c.inactive_file));
    if (left < m.bytes) m = {left, "cgroup memory limit"};
  }
  return m;
}

MemoryLimit machine_memory_limit() {
  const char* env = std::getenv("TAMP_MEMORY_LIMIT");
  return memory_limit_from(slurp("/proc/meminfo"), cgroup_levels(), env ? env : "",
                           own_resident_bytes());
}

std::string bytes_text(double bytes) {
  if (!std::isfinite(bytes)) return "unlimited";
  const char* unit[] = {"B", "kB", "MB", "GB", "TB", "PB"};
  int k = 0;
  while (k < 5 && bytes >= 1000.0) bytes /= 1000.0, ++k;
  char buf[32];
  std::snprintf(buf, sizeof buf, bytes < 10.0 && k > 0 ? "%.1f %s" : "%.0f %s", bytes, unit[k]);
  return buf;
}

double RunMemory::total() const { return kFixedBytes + scene + transient; }

RunMemory run_memory(std::int64_t n, double pairs_per_particle, bool checkpoints) {
  const double np = static_cast<double>(n), pairs = np * pairs_per_particle;
  RunMemory m;
  m.pairs_per_particle = pairs_per_particle;
  m.scene = np * kParticleBytes + pairs * kPairBytes;
  const double rebuild = np * kRebuildParticle + pairs * kRebuildPair;
  const double generation = np * kGenerationParticle;
  const double result = np * kResultParticle + pairs * kResultPair;
  // StateIO's records of the scene, one allocation each (measured at 64 000 spheres, PSR 3,
  // frictionless: 0.28 kB per particle on top of the run's 0.59 kB; written from an image of
  // the whole state, copied at write, it was 0.94 kB).
  const double checkpoint = checkpoints ? 1.0 * m.scene : 0.0;
  m.transient = std::max({rebuild, generation, result, checkpoint});
  return m;
}

double pair_list_density(std::int64_t n, double smallest_diameter, double skin) {
  double p = kPairsPerParticle;
  if (smallest_diameter > 0.0 && skin > kAutomaticSkin * smallest_diameter)
    p *= std::pow((smallest_diameter + skin) / ((1.0 + kAutomaticSkin) * smallest_diameter), 3);
  return std::min(p, 0.5 * static_cast<double>(std::max<std::int64_t>(n - 1, 1)));
}

double linear_probe_memory(std::int64_t kept, std::int64_t contacts, std::int64_t all_contacts) {
  const double k = static_cast<double>(kept), c = static_cast<double>(contacts);
  const double dofs = 6.0 * k + 4.0;
  const double assembly = static_cast<double>(all_contacts) * kContactBytes + c * kTripletBytes;
  const double matrix = 3.0 * kNonZeroBytes * (72.0 * c + 36.0 * k);  // 12 x 12 per contact
  const double factor = kNonZeroBytes * kFill * std::pow(dofs, kFillExponent);
  const double blocks = k * 36 * 8, vectors = 10 * 8 * dofs;
  return std::max(assembly, matrix + factor) + blocks + vectors;
}

void check_memory(const std::string& what, double need, const MemoryLimit& limit,
                  const std::string& remedy) {
  if (!(need > limit.bytes)) return;
  throw std::runtime_error(what + " needs about " + bytes_text(need) +
                           " (estimate), this machine allows " + bytes_text(limit.bytes) + " (" +
                           limit.source + "); " + remedy);
}

void check_run_memory(const Config& cfg, const MemoryLimit& limit) {
  const SampleConfig& sc = cfg.sample;
  const bool checkpoints = cfg.output.checkpoint_interval > 0 || cfg.output.checkpoint_steps > 0;
  std::int64_t n = 0;
  double smallest = 0.0;  // m; unknown for a packing until it is read
  std::string what, remedy;
  if (!sc.packing.empty()) {
    PackingHeader h;
    try {
      h = read_packing_header(sc.packing);
    } catch (const std::exception& e) {
      throw std::runtime_error(cfg.source + ": sample.packing: " + e.what());
    }
    n = static_cast<std::int64_t>(h.n);
    what = cfg.source + ": sample.packing = \"" + sc.packing + "\" (N = " + std::to_string(n) +
           " on its line 1)";
    remedy = "use a smaller packing";
  } else {
    smallest = sc.size_range[0] * sc.coarse_diameter / (sc.fines_content > 0 ? sc.psr : 1.0);
    try {
      n = mixture_spec(sc).particles;
    } catch (const std::invalid_argument& e) {
      throw std::runtime_error(cfg.source + ": sample: " + e.what());
    }
    if (sc.particles == kRevParticles) {
      char text[160];
      std::snprintf(text, sizeof text, " (N = %lld for a box of %g d_max and %g d50)",
                    static_cast<long long>(n), sc.rev_box_dmax, sc.rev_box_d50);
      what = cfg.source + ": sample.particles = \"rev\"" + text;
      remedy = "give sample.particles a count that fits (the run then warns that the box is "
               "below the criteria)";
    } else {
      what = cfg.source + ": sample.particles = " + std::to_string(n);
      remedy = "lower sample.particles";
    }
  }
  const double skin = cfg.prepare.skin > 0 ? cfg.prepare.skin : kAutomaticSkin * smallest;
  const double pairs = pair_list_density(n, smallest, skin);
  if (pairs > 2.0 * kPairsPerParticle) {
    char skin_text[64];
    std::snprintf(skin_text, sizeof skin_text, " with prepare.skin = %g m (%.0f pairs per particle)",
                  cfg.prepare.skin, pairs);
    what += skin_text;
    remedy = "lower prepare.skin";
  }
  const RunMemory m = run_memory(n, pairs, checkpoints);
  check_memory(what, m.total(), limit, remedy);
  if (cfg.probe.method == "linear") {
    // Worst case: every particle carries load with six contacts (isostatic, frictionless).
    const double solve = linear_probe_memory(n, 3 * n, 3 * n);
    if (m.scene + kFixedBytes + solve > limit.bytes)
      std::fprintf(stderr,
                   "tamp: warning: %s: probe.method = \"linear\" would need about %s if every "
                   "particle carried load, this machine allows %s (%s); the probe checks its "
                   "network before it assembles\n",
                   cfg.source.c_str(), bytes_text(m.scene + kFixedBytes + solve).c_str(),
                   bytes_text(limit.bytes).c_str(), limit.source.c_str());
  }
}

namespace {
// Busy and total jiffies per CPU from the "cpuN" lines (iowait counts as idle: it holds no core).
std::map<int, std::pair<double, double>> cpu_times(const std::string& stat) {
  std::map<int, std::pair<double, double>> out;
  std::istringstream lines(stat);
  std::string line;
  while (std::getline(lines, line)) {
    if (line.size() < 4 || line.compare(0, 3, "cpu") != 0 || !std::isdigit(line[3])) continue;
    std::istringstream in(line.substr(3));
    int cpu = -1;
    double v[8] = {};
    in >> cpu;
    for (double& x : v) in >> x;
    if (!in || cpu < 0) continue;
    double total = 0.0;
    for (double x : v) total += x;
    out[cpu] = {total - v[3] - v[4], total};
  }
  return out;
}

std::string read_text(const char* path) {
  std::ifstream f(path);
  std::ostringstream o;
  o << f.rdbuf();
  return o.str();
}
}  // namespace

int free_cores_from(const std::string& stat0, const std::string& stat1,
                    const std::vector<int>& allowed) {
  const auto a = cpu_times(stat0), b = cpu_times(stat1);
  double busy = 0.0;
  for (const int cpu : allowed) {
    const auto i = a.find(cpu), j = b.find(cpu);
    if (i == a.end() || j == b.end()) continue;
    const double dt = j->second.second - i->second.second;
    if (dt > 0.0) busy += std::clamp((j->second.first - i->second.first) / dt, 0.0, 1.0);
  }
  const int n = std::max(static_cast<int>(allowed.size()), 1);
  return std::clamp(n - static_cast<int>(std::lround(busy)), 1, n);
}

int free_cores(double sample_s) {
  std::vector<int> allowed;
  cpu_set_t set;
  if (sched_getaffinity(0, sizeof set, &set) == 0) {
    for (int c = 0; c < CPU_SETSIZE; ++c)
      if (CPU_ISSET(c, &set)) allowed.push_back(c);
  }
  if (allowed.empty()) return 1;
  const std::string a = read_text("/proc/stat");
  std::this_thread::sleep_for(std::chrono::duration<double>(sample_s));
  return free_cores_from(a, read_text("/proc/stat"), allowed);
}

}  // namespace tamp
