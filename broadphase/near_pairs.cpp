#include "broadphase/near_pairs.h"

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <limits>

#include "core/parallel.h"

namespace gf {

namespace {

// A pebble's near halo beyond the distance it has moved since the list build: at least this
// fraction of the skin, or the travel of kNearTravelSteps steps at its current speed. On the
// settled paper_clump pack 0.02 keeps few pairs beyond the touching ones at a moderate refresh
// interval; a larger fraction keeps more pairs and is slower, a smaller one refreshes too often
// (bench/RESULTS.md, section 3).
constexpr double kNearHaloSkinFraction = 0.02;
constexpr double kNearTravelSteps = 10.0;
// near_allow keeps this relative slack below the halo the pairs were chosen with: rounding of
// distances of about 1e-16 m then cannot let a far pair touch unseen (the slack is 1e-11 m at
// 0.01 mm).
constexpr double kNearAllowSlack = 1e-6;

// update_near_pairs' rule; the mean interval is an exponential one over about four refreshes.
// kNearMinInterval is about the break-even interval on the clump packs (a refresh costs about a
// step, the near pairs save a small fraction of one per step: bench/RESULTS.md, section 3). A
// rest of 500 steps: a pack that starts moving, and refreshes every few steps, soon settles
// into long intervals and comes back.
constexpr double kNearMinInterval = 10.0;
constexpr std::uint64_t kNearRestSteps = 500;
constexpr double kNearIntervalWeight = 0.25;

}  // namespace

void update_near_pairs(World& world) {
  const bool automatic = world.settings.near_pairs == NearPairs::automatic;
  if (automatic && world.progress.step_count < world.near_choice.resume_step)
    return;  // resting: the full list
  if (!near_pairs_stale(world)) return;
  if (automatic && world.stats.near_refresh_count > 0 &&
      world.progress.step_count >= world.near_choice.refresh_step) {
    const auto interval =
        static_cast<double>(world.progress.step_count - world.near_choice.refresh_step);
    world.near_choice.mean_interval +=
        kNearIntervalWeight * (interval - world.near_choice.mean_interval);
    if (world.near_choice.mean_interval < kNearMinInterval) {
      world.pairs.near_valid = false;
      world.near_choice.resume_step = world.progress.step_count + kNearRestSteps;
      // Tried afresh after the rest, its intervals counted from there.
      world.near_choice.refresh_step = world.near_choice.resume_step;
      world.near_choice.mean_interval = 2.0 * kNearMinInterval;
      return;
    }
  } else {
    world.near_choice.mean_interval = 2.0 * kNearMinInterval;
  }
  refresh_near_pairs(world);
  world.near_choice.refresh_step = world.progress.step_count;
}

bool uses_near_pairs(const World& world) {
  return world.settings.near_pairs != NearPairs::off && world.scene.has_clumps &&
         world.settings.force_strategy == ForceStrategy::gather;
}

bool near_pairs_stale(const World& world) {
  return !world.pairs.near_valid || world.list_state.max_near_excess > 0.0;
}

void refresh_near_pairs(World& world) {
  PairList& pl = world.pairs;
  Pebbles& p = world.pebbles;
  const Bodies& b = world.bodies;
  const RateClasses& rc = world.rates;
  BroadphaseScratch& s = world.scratch;
  const std::size_t pebbles = p.size(), bodies = b.size();
  const std::size_t slow = pl.fast_pair_begin;
  const auto wall_base = static_cast<std::uint32_t>(2 * pl.pair_count());
  const double floor = kNearHaloSkinFraction * world.settings.skin;  // m
  const double travel_time = kNearTravelSteps * world.settings.dt;   // s
  p.near_allow.resize(pebbles);
  s.near_halo.resize(pebbles);
  pl.near_place.resize(slow);
  pl.near_body_start.resize(bodies + 1);
  const int team = slow > static_cast<std::size_t>(kParallelMinimum) ? omp_get_max_threads() : 1;
  s.near_counts.assign(static_cast<std::size_t>(team) + 1, 0);
  // Columns as restrict pointers: the loops below store into some while reading others.
  const double* const __restrict x = p.x.data();
  const double* const __restrict y = p.y.data();
  const double* const __restrict radius = p.radius.data();
  double* const __restrict near_halo = s.near_halo.data();
  const std::uint32_t* const __restrict pebble_a = pl.pebble_a.data();
  const std::uint32_t* const __restrict pebble_b = pl.pebble_b.data();
  std::uint32_t* const __restrict near_place = pl.near_place.data();
  const std::uint32_t* const __restrict body_start = pl.body_start.data();
  const std::uint32_t* const __restrict body_entries = pl.body_entries.data();
  std::uint32_t* const __restrict near_body_start = pl.near_body_start.data();
  double* const __restrict shear = pl.shear.data();
  double* const __restrict normal_force = pl.normal_force.data();
  std::uint8_t* const __restrict sliding = pl.sliding.data();
#pragma omp parallel num_threads(team)
  {
    // Each pebble's near halo: twice the distance d it has moved since the build, plus its
    // allowance; it stays near while it has moved less than d + allowance since the build (at
    // most 2 d + allowance since the refresh). A fast body's pebbles (multi-rate) have no slow
    // pair: never checked.
#pragma omp for schedule(static)
    for (std::ptrdiff_t i = 0; i < static_cast<std::ptrdiff_t>(pebbles); ++i) {
      const auto q = static_cast<std::size_t>(i);
      const std::uint32_t owner = p.body[q];
      if (rc.config.active && rc.config.template_fast[b.template_id[owner]] != 0) {
        near_halo[q] = 0.0;
        p.near_allow[q] = std::numeric_limits<double>::infinity();
        continue;
      }
      const double speed = std::sqrt(b.vx[owner] * b.vx[owner] + b.vy[owner] * b.vy[owner]) +
                           std::abs(b.omega[owner]) * std::sqrt(p.offset_x[q] * p.offset_x[q] +
                                                                p.offset_y[q] * p.offset_y[q]);
      const double dx = x[q] - p.x_at_build[q], dy = y[q] - p.y_at_build[q];
      const double moved = std::sqrt(dx * dx + dy * dy);
      const double allow = std::max(floor, speed * travel_time);
      near_halo[q] = 2.0 * moved + allow;
      p.near_allow[q] = (moved + allow) * (1.0 - kNearAllowSlack);
    }
    // The slow pairs, each thread its static range: near or far; a far pair takes the apart
    // state the kernel would give it (it is apart now and until the next refresh), which most
    // already hold. Its result is left: while the near pairs are valid, the gather reads the
    // near pairs' results at their places (and a checkpoint writes the zero of an apart pair
    // for it). Selects, not branches: near and far interleave unpredictably.
    const auto [first, last] = thread_share(slow);
    std::uint32_t count = 0;
    for (std::size_t k = first; k < last; ++k) {
      const std::uint32_t a = pebble_a[k], c = pebble_b[k];
      const double dx = x[c] - x[a], dy = y[c] - y[a];
      const double reach = radius[a] + radius[c] + near_halo[a] + near_halo[c];
      const bool near = dx * dx + dy * dy < reach * reach;
      near_place[k] = near ? 0u : PairList::kFar;
      shear[k] = near ? shear[k] : 0.0;
      normal_force[k] = near ? normal_force[k] : 0.0;
      sliding[k] = near ? sliding[k] : std::uint8_t{0};
      count += near ? 1u : 0u;
    }
    s.near_counts[static_cast<std::size_t>(omp_get_thread_num()) + 1] = count;
#pragma omp barrier
#pragma omp single
    {
      for (int t = 0; t < team; ++t)
        s.near_counts[static_cast<std::size_t>(t) + 1] +=
            s.near_counts[static_cast<std::size_t>(t)];
      const std::size_t near = s.near_counts[static_cast<std::size_t>(team)];
      pl.near_pair.resize(near);
      pl.near_pebble_a.resize(near);
      pl.near_pebble_b.resize(near);
      pl.near_body_a.resize(near);
      pl.near_body_b.resize(near);
      pl.near_params.resize(near);
    }
    // The near pairs in increasing order, with their columns and places. Every pair writes at
    // the next place and only a near one moves on, while this thread's places last.
    std::uint32_t place = s.near_counts[static_cast<std::size_t>(omp_get_thread_num())];
    const std::uint32_t end_place =
        s.near_counts[static_cast<std::size_t>(omp_get_thread_num()) + 1];
    for (std::size_t k = first; k < last && place < end_place; ++k) {
      const bool near = near_place[k] != PairList::kFar;
      near_place[k] = near ? place : PairList::kFar;
      pl.near_pair[place] = static_cast<std::uint32_t>(k);
      pl.near_pebble_a[place] = pebble_a[k];
      pl.near_pebble_b[place] = pebble_b[k];
      pl.near_body_a[place] = pl.body_a[k];
      pl.near_body_b[place] = pl.body_b[k];
      pl.near_params[place] = pl.params[k];
      place += near ? 1u : 0u;
    }
#pragma omp barrier
    // Each body's gather list without its far pairs, in the same order, a near pair's entry at
    // its place (walls' entries as they were). Counted, then written through a body's own
    // buffer (every entry written, only the kept ones moving on).
    auto kept_entry = [&](std::uint32_t entry, std::uint32_t& out) {
      if (entry >= wall_base) {
        out = entry;
        return true;
      }
      const std::uint32_t j = near_place[entry >> 1];
      out = 2 * j + (entry & 1u);
      return j != PairList::kFar;
    };
#pragma omp for schedule(static)
    for (std::ptrdiff_t i = 0; i < static_cast<std::ptrdiff_t>(bodies); ++i) {
      std::uint32_t entries = 0, unused;
      for (std::uint32_t e = body_start[i]; e < body_start[i + 1]; ++e)
        entries += kept_entry(body_entries[e], unused) ? 1u : 0u;
      near_body_start[i + 1] = entries;
    }
#pragma omp single
    {
      near_body_start[0] = 0;
      for (std::size_t i = 0; i < bodies; ++i)
        near_body_start[i + 1] += near_body_start[i];
      pl.near_body_entries.resize(near_body_start[bodies]);
    }
    std::uint32_t* const __restrict near_entries = pl.near_body_entries.data();
#pragma omp for schedule(static)
    for (std::ptrdiff_t i = 0; i < static_cast<std::ptrdiff_t>(bodies); ++i) {
      std::uint32_t out = near_body_start[i];
      const std::uint32_t end = near_body_start[i + 1];
      for (std::uint32_t e = body_start[i]; e < body_start[i + 1] && out < end; ++e) {
        std::uint32_t entry;
        const bool keep = kept_entry(body_entries[e], entry);
        near_entries[out] = entry;
        out += keep ? 1u : 0u;
      }
    }
  }
  pl.near_valid = true;
  world.list_state.max_near_excess = -std::numeric_limits<double>::infinity();
  ++world.stats.near_refresh_count;
}

}  // namespace gf
