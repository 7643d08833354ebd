#include "broadphase/fast_pairs.h"

#include <omp.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

#include "broadphase/broadphase.h"
#include "broadphase/halo.h"
#include "broadphase/history.h"
#include "core/arrays.h"
#include "core/parallel.h"

namespace gf {

namespace {

// The fast pebbles are searched in this many contiguous chunks, whatever the thread count, and
// their pairs concatenated in chunk order: the block's order never depends on the threads.
constexpr int kFastChunks = 16;

// The largest slow reach (radius + halo, m): the search's range. The slow halos change only at a
// full build, so the scan is kept until the next one (a smaller maximum after bodies left is
// still a bound; the pairs found do not depend on the range, only the cells visited).
double slow_reach(World& world, const HaloRule& rule) {
  BroadphaseScratch& s = world.scratch;
  if (s.slow_reach >= 0.0) return s.slow_reach;
  const Pebbles& p = world.pebbles;
  const auto n = static_cast<std::ptrdiff_t>(p.size());
  double reach = 0.0;
#pragma omp parallel for schedule(static) reduction(max : reach) if (n > kParallelMinimum)
  for (std::ptrdiff_t i = 0; i < n; ++i) {
    const auto q = static_cast<std::size_t>(i);
    if (!rule.fast(p.body[q])) reach = std::max(reach, p.radius[q] + p.halo[q]);
  }
  s.slow_reach = reach;
  return reach;
}

// The largest (distance moved since the build - halo, m) over the slow pebbles: only needed when
// the step's largest over every pebble is positive (a fast pebble may have set it).
double slow_excess(const World& world, const HaloRule& rule) {
  if (!(world.list_state.max_halo_excess > 0.0)) return world.list_state.max_halo_excess;
  const Pebbles& p = world.pebbles;
  const auto n = static_cast<std::ptrdiff_t>(p.size());
  double excess = -std::numeric_limits<double>::infinity();
#pragma omp parallel for schedule(static) reduction(max : excess) if (n > kParallelMinimum)
  for (std::ptrdiff_t i = 0; i < n; ++i) {
    const auto q = static_cast<std::size_t>(i);
    if (rule.fast(p.body[q])) continue;
    const double dx = p.x[q] - p.x_at_build[q], dy = p.y[q] - p.y_at_build[q];
    excess = std::max(excess, std::sqrt(dx * dx + dy * dy) - p.halo[q]);
  }
  return excess;
}

// Whether the state allows the fast block alone to be rebuilt, apart from the slow pebbles'
// checks: multi-rate with the setting on, no structural change pending, no wall moving (the slow
// wall pairs were found at the walls' build positions), the grid of the last full build still
// holding every pebble, and every fast pebble finite and inside the domain (the full build
// counts the others). Lists the fast pebbles, in increasing order.
bool state_allows(World& world, const HaloRule& rule) {
  const RateClasses& rc = world.rates;
  const PairList& pl = world.pairs;
  const CellGrid& g = world.grid;
  const Pebbles& p = world.pebbles;
  const Bodies& b = world.bodies;
  const Walls& w = world.walls;
  if (!rc.config.active) return false;
  if (world.list_state.rebuild_needed || world.list_state.pairs_refresh_needed) return false;
  if (world.list_state.max_wall_displacement > 0.5 * world.settings.skin) return false;
  if (w.any_moving()) return false;
  if (!g.walls_valid || g.cell_count() == 0 || g.cell_start.size() != g.cell_count() + 1 ||
      g.cell_start.back() != p.size() || g.cell_pebbles.size() != p.size())
    return false;
  if (pl.fast_pair_begin > pl.pair_count() || pl.fast_wall_begin > pl.wall_pair_count())
    return false;
  std::vector<std::uint32_t>& fast = world.scratch.fast_pebbles;
  fast.clear();
  for (std::uint32_t body = 0; body < b.size(); ++body)
    if (rule.fast(body))
      for (std::uint32_t q = b.first_pebble[body]; q < b.first_pebble[body] + b.pebble_count[body];
           ++q)
        fast.push_back(q);
  const Vec2 lo = world.settings.domain_min, hi = world.settings.domain_max;
  for (const std::uint32_t q : fast) {
    const double x = p.x[q], y = p.y[q];
    if (!std::isfinite(x) || !std::isfinite(y) || x < lo.x() || x > hi.x() || y < lo.y() ||
        y > hi.y())
      return false;
  }
  return true;
}

// The new block's slow bodies against the check a partner's pebbles take at a step's end (moved
// since the build + twice the body's travel over a step <= halo:
// RateClasses::Scratch::excess_margin): each may move on the sub-steps of this step already.
bool partners_within_halos(const World& world, const HaloRule& rule) {
  const Pebbles& p = world.pebbles;
  const Bodies& b = world.bodies;
  const BroadphaseScratch& s = world.scratch;
  auto within = [&](std::uint32_t body) {
    const double margin = partner_check_margin(
        world, body, std::sqrt(b.vx[body] * b.vx[body] + b.vy[body] * b.vy[body]));
    bool ok = true;
    for (std::uint32_t q = b.first_pebble[body]; q < b.first_pebble[body] + b.pebble_count[body];
         ++q) {
      const double dx = p.x[q] - p.x_at_build[q], dy = p.y[q] - p.y_at_build[q];
      ok &= std::sqrt(dx * dx + dy * dy) + margin <= p.halo[q];
    }
    return ok;
  };
  bool ok = true;
  for (int c = 0; c < kFastChunks; ++c) {
    for (const std::uint32_t q : s.thread_pairs[static_cast<std::size_t>(c)])
      if (!rule.fast(p.body[q])) ok &= within(p.body[q]);
  }
  return ok;
}

// The old block's touching pairs (shear != 0) as CSR over the fast pebbles (their slot in
// `fast`): a pebble pair under its fast side (the lower one if both are), a wall pair under its
// pebble; in increasing pair order within a pebble.
void collect_fast_history(World& world, const HaloRule& rule) {
  const PairList& pl = world.pairs;
  const Pebbles& p = world.pebbles;
  BroadphaseScratch& s = world.scratch;
  const std::vector<std::uint32_t>& slot = s.pebble_slot;
  const std::size_t fast = s.fast_pebbles.size();
  auto key_side = [&](std::size_t k) {
    return rule.fast(p.body[pl.pebble_a[k]]) ? pl.pebble_a[k] : pl.pebble_b[k];
  };
  history_by_slot(
      fast, pl.fast_pair_begin, pl.pair_count(), [&](std::size_t k) { return slot[key_side(k)]; },
      [&](std::size_t k) {
        return key_side(k) == pl.pebble_a[k] ? pl.pebble_b[k] : pl.pebble_a[k];
      },
      [&](std::size_t k) { return pl.shear[k]; }, s.history_start, s.history_partner,
      s.history_shear, s.color_fill);
  history_by_slot(
      fast, pl.fast_wall_begin, pl.wall_pair_count(),
      [&](std::size_t k) { return slot[pl.wall_pebble[k]]; },
      [&](std::size_t k) { return static_cast<std::uint32_t>(pl.wall_index[k]); },
      [&](std::size_t k) { return pl.wall_shear[k]; }, s.wall_history_start, s.wall_history_partner,
      s.wall_history_shear, s.color_fill);
}

// Calls visit(first, last) for the runs of places (in cell order) that cover the cells of
// columns i0..i1 in rows j0..j1: within a strip, one row's cells are one run.
template <class Visit>
void for_cell_runs(const CellGrid& g, int i0, int i1, int j0, int j1, Visit&& visit) {
  for (int j = j0; j <= j1; ++j)
    for (int i = i0; i <= i1;) {
      const int run_last = std::min(i1, g.strip_last(i));
      visit(g.index_of(i, j), g.index_of(run_last, j));
      i = run_last + 1;
    }
}

// The pairs of the fast pebbles fast[begin .. end): against the slow pebbles at their build
// positions (the last full build's grid), against the fast pebbles of higher index where they
// are now (fast_cells: (cell << 32 | slot), sorted), against the walls at their build positions.
// (a, b) with a < b, and (pebble, wall), appended. The fast pebbles, their halos and cells are
// the scratch's (fast_pebbles, fast_halo, fast_cells); reaches and half_skin in m.
void search_fast_chunk(const CellGrid& g, const Pebbles& p, const Walls& w,
                       const BroadphaseScratch& s, const HaloRule& rule, double half_skin,
                       std::size_t begin, std::size_t end, double max_slow_reach,
                       double max_fast_reach, std::vector<std::uint32_t>& pairs,
                       std::vector<std::uint32_t>& walls) {
  const std::vector<std::uint32_t>& fast = s.fast_pebbles;
  const std::vector<std::uint64_t>& cells = s.fast_cells;
  const double half_cell = 0.5 * g.cell_size;
  const double lo_x = g.origin_x, lo_y = g.origin_y;
  const double hi_x = g.origin_x + g.nx * g.cell_size, hi_y = g.origin_y + g.ny * g.cell_size;
  pairs.clear();
  walls.clear();
  for (std::size_t i = begin; i < end; ++i) {
    const std::uint32_t a = fast[i], abody = p.body[a];
    const double ax = p.x[a], ay = p.y[a], ar = p.radius[a] + s.fast_halo[i];
    // Slow pebbles, each (radius + halo) at its build position.
    const double slow_range = ar + max_slow_reach;
    for_cell_runs(g, g.column_of(ax - slow_range), g.column_of(ax + slow_range),
                  g.row_of(ay - slow_range), g.row_of(ay + slow_range),
                  [&](std::size_t first_cell, std::size_t last_cell) {
                    for (std::uint32_t place = g.cell_start[first_cell];
                         place < g.cell_start[last_cell + 1]; ++place) {
                      const std::uint32_t b = g.cell_pebbles[place];
                      if (rule.fast(p.body[b])) continue;  // found where it is now, below
                      const double dx = p.x_at_build[b] - ax, dy = p.y_at_build[b] - ay;
                      const double reach = ar + (p.radius[b] + p.halo[b]);
                      if (dx * dx + dy * dy < reach * reach) {
                        pairs.push_back(std::min(a, b));
                        pairs.push_back(std::max(a, b));
                      }
                    }
                  });
    // Fast pebbles of higher index, where they are now.
    const double fast_range = ar + max_fast_reach;
    for_cell_runs(g, g.column_of(ax - fast_range), g.column_of(ax + fast_range),
                  g.row_of(ay - fast_range), g.row_of(ay + fast_range),
                  [&](std::size_t first_cell, std::size_t last_cell) {
                    auto at = std::lower_bound(cells.begin(), cells.end(),
                                               static_cast<std::uint64_t>(first_cell) << 32);
                    for (; at != cells.end() && (*at >> 32) <= last_cell; ++at) {
                      const auto slot = static_cast<std::uint32_t>(*at);
                      const std::uint32_t b = fast[slot];
                      if (b <= a || p.body[b] == abody) continue;
                      const double dx = p.x[b] - ax, dy = p.y[b] - ay;
                      const double reach = ar + (p.radius[b] + s.fast_halo[slot]);
                      if (dx * dx + dy * dy < reach * reach) {
                        pairs.push_back(a);
                        pairs.push_back(b);
                      }
                    }
                  });
    // Walls, within radius + halo + half the skin of where the last full build saw them (as the
    // full search lists them); a wide pebble, or one outside the grid's box, tests every wall.
    const double wall_reach = ar + half_skin;
    auto test_wall = [&](std::uint16_t wall) {
      double t;
      const double d2 =
          distance_squared_to_segment(ax, ay, w.x0_at_build[wall], w.y0_at_build[wall],
                                      w.x1_at_build[wall], w.y1_at_build[wall], t);
      if (d2 < wall_reach * wall_reach) {
        walls.push_back(a);
        walls.push_back(wall);
      }
    };
    if (ax < lo_x || ax > hi_x || ay < lo_y || ay > hi_y || ar > half_cell) {
      for (std::size_t wall = 0; wall < w.size(); ++wall)
        if (w.active[wall]) test_wall(static_cast<std::uint16_t>(wall));
    } else {
      const std::size_t cell = g.index_of(g.column_of(ax), g.row_of(ay));
      for (std::uint32_t place = g.wall_start[cell]; place < g.wall_start[cell + 1]; ++place)
        test_wall(g.cell_walls[place]);
    }
  }
}

// The fast pebbles' new halos (in fast_halo, by slot) and the search for their pairs, into the
// chunks' buffers. Changes nothing of the world's state.
void search_fast_pairs(World& world, const HaloRule& rule, double max_slow_reach) {
  const Pebbles& p = world.pebbles;
  const CellGrid& g = world.grid;
  BroadphaseScratch& s = world.scratch;
  const std::vector<std::uint32_t>& fast = s.fast_pebbles;
  double max_fast_reach = 0.0;
  s.fast_halo.resize(fast.size());
  s.fast_cells.resize(fast.size());
  for (std::size_t i = 0; i < fast.size(); ++i) {
    const std::uint32_t q = fast[i];
    s.fast_halo[i] = rule.halo(q);
    max_fast_reach = std::max(max_fast_reach, p.radius[q] + s.fast_halo[i]);
    const std::size_t cell = g.index_of(g.column_of(p.x[q]), g.row_of(p.y[q]));
    s.fast_cells[i] = static_cast<std::uint64_t>(cell) << 32 | i;
  }
  std::sort(s.fast_cells.begin(), s.fast_cells.end());
  // In fixed chunks of the fast pebbles.
  s.thread_pairs.resize(kFastChunks);
  s.thread_wall_pairs.resize(kFastChunks);
  const std::size_t count = fast.size();
  const double half_skin = 0.5 * world.settings.skin;
#pragma omp parallel for schedule(dynamic, 1) if (count > kParallelMinimum)
  for (int c = 0; c < kFastChunks; ++c)
    search_fast_chunk(g, p, world.walls, s, rule, half_skin,
                      count * static_cast<std::size_t>(c) / kFastChunks,
                      count * static_cast<std::size_t>(c + 1) / kFastChunks, max_slow_reach,
                      max_fast_reach, s.thread_pairs[static_cast<std::size_t>(c)],
                      s.thread_wall_pairs[static_cast<std::size_t>(c)]);
}

// The searched block into the pair list, after the slow pairs, with the old block's history;
// the fast pebbles' halos and build positions.
void store_fast_block(World& world, const HaloRule& rule, double slow_max_excess) {
  Pebbles& p = world.pebbles;
  PairList& pl = world.pairs;
  BroadphaseScratch& s = world.scratch;
  const std::vector<std::uint32_t>& fast = s.fast_pebbles;
  s.pebble_slot.resize(p.size());
  for (std::size_t i = 0; i < fast.size(); ++i)
    s.pebble_slot[fast[i]] = static_cast<std::uint32_t>(i);
  collect_fast_history(world, rule);
  double smallest_halo = std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < fast.size(); ++i) {
    const std::uint32_t q = fast[i];
    p.halo[q] = s.fast_halo[i];
    p.x_at_build[q] = p.x[q];
    p.y_at_build[q] = p.y[q];
    smallest_halo = std::min(smallest_halo, p.halo[q]);
  }
  // The new block after the slow pairs, chunk by chunk, with the history looked up.
  const std::size_t first_pair = pl.fast_pair_begin, first_wall = pl.fast_wall_begin;
  std::array<std::size_t, kFastChunks + 1> pair_offset{}, wall_offset{};
  for (int c = 0; c < kFastChunks; ++c) {
    const auto u = static_cast<std::size_t>(c);
    pair_offset[u + 1] = pair_offset[u] + s.thread_pairs[u].size() / 2;
    wall_offset[u + 1] = wall_offset[u] + s.thread_wall_pairs[u].size() / 2;
  }
  const std::size_t pairs = first_pair + pair_offset[kFastChunks];
  const std::size_t wall_pairs = first_wall + wall_offset[kFastChunks];
  pl.resize_pairs(pairs);
  for (int c = 0; c < kFastChunks; ++c) {
    const auto u = static_cast<std::size_t>(c);
    const std::vector<std::uint32_t>& found = s.thread_pairs[u];
    for (std::size_t i = 0, k = first_pair + pair_offset[u]; i < found.size(); i += 2, ++k) {
      const std::uint32_t qa = found[i], qb = found[i + 1];
      const std::uint32_t side = rule.fast(p.body[qa]) ? qa : qb;
      pl.pebble_a[k] = qa;
      pl.pebble_b[k] = qb;
      pl.body_a[k] = p.body[qa];
      pl.body_b[k] = p.body[qb];
      pl.params[k] = world.materials.index(p.material[qa], p.material[qb]);
      pl.shear[k] = find_history(s.history_start, s.history_partner, s.history_shear,
                                 s.pebble_slot[side], side == qa ? qb : qa);
      pl.normal_force[k] = 0.0;
      pl.sliding[k] = 0;
    }
  }
  pl.resize_wall_pairs(wall_pairs);
  for (int c = 0; c < kFastChunks; ++c) {
    const auto u = static_cast<std::size_t>(c);
    const std::vector<std::uint32_t>& found = s.thread_wall_pairs[u];
    for (std::size_t i = 0, k = first_wall + wall_offset[u]; i < found.size(); i += 2, ++k) {
      const std::uint32_t q = found[i];
      const auto wall = static_cast<std::uint16_t>(found[i + 1]);
      pl.wall_pebble[k] = q;
      pl.wall_body[k] = p.body[q];
      pl.wall_index[k] = wall;
      pl.wall_params[k] = world.materials.index(p.material[q], world.walls.material[wall]);
      pl.wall_shear[k] = find_history(s.wall_history_start, s.wall_history_partner,
                                      s.wall_history_shear, s.pebble_slot[q], wall);
      pl.wall_normal_force[k] = pl.wall_force_x[k] = pl.wall_force_y[k] = 0.0;
      pl.wall_point_x[k] = pl.wall_point_y[k] = 0.0;
      pl.wall_sliding[k] = 0;
    }
  }
  // Colour 0 the slow pairs, colour 1 the fast ones, no overflow (color_and_store's split).
  pl.color_count = 3;
  pl.pair_color_begin.assign({0u, static_cast<std::uint32_t>(first_pair),
                              static_cast<std::uint32_t>(pairs),
                              static_cast<std::uint32_t>(pairs)});
  pl.wall_color_begin.assign({0u, static_cast<std::uint32_t>(first_wall),
                              static_cast<std::uint32_t>(wall_pairs),
                              static_cast<std::uint32_t>(wall_pairs)});
  // Nothing fast has moved since this build; the fast set's check starts again at the step's end.
  world.list_state.max_halo_excess = std::max(slow_max_excess, -smallest_halo);
  world.rates.state.fast_halo_excess = -std::numeric_limits<double>::infinity();
}

}  // namespace

bool rebuild_fast_pairs_if_enough(World& world, std::size_t& old_pair_count) {
  const HaloRule rule(world);
  if (!state_allows(world, rule)) return false;
  const double excess = slow_excess(world, rule);
  if (excess > 0.0) return false;  // a slow pebble left its halo: the slow pairs need a build
  search_fast_pairs(world, rule, slow_reach(world, rule));
  if (!partners_within_halos(world, rule)) return false;
  old_pair_count = world.pairs.pair_count();
  store_fast_block(world, rule, excess);
  mark_fast_movers(world);  // at the speeds of this build, as a full build does
  ++world.stats.fast_rebuild_count;
  return true;
}

}  // namespace gf
