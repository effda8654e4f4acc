// Built into tamp and tamp_tests with TAMP_SANITIZE only (CMakeLists.txt): the sanitizer
// options every run of those binaries needs, compiled in so that they hold however the binary
// is started (ctest, a test's child `tamp`, by hand); ASAN_OPTIONS / LSAN_OPTIONS in the
// environment still override them. docs/reliability.md, "Hostile input".
//
// libhdf5 mallocs sizes read from damaged files (16 GB, 8 EB) and copes with NULL: ASan returns
// NULL above 2 GB instead of aborting, as a ulimit would (tools/fuzz.sh says why).
extern "C" const char* __asan_default_options() {
  return "allocator_may_return_null=1:max_allocation_size_mb=2048";
}
// libhdf5 1.10.8 loses memory of its own when it fails on a damaged file; tamp's allocations are
// not suppressed (tools/lsan.supp has the same list for tools/fuzz.sh).
extern "C" const char* __lsan_default_suppressions() { return "leak:libhdf5_serial.so\n"; }
extern "C" const char* __ubsan_default_options() { return "print_stacktrace=1"; }
