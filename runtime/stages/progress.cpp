#include "runtime/stages/progress.hpp"

#include <unistd.h>

#include <cstdio>

namespace tamp {

Progress::Progress(bool enabled)
    : enabled_(enabled), tty_(isatty(2) != 0), start_(std::chrono::steady_clock::now()),
      stage_start_(start_), last_(start_) {}

void Progress::update(const char* stage, long step, double unbalanced, double stress_error,
                      double fraction_done) {
  if (!enabled_) return;
  const auto now = std::chrono::steady_clock::now();
  if (stage_ != stage) {
    stage_ = stage;
    stage_start_ = now;
  }
  const double since = std::chrono::duration<double>(now - last_).count();
  if (since < (tty_ ? 0.5 : 30.0)) return;
  last_ = now;
  const double elapsed = std::chrono::duration<double>(now - start_).count();
  const double in_stage = std::chrono::duration<double>(now - stage_start_).count();
  char eta[32] = "?";
  if (fraction_done > 0.0 && fraction_done <= 1.0)
    std::snprintf(eta, sizeof eta, "%.0fs", in_stage * (1.0 - fraction_done) / fraction_done);
  std::fprintf(stderr, "%s%-9s step %9ld  unbalanced %.2e  stress error %.2e  elapsed %.0fs  "
               "stage eta %s%s",
               tty_ ? "\r" : "", stage, step, unbalanced, stress_error, elapsed, eta,
               tty_ ? "   " : "\n");
  std::fflush(stderr);
}

void Progress::done() {
  if (enabled_ && tty_) std::fprintf(stderr, "\n");
}

}  // namespace tamp
