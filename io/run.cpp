#include "io/run.h"

#include <omp.h>

#include <fmt/format.h>
#include <sys/wait.h>
#include <unistd.h>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <numeric>
#include <optional>

#include "core/timestep.h"
#include "engine/scenario.h"
#include "io/case.h"
#include "io/checkpoint.h"
#include "io/pictures.h"
#include "io/progress.h"
#include "io/summary_schema.h"
#include "io/vtk.h"

#ifndef GRAINFLOW_SOURCE_DIR
#define GRAINFLOW_SOURCE_DIR "."
#endif

namespace gf {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

constexpr int kExitStopped = 3;

// Ends a progress line left on a terminal (io/progress.h draws it with \r) before a message.
const char* progress_line_break() {
  return isatty(fileno(stderr)) ? "\n" : "";
}  // --stop-after-steps: stopped with a checkpoint

void write_text_atomically(const fs::path& path, const std::string& text) {
  const fs::path tmp = path.string() + ".tmp";
  {
    std::ofstream out(tmp, std::ios::binary);
    if (!out) throw std::runtime_error("cannot write " + tmp.string());
    out << text;
    if (!out) throw std::runtime_error("error writing " + tmp.string());
  }
  fs::rename(tmp, path);
}

std::string pressure_csv(const SiloResults& r) {
  std::string s = "time";
  const std::size_t n = r.pressure.empty() ? 0 : r.pressure.front().left.size();
  for (std::size_t k = 1; k <= n; ++k)
    s += fmt::format(",left_{}", k);
  for (std::size_t k = 1; k <= n; ++k)
    s += fmt::format(",right_{}", k);
  s += '\n';
  for (const PressureRow& row : r.pressure) {
    s += fmt::format("{:.6f}", row.time);
    for (double p : row.left)
      s += fmt::format(",{:.6g}", p);
    for (double p : row.right)
      s += fmt::format(",{:.6g}", p);
    s += '\n';
  }
  return s;
}

std::string discharge_csv(const SiloResults& r) {
  std::string s = "time,bodies_in_silo,mass_in_silo,discharged_mass,mass_flow_rate\n";
  for (const DischargeRow& row : r.discharge)
    s += fmt::format("{:.6f},{},{:.6g},{:.6g},{:.6g}\n", row.time, row.bodies_in_silo,
                     row.mass_in_silo, row.discharged_mass, row.mass_flow_rate);
  return s;
}

// The walls' load through the run (engine/measure.h, WallLoad).
std::string wall_load_csv(const SiloResults& r) {
  std::string s =
      "time,weight,cylinder_share,hopper_share,outlet_share,mobilised_friction,"
      "shear_to_normal,sliding_share,cylinder_contacts\n";
  for (const WallLoadRow& row : r.wall_load) {
    const WallLoad& w = row.load;
    s += fmt::format("{:.6f},{:.6g},{:.6g},{:.6g},{:.6g},{:.6g},{:.6g},{:.6g},{}\n", row.time,
                     w.weight, w.cylinder_share(), w.hopper_share(), w.outlet_share(),
                     w.mobilised_friction(), w.shear_to_normal(), w.sliding_share(), w.contacts);
  }
  return s;
}

json wall_load_json(const WallLoad& w) {
  return {{"weight", w.weight},
          {"cylinder_share", w.cylinder_share()},
          {"hopper_share", w.hopper_share()},
          {"outlet_share", w.outlet_share()},
          {"mobilised_friction", w.mobilised_friction()},
          {"shear_to_normal", w.shear_to_normal()},
          {"sliding_share", w.sliding_share()},
          {"cylinder_contacts", w.contacts}};
}

// Monitor point k = section k, the mean of the left and right walls.
double monitor(const std::vector<double>& left, const std::vector<double>& right, int k) {
  return 0.5 * (left[static_cast<std::size_t>(k - 1)] + right[static_cast<std::size_t>(k - 1)]);
}

// The peaks' averaging windows (s) and the one the comparison with Table 3 uses.
constexpr double kPeakWindows[] = {0.01, 0.05, 0.1};
constexpr std::size_t kComparisonWindow = 0;

std::vector<int> peak_window_rows(double pressure_interval) {
  std::vector<int> rows;
  for (const double w : kPeakWindows)
    rows.push_back(std::max(1, static_cast<int>(std::lround(w / pressure_interval))));
  return rows;
}
std::string window_label(std::size_t w) {
  return fmt::format("{:.0f}ms", kPeakWindows[w] * 1e3);
}
std::string peak_key(std::size_t w) {
  return w == kComparisonWindow ? "peak_discharge" : "peak_discharge_" + window_label(w);
}

// The mass flow between 20 % and 80 % of the discharged mass (kg/s per m), from the discharge
// samples: the steady part of the discharge, without the start and the slow end.
double steady_flow_rate(const SiloResults& r) {
  if (r.discharge.empty()) return 0.0;
  const double total = r.discharge.back().discharged_mass;
  const DischargeRow* lo = nullptr;
  const DischargeRow* hi = nullptr;
  for (const DischargeRow& row : r.discharge) {
    if (!lo && row.discharged_mass >= 0.2 * total) lo = &row;
    if (!hi && row.discharged_mass >= 0.8 * total) hi = &row;
  }
  if (!lo || !hi || !(hi->time > lo->time)) return 0.0;
  return (hi->discharged_mass - lo->discharged_mass) / (hi->time - lo->time);
}

// The largest mean of monitor point k over `rows` consecutive pressure rows after the opening.
double peak_after_opening(const SiloResults& r, int k, double open, int rows) {
  double best = 0.0, sum = 0.0;
  std::size_t first = 0, count = 0;
  for (std::size_t i = 0; i < r.pressure.size(); ++i) {
    if (r.pressure[i].time <= open) {
      first = i + 1;
      continue;
    }
    sum += monitor(r.pressure[i].left, r.pressure[i].right, k);
    if (++count > static_cast<std::size_t>(rows)) {
      sum -= monitor(r.pressure[first].left, r.pressure[first].right, k);
      ++first;
      --count;
    }
    if (count == static_cast<std::size_t>(rows)) best = std::max(best, sum / rows);
  }
  return best;
}

json comparison(double ours, std::optional<double> paper) {
  json j = {{"ours", ours}};
  if (paper) {
    j["paper"] = *paper;
    j["deviation"] = *paper != 0.0 ? (ours - *paper) / *paper : 0.0;
  }
  return j;
}

json make_summary(const CaseDef& def, const World& world, const SiloScenario& scenario,
                  double wall_seconds, int threads, const StepProfile& profile) {
  const SiloResults& r = scenario.results();
  const SiloLayout& layout = scenario.layout();
  const StaticState& st = r.static_state;
  json j;
  j["case"] = def.name;
  j["threads"] = threads;
  j["time_step"] = world.settings.dt;
  j["critical_time_step"] = world.scene.critical_dt;
  j["critical_time_step_limited_by"] = world.scene.critical_dt_limit;
  if (world.rates.config.active)
    j["multi_rate"] = {{"substeps", world.rates.config.substeps},
                       {"sub_step", world.settings.dt / world.rates.config.substeps},
                       {"inner_substeps", world.rates.config.inner_substeps},
                       {"inner_sub_step", world.settings.dt / (world.rates.config.substeps *
                                                               world.rates.config.inner_substeps)},
                       {"coarse_critical_time_step", world.rates.config.inner_substeps > 1
                                                         ? world.rates.config.coarse_critical_dt
                                                         : world.rates.config.fast_critical_dt},
                       {"slow_critical_time_step", world.rates.config.slow_critical_dt},
                       {"slow_limited_by", world.rates.config.slow_limit},
                       {"fast_critical_time_step", world.rates.config.fast_critical_dt},
                       {"fast_limited_by", world.rates.config.fast_limit}};
  j["steps"] = world.progress.step_count;
  j["simulated_time"] = world.progress.time;
  j["wall_clock_seconds"] = wall_seconds;
  j["steps_per_second"] =
      wall_seconds > 0 ? static_cast<double>(world.progress.step_count) / wall_seconds : 0.0;
  j["pair_list_rebuilds"] = profile.rebuilds;
  // Multi-rate: rebuilds of the fast pairs alone (broadphase/fast_pairs.h), counted since this
  // process started (a resumed run counts from the resume).
  j["fast_pair_rebuilds"] = world.stats.fast_rebuild_count;
  json stages;
  for (int s = 0; s < static_cast<int>(Stage::count); ++s)
    stages[stage_name(static_cast<Stage>(s))] = profile.seconds[static_cast<std::size_t>(s)];
  j["stage_seconds"] = stages;
  j["outlet_width"] = def.silo->outlet_width;
  j["outlet_y"] = layout.outlet_y;

  json counts = json::object();
  std::uint64_t filled_total = 0;
  double filled_mass = 0.0;
  for (std::size_t t = 0; t < r.template_names.size(); ++t) {
    counts[r.template_names[t]] = {{"count", r.filled_count[t]},
                                   {"mass", r.filled_mass[t]},
                                   {"label", world.templates[t].label}};
    filled_total += r.filled_count[t];
    filled_mass += r.filled_mass[t];
  }
  j["filled"] = {{"per_template", counts}, {"count", filled_total}, {"mass", filled_mass}};
  j["fill_end_time"] = r.fill_end_time;
  j["settle_end_time"] = r.settle_end_time;
  j["settle_converged"] = r.settle_converged;

  json circles = json::array();
  for (const CircleMeasurement& c : st.circles)
    circles.push_back(
        {{"centre", {c.centre_x, c.centre_y}},
         {"radius", c.radius},
         {"bodies", c.bodies},
         {"porosity_2d", c.porosity_2d},
         {"porosity_3d", porosity_3d_from_2d(c.porosity_2d, def.output.relative_compaction)},
         {"coordination", c.coordination},
         {"coordination_without_rattlers", c.coordination_without_rattlers},
         {"rattlers", c.rattlers}});
  json static_state = {{"time", st.time},
                       {"storage_height", st.storage_height},
                       {"bodies_total", st.bodies_total},
                       {"bodies_in_silo", st.bodies_in_silo},
                       {"circles", circles},
                       {"porosity_2d", st.mean_porosity_2d},
                       {"porosity_3d", st.mean_porosity_3d},
                       {"relative_compaction", def.output.relative_compaction},
                       {"coordination", st.mean_coordination},
                       {"coordination_without_rattlers", st.mean_coordination_without_rattlers},
                       {"coordination_global", st.global_coordination},
                       {"contacts",
                        {{"total", st.contacts.total()},
                         {"particle_particle", st.contacts.particle_particle},
                         {"particle_wall", st.contacts.particle_wall},
                         {"body_pairs", st.contacts.body_pairs}}},
                       {"bulk_density", st.bulk_density},
                       {"wall_load", wall_load_json(st.wall_load)}};
  j["static"] = static_state;

  // Static profile and Janssen's curve for a slot with the measured bulk density, K fitted with
  // the nominal wall friction and with the friction the walls mobilised at the opening.
  const int sections = static_cast<int>(layout.left_sections.size());
  const StaticProfile static_p = static_profile(st, layout);
  auto janssen_json = [&](double mu) {
    const JanssenFit fit = fit_static_janssen(static_p, st, layout, world.settings.gravity.y(), mu);
    if (!fit.valid) return json();
    std::vector<double> curve_h, curve_p;
    for (int i = 0; i <= 50; ++i) {
      const double h = st.storage_height * i / 50.0;
      curve_h.push_back(h);
      curve_p.push_back(janssen_pressure(st.storage_height - h, fit.unit_weight, fit.half_width, mu,
                                         fit.lateral_ratio));
    }
    return json{
        {"K", fit.lateral_ratio},       {"unit_weight", fit.unit_weight}, {"wall_friction", mu},
        {"half_width", fit.half_width}, {"p_infinity", fit.p_infinity()}, {"height", curve_h},
        {"pressure", curve_p}};
  };
  j["static_pressure"] = {{"section_centre_height", static_p.height},
                          {"pressure", static_p.pressure},
                          {"janssen", janssen_json(case_wall_friction(world, def))},
                          {"janssen_mobilised", janssen_json(st.wall_load.shear_to_normal())}};

  // Discharge.
  const double open = r.discharge_start_time;
  const double discharge_time = r.last_exit_time > open ? r.last_exit_time - open : 0.0;
  const double initial = r.discharged_mass + r.residual_mass;
  j["discharge_start_time"] = open;
  j["discharge"] = {
      {"discharge_time", discharge_time},
      {"end_reason", r.discharge_end_reason},
      {"time_to_95_percent", r.time_to_95_percent},
      {"discharged_count", r.discharged_count},
      {"discharged_mass", r.discharged_mass},
      {"residual_count", r.residual_count},
      {"residual_mass", r.residual_mass},
      {"residual_mass_fraction", initial > 0 ? r.residual_mass / initial : 0.0},
      {"lost_count", r.lost_count},
      {"mean_flow_rate", discharge_time > 0 ? r.discharged_mass / discharge_time : 0.0},
      {"steady_flow_rate", steady_flow_rate(r)}};

  // Monitor points: the static pressure just before the opening and the peaks after it, the
  // largest running mean of the monitor series over each averaging window (a whole number of
  // output.pressure_interval rows: 10, 50 and 100 ms at the default 10 ms).
  json points = json::object();
  const std::vector<int> window_rows = peak_window_rows(def.output.pressure_interval);
  std::vector<std::vector<double>> peak(window_rows.size());  // [window][section]
  for (std::size_t w = 0; w < window_rows.size(); ++w)
    for (int k = 1; k <= sections; ++k)
      peak[w].push_back(peak_after_opening(r, k, open, window_rows[w]));
  for (int k = 1; k <= sections; ++k) {
    json point = {
        {"height", layout.section_centre(k)},
        {"static",
         st.pressure_left.empty() ? 0.0 : monitor(st.pressure_left, st.pressure_right, k)}};
    for (std::size_t w = 0; w < window_rows.size(); ++w)
      point[peak_key(w)] = peak[w][static_cast<std::size_t>(k - 1)];
    points[std::to_string(k)] = point;
  }
  j["monitor_points"] = points;
  j["force_chain"] = {{"time_after_opening", def.output.force_chain_time},
                      {"recorded", r.force_chain_recorded},
                      {"contacts", r.contacts_at_force_chain_time.total()},
                      {"particle_particle", r.contacts_at_force_chain_time.particle_particle},
                      {"particle_wall", r.contacts_at_force_chain_time.particle_wall},
                      {"bodies", r.bodies_at_force_chain_time}};
  j["checks"] = {{"kinematic_warnings", r.kinematic_warnings},
                 {"max_speed", r.max_speed_seen},
                 {"lost_bodies", r.lost_count},
                 {"overflow_contacts", world.conditions.overflow_contacts},
                 {"skin_overruns", world.conditions.skin_overruns}};

  // The paper's values beside ours, for a case that lists them.
  const PaperValues& pv = def.paper;
  const bool has_paper = pv.storage_height || pv.discharge_time || pv.porosity_3d ||
                         pv.coordination_number || pv.contacts_at_force_chain_time ||
                         !pv.peak_pressure.empty() || !pv.peak_pressure_test.empty();
  json units = json::object();
  for (const SummaryKey& key : summary_keys())
    if (key.path != "units.*") units[std::string(key.path)] = std::string(key.unit);
  j["units"] = units;
  if (!has_paper) return j;
  json paper;
  paper["storage_height"] = comparison(st.storage_height, pv.storage_height);
  paper["discharge_time"] = comparison(discharge_time, pv.discharge_time);
  paper["porosity_3d"] = comparison(st.mean_porosity_3d, pv.porosity_3d);
  paper["coordination_number"] = comparison(st.mean_coordination, pv.coordination_number);
  paper["contacts_at_force_chain_time"] = comparison(
      static_cast<double>(r.contacts_at_force_chain_time.total()), pv.contacts_at_force_chain_time);
  // Eq. 34 for each averaging window; the per-point table for the comparison's window.
  json peaks = json::object();
  for (std::size_t w = 0; w < window_rows.size(); ++w) {
    double eq34_test = 0.0, eq34_sim = 0.0;
    int n_test = 0, n_sim = 0;
    for (const auto& [k, value] : pv.peak_pressure_test) {
      if (k < 1 || k > sections) continue;
      const double ours = peak[w][static_cast<std::size_t>(k - 1)];
      if (w == kComparisonWindow) {
        peaks[std::to_string(k)]["ours"] = ours;
        peaks[std::to_string(k)]["test"] = value;
        peaks[std::to_string(k)]["deviation_from_test"] = (ours - value) / value;
      }
      eq34_test += std::abs(ours - value) / value;
      ++n_test;
    }
    for (const auto& [k, value] : pv.peak_pressure) {
      if (k < 1 || k > sections) continue;
      const double ours = peak[w][static_cast<std::size_t>(k - 1)];
      if (w == kComparisonWindow) {
        peaks[std::to_string(k)]["ours"] = ours;
        peaks[std::to_string(k)]["paper_simulation"] = value;
        peaks[std::to_string(k)]["deviation_from_paper_simulation"] = (ours - value) / value;
      }
      eq34_sim += std::abs(ours - value) / value;
      ++n_sim;
    }
    const std::string suffix = w == kComparisonWindow ? "" : "_" + window_label(w);
    if (n_test) paper["eq34_error_vs_test" + suffix] = eq34_test / n_test;
    if (n_sim) paper["eq34_error_vs_paper_simulation" + suffix] = eq34_sim / n_sim;
  }
  paper["peak_pressure"] = peaks;
  paper["peak_pressure_points_note"] = fmt::format(
      "Table 3's monitor points 1, 3, 5, 7 are taken as sections 1, 3, 5, 7 ({:.3g} m each, "
      "numbered from the hopper transition up); each is the mean of the left and right walls.",
      layout.section_length);
  json raw;
  for (const auto& [k, v] : pv.peak_pressure)
    raw["peak_pressure"][std::to_string(k)] = v;
  for (const auto& [k, v] : pv.peak_pressure_test)
    raw["peak_pressure_test"][std::to_string(k)] = v;
  paper["values"] = raw;
  j["paper"] = paper;
  return j;
}

std::string find_plot_script() {
  for (const fs::path& p :
       {fs::path(GRAINFLOW_SOURCE_DIR) / "io" / "plot.py", fs::path("io/plot.py")})
    if (fs::exists(p)) return p.string();
  return {};
}

// Snapshots for ParaView and pictures, written as the run passes their times.
class Outputs {
 public:
  Outputs(const RunOptions& options, const CaseDef& def, fs::path out)
      : options_(options),
        def_(def),
        out_(std::move(out)),
        pvd_((out_ / "vtk" / "series.pvd").string()) {
    fs::create_directories(out_ / "vtk");
    if (options_.pictures) fs::create_directories(out_ / "pictures");
  }

