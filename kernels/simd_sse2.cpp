// pair_forces_simd for sse2 (this file is compiled with that ISA enabled; see CMakeLists.txt).
#include "kernels/pair_forces_simd_impl.hpp"

TAMP_SIMD_INSTANTIATE(xsimd::sse2, blocks_sse2)
