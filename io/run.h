// The `grainflow run` and `grainflow check` commands: a case in, results out.
//
// Output folder of a silo run:
//   summary.json    counts, time step, timings, the static state, discharge figures, the
//                   comparison with the paper's values
//   pressure.csv    time, left_1..left_N, right_1..right_N (Pa, window averages)
//   discharge.csv   time, bodies_in_silo, mass_in_silo, discharged_mass, mass_flow_rate
//   vtk/            particles_*.vtp, contacts_*.vtp, walls_*.vtp and series.pvd (ParaView)
//   pictures/       static pack, force chains, discharge snapshots, pressure plots
#pragma once

#include <cstdint>
#include <string>

namespace gf {

struct RunOptions {
  std::string case_path;
  std::string out_dir;  // default: runs/<case name>
  int threads = 0;      // 0: OpenMP's default
  bool quiet = false;
  bool pictures = true;  // cairo pictures and the matplotlib plots
  bool plots = true;     // run io/plot.py at the end
  // Also write every picture and plot as "svg" or "pdf" (vector, for papers) beside the PNG;
  // "png" alone by default.
  std::string picture_format = "png";
  // Checkpoints (silo runs; io/checkpoint.h): DIR/checkpoint.bin is written on SIGINT/SIGTERM
  // (exit 130/143) and every checkpoint_every s of wall-clock (< 0: the case's
  // output.checkpoint_interval; 0: only on a signal), and removed when the run completes.
  std::string resume_dir;              // continue the run whose output folder this is
  double checkpoint_every = -1.0;      // s of wall-clock
  std::uint64_t stop_after_steps = 0;  // testing: checkpoint and stop (exit 3) at the first
                                       // chunk boundary at or after this step count; 0: never
};

// Runs a case, or resumes one; returns the process exit code (0 ok, 1 run failed, 2 bad case or
// refused checkpoint, 3 stopped by stop_after_steps, 130/143 interrupted by SIGINT/SIGTERM).
int run_case(const RunOptions& options);

// Validates a case and prints what it derives; returns the exit code.
int check_case(const std::string& case_path);

// Redraws the plots of a finished run (io/plot.py); returns the exit code.
int plot_run(const std::string& out_dir, const std::string& extra_format = "png");

}  // namespace gf
