// `grainflow bench rates`: multi-rate against single-rate from one start state
// (bench/rate_error.cpp).
#pragma once

#include <vector>

#include "engine/world.h"

namespace gf {

// Runs `window` seconds from `settled` (a multi-rate world) three ways and prints the comparison;
// open_outlet removes the outlet plate first; substep_counts: the multi-rate sub-step counts to
// try at the case's grain step (empty: the case's). Returns the process exit code.
int rate_error_main(const World& settled, double window, bool open_outlet,
                    std::vector<int> substep_counts);

}  // namespace gf