  void snapshot(const World& world) {
    const std::string stem = fmt::format("{:05}", index_++);
    const bool binary = def_.output.vtk_binary;
    write_particles_vtp(world, (out_ / "vtk" / ("particles_" + stem + ".vtp")).string(), binary);
    write_contacts_vtp(world, (out_ / "vtk" / ("contacts_" + stem + ".vtp")).string(), binary);
    std::vector<double> pressure(world.walls.size(), 0.0);
    for (std::size_t w = 0; w < world.walls.size(); ++w)
      if (world.walls.active[w]) pressure[w] = wall_normal_pressure(world, w);
    write_walls_vtp(world, (out_ / "vtk" / ("walls_" + stem + ".vtp")).string(), binary, pressure);
    pvd_.add(world.progress.time, "particles_" + stem + ".vtp", 0);
    pvd_.add(world.progress.time, "contacts_" + stem + ".vtp", 1);
    pvd_.add(world.progress.time, "walls_" + stem + ".vtp", 2);
    pvd_.write();
    snapshot_times_.push_back(world.progress.time);
  }

  // Checkpoints: the snapshots written so far, and taking them up again on a resume.
  const std::vector<double>& snapshot_times() const { return snapshot_times_; }
  void resume(const std::vector<double>& times) {
    for (const double time : times) {
      const std::string stem = fmt::format("{:05}", index_++);
      pvd_.add(time, "particles_" + stem + ".vtp", 0);
      pvd_.add(time, "contacts_" + stem + ".vtp", 1);
      pvd_.add(time, "walls_" + stem + ".vtp", 2);
    }
    snapshot_times_ = times;
    if (!times.empty()) pvd_.write();
  }

