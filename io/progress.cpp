#include "io/progress.h"

#include <unistd.h>

#include <fmt/format.h>
#include <cstdio>

namespace gf {

namespace {

std::string format_duration(double seconds) {
  if (seconds < 0) return "?";
  const auto s = static_cast<long>(seconds + 0.5);
  if (s >= 3600) return fmt::format("{}h{:02}m", s / 3600, (s % 3600) / 60);
  if (s >= 60) return fmt::format("{}m{:02}s", s / 60, s % 60);
  return fmt::format("{}s", s);
}

}  // namespace

Progress::Progress(bool quiet)
    : quiet_(quiet),
      tty_(isatty(fileno(stderr)) != 0),
      last_(std::chrono::steady_clock::now() - std::chrono::hours(1)),
      interval_s_(tty_ ? 0.2 : 5.0) {}

Progress::~Progress() {
  finish();
}

bool Progress::due() const {
  return !quiet_ &&
         std::chrono::duration<double>(std::chrono::steady_clock::now() - last_).count() >=
             interval_s_;
}

void Progress::update(const ProgressState& st) {
  if (!due()) return;
  const auto now = std::chrono::steady_clock::now();
  last_ = now;
  const std::string line = fmt::format(
      "{:<9} t = {:7.3f} s (stage ends by {:.1f} s)  bodies {:>7}  {:>7.0f} steps/s  "
      "stage done in at most {}{}{}",
      st.stage, st.time, st.stage_target, st.bodies, st.steps_per_second,
      format_duration(st.eta_seconds), st.detail.empty() ? "" : "  ", st.detail);
  if (tty_) {
    std::fprintf(stderr, "\r\033[K%s", line.c_str());
    line_open_ = true;
  } else {
    std::fprintf(stderr, "%s\n", line.c_str());
  }
  std::fflush(stderr);
}

void Progress::message(const std::string& line) {
  if (quiet_) return;
  if (line_open_) std::fprintf(stderr, "\r\033[K");
  std::fprintf(stderr, "%s\n", line.c_str());
  line_open_ = false;
  std::fflush(stderr);
}

void Progress::finish() {
  if (line_open_) std::fprintf(stderr, "\n");
  line_open_ = false;
}

}  // namespace gf
