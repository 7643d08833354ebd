// Progress of a long run on stderr: one line redrawn in place on a terminal, a plain line every
// few seconds otherwise (CI logs stay short), nothing when quiet.
#pragma once

#include <chrono>
#include <string>

namespace gf {

struct ProgressState {
  std::string stage;          // fill, settle, discharge
  double time = 0.0;          // simulated s
  double stage_target = 0.0;  // simulated s by which the stage should end (upper bound)
  std::uint64_t bodies = 0;
  double steps_per_second = 0.0;
  double eta_seconds = -1.0;  // wall-clock, -1 unknown
  std::string detail;         // free text, e.g. "12000/23000 in"
};

class Progress {
 public:
  explicit Progress(bool quiet);
  ~Progress();
  void update(const ProgressState& state);  // rate-limited
  bool due() const;                         // the next update() would print
  void message(const std::string& line);    // a line of its own (keeps the progress line)
  void finish();                            // ends the in-place line

 private:
  bool quiet_, tty_;
  bool line_open_ = false;
  std::chrono::steady_clock::time_point last_;
  double interval_s_;
};

}  // namespace gf
