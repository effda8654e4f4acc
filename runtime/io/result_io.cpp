#include "runtime/io/result_io.hpp"

#include <fcntl.h>
#include <hdf5.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <map>
#include <numeric>
#include <optional>
#include <set>
#include <sstream>
#include <stdexcept>
#include <string_view>
#include <type_traits>

#include "runtime/io/utf8.hpp"

namespace tamp {
namespace {

namespace fs = std::filesystem;

const std::string kCorrupt = "truncated or corrupted HDF5 file";

// Problems are raised without the path; write_result and read_result prefix it once.
[[noreturn]] void fail(const std::string& what) { throw std::runtime_error(what); }
// An I/O failure names the OS reason (e.g. "No space left on device").
[[noreturn]] void fail_os(const std::string& what, int error = errno) {
  fail(what + ": " + std::strerror(error));
}

// Owns one HDF5 identifier and closes it with the matching H5?close.
class Handle {
 public:
  Handle(hid_t id, herr_t (*close)(hid_t)) : id_(id), close_(close) {}
  Handle(Handle&& other) noexcept : id_(other.id_), close_(other.close_) { other.id_ = -1; }
  Handle(const Handle&) = delete;
  Handle& operator=(const Handle&) = delete;
  Handle& operator=(Handle&&) = delete;
  ~Handle() { close(); }
  hid_t get() const { return id_; }
  bool ok() const { return id_ >= 0; }
  // Explicit close for the file, where closing writes the last metadata and can fail.
  bool close() {
    const bool closed = id_ < 0 || close_(id_) >= 0;
    id_ = -1;
    return closed;
  }

 private:
  hid_t id_;
  herr_t (*close_)(hid_t);
};

// HDF5 prints its error stack to stderr by default; tamp reports one line instead.
class QuietHdf5 {
 public:
  QuietHdf5() {
    H5Eget_auto2(H5E_DEFAULT, &func_, &data_);
    H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  }
  QuietHdf5(const QuietHdf5&) = delete;
  QuietHdf5& operator=(const QuietHdf5&) = delete;
  ~QuietHdf5() {
    if (restore_) H5Eset_auto2(H5E_DEFAULT, func_, data_);
  }
  // After failing on damaged metadata, HDF5 1.10 leaks internal free-list blocks and, if error
  // printing is on at exit, prints "HDF5: infinite loop closing library"; so stay quiet.
  void stay_quiet() { restore_ = false; }

