#include "runtime/packing.hpp"

#include <cmath>
#include <cstdio>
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
}  // namespace

Packing read_packing(const std::string& path) {
  std::ifstream f(path);
  if (!f) throw std::runtime_error(path + ": cannot open packing file");
  std::string line;
  long lineno = 1;
  if (!std::getline(f, line)) fail(path, 1, "empty file (expected 'N Lx Ly Lz')");
  double head[4];
  if (!parse_doubles(line, head, 4)) fail(path, 1, "expected 'N Lx Ly Lz'");
  if (!(head[0] >= 1 && head[0] <= 2.0e9 && std::floor(head[0]) == head[0]))
    fail(path, 1, "particle count N must be a positive integer");
  for (int a = 1; a < 4; ++a)
    if (!(std::isfinite(head[a]) && head[a] > 0))
      fail(path, 1, "box edge lengths must be positive and finite");
  Packing p;
  p.box = {head[1], head[2], head[3]};
  const auto n = static_cast<std::size_t>(head[0]);
  if (n > 50'000'000) fail(path, 1, "particle count N exceeds the supported 5e7");
  p.x.reserve(n), p.y.reserve(n), p.z.reserve(n), p.r.reserve(n);
  while (std::getline(f, line)) {
    ++lineno;
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    double v[4];
    if (!parse_doubles(line, v, 4)) fail(path, lineno, "expected 'x y z r'");
    for (double q : v)
      if (!std::isfinite(q)) fail(path, lineno, "non-finite value");
    if (!(v[3] > 0)) fail(path, lineno, "radius must be positive");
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
