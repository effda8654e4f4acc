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

// Throws std::runtime_error("FILE:LINE: problem") on any malformed, non-finite or
// non-positive value, or a count that does not match the header.
Packing read_packing(const std::string& path);
// Writes through a temporary file renamed into place.
void write_packing(const std::string& path, const Packing& p);

}  // namespace tamp
