// Plain definitions of a simulation, in SI units: what a case file says, after validation.
//
// io/case.cpp turns JSON into these structs; the engine builds its World from them and never sees
// JSON. Every field has the default a case gets when it omits the key (cases/README.md lists them).
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace gf {

// A definition the engine cannot accept. `path` names the place in the case's vocabulary
// (for example "integration.time_step" or "templates.grain.pebbles[1].radius"), so the CLI can
// point at the key in the case file.
struct DefinitionError : std::invalid_argument {
  std::string path;
  DefinitionError(std::string key_path, const std::string& message)
      : std::invalid_argument(key_path + ": " + message), path(std::move(key_path)) {}
};

// A surface material: bodies' pebbles and walls both carry one.
struct MaterialDef {
  std::string name;
  double density = 0.0;           // kg/m^3 (unused for walls); 2D: mass = density * area * 1 m
  double normal_stiffness = 0.0;  // kn, N/m (entity value, combined per pair; see PairDef)
  double shear_stiffness = 0.0;   // ks, N/m
  double friction = 0.0;          // Coulomb coefficient, dimensionless
  double local_damping = 0.0;     // PFC local damping alpha in [0, 1), for bodies of this material
};

// How the entity stiffnesses of two materials become the stiffness of their contact.
enum class StiffnessCombination {
  series,   // kn = kn_a kn_b / (kn_a + kn_b), as PFC inherits them (default)
  contact,  // the values given are contact-level: same-material pairs use them as they are,
            // mixed pairs need an explicit PairDef
};

// Explicit contact-level parameters for one pair of materials; overrides the combination rule.
struct PairDef {
  std::string material_a, material_b;
  std::optional<double> normal_stiffness, shear_stiffness, friction;  // N/m, N/m, -
};

// Optional viscous dashpots in the contact (off in the paper's cases).
struct ViscousDampingDef {
  bool enabled = false;
  double normal_ratio = 0.0;  // zeta_n, fraction of critical damping c_crit = 2 sqrt(m* kn)
  double shear_ratio = 0.0;   // zeta_s, likewise with ks
};

// One disk of a particle template, in the template's own frame (m). The template is re-centred on
// the centroid of the union of its pebbles when it is built.
struct PebbleDef {
  double x = 0.0, y = 0.0, radius = 0.0;
};

enum class BodyKind : std::uint8_t { disk, clump };

struct TemplateDef {
  std::string name;
  std::string material;
  std::vector<PebbleDef> pebbles;  // one for a disk
  // Output label: "grain", "disk", "dust" or free text; used for colouring and counts.
  std::string label;
};

enum class WallMotion : std::uint8_t { fixed, translate, rotate };

struct WallDef {
  std::string name;
  std::array<double, 2> start{}, end{};  // m
  std::string material;
  WallMotion motion = WallMotion::fixed;
  std::array<double, 2> velocity{};  // m/s, for translate (rotate also translates its pivot)
  double angular_velocity = 0.0;     // rad/s, counter-clockwise, for rotate
  std::array<double, 2> pivot{};     // m, centre of rotation
  std::string group;                 // free tag, e.g. "left_section_3" or "outlet_plate"
};

enum class DampingMode : std::uint8_t {
  per_component,  // F_k <- F_k (1 - alpha sign(F_k v_k)) for each degree of freedom (PFC)
  vector,         // F <- F (1 - alpha sign(F . v)) on the force vector
};

// How contact forces reach the bodies (contact/forces.cpp). Both give the same bits at any
// thread count.
enum class ForceStrategy : std::uint8_t {
  colored,  // colour by colour, each contact adds to both bodies (no body twice in a colour)
  gather,   // each contact stores its force; each body sums its own contacts in a fixed order
};

// Everything the engine needs to build a world; particles are added by the scenario.
struct WorldDef {
  std::vector<MaterialDef> materials;
  std::vector<PairDef> pairs;
  StiffnessCombination stiffness_combination = StiffnessCombination::series;
  ViscousDampingDef viscous;
  std::vector<TemplateDef> templates;
  std::vector<WallDef> walls;
  std::array<double, 2> gravity{0.0, -9.81};  // m/s^2
  DampingMode damping_mode = DampingMode::per_component;
  bool damp_gravity = true;  // gravity inside the damped force (PFC) or added after damping
  // Domain box (m): the cell grid covers it; bodies outside are counted as escaped.
  std::array<double, 2> domain_min{-1.0, -1.0}, domain_max{1.0, 1.0};
  // Time step: if set it is used (and refused above the stable limit), otherwise
  // safety_factor * critical.
  std::optional<double> time_step;  // s
  // 0.5 from the speed-against-error sweep (bench/RESULTS.md): within the seed-to-seed noise of
  // a 0.05 reference; disk packs lose stability near 0.7 (a rotational mode).
  double safety_factor = 0.5;
  // Verlet skin (m) added to the interaction range; 0 means "choose": for disks 0.8 x the largest
  // pebble radius (a narrower skin rebuilds every few steps in a discharge); with clumps 0.25 x
  // (a grain's neighbours put many pebble pairs within a wide skin that never touch). Each is
  // the least CPU time per step in the sweeps of bench/RESULTS.md, section 3.
  double skin = 0.0;
  // Re-sort bodies in spatial order every this many pair-list rebuilds (0: never).
  int sort_interval = 50;
  // Adaptive skin: a pebble that moves fast at a rebuild (a falling grain, dust in a jet) gets
  // a halo of this many steps of its travel instead of half the skin, so that it does not force
  // a rebuild every few steps (0: uniform skin). 20 rather than 10: fewer rebuilds of the
  // discharging ball silo for few more pairs (bench/RESULTS.md, section 3).
  int adaptive_skin_steps = 20;
  ForceStrategy force_strategy = ForceStrategy::gather;
  // Multi-rate integration (core/world.h, RateClasses): bodies whose own stable step is below
  // a quarter of the largest template's are sub-stepped. false forces one global step.
  bool multi_rate = true;
  // Fast sub-steps per step; 0 = automatic, ceil(dt / (fast_safety_factor x fast limit)), or,
  // with nested sub-steps, of the coarse fast contacts' limit.
  int substeps = 0;
  // Inner sub-steps per fast sub-step for the fast contacts that need them (RateClasses): 0 =
  // automatic (nested when the fast contacts' limits differ by kFineRatio or more), 1 = one level
  // (every fast contact at dt / substeps).
  int inner_substeps = 0;
  // The sub-step's fraction of the fast class's limit. Lower than safety_factor by default: a
  // dust disk in a pore touches several grains and dust at once, and at 0.5 of the one-contact
  // limit the small_clump pack does not come to rest (it does at 0.25; bench/RESULTS.md).
  double fast_safety_factor = 0.25;
};

// ----- Scenario (silo pipeline)
// -------------------------------------------------------------------

// Geometry of a 2D flat silo with a symmetric hopper, as in Feng & Yuan (2019), Fig. 1.
struct SiloDef {
  double half_width = 0.25;           // m, half of the cylinder width
  double cylinder_height = 1.0;       // m, cylinder from the hopper transition (y = 0) upward
  double extra_wall_height = 0.5;     // m, walls continued above the cylinder to hold the fill
  double hopper_half_angle_deg = 60;  // degrees from the vertical
  double outlet_width = 0.04;         // m
  int sections_per_side = 10;         // pressure sections on each cylinder wall
  std::string wall_material;
  double delete_below = 0.1;  // m below the outlet where discharged bodies are removed
  // A lid on top of the extension walls: it keeps in the bodies (dust above all) that impacts
  // throw up during the fill. It is far above the fill surface and touches nothing otherwise.
  bool lid = true;
};

// A body population the fill stage creates.
struct GenerationDef {
  std::string template_name;
  std::int64_t count = 0;
  // Size scaling: each body's template is scaled by a factor drawn uniformly in
  // [1 - size_spread, 1 + size_spread] (0 = monodisperse, as the paper).
  double size_spread = 0.0;
};

enum class FillMode : std::uint8_t { central, rain };

struct FillDef {
  FillMode mode = FillMode::central;
  double inlet_width = 0.1;     // m, width of the central inlet (central mode)
  double inlet_height = 0.1;    // m, height of the insertion band
  double drop_height = 0.05;    // m, gap between the pack's surface and the bottom of the band
  double insertion_rate = 0;    // bodies/s; 0: as fast as the inlet band admits
  double inlet_velocity = 0.0;  // m/s downward initial speed
  double friction = 0.0;        // inter-particle friction during the fill (paper: 0)
  double max_time = 60.0;       // s, the fill fails if not done by then
  // m/s: the fill ends when all are in and the mass-weighted rms speed, sqrt(2 KE / M), is below
  // it (a mass-weighted measure, so that a few rattling dust disks do not hold the fill up).
  double settle_speed = 0.05;
  std::uint64_t seed = 1;
};

struct SettleDef {
  // The pack is at rest when the kinetic energy per body is below this (J per body; per unit
  // thickness) and the mass-weighted rms speed sqrt(2 KE / M) below rms_speed.
  double kinetic_energy_per_body = 1e-7;  // J
  double rms_speed = 0.01;                // m/s
  double min_time = 0.2;                  // s
  double max_time = 20.0;                 // s
};

struct DischargeDef {
  double max_time = 120.0;       // s
  double stop_after_idle = 1.0;  // s without any body leaving ends the discharge
};

struct MeasureCircleDef {
  std::array<double, 2> centre{};  // m
  double radius = 0.0;             // m
};

struct PaperValues {
  // Values the case lists from the paper, for the comparison in summary.json.
  std::optional<double> storage_height, discharge_time, porosity_3d, coordination_number,
      contacts_at_force_chain_time;
  std::vector<std::pair<int, double>> peak_pressure;       // monitor point -> Pa (simulation)
  std::vector<std::pair<int, double>> peak_pressure_test;  // monitor point -> Pa (experiment)
};

struct OutputDef {
  double pressure_interval = 0.01;   // s, averaging window of pressure.csv
  double discharge_interval = 0.05;  // s, sampling of discharge.csv
  double snapshot_interval = 0.5;    // s, VTK snapshots (0: none)
  bool vtk_binary = true;
  double force_chain_time = 2.4;   // s after the outlet opens
  double checkpoint_interval = 0;  // s of wall-clock between checkpoints (0: only on signal)
  std::vector<MeasureCircleDef> circles;
  double relative_compaction = 0.0;  // D_r of Eq. 37
};

// A body placed explicitly by the case (verification cases, small scenes).
struct BodyDef {
  std::string template_name;
  std::array<double, 2> position{};  // m
  double angle = 0.0;                // rad
  std::array<double, 2> velocity{};  // m/s
  double angular_velocity = 0.0;     // rad/s
};

// A plain run: explicit bodies, for a fixed simulated time (no silo stages).
struct PlainRunDef {
  double duration = 0.0;  // s
};

struct CaseDef {
  std::string name;
  WorldDef world;
  std::vector<BodyDef> bodies;           // explicit bodies, checked for overlap
  bool allow_initial_overlap = false;    // otherwise an overlapping start is an error
  std::optional<PlainRunDef> plain_run;  // a case has either plain_run or silo stages
  std::optional<SiloDef> silo;           // generates walls; cases without it give walls explicitly
  std::vector<GenerationDef> generation;
  FillDef fill;
  SettleDef settle;
  DischargeDef discharge;
  OutputDef output;
  PaperValues paper;
};

}  // namespace gf
