// The machine probe of `grainflow bench machine` (bench/machine.cpp).
#pragma once

#include <vector>

namespace gf {

// Prints the STREAM triad bandwidth (out of cache and in L2) and the FMA peak at each count.
void probe_machine(const std::vector<int>& threads);

}  // namespace gf