 private:
  H5E_auto2_t func_ = nullptr;
  void* data_ = nullptr;
  bool restore_ = true;
};

template <class T>
hid_t memory_type() {
  static_assert(std::is_same_v<T, double> || std::is_same_v<T, int32_t>);
  if constexpr (std::is_same_v<T, double>)
    return H5T_NATIVE_DOUBLE;
  else
    return H5T_NATIVE_INT32;
}
template <class T>
hid_t file_type() {
  if constexpr (std::is_same_v<T, double>)
    return H5T_IEEE_F64LE;
  else
    return H5T_STD_I32LE;
}

// ---------------------------------------------------------------------------------------------
// Checks shared by writer and reader.

void same_length(const std::string& name, std::size_t m, const std::string& ref, std::size_t n) {
  if (m != n)
    fail(name + " has " + std::to_string(m) + " rows, " + ref + " has " + std::to_string(n));
}

void check_lengths(const ResultData& r) {
  const std::size_t n = r.x.size();
  same_length("/particles/y", r.y.size(), "/particles/x", n);
  same_length("/particles/z", r.z.size(), "/particles/x", n);
  same_length("/particles/radius", r.radius.size(), "/particles/x", n);
  same_length("/particles/fraction", r.fraction.size(), "/particles/x", n);
  if (!r.prepared_x.empty() || !r.prepared_y.empty() || !r.prepared_z.empty()) {
    same_length("/prepared/x", r.prepared_x.size(), "/particles/x", n);
    same_length("/prepared/y", r.prepared_y.size(), "/particles/x", n);
    same_length("/prepared/z", r.prepared_z.size(), "/particles/x", n);
  }
  const std::size_t nc = r.ci.size();
  same_length("/contacts/j", r.cj.size(), "/contacts/i", nc);
  same_length("/contacts/normal_force", r.normal_force.size(), "/contacts/i", nc);
  if (r.tangential_force.size() != 3 * nc)
    fail("/contacts/tangential_force has " + std::to_string(r.tangential_force.size()) +
         " values, expected 3 per contact (" + std::to_string(3 * nc) + ")");
  for (const auto& [name, column] : r.history)
    same_length("/history/" + name, column.size(), "/history/" + r.history.front().first,
                r.history.front().second.size());
}

// Names become HDF5 link or attribute names: '/' would create nested groups.
template <class V>
void check_names(const std::vector<std::pair<std::string, V>>& items, const std::string& where,
                 std::set<std::string>& seen) {
  for (const auto& item : items) {
    const std::string& name = item.first;
    if (name.empty() || name == "." || name.find('/') != std::string::npos)
      fail("invalid name '" + name + "' in " + where);
    if (!seen.insert(name).second) fail("duplicate name '" + name + "' in " + where);
  }
}

void check_result(const ResultData& r) {
  check_lengths(r);
  // The XDMF line cells index /particles with them: one out of range would crash a reader.
  const auto n = static_cast<std::int64_t>(r.x.size());
  for (std::size_t c = 0; c < r.ci.size(); ++c)
    if (r.ci[c] < 0 || r.ci[c] >= n || r.cj[c] < 0 || r.cj[c] >= n)
      fail("contact " + std::to_string(c) + " joins particles " + std::to_string(r.ci[c]) +
           " and " + std::to_string(r.cj[c]) + ", outside 0.." + std::to_string(n - 1));
  std::set<std::string> results, history, psd;
  check_names(r.scalars, "/results", results);
  check_names(r.strings, "/results", results);  // shares the attribute namespace with scalars
  check_names(r.history, "/history", history);
  check_names(r.psd, "/psd", psd);
}

// ---------------------------------------------------------------------------------------------
// Writing.

Handle make_group(hid_t file, const std::string& name) {
  // Tracking creation order lets read_result return columns and attributes in the user's order.
  Handle gcpl(H5Pcreate(H5P_GROUP_CREATE), H5Pclose);
  H5Pset_link_creation_order(gcpl.get(), H5P_CRT_ORDER_TRACKED | H5P_CRT_ORDER_INDEXED);
  H5Pset_attr_creation_order(gcpl.get(), H5P_CRT_ORDER_TRACKED | H5P_CRT_ORDER_INDEXED);
  Handle group(H5Gcreate2(file, name.c_str(), H5P_DEFAULT, gcpl.get(), H5P_DEFAULT), H5Gclose);
  if (!group.ok()) fail("cannot create group " + name);
  return group;
}

void write_double_attribute(hid_t obj, const std::string& where, const std::string& name,
                            double value) {
  Handle space(H5Screate(H5S_SCALAR), H5Sclose);
  Handle attr(H5Acreate2(obj, name.c_str(), H5T_IEEE_F64LE, space.get(), H5P_DEFAULT, H5P_DEFAULT),
              H5Aclose);
  if (!attr.ok() || H5Awrite(attr.get(), H5T_NATIVE_DOUBLE, &value) < 0)
    fail("cannot write " + where + " attribute '" + name + "'");
}

void write_box_attributes(hid_t obj, const std::string& where, const StateBox& box) {
  if (!box.stored) return;
  const hsize_t dims[1] = {3};
  for (const auto& [name, v] : {std::pair{"box_lo", &box.lo}, std::pair{"box_length", &box.length}}) {
    Handle space(H5Screate_simple(1, dims, nullptr), H5Sclose);
    Handle attr(H5Acreate2(obj, name, H5T_IEEE_F64LE, space.get(), H5P_DEFAULT, H5P_DEFAULT),
                H5Aclose);
    if (!attr.ok() || H5Awrite(attr.get(), H5T_NATIVE_DOUBLE, v->data()) < 0)
      fail("cannot write " + where + " attribute '" + name + "'");
  }
}

void write_string_attribute(hid_t obj, const std::string& where, const std::string& name,
                            const std::string& value) {
  // Variable-length UTF-8: h5py reads it as str, and the value lives in the global heap, so a
  // long config text does not hit the 64 KiB object-header limit.
  Handle type(H5Tcopy(H5T_C_S1), H5Tclose);
  H5Tset_size(type.get(), H5T_VARIABLE);
  H5Tset_cset(type.get(), H5T_CSET_UTF8);
  Handle space(H5Screate(H5S_SCALAR), H5Sclose);
  Handle attr(H5Acreate2(obj, name.c_str(), type.get(), space.get(), H5P_DEFAULT, H5P_DEFAULT),
              H5Aclose);
  const char* text = value.c_str();
  if (!attr.ok() || H5Awrite(attr.get(), type.get(), &text) < 0)
    fail("cannot write " + where + " attribute '" + name + "'");
}

// A 1-D dataset, or n x cols when cols > 1; contiguous, since the files are written once.
template <class T>
void write_dataset(hid_t file, const std::string& name, const std::vector<T>& values,
                   hsize_t cols = 1) {
  const hsize_t dims[2] = {values.size() / cols, cols};
  Handle space(H5Screate_simple(cols == 1 ? 1 : 2, dims, nullptr), H5Sclose);
  Handle dataset(H5Dcreate2(file, name.c_str(), file_type<T>(), space.get(), H5P_DEFAULT,
                            H5P_DEFAULT, H5P_DEFAULT),
                 H5Dclose);
  if (!dataset.ok()) fail("cannot create dataset " + name);
  // Zero-length datasets are only created: HDF5 rejects a null buffer.
  if (!values.empty() &&
      H5Dwrite(dataset.get(), memory_type<T>(), H5S_ALL, H5S_ALL, H5P_DEFAULT, values.data()) < 0)
    fail("cannot write dataset " + name);
}

void write_columns(hid_t file, const std::string& group,
                   const std::vector<std::pair<std::string, std::vector<double>>>& columns) {
  make_group(file, group);
  for (const auto& [name, column] : columns) write_dataset(file, group + "/" + name, column);
}

// Bob Jenkins' lookup3 hashlittle() read byte by byte, initial value 0: the checksum of HDF5's
// metadata (H5_checksum_lookup3).
std::uint32_t lookup3(const unsigned char* k, std::size_t length) {
  const auto rot = [](std::uint32_t x, int r) { return (x << r) | (x >> (32 - r)); };
  std::uint32_t a, b, c;
  a = b = c = 0xdeadbeef + static_cast<std::uint32_t>(length);
  const auto word = [&](std::size_t at, std::size_t n) {  // little-endian, n <= 4 bytes
    std::uint32_t v = 0;
    for (std::size_t i = 0; i < n; ++i) v |= static_cast<std::uint32_t>(k[at + i]) << (8 * i);
    return v;
  };
  for (; length > 12; length -= 12, k += 12) {
    a += word(0, 4), b += word(4, 4), c += word(8, 4);
    a -= c, a ^= rot(c, 4), c += b, b -= a, b ^= rot(a, 6), a += c;  // mix()
    c -= b, c ^= rot(b, 8), b += a, a -= c, a ^= rot(c, 16), c += b;
    b -= a, b ^= rot(a, 19), a += c, c -= b, c ^= rot(b, 4), b += a;
  }
  if (length == 0) return c;
  a += word(0, std::min<std::size_t>(length, 4));
  if (length > 4) b += word(4, std::min<std::size_t>(length - 4, 4));
  if (length > 8) c += word(8, length - 8);
  c ^= b, c -= rot(b, 14), a ^= c, a -= rot(c, 11), b ^= a, b -= rot(a, 25);  // final()
  c ^= b, c -= rot(b, 16), a ^= c, a -= rot(c, 4), b ^= a, b -= rot(a, 14);
  c ^= b, c -= rot(b, 24);
  return c;
}

// H5Fget_file_image of libhdf5 before 2.0 clears the superblock's status flags ("open for
// writing") in the image without updating the checksum over them (HDFGroup/hdf5#1915), so the
// image would not open. Superblock versions 2 and 3, at byte 0: signature (8), version, sizes
// of offsets and of lengths, flags, four addresses, then the checksum of all that.
void repair_superblock_checksum(std::string& image) {
  const auto* bytes = reinterpret_cast<unsigned char*>(image.data());
  if (image.size() < 12 || bytes[8] < 2) return;  // versions 0 and 1 have no checksum
  const std::size_t end = 12 + 4 * std::size_t{bytes[9]};
  if (image.size() < end + 4) fail("HDF5 file image shorter than its superblock");
  const std::uint32_t sum = lookup3(bytes, end);
  for (std::size_t i = 0; i < 4; ++i) image[end + i] = static_cast<char>(sum >> (8 * i));
}

// The contacts as ParaView line cells, each joining two nodes of the contacts grid. The nodes
// are /particles, unless a contact crosses a periodic cell's faces: it then ends at the image
// of j nearest i, appended after the particles (nodes holds them all), so that no line spans
// the cell.
struct ContactLines {
  std::vector<int32_t> ends;  // 2 per contact, row-major
  std::vector<double> nodes;  // 3 per node, row-major; empty: the nodes are /particles
};

// A periodic cell: the summary's boundary, with the box of /particles to take images in.
bool is_periodic(const ResultData& r) {
  for (const auto& [name, value] : r.strings)
    if (name == "boundary") return value == "periodic" && r.box.stored;
  return false;
}

ContactLines contact_lines(const ResultData& r) {
  ContactLines lines;
  lines.ends.reserve(2 * r.ci.size());
  std::vector<double> images;
  const bool periodic = is_periodic(r);
  const auto n = static_cast<int32_t>(r.x.size());
  for (std::size_t c = 0; c < r.ci.size(); ++c) {
    const int32_t i = r.ci[c], j = r.cj[c];
    lines.ends.push_back(i);
    const double xi[3] = {r.x[i], r.y[i], r.z[i]};
    double xj[3] = {r.x[j], r.y[j], r.z[j]};
    bool shifted = false;
    for (int a = 0; periodic && a < 3; ++a) {
      const double cells = std::round((xj[a] - xi[a]) / r.box.length[a]);  // minimum image
      if (cells == 0.0) continue;
      xj[a] -= cells * r.box.length[a];
      shifted = true;
    }
    if (!shifted) {
      lines.ends.push_back(j);
      continue;
    }
    lines.ends.push_back(n + static_cast<int32_t>(images.size() / 3));
    images.insert(images.end(), xj, xj + 3);
  }
  if (!images.empty()) {
    lines.nodes.reserve(3 * r.x.size() + images.size());
    for (std::size_t p = 0; p < r.x.size(); ++p)
      lines.nodes.insert(lines.nodes.end(), {r.x[p], r.y[p], r.z[p]});
    lines.nodes.insert(lines.nodes.end(), images.begin(), images.end());
  }
  return lines;
}

// The file is built in memory (HDF5's core driver, no backing store) and returned as its bytes,
// which write_result writes itself. So HDF5 never meets a failing write: after one (a full
// disk, seen only when a dataset or the file is closed), libhdf5 1.10.8 leaves the file
// half-closed and its exit handler crashes (SIGSEGV) closing it again; nor does it say why.
std::string hdf5_image(const std::string& file_name, const ResultData& r,
                       const ContactLines& lines) {
  // Format 1.8 or later: its metadata carries checksums, so the reader detects corruption.
  Handle fapl(H5Pcreate(H5P_FILE_ACCESS), H5Pclose);
  H5Pset_libver_bounds(fapl.get(), H5F_LIBVER_V18, H5F_LIBVER_V18);
  H5Pset_fapl_core(fapl.get(), 1 << 20, false);
  Handle file(H5Fcreate(file_name.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, fapl.get()), H5Fclose);
  if (!file.ok()) fail("cannot create " + file_name + " in memory");
  const hid_t f = file.get();

  write_string_attribute(f, "root", "tamp_version", r.version);
  write_string_attribute(f, "root", "git_commit", r.git_commit);
  write_string_attribute(f, "root", "config", r.config_text);
  {
    Handle results = make_group(f, "/results");
    for (const auto& [name, value] : r.scalars)
      write_double_attribute(results.get(), "/results", name, value);
    for (const auto& [name, value] : r.strings)
      write_string_attribute(results.get(), "/results", name, value);
  }
  {
    Handle particles = make_group(f, "/particles");
    write_box_attributes(particles.get(), "/particles", r.box);
    if (!r.state.empty()) write_string_attribute(particles.get(), "/particles", "state", r.state);
  }
  write_dataset(f, "/particles/x", r.x);
  write_dataset(f, "/particles/y", r.y);
  write_dataset(f, "/particles/z", r.z);
  write_dataset(f, "/particles/radius", r.radius);
  write_dataset(f, "/particles/fraction", r.fraction);
  if (!r.prepared_x.empty()) {
    Handle prepared = make_group(f, "/prepared");
    write_box_attributes(prepared.get(), "/prepared", r.prepared_box);
    write_dataset(f, "/prepared/x", r.prepared_x);
    write_dataset(f, "/prepared/y", r.prepared_y);
    write_dataset(f, "/prepared/z", r.prepared_z);
  }
  make_group(f, "/contacts");
  write_dataset(f, "/contacts/i", r.ci);
  write_dataset(f, "/contacts/j", r.cj);
  write_dataset(f, "/contacts/normal_force", r.normal_force);
  write_dataset(f, "/contacts/tangential_force", r.tangential_force, 3);
  write_columns(f, "/history", r.history);
  write_columns(f, "/psd", r.psd);
  // ParaView's XDMF 3 reader makes cells only from explicit connectivity: one vertex each.
  make_group(f, "/xdmf");
  std::vector<int32_t> vertices(r.x.size());
  std::iota(vertices.begin(), vertices.end(), 0);
  write_dataset(f, "/xdmf/polyvertex", vertices);
  write_dataset(f, "/xdmf/contacts", lines.ends, 2);
  if (!lines.nodes.empty()) write_dataset(f, "/xdmf/contact_nodes", lines.nodes, 3);

  // The flush puts the cached metadata into the image; H5Fget_file_image alone leaves it out.
  if (H5Fflush(f, H5F_SCOPE_GLOBAL) < 0) fail("cannot finish " + file_name + " in memory");
  const ssize_t size = H5Fget_file_image(f, nullptr, 0);
  std::string image(size > 0 ? static_cast<std::size_t>(size) : 0, '\0');
  if (size <= 0 || H5Fget_file_image(f, image.data(), image.size()) != size || !file.close())
    fail("cannot finish " + file_name + " in memory");
  repair_superblock_checksum(image);
  return image;
}

std::string xml_escape(const std::string& s) {
  std::string out;
  for (char c : s) {
    switch (c) {
      case '&':
        out += "&amp;";
        break;
      case '<':
        out += "&lt;";
        break;
      case '>':
        out += "&gt;";
        break;
      case '"':
        out += "&quot;";
        break;
      case '\'':
        out += "&apos;";
        break;
      default:
        out += c;
    }
  }
  return out;
}

// XDMF 3: a grid of points over /particles and one of lines over /contacts (where there are
// contacts); h5_name is a bare file name so the pair can be moved together.
std::string xdmf_text(const std::string& h5_name, std::size_t n_particles,
                      const ContactLines& lines) {
  const std::string n = std::to_string(n_particles);
  const std::string nc = std::to_string(lines.ends.size() / 2);
  const std::string file = xml_escape(h5_name);
  const auto item = [&](const std::string& dims, const char* number_type, int precision,
                        const char* dataset) {
    return "<DataItem Dimensions=\"" + dims + "\" NumberType=\"" + number_type + "\" Precision=\"" +
           std::to_string(precision) + "\" Format=\"HDF\">" + file + ":" + dataset + "</DataItem>";
  };
  const auto particle_geometry = [&] {
    return "      <Geometry GeometryType=\"X_Y_Z\">\n        " +
           item(n, "Float", 8, "/particles/x") + "\n        " +
           item(n, "Float", 8, "/particles/y") + "\n        " +
           item(n, "Float", 8, "/particles/z") + "\n      </Geometry>\n";
  };
  std::ostringstream x;
  x << "<?xml version=\"1.0\" ?>\n"
    << "<Xdmf Version=\"3.0\">\n"
    << "  <Domain>\n"
    << "    <Grid Name=\"particles\" GridType=\"Uniform\">\n"
    << "      <Topology TopologyType=\"Polyvertex\" NumberOfElements=\"" << n
    << "\" NodesPerElement=\"1\">\n"
    << "        " << item(n + " 1", "Int", 4, "/xdmf/polyvertex") << "\n"
    << "      </Topology>\n"
    << particle_geometry()
    << "      <Attribute Name=\"radius\" AttributeType=\"Scalar\" Center=\"Node\">\n"
    << "        " << item(n, "Float", 8, "/particles/radius") << "\n"
    << "      </Attribute>\n"
    << "      <Attribute Name=\"fraction\" AttributeType=\"Scalar\" Center=\"Node\">\n"
    << "        " << item(n, "Int", 4, "/particles/fraction") << "\n"
    << "      </Attribute>\n"
    << "    </Grid>\n";
  // ParaView's XDMF reader fails on a grid of no cells; without contacts the file has none.
  if (lines.ends.empty()) return x.str() + "  </Domain>\n</Xdmf>\n";
  x << "    <Grid Name=\"contacts\" GridType=\"Uniform\">\n"
    << "      <Topology TopologyType=\"Polyline\" NumberOfElements=\"" << nc
    << "\" NodesPerElement=\"2\">\n"
    << "        " << item(nc + " 2", "Int", 4, "/xdmf/contacts") << "\n"
    << "      </Topology>\n";
  if (lines.nodes.empty())
    x << particle_geometry();
  else
    x << "      <Geometry GeometryType=\"XYZ\">\n"
      << "        " << item(std::to_string(lines.nodes.size() / 3) + " 3", "Float", 8,
                          "/xdmf/contact_nodes") << "\n"
      << "      </Geometry>\n";
  x << "      <Attribute Name=\"normal_force\" AttributeType=\"Scalar\" Center=\"Cell\">\n"
    << "        " << item(nc, "Float", 8, "/contacts/normal_force") << "\n"
    << "      </Attribute>\n"
    << "      <Attribute Name=\"tangential_force\" AttributeType=\"Vector\" Center=\"Cell\">\n"
    << "        " << item(nc + " 3", "Float", 8, "/contacts/tangential_force") << "\n"
    << "      </Attribute>\n"
    << "    </Grid>\n"
    << "  </Domain>\n"
    << "</Xdmf>\n";
  return x.str();
}

// fsync so that after rename() the new name never points at data still in the page cache.
void sync_file(const std::string& name) {
  const int fd = ::open(name.c_str(), O_RDONLY);
  if (fd < 0) fail_os("cannot reopen " + name + " to sync it");
  const int rc = ::fsync(fd);
  const int error = errno;
  ::close(fd);
  if (rc != 0) fail_os("cannot sync " + name, error);
}

void write_text_file(const std::string& name, const std::vector<std::string_view>& parts) {
  std::FILE* f = std::fopen(name.c_str(), "wb");
  if (!f) fail_os("cannot create " + name);
  // A full disk shows in fwrite or, for the buffered tail, only in fclose.
  errno = 0;
  int error = 0;
  for (const std::string_view part : parts)
    if (error == 0 && std::fwrite(part.data(), 1, part.size(), f) != part.size())
      error = errno ? errno : EIO;
  if (std::fclose(f) != 0 && error == 0) error = errno;
  if (error != 0) fail_os("cannot write " + name, error);
  sync_file(name);
}

void write_text_file(const std::string& name, const std::string& text) {
  write_text_file(name, std::vector<std::string_view>{text});
}

void rename_into_place(const std::string& from, const std::string& to) {
  if (std::rename(from.c_str(), to.c_str()) != 0) fail_os("cannot rename " + from + " to " + to);
}

// Makes the renames themselves durable; best effort, as not every file system allows it.
void sync_directory(const fs::path& dir) {
  const int fd = ::open(dir.empty() ? "." : dir.c_str(), O_RDONLY | O_DIRECTORY);
  if (fd < 0) return;
  ::fsync(fd);
  ::close(fd);
}

// ---------------------------------------------------------------------------------------------
// Reading.

// H5Lexists tells "absent" (0) from "unreadable" (< 0, i.e. damaged metadata).
bool has_link(hid_t file, const std::string& name) {
  const htri_t exists = H5Lexists(file, name.c_str(), H5P_DEFAULT);
  if (exists < 0) fail(kCorrupt + " (cannot look up " + name + ")");
  return exists > 0;
}

Handle open_group(hid_t file, const std::string& name) {
  if (!has_link(file, name)) fail("missing " + name);
  Handle group(H5Gopen2(file, name.c_str(), H5P_DEFAULT), H5Gclose);
  if (!group.ok()) fail(kCorrupt + " (cannot open group " + name + ")");
  return group;
}

void require_one_value(hid_t attr, const std::string& what) {
  Handle space(H5Aget_space(attr), H5Sclose);
  if (H5Sget_simple_extent_npoints(space.get()) != 1) fail(what + " must hold one value");
}

// Reads variable- or fixed-length string attributes (h5py writes either).
std::string read_string_bytes(hid_t attr, const std::string& what) {
  Handle type(H5Aget_type(attr), H5Tclose);
  if (H5Tget_class(type.get()) != H5T_STRING) fail(what + " is not a string");
  require_one_value(attr, what);
  Handle memory(H5Tcopy(H5T_C_S1), H5Tclose);
  H5Tset_cset(memory.get(), H5Tget_cset(type.get()));
  if (H5Tis_variable_str(type.get()) > 0) {
    H5Tset_size(memory.get(), H5T_VARIABLE);
    char* text = nullptr;
    if (H5Aread(attr, memory.get(), &text) < 0) fail(kCorrupt + " (cannot read " + what + ")");
    std::string out = text ? text : "";
    H5free_memory(text);
    return out;
  }
  const std::size_t size = H5Tget_size(type.get());
  std::string out(size, '\0');
  // Same size and padding as stored, so the conversion cannot drop a character.
  H5Tset_size(memory.get(), size);
  H5Tset_strpad(memory.get(), H5Tget_strpad(type.get()));
  if (size == 0 || H5Aread(attr, memory.get(), out.data()) < 0)
    fail(kCorrupt + " (cannot read " + what + ")");
  if (const auto end = out.find('\0'); end != std::string::npos) out.resize(end);
  if (H5Tget_strpad(type.get()) == H5T_STR_SPACEPAD)
    out.erase(out.find_last_not_of(' ') + 1);  // npos + 1 == 0 clears an all-space value
  return out;
}

// The strings go out as JSON (`tamp info`, sweep manifests) and TOML, both UTF-8. tamp writes
// UTF-8, so anything else is damage: string data carries no checksum.
std::string read_string(hid_t attr, const std::string& what) {
  std::string text = read_string_bytes(attr, what);
  if (!is_utf8(text)) fail(kCorrupt + " (" + what + " is not UTF-8 text)");
  return text;
}

std::optional<std::string> read_root_string(hid_t file, const char* name) {
  const htri_t exists = H5Aexists(file, name);
  if (exists < 0) fail(kCorrupt + " (cannot look up root attribute '" + name + "')");
  if (exists == 0) return std::nullopt;
  Handle attr(H5Aopen(file, name, H5P_DEFAULT), H5Aclose);
  if (!attr.ok()) fail(kCorrupt + " (cannot open root attribute '" + name + "')");
  return read_string(attr.get(), std::string("root attribute '") + name + "'");
}

// Names with their creation order, -1 where the file does not track it.
using Listing = std::vector<std::pair<int64_t, std::string>>;

template <class Info>
herr_t collect_name(hid_t, const char* name, const Info* info, void* listing) {
  try {
    static_cast<Listing*>(listing)->emplace_back(info->corder_valid ? info->corder : -1, name);
    return 0;
  } catch (...) {
    return -1;  // exceptions must not cross HDF5's C frames
  }
}

// Creation order where the writer tracked it (tamp does), otherwise name order; sorted here
// from one pass in HDF5's native order. Any other order HDF5 1.10 sorts through a table that it
// frees with uninitialised entries, and crashes, when a damaged entry stops it half-way.
template <class Iterate>
std::vector<std::string> names_in_order(Iterate iterate, const std::string& where) {
  Listing listing;
  if (iterate(listing) < 0) fail(kCorrupt + " (cannot list " + where + ")");
  for (const auto& entry : listing)  // names become JSON keys and CSV columns, like read_string's
    if (!is_utf8(entry.second)) fail(kCorrupt + " (a name in " + where + " is not UTF-8 text)");
  const bool tracked = std::all_of(listing.begin(), listing.end(),
                                   [](const auto& entry) { return entry.first >= 0; });
  if (!tracked)
    for (auto& entry : listing) entry.first = 0;
  std::sort(listing.begin(), listing.end());
  std::vector<std::string> names;
  for (auto& entry : listing) names.push_back(std::move(entry.second));
  return names;
}

std::vector<std::string> attribute_names(hid_t obj, const std::string& where) {
  // Attributes stored in the object header are listed through such a table in any order; looking
  // up a name that is not there decodes every attribute message first, without one.
  if (H5Aexists(obj, "\x01tamp: decode check") < 0)
    fail(kCorrupt + " (cannot read the attributes of " + where + ")");
  return names_in_order(
      [obj](Listing& listing) {
        hsize_t position = 0;
        return H5Aiterate2(obj, H5_INDEX_NAME, H5_ITER_NATIVE, &position,
                           collect_name<H5A_info_t>, &listing);
      },
      "attributes of " + where);
}

std::vector<std::string> link_names(hid_t group, const std::string& where) {
  return names_in_order(
      [group](Listing& listing) {
        hsize_t position = 0;
        return H5Literate(group, H5_INDEX_NAME, H5_ITER_NATIVE, &position, collect_name<H5L_info_t>,
                          &listing);
      },
      where);
}

void read_results_attributes(hid_t results, ResultData& r) {
  for (const std::string& name : attribute_names(results, "/results")) {
    const std::string what = "/results attribute '" + name + "'";
    Handle attr(H5Aopen(results, name.c_str(), H5P_DEFAULT), H5Aclose);
    if (!attr.ok()) fail(kCorrupt + " (cannot open " + what + ")");
    Handle type(H5Aget_type(attr.get()), H5Tclose);
    const H5T_class_t type_class = H5Tget_class(type.get());
    if (type_class == H5T_STRING) {
      r.strings.emplace_back(name, read_string(attr.get(), what));
    } else if (type_class == H5T_FLOAT || type_class == H5T_INTEGER) {
      require_one_value(attr.get(), what);
      double value = 0;
      if (H5Aread(attr.get(), H5T_NATIVE_DOUBLE, &value) < 0)
        fail(kCorrupt + " (cannot read " + what + ")");
      r.scalars.emplace_back(name, value);
    } else {
      fail(what + " is neither a number nor a string");
    }
  }
}

// The optional attributes box_lo and box_length of a group (3 doubles each).
StateBox read_box_attributes(hid_t obj, const std::string& where) {
  StateBox box;
  int found = 0;
  for (const auto& [name, v] : {std::pair{"box_lo", &box.lo}, std::pair{"box_length", &box.length}}) {
    const htri_t exists = H5Aexists(obj, name);
    if (exists < 0) fail(kCorrupt + " (cannot look up " + where + " attribute '" + name + "')");
    if (exists == 0) continue;
    Handle attr(H5Aopen(obj, name, H5P_DEFAULT), H5Aclose);
    if (!attr.ok()) fail(kCorrupt + " (cannot open " + where + " attribute '" + name + "')");
    Handle space(H5Aget_space(attr.get()), H5Sclose);
    Handle type(H5Aget_type(attr.get()), H5Tclose);
    if (H5Sget_simple_extent_npoints(space.get()) != 3 || H5Tget_class(type.get()) != H5T_FLOAT)
      fail(where + " attribute '" + name + "' must hold 3 numbers");
    if (H5Aread(attr.get(), H5T_NATIVE_DOUBLE, v->data()) < 0)
      fail(kCorrupt + " (cannot read " + where + " attribute '" + name + "')");
    ++found;
  }
  if (found == 1) fail(where + " has only one of the attributes box_lo and box_length");
  box.stored = found == 2;
  return box;
}

// A 1-D dataset, or n x cols when cols > 1, returned row-major.
template <class T>
std::vector<T> read_dataset(hid_t file, const std::string& name, hsize_t cols = 1) {
  if (!has_link(file, name)) fail("missing " + name);
  Handle dataset(H5Dopen2(file, name.c_str(), H5P_DEFAULT), H5Dclose);
  if (!dataset.ok()) fail(kCorrupt + " (cannot open dataset " + name + ")");
  Handle space(H5Dget_space(dataset.get()), H5Sclose);
  const int rank = cols == 1 ? 1 : 2;
  hsize_t dims[2] = {0, 0};
  if (H5Sget_simple_extent_ndims(space.get()) != rank ||
      H5Sget_simple_extent_dims(space.get(), dims, nullptr) < 0 || (rank == 2 && dims[1] != cols))
    fail(name + " must be " + (rank == 1 ? "1-D" : "n x " + std::to_string(cols)));
  Handle type(H5Dget_type(dataset.get()), H5Tclose);
  const H5T_class_t type_class = H5Tget_class(type.get());
  if (type_class != H5T_FLOAT && type_class != H5T_INTEGER) fail(name + " is not numeric");
  // The shape comes from the (damageable) header: a dataset may not claim more values than the
  // file stores (deflate, HDF5's only built-in compressor, shrinks at most 1032:1), or a damaged
  // extent would allocate terabytes here before HDF5 noticed anything (a fuzz finding).
  const double claimed = static_cast<double>(dims[0]) * static_cast<double>(cols) *
                         static_cast<double>(H5Tget_size(type.get()));
  Handle dcpl(H5Dget_create_plist(dataset.get()), H5Pclose);
  const double stored = static_cast<double>(H5Dget_storage_size(dataset.get()));
  const bool filtered = dcpl.ok() && H5Pget_nfilters(dcpl.get()) > 0;
  if (claimed > (filtered ? 1032.0 : 1.0) * stored)
    fail(kCorrupt + " (" + name + " claims " + std::to_string(dims[0]) + " rows, more than the " +
         std::to_string(static_cast<long long>(stored)) + " bytes it stores)");
  std::vector<T> values(dims[0] * cols);
  if (!values.empty() &&
      H5Dread(dataset.get(), memory_type<T>(), H5S_ALL, H5S_ALL, H5P_DEFAULT, values.data()) < 0)
    fail(kCorrupt + " (cannot read " + name + ")");
  return values;
}

std::vector<std::pair<std::string, std::vector<double>>> read_columns(hid_t file,
                                                                      const std::string& group) {
  std::vector<std::pair<std::string, std::vector<double>>> columns;
  Handle g = open_group(file, group);
  for (const std::string& name : link_names(g.get(), group))
    columns.emplace_back(name, read_dataset<double>(file, group + "/" + name));
  return columns;
}

// Global heap collections by file offset: object index -> object length.
using GlobalHeaps = std::map<std::uint64_t, std::map<std::uint64_t, std::uint64_t>>;

// Earliest-format files (superblock version 0 or 1: h5py's default, never tamp's own, which are
// v1.8 files with checksummed object headers) carry no checksum on their object headers, and
// libhdf5 1.10.8 decodes a damaged attribute message past its end (H5Aexists read freed heap
// memory and overran a name: fuzz findings, tests/data/fuzz/result/*_overread-*). So every
// object header such a file lists (the root group's, from the superblock, and each entry of
// every symbol-table node, "SNOD") is walked first as HDF5 will: a version 1 header (messages
// from byte 16, each type 2, size 2, flags 1, reserved 3, then `size` bytes), continuation
// messages (type 0x10: offset, length) followed, and every attribute message (type 0x0C;
// version 1 pads its parts to 8 bytes, 3 has an encoding byte) must hold its name (NUL at its
// stated size), datatype and dataspace inside itself. Returns what is wrong, "" when nothing is
// (or for another format).
std::string object_header_damage(std::string_view bytes, const GlobalHeaps& heaps) {
  const std::size_t size = bytes.size();
  const auto u = [&](std::uint64_t at, std::uint64_t n, std::uint64_t& v) {  // little-endian
    if (n > 8 || at > size || n > size - at) return false;
    v = 0;
    for (std::uint64_t k = n; k-- > 0;) v = v << 8 | static_cast<unsigned char>(bytes[at + k]);
    return true;
  };
  if (size < 16 || bytes.substr(0, 8) != std::string_view("\x89HDF\r\n\x1a\n", 8)) return "";
  std::uint64_t version = 0, O = 0, L = 0, leaf_k = 0;
  u(8, 1, version), u(13, 1, O), u(14, 1, L), u(16, 2, leaf_k);
  if (version > 1 || (O != 4 && O != 8) || (L != 4 && L != 8)) return "";
  const std::uint64_t entry = 24 + (version == 1 ? 4 : 0) + 4 * O;  // root symbol table entry
  std::uint64_t base = 0, root = 0;
  if (!u(24 + (version == 1 ? 4 : 0), O, base) || !u(entry + O, O, root))
    return "truncated superblock";
  // One object header at file address `address` (relative to the base address).
  const auto walk = [&](std::uint64_t address, const std::string& what) -> std::string {
    if (base > size || address > size - base) return what + " outside the file";
    const std::uint64_t header = address + base;
    std::uint64_t header_version = 0, messages = 0, length = 0;
    if (!u(header, 1, header_version) || !u(header + 2, 2, messages) || !u(header + 8, 4, length))
      return what + ": truncated";
    if (header_version != 1) return "";  // "OHDR" (version 2) headers are checksummed
    std::vector<std::pair<std::uint64_t, std::uint64_t>> chunks{{header + 16, length}};
    std::uint64_t seen = 0;
    for (std::size_t c = 0; c < chunks.size() && seen < messages; ++c) {
      if (c >= 64) return what + ": more than 64 continuation chunks";
      const auto [start, len] = chunks[c];
      if (start > size || len > size - start) return what + " runs past the end of the file";
      const std::uint64_t end = start + len;
      for (std::uint64_t p = start; end - p >= 8 && seen < messages; ++seen) {
        std::uint64_t type = 0, msize = 0;
        u(p, 2, type), u(p + 2, 2, msize);
        const std::uint64_t d = p + 8;
        if (msize > end - d) return what + ": a message runs past its chunk";
        if (type == 0x10) {  // continuation
          std::uint64_t at = 0, n = 0;
          if (msize < O + L || !u(d, O, at) || !u(d + O, L, n))
            return what + ": damaged continuation message";
          if (at > size || base > size - at) return what + ": continuation chunk outside the file";
          chunks.emplace_back(at + base, n);
        } else if (type == 0x0C) {  // attribute
          std::uint64_t av = 0, name = 0, dtype = 0, dspace = 0;
          if (msize < 8) return what + ": damaged attribute message";
          u(d, 1, av), u(d + 2, 2, name), u(d + 4, 2, dtype), u(d + 6, 2, dspace);
          if (av < 1 || av > 3) return what + ": attribute message of unknown version";
          const auto part = [&](std::uint64_t n) { return av == 1 ? (n + 7) / 8 * 8 : n; };
          const std::uint64_t q = d + (av == 3 ? 9 : 8);
          if (name == 0 || q - d + part(name) + part(dtype) + part(dspace) > msize)
            return what + ": an attribute message holds less than its name, type and shape";
          if (bytes[q + name - 1] != '\0') return what + ": attribute name not terminated";
          // Its value: elements (the dataspace's dims multiplied; a scalar is one, a null space
          // none) of the datatype's size (bytes 4-7 of the datatype message) must fit in the
          // message too (libhdf5 copies that many bytes: a fuzz finding). A variable-length
          // value (datatype class 9) is, per element, its length (4 bytes), the address of its
          // global heap collection and its index there (4): each must name an object of a
          // collection walked above, at least that long (libhdf5 1.10.8 reads whatever index
          // it is given: a fuzz finding, SEGV in H5HG_read).
          const std::uint64_t t = q + part(name), sp = t + part(dtype), data = sp + part(dspace);
          std::uint64_t tclass = 0, tsize = 0, sv = 0, rank = 0, stype = 1, elements = 1;
          if (dtype < 8 || dspace < 2 || !u(t, 1, tclass) || !u(t + 4, 4, tsize) ||
              !u(sp, 1, sv) || !u(sp + 1, 1, rank) || (sv >= 2 && !u(sp + 3, 1, stype)))
            return what + ": damaged attribute type or shape";
          const std::uint64_t dims = sp + (sv == 1 ? 8 : 4);
          if (rank > 32 || dims - d + rank * L > msize) return what + ": damaged attribute shape";
          for (std::uint64_t k = 0; k < rank; ++k) {
            std::uint64_t n = 0;
            u(dims + k * L, L, n);
            if (n > msize) return what + ": damaged attribute shape";
            elements *= n;
            if (elements > msize) return what + ": damaged attribute shape";
          }
          if (sv >= 2 && stype == 2) elements = 0;  // null dataspace
          if (data - d > msize || (tsize > 0 && elements > (msize - (data - d)) / tsize))
            return what + ": an attribute holds less than its value";
          if ((tclass & 0x0F) == 9) {
            const std::uint64_t element = 4 + O + 4;
            if (tsize != element) return what + ": damaged variable-length attribute type";
            for (std::uint64_t k = 0; k < elements; ++k) {
              std::uint64_t len = 0, at = 0, index = 0;
              const std::uint64_t e = data + k * element;
              u(e, 4, len), u(e + 4, O, at), u(e + 4 + O, 4, index);
              if (len == 0) continue;  // an empty value reads nothing
              bool found = false;
              if (const auto c = heaps.find(at + base); c != heaps.end()) {
                const auto obj = c->second.find(index);
                found = obj != c->second.end() && obj->second >= len;
              }
              if (!found) return what + ": an attribute refers to a missing global heap object";
            }
          }
        }
        p = d + msize;
      }
    }
    return "";
  };
  if (std::string e = walk(root, "root group header"); !e.empty()) return e;
  // Symbol-table nodes: "SNOD", version 1, reserved 0, symbol count (at most 2 K), entries of
  // name offset (O), object header address (O), cache type (4), reserved (4), scratch (16).
  for (auto at = bytes.find("SNOD\x01\x00"); at != std::string_view::npos;
       at = bytes.find("SNOD\x01\x00", at + 1)) {
    std::uint64_t count = 0;
    if (!u(at + 6, 2, count) || count > 2 * std::max<std::uint64_t>(leaf_k, 4)) continue;
    for (std::uint64_t k = 0; k < count; ++k) {
      std::uint64_t object = 0;
      if (!u(at + 8 + k * (2 * O + 24) + O, O, object)) return "truncated symbol-table node";
      const std::string e = walk(object, "object header listed at byte " + std::to_string(at));
      if (!e.empty()) return e;
    }
  }
  return "";
}

// HDF5 1.10 loops forever loading a global heap collection (where variable-length strings live)
// in which an object does not advance its cursor (a free-space entry of length 0). So before
// HDF5 reads any, every collection in the file is walked as HDF5 will: "GCOL", version 1, 3
// bytes, its length, then objects of a 16-byte header (index, 2 bytes; length at 8, 8 bytes)
// and their length rounded up to 8 bytes; index 0, the free space, spans its length as is.
// Lengths are taken as 8 bytes, every writer's default. A "GCOL" with an impossible length is
// no collection (raw data); other damage is for HDF5 to find.
// Also walks the object headers of earliest-format files (object_header_damage above).
void check_global_heaps(const std::string& path) {
  const int fd = ::open(path.c_str(), O_RDONLY);
  if (fd < 0) fail("cannot open for reading");
  struct stat st {};
  const bool sized = ::fstat(fd, &st) == 0 && st.st_size > 0;
  const auto size = sized ? static_cast<std::size_t>(st.st_size) : 0;
  void* map = sized ? ::mmap(nullptr, size, PROT_READ, MAP_PRIVATE, fd, 0) : MAP_FAILED;
  ::close(fd);
  if (map == MAP_FAILED) return;  // HDF5 then reports what is wrong
  const std::string_view bytes(static_cast<const char*>(map), size);
  const auto number = [&](std::size_t at, int n) {  // little-endian, n bytes
    std::uint64_t v = 0;
    for (int k = n - 1; k >= 0; --k) v = v << 8 | static_cast<unsigned char>(bytes[at + k]);
    return v;
  };
  // True when the collection at `at`, `length` bytes long, can be walked to its end; its
  // objects (index -> length) go into heaps[at].
  GlobalHeaps heaps;
  const auto walks = [&](std::size_t at, std::size_t length) {
    const std::size_t end = at + length;
    auto& objects = heaps[at];
    for (std::size_t p = at + 16; p + 16 <= end;) {
      const std::uint64_t index = number(p, 2), object = number(p + 8, 8), room = end - p;
      if (object > room) return false;
      const std::uint64_t need = index > 0 ? 16 + (object + 7) / 8 * 8 : object;
      if (need == 0 || need > room) return false;
      if (index > 0) objects[index] = object;
      p += need;
    }
    return true;
  };
  constexpr std::string_view signature("GCOL\x01", 5);
  std::size_t damaged = std::string_view::npos;
  for (auto at = bytes.find(signature); at != std::string_view::npos && size - at >= 16;
       at = bytes.find(signature, at + 1)) {
    const std::uint64_t length = number(at + 8, 8);
    if (length >= 16 && length <= size - at && !walks(at, length)) {
      damaged = at;
      break;
    }
  }
  const std::string header = object_header_damage(bytes, heaps);
  ::munmap(map, size);
  if (damaged != std::string_view::npos)
    fail(kCorrupt + " (damaged global heap collection at byte " + std::to_string(damaged) + ")");
  if (!header.empty()) fail(kCorrupt + " (" + header + ")");
}

ResultData read_hdf5(const std::string& path, bool with_arrays) {
  std::error_code ec;
  if (!fs::exists(path, ec)) fail("no such file");
  if (fs::is_directory(path, ec)) fail("is a directory, not a result file");
  const htri_t is_hdf5 = H5Fis_hdf5(path.c_str());
  if (is_hdf5 < 0) fail("cannot open for reading");
  if (is_hdf5 == 0) fail("not a tamp result file (not an HDF5 file)");
  check_global_heaps(path);
  Handle fapl(H5Pcreate(H5P_FILE_ACCESS), H5Pclose);
  // STRONG: closing the file also closes whatever an error path left open.
  H5Pset_fclose_degree(fapl.get(), H5F_CLOSE_STRONG);
  Handle file(H5Fopen(path.c_str(), H5F_ACC_RDONLY, fapl.get()), H5Fclose);
  if (!file.ok()) fail(kCorrupt);
  const hid_t f = file.get();

  ResultData r;
  const auto version = read_root_string(f, "tamp_version");
  if (!version) fail("not a tamp result file (no root attribute tamp_version)");
  r.version = *version;
  r.git_commit = read_root_string(f, "git_commit").value_or("");
  r.config_text = read_root_string(f, "config").value_or("");
  read_results_attributes(open_group(f, "/results").get(), r);
  if (!with_arrays) return r;

  {
    Handle particles = open_group(f, "/particles");
    r.box = read_box_attributes(particles.get(), "/particles");
    const htri_t has_state = H5Aexists(particles.get(), "state");
    if (has_state < 0) fail(kCorrupt + " (cannot look up /particles attribute 'state')");
    if (has_state > 0) {
      Handle attr(H5Aopen(particles.get(), "state", H5P_DEFAULT), H5Aclose);
      if (!attr.ok()) fail(kCorrupt + " (cannot open /particles attribute 'state')");
      r.state = read_string(attr.get(), "/particles attribute 'state'");
    }
  }
  r.x = read_dataset<double>(f, "/particles/x");
  r.y = read_dataset<double>(f, "/particles/y");
  r.z = read_dataset<double>(f, "/particles/z");
  r.radius = read_dataset<double>(f, "/particles/radius");
  r.fraction = read_dataset<int32_t>(f, "/particles/fraction");
  if (has_link(f, "/prepared")) {
    r.prepared_box = read_box_attributes(open_group(f, "/prepared").get(), "/prepared");
    r.prepared_x = read_dataset<double>(f, "/prepared/x");
    r.prepared_y = read_dataset<double>(f, "/prepared/y");
    r.prepared_z = read_dataset<double>(f, "/prepared/z");
  }
  open_group(f, "/contacts");
  r.ci = read_dataset<int32_t>(f, "/contacts/i");
  r.cj = read_dataset<int32_t>(f, "/contacts/j");
  r.normal_force = read_dataset<double>(f, "/contacts/normal_force");
  r.tangential_force = read_dataset<double>(f, "/contacts/tangential_force", 3);
  r.history = read_columns(f, "/history");
  if (has_link(f, "/psd")) r.psd = read_columns(f, "/psd");
  check_lengths(r);
  return r;
}

}  // namespace

void write_result(const std::string& path, const ResultData& r) {
  const std::string tmp = path + ".tmp";
  const fs::path xdmf = fs::path(path).replace_extension(".xdmf");
  const std::string xdmf_tmp = xdmf.string() + ".tmp";
  try {
    if (xdmf == fs::path(path)) fail("a result file must not have the extension .xdmf");
    check_result(r);
    const ContactLines lines = contact_lines(r);
    std::string image;
    {
      QuietHdf5 quiet;
      image = hdf5_image(tmp, r, lines);
    }
    write_text_file(tmp, image);
    write_text_file(xdmf_tmp,
                    xdmf_text(fs::path(path).filename().string(), r.x.size(), lines));
    // The .xdmf goes first, so a complete PATH always has its companion.
    rename_into_place(xdmf_tmp, xdmf.string());
    rename_into_place(tmp, path);
    sync_directory(fs::path(path).parent_path());
  } catch (const std::runtime_error& e) {
    std::remove(tmp.c_str());
    std::remove(xdmf_tmp.c_str());
    throw std::runtime_error(path + ": " + e.what());
  }
}

void write_file_atomically(const std::string& path, const std::string& bytes,
                           const std::string& tmp_path) {
  write_file_atomically(path, std::vector<std::string_view>{bytes}, tmp_path);
}

void write_file_atomically(const std::string& path, const std::vector<std::string_view>& parts,
                           const std::string& tmp_path) {
  const std::string tmp = tmp_path.empty() ? path + ".tmp" : tmp_path;
  try {
    write_text_file(tmp, parts);
    rename_into_place(tmp, path);
    sync_directory(fs::path(path).parent_path());
  } catch (const std::runtime_error& e) {
    std::remove(tmp.c_str());
    throw std::runtime_error(path + ": " + e.what());
  }
}

void check_can_write(const std::string& path) {
  const fs::path parent = fs::path(path).parent_path(), dir = parent.empty() ? "." : parent;
  std::error_code ec;
  if (fs::is_directory(path, ec)) fail(path + ": is a directory");
  std::string probe = (dir / ".tamp-write-test-XXXXXX").string();
  const int fd = ::mkstemp(probe.data());
  if (fd < 0) fail_os(path + ": cannot create a file in " + dir.string());
  ::close(fd);
  ::unlink(probe.c_str());
}

ResultData read_result(const std::string& path, bool with_arrays) {
  QuietHdf5 quiet;
  try {
    return read_hdf5(path, with_arrays);
  } catch (const std::runtime_error& e) {
    quiet.stay_quiet();
    throw std::runtime_error(path + ": " + e.what());
  } catch (const std::exception&) {
    quiet.stay_quiet();
    // bad_alloc or length_error: a damaged dataspace claimed an impossible size.
    throw std::runtime_error(path + ": " + kCorrupt + " (implausible dataset size)");
  }
}

}  // namespace tamp
