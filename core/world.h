// The world: all simulation state as structure-of-arrays, owned in one place.
//
// Layout (dense indices; a body's pebbles are contiguous and in body order):
//
//   bodies   b = 0 .. B-1 : x y angle vx vy omega | fx fy torque | mass inv_mass inertia ... | id
//                              |
//   pebbles  p = first_pebble[b] .. first_pebble[b] + pebble_count[b] - 1
//                           : body offset_x offset_y radius material | x y (world, per step)
//
//   walls    w = 0 .. W-1   : segment, motion, material, accumulated force
//   pairs    the Verlet candidate list with contact history, coloured (core/pair_list.h)
//
// Stable body ids survive re-sorting and deletion; dense indices do not. Structural changes
// (insertion, deletion, re-sorting) happen between steps in one serial place (world.cpp), which
// keeps results identical at any thread count.
//
// The rest of the world is grouped by lifetime: settings (WorldSettings, fixed when the world is
// built), scene (SceneInfo: derived from the definition and the body set), progress
// (WorldProgress: the clock and the counters later steps read), list_state (ListState: whether
// the pair list still holds), rates (RateClasses: the multi-rate classes, grouped the same way),
// kernel_choice, near_choice and balance (speed choices that change no number), stats (WorldStats)
// and scratch (BroadphaseScratch: a list build's).
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "core/cell_grid.h"
#include "core/defs.h"
#include "core/materials.h"
#include "core/pair_list.h"
#include "core/parallel.h"
#include "core/templates.h"

namespace gf {

using Vec2 = Eigen::Vector2d;

struct Bodies {
  // Hot: touched every step.
  std::vector<double> x, y, angle;           // centroid (m), orientation (rad)
  std::vector<double> cos_angle, sin_angle;  // rotation of the body frame, kept with the angle
  std::vector<double> vx, vy, omega;         // m/s, rad/s; leapfrog: at the half step t - dt/2
  std::vector<double> fx, fy, torque;  // contact force (N per m thickness) and torque (N m / m)
  std::vector<double> inv_mass, inv_inertia;
  std::vector<double> local_damping;  // PFC alpha of the body's material
  // Cold.
  std::vector<double> mass, inertia;  // kg (per m thickness), kg m^2
  std::vector<std::uint32_t> first_pebble;
  std::vector<std::uint16_t> pebble_count;
  std::vector<std::uint16_t> template_id;
  std::vector<float> scale;       // size scale applied to the template
  std::vector<std::uint32_t> id;  // stable id

  std::size_t size() const { return x.size(); }
};

struct Pebbles {
  std::vector<double> x, y;                // world position (m), refreshed after integration
  std::vector<double> radius;              // m
  std::vector<double> offset_x, offset_y;  // body frame (m), relative to the body centroid
  std::vector<std::uint32_t> body;         // owner (dense body index)
  std::vector<std::uint16_t> material;
  std::vector<std::uint8_t> slot;              // index within its body
  std::vector<double> x_at_build, y_at_build;  // positions at the last pair-list build
  // m: this pebble's share of the Verlet skin since the last build (broadphase/broadphase.h):
  // half the skin, more for a pebble that was moving fast. The list holds every pair within
  // radius_a + halo_a + radius_b + halo_b, so it stays complete while no pebble has moved
  // further than its own halo.
  std::vector<double> halo;
  // m, while the near pairs are valid (PairList::near_valid): how far this pebble may move from
  // where the list was built before the near pairs must be found again (its near halo less the
  // distance it had moved at the near refresh: broadphase/near_pairs.h).
  std::vector<double> near_allow;

  std::size_t size() const { return x.size(); }
};

struct Walls {
  std::vector<double> x0, y0, x1, y1;  // current end points (m)
  std::vector<std::uint16_t> material;
  std::vector<std::uint8_t> motion;              // WallMotion
  std::vector<double> vx, vy, omega;             // m/s, rad/s
  std::vector<double> pivot_x, pivot_y;          // m
  std::vector<std::uint8_t> active;              // 0 once removed (an opened outlet plate)
  std::vector<std::uint8_t> cap_start, cap_end;  // end point acts as a contact (free corner)
  // Accumulated over the last step: force the wall receives (N/m) and moment about its pivot.
  std::vector<double> force_x, force_y, moment;
  std::vector<double> x0_at_build, y0_at_build, x1_at_build, y1_at_build;
  std::vector<std::string> name, group;

