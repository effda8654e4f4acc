// OpenMP target data residency (TAMP_OFFLOAD): arrays entered here stay on the device until
// exited, so the TAMP_TARGET_FOR kernels between the two find them present and copy nothing.
// On the host build (and on an offload build running on the host fallback) these are no-ops.
#pragma once
#include <cstdint>


namespace tamp {

template <class Vector>
void device_enter(Vector& a) {
#if defined(TAMP_OFFLOAD)
  auto* p = a.data();
  const std::int64_t n = static_cast<std::int64_t>(a.size());
  if (n > 0) {
#pragma omp target enter data map(to : p[0:n])
  }
#else
  (void)a;
#endif
}

// Copies the device values back and releases the device copy.
template <class Vector>
void device_exit(Vector& a) {
#if defined(TAMP_OFFLOAD)
  auto* p = a.data();
  const std::int64_t n = static_cast<std::int64_t>(a.size());
  if (n > 0) {
#pragma omp target exit data map(from : p[0:n])
  }
#else
  (void)a;
#endif
}

}  // namespace tamp
