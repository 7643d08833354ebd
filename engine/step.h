// One time step, as the physics reads: find pairs, compute contact forces (accumulated on the
// bodies), integrate. Nothing else happens here; stages, measurements and structural changes
// live in the scenario.
#pragma once

#include <array>
#include <cstdint>

#include "engine/world.h"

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

StepReport step(World& world, StepProfile* profile = nullptr);

// Runs n steps; returns the report of the last.
StepReport advance(World& world, std::uint64_t steps, StepProfile* profile = nullptr);

}  // namespace gf
