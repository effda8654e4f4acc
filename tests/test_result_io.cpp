#include <gtest/gtest.h>
#include <hdf5.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <stdexcept>
#include <type_traits>
#include <vector>

#include "runtime/io/result_io.hpp"

namespace fs = std::filesystem;
using tamp::ResultData;

namespace {

ResultData sample() {
  ResultData r;
  r.version = "0.1.0";
  r.git_commit = "abc123def456";
  // Long enough to exceed the 64 KiB compact-attribute limit, with quotes and UTF-8.
  r.config_text = "[sample]\nname = \"triaxial µ\"\n";
  while (r.config_text.size() < 100'000) r.config_text += "# padding line for a long config\n";
  r.scalars = {{"void_ratio", 0.61}, {"G0", 1.5e8}, {"coordination", 4.25}};
  r.strings = {{"cu_note", "Cu from d60/d10 of the final packing"}, {"a_note", ""}};
  r.x = {0.1, 0.2, 0.3, 0.4};
  r.y = {1.1, 1.2, 1.3, 1.4};
  r.z = {2.1, 2.2, 2.3, 2.4};
  r.radius = {1e-3, 2e-3, 5e-4, 1.5e-3};
  r.fraction = {0, 0, 1, 0};
  r.box = {true, {0.0, -1e-3, 2.0}, {0.5, 0.25, 0.125}};
  r.state = "probe_end";
  r.prepared_x = {0.15, 0.25, 0.35, 0.45};
  r.prepared_y = {1.15, 1.25, 1.35, 1.45};
  r.prepared_z = {2.15, 2.25, 2.35, 2.45};
  r.prepared_box = {true, {0.0, -1e-3, 2.0}, {0.5, 0.25, 0.13}};
  r.ci = {0, 1};
  r.cj = {1, 3};
  r.normal_force = {10.5, 3.25};
  r.tangential_force = {0.1, 0.2, 0.3, -0.4, -0.5, -0.6};
  // Not alphabetical, to check that the user's order survives.
  r.history = {{"step", {0, 100, 200}}, {"time", {0, 1e-4, 2e-4}}, {"stress_zz", {-1, -2, -3}}};
  r.psd = {{"diameter", {1e-3, 2e-3, 4e-3}}, {"passing", {0.1, 0.5, 1.0}}};
  return r;
}

std::string read_text(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

void write_text(const fs::path& p, const std::string& text) {
  std::ofstream(p, std::ios::binary) << text;
}

// The message read_result throws, or "" when it does not throw.
std::string read_error(const std::string& path) {
  try {
    tamp::read_result(path);
  } catch (const std::runtime_error& e) {
    return e.what();
  }
  return "";
}

std::vector<std::string> tmp_files(const fs::path& dir) {
  std::vector<std::string> found;
  for (const auto& entry : fs::directory_iterator(dir))
    if (entry.path().extension() == ".tmp") found.push_back(entry.path().string());
  return found;
}

// One <DataItem> of an XDMF text: its Dimensions and the HDF5 dataset it names.
struct XdmfItem {
  std::vector<hsize_t> dims;
  std::string dataset;
};

// The value of attribute NAME in the first tag at or after AT, or "" when it has none.
std::string xml_attribute(const std::string& text, std::size_t at, const std::string& name) {
  const std::size_t end = text.find('>', at);
  const std::size_t key = text.find(" " + name + "=\"", at);
  if (key == std::string::npos || key > end) return "";
  const std::size_t from = key + name.size() + 3;
  return text.substr(from, text.find('"', from) - from);
}

// The text of <Grid Name="NAME" ...> ... </Grid>, or "" when there is no such grid.
std::string xdmf_grid(const std::string& xdmf, const std::string& name) {
  const std::size_t at = xdmf.find("<Grid Name=\"" + name + "\"");
  if (at == std::string::npos) return "";
  return xdmf.substr(at, xdmf.find("</Grid>", at) - at);
}

std::vector<XdmfItem> xdmf_items(const std::string& text, const std::string& h5_name) {
  std::vector<XdmfItem> items;
  for (std::size_t at = text.find("<DataItem"); at != std::string::npos;
       at = text.find("<DataItem", at + 1)) {
    XdmfItem item;
    std::istringstream dims(xml_attribute(text, at, "Dimensions"));
    for (hsize_t d; dims >> d;) item.dims.push_back(d);
    const std::size_t from = text.find('>', at) + 1;
    const std::string ref = text.substr(from, text.find('<', from) - from);
    EXPECT_EQ(ref.rfind(h5_name + ":", 0), 0u) << ref;
    item.dataset = ref.substr(h5_name.size() + 1);
    items.push_back(item);
  }
  return items;
}

// The shape of an HDF5 dataset; empty when it does not exist.
std::vector<hsize_t> dataset_shape(const std::string& path, const std::string& dataset) {
  const hid_t f = H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  std::vector<hsize_t> dims;
  if (f < 0) return dims;
  if (H5Lexists(f, dataset.c_str(), H5P_DEFAULT) > 0) {
    const hid_t d = H5Dopen2(f, dataset.c_str(), H5P_DEFAULT);
    const hid_t s = H5Dget_space(d);
    dims.resize(H5Sget_simple_extent_ndims(s));
    H5Sget_simple_extent_dims(s, dims.data(), nullptr);
    H5Sclose(s);
    H5Dclose(d);
  }
  H5Fclose(f);
  return dims;
}

std::size_t product(const std::vector<hsize_t>& dims) {
  std::size_t n = 1;
  for (hsize_t d : dims) n *= d;
  return n;
}

template <class T>
std::vector<T> dataset_values(const std::string& path, const std::string& dataset) {
  std::vector<T> values(product(dataset_shape(path, dataset)));
  const hid_t f = H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  const hid_t d = H5Dopen2(f, dataset.c_str(), H5P_DEFAULT);
  const hid_t type = std::is_same_v<T, double> ? H5T_NATIVE_DOUBLE : H5T_NATIVE_INT32;
  if (!values.empty()) {
    EXPECT_GE(H5Dread(d, type, H5S_ALL, H5S_ALL, H5P_DEFAULT, values.data()), 0);
  }
  H5Dclose(d);
  H5Fclose(f);
  return values;
}

// Every DataItem of RUN.xdmf names a dataset of RUN.h5 with as many values (the particles'
// "n 1" connectivity is a 1-D dataset), those of the contacts grid with exactly its shape:
// what ParaView needs to load the file. Returns the contacts grid's text; without contacts
// there must be none (ParaView's XDMF reader fails on a grid of no cells).
std::string checked_contact_grid(const fs::path& dir, std::size_t n_contacts) {
  const std::string h5 = (dir / "run.h5").string();
  const std::string xdmf = read_text(dir / "run.xdmf");
  EXPECT_FALSE(xdmf_grid(xdmf, "particles").empty()) << xdmf;
  for (const XdmfItem& item : xdmf_items(xdmf, "run.h5")) {
    const std::vector<hsize_t> shape = dataset_shape(h5, item.dataset);
    EXPECT_FALSE(shape.empty()) << item.dataset << " is not in " << h5;
    EXPECT_EQ(product(shape), product(item.dims)) << item.dataset;
  }
  const std::string grid = xdmf_grid(xdmf, "contacts");
  if (n_contacts == 0) {
    EXPECT_TRUE(grid.empty()) << xdmf;
    EXPECT_NE(xdmf.find("</Domain>\n</Xdmf>\n"), std::string::npos) << xdmf;
    return grid;
  }
  EXPECT_FALSE(grid.empty()) << xdmf;
  for (const XdmfItem& item : xdmf_items(grid, "run.h5"))
    EXPECT_EQ(dataset_shape(h5, item.dataset), item.dims) << item.dataset;
  const std::size_t topology = grid.find("<Topology");
  EXPECT_EQ(xml_attribute(grid, topology, "TopologyType"), "Polyline");
  EXPECT_EQ(xml_attribute(grid, topology, "NodesPerElement"), "2");
  EXPECT_EQ(xml_attribute(grid, topology, "NumberOfElements"), std::to_string(n_contacts));
  const std::vector<XdmfItem> items = xdmf_items(grid, "run.h5");
  EXPECT_FALSE(items.empty());
  if (!items.empty()) {
    EXPECT_EQ(items[0].dims, (std::vector<hsize_t>{n_contacts, 2}));
  }
  return grid;
}

class ResultIo : public ::testing::Test {
 protected:
  void SetUp() override {
    std::random_device rd;
    dir_ = fs::temp_directory_path() /
           ("tamp_result_io_" + std::to_string(rd()) + "_" + std::to_string(rd()));
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string file(const std::string& name) const { return (dir_ / name).string(); }
  fs::path dir_;
};

TEST_F(ResultIo, RoundTripsEveryField) {
  const ResultData w = sample();
  tamp::write_result(file("out.h5"), w);
  const ResultData r = tamp::read_result(file("out.h5"));
  EXPECT_EQ(r.version, w.version);
  EXPECT_EQ(r.git_commit, w.git_commit);
  EXPECT_EQ(r.config_text, w.config_text);
  EXPECT_EQ(r.scalars, w.scalars);  // exact: doubles are stored as IEEE binary64
  EXPECT_EQ(r.strings, w.strings);
  EXPECT_EQ(r.x, w.x);
  EXPECT_EQ(r.y, w.y);
  EXPECT_EQ(r.z, w.z);
  EXPECT_EQ(r.radius, w.radius);
  EXPECT_EQ(r.fraction, w.fraction);
  EXPECT_TRUE(r.box.stored);
  EXPECT_EQ(r.box.lo, w.box.lo);
  EXPECT_EQ(r.box.length, w.box.length);
  EXPECT_EQ(r.state, w.state);
  EXPECT_EQ(r.prepared_x, w.prepared_x);
  EXPECT_EQ(r.prepared_y, w.prepared_y);
  EXPECT_EQ(r.prepared_z, w.prepared_z);
  EXPECT_TRUE(r.prepared_box.stored);
  EXPECT_EQ(r.prepared_box.lo, w.prepared_box.lo);
  EXPECT_EQ(r.prepared_box.length, w.prepared_box.length);
  EXPECT_EQ(r.ci, w.ci);
  EXPECT_EQ(r.cj, w.cj);
  EXPECT_EQ(r.normal_force, w.normal_force);
  EXPECT_EQ(r.tangential_force, w.tangential_force);
  EXPECT_EQ(r.history, w.history);
  EXPECT_EQ(r.psd, w.psd);
}

TEST_F(ResultIo, AttributesOnlySkipsArrays) {
  tamp::write_result(file("out.h5"), sample());
  const ResultData r = tamp::read_result(file("out.h5"), false);
  EXPECT_EQ(r.version, "0.1.0");
  EXPECT_EQ(r.scalars, sample().scalars);
  EXPECT_EQ(r.strings, sample().strings);
  EXPECT_TRUE(r.x.empty());
  EXPECT_TRUE(r.history.empty());
}

TEST_F(ResultIo, OverwritesAnExistingResult) {
  tamp::write_result(file("out.h5"), sample());
  ResultData w = sample();
  w.scalars = {{"G0", 2.0}};
  tamp::write_result(file("out.h5"), w);
  EXPECT_EQ(tamp::read_result(file("out.h5")).scalars, w.scalars);
}

TEST_F(ResultIo, EmptyArraysRoundTrip) {
  ResultData w;
  w.version = "0.1.0";
  w.history = {{"step", {}}, {"time", {}}};
  tamp::write_result(file("empty.h5"), w);
  const ResultData r = tamp::read_result(file("empty.h5"));
  EXPECT_EQ(r.version, "0.1.0");
  EXPECT_TRUE(r.git_commit.empty());
  EXPECT_TRUE(r.scalars.empty());
  EXPECT_TRUE(r.x.empty());
  EXPECT_TRUE(r.fraction.empty());
  EXPECT_TRUE(r.ci.empty());
  EXPECT_TRUE(r.tangential_force.empty());
  EXPECT_EQ(r.history, w.history);
  EXPECT_TRUE(r.psd.empty());
  EXPECT_FALSE(r.box.stored);  // none given, none written, none read
  EXPECT_TRUE(r.state.empty());
  EXPECT_TRUE(r.prepared_x.empty());

  // No contacts still gives a (0, 3) tangential_force, so readers can rely on the shape.
  const hid_t f = H5Fopen(file("empty.h5").c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  ASSERT_GE(f, 0);
  const hid_t d = H5Dopen2(f, "/contacts/tangential_force", H5P_DEFAULT);
  const hid_t s = H5Dget_space(d);
  hsize_t dims[2] = {9, 9};
  EXPECT_EQ(H5Sget_simple_extent_ndims(s), 2);
  H5Sget_simple_extent_dims(s, dims, nullptr);
  EXPECT_EQ(dims[0], 0u);
  EXPECT_EQ(dims[1], 3u);
  H5Sclose(s);
  H5Dclose(d);
  H5Fclose(f);
}

TEST_F(ResultIo, WritesXdmfNamingTheParticleDatasets) {
  tamp::write_result(file("run.h5"), sample());
  ASSERT_TRUE(fs::exists(dir_ / "run.xdmf"));
  const std::string x = read_text(dir_ / "run.xdmf");
  EXPECT_NE(x.find("Version=\"3.0\""), std::string::npos);
  EXPECT_NE(x.find("TopologyType=\"Polyvertex\" NumberOfElements=\"4\""), std::string::npos);
  EXPECT_NE(x.find("GeometryType=\"X_Y_Z\""), std::string::npos);
  for (const char* d : {"x", "y", "z", "radius", "fraction"})
    EXPECT_NE(x.find(std::string(">run.h5:/particles/") + d + "<"), std::string::npos) << d;
  EXPECT_NE(x.find("Attribute Name=\"radius\""), std::string::npos);
  EXPECT_NE(x.find("Attribute Name=\"fraction\""), std::string::npos);
  EXPECT_NE(x.find("Dimensions=\"4\""), std::string::npos);
  // Relative reference: the pair stays valid when moved together.
  EXPECT_EQ(x.find(dir_.string()), std::string::npos);
}

TEST_F(ResultIo, XdmfContactGridHoldsEveryStoredContact) {
  const ResultData w = sample();
  tamp::write_result(file("run.h5"), w);
  const std::string grid = checked_contact_grid(dir_, w.ci.size());
  // Between walls the lines join the particles' own nodes, (i, j) as stored.
  EXPECT_EQ(dataset_values<int32_t>(file("run.h5"), "/xdmf/contacts"),
            (std::vector<int32_t>{0, 1, 1, 3}));
  for (const char* d : {"x", "y", "z"})
    EXPECT_NE(grid.find(std::string(">run.h5:/particles/") + d + "<"), std::string::npos) << d;
  const std::size_t fn = grid.find("<Attribute Name=\"normal_force\"");
  ASSERT_NE(fn, std::string::npos) << grid;
  EXPECT_EQ(xml_attribute(grid, fn, "Center"), "Cell");
  EXPECT_NE(grid.find(">run.h5:/contacts/normal_force<", fn), std::string::npos);
  const std::size_t ft = grid.find("<Attribute Name=\"tangential_force\"");
  ASSERT_NE(ft, std::string::npos) << grid;
  EXPECT_EQ(xml_attribute(grid, ft, "AttributeType"), "Vector");
  EXPECT_EQ(xml_attribute(grid, ft, "Center"), "Cell");
}

TEST_F(ResultIo, XdmfContactAcrossAPeriodicFaceEndsAtTheNearestImage) {
  ResultData w = sample();
  w.strings.push_back({"boundary", "periodic"});
  w.box = {true, {0.0, 0.0, 0.0}, {1.0, 1.0, 1.0}};
  w.x = {0.50, 0.02, 0.50, 0.97};  // contact 1 (particles 1, 3) crosses the x faces
  w.y = {0.50, 0.50, 0.20, 0.50};
  w.z = {0.50, 0.50, 0.50, 0.50};
  w.cj = {2, 3};  // contact 0: particles 0 and 2, 0.3 apart, inside the cell
  tamp::write_result(file("run.h5"), w);
  const std::string grid = checked_contact_grid(dir_, 2);
  EXPECT_NE(grid.find(">run.h5:/xdmf/contact_nodes<"), std::string::npos) << grid;
  EXPECT_EQ(dataset_values<int32_t>(file("run.h5"), "/xdmf/contacts"),
            (std::vector<int32_t>{0, 2, 1, 4}));
  const std::vector<double> nodes = dataset_values<double>(file("run.h5"), "/xdmf/contact_nodes");
  ASSERT_EQ(nodes.size(), 15u);  // the 4 particles and one image
  EXPECT_EQ(nodes[3], 0.02);
  EXPECT_DOUBLE_EQ(nodes[12], 0.97 - 1.0);
  EXPECT_EQ(nodes[13], 0.50);
  EXPECT_EQ(nodes[14], 0.50);

  // The same positions between walls: no image, the line is the stored pair.
  w.strings.back().second = "walls";
  tamp::write_result(file("run.h5"), w);
  EXPECT_EQ(checked_contact_grid(dir_, 2).find("contact_nodes"), std::string::npos);
  EXPECT_EQ(dataset_values<int32_t>(file("run.h5"), "/xdmf/contacts"),
            (std::vector<int32_t>{0, 2, 1, 3}));
}

TEST_F(ResultIo, XdmfWithoutContactsHasNoLineGrid) {
  ResultData w = sample();
  w.ci.clear();
  w.cj.clear();
  w.normal_force.clear();
  w.tangential_force.clear();
  tamp::write_result(file("run.h5"), w);
  checked_contact_grid(dir_, 0);
  EXPECT_EQ(dataset_shape(file("run.h5"), "/xdmf/contacts"), (std::vector<hsize_t>{0, 2}));
}

TEST_F(ResultIo, ContactOutsideTheParticlesIsRejected) {
  ResultData w = sample();
  w.cj[1] = 4;
  try {
    tamp::write_result(file("out.h5"), w);
    FAIL() << "expected std::runtime_error";
  } catch (const std::runtime_error& e) {
    EXPECT_EQ(std::string(e.what()),
              file("out.h5") + ": contact 1 joins particles 1 and 4, outside 0..3");
  }
  EXPECT_TRUE(fs::is_empty(dir_));
}

TEST_F(ResultIo, NoTemporaryFileAfterSuccess) {
  tamp::write_result(file("out.h5"), sample());
  EXPECT_TRUE(tmp_files(dir_).empty());
  EXPECT_TRUE(fs::exists(dir_ / "out.h5"));
}

TEST_F(ResultIo, FailedWriteNamesPathAndLeavesNothing) {
  const std::string bad = file("no_such_dir/out.h5");
  try {
    tamp::write_result(bad, sample());
    FAIL() << "expected std::runtime_error";
  } catch (const std::runtime_error& e) {
    EXPECT_EQ(std::string(e.what()).rfind(bad + ": ", 0), 0u) << e.what();
  }
  EXPECT_FALSE(fs::exists(dir_ / "no_such_dir"));
  EXPECT_TRUE(tmp_files(dir_).empty());
}

TEST_F(ResultIo, InconsistentLengthsAreRejectedBeforeWriting) {
  ResultData w = sample();
  w.y.pop_back();
  try {
    tamp::write_result(file("out.h5"), w);
    FAIL() << "expected std::runtime_error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("/particles/y"), std::string::npos) << e.what();
  }
  w = sample();
  w.tangential_force.pop_back();
  EXPECT_THROW(tamp::write_result(file("out.h5"), w), std::runtime_error);
  w = sample();
  w.history[1].second.push_back(1.0);
  EXPECT_THROW(tamp::write_result(file("out.h5"), w), std::runtime_error);
  EXPECT_TRUE(fs::is_empty(dir_));
}

TEST_F(ResultIo, BadNamesAreRejected) {
  ResultData w = sample();
  w.history.push_back({"a/b", {1, 2, 3}});
  EXPECT_THROW(tamp::write_result(file("out.h5"), w), std::runtime_error);
  w = sample();
  w.strings.push_back({"G0", "clashes with a scalar"});
  EXPECT_THROW(tamp::write_result(file("out.h5"), w), std::runtime_error);
  EXPECT_TRUE(fs::is_empty(dir_));
}

TEST_F(ResultIo, TruncatedFileIsReported) {
  tamp::write_result(file("out.h5"), sample());
  const std::string bytes = read_text(dir_ / "out.h5");
  write_text(dir_ / "cut.h5", bytes.substr(0, bytes.size() / 2));
  const std::string msg = read_error(file("cut.h5"));
  EXPECT_EQ(msg.rfind(file("cut.h5") + ": truncated or corrupted HDF5 file", 0), 0u) << msg;
  EXPECT_EQ(msg.find('\n'), std::string::npos);
}

TEST_F(ResultIo, OverwrittenBytesAreReported) {
  tamp::write_result(file("out.h5"), sample());
  std::string bytes = read_text(dir_ / "out.h5");
  // Keep the 48-byte superblock, so the file still looks like HDF5, and damage the rest.
  for (std::size_t k = 48; k < bytes.size(); ++k) bytes[k] = static_cast<char>(0xA5 ^ k);
  write_text(dir_ / "bad.h5", bytes);
  const std::string msg = read_error(file("bad.h5"));
  EXPECT_EQ(msg.rfind(file("bad.h5") + ": ", 0), 0u) << msg;
  EXPECT_NE(msg.find("corrupted"), std::string::npos) << msg;
  EXPECT_EQ(msg.find('\n'), std::string::npos);
}

TEST_F(ResultIo, FlippedBitsInMetadataAreReported) {
  ResultData w = sample();
  w.config_text = "short";  // keeps the file mostly metadata, which carries checksums
  tamp::write_result(file("out.h5"), w);
  std::string bytes = read_text(dir_ / "out.h5");
  for (std::size_t k = 48; k < bytes.size(); k += 97) bytes[k] = static_cast<char>(~bytes[k]);
  write_text(dir_ / "flipped.h5", bytes);
  const std::string msg = read_error(file("flipped.h5"));
  EXPECT_EQ(msg.rfind(file("flipped.h5") + ": truncated or corrupted HDF5 file", 0), 0u) << msg;
}

TEST_F(ResultIo, NonHdf5FileIsReported) {
  write_text(dir_ / "notes.h5", "this is not HDF5\n");
  const std::string msg = read_error(file("notes.h5"));
  EXPECT_EQ(msg, file("notes.h5") + ": not a tamp result file (not an HDF5 file)");
}

TEST_F(ResultIo, MissingFileIsReported) {
  const std::string msg = read_error(file("absent.h5"));
  EXPECT_EQ(msg.rfind(file("absent.h5") + ": ", 0), 0u) << msg;
}

TEST_F(ResultIo, ForeignHdf5FileIsReported) {
  const hid_t f = H5Fcreate(file("foreign.h5").c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT);
  ASSERT_GE(f, 0);
  H5Fclose(f);
  const std::string msg = read_error(file("foreign.h5"));
  EXPECT_EQ(msg.rfind(file("foreign.h5") + ": not a tamp result file (", 0), 0u) << msg;
}

TEST_F(ResultIo, MissingResultsGroupIsReported) {
  tamp::write_result(file("out.h5"), sample());
  const hid_t f = H5Fopen(file("out.h5").c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
  ASSERT_GE(f, 0);
  ASSERT_GE(H5Ldelete(f, "/results", H5P_DEFAULT), 0);
  H5Fclose(f);
  EXPECT_EQ(read_error(file("out.h5")), file("out.h5") + ": missing /results");
}

bool have_h5py() { return std::system("/usr/bin/python3 -c 'import h5py' >/dev/null 2>&1") == 0; }

TEST_F(ResultIo, H5pyReadsTheFile) {
  // python3-h5py is a listed build dependency (tools/debian-packages.txt): missing is a failure.
  ASSERT_TRUE(have_h5py()) << "/usr/bin/python3 has no h5py";
  tamp::write_result(file("out.h5"), sample());
  const std::string script =
      "import sys, h5py\n"
      "f = h5py.File(sys.argv[1], 'r')\n"
      "a = f['results'].attrs\n"
      "assert a['G0'] == 1.5e8 and a['void_ratio'] == 0.61, dict(a)\n"
      "assert isinstance(a['cu_note'], str), type(a['cu_note'])\n"
      "assert isinstance(f.attrs['config'], str) and f.attrs['tamp_version'] == '0.1.0'\n"
      "assert f['particles/x'].shape == (4,), f['particles/x'].shape\n"
      "assert f['contacts/tangential_force'].shape == (2, 3)\n"
      "assert list(f['history']) == ['step', 'time', 'stress_zz'], list(f['history'])\n";
  const std::string cmd = "/usr/bin/python3 -c \"" + script + "\" '" + file("out.h5") + "'";
  EXPECT_EQ(std::system(cmd.c_str()), 0);
}

TEST_F(ResultIo, ReadsFixedLengthStringsWrittenByH5py) {
  // python3-h5py is a listed build dependency (tools/debian-packages.txt): missing is a failure.
  ASSERT_TRUE(have_h5py()) << "/usr/bin/python3 has no h5py";
  // A file written by another tool: fixed-length byte strings, an integer attribute, and
  // no creation-order tracking (columns come back in name order).
  const std::string script =
      "import sys, h5py, numpy as np\n"
      "f = h5py.File(sys.argv[1], 'w')\n"
      "f.attrs['tamp_version'] = np.bytes_(b'0.0.9')\n"
      "r = f.create_group('results')\n"
      "r.attrs['n_particles'] = np.int64(4)\n"
      "r.attrs['note'] = np.bytes_(b'fixed')\n"
      "p = f.create_group('particles')\n"
      "for k in ['x', 'y', 'z', 'radius']: p[k] = np.arange(2.0)\n"
      "p['fraction'] = np.array([0, 1], dtype=np.int8)\n"
      "c = f.create_group('contacts')\n"
      "c['i'] = np.zeros(0, 'i4'); c['j'] = np.zeros(0, 'i4')\n"
      "c['normal_force'] = np.zeros(0); c['tangential_force'] = np.zeros((0, 3))\n"
      "h = f.create_group('history')\n"
      "h['time'] = np.arange(3.0); h['step'] = np.arange(3)\n";
  const std::string cmd = "/usr/bin/python3 -c \"" + script + "\" '" + file("py.h5") + "'";
  ASSERT_EQ(std::system(cmd.c_str()), 0);
  const ResultData r = tamp::read_result(file("py.h5"));
  EXPECT_EQ(r.version, "0.0.9");
  EXPECT_TRUE(r.config_text.empty());
  ASSERT_EQ(r.scalars.size(), 1u);
  EXPECT_EQ(r.scalars[0].first, "n_particles");
  EXPECT_EQ(r.scalars[0].second, 4.0);
  ASSERT_EQ(r.strings.size(), 1u);
  EXPECT_EQ(r.strings[0].second, "fixed");
  EXPECT_EQ(r.fraction, (std::vector<int32_t>{0, 1}));
  ASSERT_EQ(r.history.size(), 2u);
  EXPECT_EQ(r.history[0].first, "step");
  EXPECT_EQ(r.history[0].second, (std::vector<double>{0, 1, 2}));
}

}  // namespace
