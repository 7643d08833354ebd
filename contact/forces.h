// Contact forces: evaluate every candidate pair of the pair list and accumulate forces and
// torques on the bodies, colour by colour in parallel (no atomics: a colour never holds a body
// twice), then the serial overflow colour, then the per-wall sums in a fixed order.
#pragma once

#include "engine/world.h"

namespace gf {

// Adds contact forces and torques into bodies.fx/fy/torque (which the caller has zeroed) and
// sets walls.force_x/force_y/moment. Updates the contact history in the pair list.
void compute_contact_forces(World& world);

}  // namespace gf
