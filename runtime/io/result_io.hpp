// HDF5 result file (contract: DESIGN.md, "HDF5 result file"):
//   root attributes   tamp_version, git_commit, config (strings)
//   /results          scalar double attributes and string attributes (JSON-summary names, units)
//   /particles        x, y, z, radius (m, double), fraction (int32: 0 coarse, 1 fines);
//                     attributes box_lo, box_length (3 doubles, m: the box of x, y, z) and
//                     state ("prepared" or "probe_end")
//   /prepared         optional: x, y, z (m) of the prepared state; attributes box_lo, box_length
//   /contacts         i, j (int32), normal_force (N), tangential_force (N, n x 3)
//   /history          one 1-D double dataset per column, all the same length
//   /psd              optional 1-D double datasets (e.g. diameter, passing)
//   /xdmf/polyvertex  int32 0..n-1: explicit Polyvertex connectivity, only for ParaView
//   /xdmf/contacts    int32, n_contacts x 2: the contacts' line cells (ends i, j), for ParaView
//   /xdmf/contact_nodes  optional, double m x 3: the lines' nodes where a contact crosses a
//                     periodic cell's faces (/results string boundary "periodic", box stored):
//                     /particles, then the images of such contacts' j nearest i
// Next to PATH, write_result puts PATH with extension .xdmf: an XDMF 3 file with a grid of
// points over /particles and one of lines over /contacts.
#pragma once
#include <array>
#include <cstdint>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace tamp {

// The box a stored state belongs to, per axis: a periodic cell's lo and edge length, or the
// lower wall's position and the walls' gap. stored = false: not in the file (older files).
struct StateBox {
  bool stored = false;
  std::array<double, 3> lo{}, length{};  // m
};

struct ResultData {
  std::string version, git_commit, config_text;  // root attributes tamp_version, git_commit, config
  std::vector<std::pair<std::string, double>> scalars;               // /results numeric attributes
  std::vector<std::pair<std::string, std::string>> strings;          // /results string attributes
  std::vector<double> x, y, z, radius;                               // /particles, user order
  std::vector<int32_t> fraction;                                     // 0 coarse, 1 fines
  StateBox box;                                                      // of x, y, z
  std::string state;  // /particles attribute: "prepared" or "probe_end"; empty: not written
  std::vector<double> prepared_x, prepared_y, prepared_z;            // /prepared; empty: none
  StateBox prepared_box;
  std::vector<int32_t> ci, cj;                                       // /contacts/i, /contacts/j
  std::vector<double> normal_force;                                  // one per contact
  std::vector<double> tangential_force;                              // 3 per contact, row-major
  std::vector<std::pair<std::string, std::vector<double>>> history;  // /history columns
  std::vector<std::pair<std::string, std::vector<double>>> psd;      // /psd columns
};

// Writes PATH through PATH.tmp (flushed, closed, fsync'd, renamed), so a killed process never
// leaves a half-written PATH; likewise the .xdmf companion. Throws std::runtime_error
// ("PATH: problem") on inconsistent lengths, bad names or I/O failure, leaving no temp file.
void write_result(const std::string& path, const ResultData& r);

// Writes BYTES to PATH through TMP (written, fsync'd, renamed, directory synced): PATH is at
// every moment either its previous content or the new one. TMP empty: PATH.tmp; writers that
// may race on one PATH pass one unique to each. Throws "PATH: problem", leaving no TMP.
void write_file_atomically(const std::string& path, const std::string& bytes,
                           const std::string& tmp = "");
// The same for a file written as consecutive PARTS, without joining them in memory first.
void write_file_atomically(const std::string& path, const std::vector<std::string_view>& parts,
                           const std::string& tmp = "");

// Refuses, before any computation, an output PATH that could not be written: creates and
// removes a temporary file in PATH's directory. Throws "PATH: cannot create a file in DIR:
// <OS reason>" (missing directory, not a directory, no permission, read-only filesystem).
void check_can_write(const std::string& path);

// Reads a result file; with_arrays = false reads only the root and /results attributes.
// Throws std::runtime_error with one line "PATH: problem" (not HDF5, truncated or corrupted,
// missing group or dataset, inconsistent lengths); never prints HDF5's error stack.
// Orders names as written (creation order) where the file tracks it, else alphabetically.
ResultData read_result(const std::string& path, bool with_arrays = true);

}  // namespace tamp
