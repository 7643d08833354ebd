// The halo a pebble gets at a list build (the full one, broadphase.cpp, and the fast pairs'
// one, fast_pairs.cpp): one rule for both, so a dust disk's halo does not depend on which
// build gave it.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>

#include "core/world.h"

namespace gf {

// A moving sub-stepped pebble (the paper's dust) gets a halo of this many times the others' travel
// time: a single fast dust disk otherwise sets the rebuild interval of the whole list (one disk
// skating over a settled pack's free surface forces a rebuild every few steps). The dust are a
// small part of the bodies, so their wider halos cost few pairs (bench/RESULTS.md, section 5).
inline constexpr double kFastHaloTravelFactor = 4.0;

// Each pebble's halo (m) for the next list: half the skin, or, for a pebble fast enough to cross
// that in fewer than adaptive_skin_steps steps, that many steps of travel at its current speed
// (capped at one cell). A pebble of a sub-stepped (fast) body gets at least half the skin beyond
// the fast margin (RateClasses), as far as that keeps it narrow: otherwise every check would
// find it stale. A pebble whose reach (radius + halo) exceeds half a cell is "wide": the half
// stencil cannot find its pairs, so it searches every cell its reach can touch.
class HaloRule {
 public:
  // skin (m), cell_size (m), travel_time: adaptive_skin_steps x dt (s).
  HaloRule(const Bodies& bodies, const Pebbles& pebbles, const RateClasses& rates, double skin,
           double cell_size, double travel_time)
      : bodies_(bodies),
        pebbles_(pebbles),
        rates_(rates),
        half_skin_(0.5 * skin),
        half_cell_(0.5 * cell_size),
        cell_size_(cell_size),
        travel_time_(travel_time) {}
  explicit HaloRule(const World& world)
      : HaloRule(world.bodies, world.pebbles, world.rates, world.settings.skin,
                 world.grid.cell_size, world.settings.adaptive_skin_steps * world.settings.dt) {}

  bool fast(std::uint32_t body) const {
    const RateClasses& rc = rates_;
    return rc.config.active && rc.config.template_fast[bodies_.template_id[body]] != 0;
  }

  double halo(std::size_t q) const {
    const Pebbles& p = pebbles_;
    const Bodies& b = bodies_;
    const RateClasses& rc = rates_;
    double halo = half_skin_;
    const std::uint32_t owner = p.body[q];
    const bool is_fast = fast(owner);
    if (is_fast) {
      // A body added since the last step has no margin yet: its first check sets one.
      const double margin = owner < rc.state.body_margin.size() ? rc.state.body_margin[owner] : 0.0;
      halo = std::max(half_skin_, std::min(margin + half_skin_, half_cell_ - p.radius[q]));
    }
    if (travel_time_ > 0.0) {
      // Pebble speed bound: centroid speed + |omega| x lever (sqrt: hypot's care for overflow
      // costs several times more, and these are m/s and m).
      const double speed = std::sqrt(b.vx[owner] * b.vx[owner] + b.vy[owner] * b.vy[owner]) +
                           std::abs(b.omega[owner]) * std::sqrt(p.offset_x[q] * p.offset_x[q] +
                                                                p.offset_y[q] * p.offset_y[q]);
      halo = std::clamp(speed * (is_fast ? kFastHaloTravelFactor * travel_time_ : travel_time_),
                        halo, std::max(halo, cell_size_));
    }
    return halo;
  }

 private:
  const Bodies& bodies_;
  const Pebbles& pebbles_;
  const RateClasses& rates_;
  double half_skin_, half_cell_, cell_size_, travel_time_;  // m, m, m, s
};

}  // namespace gf
