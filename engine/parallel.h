// When a loop is worth the thread team.
#pragma once

#include <cstddef>

#ifndef GRAINFLOW_PARALLEL_MINIMUM
#define GRAINFLOW_PARALLEL_MINIMUM 8192
#endif

namespace gf {

// Loops over fewer items than this run on the calling thread (the multi-rate sub-steps' short
// lists, small scenes): below it, starting the team and its closing barrier cost more than the
// split saves.
inline constexpr std::ptrdiff_t kParallelMinimum = GRAINFLOW_PARALLEL_MINIMUM;

}  // namespace gf
