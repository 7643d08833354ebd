// Contact forces: evaluate every candidate pair of the pair list and accumulate forces and
// torques on the bodies, by one of the strategies of ForceStrategy (engine/defs.h):
//   colored     colour by colour in parallel, no atomics (a colour never holds a body twice),
//               then the serial overflow colour;
//   gather      every contact stores its force, then every body sums its own list;
//   atomic, per_thread   kept for the benchmark's comparison; not bitwise reproducible.
// Then the per-wall sums, in the fixed order of the list.
#pragma once

#include "engine/world.h"

namespace gf {

// Builds what the chosen strategy needs after a pair-list rebuild (the per-body contact lists
// of the gather strategy and, with multi-rate, the classes' body lists).
void prepare_force_accumulation(World& world);

// Adds contact forces and torques into bodies.fx/fy/torque (which the caller has zeroed) and
// sets walls.force_x/force_y/moment. Updates the contact history in the pair list.
// Multi-rate: the slow set only (contacts among slow bodies); single rate: every contact.
void compute_contact_forces(World& world);

// Multi-rate, once per step, after the slow contacts (compute_contact_forces calls it), with
// settings.select_fast_pairs: the fast pairs that can touch within the step (gap below the reach of
// both bodies: RateClasses) and the partners they involve (RateClasses::partner_bodies); the other
// candidates move with the slow bodies this step (idle_partner_bodies).
void select_fast_contacts(World& world);

// Makes every fast pair and every partner candidate take part in the sub-steps (the lists of
// select_fast_contacts) and sets RateClasses::all_fast_active. The caller moves the candidates
// that join (engine/integrate.cpp).
void activate_every_fast_pair(World& world);

// Multi-rate, once per sub-step: the contacts that involve a fast body, with the sub-step for
// the shear increment, added to the fast bodies and their slow partners (both then kick by the
// sub-step), and 1/substeps of it to the walls' sums (the walls report the step's mean force).
// Called by every thread of a team (the sub-steps' team, engine/step.cpp) or by one thread
// outside a parallel region.
void compute_fast_contact_forces(World& world);

// Nested sub-steps (RateClasses::inner_substeps > 1), once per coarse sub-step: the coarse fast
// pairs with dt / substeps, added to the coarse slots' bodies, and 1/substeps of them to the
// walls' sums. Team-callable, as compute_fast_contact_forces.
void compute_coarse_contact_forces(World& world);

// Nested sub-steps, once per inner sub-step, called by every thread of a team: the fine pairs
// and wall pairs with dt / (substeps x inner_substeps), added to the fine bodies and partners
// and, with that weight, to the walls' sums. Ends at a barrier (the walls' sums excepted: one
// thread adds them without one).
void compute_fine_contact_forces_in_team(World& world);

}  // namespace gf