  void picture(const World& world, const std::string& name, const std::string& title, ColorBy by,
               bool force_chains = false, bool crop_to_pack = false) {
    if (!options_.pictures) return;
    PictureOptions po;
    po.title = title;
    po.width_px = 900;
    po.crop_to_pack = crop_to_pack;
    // PNG always (quick look, the README); a vector copy beside it when asked.
    for (const std::string& format : {std::string("png"), options_.picture_format}) {
      po.format = format;
      const std::string path = (out_ / "pictures" / (name + "." + format)).string();
      if (force_chains)
        draw_force_chains(world, path, po);
      else
        draw_pack(world, path, po, by);
      if (options_.picture_format == "png") break;
    }
  }

 private:
  const RunOptions& options_;
  const CaseDef& def_;
  fs::path out_;
  PvdCollection pvd_;
  int index_ = 0;
  std::vector<double> snapshot_times_;
};

int run_silo(const RunOptions& options, const CaseDef& def, const CaseIdentity& case_id,
             World& world, SiloLayout layout, const fs::path& out, const Checkpoint* resume) {
  Progress progress(options.quiet);
  const int threads = omp_get_max_threads();
  progress.message(fmt::format(
      "grainflow: case {} | {} threads | dt = {:.3g} s (critical {:.3g} s, set by the {}){} | "
      "outlet {:.4g} m | output {}",
      def.name, threads, world.settings.dt,
      world.rates.config.active ? world.rates.config.slow_critical_dt : world.scene.critical_dt,
      world.rates.config.active ? world.rates.config.slow_limit : world.scene.critical_dt_limit,
      world.rates.config.active
          ? (world.rates.config.inner_substeps > 1
                 ? fmt::format(", {} sub-steps of {:.3g} s for the {} ({} inner for the {})",
                               world.rates.config.substeps,
                               world.settings.dt / world.rates.config.substeps,
                               world.rates.config.coarse_limit, world.rates.config.inner_substeps,
                               world.rates.config.fast_limit)
                 : fmt::format(", {} sub-steps of {:.3g} s for the {}", world.rates.config.substeps,
                               world.settings.dt / world.rates.config.substeps,
                               world.rates.config.fast_limit))
          : std::string(),
      def.silo->outlet_width, out.string()));
  SiloScenario scenario(world, def, layout);
  Outputs outputs(options, def, out);
  StepProfile profile;
  const auto start = std::chrono::steady_clock::now();
  double wall_before = 0.0;  // wall-clock of the sessions before a resume
  auto elapsed = [&] {
    return wall_before +
           std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  };
  double next_snapshot = def.output.snapshot_interval > 0 ? 0.0 : INFINITY;
  // Discharge pictures coloured by speed at these times after the opening (s).
  std::vector<double> speed_pictures = {1.0, 5.0, 10.0, 20.0};
  std::size_t next_speed_picture = 0;
  std::uint64_t last_steps = 0;
  double last_wall = 0.0, rate = 0.0;
  constexpr std::uint64_t kChunk = 200;

  // Checkpoints (io/checkpoint.h): between chunks, on SIGINT/SIGTERM, every checkpoint_interval
  // s of wall-clock and at --stop-after-steps.
  const std::string checkpoint_path = (out / "checkpoint.bin").string();
  if (resume) {
    RunDriverState driver;
    restore_run_checkpoint(*resume, world, scenario, driver);
    next_snapshot = driver.next_snapshot;
    next_speed_picture = static_cast<std::size_t>(driver.next_speed_picture);
    profile = driver.profile;
    wall_before = driver.wall_seconds;
    outputs.resume(driver.snapshot_times);
    last_steps = world.progress.step_count;
    last_wall = elapsed();
    progress.message(fmt::format("  resumed from {} at t = {:.4f} s, step {} ({})", checkpoint_path,
                                 world.progress.time, world.progress.step_count,
                                 phase_name(scenario.phase())));
  } else if (fs::exists(checkpoint_path)) {
    // An earlier run's, never resumed: kept aside rather than overwritten by this run's.
    fs::rename(checkpoint_path, checkpoint_path + ".earlier");
    std::fprintf(stderr,
                 "grainflow: note: %s of an earlier run was moved to %s.earlier (to continue that "
                 "run instead, stop this one, move it back and use --resume)\n",
                 checkpoint_path.c_str(), checkpoint_path.c_str());
  }
  const double checkpoint_interval =
      options.checkpoint_every >= 0 ? options.checkpoint_every : def.output.checkpoint_interval;
  double last_checkpoint = elapsed();
  auto save_checkpoint = [&] {
    RunDriverState driver;
    driver.next_snapshot = next_snapshot;
    driver.next_speed_picture = next_speed_picture;
    driver.snapshot_times = outputs.snapshot_times();
    driver.profile = profile;
    driver.wall_seconds = elapsed();
    write_run_checkpoint(checkpoint_path, case_id, world, scenario, driver);
    last_checkpoint = elapsed();
  };
  // pressure.csv, discharge.csv and summary.json as they stand; "complete" says whether the run
  // ended (an interrupted run's figures stop at "stopped_at" and its phase).
  auto write_results = [&](bool complete) {
    const SiloResults& results = scenario.results();
    write_text_atomically(out / "pressure.csv", pressure_csv(results));
    write_text_atomically(out / "discharge.csv", discharge_csv(results));
    write_text_atomically(out / "wall_load.csv", wall_load_csv(results));
    json summary = make_summary(def, world, scenario, elapsed(), threads, profile);
    summary["complete"] = complete;
    if (!complete)
      summary["stopped_at"] = {{"time", world.progress.time},
                               {"step", world.progress.step_count},
                               {"phase", phase_name(scenario.phase())}};
    write_text_atomically(out / "summary.json", summary.dump(2) + "\n");
    return summary;
  };
  std::optional<SignalCatcher> signals(std::in_place);

  while (true) {
    const Event event = scenario.advance(kChunk, &profile);
    const double now = elapsed();
    if (now - last_wall > 0.5) {
      rate = static_cast<double>(world.progress.step_count - last_steps) / (now - last_wall);
      last_steps = world.progress.step_count;
      last_wall = now;
    }
    ProgressState ps;
    ps.stage = phase_name(scenario.phase());
    ps.time = world.progress.time;
    ps.stage_target = scenario.phase_target_time();
    ps.bodies = world.bodies.size();
    ps.steps_per_second = rate;
    if (rate > 0)
      ps.eta_seconds = (ps.stage_target - world.progress.time) / world.settings.dt / rate;
    if (scenario.phase() == Phase::fill) {
      ps.detail = fmt::format("{}/{} in", scenario.bodies_inserted(), scenario.bodies_to_fill());
    } else if (scenario.phase() == Phase::settle && progress.due()) {
      // How far the pack is from the case's rest criterion (what ends the stage).
      const SiloScenario::RestMeasure rest = scenario.rest_measure();
      ps.detail = fmt::format(
          "kinetic energy {:.2g} J/body (rest below {:.2g}), rms speed {:.2g} m/s (below {:.2g})",
          rest.kinetic_energy_per_body, def.settle.kinetic_energy_per_body, rest.rms_speed,
          def.settle.rms_speed);
    }
    progress.update(ps);

    if (world.progress.time >= next_snapshot) {
      outputs.snapshot(world);
      next_snapshot += def.output.snapshot_interval;
    }
    const SiloResults& r = scenario.results();
    if (scenario.phase() == Phase::discharge && next_speed_picture < speed_pictures.size() &&
        world.progress.time - r.discharge_start_time >= speed_pictures[next_speed_picture]) {
      outputs.picture(world, fmt::format("discharge_{:02.0f}s", speed_pictures[next_speed_picture]),
                      fmt::format("{}: t = {:.1f} s after opening, coloured by speed", def.name,
                                  speed_pictures[next_speed_picture]),
                      ColorBy::speed);
      ++next_speed_picture;
    }
    if (event == Event::phase_changed) {
      // The checks so far, so that a log says in which stage warnings arose.
      progress.message(fmt::format(
          "  {} began at t = {:.3f} s ({} bodies, {:.0f} s wall-clock; so far {} kinematic "
          "warnings, {} skin overruns)",
          phase_name(scenario.phase()), world.progress.time, world.bodies.size(), now,
          r.kinematic_warnings, world.conditions.skin_overruns));
      if (scenario.phase() == Phase::discharge) {
        const StaticState& st = r.static_state;
        progress.message(fmt::format(
            "  settled{}: storage height {:.4f} m, porosity 2D {:.4f} / 3D {:.4f}, coordination "
            "{:.3f}, contacts {}",
            r.settle_converged ? "" : " (settle.max_time reached before the rest criteria)",
            st.storage_height, st.mean_porosity_2d, st.mean_porosity_3d, st.mean_coordination,
            st.contacts.total()));
        const WallLoad& w = st.wall_load;
        progress.message(fmt::format(
            "  walls at the opening: the cylinder carries {:.1f} % of the weight, the hopper "
            "{:.1f} %, the outlet plate {:.1f} %; mobilised wall friction {:.3f} "
            "(tau/p {:.3f}), {:.1f} % of {} wall contacts sliding",
            100.0 * w.cylinder_share(), 100.0 * w.hopper_share(), 100.0 * w.outlet_share(),
            w.mobilised_friction(), w.shear_to_normal(), 100.0 * w.sliding_share(), w.contacts));
        // The static state, as the paper's Fig. 9 (the outlet plate was just removed: the
        // picture shows the pack as it stood on it).
        outputs.picture(world, "static_pack",
                        def.name + ": static pack after settling, coloured by contact count",
                        ColorBy::contacts, false, true);
        outputs.snapshot(world);
      }
    } else if (event == Event::force_chain_time) {
      outputs.picture(world, "force_chains",
                      fmt::format("{}: force chains {:.1f} s after opening", def.name,
                                  def.output.force_chain_time),
                      ColorBy::kind, true, true);
      outputs.snapshot(world);
    } else if (event == Event::finished) {
      break;
    }

    const int signal = SignalCatcher::pending();
    const bool stop =
        options.stop_after_steps > 0 && world.progress.step_count >= options.stop_after_steps;
    if (signal != 0 || stop) {
      progress.finish();
      try {
        save_checkpoint();
      } catch (const CheckpointError& e) {
        std::fprintf(stderr, "grainflow: %s\n", e.what());
        return 1;
      }
      // The results so far, marked incomplete: a long run can be looked at where it stopped.
      write_results(false);
      std::fprintf(stderr,
                   "grainflow: %s at t = %.4f s, step %llu (%s); checkpoint %s\n"
                   "  continue with: grainflow run --resume '%s'\n",
                   signal == SIGINT    ? "interrupted (SIGINT)"
                   : signal == SIGTERM ? "terminated (SIGTERM)"
                                       : "stopped (--stop-after-steps)",
                   world.progress.time, static_cast<unsigned long long>(world.progress.step_count),
                   phase_name(scenario.phase()), checkpoint_path.c_str(), out.string().c_str());
      return signal != 0 ? 128 + signal : kExitStopped;
    }
    if (checkpoint_interval > 0 && elapsed() - last_checkpoint >= checkpoint_interval) {
      try {
        save_checkpoint();
      } catch (const CheckpointError& e) {  // the run goes on; the last good one is kept
        progress.message(fmt::format("grainflow: warning: {}", e.what()));
        last_checkpoint = elapsed();
      }
    }
  }
  signals.reset();
  progress.finish();
  const double wall_seconds = elapsed();
  outputs.snapshot(world);
  const SiloResults& r = scenario.results();
  const json summary = write_results(true);
  fs::remove(checkpoint_path);  // the run is complete: nothing to resume
  progress.message(
      fmt::format("  done: discharge time {:.2f} s ({}), residual {} bodies, {} steps in {:.1f} s "
                  "({:.0f} steps/s)",
                  summary["discharge"]["discharge_time"].get<double>(), r.discharge_end_reason,
                  r.residual_count, world.progress.step_count, wall_seconds,
                  static_cast<double>(world.progress.step_count) / wall_seconds));
  if (options.plots && options.pictures) plot_run(out.string(), options.picture_format);
  return 0;
}

int run_plain(const RunOptions& options, const CaseDef& def, World& world, const fs::path& out) {
  Progress progress(options.quiet);
  Outputs outputs(options, def, out);
  StepProfile profile;
  const auto steps =
      static_cast<std::uint64_t>(std::ceil(def.plain_run->duration / world.settings.dt));
  const auto start = std::chrono::steady_clock::now();
  double next_snapshot = 0.0;
  for (std::uint64_t done = 0; done < steps;) {
    const std::uint64_t chunk = std::min<std::uint64_t>(200, steps - done);
    advance(world, chunk, &profile);
    done += chunk;
    if (def.output.snapshot_interval > 0 && world.progress.time >= next_snapshot) {
      outputs.snapshot(world);
      next_snapshot += def.output.snapshot_interval;
    }
    ProgressState ps;
    ps.stage = "run";
    ps.time = world.progress.time;
    ps.stage_target = def.plain_run->duration;
    ps.bodies = world.bodies.size();
    progress.update(ps);
  }
  progress.finish();
  const double wall =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  outputs.snapshot(world);
  outputs.picture(world, "final", def.name, ColorBy::speed);
  const Energies e = kinetic_energy(world);
  json j = {{"case", def.name},
            {"time_step", world.settings.dt},
            {"critical_time_step", world.scene.critical_dt},
            {"steps", world.progress.step_count},
            {"simulated_time", world.progress.time},
            {"wall_clock_seconds", wall},
            {"bodies", world.bodies.size()},
            {"kinetic_energy", e.total()},
            {"contacts", count_contacts(world).total()}};
  write_text_atomically(out / "summary.json", j.dump(2) + "\n");
  return 0;
}

}  // namespace

