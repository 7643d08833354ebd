// Multi-rate: a rebuild of the fast block of the pair list alone.
//
// On a settled or discharging paper_clump pack nearly every list rebuild is asked for by the
// fast set's check (the dust's travel margins), not by a grain leaving its halo
// (bench/RESULTS.md, section 3). Such a rebuild need not touch the slow pairs: they stay complete
// while every slow pebble stays within its halo of where the last full build saw it. It gives
// the fast pebbles new halos and build positions where they are now and finds their pairs
// again, against the slow pebbles at their build positions (the last full build's grid) with
// the slow halos of that build, against one another where they are now, and against the walls.
// A pair missing from the new block cannot touch before the next rebuild: the fast pebble stays
// within its new halo of where it is now, the slow one within its own of where it was built.
//
// A slow body that comes to share a fast pair moves on the sub-steps, and its pebbles are then
// checked with twice its step's travel as a margin (RateClasses::Scratch::excess_margin). So the
// fast pairs alone are rebuilt only when every slow pebble passes that check already, whichever
// partners the new pairs give; and only when no wall moves, and the full build's grid is the
// one the list was built on. The decision and the new block depend only on the state a
// checkpoint holds: a restored world makes the same choice and the same block.
#pragma once

#include "core/world.h"

namespace gf {

// If the fast block alone may be rebuilt (above), rebuilds it, sets old_pair_count to the pair
// count before it and returns true; else returns false and changes nothing. Call it where a
// stale list would be rebuilt; the force accumulation's lists are then made again from the new
// block (engine/step.h: rebuild_fast_pairs_and_lists).
bool rebuild_fast_pairs_if_enough(World& world, std::size_t& old_pair_count);

}  // namespace gf
