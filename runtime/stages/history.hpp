// The /history table of a run: one row per recorded step.
#pragma once
#include <string>
#include <vector>

#include "runtime/io/config.hpp"
#include "runtime/scene/scene.hpp"

namespace tamp {

// The protocol's stages as the table's `stage` column numbers them (the values are stored).
enum class StageKind { Relax = 0, Compress = 1, Probe = 2 };

// Columns of /history, one row per recorded step.
struct History {
  std::vector<std::string> names{"step",           "time",          "stage",
                                 "dt",             "stress_xx",     "stress_yy",
                                 "stress_zz",      "unbalanced_ratio", "kinetic_energy",
                                 "wall_xlo",       "wall_xhi",      "wall_ylo",
                                 "wall_yhi",       "wall_zlo",      "wall_zhi",
                                 "gamma"};
  std::vector<std::vector<double>> columns = std::vector<std::vector<double>>(16);
  long interval = OutputConfig{}.history_interval;  // steps between rows (output.history_interval)
  // Whether a stage records a row after its step number `steps` (counted from its start).
  bool due(long steps) const { return steps % interval == 0; }
  void record(const Scene& s, StageKind stage, double gamma);
};

}  // namespace tamp