  std::size_t size() const { return x0.size(); }
  // True if an active wall moves (translates or rotates).
  bool any_moving() const {
    for (std::size_t k = 0; k < size(); ++k)
      if (active[k] && motion[k] != static_cast<std::uint8_t>(WallMotion::fixed)) return true;
    return false;
  }
};

// Multi-rate integration. Bodies whose own stable step is far below the others' (the paper's
// dust: 0.5 mm, density 2000, kn 3.2e6) form the fast class. A step is an impulse multiple-time-
// step scheme in the PFC leapfrog's kick-drift form: the contacts among slow bodies are evaluated
// once and kick the slow bodies by dt; then `substeps` sub-steps of h = dt / substeps evaluate
// the contacts that involve a fast body, and kick and drift by h the fast bodies and their slow
// partners (the slow bodies those contacts touch); last, the other slow bodies drift by dt.
// A partner's slow kick is taken with its first sub-step's kick, after that sub-step's contacts,
// so that every contact reads the velocity that moved the bodies since it was last evaluated (its
// shear spring grows by that velocity times its interval); between steps a partner holds its mean
// velocity over the step, for the same reason (State::swing_vx below). Every contact force acts on
// both of its sides over the same interval, so momentum is exchanged exactly, and with one sub-step
// the scheme is the single-rate step (to rounding: tests/test_multirate.cpp). A scene without a
// fast class uses none of this (Config::active false). Its members are grouped by lifetime:
// Config (the settings), State (carried across steps, checkpointed), Lists (derived at each list
// build), Scratch (within a step or a build) and Stats (the last step's maxima).
struct RateClasses {
  // A slot's partner index for a fast body (Lists::coarse_slot_partner, fine_slot_partner,
  // CoarseMotion::partner).
  static constexpr std::uint32_t kNotPartner = 0xffffffffu;

  // The coarse level's moving slots [fine_partner_slots, coarse_slot_body.size()) as a compact
  // copy that the coarse sub-steps advance in vector loops (engine/integrate.cpp,
  // move_coarse_slots): slot fine_partner_slots + i is entry i. Their bodies are scattered over the
  // pack (the dust and about every fifth grain): on the body arrays, each of the ~20 values a move
  // reads or writes would come in on a cache line of its own. Each move sums the entries' coarse
  // contacts into fx, fy, torque here and places the listed pebbles here; the coarse contacts read
  // the copy too, so everything goes back to the body and pebble arrays at the step's last move
  // only. The same operations in the same order as a move on the body arrays: same bits.
  // CoarseMotion is what a list build makes of the copy (Lists::coarse_motion), CoarseCopy what
  // a step moves in it (Scratch::coarse_copy).
  struct CoarseMotion {
    // Made at each list build: per entry its body, partner index (kNotPartner: a fast body) and
    // 1.0 for a partner, 0.0 for a fast body (a select mask for the vector loop), the body's
    // constants; per listed pebble of the entries (in entry order, entry i's at pebble_start[i]
    // .. pebble_start[i + 1]), its index, entry and offset (m).
    std::vector<std::uint32_t> body, partner;
    std::vector<double> is_partner, inv_mass, inv_inertia, mass, alpha;
    std::vector<std::uint32_t> pebble_start, pebble, pebble_entry;
    std::vector<double> offset_x, offset_y;
    // m, per pebble of the copy (CoarseCopy::pebble_x's order): the radii the coarse contacts
    // read. inv_mass holds after the entries the kick-only slots' bodies (as CoarseCopy's x).
    std::vector<double> pebble_radius;
    // Per pair of the fast block (k - PairList::fast_pair_begin), its pebbles and bodies as
    // places in the copy, and 1.0 for a coarse pair (0.0 and places 0 for a fine one: the coarse
    // contacts' vector loop runs over the whole block and drops those lanes); per coarse wall
    // pair (in coarse_wall_pairs' order), its pebble and body.
    std::vector<std::uint32_t> block_pebble_a, block_pebble_b, block_body_a, block_body_b;
    std::vector<double> block_in_set;
    std::vector<std::uint32_t> wall_pebble, wall_body;
    std::size_t size() const { return body.size(); }
  };
  struct CoarseCopy {
    // Over a step (loaded after the partners' slow kick): the pose, velocity, the coarse
    // contacts' accumulated force (N/m, N m/m) and a partner's force share to damp.
    std::vector<double> x, y, angle, cos_angle, sin_angle, vx, vy, omega, fx, fy, torque;
    std::vector<double> share_fx, share_fy, share_torque;
    // The coarse contacts read this copy, not the body arrays (contact/forces.cpp,
    // coarse_contacts_on_copy), so that a move writes nothing back but on the step's last one:
    // the columns x, y, vx, vy, omega (and CoarseMotion::inv_mass) hold after the moving entries
    // [0, CoarseMotion::size()) the kick-only slots' bodies (coarse slots [0, fine_partner_slots):
    // the fine partners, which move on the inner sub-steps and are copied in after them);
    // pebble_x, pebble_y (and CoarseMotion::pebble_radius) hold the pebbles the coarse contacts
    // read: the entries' listed ones (in the order of CoarseMotion::pebble), then the kick-only
    // slots' listed ones (coarse_pebbles up to coarse_pebble_start[fine_partner_slots]).
    std::vector<double> pebble_x, pebble_y;
  };

