// When a loop is worth the thread team.
#pragma once

#include <cstddef>

#ifndef GRAINFLOW_PARALLEL_MINIMUM
#define GRAINFLOW_PARALLEL_MINIMUM 1024
#endif

namespace gf {

// Loops over fewer items than this run on the calling thread (small scenes, the sub-steps of a
// few dust disks): below it, starting the team and its closing barrier cost more than the split
// saves. Measured on the paper_clump pack (2382 dust disks and ~5850 grains that touch them move
// on every sub-step; `grainflow bench clump --threads 2`, same run): 80-81 steps/s with 8192,
// which left those lists on one thread, 114-120 with 1024.
inline constexpr std::ptrdiff_t kParallelMinimum = GRAINFLOW_PARALLEL_MINIMUM;

}  // namespace gf
