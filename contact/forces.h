// Contact forces: evaluate every candidate pair of the pair list and accumulate forces and
// torques on the bodies, by one of the strategies of ForceStrategy (engine/defs.h):
//   colored     colour by colour in parallel, no atomics (a colour never holds a body twice),
//               then the serial overflow colour;
//   gather      every contact stores its force, then every body sums its own list.
// Both give the same bits at any thread count.
// Then the per-wall sums, in the fixed order of the list.
#pragma once

#include <cstddef>
#include <cstdint>

#include "engine/world.h"

namespace gf {

// Builds what the chosen strategy needs after a pair-list rebuild (the per-body contact lists
// of the gather strategy and, with multi-rate, the classes' body lists).
void prepare_force_accumulation(World& world);

// Nested sub-steps: the multi-rate lists made again on the same pair list, after
// mark_new_fast_movers (engine/world.h) put fast bodies on the inner level; the slow lists and
// the near pairs stay. Nothing to do while the lists are not ready (the next
// prepare_force_accumulation reads the marks).
void relevel_fast_movers(World& world);

// The same after a rebuild of the fast block alone (broadphase/fast_pairs.h) on a world whose
// lists were ready: the slow lists stay (their wall entries move with the pair count, which was
// old_pair_count), the multi-rate lists are made again.
void prepare_after_fast_rebuild(World& world, std::size_t old_pair_count);

// Adds contact forces and torques into bodies.fx/fy/torque (which the caller has zeroed) and
// sets walls.force_x/force_y/moment. Updates the contact history in the pair list.
// Multi-rate: the slow set only (contacts among slow bodies); single rate: every contact.
void compute_contact_forces(World& world);

// A scene of disks on one rate with the gather strategy and the disk kernel runs a step's
// contacts and motion in one team (engine/step.cpp): gathers_disks_in_step_team says whether
// this scene does. evaluate_disk_contacts_in_team is compute_contact_forces' evaluation as
// orphaned loops, called by every thread of that team, ending at the team's barrier (the bodies
// sum their contacts in the pass that moves them: gather_and_advance_disks_in_team). Then, on
// one thread, sum_wall_forces sets walls.force_x/force_y/moment, as compute_contact_forces does.
bool gathers_disks_in_step_team(const World& world);
void evaluate_disk_contacts_in_team(World& world);
void sum_wall_forces(World& world);

// Multi-rate, once per sub-step: the contacts that involve a fast body, with the sub-step for
// the shear increment, added to the fast bodies and their slow partners (both then kick by the
// sub-step), and 1/substeps of it to the walls' sums (the walls report the step's mean force).
// Called by every thread of a team (the sub-steps' team, engine/step.cpp) or by one thread
// outside a parallel region.
void compute_fast_contact_forces(World& world);

// Nested sub-steps (RateClasses::inner_substeps > 1), once per coarse sub-step: the coarse fast
// pairs and wall pairs with dt / substeps, each storing its result for the slots that sum them
// as they move (integrate_nested_sub_step), and 1/substeps of them added to the walls' sums.
// Team-callable, as compute_fast_contact_forces; ends at a barrier (the walls' sums excepted:
// one thread adds them without one).
void compute_coarse_contact_forces(World& world);

// Nested sub-steps, once per inner sub-step, called by every thread of a team: the fine pairs
// and wall pairs with dt / (substeps x inner_substeps), stored for the fine bodies and partners
// that sum them as they move, and with that weight added to the walls' sums. Ends at a barrier
// (the walls' sums excepted, as above).
void compute_fine_contact_forces_in_team(World& world);

// The sum of one body's contacts from their stored results, in the order of its list:
// entries[begin .. end) of a gather list (PairList::body_entries' form: 2 k + side for pebble pair
// k, its force counted with the sign of the side; 2 P + j for wall pair j, the force the wall
// receives counted against the body). Every gather sums this way, so a contact's force reaches a
// body with the same bits whichever loop sums it.
struct ContactSum {
  double fx = 0.0, fy = 0.0, torque = 0.0;  // N/m, N m/m
};
// How a side-b entry's force gets its sign; both give the same bits (times -1.0 is exact).
// branch: g++ makes `side ? -1 : 1` a branch, which costs nothing where the predictor learns the
// sides: a disk's list holds its side-b entries (the disks before it in cell order), then its
// side-a ones. table: a multiply by a sign looked up, for a clump's list, whose three pebbles
// interleave the sides so that the branch mispredicts; on a disk's list the table is the slower
// one (bench/RESULTS.md, section 3).
enum class SideSign { branch, table };
// (With near pairs, the lists number near pair j as j, whose result is stored at j:
// broadphase/near_pairs.h.)
template <SideSign Sign = SideSign::branch>
inline ContactSum sum_contacts(const PairList& pl, const std::uint32_t* entries,
                               std::uint32_t begin, std::uint32_t end) {
  // The pebble pairs' entries come first (they are below 2P, the walls' base); a side-b entry
  // adds the force times -1 (the same bits as subtracting it) and its own torque column.
  static constexpr double kSideSign[2] = {1.0, -1.0};
  const auto wall_base = static_cast<std::uint32_t>(2 * pl.pair_count());
  const ContactResult* const result = pl.contact_result.data();
  ContactSum sum;
  std::uint32_t e = begin;
  for (; e < end && entries[e] < wall_base; ++e) {
    const std::uint32_t entry = entries[e];
    const std::uint32_t k = entry >> 1, side = entry & 1u;
    const double sign = Sign == SideSign::table ? kSideSign[side] : (side ? -1.0 : 1.0);
    const ContactResult& r = result[k];
    sum.fx += sign * r.force_x;
    sum.fy += sign * r.force_y;
    sum.torque += r.torque[side];
  }
  for (; e < end; ++e) {
    const std::uint32_t j = entries[e] - wall_base;
    sum.fx -= pl.wall_force_x[j];
    sum.fy -= pl.wall_force_y[j];
    sum.torque += pl.wall_contact_torque[j];
  }
  return sum;
}

}  // namespace gf
