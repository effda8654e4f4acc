#include "runtime/analysis/run_table.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <stdexcept>

#include "runtime/io/result_io.hpp"

namespace tamp {
namespace {

namespace fs = std::filesystem;

[[noreturn]] void fail(const std::string& source, const std::string& problem) {
  throw std::runtime_error(source + ": " + problem);
}

std::string lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return std::tolower(c); });
  return s;
}

// A cell as a number: nullopt for the null spellings, an error for any other non-number.
std::optional<double> cell_number(const std::string& cell, const std::string& where) {
  const std::string t = lower(cell);
  if (t.empty() || t == "null" || t == "nan" || t == "none") return std::nullopt;
  if (t == "true") return 1.0;  // booleans as /results stores them
  if (t == "false") return 0.0;
  double v = 0.0;
  const char* end = cell.data() + cell.size();
  const auto [p, ec] = std::from_chars(cell.data(), end, v);
  if (ec != std::errc() || p != end) fail(where, "'" + cell + "' is not a number");
  if (!std::isfinite(v)) return std::nullopt;
  return v;
}

// Fills a row from a lookup of field -> value (nullopt: null or absent). Returns the reason
// when a required value is null, "" when the row is complete.
template <class Lookup>
std::string fill_row(RunRow& row, Lookup&& value, const std::string& where) {
  std::map<std::string, double> req;
  std::string nulls;
  for (const char* name : kRequiredFields) {
    const std::optional<double> v = value(name);
    if (v) req[name] = *v;
    else nulls += std::string(nulls.empty() ? "" : ", ") + name;
  }
  if (!nulls.empty()) return "null " + nulls;
  row.psr = req["psr"];
  row.fines_content = req["fines_content"];
  row.G0 = req["G0"];
  row.CN_m = req["CN_m"];
  row.void_ratio = req["void_ratio"];
  row.confining_stress = req["confining_stress"];
  row.shear_modulus_particle = req["shear_modulus_particle"];
  row.seed = value("seed");
  row.cu_coarse = value("Cu_coarse");
  row.cu_fines = value("Cu_fines");
  row.n_coarse = value("n_coarse");
  row.n_fines = value("n_fines");
  auto out_of_range = [&](const char* name, double v, const char* range) {
    std::ostringstream s;
    s << name << " = " << v << " is outside " << range;
    fail(where, s.str());
  };
  if (!(row.psr >= 1.0)) out_of_range("psr", row.psr, "[1, inf)");
  if (!(row.fines_content >= 0.0 && row.fines_content <= 1.0))
    out_of_range("fines_content", row.fines_content, "[0, 1]");
  if (!(row.confining_stress > 0.0)) out_of_range("confining_stress", row.confining_stress, "(0, inf) Pa");
  if (!(row.shear_modulus_particle > 0.0))
    out_of_range("shear_modulus_particle", row.shear_modulus_particle, "(0, inf) Pa");
  return "";
}

std::string read_text(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) fail(path, "cannot open");
  std::ostringstream s;
  s << f.rdbuf();
  return s.str();
}

void load_csv(const std::string& path, RunTable& t) {
  const CsvRecords csv = parse_csv(read_text(path), path);
  if (csv.records.empty()) fail(path, "empty file (no header row)");
  const std::vector<std::string>& header = csv.records[0];
  std::map<std::string, std::size_t> column;
  for (std::size_t c = 0; c < header.size(); ++c) column.emplace(header[c], c);
  for (const char* name : kRequiredFields)
    if (!column.count(name)) fail(path, std::string("no column '") + name + "'");
  std::size_t data_rows = 0;
  for (std::size_t r = 1; r < csv.records.size(); ++r) {
    const auto& rec = csv.records[r];
    const std::string where = path + ":" + std::to_string(csv.line_of[r]);
    if (rec.size() == 1 && rec[0].empty()) continue;  // blank line
    if (rec.size() != header.size())
      fail(where, std::to_string(rec.size()) + " fields, the header has " + std::to_string(header.size()));
    ++data_rows;
    RunRow row;
    row.source = where;
    auto value = [&](const std::string& name) -> std::optional<double> {
      const auto it = column.find(name);
      if (it == column.end()) return std::nullopt;
      return cell_number(rec[it->second], where + ": column " + name);
    };
    const std::string reason = fill_row(row, value, where);
    if (reason.empty()) t.rows.push_back(row);
    else t.skipped.push_back({where, reason});
  }
  if (data_rows == 0) fail(path, "no data rows");
}