int plot_run(const std::string& out_dir, const std::string& extra_format) {
  std::error_code ec;
  if (!fs::is_directory(out_dir, ec)) {
    std::fprintf(stderr, "grainflow: plot: %s is not a folder (give a run's output folder)\n",
                 out_dir.c_str());
    return 2;
  }
  const std::string script = find_plot_script();
  if (script.empty()) {
    std::fprintf(stderr, "grainflow: io/plot.py not found; plots skipped\n");
    return 1;
  }
  const std::string command =
      fmt::format("/usr/bin/python3 '{}' '{}'{}", script, out_dir,
                  extra_format == "png" ? std::string() : " --format " + extra_format);
  const int status = std::system(command.c_str());
  const int code = status == -1 ? -1 : (WIFEXITED(status) ? WEXITSTATUS(status) : -1);
  if (code == 0) return 0;
  // plot.py has said what was wrong with the folder's files (2) or which plot failed (1); it
  // exits with 3 when matplotlib or numpy cannot be imported.
  if (code == 3 || code == 127 || code == -1)
    std::fprintf(stderr,
                 "grainflow: plotting needs /usr/bin/python3 with matplotlib and numpy: install "
                 "python3-matplotlib, then run `grainflow plot %s`\n",
                 out_dir.c_str());
  return code == 2 ? 2 : 1;
}

