// The silo study as data-driven stages (Feng & Yuan 2019, sections 4.1-4.3):
//
//   fill      bodies created without overlap in an inlet band above the pack (central inlet, or
//             a full-width rain), inter-particle friction set to the fill's value (paper: 0),
//             until every body is in and the pack has nearly stopped moving;
//   settle    the case's friction restored; run until the pack is at rest (kinetic energy and
//             speed criteria); the static state is measured (storage height, porosity and
//             coordination in the measurement circles, contacts, static wall pressures);
//   discharge the outlet plate removed; bodies below the outlet deleted and counted; ends when
//             no body has left for a while or the silo is empty.
//
// Wall pressures are sampled on every step into fixed averaging windows. The scenario changes
// the world only between steps and in index order, never inside a step. It writes no files:
// io/ reads the results.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "engine/measure.h"
#include "engine/silo.h"
#include "engine/step.h"

namespace gf {

enum class Phase : std::uint8_t { fill, settle, discharge, done };
const char* phase_name(Phase phase);

struct PressureRow {
  double time = 0.0;                // s, end of the averaging window
  std::vector<double> left, right;  // Pa per section, section 1 first
};

struct DischargeRow {
  double time = 0.0;  // s
  std::uint64_t bodies_in_silo = 0;
  double mass_in_silo = 0.0;     // kg per m thickness
  double discharged_mass = 0.0;  // kg per m
  double mass_flow_rate = 0.0;   // kg/s per m, over the last sampling interval
};

// The walls' load, sampled every output.discharge_interval through the whole run.
struct WallLoadRow {
  double time = 0.0;  // s
  WallLoad load;
};

struct StaticState {
  double time = 0.0;
  double storage_height = 0.0;  // m above the hopper transition
  std::vector<CircleMeasurement> circles;
  double mean_porosity_2d = 0.0, mean_porosity_3d = 0.0;
  double mean_coordination = 0.0, mean_coordination_without_rattlers = 0.0;
  ContactCounts contacts;
  double global_coordination = 0.0;                   // 2 x body pairs / bodies
  std::vector<double> pressure_left, pressure_right;  // Pa, averaged over the last windows
  std::uint64_t bodies_in_silo = 0, bodies_total = 0;
  double solid_area = 0.0;    // m^2 of all bodies
  double bulk_density = 0.0;  // kg/m^3, mean over the measurement circles
  WallLoad wall_load;         // just before the opening
};

struct SiloResults {
  std::vector<std::string> template_names;
  std::vector<std::uint64_t> filled_count;  // per template
  std::vector<double> filled_mass;          // per template, kg per m
  double fill_end_time = 0.0, settle_end_time = 0.0;
  bool settle_converged = false;
  StaticState static_state;
  double discharge_start_time = 0.0;
  double last_exit_time = 0.0;       // s, the last body leaving (absolute)
  double time_to_95_percent = -1.0;  // s after the opening, -1 if never reached
  double discharge_end_time = 0.0;
  std::string discharge_end_reason;
  std::uint64_t discharged_count = 0, residual_count = 0, lost_count = 0;
  double discharged_mass = 0.0, residual_mass = 0.0, lost_mass = 0.0;
  std::vector<double> peak_left, peak_right;  // Pa, max of the window averages in discharge
  bool force_chain_recorded = false;
  double force_chain_time = 0.0;
  ContactCounts contacts_at_force_chain_time;
  std::uint64_t bodies_at_force_chain_time = 0;
  std::vector<PressureRow> pressure;
  std::vector<DischargeRow> discharge;
  std::vector<WallLoadRow> wall_load;
  std::uint64_t kinematic_warnings = 0;  // steps where a body moved > 1/4 of the smallest radius
  double max_speed_seen = 0.0;
};

enum class Event : std::uint8_t { none, phase_changed, force_chain_time, finished };

class SiloScenario {
 public:
  SiloScenario(World& world, const CaseDef& def, SiloLayout layout);

  // Advances at most max_steps steps; stops early at an event. Throws std::runtime_error when
  // the run cannot go on (a stage past its time limit, non-finite state).
  Event advance(std::uint64_t max_steps, StepProfile* profile = nullptr);

  Phase phase() const { return phase_; }
  const SiloResults& results() const { return results_; }
  const SiloLayout& layout() const { return layout_; }
  double phase_start_time() const { return phase_start_; }
  // Simulated time by which the current phase is expected to end (for progress and ETA).
  double phase_target_time() const;
  std::uint64_t bodies_to_fill() const { return total_to_fill_; }
  std::uint64_t bodies_inserted() const { return inserted_; }
  // The settle stage's rest criterion, measured now: kinetic energy per body (J, per m of
  // thickness) and the mass-weighted rms speed sqrt(2 KE_translational / M) (m/s).
  struct RestMeasure {
    double kinetic_energy_per_body, rms_speed;
  };
  RestMeasure rest_measure() const;