  // Settings: set when the world is built (build_world, configure_fast_levels, which the
  // benchmark also calls to compare schemes on one start state); every step reads them.
  struct Config {
    bool active = false;
    int substeps = 1;  // fast sub-steps per step (the coarse level)
    // Nested sub-steps. The fast class's contacts are not all as stiff against its mass: a dust
    // disk on a grain (paper_clump) has a limit 3.3 times a dust-dust or dust-wall contact's. With
    // inner_substeps > 1, each of the `substeps` sub-steps (the coarse level, h = dt / substeps)
    // is split into inner_substeps inner ones. The fast bodies with a contact of a kind that needs
    // the inner step (fine_pair_kind, fine_wall_kind: within kFineRatio of the class's shortest
    // limit), the contacts that involve them and the partners those touch move on the inner
    // sub-steps; the other fast pairs (coarse pairs: dust on grains) are evaluated once per coarse
    // sub-step, their bodies kick and drift by h, and the fine partners they touch receive their
    // impulse as one kick, as the partners receive their slow force once per step. A scene whose
    // fast contacts all need the shortest step keeps one level (inner_substeps 1).
    int inner_substeps = 1;
    double fast_safety_factor = 0.25;          // the sub-steps' fraction of their limits
    int requested_substeps = 0;                // integration.substeps (0: derived)
    double coarse_critical_dt = 0.0;           // s, the coarse fast contacts' limit (inf: none)
    std::string coarse_limit;                  // which contact sets it
    std::vector<double> pair_kind_limit;       // s, per template pair a * templates + b
    std::vector<double> wall_kind_limit;       // s, per template against the walls
    std::vector<std::uint8_t> fine_pair_kind;  // per template pair: 1 if it needs the inner step
    std::vector<std::uint8_t> fine_wall_kind;  // per template
    double slow_critical_dt = 0.0;             // s, limit of the contacts among slow bodies
    double fast_critical_dt = 0.0;             // s, limit of the contacts that involve a fast body
    std::string slow_limit, fast_limit;        // which contacts set them
    std::vector<std::uint8_t> template_fast;   // per template: 1 if its bodies are fast
    double slow_min_radius = 0.0, fast_min_radius = 0.0;  // m, smallest pebble of each class
  };

