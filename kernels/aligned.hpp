// 64-byte aligned, SIMD-padded storage for the structure-of-arrays particle store.
#pragma once
#include <cstddef>
#include <cstdlib>
#include <new>
#include <vector>

namespace tamp {

inline constexpr std::size_t kAlignment = 64;
// Arrays are padded to a multiple of 8 doubles (one AVX-512 register) so a SIMD loop may
// read a full register past the last particle without leaving the allocation.
inline constexpr std::size_t kPadding = 8;

inline std::size_t padded_size(std::size_t n) { return (n + kPadding - 1) / kPadding * kPadding; }

template <class T>
struct AlignedAllocator {
  using value_type = T;
  AlignedAllocator() = default;
  template <class U>
  AlignedAllocator(const AlignedAllocator<U>&) {}
  T* allocate(std::size_t n) {
    std::size_t bytes = (n * sizeof(T) + kAlignment - 1) / kAlignment * kAlignment;
    void* p = std::aligned_alloc(kAlignment, bytes == 0 ? kAlignment : bytes);
    if (!p) throw std::bad_alloc();
    return static_cast<T*>(p);
  }
  void deallocate(T* p, std::size_t) { std::free(p); }
  template <class U>
  bool operator==(const AlignedAllocator<U>&) const { return true; }
  template <class U>
  bool operator!=(const AlignedAllocator<U>&) const { return false; }
};

template <class T>
using AlignedVector = std::vector<T, AlignedAllocator<T>>;

}  // namespace tamp