void load_h5(const std::string& path, RunTable& t) {
  const ResultData r = read_result(path, false);
  std::map<std::string, double> attr(r.scalars.begin(), r.scalars.end());
  for (const char* name : kRequiredFields)
    if (!attr.count(name)) fail(path, std::string("/results has no attribute ") + name);
  RunRow row;
  row.source = path;
  auto value = [&](const std::string& name) -> std::optional<double> {
    const auto it = attr.find(name);
    if (it == attr.end() || !std::isfinite(it->second)) return std::nullopt;
    return it->second;
  };
  const std::string reason = fill_row(row, value, path);
  if (reason.empty()) t.rows.push_back(row);
  else t.skipped.push_back({path, reason});
}

bool has_extension(const fs::path& p, const char* ext) { return lower(p.extension().string()) == ext; }

}  // namespace

CsvRecords parse_csv(const std::string& text, const std::string& source) {
  CsvRecords out;
  std::vector<std::string> rec;
  std::string field;
  bool quoted = false, any = false;
  long line = 1, quote_line = 1;
  out.line_of.push_back(1);
  auto end_record = [&] {
    rec.push_back(field);
    out.records.push_back(rec);
    rec.clear(), field.clear(), any = false;
  };
  for (std::size_t i = 0; i < text.size(); ++i) {
    const char c = text[i];
    if (quoted) {
      if (c == '"' && i + 1 < text.size() && text[i + 1] == '"') field += '"', ++i;
      else if (c == '"') quoted = false;
      else {
        if (c == '\n') ++line;
        field += c;
      }
      continue;
    }
    if (c == '"') quoted = true, quote_line = line, any = true;
    else if (c == ',') rec.push_back(field), field.clear(), any = true;
    else if (c == '\r') continue;
    else if (c == '\n') {
      end_record();
      out.line_of.push_back(++line);
    } else field += c, any = true;
  }
  if (quoted) fail(source + ":" + std::to_string(quote_line), "unterminated quoted field");
  if (any || !rec.empty()) end_record();
  out.line_of.resize(out.records.size());
  return out;
}

RunTable load_runs(const std::vector<std::string>& inputs) {
  if (inputs.empty()) throw std::runtime_error("no results given (a directory, .h5 or .csv files)");
  RunTable t;
  for (const std::string& in : inputs) {
    const fs::path p(in);
    std::error_code ec;
    if (fs::is_directory(p, ec)) {
      if (fs::exists(p / "summary.csv")) {
        load_csv((p / "summary.csv").string(), t);
        continue;
      }
      std::vector<std::string> files;
      for (const auto& e : fs::directory_iterator(p))
        if (e.is_regular_file() && has_extension(e.path(), ".h5")) files.push_back(e.path().string());
      if (files.empty()) fail(in, "directory has neither summary.csv nor .h5 result files");
      std::sort(files.begin(), files.end());
      for (const auto& f : files) load_h5(f, t);
    } else if (!fs::exists(p, ec)) {
      fail(in, "no such file or directory");
    } else if (has_extension(p, ".csv")) {
      load_csv(in, t);
    } else if (has_extension(p, ".h5")) {
      load_h5(in, t);
    } else {
      fail(in, "not a directory, .h5 result file or .csv summary");
    }
  }
  return t;
}

}  // namespace tamp
