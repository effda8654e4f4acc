// `tamp bench-scene`: plain DEM on a packing file in a periodic box, timed.
#pragma once
#include <string>

#include "runtime/io/packing.hpp"
#include "runtime/measure/reductions.hpp"
#include "runtime/scene/scene.hpp"

namespace tamp {

struct BenchOptions {
  long steps = 1000;
  std::string mode = "frictionless";  // frictionless | mindlin (no sliding)
  int threads = 1;
  double dt = 0.0;                     // 0: 0.2 x Rayleigh time of the smallest sphere
  double skin_factor = 0.1;            // skin = factor x mean diameter (as the peer scripts)
  double near_factor = 0.25;           // near skin = factor x skin (tamp run's start); 0: off
  bool multilevel = true;
  std::string simd = "auto";          // auto (best ISA) | off (scalar) | sse2 | avx2 | avx512f
};

struct BenchResult {
  double particle_steps_per_s = 0.0;
  long contacts = 0;   // at step 0
  Mat3 stress{};       // Love-Weber at step 0, Pa, compression positive
  double dt = 0.0;
  long steps = 0, rebuilds = 0, near_refreshes = 0, n = 0;
  long near_pairs = 0;  // pairs the kernels ran over at the end
  long part_moves = 0;  // times the gather parts moved to balance the threads (PartBalance)
  double wall_s = 0.0;
  std::string kernel;  // the pair kernel that ran: scalar or the SIMD ISA
};

// o as the command line checks it (apps/tamp.cpp): a known mode and kernel, steps >= 0,
// threads >= 1, near_factor in [0, 1).
BenchResult run_bench_scene(const Packing& p, const BenchOptions& o);

}  // namespace tamp
