// One time step, as the physics reads: find pairs, compute contact forces (accumulated on the
// bodies), integrate. Nothing else happens here; stages, measurements and structural changes
// live in the scenario.
#pragma once

#include <array>
#include <cstdint>

#include "core/world.h"

namespace gf {

enum class Stage : int { broadphase, forces, integrate, count };
inline constexpr const char* stage_name(Stage s) {
  constexpr const char* names[] = {"broadphase", "forces", "integrate"};
  return names[static_cast<int>(s)];
}

// Wall-clock seconds spent per stage, summed over steps (optional).
struct StepProfile {
  std::array<double, static_cast<int>(Stage::count)> seconds{};
  // Multi-rate: the part of `seconds` spent in the fast class's sub-steps.
  std::array<double, static_cast<int>(Stage::count)> substep_seconds{};
  std::uint64_t steps = 0;
  std::uint64_t rebuilds = 0;
};

struct StepReport {
  double max_speed = 0.0;  // m/s, largest body speed after the step
  // Largest distance a body moved in one of its own steps (the sub-step for the fast class), as
  // a fraction of its class's smallest pebble radius: above ~0.25 contacts are poorly resolved.
  double travel_per_radius = 0.0;
  bool rebuilt = false;
};

// The step's stages, in order (docs/architecture.md):
//   find_pairs     the pair list kept complete: a refresh after removals, a rebuild of the
//                  fast block alone or of the whole list when a pebble may have left its halo,
//                  the inner level's new members, the near pairs (broadphase/);
//   contacts       every listed pair evaluated, its history and result stored (contact/);
//   accumulate     each body's contacts summed into its force (core/accumulate.h);
//   integrate      kick and drift with PFC local damping, pebbles placed, walls moved
//                  (engine/integrate.h);
// with dust (multi-rate), contacts, accumulate and integrate again on the sub-steps for the
// fast class and its partners. Measurements are the scenario's, between steps.
StepReport step(World& world, StepProfile* profile = nullptr);

// The find_pairs stage alone: returns true if it rebuilt the whole list.
bool find_pairs(World& world);

// Multi-rate: the fast block of the pair list rebuilt alone, if that suffices
// (broadphase/fast_pairs.h), and the force accumulation's lists made again from it.
bool rebuild_fast_pairs_and_lists(World& world);

// Runs n steps; returns the report of the last.
StepReport advance(World& world, std::uint64_t steps, StepProfile* profile = nullptr);

}  // namespace gf
