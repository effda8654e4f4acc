// Progress of a run on stderr.
#pragma once
#include <chrono>
#include <string>

namespace tamp {

// Progress on stderr: a rewritten line on a terminal, else one line every 30 s.
class Progress {
 public:
  explicit Progress(bool enabled);
  void update(const char* stage, long step, double unbalanced, double stress_error,
              double fraction_done);
  void done();
 private:
  bool enabled_, tty_;
  std::chrono::steady_clock::time_point start_, stage_start_, last_;
  std::string stage_;
};

}  // namespace tamp
