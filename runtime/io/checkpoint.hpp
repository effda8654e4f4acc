// Checkpoints: the complete state of a run at a step boundary, so that `tamp run --resume`
// continues bitwise as if it had never stopped (docs/reliability.md).
//
// StateIO holds named binary records. Each object visits its state with one function for both
// directions (a(name, field) copies the field in when saving, out when loading), so what is
// saved and what is loaded cannot drift apart. File format, native byte order (a checkpoint is
// a restart file for the same build and machine, not an archive):
//   "TAMPCKPT" | u32 format version | u32 record count
//   per record: u32 name length | name | u32 element size | u64 element count | elements
//   u64 FNV-1a hash of every byte before it
#pragma once
#include <array>
#include <cstdint>
#include <cstring>
#include <map>
#include <string>
#include <type_traits>
#include <vector>

namespace tamp {

class StateIO {
 public:
  StateIO() = default;  // for saving: no records yet
  // For loading: reads PATH and checks its header, version and hash; throws std::runtime_error
  // "PATH: problem" (missing, truncated, damaged, other format version).
  static StateIO load(const std::string& path);
  // Writes the records to PATH through PATH.tmp (fsync'd, renamed): PATH stays the previous,
  // complete checkpoint until the new one replaces it.
  void write(const std::string& path) const;

  bool saving() const { return saving_; }
  bool has(const std::string& name) const { return index_.count(name) > 0; }

  template <class T>
    requires std::is_arithmetic_v<T>
  void operator()(const std::string& name, T& v) {
    field(name, &v, sizeof(T), 1);
  }
  template <class T, std::size_t N>
    requires std::is_arithmetic_v<T>
  void operator()(const std::string& name, std::array<T, N>& v) {
    field(name, v.data(), sizeof(T), N);
  }
  // Any std::vector of numbers, whatever its allocator (AlignedVector included).
  template <class T, class A>
    requires std::is_arithmetic_v<T>
  void operator()(const std::string& name, std::vector<T, A>& v) {
    if (saving_) return put(name, v.data(), sizeof(T), v.size());
    const Record& r = get(name, sizeof(T));
    v.resize(r.count);
    if (r.count > 0) std::memcpy(v.data(), bytes_.data() + r.offset, r.count * sizeof(T));
  }
  void operator()(const std::string& name, std::string& v);

 private:
  struct Record {
    std::uint32_t element_size;
    std::uint64_t count;
    std::size_t offset;  // of the elements in bytes_
  };
  void field(const std::string& name, void* data, std::size_t element_size, std::size_t count);
  void put(const std::string& name, const void* data, std::size_t element_size, std::size_t count);
  const Record& get(const std::string& name, std::size_t element_size) const;

  bool saving_ = true;
  std::string path_;       // the file loaded, for messages
  std::string bytes_;      // loading: the file image
  std::vector<std::string> records_out_;  // saving: each record as it is written
  std::uint32_t records_ = 0;
  std::map<std::string, Record> index_;  // loading: where each record lies
};

// OUT.h5 -> OUT.ckpt (beside the result, like OUT.xdmf).
std::string checkpoint_path(const std::string& result_path);

}  // namespace tamp
