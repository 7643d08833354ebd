// When a loop is worth the thread team.
#pragma once

#include <cstddef>
#include <cstdint>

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

// A list built in parallel in the serial order (CSR over n items): each of `team` threads has
// counted its own static range of entries per item in fill[u * n + i]. This turns the counts
// into the places where thread u's entries of item i begin, in thread order, sets start[i]
// (n + 1 values) and returns the total. With `last` (per item, a count of entries filled
// serially after every thread's), those follow the threads' entries of their item and `last`
// becomes their places.
inline std::uint32_t places_in_thread_order(std::uint32_t* fill, std::size_t team, std::size_t n,
                                            std::uint32_t* start, std::uint32_t* last = nullptr) {
  std::uint32_t place = 0;
  for (std::size_t i = 0; i < n; ++i) {
    start[i] = place;
    for (std::size_t u = 0; u < team; ++u) {
      const std::uint32_t count = fill[u * n + i];
      fill[u * n + i] = place;
      place += count;
    }
    if (last) {
      const std::uint32_t count = last[i];
      last[i] = place;
      place += count;
    }
  }
  start[n] = place;
  return place;
}

}  // namespace gf
