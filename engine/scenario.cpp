#include "engine/scenario.h"

#include <fmt/format.h>
#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>

namespace gf {

namespace {

// splitmix64: a small generator with the same output everywhere (std distributions are not).
std::uint64_t splitmix64(std::uint64_t& state) {
  std::uint64_t z = (state += 0x9e3779b97f4a7c15ull);
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
  return z ^ (z >> 31);
}

constexpr int kFillCheckInterval = 20;    // steps between inlet checks
constexpr int kSettleCheckInterval = 50;  // steps between rest checks
constexpr int kDeleteCheckInterval = 5;   // steps between outlet deletions
constexpr int kStaticWindows = 5;         // pressure windows averaged for the static state

}  // namespace

const char* phase_name(Phase phase) {
  switch (phase) {
    case Phase::fill:
      return "fill";
    case Phase::settle:
      return "settle";
    case Phase::discharge:
      return "discharge";
    case Phase::done:
      return "done";
  }
  return "?";
}

SiloScenario::SiloScenario(World& world, const CaseDef& def, SiloLayout layout)
    : world_(world), def_(def), layout_(std::move(layout)), rng_state_(def.fill.seed) {
  for (const Template& t : world_.templates) {
    results_.template_names.push_back(t.name);
    max_bounding_radius_ = std::max(max_bounding_radius_, t.bounding_radius);
  }
  double max_spread = 0.0;
  for (const GenerationDef& g : def_.generation)
    max_spread = std::max(max_spread, g.size_spread);
  max_bounding_radius_ *= 1.0 + max_spread;
  results_.filled_count.assign(world_.templates.size(), 0);
  results_.filled_mass.assign(world_.templates.size(), 0.0);
  for (std::size_t g = 0; g < def_.generation.size(); ++g) {
    const int t = find_template(world_, def_.generation[g].template_name);
    if (t < 0)
      throw DefinitionError(
          fmt::format("generation[{}].template", g),
          fmt::format("unknown template \"{}\"", def_.generation[g].template_name));
    generation_template_.push_back(static_cast<std::uint16_t>(t));
    remaining_.push_back(static_cast<std::uint64_t>(def_.generation[g].count));
    total_to_fill_ += static_cast<std::uint64_t>(def_.generation[g].count);
  }
  const std::size_t sections = layout_.left_sections.size();
  pressure_sum_left_.assign(sections, 0.0);
  pressure_sum_right_.assign(sections, 0.0);
  pressure_window_end_ = world_.progress.time + def_.output.pressure_interval;
  set_particle_friction(world_, def_.fill.friction);
  phase_start_ = world_.progress.time;
  next_wall_load_sample_ = world_.progress.time;
  cylinder_walls_ = layout_.left_sections;
  cylinder_walls_.insert(cylinder_walls_.end(), layout_.right_sections.begin(),
                         layout_.right_sections.end());
  hopper_walls_ = {layout_.left_hopper, layout_.right_hopper};
}

double SiloScenario::next_uniform() {
  return static_cast<double>(splitmix64(rng_state_) >> 11) * 0x1.0p-53;
}

SiloScenario::RestMeasure SiloScenario::rest_measure() const {
  const Energies e = kinetic_energy(world_);
  double mass = 0.0;
  for (double m : world_.bodies.mass)
    mass += m;
  return {world_.bodies.size() ? e.total() / world_.bodies.size() : 0.0,
          mass > 0.0 ? std::sqrt(2.0 * e.translational / mass) : 0.0};
}

double SiloScenario::phase_target_time() const {
  switch (phase_) {
    case Phase::fill:
      return phase_start_ + def_.fill.max_time;
    case Phase::settle:
      return phase_start_ + def_.settle.max_time;
    case Phase::discharge:
      return phase_start_ + def_.discharge.max_time;
    case Phase::done:
      return world_.progress.time;
  }
  return world_.progress.time;
}

std::uint64_t SiloScenario::bodies_in_silo(double* mass) const {
  const Bodies& b = world_.bodies;
  std::uint64_t count = 0;
  double total = 0.0;
  for (std::size_t k = 0; k < b.size(); ++k) {
    if (b.y[k] < layout_.outlet_y || b.y[k] > layout_.top_y) continue;
    if (std::abs(b.x[k]) > layout_.interior_half_width(b.y[k])) continue;
    ++count;
    total += b.mass[k];
  }
  if (mass) *mass = total;
  return count;
}

WallLoad SiloScenario::wall_load() const {
  double mass = 0.0;
  bodies_in_silo(&mass);
  return measure_wall_load(world_, cylinder_walls_, hopper_walls_, layout_.outlet_plate,
                           mass * std::abs(world_.settings.gravity.y()));
}

void SiloScenario::sample_wall_load() {
  if (world_.progress.time + 1e-12 < next_wall_load_sample_) return;
  next_wall_load_sample_ += def_.output.discharge_interval;
  results_.wall_load.push_back({world_.progress.time, wall_load()});
}

void SiloScenario::begin_phase(Phase phase) {
  phase_ = phase;
  phase_start_ = world_.progress.time;
  steps_in_phase_ = 0;
}

void SiloScenario::sample_pressure() {
  const std::size_t sections = layout_.left_sections.size();
  for (std::size_t s = 0; s < sections; ++s) {
    pressure_sum_left_[s] += wall_normal_pressure(world_, layout_.left_sections[s]);
    pressure_sum_right_[s] += wall_normal_pressure(world_, layout_.right_sections[s]);
  }
  ++pressure_samples_;
  if (world_.progress.time + 1e-12 < pressure_window_end_) return;
  PressureRow row;
  row.time = world_.progress.time;
  row.left.resize(sections);
  row.right.resize(sections);
  for (std::size_t s = 0; s < sections; ++s) {
    row.left[s] = pressure_sum_left_[s] / static_cast<double>(pressure_samples_);
    row.right[s] = pressure_sum_right_[s] / static_cast<double>(pressure_samples_);
    pressure_sum_left_[s] = pressure_sum_right_[s] = 0.0;
  }
  pressure_samples_ = 0;
  pressure_window_end_ += def_.output.pressure_interval;
  if (phase_ == Phase::discharge) {
    for (std::size_t s = 0; s < sections; ++s) {
      results_.peak_left[s] = std::max(results_.peak_left[s], row.left[s]);
      results_.peak_right[s] = std::max(results_.peak_right[s], row.right[s]);
    }
  }
  results_.pressure.push_back(std::move(row));
}

void SiloScenario::remove_escaped() {
  if (world_.conditions.non_finite > 0)
    throw std::runtime_error(fmt::format(
        "{} pebble positions became non-finite at t = {:.6g} s: the run is unstable (time step "
        "{:.3g} s against a stable limit of {:.3g} s)",
        world_.conditions.non_finite, world_.progress.time, world_.settings.dt,
        world_.scene.critical_dt));
  if (world_.conditions.escaped_bodies == 0) return;
  const Bodies& b = world_.bodies;
  const Vec2 lo = world_.settings.domain_min, hi = world_.settings.domain_max;
  remove_flag_.assign(b.size(), 0);
  bool discharged = false;
  for (std::size_t k = 0; k < b.size(); ++k) {
    if (b.x[k] < lo.x() || b.x[k] > hi.x() || b.y[k] < lo.y() || b.y[k] > hi.y()) {
      remove_flag_[k] = 1;
      // Below the outlet it has left the silo through the open outlet: a grain that leaves it
      // fast sideways can cross the domain's side before it falls to the delete line; that is a
      // discharge, not a loss.
      if (phase_ == Phase::discharge && b.y[k] < layout_.outlet_y) {
        count_discharged(k);
        discharged = true;
        continue;
      }
      ++results_.lost_count;
      results_.lost_mass += b.mass[k];
    }
  }
  world_.conditions.escaped_bodies = 0;
  remove_bodies(world_, remove_flag_);
  if (discharged) after_discharges();
}

void SiloScenario::count_discharged(std::size_t body) {
  ++results_.discharged_count;
  results_.discharged_mass += world_.bodies.mass[body];
}

void SiloScenario::after_discharges() {
  results_.last_exit_time = world_.progress.time;
  if (results_.time_to_95_percent < 0.0 && results_.discharged_mass >= 0.95 * initial_mass_)
    results_.time_to_95_percent = world_.progress.time - results_.discharge_start_time;
}

void SiloScenario::fill_step_hook() {
  const Pebbles& p = world_.pebbles;
  const Bodies& b = world_.bodies;
  // The surface of the pack: the highest pebble top among bodies that touch something and move
  // slowly (a fresh batch touches nothing yet). The inlet band sits a drop height above it.
  std::vector<std::uint8_t>& touching = remove_flag_;
  touching.assign(b.size(), 0);
  const PairList& pl = world_.pairs;
  for (std::size_t k = 0; k < pl.pair_count(); ++k)
    if (pl.normal_force[k] > 0.0) touching[pl.body_a[k]] = touching[pl.body_b[k]] = 1;
  for (std::size_t k = 0; k < pl.wall_pair_count(); ++k)
    if (pl.wall_normal_force[k] > 0.0) touching[pl.wall_body[k]] = 1;
  double slow_top = layout_.outlet_y, highest = -std::numeric_limits<double>::infinity();
  for (std::size_t k = 0; k < p.size(); ++k) {
    const double top = p.y[k] + p.radius[k];
    highest = std::max(highest, top);
    const std::uint32_t owner = p.body[k];
    const double speed2 = b.vx[owner] * b.vx[owner] + b.vy[owner] * b.vy[owner];
    if (touching[owner] && speed2 < 0.25 * 0.25) slow_top = std::max(slow_top, top);
  }
  const bool all_in = inserted_ == total_to_fill_;
  if (all_in) {
    if (rest_measure().rms_speed < def_.fill.settle_speed) {
      results_.fill_end_time = world_.progress.time;
      restore_friction(world_);
      begin_phase(Phase::settle);
    }
    return;
  }
  const double band_height = def_.fill.inlet_height;
  // The band stays inside the walls (under the lid, if any) and inside the domain.
  const double cap =
      std::min(def_.silo->lid ? layout_.top_y - band_height - 3.0 * max_bounding_radius_
                              : layout_.top_y + 0.5 * band_height,
               world_.settings.domain_max.y() - band_height - max_bounding_radius_);
  const double band_bottom = std::min(cap, slow_top + def_.fill.drop_height);
  if (highest >= band_bottom) {
    // Pebbles in the band: the last batch still falling through it (wait), or strays, such as
    // dust bouncing on the surface (fill around them: waiting for every bouncing dust disk
    // would stall the clump fills).
    strays_.clear();
    for (std::size_t k = 0; k < p.size(); ++k)
      if (p.y[k] + p.radius[k] >= band_bottom) strays_.push_back(static_cast<std::uint32_t>(k));
    if (strays_.size() > kMaxStrays) return;
  } else {
    strays_.clear();
  }

  // A jittered lattice of sites, each far enough from the others that no two bodies overlap.
  const double spacing = 2.0 * max_bounding_radius_ * 1.1;
  const double half = def_.fill.mode == FillMode::central
                          ? 0.5 * def_.fill.inlet_width
                          : layout_.half_width - max_bounding_radius_ * 1.5;
  const int columns = std::max(1, static_cast<int>(std::floor(2.0 * half / spacing)));
  const int rows = std::max(1, static_cast<int>(std::floor(band_height / spacing)));
  const double jitter = 0.5 * (spacing - 2.0 * max_bounding_radius_);
  std::uint64_t budget = total_to_fill_ - inserted_;
  if (def_.fill.insertion_rate > 0.0) {
    const double allowed = def_.fill.insertion_rate * (world_.progress.time - phase_start_ + 1e-9);
    const double room = std::max(0.0, allowed - static_cast<double>(inserted_));
    budget = std::min<std::uint64_t>(budget, static_cast<std::uint64_t>(room) + 1);
  }
  for (int row = 0; row < rows && budget > 0; ++row) {
    for (int col = 0; col < columns && budget > 0; ++col) {
      // Pick the generation entry in proportion to what is left, so kinds mix evenly.
      const std::uint64_t left = total_to_fill_ - inserted_;
      auto pick = static_cast<std::uint64_t>(next_uniform() * static_cast<double>(left));
      std::size_t g = 0;
      while (pick >= remaining_[g])
        pick -= remaining_[g++];
      const double x =
          -half + (col + 0.5) * (2.0 * half / columns) + jitter * (2.0 * next_uniform() - 1.0);
      const double y = band_bottom + max_bounding_radius_ + row * spacing +
                       jitter * (2.0 * next_uniform() - 1.0);
      const double angle = 2.0 * std::numbers::pi * next_uniform();
      const double spread = def_.generation[g].size_spread;
      const double scale = 1.0 + spread * (2.0 * next_uniform() - 1.0);
      bool clear = true;  // of the strays (the sites are clear of each other by construction)
      for (const std::uint32_t k : strays_)
        clear &= std::hypot(p.x[k] - x, p.y[k] - y) >
                 p.radius[k] + max_bounding_radius_ * (1.0 + spread) + kStrayClearance;
      if (!clear) continue;
      const std::uint16_t t = generation_template_[g];
      const std::uint32_t index =
          add_body(world_, t, x, y, angle, 0.0, -def_.fill.inlet_velocity, 0.0, scale);
      --remaining_[g];
      ++inserted_;
      --budget;
      ++results_.filled_count[t];
      results_.filled_mass[t] += world_.bodies.mass[index];
    }
  }
}

void SiloScenario::settle_check() {
  const double elapsed = world_.progress.time - phase_start_;
  const RestMeasure rest = rest_measure();
  const bool at_rest = rest.kinetic_energy_per_body < def_.settle.kinetic_energy_per_body &&
                       rest.rms_speed < def_.settle.rms_speed;
  if (elapsed < def_.settle.min_time) return;
  if (!at_rest && elapsed < def_.settle.max_time) return;
  results_.settle_converged = at_rest;
  results_.settle_end_time = world_.progress.time;
  record_static_state();
  // Open the outlet.
  deactivate_wall(world_, layout_.outlet_plate);
  results_.discharge_start_time = world_.progress.time;
  bodies_in_silo(&initial_mass_);
  results_.peak_left.assign(layout_.left_sections.size(), 0.0);
  results_.peak_right.assign(layout_.right_sections.size(), 0.0);
  next_discharge_sample_ = world_.progress.time;
  last_discharge_sample_time_ = world_.progress.time;
  last_discharge_sample_mass_ = 0.0;
  begin_phase(Phase::discharge);
  sample_discharge(true);
}

void SiloScenario::record_static_state() {
  StaticState& s = results_.static_state;
  s.time = world_.progress.time;
  s.storage_height =
      surface_height(world_, bodies_touching(world_), -layout_.half_width, layout_.half_width, 20);
  const std::vector<std::uint32_t> numbers = body_contact_numbers(world_);
  s.circles.clear();
  double porosity = 0.0, coordination = 0.0, coordination_kept = 0.0;
  for (const MeasureCircleDef& c : def_.output.circles) {
    CircleMeasurement m = measure_circle(world_, c.centre[0], c.centre[1], c.radius, numbers);
    porosity += m.porosity_2d;
    coordination += m.coordination;
    coordination_kept += m.coordination_without_rattlers;
    s.circles.push_back(m);
  }
  const auto n = static_cast<double>(std::max<std::size_t>(1, s.circles.size()));
  s.mean_porosity_2d = porosity / n;
  s.mean_porosity_3d = porosity_3d_from_2d(s.mean_porosity_2d, def_.output.relative_compaction);
  s.mean_coordination = coordination / n;
  s.mean_coordination_without_rattlers = coordination_kept / n;
  s.contacts = count_contacts(world_);
  s.bodies_total = world_.bodies.size();
  s.bodies_in_silo = bodies_in_silo(nullptr);
  s.global_coordination =
      s.bodies_total ? 2.0 * static_cast<double>(s.contacts.body_pairs) / s.bodies_total : 0.0;
  // Bulk density over the circles: solid fraction times the mass-weighted particle density.
  double mass = 0.0, area = 0.0;
  for (std::size_t k = 0; k < world_.bodies.size(); ++k) {
    const Template& t = world_.templates[world_.bodies.template_id[k]];
    mass += world_.bodies.mass[k];
    area += t.area * world_.bodies.scale[k] * world_.bodies.scale[k];
  }
  s.solid_area = area;
  s.bulk_density = area > 0.0 ? (1.0 - s.mean_porosity_2d) * mass / area : 0.0;
  s.wall_load = wall_load();
  const std::size_t sections = layout_.left_sections.size();
  s.pressure_left.assign(sections, 0.0);
  s.pressure_right.assign(sections, 0.0);
  const std::size_t rows = std::min<std::size_t>(kStaticWindows, results_.pressure.size());
  for (std::size_t r = results_.pressure.size() - rows; r < results_.pressure.size(); ++r)
    for (std::size_t k = 0; k < sections; ++k) {
      s.pressure_left[k] += results_.pressure[r].left[k] / static_cast<double>(rows);
      s.pressure_right[k] += results_.pressure[r].right[k] / static_cast<double>(rows);
    }
}

void SiloScenario::sample_discharge(bool force) {
  if (!force && world_.progress.time + 1e-12 < next_discharge_sample_) return;
  DischargeRow row;
  row.time = world_.progress.time;
  row.bodies_in_silo = bodies_in_silo(&row.mass_in_silo);
  row.discharged_mass = results_.discharged_mass;
  const double dt = world_.progress.time - last_discharge_sample_time_;
  row.mass_flow_rate = dt > 0.0 ? (row.discharged_mass - last_discharge_sample_mass_) / dt : 0.0;
  last_discharge_sample_time_ = world_.progress.time;
  last_discharge_sample_mass_ = row.discharged_mass;
  next_discharge_sample_ += def_.output.discharge_interval;
  results_.discharge.push_back(row);
}

void SiloScenario::discharge_step_hook() {
  const Bodies& b = world_.bodies;
  const double delete_y = layout_.outlet_y - def_.silo->delete_below;
  remove_flag_.assign(b.size(), 0);
  bool any = false;
  for (std::size_t k = 0; k < b.size(); ++k) {
    if (b.y[k] >= delete_y) continue;
    remove_flag_[k] = 1;
    any = true;
    count_discharged(k);
  }
  if (any) {
    remove_bodies(world_, remove_flag_);
    after_discharges();
  }
}

Event SiloScenario::advance(std::uint64_t max_steps, StepProfile* profile) {
  if (phase_ == Phase::done) return Event::finished;
  for (std::uint64_t n = 0; n < max_steps; ++n) {
    const Phase before = phase_;
    const StepReport report = step(world_, profile);
    ++steps_in_phase_;
    last_max_speed_ = report.max_speed;
    results_.max_speed_seen = std::max(results_.max_speed_seen, report.max_speed);
    if (report.travel_per_radius > 0.25) ++results_.kinematic_warnings;
    if (report.rebuilt) remove_escaped();
    sample_pressure();
    sample_wall_load();

    switch (phase_) {
      case Phase::fill:
        if (steps_in_phase_ % kFillCheckInterval == 0) fill_step_hook();
        if (phase_ == Phase::fill && world_.progress.time - phase_start_ > def_.fill.max_time)
          throw std::runtime_error(fmt::format(
              "the fill did not finish within stages.fill.max_time = {} s ({} of {} bodies in, "
              "max speed {:.3g} m/s)",
              def_.fill.max_time, inserted_, total_to_fill_, last_max_speed_));
        break;
      case Phase::settle:
        if (steps_in_phase_ % kSettleCheckInterval == 0) settle_check();
        break;
      case Phase::discharge: {
        if (steps_in_phase_ % kDeleteCheckInterval == 0) discharge_step_hook();
        sample_discharge(false);
        const double since_open = world_.progress.time - results_.discharge_start_time;
        if (!results_.force_chain_recorded && since_open >= def_.output.force_chain_time) {
          results_.force_chain_recorded = true;
          results_.force_chain_time = world_.progress.time;
          results_.contacts_at_force_chain_time = count_contacts(world_);
          results_.bodies_at_force_chain_time = world_.bodies.size();
          return Event::force_chain_time;
        }
        const bool empty = bodies_in_silo(nullptr) == 0 && world_.bodies.size() == 0;
        const bool idle = world_.progress.time -
                              std::max(results_.last_exit_time, results_.discharge_start_time) >
                          def_.discharge.stop_after_idle;
        const bool too_long = since_open > def_.discharge.max_time;
        if (empty || idle || too_long) {
          results_.discharge_end_reason =
              empty ? "silo empty" : (idle ? "flow stopped" : "stages.discharge.max_time reached");
          results_.discharge_end_time = world_.progress.time;
          sample_discharge(true);
          double mass = 0.0;
          results_.residual_count = bodies_in_silo(&mass);
          results_.residual_mass = mass;
          // Bodies neither in the silo nor deleted yet (falling below the outlet) are counted
          // as discharged: they have left the silo.
          const std::uint64_t falling = world_.bodies.size() - results_.residual_count;
          if (falling > 0) {
            double falling_mass = 0.0;
            for (std::size_t k = 0; k < world_.bodies.size(); ++k)
              falling_mass += world_.bodies.mass[k];
            falling_mass -= mass;
            results_.discharged_count += falling;
            results_.discharged_mass += falling_mass;
          }
          begin_phase(Phase::done);
          return Event::finished;
        }
        break;
      }
      case Phase::done:
        return Event::finished;
    }
    if (phase_ != before) return Event::phase_changed;
  }
  return Event::none;
}

}  // namespace gf

