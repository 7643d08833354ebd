// Broadphase: cell grid -> Verlet candidate pairs -> contact history carried over -> colours.
#pragma once

#include "engine/world.h"

namespace gf {

// True when the pair list no longer covers every pair that can touch before the next check:
// a pebble moved more than half the skin, or a pebble and a wall together moved more than the
// skin, or the structure changed (bodies added, removed or re-sorted; a wall removed).
bool pair_list_stale(const World& world);

// Rebuilds the grid and the candidate lists, carries the shear history of touching contacts
// over from the previous list, and colours the contacts by owner body.
void rebuild_pair_list(World& world);

// After bodies were removed or reordered (world.pairs_refresh_needed): the list still holds
// every pair that can touch, under the new indices; this rebuilds only its colours.
void refresh_pair_list(World& world);

// O(N^2) reference search (tests): every pebble pair of different bodies, and every pebble-wall
// pair, closer than the given reach (m) beyond the sum of radii. Pairs are (lower, higher).
void brute_force_pairs(const World& world, double reach,
                       std::vector<std::pair<std::uint32_t, std::uint32_t>>& pebble_pairs,
                       std::vector<std::pair<std::uint32_t, std::uint16_t>>& wall_pairs);

// Distance squared from point p to segment [a, b]; t receives the clamped projection parameter.
double distance_squared_to_segment(double px, double py, double ax, double ay, double bx, double by,
                                   double& t);

}  // namespace gf
