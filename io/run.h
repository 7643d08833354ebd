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

#include <string>

namespace gf {

struct RunOptions {
  std::string case_path;
  std::string out_dir;  // default: runs/<case name>
  int threads = 0;      // 0: OpenMP's default
  bool quiet = false;
  bool pictures = true;  // cairo pictures and the matplotlib plots
  bool plots = true;     // run io/plot.py at the end
};

// Runs a case; returns the process exit code (0 ok, 1 run failed, 2 bad case).
int run_case(const RunOptions& options);

// Validates a case and prints what it derives; returns the exit code.
int check_case(const std::string& case_path);

// Redraws the plots of a finished run (io/plot.py); returns the exit code.
int plot_run(const std::string& out_dir);

}  // namespace gf
