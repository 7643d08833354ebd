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

// Leaving out the fast pairs that cannot touch within the step (1.08-1.20x on the clump pack)
// is switched off: with it, the full paper_clump fill and the sanitizer build's small_clump
// e2e each lost one body out of the domain, which no run without it did; the cause is not found
// yet (bench/RESULTS.md, section 2, item 8). Off, every fast pair and every partner candidate
// takes part in the sub-steps, as before the selection existed.
inline constexpr bool kLeaveOutDistantFastPairs = false;

// Multi-rate, once per step, after the slow contacts (compute_contact_forces calls it): the fast
// pairs that can touch within the step (gap below the reach of both bodies: RateClasses) and the
// partners they involve (RateClasses::partner_bodies); the other candidates move with the slow
// bodies this step (idle_partner_bodies).
void select_fast_contacts(World& world);

// Multi-rate, once per sub-step: the contacts that involve a fast body, with the sub-step for
// the shear increment, added to the fast bodies and their slow partners (both then kick by the
// sub-step), and 1/substeps of it to the walls' sums (the walls report the step's mean force).
// Called by every thread of a team (the sub-steps' team, engine/step.cpp) or by one thread
// outside a parallel region.
void compute_fast_contact_forces(World& world);

}  // namespace gf
