cmake_minimum_required(VERSION 3.25)
project(tamp VERSION 0.1.0 LANGUAGES C CXX)

option(TAMP_NATIVE "Compile for the build machine's CPU (-march=native)" OFF)
option(TAMP_OFFLOAD "Compile hot loops as OpenMP target regions (gcc nvptx offload)" OFF)
option(TAMP_MPI "Build the MPI sweep mode (Open MPI)" OFF)
option(TAMP_TESTS "Build the GoogleTest suite" ON)
option(TAMP_BENCH "Build the Google Benchmark suite" ON)
option(TAMP_SANITIZE "Build with address and undefined-behaviour sanitizers" OFF)
option(TAMP_FUZZ "Build the libFuzzer harnesses in fuzz/ (clang only; tools/fuzz.sh)" OFF)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

find_package(OpenMP REQUIRED)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(xsimd REQUIRED)
find_package(HDF5 REQUIRED COMPONENTS C)
find_package(toml11 REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(CLI11 REQUIRED)

add_compile_options(-Wall -Wextra)
# No FMA contraction: the SIMD kernels then give bit-identical results to the scalar ones on
# every ISA, and results do not change between a portable and a -march=native build.
add_compile_options(-ffp-contract=off)
# Floating-point operations are assumed not to trap (nothing here reads or enables the FP
# exception flags): gcc may then evaluate both sides of a select and vectorise the loop
# (the damped integration's sign(v) branch); every value stays the same, to the bit.
add_compile_options(-fno-trapping-math)
if(TAMP_NATIVE)
  add_compile_options(-march=native)
endif()
# Any undefined behaviour aborts the test that hit it instead of printing and going on.
if(TAMP_SANITIZE OR TAMP_FUZZ)
  add_compile_options(-fsanitize=address,undefined -fno-sanitize-recover=undefined
                      -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()
if(TAMP_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "TAMP_FUZZ=ON needs clang (libFuzzer), not ${CMAKE_CXX_COMPILER_ID}: "
            "configure with CC=clang-14 CXX=clang++-14, or use tools/fuzz.sh")
  endif()
  # Coverage instrumentation everywhere; only the harnesses link libFuzzer's main().
  add_compile_options(-fsanitize=fuzzer-no-link)
endif()

# Git commit for result files: generated/tamp_git_commit.hpp, refreshed at every build (not
# only at configure time), so a binary never names an older commit than its sources.
set(TAMP_GENERATED ${CMAKE_BINARY_DIR}/generated)
add_custom_target(tamp_git_commit
                  COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${CMAKE_SOURCE_DIR}
                          -DOUTPUT=${TAMP_GENERATED}/tamp_git_commit.hpp
                          -P ${CMAKE_SOURCE_DIR}/cmake/git_commit.cmake
                  BYPRODUCTS ${TAMP_GENERATED}/tamp_git_commit.hpp
                  COMMENT "Reading the git commit")

# kernels: pure loops over the structure of arrays.
add_library(tamp_kernels STATIC kernels/pair_list.cpp)
if(NOT TAMP_OFFLOAD)
  # One translation unit per ISA, each compiled for it; simd_dispatch.cpp picks one at run time,
  # so the default build runs on any x86-64 and still uses AVX2 / AVX-512 where present.
  target_sources(tamp_kernels PRIVATE kernels/simd_dispatch.cpp kernels/simd_sse2.cpp
                 kernels/simd_avx2.cpp kernels/simd_avx512f.cpp)
  set_source_files_properties(kernels/simd_avx2.cpp PROPERTIES COMPILE_OPTIONS "-mavx2")
  set_source_files_properties(kernels/simd_avx512f.cpp PROPERTIES COMPILE_OPTIONS "-mavx512f")
endif()
# Include roots: each holds one source folder under its own name (a symbolic link), so a
# target sees "kernels/..." or "runtime/..." only when it is given that root. No target gets the
# repository root: a kernel that includes a runtime header, or runtime a test's, fails to build
# (Layering.* below).
set(TAMP_INCLUDE_ROOTS ${CMAKE_BINARY_DIR}/include)
foreach(folder kernels runtime tests fuzz)
  file(MAKE_DIRECTORY ${TAMP_INCLUDE_ROOTS}/${folder})
  file(CREATE_LINK ${CMAKE_SOURCE_DIR}/${folder} ${TAMP_INCLUDE_ROOTS}/${folder}/${folder} SYMBOLIC)
endforeach()
target_include_directories(tamp_kernels PUBLIC ${TAMP_INCLUDE_ROOTS}/kernels)
# xsimd is header-only; Debian's xsimd target also drags in an optional xtl link we do not use.
get_target_property(TAMP_XSIMD_INCLUDE xsimd INTERFACE_INCLUDE_DIRECTORIES)
target_include_directories(tamp_kernels SYSTEM PUBLIC ${TAMP_XSIMD_INCLUDE})
target_link_libraries(tamp_kernels PUBLIC OpenMP::OpenMP_CXX)
if(TAMP_OFFLOAD)
  target_compile_definitions(tamp_kernels PUBLIC TAMP_OFFLOAD=1)
  # sm_80 / PTX 7.0: the oldest target that current CUDA ptxas still accepts (gcc 12 defaults
  # to sm_35); -lm links the device math library (sqrt, copysign in the kernels).
  set(TAMP_OFFLOAD_FLAGS -foffload=nvptx-none "-foffload-options=nvptx-none=-misa=sm_80 -mptx=7.0 -lm")
  target_compile_options(tamp_kernels PUBLIC ${TAMP_OFFLOAD_FLAGS} -fcf-protection=none -fno-stack-protector)
  target_link_options(tamp_kernels PUBLIC -fopenmp ${TAMP_OFFLOAD_FLAGS} -no-pie)
endif()

# runtime: scene/, stages/, measure/, io/, analysis/, sweep/, run/ (README.md); it
# includes kernels/ and runtime/ headers, nothing else of the tree.
file(GLOB_RECURSE TAMP_RUNTIME_SOURCES CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/runtime/*.cpp)
add_library(tamp_runtime STATIC ${TAMP_RUNTIME_SOURCES})
target_include_directories(tamp_runtime PUBLIC ${TAMP_INCLUDE_ROOTS}/runtime)
target_link_libraries(tamp_runtime PUBLIC tamp_kernels Eigen3::Eigen toml11::toml11
                      nlohmann_json::nlohmann_json ${HDF5_C_LIBRARIES})
target_include_directories(tamp_runtime PUBLIC ${HDF5_C_INCLUDE_DIRS})
target_compile_definitions(tamp_runtime PUBLIC TAMP_VERSION="${PROJECT_VERSION}")
target_include_directories(tamp_runtime PUBLIC ${TAMP_GENERATED})
add_dependencies(tamp_runtime tamp_git_commit)
if(TAMP_MPI)
  # Only `tamp sweep` under mpirun uses MPI (to hand out run indices); runs stay serial processes.
  find_package(MPI REQUIRED COMPONENTS CXX)
  target_link_libraries(tamp_runtime PUBLIC MPI::MPI_CXX)
  target_compile_definitions(tamp_runtime PUBLIC TAMP_MPI=1)
endif()

add_executable(tamp apps/tamp.cpp)
add_dependencies(tamp tamp_git_commit)
if(TAMP_SANITIZE)
  target_sources(tamp PRIVATE apps/sanitizer_defaults.cpp)
endif()
target_link_libraries(tamp PRIVATE tamp_runtime CLI11::CLI11)

# Installed layout (docs/manual.md, "Install"): the tamp executable in bin/, the configs and the
# Python tools in share/tamp/, each tool also a command bin/tamp-NAME (a relative link, so that
# the tool finds share/tamp/configs/ from its real place, tools/tamp_paths.py), the docs in
# share/doc/tamp/. Nothing installed refers to the source or build tree.
include(GNUInstallDirs)
install(TARGETS tamp RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
set(TAMP_DATADIR ${CMAKE_INSTALL_DATADIR}/tamp)
install(DIRECTORY configs DESTINATION ${TAMP_DATADIR})
install(FILES tools/tamp_paths.py DESTINATION ${TAMP_DATADIR}/tools)
file(MAKE_DIRECTORY ${CMAKE_BINARY_DIR}/commands)
foreach(tool chart export_packing figures lammps_check rev_study rev_table sensitivity stress_study
             wall_profile)
  install(PROGRAMS tools/${tool}.py DESTINATION ${TAMP_DATADIR}/tools)
  string(REPLACE _ - command tamp-${tool})
  file(RELATIVE_PATH target /${CMAKE_INSTALL_BINDIR} /${TAMP_DATADIR}/tools/${tool}.py)
  file(CREATE_LINK ${target} ${CMAKE_BINARY_DIR}/commands/${command} SYMBOLIC)
  install(FILES ${CMAKE_BINARY_DIR}/commands/${command} DESTINATION ${CMAKE_INSTALL_BINDIR})
endforeach()
file(GLOB TAMP_DOCS CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/docs/*.md)
install(FILES README.md ${TAMP_DOCS} DESTINATION ${CMAKE_INSTALL_DOCDIR})
install(DIRECTORY docs/img docs/reproduction DESTINATION ${CMAKE_INSTALL_DOCDIR})

if(TAMP_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  file(GLOB TAMP_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/tests/*.cpp)
  add_executable(tamp_tests ${TAMP_TEST_SOURCES})
  if(TAMP_SANITIZE)
    target_sources(tamp_tests PRIVATE apps/sanitizer_defaults.cpp)
  endif()
  target_link_libraries(tamp_tests PRIVATE tamp_runtime GTest::gtest GTest::gtest_main)
  # The fuzz harnesses' checks (fuzz/targets.hpp) for tests/test_fuzz_regressions.cpp.
  target_include_directories(tamp_tests PRIVATE ${TAMP_INCLUDE_ROOTS}/fuzz)
  # TAMP_TOOLCHAIN: CliRegression compares bit for bit only under the stored result's compiler.
  target_compile_definitions(tamp_tests PRIVATE TAMP_SOURCE_DIR="${CMAKE_SOURCE_DIR}"
                             TAMP_BINARY="$<TARGET_FILE:tamp>"
                             TAMP_TOOLCHAIN="${CMAKE_CXX_COMPILER_ID} ${CMAKE_CXX_COMPILER_VERSION}")
  add_dependencies(tamp_tests tamp tamp_git_commit)
  # The offload build's executable for tests/test_offload.cpp (skipped when it is not there);
  # `tools/setup.sh --offload` (and so .ci/run) builds it at this default place.
  set(TAMP_OFFLOAD_BINARY "${CMAKE_SOURCE_DIR}/build-offload/tamp" CACHE FILEPATH
      "tamp built with TAMP_OFFLOAD=ON, for the equivalence test")
  target_compile_definitions(tamp_tests PRIVATE TAMP_OFFLOAD_BINARY="${TAMP_OFFLOAD_BINARY}")
  if(TAMP_MPI)
    target_compile_definitions(tamp_tests PRIVATE TAMP_MPIEXEC="${MPIEXEC_EXECUTABLE}")
  endif()
  if(NOT TAMP_OFFLOAD)
    add_test(NAME IsaObjects.ExportOnlyTheirOwnSymbols
             COMMAND bash ${CMAKE_SOURCE_DIR}/tools/check_isa_symbols.sh $<TARGET_OBJECTS:tamp_kernels>)
  endif()
  # The layering as the build enforces it: a one-line file including a header, compiled with a
  # target's include directories, fails where the header is out of that target's reach.
  set(TAMP_LAYERING bash ${CMAKE_SOURCE_DIR}/tools/check_layering.sh)
  set(TAMP_SYNTAX_CHECK ${CMAKE_CXX_COMPILER} -std=c++20 -fopenmp
      "-I$<JOIN:$<TARGET_PROPERTY:tamp_kernels,INCLUDE_DIRECTORIES>,$<SEMICOLON>-I>")
  add_test(NAME Layering.KernelsCannotIncludeRuntime
           COMMAND ${TAMP_LAYERING} fails runtime/scene/scene.hpp ${TAMP_SYNTAX_CHECK}
           COMMAND_EXPAND_LISTS)
  add_test(NAME Layering.KernelsIncludeKernels
           COMMAND ${TAMP_LAYERING} compiles kernels/pair_forces.hpp ${TAMP_SYNTAX_CHECK}
           COMMAND_EXPAND_LISTS)
  # A header-only kernel is compiled only where runtime includes it, with runtime's roots: each
  # must also compile alone with the kernels' roots, or it could include runtime unseen.
  file(GLOB TAMP_KERNEL_HEADERS CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/kernels/*.hpp)
  foreach(header ${TAMP_KERNEL_HEADERS})
    get_filename_component(name ${header} NAME_WE)
    add_test(NAME Layering.KernelHeaderAlone.${name}
             COMMAND ${TAMP_LAYERING} compiles kernels/${name}.hpp ${TAMP_SYNTAX_CHECK}
             COMMAND_EXPAND_LISTS)
  endforeach()
  set(TAMP_RUNTIME_CHECK ${CMAKE_CXX_COMPILER} -std=c++20 -fopenmp
      "-I$<JOIN:$<TARGET_PROPERTY:tamp_runtime,INCLUDE_DIRECTORIES>,$<SEMICOLON>-I>"
      "-I$<JOIN:$<TARGET_PROPERTY:tamp_kernels,INTERFACE_INCLUDE_DIRECTORIES>,$<SEMICOLON>-I>")
  add_test(NAME Layering.RuntimeCannotIncludeTests
           COMMAND ${TAMP_LAYERING} fails tests/test_util.hpp ${TAMP_RUNTIME_CHECK}
           COMMAND_EXPAND_LISTS)
  add_test(NAME Layering.RuntimeIncludesRuntimeAndKernels
           COMMAND ${TAMP_LAYERING} compiles runtime/stages/stage.hpp ${TAMP_RUNTIME_CHECK}
           COMMAND_EXPAND_LISTS)
  # A header included twice compiles under #pragma once, so only this notices it.
  add_test(NAME Sources.NoHeaderIncludedTwice
           COMMAND bash ${CMAKE_SOURCE_DIR}/tools/check_includes.sh ${CMAKE_SOURCE_DIR})
  add_test(NAME Sources.IncludeCheckFindsRepeats
           COMMAND bash ${CMAKE_SOURCE_DIR}/tools/check_includes.sh
                   ${CMAKE_SOURCE_DIR}/tests/data/include_twice.txt)
  set_tests_properties(Sources.IncludeCheckFindsRepeats PROPERTIES
                       PASS_REGULAR_EXPRESSION "include_twice.txt:6: \"scratch_dir.hpp\" included again")
  # A second code on tamp's packings (docs/verification.md): LAMMPS (Debian's lammps, in
  # tools/debian-packages.txt) against a 400-sphere periodic sample's stress and G0.
  add_test(NAME LammpsCheck.TinyPeriodicPacking
           COMMAND bash ${CMAKE_SOURCE_DIR}/tools/lammps_check_ci.sh $<TARGET_FILE:tamp>)
  # The install rules: the installed tamp and tools run from outside the source tree.
  add_test(NAME Install.RunsOutsideTheSourceTree
           COMMAND bash ${CMAKE_SOURCE_DIR}/tools/check_install.sh ${CMAKE_COMMAND}
                   ${CMAKE_BINARY_DIR})
  # tools/force_slab.py (python3-matplotlib, python3-h5py) on a 400-sphere sample.
  add_test(NAME ForceSlab.TinySample
           COMMAND bash ${CMAKE_SOURCE_DIR}/tools/force_slab_ci.sh $<TARGET_FILE:tamp>)
  # tools/wall_profile.py (python3-h5py, python3-matplotlib): closed forms on a lattice, and a
  # 400-sphere sample.
  add_test(NAME WallProfile.LatticeAndTinySample
           COMMAND bash ${CMAKE_SOURCE_DIR}/tools/wall_profile_ci.sh $<TARGET_FILE:tamp>)
  include(GoogleTest)
  # Tests run side by side under ctest -j: one OpenMP thread each unless a test asks for more.
  # (One variable only: gtest_discover_tests passes a list's further items on as property
  # names, so the sanitizer options are compiled in instead, apps/sanitizer_defaults.cpp.)
  gtest_discover_tests(tamp_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600
                       ENVIRONMENT "OMP_NUM_THREADS=1")
endif()

if(TAMP_FUZZ)
  # One libFuzzer executable per reader, fuzz/fuzz_NAME.cpp -> fuzz_NAME; `fuzzers` builds them all.
  file(GLOB TAMP_FUZZ_SOURCES CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/fuzz/fuzz_*.cpp)
  add_custom_target(fuzzers)
  foreach(source ${TAMP_FUZZ_SOURCES})
    get_filename_component(name ${source} NAME_WE)
    add_executable(${name} ${source})
    target_link_libraries(${name} PRIVATE tamp_runtime)
    target_link_options(${name} PRIVATE -fsanitize=fuzzer)
    add_dependencies(fuzzers ${name})
  endforeach()
endif()

if(TAMP_BENCH)
  find_package(benchmark REQUIRED)
  file(GLOB TAMP_BENCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/bench/*.cpp)
  if(TAMP_BENCH_SOURCES)
    add_executable(tamp_bench ${TAMP_BENCH_SOURCES})
    target_link_libraries(tamp_bench PRIVATE tamp_runtime benchmark::benchmark)
    # bench_linear_probe.cpp prepares its samples as the tests do (tests/test_util.hpp).
    target_include_directories(tamp_bench PRIVATE ${TAMP_INCLUDE_ROOTS}/tests)
  endif()
endif()

# `cpack -G DEB` in the build directory: build/tamp_VERSION_amd64.deb (docs/manual.md, "Install").
# dpkg-shlibdeps (dpkg-dev) derives Depends from the libraries the executable links; the Python
# tools' modules are Recommends, as tamp itself runs without them.
set(CPACK_PACKAGE_NAME tamp)
set(CPACK_PACKAGE_CONTACT "tamp developers <dev@tamp.invalid>")
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY
    "DEM engine for the small-strain shear stiffness of granular mixtures")
set(CPACK_DEBIAN_PACKAGE_DESCRIPTION [[
tamp generates a gap-graded sphere mixture, compresses it isotropically with
servo-controlled walls (or a periodic cell) to a confining stress, probes it
with a drained triaxial test at shear strain 1e-5 and measures the small-strain
shear modulus G0, the void ratio and the mechanical coordination number.
It runs sweeps over mixtures (local jobs, shards or MPI) and fits the Cu^m
model; the tamp-* commands (tamp-figures, tamp-chart, tamp-lammps-check and
the study scripts) draw and check the results.]])
set(CPACK_DEBIAN_PACKAGE_SECTION science)
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)
set(CPACK_DEBIAN_PACKAGE_SHLIBDEPS ON)
set(CPACK_DEBIAN_PACKAGE_RECOMMENDS "python3, python3-numpy, python3-h5py, python3-matplotlib")
# lammps and python3-scipy: tamp-lammps-check; openmpi-bin: mpirun, for `tamp sweep` under MPI.
set(CPACK_DEBIAN_PACKAGE_SUGGESTS "lammps, python3-scipy, openmpi-bin")
set(CPACK_DEBIAN_PACKAGE_CONTROL_EXTRA ${CMAKE_SOURCE_DIR}/tools/debian/prerm)
set(CPACK_DEBIAN_PACKAGE_CONTROL_STRICT_PERMISSION ON)
set(CPACK_STRIP_FILES ON)
include(CPack)
