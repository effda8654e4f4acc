// Packing file (contract): first line "N Lx Ly Lz" (periodic box edges, m), then N lines
// "x y z r" (m).
#pragma once
#include <array>
#include <string>
#include <vector>

namespace tamp {

struct Packing {
  std::array<double, 3> box{};
  std::vector<double> x, y, z, r;
  std::size_t size() const { return r.size(); }
};

struct PackingHeader {
  std::size_t n = 0;  // particle count N, <= 5e7
  std::array<double, 3> box{};
};
// The first line only, checked as read_packing checks it: what a run needs to size itself
// (runtime/run/resources.hpp) before it reads N lines.
PackingHeader read_packing_header(const std::string& path);
// Throws std::runtime_error("FILE:LINE: problem") on any malformed, non-finite or
// non-positive value, a radius of half the smallest box edge or more, a coordinate more than
// one box edge outside [0, L], or a count that does not match the header.
Packing read_packing(const std::string& path);
// Writes through a temporary file renamed into place.
void write_packing(const std::string& path, const Packing& p);

}  // namespace tamp
