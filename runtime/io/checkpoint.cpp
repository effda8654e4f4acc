#include "runtime/io/checkpoint.hpp"

#include <filesystem>
#include <fstream>
#include <iterator>
#include <stdexcept>

#include "runtime/io/result_io.hpp"

namespace tamp {
namespace {

constexpr char kMagic[8] = {'T', 'A', 'M', 'P', 'C', 'K', 'P', 'T'};
constexpr std::uint32_t kVersion = 1;
constexpr std::size_t kHeader = sizeof kMagic + 2 * sizeof(std::uint32_t);

// FNV-1a, 64 bit: detects truncation and flipped bytes; not a defence against tampering.
// h: the hash of the bytes before these, for a file hashed in parts.
constexpr std::uint64_t kFnvBasis = 14695981039346656037ull;
std::uint64_t fnv1a(const char* p, std::size_t n, std::uint64_t h = kFnvBasis) {
  for (std::size_t i = 0; i < n; ++i) {
    h ^= static_cast<unsigned char>(p[i]);
    h *= 1099511628211ull;
  }
  return h;
}

template <class T>
void append(std::string& out, T v) {
  out.append(reinterpret_cast<const char*>(&v), sizeof v);
}

// Reads a T at pos and advances; false when the image ends first.
template <class T>
bool take(const std::string& in, std::size_t end, std::size_t& pos, T& v) {
  if (end - pos < sizeof v) return false;
  std::memcpy(&v, in.data() + pos, sizeof v);
  pos += sizeof v;
  return true;
}

}  // namespace

void StateIO::operator()(const std::string& name, std::string& v) {
  if (saving_) return put(name, v.data(), 1, v.size());
  const Record& r = get(name, 1);
  v.assign(bytes_.data() + r.offset, r.count);
}

void StateIO::field(const std::string& name, void* data, std::size_t element_size,
                    std::size_t count) {
  if (saving_) return put(name, data, element_size, count);
  const Record& r = get(name, element_size);
  if (r.count != count)
    throw std::runtime_error(path_ + ": checkpoint record '" + name + "' holds " +
                             std::to_string(r.count) + " values, expected " +
                             std::to_string(count));
  std::memcpy(data, bytes_.data() + r.offset, count * element_size);
}

void StateIO::put(const std::string& name, const void* data, std::size_t element_size,
                  std::size_t count) {
  // Each record in an allocation of its own size: one string of the whole state would grow by
  // doubling and need a copy at write, up to three times the state at once.
  std::string& r = records_out_.emplace_back();
  r.reserve(2 * sizeof(std::uint32_t) + sizeof(std::uint64_t) + name.size() + element_size * count);
  append(r, static_cast<std::uint32_t>(name.size()));
  r += name;
  append(r, static_cast<std::uint32_t>(element_size));
  append(r, static_cast<std::uint64_t>(count));
  r.append(static_cast<const char*>(data), element_size * count);
  ++records_;
}

const StateIO::Record& StateIO::get(const std::string& name, std::size_t element_size) const {
  const auto it = index_.find(name);
  if (it == index_.end())
    throw std::runtime_error(path_ + ": checkpoint has no record '" + name + "'");
  if (it->second.element_size != element_size)
    throw std::runtime_error(path_ + ": checkpoint record '" + name + "' has elements of " +
                             std::to_string(it->second.element_size) + " bytes, expected " +
                             std::to_string(element_size));
  return it->second;
}

void StateIO::write(const std::string& path) const {
  std::string header(kMagic, sizeof kMagic);
  append(header, kVersion);
  append(header, records_);
  std::vector<std::string_view> parts{header};
  std::uint64_t h = fnv1a(header.data(), header.size());
  for (const std::string& r : records_out_) {
    parts.emplace_back(r);
    h = fnv1a(r.data(), r.size(), h);
  }
  std::string checksum;
  append(checksum, h);
  parts.emplace_back(checksum);
  write_file_atomically(path, parts);
}

StateIO StateIO::load(const std::string& path) {
  StateIO io;
  io.saving_ = false;
  io.path_ = path;
  const auto fail = [&](const std::string& what) -> void {
    throw std::runtime_error(path + ": " + what);
  };
  std::ifstream f(path, std::ios::binary);
  if (!f) fail("cannot open checkpoint");
  io.bytes_.assign(std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>());
  if (f.bad()) fail("cannot read checkpoint");
  const std::string& b = io.bytes_;
  if (b.size() < kHeader + sizeof(std::uint64_t) || b.compare(0, sizeof kMagic, kMagic, sizeof kMagic) != 0)
    fail("not a tamp checkpoint");
  std::uint64_t stored = 0;
  const std::size_t end = b.size() - sizeof stored;
  std::memcpy(&stored, b.data() + end, sizeof stored);
  if (stored != fnv1a(b.data(), end)) fail("damaged checkpoint (checksum mismatch: truncated or corrupted)");
  std::uint32_t version = 0;
  std::memcpy(&version, b.data() + sizeof kMagic, sizeof version);
  if (version != kVersion)
    fail("checkpoint format version " + std::to_string(version) + ", this tamp reads " +
         std::to_string(kVersion));
  std::memcpy(&io.records_, b.data() + sizeof kMagic + sizeof version, sizeof io.records_);
  std::size_t pos = kHeader;
  for (std::uint32_t k = 0; k < io.records_; ++k) {
    std::uint32_t name_size = 0, element_size = 0;
    std::uint64_t count = 0;
    if (!take(b, end, pos, name_size) || end - pos < name_size) fail("damaged checkpoint (record list)");
    const std::string name = b.substr(pos, name_size);
    pos += name_size;
    if (!take(b, end, pos, element_size) || !take(b, end, pos, count) || element_size == 0 ||
        count > (end - pos) / element_size)
      fail("damaged checkpoint (record '" + name + "')");
    io.index_[name] = Record{element_size, count, pos};
    pos += count * element_size;
  }
  if (pos != end) fail("damaged checkpoint (trailing bytes)");
  return io;
}

std::string checkpoint_path(const std::string& result_path) {
  return std::filesystem::path(result_path).replace_extension(".ckpt").string();
}

}  // namespace tamp