namespace gf {

StaticProfile static_profile(const StaticState& state, const SiloLayout& layout) {
  StaticProfile profile;
  if (state.pressure_left.empty()) return profile;
  for (std::size_t k = 0; k < layout.left_sections.size(); ++k) {
    const double h = layout.section_centre(static_cast<int>(k) + 1);
    if (h > state.storage_height) continue;
    profile.height.push_back(h);
    profile.depth.push_back(state.storage_height - h);
    profile.pressure.push_back(0.5 * (state.pressure_left[k] + state.pressure_right[k]));
  }
  return profile;
}

JanssenFit fit_static_janssen(const StaticProfile& profile, const StaticState& state,
                              const SiloLayout& layout, double gravity, double wall_friction) {
  JanssenFit fit;
  fit.unit_weight = state.bulk_density * std::abs(gravity);
  fit.wall_friction = wall_friction;
  fit.half_width = layout.half_width;
  if (profile.depth.empty() || !(wall_friction > 0.0)) return fit;
  fit.valid = true;
  fit.lateral_ratio = fit_janssen_ratio(profile.depth, profile.pressure, fit.unit_weight,
                                        layout.half_width, wall_friction);
  return fit;
}

double case_wall_friction(const World& world, const CaseDef& def) {
  if (!def.silo || def.generation.empty()) return 0.0;
  const int t = find_template(world, def.generation.front().template_name);
  const int wm = world.materials.find(def.silo->wall_material);
  if (t < 0 || wm < 0) return 0.0;
  return world.materials
      .wall_pairs[world.materials.index(world.templates[static_cast<std::size_t>(t)].material,
                                        static_cast<std::size_t>(wm))]
      .case_friction;
}

namespace {

// The densest packing fraction a poured pack of disks or grains reaches (random close packing
// of disks is 0.82-0.86; the paper's own packs are 0.85-0.86): a fill that needs more than this
// of the silo's interior cannot be poured into it.
constexpr double kMaxPackingFraction = 0.86;

// Refuses a generation whose bodies cannot fit into the silo, and measurement circles that do
// not lie inside it, before anything runs.
void check_fits_silo(const CaseDef& def, const SiloLayout& layout, const World& world) {
  const SiloDef& silo = *def.silo;
  double solid = 0.0;  // m^2, the generated bodies' area (a spread s scales the mean by 1 + s^2/3)
  std::uint64_t bodies = 0;
  for (const GenerationDef& g : def.generation) {
    const int t = find_template(world, g.template_name);
    if (t < 0) continue;  // named by the scenario
    const double mean_scale2 = 1.0 + g.size_spread * g.size_spread / 3.0;
    solid += static_cast<double>(g.count) * world.templates[static_cast<std::size_t>(t)].area *
             mean_scale2;
    bodies += static_cast<std::uint64_t>(g.count);
  }
  const double hopper = (layout.half_width + layout.outlet_half_width) * -layout.outlet_y;
  const double interior = hopper + 2.0 * layout.half_width * layout.top_y;
  if (solid > kMaxPackingFraction * interior)
    throw DefinitionError(
        "generation",
        fmt::format("{} bodies of {:.4g} m^2 in all cannot fit into the silo: its interior up to "
                    "the top of its walls (silo.cylinder_height + silo.extra_wall_height = "
                    "{:.4g} m, silo.half_width = {:.4g} m, the hopper included) is {:.4g} m^2, "
                    "which holds at most {:.4g} m^2 of bodies at a packing fraction of {:.2f}; "
                    "use fewer bodies or a larger silo",
                    bodies, solid, layout.top_y, layout.half_width, interior,
                    kMaxPackingFraction * interior, kMaxPackingFraction));
  for (std::size_t i = 0; i < def.output.circles.size(); ++i) {
    const MeasureCircleDef& c = def.output.circles[i];
    const bool inside = std::abs(c.centre[0]) + c.radius <= silo.half_width &&
                        c.centre[1] - c.radius >= layout.outlet_y &&
                        c.centre[1] + c.radius <= layout.top_y;
    if (!inside)
      throw DefinitionError(
          fmt::format("output.circles[{}]", i),
          fmt::format("the circle (centre [{:.4g}, {:.4g}] m, radius {:.4g} m) must lie inside "
                      "the silo: |x| + radius <= silo.half_width = {:.4g} m, and between the "
                      "outlet (y = {:.4g} m) and the top of the walls (y = {:.4g} m)",
                      c.centre[0], c.centre[1], c.radius, silo.half_width, layout.outlet_y,
                      layout.top_y));
  }
}

}  // namespace

World build_case_world(const CaseDef& def, SiloLayout* layout) {
  WorldDef world_def = def.world;
  SiloLayout made;
  if (def.silo) {
    made = make_silo(*def.silo, world_def.walls);
    if (layout) *layout = made;
  }
  std::vector<double> min_scale(world_def.templates.size(), 1.0);
  for (std::size_t g = 0; g < def.generation.size(); ++g) {
    for (std::size_t t = 0; t < world_def.templates.size(); ++t)
      if (world_def.templates[t].name == def.generation[g].template_name)
        min_scale[t] = std::min(min_scale[t], 1.0 - def.generation[g].size_spread);
  }
  World world = build_world(world_def, min_scale);
  if (def.silo) check_fits_silo(def, made, world);
  for (std::size_t k = 0; k < def.bodies.size(); ++k) {
    const BodyDef& b = def.bodies[k];
    const int t = find_template(world, b.template_name);
    if (t < 0)
      throw DefinitionError(fmt::format("bodies[{}].template", k),
                            fmt::format("unknown template \"{}\"", b.template_name));
    add_body(world, static_cast<std::uint16_t>(t), b.position[0], b.position[1], b.angle,
             b.velocity[0], b.velocity[1], b.angular_velocity);
  }
  return world;
}

}  // namespace gf