  // Checkpoints (io/checkpoint.cpp): calls f(member, ...) once with every member that changes as
  // the run goes on, so that a scenario restored into a freshly built one (same case, same world)
  // continues exactly as the original. The rest is derived from the case by the constructor.
  template <class F>
  void visit_state(F&& f) {
    visit_state_of(*this, f);
  }
  template <class F>
  void visit_state(F&& f) const {
    visit_state_of(*this, f);
  }

 private:
  template <class Self, class F>
  static void visit_state_of(Self& s, F& f) {
    f(s.phase_, s.phase_start_, s.results_, s.remaining_, s.total_to_fill_, s.inserted_,
      s.rng_state_, s.last_max_speed_, s.pressure_sum_left_, s.pressure_sum_right_,
      s.pressure_samples_, s.pressure_window_end_, s.next_discharge_sample_,
      s.last_discharge_sample_time_, s.last_discharge_sample_mass_, s.initial_mass_,
      s.steps_in_phase_, s.next_wall_load_sample_);
  }
  void fill_step_hook();
  void settle_check();
  void discharge_step_hook();
  void sample_pressure();
  void sample_discharge(bool force);
  void sample_wall_load();
  WallLoad wall_load() const;
  void begin_phase(Phase phase);
  void record_static_state();
  void remove_escaped();
  void count_discharged(std::size_t body);  // one body leaves through the outlet
  void after_discharges();                  // the exit times, once a step's bodies are out
  std::uint64_t bodies_in_silo(double* mass) const;
  double next_uniform();

  World& world_;
  const CaseDef& def_;
  SiloLayout layout_;
  Phase phase_ = Phase::fill;
  double phase_start_ = 0.0;
  SiloResults results_;
  std::vector<std::uint64_t> remaining_;  // per generation entry
  std::vector<std::uint16_t> generation_template_;
  std::uint64_t total_to_fill_ = 0, inserted_ = 0;
  std::uint64_t rng_state_;
  double max_bounding_radius_ = 0.0;
  double last_max_speed_ = 0.0;
  // Pressure window accumulation.
  std::vector<double> pressure_sum_left_, pressure_sum_right_;
  std::uint64_t pressure_samples_ = 0;
  double pressure_window_end_ = 0.0;
  double next_discharge_sample_ = 0.0;
  double last_discharge_sample_time_ = 0.0, last_discharge_sample_mass_ = 0.0;
  double initial_mass_ = 0.0;
  std::uint64_t steps_in_phase_ = 0;
  double next_wall_load_sample_ = 0.0;
  std::vector<std::size_t> cylinder_walls_, hopper_walls_;
  std::vector<std::uint8_t> remove_flag_;
  std::vector<std::uint32_t> strays_;  // pebbles inside the inlet band (fill; scratch)
  // A fill batch waits while more pebbles than this are in the band (the last batch is still
  // falling through it); fewer are filled around, at least kStrayClearance (m) from each. The
  // dust bounces (restitution ~0.95 under local damping 0.05): with a small limit, the dust
  // disks hopping on the surface would hold the paper's clump fill up.
  static constexpr std::size_t kMaxStrays = 256;
  static constexpr double kStrayClearance = 1e-3;
};

}  // namespace gf

namespace gf {

// The static wall pressure profile of a settled silo, under its fill surface: per section
// centre, its height above the hopper transition and depth below the surface (m), and the mean
// of the two walls' pressures (Pa).
struct StaticProfile {
  std::vector<double> height, depth, pressure;
};
StaticProfile static_profile(const StaticState& state, const SiloLayout& layout);

// Janssen's slot curve (engine/measure.h) least-squares fitted to a static profile for a given
// wall friction, with the pack's measured unit weight gamma = bulk density x |g|.
struct JanssenFit {
  bool valid = false;          // a profile and a positive wall friction
  double lateral_ratio = 0.0;  // K, fitted
  double unit_weight = 0.0;    // N/m^3
  double wall_friction = 0.0;
  double half_width = 0.0;  // m, the slot's hydraulic radius
  double p_infinity() const { return unit_weight * half_width / wall_friction; }  // Pa
};
JanssenFit fit_static_janssen(const StaticProfile& profile, const StaticState& state,
                              const SiloLayout& layout, double gravity, double wall_friction);

// The case's grain-wall friction coefficient: the first generated template's material against
// the silo's wall material (0 without a silo or a generation).
double case_wall_friction(const World& world, const CaseDef& def);

// Builds the world a case describes: its walls plus the silo's (when it has one), the time step
// from the smallest body the generation can create, and the explicit bodies. `layout` receives
// the silo's layout when there is one.
World build_case_world(const CaseDef& def, SiloLayout* layout);

}  // namespace gf