int run_case(const RunOptions& options) {
  // A resume takes the case from the checkpoint and refuses it if the file changed since.
  std::optional<Checkpoint> resume;
  CaseIdentity case_id{options.case_path, 0};
  if (!options.resume_dir.empty()) {
    try {
      const fs::path file = fs::path(options.resume_dir) / "checkpoint.bin";
      if (!fs::exists(file))
        throw CheckpointError(fmt::format(
            "no checkpoint in {} (a run writes {} when interrupted or at its checkpoint "
            "interval, and removes it when it completes)",
            options.resume_dir, file.string()));
      resume = read_checkpoint(file.string());
      if (resume->info.kind != "run")
        throw CheckpointError(
            fmt::format("{} holds a {} state, not a run", file.string(), resume->info.kind));
    } catch (const CheckpointError& e) {
      std::fprintf(stderr, "grainflow: cannot resume: %s\n", e.what());
      return 2;
    }
    case_id.path = resume->info.case_path;
  }
  CaseDef def;
  try {
    const std::string text = read_case_bytes(case_id.path);
    case_id.hash = fnv1a64(text);
    if (resume) check_case_unchanged(*resume, case_id.hash);
    def = parse_case_text(text, case_id.path);
  } catch (const DefinitionError& e) {
    std::fprintf(stderr, "%s: %s\n", case_id.path.c_str(), e.what());
    return 2;
  } catch (const CheckpointError& e) {
    std::fprintf(stderr, "grainflow: %s%s\n", resume ? "cannot resume: " : "", e.what());
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "grainflow: %s\n", e.what());
    return 2;
  }
  if (options.threads > 0) omp_set_num_threads(options.threads);
  SiloLayout layout;
  World world;
  try {
    world = build_case_world(def, &layout);
  } catch (const DefinitionError& e) {
    std::fprintf(stderr, "%s: %s\n", case_id.path.c_str(), e.what());
    return 2;
  }
  if (resume && !def.silo) {
    std::fprintf(stderr, "grainflow: cannot resume: %s is not a silo case\n", case_id.path.c_str());
    return 2;
  }
  const fs::path out = resume                    ? fs::path(options.resume_dir)
                       : options.out_dir.empty() ? fs::path("runs") / def.name
                                                 : fs::path(options.out_dir);
  // The output folder is checked before anything runs: a file in its place, or a folder that
  // cannot be made, is bad input.
  {
    std::error_code ec;
    if (fs::exists(out, ec) && !fs::is_directory(out, ec)) {
      std::fprintf(stderr, "grainflow: --out %s: exists and is not a folder\n", out.c_str());
      return 2;
    }
    fs::create_directories(out, ec);
    if (ec) {
      std::fprintf(stderr, "grainflow: --out %s: cannot create the folder (%s)\n", out.c_str(),
                   ec.message().c_str());
      return 2;
    }
  }
  try {
    if (def.silo)
      return run_silo(options, def, case_id, world, layout, out, resume ? &*resume : nullptr);
    return run_plain(options, def, world, out);
  } catch (const CheckpointError& e) {  // a checkpoint that does not fit the case's world
    std::fprintf(stderr, "%sgrainflow: cannot resume: %s\n", progress_line_break(), e.what());
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%sgrainflow: run failed: %s\n", progress_line_break(), e.what());
    return 1;
  }
}

