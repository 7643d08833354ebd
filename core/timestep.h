// The stable time step of a linear-spring DEM scene, estimated before the run.
//
// For a contact of stiffness k between two bodies, the fastest mode is the pair vibrating
// against each other; its period bounds a central-difference step by dt_crit = 2 / omega,
// omega^2 = k (w_a + w_b), where w is the body's inverse effective mass at the contact point:
// w = 1/m + rho^2/I with rho the largest lever (centroid to the far side of a pebble). Taking the
// largest lever and max(kn, ks) makes this a lower bound over contact positions and directions
// (for a disk, w = 3/m: the tangential mode with rotation is the stiffest). A wall has w = 0.
// The minimum over every pair of templates and every template-wall pair that can meet is the
// critical step; a pack with several contacts per body needs a safety factor below one.
#pragma once

#include <cstdint>
#include <limits>
#include <span>
#include <string>
#include <vector>

#include "core/materials.h"
#include "core/templates.h"

namespace gf {

struct TimeStepEstimate {
  double critical = std::numeric_limits<double>::infinity();  // s
  std::string limiting;  // what sets it, e.g. "dust - dust contact" or "grain - wall contact"
};

// template_min_scale[t] (optional, default 1) is the smallest size scale template t is created
// with: dt scales with the size. wall_materials lists the materials of the walls in the scene.
TimeStepEstimate estimate_critical_time_step(const MaterialTable& materials,
                                             const std::vector<Template>& templates,
                                             std::span<const std::uint16_t> wall_materials,
                                             std::span<const double> template_min_scale = {});

// Rate classes (core/world.h, RateClasses): a template's own limit is the smaller of its
// contacts with itself and with the walls; templates whose own limit is below 1/kFastRatio of
// the largest one are fast. slow covers the contacts among slow templates and with walls, fast
// every contact that involves a fast template. No fast template: fast_template is all zeros and
// fast.critical is infinite.
inline constexpr double kFastRatio = 4.0;
struct RateEstimate {
  std::vector<std::uint8_t> fast_template;
  TimeStepEstimate slow, fast;
  // Every contact kind's own limit (s): pair_limit[a * templates + b] (symmetric) for templates a
  // and b, wall_limit[t] for template t against the stiffest wall material. The fast class's
  // nested sub-steps (core/world.h, RateClasses) give each kind the level it needs.
  std::vector<double> pair_limit, wall_limit;
  bool any_fast() const { return fast.critical < std::numeric_limits<double>::infinity(); }
};
RateEstimate estimate_rate_classes(const MaterialTable& materials,
                                   const std::vector<Template>& templates,
                                   std::span<const std::uint16_t> wall_materials,
                                   std::span<const double> template_min_scale = {});

}  // namespace gf
