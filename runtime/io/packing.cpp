#include "runtime/io/packing.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>

namespace tamp {
namespace {
[[noreturn]] void fail(const std::string& path, long line, const std::string& what) {
  throw std::runtime_error(path + ":" + std::to_string(line) + ": " + what);
}
bool parse_doubles(const std::string& s, double* out, int n) {
  std::istringstream in(s);
  for (int k = 0; k < n; ++k) {
    std::string tok;
    if (!(in >> tok)) return false;
    char* end = nullptr;
    out[k] = std::strtod(tok.c_str(), &end);
    if (end == tok.c_str() || *end != '\0') return false;
  }
  std::string extra;
  return !(in >> extra);
}
std::string number(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.6g", v);
  return buf;
}

// The header line "N Lx Ly Lz", checked; the stream is left at the first particle line.
PackingHeader read_header(std::ifstream& f, const std::string& path) {
  if (!f) throw std::runtime_error(path + ": cannot open packing file");
  std::string line;
  if (!std::getline(f, line)) fail(path, 1, "empty file (expected 'N Lx Ly Lz')");
  double head[4];
  if (!parse_doubles(line, head, 4)) fail(path, 1, "expected 'N Lx Ly Lz'");
  if (!(head[0] >= 1 && head[0] <= 2.0e9 && std::floor(head[0]) == head[0]))
    fail(path, 1, "particle count N must be a positive integer");
  for (int a = 1; a < 4; ++a)
    if (!(std::isfinite(head[a]) && head[a] > 0))
      fail(path, 1, "box edge lengths must be positive and finite");
  PackingHeader h;
  h.n = static_cast<std::size_t>(head[0]);
  h.box = {head[1], head[2], head[3]};
  if (h.n > 50'000'000) fail(path, 1, "particle count N exceeds the supported 5e7");
  return h;
}
}  // namespace

PackingHeader read_packing_header(const std::string& path) {
  std::ifstream f(path);
  return read_header(f, path);
}

Packing read_packing(const std::string& path) {
  std::ifstream f(path);
  const PackingHeader h = read_header(f, path);
  Packing p;
  p.box = h.box;
  const std::size_t n = h.n;
  // A header may promise more lines than the file holds: reserve no more than its bytes allow
  // (a particle line is at least 8 bytes, "0 0 0 1\n").
  std::error_code ec;
  const auto bytes = std::filesystem::file_size(path, ec);
  const std::size_t fit = ec ? n : static_cast<std::size_t>(bytes / 8);
  const std::size_t reserve = std::min(n, fit);
  p.x.reserve(reserve), p.y.reserve(reserve), p.z.reserve(reserve), p.r.reserve(reserve);
  const double smallest_edge = std::min({h.box[0], h.box[1], h.box[2]});
  const char* axis[3] = {"x", "y", "z"};
  std::string line;
  long lineno = 1;
  while (std::getline(f, line)) {
    ++lineno;
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    double v[4];
    if (!parse_doubles(line, v, 4)) fail(path, lineno, "expected 'x y z r'");
    for (double q : v)
      if (!std::isfinite(q)) fail(path, lineno, "non-finite value");
    if (!(v[3] > 0)) fail(path, lineno, "radius must be positive");
    if (!(v[3] < 0.5 * smallest_edge))
      fail(path, lineno, "radius " + number(v[3]) + " m does not fit in the box (half its " +
                             "smallest edge is " + number(0.5 * smallest_edge) + " m)");
    // A centre more than one edge outside the box is no periodic image nor a sphere the walls
    // can hold: a unit mistake or a corrupted line.
    for (int a = 0; a < 3; ++a)
      if (!(v[a] >= -h.box[a] && v[a] <= 2.0 * h.box[a]))
        fail(path, lineno, std::string(axis[a]) + " = " + number(v[a]) +
                               " m lies more than one box edge outside [0, " +
                               number(h.box[a]) + "]");
    if (p.r.size() == n) fail(path, lineno, "more particle lines than N = " + std::to_string(n));
    p.x.push_back(v[0]), p.y.push_back(v[1]), p.z.push_back(v[2]), p.r.push_back(v[3]);
  }
  if (p.r.size() != n)
    fail(path, lineno, "found " + std::to_string(p.r.size()) + " particle lines, header says " +
                           std::to_string(n));
  return p;
}

void write_packing(const std::string& path, const Packing& p) {
  const std::string tmp = path + ".tmp";
  {
    std::FILE* f = std::fopen(tmp.c_str(), "w");
    if (!f) throw std::runtime_error(path + ": cannot write packing file");
    std::fprintf(f, "%zu %.17g %.17g %.17g\n", p.size(), p.box[0], p.box[1], p.box[2]);
    for (std::size_t i = 0; i < p.size(); ++i)
      std::fprintf(f, "%.17g %.17g %.17g %.17g\n", p.x[i], p.y[i], p.z[i], p.r[i]);
    if (std::fclose(f) != 0) throw std::runtime_error(path + ": write failed");
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0)
    throw std::runtime_error(path + ": cannot rename temporary file");
}

}  // namespace tamp
