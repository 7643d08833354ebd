// `grainflow bench rates`: multi-rate against single-rate from one start state
// (bench/rate_error.cpp).
#pragma once

#include <vector>

#include "core/world.h"

namespace gf {

// A multi-rate scheme to try: `substeps` fast sub-steps per step, each of inner_substeps inner
// ones for the stiffest fast contacts (1: one level).
struct SubstepScheme {
  int substeps = 0, inner_substeps = 1;
};

// How the chaos spread of the window is measured: the single-rate reference again with one grain
// moved by 1 nm (reference_spread; as expensive as the reference), and/or the first multi-rate
// scheme again `multi_spread` times, each with another grain moved by 1 nm (cheap: a long
// window's spread among runs of the scheme that is being judged).
struct SpreadRuns {
  bool reference_spread = true;
  int multi_spread = 0;
};

// Runs `window` seconds from `settled` (a multi-rate world) three ways and prints the comparison;
// open_outlet removes the outlet plate first; schemes: the multi-rate schemes to try at the
// case's grain step (empty: the case's and, if it nests, one level). Returns the exit code.
int rate_error_main(const World& settled, double window, bool open_outlet,
                    std::vector<SubstepScheme> schemes, SpreadRuns spread = {});

}  // namespace gf
