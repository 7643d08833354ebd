// grainflow bench rates: the error of multi-rate integration on the full clump silo, measured
// against the single-rate reference from the same start state.
//
// Whole runs (fill, settle, discharge) cannot be compared for this: a pack is chaotic, and two
// fills of the reduced clump silo differ in their static wall pressures by far more than the
// error sought (bench/RESULTS.md, section 5). So both schemes start from the same bits (the settled
// paper_clump pack, outlet closed or just opened) and run the same window of simulated time:
//   single-rate   every body at the dust's sub-step h (the reference)
//   perturbed     the same, with one grain moved by 1 nm: the spread chaos alone gives the window
//   multi-rate    the case's scheme (grains at the case's step; the dust on N sub-steps, or on
//                 N coarse sub-steps of M inner ones for its stiffest contacts: "N x M")
//   spread        optionally the first scheme again with other grains moved by 1 nm: the chaos
//                 spread among runs of one scheme, cheap enough for a long window
// and the mean normal pressure on every wall section over the window, the bodies discharged (with
// the outlet open; also over the window's second half, the steadier flow after the outlet's
// opening) and the wall-clock are compared.
#include "bench/rate_error.h"

#include <omp.h>

#include <fmt/format.h>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "engine/integrate.h"
#include "engine/step.h"

