// 64-byte aligned, SIMD-padded storage for the structure-of-arrays particle store.
#pragma once
#include <atomic>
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
  // Large arrays come from mmap, page-aligned, so the same index of two arrays would share
  // its address modulo 4096: a load then waits on any earlier store to the other array at
  // that index (4K aliasing). Each allocation is shifted by a different multiple of 64 bytes
  // (of 64 possible); the block's start is kept just before the array.
  T* allocate(std::size_t n) {
    static std::atomic<std::size_t> counter{0};
    const std::size_t shift = kAlignment * (1 + (counter++ * 23) % 63);
    std::size_t bytes = (n * sizeof(T) + kAlignment - 1) / kAlignment * kAlignment;
    char* base = static_cast<char*>(std::aligned_alloc(kAlignment, bytes + shift));
    if (!base) throw std::bad_alloc();
    char* p = base + shift;
    reinterpret_cast<char**>(p)[-1] = base;
    return reinterpret_cast<T*>(p);
  }
  void deallocate(T* p, std::size_t) { std::free(reinterpret_cast<char**>(p)[-1]); }
  template <class U>
  bool operator==(const AlignedAllocator<U>&) const { return true; }
  template <class U>
  bool operator!=(const AlignedAllocator<U>&) const { return false; }
};

template <class T>
using AlignedVector = std::vector<T, AlignedAllocator<T>>;

}  // namespace tamp