  // State: carried from one step to the next and written in checkpoints (io/checkpoint.cpp);
  // the per-body columns are permuted and compacted with the bodies (core/world.cpp).
  struct State {
    // The fast bodies and their partners move on the sub-steps, so their contacts are evaluated
    // up to one step's travel ahead of the positions the skin check saw. fast_margin (m) is how
    // far a fast body may travel within the next step: twice dt times the larger of the fastest
    // fast body and twice the fastest partner of the last step (a dust disk can be kicked to
    // those speeds within the step). A partner's margin is twice its own last step's travel (a
    // grain is 48 times heavier than a dust disk: a collision barely changes its speed). A body
    // that moves further than that within a step is counted as a skin overrun.
    double fast_margin = 0.0;
    // Per body (m, read for the fast bodies): how far it may travel within the next step, set at
    // each step's end by update_travel_margins (engine/integrate.cpp) from what can move it: twice
    // dt times the largest of its own speed bound (speed, turn times lever, and the change of
    // velocity over the last step), its fast neighbours' bounds (two pairs away: a disk at rest is
    // hit within the step), twice its partners' speeds, and the walls' it may touch. Its halo at a
    // build is this plus half the skin. Per body, so that one fast disk does not widen every disk's
    // check and force rebuilds (fast_margin above is the class-wide bound).
    std::vector<double> body_margin;
    // m: the largest (distance moved since the last build + margin - halo) over the pebbles of
    // the fast bodies and partners, set by integration; the list is complete while it is < 0.
    double fast_halo_excess = 0.0;
    // Per body (m/s, rad/s): a partner's velocity at the end of its last sub-step less its mean
    // velocity over the step, zero for every other body. The velocity a partner ends its sub-steps
    // with carries the in-step swing of its slow kick against its dust (about slow force x dt /
    // mass, while the partner stays put; a grain lying on dust ends every step at +g dt / 2), so
    // between steps the body arrays hold every body's leapfrog velocity, (x_end - x_start) / dt,
    // and the swing waits here (damp_slow_partners). The next step's slow contacts read that
    // velocity: their shear spring grows by it times dt, and it must be the velocity that moved
    // the body (with the end velocity, the springs of every grain touching dust slide by the swing
    // each step, and the wall pressures of a discharging clump silo come out high:
    // bench/RESULTS.md, section 5). So do the partners' local damping and the
    // measurements (kinetic energy, the settle criterion, output). The next kick adds a partner's
    // swing back (start_partner_step); a body that is no partner on that step gets it back where
    // the partner list is made (build_fast_lists), before it drifts with the slow bodies. State:
    // written in checkpoints, permuted with the bodies.
    std::vector<double> swing_vx, swing_vy, swing_omega;
    std::vector<std::uint32_t> swung_bodies;  // the bodies whose swing is set, increasing
    // Per body: 1 for a fast body that moved faster than an eighth of its class's smallest radius
    // per coarse sub-step at the last list build (mark_fast_movers), or at the start of a step
    // since (mark_new_fast_movers), so on the inner level until the next build. State: a restore
    // or a refresh after removals must not re-derive it from the speeds of that moment (the
    // checkpoint writes it).
    std::vector<std::uint8_t> fine_by_speed;
  };

