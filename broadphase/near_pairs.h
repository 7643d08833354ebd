// The near pairs: a second, tighter Verlet level inside the pair list, for scenes with clumps.
//
// The pair list holds every pebble pair within radius_a + halo_a + radius_b + halo_b, so that it
// stays complete for many steps; three-pebble grains list many pebble pairs that do not touch
// (on a settled clump pack, nearly half of the slow pairs listed). A near refresh gives each
// pebble a near halo h and keeps the slow pairs closer than radius_a + h_a + radius_b + h_b:
// only those are evaluated and gathered until a pebble may have moved further than its h. The
// others cannot touch until then, so they hold what the kernel would write for them (no force,
// no shear) and are skipped; a body's sum skips only entries that are exactly +0 (an apart
// pair's result; a running sum from +0 is never -0), so every body gets the bits of the full
// evaluation.
//
// h = 2 d + allowance, where d is the distance the pebble has moved since the list build and the
// allowance is at least a fraction of the skin, or some steps of its travel at its current speed.
// The check costs one load per pebble in the integrator's pass, which computes each pebble's
// distance moved since the build for the list's own check: the pebble's distance from where it
// was at the refresh is at most that distance plus d, so while the first stays below
// near_allow = d + allowance, the pebble is within h of its place at the refresh.
#pragma once

#include "core/world.h"

namespace gf {

// Does this world's step evaluate near pairs? A scene with clumps, the gather strategy (any of
// its pebble kernels), settings.near_pairs not off.
bool uses_near_pairs(const World& world);

// True when the near pairs must be found again before the next evaluation: none found since the
// last list build (or restart), or a pebble moved beyond its near halo.
bool near_pairs_stale(const World& world);

// Finds the near pairs (PairList::near_*), sets the far ones to the apart state and each
// pebble's near_allow. Needs the per-body lists of the gather (prepare_force_accumulation).
void refresh_near_pairs(World& world);

// At a step's start, for a world that uses_near_pairs: refreshes the near pairs if they are
// stale, unless they do not pay. A refresh costs about a step and saves a small fraction of one
// on every step after it, so once the mean interval between refreshes falls below
// kNearMinInterval steps (as on a discharging pack) the full list is evaluated for
// kNearRestSteps steps, then the near pairs are tried again (settings.near_pairs automatic;
// always: refreshed whenever stale). Needs the per-body lists of the gather
// (prepare_force_accumulation).
void update_near_pairs(World& world);

}  // namespace gf
