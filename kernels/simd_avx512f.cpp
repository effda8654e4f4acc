// pair_forces_simd for avx512f (this file is compiled with that ISA enabled; see CMakeLists.txt).
#include "kernels/pair_forces_simd_impl.hpp"

TAMP_SIMD_INSTANTIATE(xsimd::avx512f, blocks_avx512f)