  // Derived from the bodies and the pair list at each list build or refresh (prepare_rate_lists,
  // called by prepare_force_accumulation and prepare_after_fast_rebuild; the nested lists again
  // by remake_nested_lists), valid until the next one; not written in checkpoints (a restored
  // world derives them again).
  struct Lists {
    // Derived from the bodies and the pair list by prepare_force_accumulation (not state); dense
    // body indices in increasing order.
    std::vector<std::uint32_t> fast_bodies;
    std::vector<std::uint32_t> partner_candidates;  // slow bodies with pairs in the fast set
    std::vector<std::uint32_t> free_slow_bodies;    // the other slow bodies
    // Made at each list build (prepare_rate_lists): every fast pair and every candidate takes
    // part in the sub-steps; the slow bodies outside the fast set step with the slow step.
    std::vector<std::uint32_t> active_fast_pairs;    // pair indices, increasing
    std::vector<std::uint32_t> partner_bodies;       // candidates with an active pair
    std::vector<std::uint32_t> idle_partner_bodies;  // the other candidates
    std::vector<std::uint32_t> fast_gather_bodies;   // fast bodies and partners, merged in order
    std::vector<std::uint32_t> fast_start, fast_entries;  // their active contacts
    // Nested sub-steps (inner_substeps > 1), derived at each list build
    // (prepare_force_accumulation; every fast pair and candidate takes part): the fast pairs and
    // fast wall pairs of each level, in increasing order; the fast bodies on the inner level
    // (fine_bodies), the others (coarse_fast_bodies).
    std::vector<std::uint32_t> coarse_pairs, fine_pairs, coarse_wall_pairs, fine_wall_pairs;
    std::vector<std::uint32_t> fine_bodies, coarse_fast_bodies;
    // The gather sets, one slot per body, each slot's contacts at coarse_start / fine_start and
    // its partner index (in partner_bodies) or kNotPartner for a fast body. Coarse slots
    // [0, fine_partner_slots) are the fine partners (kicked by their coarse contacts, drifted on
    // the inner sub-steps), then the coarse fast bodies and partners in increasing body order.
    std::vector<std::uint32_t> coarse_slot_body, coarse_slot_partner, coarse_start, coarse_entries;
    std::size_t fine_partner_slots = 0;
    std::vector<std::uint32_t> fine_slot_body, fine_slot_partner, fine_start, fine_entries;
    // Per slot of each level, the pebbles its sub-steps place (coarse_pebble_start[i] ..
    // coarse_pebble_start[i + 1] index coarse_pebbles): a fast body's all, a partner's those that
    // a fast pair or fast wall pair lists (of a grain touching dust, usually one of three). The
    // other pebbles of a partner are read by no sub-step; its last sub-step places them all, for
    // the fast set's halo check and for anything that reads pebbles after the step.
    std::vector<std::uint32_t> coarse_pebble_start, coarse_pebbles, fine_pebble_start, fine_pebbles;
    CoarseMotion coarse_motion;  // the coarse level's compact copy, as the build makes it
  };

  // Scratch: written by a step for its own later stages (sized, and excess_margin set, at each
  // list build); no step reads what an earlier step left here. body_level and pebble_listed are
  // a list build's own scratch.
  struct Scratch {
    std::vector<double> fast_vx0, fast_vy0;  // m/s, per fast body (list order): at the step's start
    std::vector<double> speed_bound;         // m/s, per body: update_travel_margins' scratch
    // m, per body: the margin its pebbles' travel since the build is checked with at the step's
    // end (State::fast_halo_excess): a fast body's body_margin, a partner candidate's twice its
    // own travel over a step, -infinity for every other body (set at each list build: those are
    // not checked with one). Set by update_travel_margins, read where the pebbles are placed.
    std::vector<double> excess_margin;
    // Set within a step by the team's halo check of the fast set (count_fast_set_overrun), read
    // and cleared there: not state.
    bool fast_overrun_seen = false;
    // Per partner, over the current step: the force to damp (N/m, N m/m).
    std::vector<double> partner_fx, partner_fy, partner_torque;
    // Per partner: its pose at the step's start (m, rad).
    std::vector<double> partner_x0, partner_y0, partner_angle0;
    std::vector<std::uint8_t> body_level;  // scratch of the build: 1 fine fast body, 2 fine partner
    std::vector<std::uint8_t> pebble_listed;  // scratch of the build: in a fast pair or wall pair
    CoarseCopy coarse_copy;  // the coarse level's compact copy, as the step moves it
  };

  // Statistics: the last step's maxima, reset where its sub-steps start (kick_slow_partners) and
  // reported by step() (StepReport::travel_per_radius); no motion depends on them.
  // fast_max_speed and partner_max_speed also give the class-wide State::fast_margin, and the
  // checkpoint's layout holds fast_max_speed.
  struct Stats {
    double fast_max_speed = 0.0;     // m/s, largest speed on the last step's sub-steps
    double slow_max_speed = 0.0;     // m/s, largest slow-body speed after the last step
    double partner_max_speed = 0.0;  // m/s, largest partner speed on the last step's sub-steps
    double fast_max_travel = 0.0;    // m, the furthest a fast body moved in one of its sub-steps
  };

