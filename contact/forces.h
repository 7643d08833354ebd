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
// of the gather strategy).
void prepare_force_accumulation(World& world);

// Adds contact forces and torques into bodies.fx/fy/torque (which the caller has zeroed) and
// sets walls.force_x/force_y/moment. Updates the contact history in the pair list.
void compute_contact_forces(World& world);

}  // namespace gf
