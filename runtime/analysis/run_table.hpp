// Finished runs as rows for the analysis: read from a sweep directory (DIR/summary.csv, else
// DIR/*.h5), from result files (.h5, their /results attributes) or from a summary.csv.
// Units are those of the JSON summary of `tamp run` (SI).
#pragma once
#include <optional>
#include <string>
#include <vector>

namespace tamp {

struct RunRow {
  std::string source;            // "DIR/summary.csv:LINE" or the .h5 path
  double psr = 0;                // coarse / fines mean diameter
  double fines_content = 0;      // achieved fines mass fraction, 0..1
  double G0 = 0;                 // Pa
  double CN_m = 0;               // mechanical coordination number, Eq. (2)
  double void_ratio = 0;
  double confining_stress = 0;        // Pa
  double shear_modulus_particle = 0;  // Pa
  std::optional<double> seed;
  std::optional<double> cu_coarse, cu_fines;  // Cu of each fraction alone; absent when empty
  std::optional<double> n_coarse, n_fines;    // spheres in each fraction (weights of the Cu means)
};

// A row that was read but cannot enter the fit (a required value is null / NaN).
struct SkippedRun {
  std::string source, reason;
};

struct RunTable {
  std::vector<RunRow> rows;
  std::vector<SkippedRun> skipped;
};

// The summary fields a row must have, in the order error messages list them.
inline constexpr const char* kRequiredFields[] = {"psr",        "fines_content",   "G0",
                                                  "CN_m",       "void_ratio",      "confining_stress",
                                                  "shear_modulus_particle"};

// Each input is a directory, a .h5 result file or a .csv summary. Throws std::runtime_error with
// one line "SOURCE: problem" for a missing file, a directory with neither summary.csv nor .h5
// files, a missing column or attribute, text that is not a number, or a value out of range
// (psr < 1, FC outside [0, 1], confining stress or particle modulus <= 0). Empty, "null" or
// "nan" cells (NaN attributes) of a required field put the row in `skipped` instead.
RunTable load_runs(const std::vector<std::string>& inputs);

// Splits CSV text (RFC 4180: quoted fields, "" escapes, newlines inside quotes) into records;
// line_of[k] is the 1-based line where record k starts. Throws std::runtime_error("SOURCE:LINE:
// unterminated quoted field") for a quote left open.
struct CsvRecords {
  std::vector<std::vector<std::string>> records;
  std::vector<long> line_of;
};
CsvRecords parse_csv(const std::string& text, const std::string& source);

}  // namespace tamp
