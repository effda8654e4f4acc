// pair_forces_simd for avx2 (this file is compiled with that ISA enabled; see CMakeLists.txt).
#include "kernels/pair_forces_simd_impl.hpp"

TAMP_SIMD_INSTANTIATE(xsimd::avx2, blocks_avx2)
