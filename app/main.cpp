// grainflow: the command line.
#include <cstdio>
#include <cstring>
#include <stdexcept>
#include <string>
#include <vector>

#include "bench/bench.h"
#include "io/cli_numbers.h"
#include "io/run.h"
#include "io/summary_schema.h"

namespace {

constexpr const char* kUsage =
    R"(grainflow: 2D DEM of granular flow in silos (PFC2D-style linear contacts)

usage:
  grainflow run CASE.json [options]     run a case: fill, settle, discharge (or a plain run)
  grainflow run --resume OUTDIR [opts]  continue an interrupted run from its checkpoint
  grainflow check CASE.json             validate a case and print what it derives
  grainflow plot OUTDIR [--format svg|pdf]  redraw the plots of a finished run
  grainflow schema                      the keys of summary.json with units (Markdown)
  grainflow bench [NAME|CASE.json ...] [options]   benchmarks (see grainflow bench --help)
  grainflow --help | run --help

Errors in a case name the key, e.g. "materials.ball.kn: must be positive".
Exit codes: 0 ok, 1 the run failed, 2 bad input (or a refused checkpoint),
130/143 interrupted by SIGINT/SIGTERM (a checkpoint was written).
)";

constexpr const char* kRunUsage = R"(usage: grainflow run CASE.json [options]
       grainflow run --resume OUTDIR [options]

options:
  --out DIR        output folder (default: runs/<case name>)
  --threads N      OpenMP threads (default: all cores; results are identical at any count)
  --quiet          no progress on stderr
  --no-pictures    skip the cairo pictures and the matplotlib plots
  --no-plots       skip only the matplotlib plots (io/plot.py)
  --picture-format svg|pdf
                   also write every picture and plot as SVG or PDF (vector) beside its PNG
  --resume OUTDIR  continue the interrupted run whose output folder is OUTDIR, from
                   OUTDIR/checkpoint.bin (the case file is the one the run used; it must not
                   have changed); the results equal those of an uninterrupted run bit for bit
  --checkpoint-every SECONDS
                   write OUTDIR/checkpoint.bin every SECONDS of wall-clock (default: the case's
                   output.checkpoint_interval; 0: only on a signal)
  -h, --help       this text

The output folder holds summary.json, pressure.csv, discharge.csv, vtk/series.pvd (open it in
ParaView) and pictures/.

Checkpoints (silo runs): on Ctrl-C (SIGINT) or SIGTERM the run finishes its current few hundred
steps, writes OUTDIR/checkpoint.bin and the results so far (summary.json with "complete":
false and "stopped_at", pressure.csv, discharge.csv) and exits with 130 or 143; a second Ctrl-C
quits at once (the last checkpoint stays good: it is written to a temporary file and renamed). A completed run
removes its checkpoint; a new run in a folder that holds one moves it to checkpoint.bin.earlier.
A corrupt, truncated or foreign checkpoint, or one whose case file changed, is refused (exit 2).
)";

int fail(const char* message) {
  std::fprintf(stderr, "grainflow: %s\n(see grainflow --help)\n", message);
  return 2;
}

}  // namespace

int main(int argc, char** argv) {
  std::vector<std::string> args(argv + 1, argv + argc);
  if (args.empty() || args[0] == "-h" || args[0] == "--help" || args[0] == "help") {
    std::fputs(kUsage, stdout);
    return args.empty() ? 2 : 0;
  }
  const std::string command = args[0];
  if (command == "run") {
    gf::RunOptions options;
    for (std::size_t i = 1; i < args.size(); ++i) {
      const std::string& a = args[i];
      const bool takes_value = a == "--out" || a == "--threads" || a == "--picture-format" ||
                               a == "--resume" || a == "--checkpoint-every" ||
                               a == "--stop-after-steps";
      if (takes_value && i + 1 == args.size())
        return fail(("option " + a + " needs a value").c_str());
      if (a == "-h" || a == "--help") {
        std::fputs(kRunUsage, stdout);
        return 0;
      } else if (a == "--out" && i + 1 < args.size()) {
        options.out_dir = args[++i];
      } else if (a == "--threads" && i + 1 < args.size()) {
        try {
          options.threads = static_cast<int>(gf::cli::whole_number(args[++i], a, 1, 4096));
        } catch (const std::exception& e) {
          return fail(e.what());
        }
      } else if (a == "--quiet") {
        options.quiet = true;
      } else if (a == "--no-pictures") {
        options.pictures = false;
      } else if (a == "--no-plots") {
        options.plots = false;
      } else if (a == "--picture-format" && i + 1 < args.size()) {
        options.picture_format = args[++i];
        if (options.picture_format != "png" && options.picture_format != "svg" &&
            options.picture_format != "pdf")
          return fail("--picture-format takes png, svg or pdf");
      } else if (a == "--resume" && i + 1 < args.size()) {
        options.resume_dir = args[++i];
      } else if (a == "--checkpoint-every" && i + 1 < args.size()) {
        try {
          options.checkpoint_every =
              gf::cli::real_number(args[++i], "--checkpoint-every (seconds)");
        } catch (const std::exception& e) {
          return fail(e.what());
        }
        if (!(options.checkpoint_every >= 0)) return fail("--checkpoint-every must be >= 0");
      } else if (a == "--stop-after-steps" && i + 1 < args.size()) {
        // Testing aid (not in --help): checkpoint and stop, exit 3, once this many steps are done.
        try {
          options.stop_after_steps =
              static_cast<std::uint64_t>(gf::cli::whole_number(args[++i], a, 0));
        } catch (const std::exception& e) {
          return fail(e.what());
        }
      } else if (!a.empty() && a[0] == '-') {
        return fail(("unknown option " + a).c_str());
      } else if (options.case_path.empty()) {
        options.case_path = a;
      } else {
        return fail("run takes one case file");
      }
    }
    if (!options.resume_dir.empty()) {
      if (!options.case_path.empty())
        return fail("--resume takes the case from the checkpoint: give no case file");
      if (!options.out_dir.empty()) return fail("--resume writes into its own folder: no --out");
      return gf::run_case(options);
    }
    if (options.case_path.empty()) return fail("run needs a case file");
    return gf::run_case(options);
  }
  if (command == "check") {
    if (args.size() == 2 && (args[1] == "-h" || args[1] == "--help")) {
      std::puts(
          "usage: grainflow check CASE.json\n\nValidates the case and prints, per template, "
          "the body and pebble counts, area, mass and moment of inertia, the contact "
          "parameters per pair, and the critical and chosen time steps.");
      return 0;
    }
    if (args.size() != 2) return fail("check takes one case file");
    return gf::check_case(args[1]);
  }
  if (command == "plot") {
    if (args.size() == 2 && (args[1] == "-h" || args[1] == "--help")) {
      std::puts(
          "usage: grainflow plot OUTDIR [--format svg|pdf]\n\nRedraws the plots of a run "
          "(io/plot.py, matplotlib) into OUTDIR/pictures.");
      return 0;
    }
    if (args.size() == 4 && args[2] == "--format" &&
        (args[3] == "png" || args[3] == "svg" || args[3] == "pdf"))
      return gf::plot_run(args[1], args[3]);
    if (args.size() != 2) return fail("plot takes one output folder [--format png|svg|pdf]");
    return gf::plot_run(args[1]);
  }
  if (command == "schema") {
    // cases/summary_schema.md is this output.
    std::fputs(gf::summary_schema_markdown().c_str(), stdout);
    return 0;
  }
  if (command == "bench") {
    return gf::bench_main(std::vector<std::string>(args.begin() + 1, args.end()));
  }
  return fail(("unknown command " + command).c_str());
}
