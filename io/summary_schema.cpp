#include "io/summary_schema.h"

#include <fmt/format.h>
#include <vector>

namespace gf {

namespace {

// Masses, forces and areas are per metre of thickness (2D, unit thickness as in PFC2D).
constexpr SummaryKey kKeys[] = {
    // The run.
    {"case", "text", "the case's name"},
    {"complete", "true/false", "false while a run is interrupted (its figures stop at stopped_at)"},
    {"stopped_at.time", "s", "simulated time where an interrupted run stopped"},
    {"stopped_at.step", "count", "step where an interrupted run stopped"},
    {"stopped_at.phase", "text", "stage where an interrupted run stopped"},
    {"threads", "count", "OpenMP threads of the run (the results do not depend on it)"},
    {"time_step", "s", "the step (the grains' step in a multi-rate scene)"},
    {"critical_time_step", "s", "the stable limit of the stiffest contact the scene can form"},
    {"critical_time_step_limited_by", "text", "the contact that sets critical_time_step"},
    {"multi_rate.substeps", "count", "sub-steps of the fast class (the dust) in a step"},
    {"multi_rate.sub_step", "s", "time_step / substeps"},
    {"multi_rate.inner_substeps", "count",
     "inner sub-steps in each sub-step, for the stiffest fast contacts"},
    {"multi_rate.inner_sub_step", "s", "sub_step / inner_substeps"},
    {"multi_rate.coarse_critical_time_step", "s", "stable limit of the contacts on the sub-steps"},
    {"multi_rate.slow_critical_time_step", "s", "stable limit of the slow class's contacts"},
    {"multi_rate.slow_limited_by", "text", "the contact that sets the slow limit"},
    {"multi_rate.fast_critical_time_step", "s",
     "stable limit of the fast class's stiffest contacts"},
    {"multi_rate.fast_limited_by", "text", "the contact that sets the fast limit"},
    {"steps", "count", "steps of the whole run"},
    {"simulated_time", "s", "simulated time at the end"},
    {"wall_clock_seconds", "s", "wall-clock time of the run (resumed runs: all sessions)"},
    {"steps_per_second", "1/s", "steps / wall_clock_seconds"},
    {"pair_list_rebuilds", "count", "pair-list builds (this process)"},
    {"fast_pair_rebuilds", "count", "rebuilds of the fast class's pairs alone (this process)"},
    {"stage_seconds.*", "s", "wall-clock per stage of the step (broadphase, forces, integrate)"},
    {"outlet_width", "m", "silo.outlet_width"},
    {"outlet_y", "m", "height of the outlet below the hopper transition (negative)"},
    {"bodies", "count", "bodies at the end (plain runs)"},
    {"kinetic_energy", "J/m", "kinetic energy at the end (plain runs)"},
    {"contacts", "count", "touching contacts at the end (plain runs)"},
    // The fill.
    {"filled.count", "count", "bodies the fill created"},
    {"filled.mass", "kg/m", "their mass"},
    {"filled.per_template.*.count", "count", "bodies of the template"},
    {"filled.per_template.*.mass", "kg/m", "their mass"},
    {"filled.per_template.*.label", "text", "the template's label (disk, grain, dust)"},
    {"fill_end_time", "s", "end of the fill stage (absolute)"},
    {"settle_end_time", "s", "end of the settle stage, when the outlet opened (absolute)"},
    {"settle_converged", "true/false", "the settle stage met its rest criteria (not its max_time)"},
    // The static state, just before the opening.
    {"static.time", "s", "when the static state was measured (absolute)"},
    {"static.storage_height", "m",
     "fill surface above the hopper transition: the mean over 20 columns of the highest top of "
     "a body touching another body or a wall (bodies in flight excluded)"},
    {"static.bodies_total", "count", "bodies in the world"},
    {"static.bodies_in_silo", "count", "bodies inside the silo"},
    {"static.circles[].centre", "m", "measurement circle's centre [x, y]"},
    {"static.circles[].radius", "m", "its radius"},
    {"static.circles[].bodies", "count", "bodies whose centroid lies inside"},
    {"static.circles[].porosity_2d", "-", "1 - exact pebble area inside / circle area"},
    {"static.circles[].porosity_3d", "-", "porosity_2d through Eq. 36-37 with relative_compaction"},
    {"static.circles[].coordination", "-",
     "mean number of distinct bodies touching a body inside (walls excluded)"},
    {"static.circles[].coordination_without_rattlers", "-",
     "the same over the bodies with 2 or more contacts"},
    {"static.circles[].rattlers", "count", "bodies inside with fewer than 2 contacts"},
    {"static.porosity_2d", "-", "mean of the circles' porosity_2d"},
    {"static.porosity_3d", "-", "Eq. 36-37 of the mean 2D porosity (the paper's conversion)"},
    {"static.relative_compaction", "-", "D_r of Eq. 37 (output.relative_compaction)"},
    {"static.coordination", "-", "mean of the circles' coordination (the paper's measure)"},
    {"static.coordination_without_rattlers", "-",
     "mean of the circles' coordination_without_rattlers"},
    {"static.coordination_global", "-",
     "2 x touching body pairs / all bodies: every body, rattlers and wall layers included"},
    {"static.contacts.total", "count", "touching contacts, pebble-pebble and pebble-wall"},
    {"static.contacts.particle_particle", "count", "touching pebble-pebble contacts"},
    {"static.contacts.particle_wall", "count", "touching pebble-wall contacts"},
    {"static.contacts.body_pairs", "count", "distinct pairs of touching bodies"},
    {"static.bulk_density", "kg/m^3", "(1 - porosity_2d) x the bodies' mean density"},
    {"static.wall_load.weight", "N/m", "weight of the bodies in the silo"},
    {"static.wall_load.cylinder_share", "-", "downward force on the cylinder walls / weight"},
    {"static.wall_load.hopper_share", "-", "downward force on the hopper walls / weight"},
    {"static.wall_load.outlet_share", "-", "downward force on the outlet plate / weight"},
    {"static.wall_load.mobilised_friction", "-",
     "sum |F_t| / sum F_n over the cylinder walls' touching contacts"},
    {"static.wall_load.shear_to_normal", "-",
     "tau_w / p_w of the cylinder walls: their net downward force / net normal force"},
    {"static.wall_load.sliding_share", "-",
     "share of the cylinder walls' contacts at the Coulomb limit"},
    {"static.wall_load.cylinder_contacts", "count", "touching contacts on the cylinder walls"},
    // The static profile and Janssen.
    {"static_pressure.section_centre_height", "m", "section centres under the fill surface"},
    {"static_pressure.pressure", "Pa", "their static pressure, mean of both walls"},
    {"static_pressure.janssen.K", "-",
     "Janssen's K least-squares fitted with the nominal wall friction"},
    {"static_pressure.janssen.wall_friction", "-", "the case's grain-wall friction coefficient"},
    {"static_pressure.janssen.unit_weight", "N/m^3", "bulk_density x |g|"},
    {"static_pressure.janssen.half_width", "m", "the slot's half-width, its hydraulic radius"},
    {"static_pressure.janssen.p_infinity", "Pa", "unit_weight x half_width / wall_friction"},
    {"static_pressure.janssen.height", "m", "heights of the fitted curve"},
    {"static_pressure.janssen.pressure", "Pa", "the fitted curve"},
    {"static_pressure.janssen_mobilised.K", "-",
     "K fitted with the mobilised friction (static.wall_load.shear_to_normal)"},
    {"static_pressure.janssen_mobilised.wall_friction", "-", "static.wall_load.shear_to_normal"},
    {"static_pressure.janssen_mobilised.unit_weight", "N/m^3", "bulk_density x |g|"},
    {"static_pressure.janssen_mobilised.half_width", "m", "the slot's half-width"},
    {"static_pressure.janssen_mobilised.p_infinity", "Pa",
     "unit_weight x half_width / wall_friction"},
    {"static_pressure.janssen_mobilised.height", "m", "heights of the fitted curve"},
    {"static_pressure.janssen_mobilised.pressure", "Pa", "the fitted curve"},
    // The discharge.
    {"discharge_start_time", "s", "when the outlet opened (absolute)"},
    {"discharge.discharge_time", "s", "from the opening to the last body out"},
    {"discharge.end_reason", "text", "silo empty, flow stopped, or the stage's max_time"},
    {"discharge.time_to_95_percent", "s", "from the opening to 95 % of the mass out (-1: never)"},
    {"discharge.discharged_count", "count", "bodies out through the outlet"},
    {"discharge.discharged_mass", "kg/m", "their mass"},
    {"discharge.residual_count", "count", "bodies left in the silo at the end"},
    {"discharge.residual_mass", "kg/m", "their mass"},
    {"discharge.residual_mass_fraction", "-", "residual_mass / the mass at the opening"},
    {"discharge.lost_count", "count", "bodies that left the domain elsewhere than the outlet"},
    {"discharge.mean_flow_rate", "kg/s/m",
     "discharged_mass / discharge_time (the whole discharge)"},
    {"discharge.steady_flow_rate", "kg/s/m",
     "mass flow between 20 % and 80 % of the mass out (discharge.csv), the steady part"},
    {"monitor_points.*.height", "m", "section k's centre above the hopper transition"},
    {"monitor_points.*.static", "Pa",
     "section k's static pressure (both walls' mean over the last 50 ms before the opening)"},
    {"monitor_points.*.peak_discharge", "Pa",
     "largest 10 ms mean after the opening (both walls); Table 3's comparison uses it"},
    {"monitor_points.*.peak_discharge_50ms", "Pa", "largest 50 ms running mean after the opening"},
    {"monitor_points.*.peak_discharge_100ms", "Pa",
     "largest 100 ms running mean after the opening"},
    {"force_chain.time_after_opening", "s", "output.force_chain_time"},
    {"force_chain.recorded", "true/false", "the run reached that time"},
    {"force_chain.contacts", "count", "touching contacts then"},
    {"force_chain.particle_particle", "count", "of which pebble-pebble"},
    {"force_chain.particle_wall", "count", "of which pebble-wall"},
    {"force_chain.bodies", "count", "bodies in the world then"},
    {"checks.kinematic_warnings", "count",
     "steps where a body moved more than 1/4 of its smallest radius"},
    {"checks.max_speed", "m/s", "largest body speed seen"},
    {"checks.lost_bodies", "count", "bodies that left the domain elsewhere than the outlet"},
    {"checks.overflow_contacts", "count",
     "contacts beyond a body's colour capacity (coloured strategy)"},
    {"checks.skin_overruns", "count",
     "steps where a body moved past its Verlet skin before a rebuild"},
    // The paper (cases with a "paper" block only).
    {"paper.*.ours", "as the key",
     "our value of storage_height (m), discharge_time (s), porosity_3d "
     "(-), coordination_number (-), contacts_at_force_chain_time (count)"},
    {"paper.*.paper", "as the key", "the paper's value"},
    {"paper.*.deviation", "-", "(ours - paper) / paper"},
    {"paper.peak_pressure.*.ours", "Pa", "our peak at monitor point k (peak_discharge)"},
    {"paper.peak_pressure.*.test", "Pa", "Table 3's test"},
    {"paper.peak_pressure.*.paper_simulation", "Pa", "Table 3's simulation"},
    {"paper.peak_pressure.*.deviation_from_test", "-", "(ours - test) / test"},
    {"paper.peak_pressure.*.deviation_from_paper_simulation", "-",
     "(ours - simulation) / simulation"},
    {"paper.peak_pressure_points_note", "text",
     "which sections stand for Table 3's monitor points"},
    {"paper.eq34_error_vs_test", "-",
     "Eq. 34 over Table 3's points against the test (10 ms peaks)"},
    {"paper.eq34_error_vs_paper_simulation", "-", "Eq. 34 against the paper's simulation (10 ms)"},
    {"paper.eq34_error_vs_test_50ms", "-", "Eq. 34 against the test with the 50 ms peaks"},
    {"paper.eq34_error_vs_paper_simulation_50ms", "-", "against the simulation, 50 ms peaks"},
    {"paper.eq34_error_vs_test_100ms", "-", "Eq. 34 against the test with the 100 ms peaks"},
    {"paper.eq34_error_vs_paper_simulation_100ms", "-", "against the simulation, 100 ms peaks"},
    {"paper.values.peak_pressure.*", "Pa", "the case's Table 3 simulation peaks"},
    {"paper.values.peak_pressure_test.*", "Pa", "the case's Table 3 test peaks"},
    // This block.
    {"units.*", "text", "the unit of each key path of this table"},
};

std::vector<std::string_view> split(std::string_view s) {
  std::vector<std::string_view> parts;
  std::size_t begin = 0;
  while (begin <= s.size()) {
    // '[]' ends a segment as a separate part.
    std::size_t end = s.find_first_of(".[", begin);
    if (end == std::string_view::npos) end = s.size();
    if (end > begin) parts.push_back(s.substr(begin, end - begin));
    if (end < s.size() && s[end] == '[') {
      parts.push_back("[]");
      end += 2;  // past "[]"
    }
    begin = end + 1;
  }
  return parts;
}

}  // namespace

std::span<const SummaryKey> summary_keys() {
  return kKeys;
}

bool summary_path_matches(std::string_view pattern, std::string_view path) {
  const auto p = split(pattern), q = split(path);
  if (p.size() != q.size()) return false;
  for (std::size_t i = 0; i < p.size(); ++i)
    if (p[i] != q[i] && !(p[i] == "*" && q[i] != "[]")) return false;
  return true;
}

std::string summary_schema_markdown() {
  std::string s =
      "# summary.json\n\n"
      "Every key a run's `summary.json` holds, with its unit and meaning. Generated by "
      "`grainflow schema` from `io/summary_schema.cpp`; a test checks that this file is its "
      "output and that a run writes no key the table lacks. The same units are in each "
      "summary's `units` block.\n\n"
      "A key path joins object keys with `.`; `*` is any key of an object keyed by names or "
      "numbers (monitor points 1-10, templates, stages), `[]` each element of an array of "
      "objects. Masses, forces and areas are per metre of thickness (unit-thickness 2D, as in "
      "PFC2D): `kg/m` is kilograms per metre of thickness, `N/m` newtons per metre. Absolute "
      "times count from the start of the run. `-` is dimensionless.\n\n"
      "| key | unit | meaning |\n|---|---|---|\n";
  for (const SummaryKey& k : kKeys)
    s += fmt::format("| `{}` | {} | {} |\n", k.path, k.unit, k.meaning);
  return s;
}

}  // namespace gf
