// `tamp run`: one config from a mixture (or a packing file) to G0, with every measurement,
// written to the HDF5 contract file and summarised as one JSON object.
#pragma once
#include <nlohmann/json.hpp>
#include <string>

#include "runtime/config.hpp"

namespace tamp {

// Runs the whole protocol. Writes out_path (and its .xdmf) only when the run finishes; a failed
// run throws (std::runtime_error, one line) and leaves no output file.
nlohmann::json run_protocol(const Config& cfg, const std::string& out_path, int threads);

// Summary of a result file, as `tamp info` prints it.
nlohmann::json result_summary(const std::string& path);

}  // namespace tamp
