#!/bin/bash
# Builds tamp and its tests with AddressSanitizer + UndefinedBehaviorSanitizer (gcc, -O1, the
# xsimd kernels of every ISA included) in build-asan/ and runs the unit tests there; CI runs it
# after the Release tests (.ci/run). Any ASan report, UBSan report (-fno-sanitize-recover) or
# leak fails the test that caused it. The sanitizer options (NULL for allocations above 2 GB,
# libhdf5's own leaks on damaged files suppressed) are compiled in: apps/sanitizer_defaults.cpp.
#   tools/sanitize.sh [ctest options...]      BUILD: env TAMP_ASAN_BUILD (default build-asan)
# Left out, as the Release run covers them and under ASan each takes minutes: the end-to-end
# runs of the stored regression samples and of a committed representative point, the
# resume-in-every-stage and SIGKILL sweeps, whole sweeps (the full-disk ones too: FullDisk.*
# covers their write paths in one process), the
# offload comparison (it needs the Release offload binary), and the checks of physics rather
# than memory on prepared mixtures: linear against dynamic G0, FC 0/100 % within the seed
# scatter, LAMMPS on tamp's packing, the quasi-static flags of a too-fast probe, and FIRE at
# 16 000 spheres. Every other test, the fuzz-found inputs and the hostile-file tests included,
# runs.
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD=${TAMP_ASAN_BUILD:-build-asan}
SKIP='CliRegression|ReproductionData\.|SweepMoreSeeds\.SeedThree|ResumeInEachStage|CrashSafety.SigkillAtTwentyMoments|SweepRun\.|SweepFullDisk\.|Offload\.|AgreesWithDynamicProbeOnMixtureAtStrain1e6|GeneratedSamplesAgreeWithinSeedScatter|LammpsCheck\.|ProbeQuasiStaticFlagsKineticEnergyAndStressMeasuresApart|FireToleratesFastSpheresInFreeFlight'
cmake -S . -B "$BUILD" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -g1" -DTAMP_SANITIZE=ON -DTAMP_BENCH=OFF >/dev/null
cmake --build "$BUILD" -j"$(nproc)" --target tamp tamp_tests
ctest --test-dir "$BUILD" --output-on-failure -j"$(nproc)" -E "$SKIP" "$@"