  Config config;
  State state;
  Lists lists;
  Scratch scratch;
  Stats stats;
};

// Body k's velocity back to its end-of-step value: its pending swing (RateClasses::State::swing_vx,
// the end velocity less the mean one it holds between steps) added back and cleared. A
// partner's at its kick, a former partner's where it leaves the partner list.
inline void restore_end_velocity(Bodies& b, RateClasses& rc, std::uint32_t k) {
  b.vx[k] += rc.state.swing_vx[k];
  b.vy[k] += rc.state.swing_vy[k];
  b.omega[k] += rc.state.swing_omega[k];
  rc.state.swing_vx[k] = rc.state.swing_vy[k] = rc.state.swing_omega[k] = 0.0;
}

// A fast contact kind whose limit is within this factor of the fast class's shortest limit
// takes the inner sub-steps (RateClasses::Config::inner_substeps).
inline constexpr double kFineRatio = 2.0;

// integration.skin = 0 chooses this many largest pebble radii (core/defs.h): for a scene of
// disks, and for one with clumps (a template of more than one pebble).
inline constexpr double kDefaultSkinPerRadius = 0.8;
inline constexpr double kDefaultClumpSkinPerRadius = 0.25;

// automatic: the disk kernel (contact/vector_kernels.h) for a scene of disks only; for one with
// clumps, whichever of the vector pebble kernel (the same file) and the scalar one is faster
// (PairKernelChoice); pebble: the vector pebble kernel for any scene; scalar: the scalar general
// kernel of contact/forces.cpp (the one the colored, atomic and per-thread strategies and the
// sub-steps' listed pairs use).
enum class PairKernel : std::uint8_t { automatic, pebble, scalar };

// automatic: near pairs while they pay (update_near_pairs); always: on every step, whatever they
// cost (tests); off: every listed pair on every step (the benchmark's comparison).
enum class NearPairs : std::uint8_t { off, automatic, always };

struct WorldSettings {
  Vec2 gravity{0.0, -9.81};
  DampingMode damping_mode = DampingMode::per_component;
  bool damp_gravity = true;
  bool viscous = false;  // any pair has a dashpot: selects the damped force kernel
  double dt = 0.0;       // s
  double skin = 0.0;     // m
  Vec2 domain_min{-1, -1}, domain_max{1, 1};
  int sort_interval = 50;
  // A pebble moving fast at a rebuild gets a halo for this many steps at its speed (0: every
  // pebble gets half the skin).
  int adaptive_skin_steps = 20;
  ForceStrategy force_strategy = ForceStrategy::gather;
  // Which kernel evaluates the gather strategy's contiguous pebble pairs: the benchmark's
  // comparisons (gather+general, gather+scalar). The pebble and scalar kernels give the same
  // bits; the disk kernel agrees with them to rounding.
  PairKernel pair_kernel = PairKernel::automatic;
  // Whether a scene with clumps evaluates only its near pairs (broadphase/near_pairs.h); the same
  // bits in every mode.
  NearPairs near_pairs = NearPairs::automatic;
};

// A scene whose bodies are all one disk: the same pebble radius (m), mass (kg/m), inverse mass and
// inertia, and local damping, value for value (the literal ball model, the scaling packs). The
// disk kernels then read these five numbers instead of five columns per body (faster on the disk
// packs: bench/RESULTS.md, section 3). Found again by prepare_force_accumulation, which every
// change of the body set (add_body, remove_bodies, reorder_bodies, a restore) precedes with a
// list build or a refresh.
struct UniformDisks {
  bool valid = false;
  double radius = 0.0, mass = 0.0, inv_mass = 0.0, inv_inertia = 0.0, local_damping = 0.0;
};

// Counters of things that should not happen; the scenario reports them, never ignores them.
struct WorldConditions {
  std::uint64_t escaped_bodies = 0;     // pebbles found outside the domain box at a rebuild
  std::uint64_t non_finite = 0;         // NaN/inf positions seen at a rebuild
  std::uint64_t overflow_contacts = 0;  // contacts in the serial overflow colour (last rebuild)
  // Multi-rate: steps at whose end a sub-stepped pebble had moved further than its halo since the
  // last build, or a fast pair left out of the step's sub-steps touches (a contact could have
  // been missed; the reach margins should prevent both).
  std::uint64_t skin_overruns = 0;
};

// The automatic kernel of a scene with clumps. The vector pebble kernel and the scalar one give the
// same bits (tests/test_disk_kernel.cpp), but which is faster depends on the state: the vector one
// on a settled pack, the scalar one, which skips apart pairs, on a filling or discharging silo
// (bench/RESULTS.md, section 3). So every kProbeInterval steps the two are timed on
// alternate steps for kProbeSteps steps, and the faster one takes the steps until the next probe.
// The choice changes only the speed, never the numbers.
struct PairKernelChoice {
  static constexpr int kProbeInterval = 1000;
  static constexpr int kProbeSteps = 16;  // even: half of them for each kernel
  int step_in_period = 0;                 // 0 .. kProbeInterval - 1; probing below kProbeSteps
  double probe_seconds[2] = {0.0, 0.0};   // s, of the pebble evaluations, scalar and vector
  bool vector = true;                     // the kernel chosen by the last probe
  std::uint64_t steps_with[2] = {0, 0};   // steps evaluated by the scalar and the vector kernel
};

// Whether the pair list and what is derived from it still hold: set by list builds and
// refreshes, by changes of the body set (core/world.cpp) and at each step's end by integration
// (the excesses, the walls' displacement); read where the next step starts (find_pairs).
struct ListState {
  bool rebuild_needed = true;  // the pair list must be rebuilt before the next force evaluation
  // Bodies were removed or reordered: the pair list is still complete, only its colours and
  // per-body lists must be redone.
  bool pairs_refresh_needed = false;
  // The per-body contact lists of the force accumulation match the pair list (set by
  // prepare_force_accumulation, cleared by every rebuild or refresh and by a restart).
  bool accumulation_ready = false;
  // m: the largest (distance moved since the last build - halo) over the pebbles, set by
  // integration; the list is complete while it is negative.
  double max_halo_excess = 0.0;
  // m: the largest (distance moved since the last build - near_allow) over the pebbles, set by
  // integration while the near pairs are valid; they stay complete while it is negative.
  double max_near_excess = 0.0;
  double max_wall_displacement = 0.0;  // m, since the last build
};

// The run's clock and the counters later steps read: advanced by the steps and list builds,
// written in checkpoints.
struct WorldProgress {
  double time = 0.0;  // s
  std::uint64_t step_count = 0;
  std::uint32_t next_body_id = 0;
  // Full list builds; the spatial sort runs every settings.sort_interval of them (engine/step.cpp).
  std::uint64_t rebuild_count = 0;
};

// Whether the near pairs pay (broadphase/near_pairs.h: update_near_pairs): the step of the last
// refresh, the mean number of steps between refreshes, and the step before which they rest
// (the full list is evaluated). A speed choice: changes no number; not written in checkpoints
// (a restored world tries afresh).
struct NearPairChoice {
  std::uint64_t refresh_step = 0;
  double mean_interval = 0.0;
  std::uint64_t resume_step = 0;
};

// Statistics: counts since the world was made or restored, not written in checkpoints; nothing
// that changes a number reads them.
struct WorldStats {
  // Near refreshes since the world was made (update_near_pairs reads whether there was one).
  std::uint64_t near_refresh_count = 0;
  // Rebuilds of the fast pairs alone since the world was made or restored (a statistic).
  std::uint64_t fast_rebuild_count = 0;
};

// Properties of the scene: derived from its definition when the world is built (build_world)
// and from its body set as bodies are added (add_body); uniform_disks again by
// prepare_force_accumulation after every change of the body set. No step changes them.
struct SceneInfo {
  UniformDisks uniform_disks;  // valid: every body is one disk (UniformDisks)
  double max_pebble_radius = 0.0, min_pebble_radius = 0.0;  // m
  bool has_clumps = false;        // any body with more than one pebble: pebbles need the rotation
  double critical_dt = 0.0;       // s, the stable limit estimated when the world was built
  std::string critical_dt_limit;  // which contact sets it
};

struct World {
  WorldSettings settings;
  MaterialTable materials;
  std::vector<Template> templates;
  Bodies bodies;
  Pebbles pebbles;
  Walls walls;
  PairList pairs;
  CellGrid grid;
  BroadphaseScratch scratch;
  WorldConditions conditions;
  RateClasses rates;
  PairKernelChoice kernel_choice;
  // The threads' shares of the balanced loops (the slow contacts and the integration), moved
  // between steps towards each core's measured speed; changes no number.
  TeamBalance balance;
  WorldProgress progress;
  ListState list_state;
  NearPairChoice near_choice;
  WorldStats stats;
  SceneInfo scene;
};

// Whether every body of the world is the same disk (UniformDisks), with its values; never valid
// for a scene with clumps or without bodies.
UniformDisks find_uniform_disks(const World& world);

// m: the margin a partner of the fast set (a slow body that shares a fast pair) is checked with
// at a step's end, twice its travel over a step: 2 dt (linear_speed + |omega| x its reach),
// linear_speed (m/s) its centroid's. RateClasses::Scratch::excess_margin holds it for the partners.
inline double partner_check_margin(const World& world, std::uint32_t body, double linear_speed) {
  const Bodies& b = world.bodies;
  const double reach = world.templates[b.template_id[body]].bounding_radius * b.scale[body];
  return 2.0 * world.settings.dt * (linear_speed + std::abs(b.omega[body]) * reach);
}

// Derives the fast class's sub-step counts from its contact kinds' limits, the step and the
// requests (integration.substeps, integration.inner_substeps: 0 derived, 1 one level); sets the
// kinds that need the inner sub-step. Called by build_world; the benchmark calls it to compare
// the two schemes on one start state. Throws DefinitionError for a request above a limit.
void configure_fast_levels(World& world, int inner_request);

// Builds materials, templates, walls and settings from a definition; no bodies yet. Throws
// std::invalid_argument naming the offending entry on an inconsistent definition.
// template_min_scale[t]: smallest size scale template t will be created with (default 1).
World build_world(const WorldDef& def, std::span<const double> template_min_scale = {});

// Adds a body of template t at (x, y) with orientation angle and velocity; returns its dense index.
// scale multiplies the template's pebble offsets and radii (mass and inertia scale accordingly).
std::uint32_t add_body(World& world, std::uint16_t template_id, double x, double y, double angle,
                       double vx = 0, double vy = 0, double omega = 0, double scale = 1.0);

// Removes the bodies whose flag is set (dense indices), keeping the order of the others and the
// contact history of surviving pairs.
void remove_bodies(World& world, std::span<const std::uint8_t> remove_flag);

// Reorders bodies by the given permutation (new_order[k] = old index of the body placed at k);
// contact history follows the bodies.
void reorder_bodies(World& world, std::span<const std::uint32_t> new_order);

// Spatial order: bodies sorted by the cell of their centroid (cells numbered as the grid numbers
// them, in strips: core/cell_grid.h; cell = pair-list cell).
void sort_bodies_spatially(World& world);

// Nested sub-steps: at a list build, records the fast bodies that move fast enough to take the
// inner level (RateClasses::State::fine_by_speed). Called by rebuild_pair_list.
void mark_fast_movers(World& world);

// Nested sub-steps, at a step's start: marks the coarse-level fast bodies that now move as fast
// as mark_fast_movers' threshold (dust squeezed out of a closing pore since the last list
// build) and returns true if it marked any; the caller then rebuilds the nested lists
// (prepare_rate_lists) so that they take the inner level from this step on, not from the next
// list build. Reads only state (the speeds and the marks), so a restored run marks the same.
bool mark_new_fast_movers(World& world);

// Refreshes pebble world positions from their bodies.
void update_pebble_positions(World& world);

// Removes a wall from the simulation (it no longer makes contacts); end caps are recomputed.
void deactivate_wall(World& world, std::size_t wall);

// Decides which wall end points act as free corners (see world.cpp).
void update_wall_caps(Walls& walls);

// Sets the friction of every particle-particle pair (walls untouched), e.g. the paper's fill with
// friction 0; restore_friction() puts the case's values back.
void set_particle_friction(World& world, double friction);
void restore_friction(World& world);

int find_template(const World& world, const std::string& name);  // -1 if absent

}  // namespace gf