namespace gf {

namespace {

struct WindowResult {
  std::vector<double> pressure;  // Pa (N/m per m of wall), mean normal pressure per wall
  std::uint64_t steps = 0;
  std::size_t discharged = 0;    // bodies below the outlet or removed under it
  double discharged_mass = 0.0;  // kg/m
  double half_mass = 0.0;        // kg/m discharged by the window's middle
  double seconds = 0.0;          // wall-clock
  std::uint64_t overruns = 0;
};

std::size_t find_wall(const World& w, const std::string& name) {
  for (std::size_t k = 0; k < w.walls.size(); ++k)
    if (w.walls.name[k] == name) return k;
  throw std::invalid_argument("bench rates: the start state has no wall named " + name);
}

// Bodies that fell this far below the outlet are removed (as the silo run does), so that the
// window needs no larger domain; they count as discharged.
constexpr double kRemoveBelow = 0.1;  // m

// single_rate: every body at step h; otherwise the scheme's sub-step counts.
WindowResult run_window(World world, double window, bool single_rate, double h,
                        SubstepScheme scheme = {}) {
  if (single_rate) {
    world.settings.dt = h;
    restore_end_velocities(world);  // the partners' end velocities, which single rate carries on
    world.rates.config.active = false;
  } else {
    world.rates.config.requested_substeps = scheme.substeps;
    configure_fast_levels(world, scheme.inner_substeps);
  }
  world.list_state.rebuild_needed = true;
  world.list_state.accumulation_ready = false;
  const double outlet_y = world.walls.y0[find_wall(world, "outlet_plate")];
  const std::size_t walls = world.walls.size();
  std::vector<double> normal_impulse(walls, 0.0);  // N s/m
  WindowResult r;
  const auto steps = static_cast<std::uint64_t>(std::llround(window / world.settings.dt));
  std::vector<std::uint8_t> remove;
  // Adds the bodies still in the domain below the outlet to count and mass (kg/m).
  auto add_below_outlet = [&](std::size_t& count, double& mass) {
    for (std::size_t b = 0; b < world.bodies.size(); ++b)
      if (world.bodies.y[b] < outlet_y) {
        ++count;
        mass += world.bodies.mass[b];
      }
  };
  const auto t0 = std::chrono::steady_clock::now();
  for (std::uint64_t s = 0; s < steps; ++s) {
    if (s == steps / 2) {  // the mass out by the middle: removed, and still under the outlet
      std::size_t count = 0;
      r.half_mass = r.discharged_mass;
      add_below_outlet(count, r.half_mass);
    }
    step(world);
    for (std::size_t k = 0; k < walls; ++k) {
      const double tx = world.walls.x1[k] - world.walls.x0[k],
                   ty = world.walls.y1[k] - world.walls.y0[k];
      const double length = std::hypot(tx, ty);
      // The force the wall receives, along its unit normal (-ty, tx) / length.
      normal_impulse[k] +=
          (-ty * world.walls.force_x[k] + tx * world.walls.force_y[k]) / length * world.settings.dt;
    }
    if (s % 5 == 4) {
      remove.assign(world.bodies.size(), 0);
      bool any = false;
      for (std::size_t b = 0; b < world.bodies.size(); ++b)
        if (world.bodies.y[b] < outlet_y - kRemoveBelow) {
          remove[b] = 1;
          any = true;
          ++r.discharged;
          r.discharged_mass += world.bodies.mass[b];
        }
      if (any) remove_bodies(world, remove);
    }
  }
  r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  add_below_outlet(r.discharged, r.discharged_mass);
  const double elapsed = static_cast<double>(steps) * world.settings.dt;
  for (std::size_t k = 0; k < walls; ++k) {
    const double length =
        std::hypot(world.walls.x1[k] - world.walls.x0[k], world.walls.y1[k] - world.walls.y0[k]);
    r.pressure.push_back(std::abs(normal_impulse[k]) / elapsed / length);
  }
  r.steps = steps;
  r.overruns = world.conditions.skin_overruns;
  return r;
}

double relative(double value, double reference) {
  return reference != 0.0 ? (value - reference) / reference : 0.0;
}

// A copy of `start` with the `rank`-th grain nearest the middle of the pack (0.45 m up the axis)
// moved by 1 nm along x: far below any contact's overlap.
World perturbed_copy(const World& start, std::size_t rank) {
  World copy = start;
  std::vector<std::pair<double, std::size_t>> by_distance;
  for (std::size_t b = 0; b < copy.bodies.size(); ++b) {
    if (copy.rates.config.template_fast[copy.bodies.template_id[b]]) continue;
    by_distance.emplace_back(std::hypot(copy.bodies.x[b], copy.bodies.y[b] - 0.45), b);
  }
  std::partial_sort(by_distance.begin(),
                    by_distance.begin() + static_cast<std::ptrdiff_t>(rank + 1), by_distance.end());
  copy.bodies.x[by_distance[rank].second] += 1e-9;
  return copy;
}

}  // namespace

int rate_error_main(const World& settled, double window, bool open_outlet,
                    std::vector<SubstepScheme> schemes, SpreadRuns spread) {
  if (!settled.rates.config.active) {
    std::fprintf(stderr, "grainflow bench rates: the start state is not multi-rate\n");
    return 2;
  }
  if (schemes.empty()) {  // the case's, and one level if it nests
    schemes.push_back({settled.rates.config.substeps, settled.rates.config.inner_substeps});
    if (settled.rates.config.inner_substeps > 1) {
      World one_level = settled;
      configure_fast_levels(one_level, 1);
      schemes.push_back({one_level.rates.config.substeps, 1});
    }
  }
  World start = settled;
  if (open_outlet) deactivate_wall(start, find_wall(start, "outlet_plate"));

  // The reference step: the case's finest sub-step.
  const double h =
      start.settings.dt / (start.rates.config.substeps * start.rates.config.inner_substeps);
  std::printf("grainflow bench rates | %d threads | window %.3g s | outlet %s | %zu bodies\n",
              omp_get_max_threads(), window, open_outlet ? "open" : "closed", start.bodies.size());
  std::printf(
      "  reference: single-rate at %.4g s (the case's finest dust sub-step, %.3g x the dust's "
      "limit); multi-rate: grains at %.4g s, the dust at that / N (N x M: / N for dust on "
      "grains, / (N M) for dust against dust and walls)\n",
      h, h / start.rates.config.fast_critical_dt, start.settings.dt);
  std::fflush(stdout);
  const WindowResult reference = run_window(start, window, true, h);
  std::printf("  single-rate: %llu steps in %.1f s\n",
              static_cast<unsigned long long>(reference.steps), reference.seconds);
  std::fflush(stdout);
  WindowResult noise;
  if (spread.reference_spread) {
    noise = run_window(perturbed_copy(start, 0), window, true, h);
    std::printf("  single-rate, perturbed: %llu steps in %.1f s\n",
                static_cast<unsigned long long>(noise.steps), noise.seconds);
    std::fflush(stdout);
  }
  std::vector<WindowResult> multi;
  auto label = [](const SubstepScheme& m) {
    return m.inner_substeps > 1 ? fmt::format("{} x {}", m.substeps, m.inner_substeps)
                                : fmt::format("{}", m.substeps);
  };
  for (const SubstepScheme& m : schemes) {
    multi.push_back(run_window(start, window, false, h, m));
    std::printf(
        "  multi-rate N = %s (finest dust sub-step %.3g x its limit): %llu steps in %.1f s "
        "(%.1fx faster; skin overruns %llu)\n",
        label(m).c_str(),
        start.settings.dt / (m.substeps * m.inner_substeps) / start.rates.config.fast_critical_dt,
        static_cast<unsigned long long>(multi.back().steps), multi.back().seconds,
        reference.seconds / multi.back().seconds,
        static_cast<unsigned long long>(multi.back().overruns));
    std::fflush(stdout);
  }
  std::vector<WindowResult> spread_runs;
  for (int i = 0; i < spread.multi_spread; ++i) {
    spread_runs.push_back(run_window(perturbed_copy(start, static_cast<std::size_t>(i)), window,
                                     false, h, schemes[0]));
    std::printf("  multi-rate N = %s, grain %d of the middle moved by 1 nm: %.1f s\n",
                label(schemes[0]).c_str(), i + 1, spread_runs.back().seconds);
    std::fflush(stdout);
  }

  std::printf("\nmean normal pressure over the window (Pa), and relative to single-rate (%%)\n");
  std::printf("%-14s %10s %9s", "wall", "single", spread.reference_spread ? "perturbed" : "");
  for (const SubstepScheme& m : schemes)
    std::printf("   N = %-6s %4s", label(m).c_str(), "");
  std::printf("\n");
  for (std::size_t k = 0; k < start.walls.size(); ++k) {
    if (reference.pressure[k] == 0.0) continue;
    std::printf("%-14s %10.1f", start.walls.name[k].c_str(), reference.pressure[k]);
    if (spread.reference_spread)
      std::printf(" %+8.2f%%", 100 * relative(noise.pressure[k], reference.pressure[k]));
    else
      std::printf(" %9s", "");
    for (const WindowResult& m : multi)
      std::printf(" %10.1f %+7.2f%%", m.pressure[k],
                  100 * relative(m.pressure[k], reference.pressure[k]));
    std::printf("\n");
  }
  // The paper's monitor points 1, 3, 5, 7 (mean of the two walls' sections, as the runs report).
  std::printf(
      "\nmonitor points 1, 3, 5, 7 (mean of the left and right sections), relative to "
      "single-rate:\n");
  auto point_error = [&](const WindowResult& w, int point) {
    const std::size_t l = find_wall(start, "left_" + std::to_string(point));
    const std::size_t r = find_wall(start, "right_" + std::to_string(point));
    return relative(w.pressure[l] + w.pressure[r], reference.pressure[l] + reference.pressure[r]);
  };
  auto report = [&](const char* what, const WindowResult& w) {
    double worst = 0.0;
    std::printf("  %-26s", what);
    for (int point : {1, 3, 5, 7}) {
      const double e = point_error(w, point);
      worst = std::max(worst, std::abs(e));
      std::printf(" %+7.3f%%", 100 * e);
    }
    std::printf("   largest %.3f %%", 100 * worst);
    if (open_outlet)
      std::printf("; discharged %zu bodies, %.4f kg/m (%+.2f %%), second half %.4f kg/m (%+.2f %%)",
                  w.discharged, w.discharged_mass,
                  100 * relative(w.discharged_mass, reference.discharged_mass),
                  w.discharged_mass - w.half_mass,
                  100 * relative(w.discharged_mass - w.half_mass,
                                 reference.discharged_mass - reference.half_mass));
    std::printf("\n");
  };
  if (open_outlet)
    std::printf("  single-rate discharged %zu bodies, %.4f kg/m (%.4f kg/m in the second half)\n",
                reference.discharged, reference.discharged_mass,
                reference.discharged_mass - reference.half_mass);
  if (spread.reference_spread) report("perturbed single-rate", noise);
  for (std::size_t i = 0; i < multi.size(); ++i)
    report(fmt::format("multi-rate N = {}", label(schemes[i])).c_str(), multi[i]);
  for (std::size_t i = 0; i < spread_runs.size(); ++i)
    report(fmt::format("N = {}, moved grain {}", label(schemes[0]), i + 1).c_str(), spread_runs[i]);
  return 0;
}

}  // namespace gf