int check_case(const std::string& case_path) {
  CaseDef def;
  SiloLayout layout;
  World world;
  try {
    def = load_case(case_path);
    world = build_case_world(def, &layout);
  } catch (const DefinitionError& e) {
    std::fprintf(stderr, "%s: %s\n", case_path.c_str(), e.what());
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "grainflow: %s\n", e.what());
    return 2;
  }
  std::printf("case %s: valid\n", def.name.c_str());
  std::printf("templates:\n");
  for (std::size_t t = 0; t < world.templates.size(); ++t) {
    const Template& tp = world.templates[t];
    std::uint64_t count = 0;
    for (const GenerationDef& g : def.generation)
      if (g.template_name == tp.name) count += static_cast<std::uint64_t>(g.count);
    for (const BodyDef& b : def.bodies)
      if (b.template_name == tp.name) ++count;
    std::printf(
        "  %-10s %-6s material %-8s bodies %7llu  pebbles/body %zu (total %llu)\n"
        "             area %.6g m^2 (%.4g mm^2)  mass %.6g kg/m  inertia %.6g kg m^2/m  "
        "bounding radius %.4g mm\n",
        tp.name.c_str(), tp.label.c_str(), world.materials.materials[tp.material].name.c_str(),
        static_cast<unsigned long long>(count), tp.pebble_count(),
        static_cast<unsigned long long>(count * tp.pebble_count()), tp.area, tp.area * 1e6, tp.mass,
        tp.inertia, tp.bounding_radius * 1e3);
  }
  std::printf("contacts (kn, ks in N/m, friction):\n");
  const std::size_t m = world.materials.count();
  for (std::size_t a = 0; a < world.templates.size(); ++a)
    for (std::size_t b = a; b < world.templates.size(); ++b) {
      const PairParams& p = world.materials.pairs[world.materials.index(
          world.templates[a].material, world.templates[b].material)];
      std::printf("  %s - %s: kn %.4g  ks %.4g  friction %.3g\n", world.templates[a].name.c_str(),
                  world.templates[b].name.c_str(), p.normal_stiffness, p.shear_stiffness,
                  p.case_friction);
    }
  std::vector<bool> seen(m, false);
  for (std::size_t w = 0; w < world.walls.size(); ++w) {
    const std::uint16_t wm = world.walls.material[w];
    if (seen[wm]) continue;
    seen[wm] = true;
    for (const Template& tp : world.templates) {
      const PairParams& p = world.materials.wall_pairs[world.materials.index(tp.material, wm)];
      std::printf("  %s - wall (%s): kn %.4g  ks %.4g  friction %.3g\n", tp.name.c_str(),
                  world.materials.materials[wm].name.c_str(), p.normal_stiffness, p.shear_stiffness,
                  p.case_friction);
    }
  }
  // The stable step of each kind of contact, so a user sees which one sets the global step.
  std::printf("time step:\n");
  for (std::size_t a = 0; a < world.templates.size(); ++a) {
    std::vector<Template> one = {world.templates[a]};
    std::vector<std::uint16_t> wall_materials;
    for (std::size_t w = 0; w < world.walls.size(); ++w)
      wall_materials.push_back(world.walls.material[w]);
    const TimeStepEstimate e = estimate_critical_time_step(world.materials, one, wall_materials);
    std::printf("  stable limit for %-10s alone: %.4g s (%s)\n", world.templates[a].name.c_str(),
                e.critical, e.limiting.c_str());
  }
  const RateClasses& rc = world.rates;
  if (rc.config.active) {
    std::string fast_names;
    for (std::size_t t = 0; t < world.templates.size(); ++t)
      if (rc.config.template_fast[t])
        fast_names += (fast_names.empty() ? "" : ", ") + world.templates[t].name;
    std::printf("  critical %.4g s for one global step (set by the %s)\n", world.scene.critical_dt,
                world.scene.critical_dt_limit.c_str());
    std::printf("  multi-rate: the slow class steps %.4g s = %.3g x its limit %.4g s (%s);\n",
                world.settings.dt, world.settings.dt / rc.config.slow_critical_dt,
                rc.config.slow_critical_dt, rc.config.slow_limit.c_str());
    const double h = world.settings.dt / rc.config.substeps;
    if (rc.config.inner_substeps > 1) {
      std::printf(
          "  the fast class (%s) takes %d sub-steps of %.4g s = %.3g x the limit %.4g s of its\n"
          "  coarse contacts (%s), each split into %d inner sub-steps of %.4g s = %.3g x the\n"
          "  limit %.4g s (%s) for the fast bodies whose contacts need it\n",
          fast_names.c_str(), rc.config.substeps, h, h / rc.config.coarse_critical_dt,
          rc.config.coarse_critical_dt, rc.config.coarse_limit.c_str(), rc.config.inner_substeps,
          h / rc.config.inner_substeps, h / rc.config.inner_substeps / rc.config.fast_critical_dt,
          rc.config.fast_critical_dt, rc.config.fast_limit.c_str());
    } else {
      std::printf(
          "  the fast class (%s) takes %d sub-steps of %.4g s = %.3g x its limit %.4g s "
          "(%s)\n",
          fast_names.c_str(), rc.config.substeps, h, h / rc.config.fast_critical_dt,
          rc.config.fast_critical_dt, rc.config.fast_limit.c_str());
    }
  } else {
    std::printf("  critical %.4g s (set by the %s), chosen %.4g s (%.3g x critical)\n",
                world.scene.critical_dt, world.scene.critical_dt_limit.c_str(), world.settings.dt,
                world.settings.dt / world.scene.critical_dt);
  }
  std::printf("  skin %.4g mm, walls %zu\n", world.settings.skin * 1e3, world.walls.size());
  if (def.silo)
    std::printf(
        "silo: half-width %.4g m, cylinder %.4g m, outlet %.4g m at y = %.4g m, %zu "
        "sections a side of %.4g m\n",
        layout.half_width, layout.cylinder_height, def.silo->outlet_width, layout.outlet_y,
        layout.left_sections.size(), layout.section_length);
  return 0;
}

}  // namespace gf
