// Contact forces: evaluate every candidate pair of the pair list and accumulate forces and
// torques on the bodies, by one of the strategies of ForceStrategy (core/defs.h):
//   colored     colour by colour in parallel, no atomics (a colour never holds a body twice),
//               then the serial overflow colour;
//   gather      every contact stores its force, then every body sums its own list.
// Both give the same bits at any thread count.
// Then the per-wall sums, in the fixed order of the list.
#pragma once

#include <cstddef>
#include <cstdint>

#include "core/accumulate.h"
#include "core/world.h"

namespace gf {

// Builds what the chosen strategy needs after a pair-list rebuild (the per-body contact lists
// of the gather strategy and, with multi-rate, the classes' body lists).
void prepare_force_accumulation(World& world);

// Nested sub-steps: the multi-rate lists made again on the same pair list, after
// mark_new_fast_movers (core/world.h) put fast bodies on the inner level; the slow lists and
// the near pairs stay. Nothing to do while the lists are not ready (the next
// prepare_force_accumulation reads the marks).
void remake_nested_lists(World& world);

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

// Nested sub-steps (RateClasses::Config::inner_substeps > 1), once per coarse sub-step: the coarse
// fast pairs and wall pairs with dt / substeps, each storing its result for the slots that sum them
// as they move (integrate_nested_sub_step), and 1/substeps of them added to the walls' sums.
// Team-callable, as compute_fast_contact_forces; ends at a barrier (the walls' sums excepted:
// one thread adds them without one).
void compute_coarse_contact_forces(World& world);

// Nested sub-steps, once per inner sub-step, called by every thread of a team: the fine pairs
// and wall pairs with dt / (substeps x inner_substeps), stored for the fine bodies and partners
// that sum them as they move, and with that weight added to the walls' sums. Ends at a barrier
// (the walls' sums excepted, as above).
void compute_fine_contact_forces_in_team(World& world);

}  // namespace gf
