// Broadphase: cell grid -> Verlet candidate pairs -> contact history carried over -> colours.
#pragma once

#include "core/world.h"

namespace gf {

// True when the pair list no longer covers every pair that can touch before the next check:
// a pebble moved further than its halo (half the skin, more for a pebble that was moving fast
// at the build), a wall moved half the skin, or the structure changed (bodies added, removed or
// re-sorted; a wall removed).
bool pair_list_stale(const World& world);

// Rebuilds the grid and the candidate lists, carries the shear history of touching contacts
// over from the previous list, and colours the contacts by owner body.
void rebuild_pair_list(World& world);

// After bodies were removed or reordered (world.list_state.pairs_refresh_needed): the list still
// holds every pair that can touch, under the new indices; this rebuilds only its colours.
void refresh_pair_list(World& world);

// O(N^2) reference search (tests) with the halos of the last build: every pebble pair of
// different bodies closer than (radius + halo) + (radius + halo), and every pebble-wall pair
// closer than radius + halo + half the skin. Pairs are (lower, higher).
void brute_force_pairs(const Pebbles& pebbles, const Walls& walls, double skin,
                       std::vector<std::pair<std::uint32_t, std::uint32_t>>& pebble_pairs,
                       std::vector<std::pair<std::uint32_t, std::uint16_t>>& wall_pairs);

// Distance squared from point p to segment [a, b]; t receives the clamped projection parameter.
double distance_squared_to_segment(double px, double py, double ax, double ay, double bx, double by,
                                   double& t);

}  // namespace gf
