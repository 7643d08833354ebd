#include "broadphase/broadphase.h"

#include <omp.h>

#include <algorithm>
#include <array>
#include <bit>
#include <cmath>

#include "broadphase/halo.h"
#include "broadphase/history.h"
#include "core/arrays.h"
#include "core/parallel.h"

namespace gf {

namespace {

// Candidate search runs over this many contiguous chunks of cells, whatever the thread count,
// and concatenates them in chunk order: the pair order never depends on the number of threads.
constexpr int kSearchChunks = 64;
constexpr int kMaxColors = 63;  // colour bits 0..62 in a 64-bit mask; the rest overflow
constexpr std::size_t kMaxCells = std::size_t{1} << 24;

// The grid over the domain [lo, hi] with cells of at least min_cell (m): the largest pebble's
// diameter plus the skin.
void configure_grid(CellGrid& g, Vec2 lo, Vec2 hi, double min_cell) {
  double h = min_cell;
  const double width = hi.x() - lo.x();
  const double height = hi.y() - lo.y();
  // A huge domain with tiny pebbles would need too many cells: coarser cells stay correct.
  while (std::ceil(width / h) * std::ceil(height / h) > static_cast<double>(kMaxCells))
    h *= 1.5;
  g.cell_size = h;
  g.origin_x = lo.x();
  g.origin_y = lo.y();
  g.nx = std::max(1, static_cast<int>(std::ceil(width / h)));
  g.ny = std::max(1, static_cast<int>(std::ceil(height / h)));
  g.cell_start.assign(g.cell_count() + 1, 0);
  g.wall_start.assign(g.cell_count() + 1, 0);
  g.walls_valid = false;
}

// Pebbles found outside the domain box [lo, hi] and with a NaN or inf position
// (WorldConditions).
struct BinCounts {
  std::uint64_t escaped = 0, non_finite = 0;
};

// Each pebble's cell and the cells' lists of pebbles (counting sort, in pebble order); `cursor`
// is scratch.
BinCounts bin_pebbles(CellGrid& g, const Pebbles& p, Vec2 lo, Vec2 hi,
                      std::vector<std::uint32_t>& cursor) {
  const std::size_t n = p.size();
  g.pebble_cell.resize(n);
  std::fill(g.cell_start.begin(), g.cell_start.end(), 0);
  std::uint64_t escaped = 0, non_finite = 0;
  const double inv_h = 1.0 / g.cell_size;
  const auto count = static_cast<std::ptrdiff_t>(n);
#pragma omp parallel for schedule(static) reduction(+ : escaped, non_finite) \
    if (count > kParallelMinimum)
  for (std::ptrdiff_t i = 0; i < count; ++i) {
    const auto k = static_cast<std::size_t>(i);
    const double x = p.x[k], y = p.y[k];
    std::uint32_t cell = 0;
    if (!std::isfinite(x) || !std::isfinite(y)) {
      ++non_finite;
    } else {
      if (x < lo.x() || x > hi.x() || y < lo.y() || y > hi.y()) ++escaped;
      const double fx = std::clamp((x - g.origin_x) * inv_h, 0.0, g.nx - 1.0);
      const double fy = std::clamp((y - g.origin_y) * inv_h, 0.0, g.ny - 1.0);
      cell = static_cast<std::uint32_t>(g.index_of(static_cast<int>(fx), static_cast<int>(fy)));
    }
    g.pebble_cell[k] = cell;
  }
  for (std::size_t k = 0; k < n; ++k)
    ++g.cell_start[g.pebble_cell[k] + 1];
  for (std::size_t c = 1; c < g.cell_start.size(); ++c)
    g.cell_start[c] += g.cell_start[c - 1];
  g.cell_pebbles.resize(n);
  cursor.assign(g.cell_start.begin(), g.cell_start.end() - 1);
  for (std::uint32_t k = 0; k < n; ++k)
    g.cell_pebbles[cursor[g.pebble_cell[k]]++] = k;
  return {escaped, non_finite};
}

// Each cell's list of the active walls within `reach` (m: the largest pebble's radius plus the
// skin) of any point of it.
void rasterize_walls(CellGrid& g, const Walls& w, double reach) {
  const double half_diagonal = 0.5 * std::sqrt(2.0) * g.cell_size;
  const double limit = reach + half_diagonal;
  // Two passes over the same cells: count, then fill.
  auto visit = [&](auto&& emit) {
    for (std::size_t wall = 0; wall < w.size(); ++wall) {
      if (!w.active[wall]) continue;
      const double xmin = std::min(w.x0[wall], w.x1[wall]) - limit;
      const double xmax = std::max(w.x0[wall], w.x1[wall]) + limit;
      const double ymin = std::min(w.y0[wall], w.y1[wall]) - limit;
      const double ymax = std::max(w.y0[wall], w.y1[wall]) + limit;
      const int i0 = g.column_of(xmin), i1 = g.column_of(xmax);
      const int j0 = g.row_of(ymin), j1 = g.row_of(ymax);
      for (int j = j0; j <= j1; ++j)
        for (int i = i0; i <= i1; ++i) {
          const double cx = g.origin_x + (i + 0.5) * g.cell_size;
          const double cy = g.origin_y + (j + 0.5) * g.cell_size;
          double t;
          const double d2 = distance_squared_to_segment(cx, cy, w.x0[wall], w.y0[wall], w.x1[wall],
                                                        w.y1[wall], t);
          if (d2 <= limit * limit) emit(g.index_of(i, j), wall);
        }
    }
  };
  std::fill(g.wall_start.begin(), g.wall_start.end(), 0);
  visit([&](std::size_t cell, std::size_t) { ++g.wall_start[cell + 1]; });
  for (std::size_t c = 1; c < g.wall_start.size(); ++c)
    g.wall_start[c] += g.wall_start[c - 1];
  g.cell_walls.resize(g.wall_start.back());
  std::vector<std::uint32_t> cursor(g.wall_start.begin(), g.wall_start.end() - 1);
  visit([&](std::size_t cell, std::size_t wall) {
    g.cell_walls[cursor[cell]++] = static_cast<std::uint16_t>(wall);
  });
  g.walls_valid = true;
}

// The pebbles' search data in cell order (BroadphaseScratch::placed_*), after the halos. A
// pebble whose reach exceeds half a cell is wide (why: assign_halos).
void place_in_cell_order(const CellGrid& g, const Pebbles& p, BroadphaseScratch& s) {
  const std::size_t n = p.size();
  s.placed_x.resize(n);
  s.placed_y.resize(n);
  s.placed_reach.resize(n);
  s.placed_body.resize(n);
  s.placed_wide.resize(n);
  const double half_cell = 0.5 * g.cell_size;
  const auto count = static_cast<std::ptrdiff_t>(n);
#pragma omp parallel for schedule(static) if (count > kParallelMinimum)
  for (std::ptrdiff_t i = 0; i < count; ++i) {
    const std::uint32_t k = g.cell_pebbles[static_cast<std::size_t>(i)];
    s.placed_x[i] = p.x[k];
    s.placed_y[i] = p.y[k];
    s.placed_reach[i] = p.radius[k] + p.halo[k];
    s.placed_body[i] = p.body[k];
    s.placed_wide[i] = s.placed_reach[i] > half_cell ? 1 : 0;
  }
}

// The pebbles' search data in cell order (place_in_cell_order): position (m), reach (radius +
// halo, m), body, wide flag.
struct PlacedPebbles {
  const double *x, *y, *reach;
  const std::uint32_t* body;
  const std::uint8_t* wide;
};

PlacedPebbles placed_pebbles(const BroadphaseScratch& s) {
  return {s.placed_x.data(), s.placed_y.data(), s.placed_reach.data(), s.placed_body.data(),
          s.placed_wide.data()};
}

// Candidate pairs of one chunk of cells, appended as (a, b) with a < b, and the pebbles' wall
// pairs as (pebble, wall); half_skin in m.
void search_chunk(const CellGrid& g, const PlacedPebbles& placed, const Walls& w, double half_skin,
                  std::size_t cell_begin, std::size_t cell_end,
                  std::vector<std::uint32_t>& out_pairs, std::vector<std::uint32_t>& out_walls) {
  const double* const px = placed.x;
  const double* const py = placed.y;
  const double* const preach = placed.reach;
  const std::uint32_t* const pbody = placed.body;
  const std::uint8_t* const pwide = placed.wide;
  const std::uint32_t* const cell_start = g.cell_start.data();
  const std::uint32_t* const pebble_at = g.cell_pebbles.data();
  // The box the grid's cells cover (pebbles beyond it are clamped into the border cells).
  const double lo_x = g.origin_x, lo_y = g.origin_y;
  const double hi_x = g.origin_x + g.nx * g.cell_size, hi_y = g.origin_y + g.ny * g.cell_size;
  // The chunks' vectors sit side by side in the scratch arrays, so their headers share cache
  // lines: pushing through them from two threads at once would make every push_back a cache
  // miss. Each chunk fills a local vector (the capacity moves in and out with it).
  std::vector<std::uint32_t> found_pairs, found_walls;
  found_pairs.swap(out_pairs);
  found_walls.swap(out_walls);
  found_walls.clear();
  // The narrow pebbles' candidates are written whether they are found or not, and the count
  // moves on only for a pair found: no branch on the distance test, which a third of the
  // candidates pass. found_pairs is the buffer, `found` its filled length.
  std::size_t found = 0;
  found_pairs.resize(found_pairs.capacity());
  for (std::size_t cell = cell_begin; cell < cell_end; ++cell) {
    const std::uint32_t begin = cell_start[cell], end = cell_start[cell + 1];
    if (begin == end) continue;
    int ci = 0, cj = 0;
    g.column_row(cell, ci, cj);
    // Half stencil: the cell itself (pebbles after this one), then E, NW, N, NE. Within a strip
    // cells are numbered by rows, so the rest of the cell and E are one run of places, and NW,
    // N, NE another: two contiguous ranges, visited in the order of the stencil. A neighbour
    // across a strip's edge is a run of its own, in the same order.
    const int strip_first = g.strip_first(ci), strip_last = g.strip_last(ci);
    const bool east_in_strip = ci < strip_last;
    const std::uint32_t east_end = east_in_strip ? cell_start[cell + 1 + 1] : end;
    struct Run {
      std::uint32_t begin, end;
    };
    std::array<Run, 4> runs{};  // beyond the first: E, NW, N..NE, NE as they apply
    int run_count = 0;
    auto add_cells = [&](int i_first, int i_last, int j) {  // columns of one strip, row j
      runs[run_count++] = {cell_start[g.index_of(i_first, j)],
                           cell_start[g.index_of(i_last, j) + 1]};
    };
    if (!east_in_strip && ci + 1 < g.nx) add_cells(ci + 1, ci + 1, cj);
    if (cj + 1 < g.ny) {
      if (ci - 1 >= 0 && ci - 1 < strip_first) add_cells(ci - 1, ci - 1, cj + 1);
      add_cells(std::max(ci - 1, strip_first), std::min(ci + 1, strip_last), cj + 1);
      if (ci + 1 < g.nx && ci + 1 > strip_last) add_cells(ci + 1, ci + 1, cj + 1);
    }
    std::size_t reach_places = east_end - begin;
    for (int r = 0; r < run_count; ++r)
      reach_places += runs[r].end - runs[r].begin;
    for (std::uint32_t s = begin; s < end; ++s) {
      const std::uint32_t a = pebble_at[s];
      if (found + 2 * reach_places > found_pairs.size())
        found_pairs.resize(std::max(2 * found_pairs.size(), found + 2 * reach_places + 1024));
      const double ax = px[s], ay = py[s], ar = preach[s];
      const std::uint32_t abody = pbody[s];
      auto test = [&](std::uint32_t s2) {
        // (radius + halo) of each side, summed: the same bits whichever side searches.
        const double dx = px[s2] - ax, dy = py[s2] - ay, reach = ar + preach[s2];
        if (dx * dx + dy * dy < reach * reach) {
          const std::uint32_t b = pebble_at[s2];
          if (found + 2 > found_pairs.size()) found_pairs.resize(2 * found_pairs.size() + 1024);
          found_pairs[found] = std::min(a, b);
          found_pairs[found + 1] = std::max(a, b);
          found += 2;
        }
      };
      if (pwide[s] == 0) {
        // A narrow pair reaches at most one cell; pairs with a wide pebble are found from the
        // wide side. One body's pebbles never touch.
        std::uint32_t* const out = found_pairs.data();
        auto test_narrow = [&](std::uint32_t s2) {
          const double dx = px[s2] - ax, dy = py[s2] - ay, reach = ar + preach[s2];
          const bool listed =
              (pbody[s2] != abody) & (pwide[s2] == 0) & (dx * dx + dy * dy < reach * reach);
          const std::uint32_t b = pebble_at[s2];
          out[found] = std::min(a, b);
          out[found + 1] = std::max(a, b);
          found += 2 * static_cast<std::size_t>(listed);
        };
        for (std::uint32_t s2 = s + 1; s2 < east_end; ++s2)
          test_narrow(s2);
        for (int r = 0; r < run_count; ++r)
          for (std::uint32_t s2 = runs[r].begin; s2 < runs[r].end; ++s2)
            test_narrow(s2);
      } else {
        // Full stencil over every cell the pebble's reach can touch. A pair of two wide pebbles
        // is taken by the one of larger reach (radius + halo; the lower index on a tie), so the
        // range is this pebble's reach twice: one fast dust disk's reach (a halo of a whole cell)
        // does not widen every wide pebble's stencil (in a clump fill most moving grains are
        // wide). A narrow partner's reach is below half a cell, which is below this pebble's.
        const double range = 2.0 * ar;
        const int i0 = g.column_of(ax - range), i1 = g.column_of(ax + range);
        const int j0 = g.row_of(ay - range), j1 = g.row_of(ay + range);
        for (int j = j0; j <= j1; ++j)
          // One row's cells i0..i1 within a strip are one run of places.
          for (int i = i0; i <= i1;) {
            const int run_last = std::min(i1, g.strip_last(i));
            const std::uint32_t run_end = cell_start[g.index_of(run_last, j) + 1];
            for (std::uint32_t s2 = cell_start[g.index_of(i, j)]; s2 < run_end; ++s2) {
              if (pbody[s2] == abody) continue;
              const double br = preach[s2];
              if (pwide[s2] == 0 || br < ar || (br == ar && a < pebble_at[s2])) test(s2);
            }
            i = run_last + 1;
          }
      }
      // A wall is listed within radius + halo + half the skin: a static wall is reached only
      // after the pebble moved further than its halo; a moving wall triggers a rebuild once it
      // moved half the skin.
      const double wall_reach = ar + half_skin;
      auto test_wall = [&](std::uint16_t wall) {
        double t;
        const double d2 =
            distance_squared_to_segment(ax, ay, w.x0[wall], w.y0[wall], w.x1[wall], w.y1[wall], t);
        if (d2 < wall_reach * wall_reach) {
          found_walls.push_back(a);
          found_walls.push_back(wall);
        }
      };
      // A pebble outside the box sits in a border cell whose wall list was made for the cell,
      // not for where the pebble is; a wide pebble may reach beyond its cell's list: such (rare)
      // pebbles test every active wall.
      const bool outside = ax < lo_x || ax > hi_x || ay < lo_y || ay > hi_y || pwide[s] != 0;
      if (outside) {
        for (std::size_t wall = 0; wall < w.size(); ++wall)
          if (w.active[wall]) test_wall(static_cast<std::uint16_t>(wall));
      } else {
        for (std::uint32_t s2 = g.wall_start[cell]; s2 < g.wall_start[cell + 1]; ++s2)
          test_wall(g.cell_walls[s2]);
      }
    }
  }
  found_pairs.resize(found);
  out_pairs.swap(found_pairs);
  out_walls.swap(found_walls);
}

void assign_halos(Pebbles& p, const HaloRule& rule) {
  const std::size_t n = p.size();
  p.halo.resize(n);
  const auto count = static_cast<std::ptrdiff_t>(n);
#pragma omp parallel for schedule(static) if (count > kParallelMinimum)
  for (std::ptrdiff_t i = 0; i < count; ++i)
    p.halo[static_cast<std::size_t>(i)] = rule.halo(static_cast<std::size_t>(i));
}

// Contact history of the previous list as CSR over the lower pebble, touching contacts only, in
// increasing pair order within a pebble. The pebble pairs in parallel: each thread counts its
// static range of pairs per pebble, the places follow from the counts in thread order, and each
// thread fills its range again; the CSR is the serial one at any thread count.
void collect_history(const PairList& old, std::size_t n, BroadphaseScratch& s) {
  s.history_start.resize(n + 1);
  fill_in_thread_order(
      old.pebble_a.size(), n, s.thread_fill, s.history_start.data(), nullptr,
      [&](std::size_t k, std::uint32_t* fill) {
        fill[old.pebble_a[k]] += old.shear[k] != 0.0 ? 1u : 0u;  // no branch: half of them touch
      },
      [&](std::uint32_t total) {
        s.history_partner.resize(total);
        s.history_shear.resize(total);
      },
      [&](std::size_t k, std::uint32_t* fill) {
        if (old.shear[k] == 0.0) return;
        const std::uint32_t slot = fill[old.pebble_a[k]]++;
        s.history_partner[slot] = old.pebble_b[k];
        s.history_shear[slot] = old.shear[k];
      });
  history_by_slot(
      n, 0, old.wall_pebble.size(), [&](std::size_t k) { return old.wall_pebble[k]; },
      [&](std::size_t k) { return static_cast<std::uint32_t>(old.wall_index[k]); },
      [&](std::size_t k) { return old.wall_shear[k]; }, s.wall_history_start,
      s.wall_history_partner, s.wall_history_shear, s.color_fill);
}

// Greedy colouring by owner body: each contact takes the lowest colour that neither of its
// bodies uses yet (a wall contact only marks its body). Contacts beyond 63 colours overflow.
void color_and_store(World& world) {
  BroadphaseScratch& s = world.scratch;
  PairList& pl = world.pairs;
  const Pebbles& p = world.pebbles;
  const std::size_t pair_count = s.canonical_a.size();
  const std::size_t wall_count = s.canonical_wall_pebble.size();
  s.pair_color.resize(pair_count);
  s.wall_color.resize(wall_count);
  int highest = -1;
  std::uint64_t overflow = 0;
  constexpr std::uint64_t kRegular = (std::uint64_t{1} << kMaxColors) - 1;
  // Only the colored strategy needs colours; the others keep one colour in canonical order.
  const bool colored = world.settings.force_strategy == ForceStrategy::colored;
  const RateClasses& rates = world.rates;
  // One colour and no overflow: every contact keeps its canonical place, and the serial passes
  // that count and place the colours are skipped.
  const bool canonical = !colored && !rates.config.active;
  if (!colored && !canonical) {
    std::fill(s.pair_color.begin(), s.pair_color.end(), 0);
    std::fill(s.wall_color.begin(), s.wall_color.end(), 0);
    highest = 0;
  }
  if (canonical) highest = 0;
  if (colored) s.body_colors.assign(world.bodies.size(), 0);
  // Multi-rate (gather strategy only): colour 0 holds the contacts among slow bodies, colour 1
  // those that involve a fast body, each in canonical order. A stable split: the pebble pairs'
  // places follow from each thread's count of slow pairs in its static range (the serial places
  // at any thread count).
  const bool split_by_rate = rates.config.active && !colored;
  if (split_by_rate) {
    const std::vector<std::uint16_t>& template_id = world.bodies.template_id;
    auto fast = [&](std::uint32_t pebble) {
      return rates.config.template_fast[template_id[p.body[pebble]]] != 0;
    };
    const int threads =
        pair_count > static_cast<std::size_t>(kParallelMinimum) ? omp_get_max_threads() : 1;
    std::vector<std::uint32_t>& slow_before = s.thread_fill;  // per thread, then its first place
    slow_before.assign(static_cast<std::size_t>(threads) + 1, 0);
    s.pair_slot.resize(pair_count);
#pragma omp parallel num_threads(threads)
    {
      const auto t = static_cast<std::size_t>(omp_get_thread_num());
      const std::pair<std::size_t, std::size_t> share = thread_share(pair_count);
      std::uint32_t slow = 0;
      for (std::size_t k = share.first; k < share.second; ++k) {
        const bool is_fast = fast(s.canonical_a[k]) || fast(s.canonical_b[k]);
        s.pair_color[k] = is_fast ? 1 : 0;
        slow += is_fast ? 0 : 1;
      }
      slow_before[t + 1] = slow;
#pragma omp barrier
#pragma omp single
      for (std::size_t u = 1; u < slow_before.size(); ++u)
        slow_before[u] += slow_before[u - 1];
      // implied barrier
      const std::uint32_t slow_total = slow_before.back();
      std::uint32_t next_slow = slow_before[t];
      std::uint32_t next_fast =
          slow_total + static_cast<std::uint32_t>(share.first) - slow_before[t];
      for (std::size_t k = share.first; k < share.second; ++k)
        s.pair_slot[k] = s.pair_color[k] != 0 ? next_fast++ : next_slow++;
    }
    for (std::size_t k = 0; k < wall_count; ++k)
      s.wall_color[k] = fast(s.canonical_wall_pebble[k]) ? 1 : 0;
    highest = 1;
  }
  for (std::size_t k = 0; k < (colored ? pair_count : 0); ++k) {
    const std::uint32_t ba = p.body[s.canonical_a[k]], bb = p.body[s.canonical_b[k]];
    const std::uint64_t free = ~(s.body_colors[ba] | s.body_colors[bb]) & kRegular;
    if (free == 0) {
      s.pair_color[k] = kMaxColors;
      ++overflow;
      continue;
    }
    const int c = std::countr_zero(free);
    s.pair_color[k] = static_cast<std::uint8_t>(c);
    s.body_colors[ba] |= std::uint64_t{1} << c;
    s.body_colors[bb] |= std::uint64_t{1} << c;
    highest = std::max(highest, c);
  }
  for (std::size_t k = 0; k < (colored ? wall_count : 0); ++k) {
    const std::uint32_t ba = p.body[s.canonical_wall_pebble[k]];
    const std::uint64_t free = ~s.body_colors[ba] & kRegular;
    if (free == 0) {
      s.wall_color[k] = kMaxColors;
      ++overflow;
      continue;
    }
    const int c = std::countr_zero(free);
    s.wall_color[k] = static_cast<std::uint8_t>(c);
    s.body_colors[ba] |= std::uint64_t{1} << c;
    highest = std::max(highest, c);
  }
  // Colours 0..highest, then the overflow as the last colour.
  const int colors = highest + 2;
  pl.color_count = colors;
  auto slot_of = [&](std::uint8_t c) { return c == kMaxColors ? colors - 1 : c; };
  pl.pair_color_begin.assign(static_cast<std::size_t>(colors) + 1, 0);
  pl.wall_color_begin.assign(static_cast<std::size_t>(colors) + 1, 0);
  if (canonical) {  // colour 0 holds everything, the overflow nothing
    pl.pair_color_begin[1] = pl.pair_color_begin[2] = static_cast<std::uint32_t>(pair_count);
    pl.wall_color_begin[1] = pl.wall_color_begin[2] = static_cast<std::uint32_t>(wall_count);
  } else {
    if (split_by_rate) {  // the counts of slow and fast pairs; no overflow
      pl.pair_color_begin[1] = s.thread_fill.back();
      pl.pair_color_begin[2] = static_cast<std::uint32_t>(pair_count) - s.thread_fill.back();
    }
    for (std::size_t k = 0; k < (split_by_rate ? 0 : pair_count); ++k)
      ++pl.pair_color_begin[slot_of(s.pair_color[k]) + 1];
    for (std::size_t k = 0; k < wall_count; ++k)
      ++pl.wall_color_begin[slot_of(s.wall_color[k]) + 1];
    for (int c = 1; c <= colors; ++c) {
      pl.pair_color_begin[c] += pl.pair_color_begin[c - 1];
      pl.wall_color_begin[c] += pl.wall_color_begin[c - 1];
    }
  }

  pl.resize_pairs(pair_count);
  // Each contact's place (in colour order, canonical order within a colour) first, then the
  // stores, which write disjoint places, in parallel.
  if (!canonical && !split_by_rate) {  // (split_by_rate placed them above)
    s.pair_slot.resize(pair_count);
    s.color_fill.assign(pl.pair_color_begin.begin(), pl.pair_color_begin.end() - 1);
    for (std::size_t k = 0; k < pair_count; ++k)
      s.pair_slot[k] = s.color_fill[slot_of(s.pair_color[k])]++;
  }
  const auto pairs = static_cast<std::ptrdiff_t>(pair_count);
#pragma omp parallel for schedule(static) if (pairs > kParallelMinimum)
  for (std::ptrdiff_t i = 0; i < pairs; ++i) {
    const auto k = static_cast<std::size_t>(i);
    const std::uint32_t slot = canonical ? static_cast<std::uint32_t>(k) : s.pair_slot[k];
    pl.normal_force[slot] = 0.0;
    pl.sliding[slot] = 0;
    const std::uint32_t a = s.canonical_a[k], b = s.canonical_b[k];
    pl.pebble_a[slot] = a;
    pl.pebble_b[slot] = b;
    pl.body_a[slot] = p.body[a];
    pl.body_b[slot] = p.body[b];
    pl.params[slot] = world.materials.index(p.material[a], p.material[b]);
    pl.shear[slot] = s.canonical_shear[k];
  }

  pl.wall_pebble.resize(wall_count);
  pl.wall_body.resize(wall_count);
  pl.wall_index.resize(wall_count);
  pl.wall_params.resize(wall_count);
  pl.wall_shear.resize(wall_count);
  pl.wall_normal_force.assign(wall_count, 0.0);
  pl.wall_sliding.assign(wall_count, 0);
  pl.wall_force_x.assign(wall_count, 0.0);
  pl.wall_force_y.assign(wall_count, 0.0);
  pl.wall_point_x.assign(wall_count, 0.0);
  pl.wall_point_y.assign(wall_count, 0.0);
  s.color_fill.assign(pl.wall_color_begin.begin(), pl.wall_color_begin.end() - 1);
  for (std::size_t k = 0; k < wall_count; ++k) {  // few: no thread team
    const std::uint32_t slot =
        canonical ? static_cast<std::uint32_t>(k) : s.color_fill[slot_of(s.wall_color[k])]++;
    const std::uint32_t a = s.canonical_wall_pebble[k];
    const std::uint16_t wall = s.canonical_wall[k];
    pl.wall_pebble[slot] = a;
    pl.wall_body[slot] = p.body[a];
    pl.wall_index[slot] = wall;
    pl.wall_params[slot] = world.materials.index(p.material[a], world.walls.material[wall]);
    pl.wall_shear[slot] = s.canonical_wall_shear[k];
  }
  world.conditions.overflow_contacts = overflow;
  pl.fast_pair_begin =
      rates.config.active ? pl.pair_color_begin[1] : static_cast<std::uint32_t>(pair_count);
  pl.fast_wall_begin =
      rates.config.active ? pl.wall_color_begin[1] : static_cast<std::uint32_t>(wall_count);
  world.list_state.accumulation_ready = false;
}

}  // namespace

double distance_squared_to_segment(double px, double py, double ax, double ay, double bx, double by,
                                   double& t) {
  const double ex = bx - ax, ey = by - ay;
  const double length2 = ex * ex + ey * ey;
  t = length2 > 0.0 ? std::clamp(((px - ax) * ex + (py - ay) * ey) / length2, 0.0, 1.0) : 0.0;
  const double dx = ax + t * ex - px, dy = ay + t * ey - py;
  return dx * dx + dy * dy;
}

void refresh_pair_list(World& world) {
  // The current list, in its order, becomes the canonical one and is coloured again; the
  // positions at the last build stay, so the skin criterion carries on unchanged.
  BroadphaseScratch& s = world.scratch;
  const PairList& pl = world.pairs;
  s.canonical_a = pl.pebble_a;
  s.canonical_b = pl.pebble_b;
  s.canonical_shear = pl.shear;
  s.canonical_wall_pebble = pl.wall_pebble;
  s.canonical_wall = pl.wall_index;
  s.canonical_wall_shear = pl.wall_shear;
  color_and_store(world);
  world.list_state.pairs_refresh_needed = false;
}

bool pair_list_stale(const World& world) {
  return world.list_state.rebuild_needed || world.list_state.max_halo_excess > 0.0 ||
         (world.rates.config.active && world.rates.state.fast_halo_excess > 0.0) ||
         world.list_state.max_wall_displacement > 0.5 * world.settings.skin;
}

void rebuild_pair_list(World& world) {
  CellGrid& g = world.grid;
  const double needed_cell = 2.0 * world.scene.max_pebble_radius + world.settings.skin;
  if (g.cell_size < needed_cell || g.cell_start.size() != g.cell_count() + 1)
    configure_grid(g, world.settings.domain_min, world.settings.domain_max, needed_cell);
  const BinCounts counts = bin_pebbles(g, world.pebbles, world.settings.domain_min,
                                       world.settings.domain_max, world.scratch.color_fill);
  world.conditions.escaped_bodies = counts.escaped;
  world.conditions.non_finite = counts.non_finite;
  if (!g.walls_valid || world.walls.any_moving())
    rasterize_walls(g, world.walls, world.scene.max_pebble_radius + world.settings.skin);
  assign_halos(world.pebbles, HaloRule(world));
  world.scratch.slow_reach = -1.0;  // the fast pairs' rebuild finds it from these halos
  place_in_cell_order(g, world.pebbles, world.scratch);

  // Chunk boundaries that split the pebbles evenly over the cells (fixed count, see above).
  BroadphaseScratch& s = world.scratch;
  s.thread_pairs.resize(kSearchChunks);
  s.thread_wall_pairs.resize(kSearchChunks);
  std::array<std::size_t, kSearchChunks + 1> chunk_cell{};
  {
    const std::size_t n = world.pebbles.size();
    std::size_t cell = 0;
    for (int c = 1; c < kSearchChunks; ++c) {
      const std::size_t target = n * static_cast<std::size_t>(c) / kSearchChunks;
      while (cell < g.cell_count() && g.cell_start[cell] < target)
        ++cell;
      chunk_cell[c] = cell;
    }
    chunk_cell[kSearchChunks] = g.cell_count();
  }
  const PlacedPebbles placed = placed_pebbles(s);
  const double half_skin = 0.5 * world.settings.skin;
#pragma omp parallel for schedule(dynamic, 1)
  for (int c = 0; c < kSearchChunks; ++c)
    search_chunk(g, placed, world.walls, half_skin, chunk_cell[c], chunk_cell[c + 1],
                 s.thread_pairs[c], s.thread_wall_pairs[c]);

  mark_fast_movers(world);  // at the speeds of this build, kept until the next
  collect_history(world.pairs, world.pebbles.size(), s);
  // Concatenate the chunks in chunk order, each with the history looked up, in parallel: every
  // chunk writes its own slice.
  std::array<std::size_t, kSearchChunks + 1> pair_offset{}, wall_offset{};
  for (int c = 0; c < kSearchChunks; ++c) {
    pair_offset[c + 1] = pair_offset[c] + s.thread_pairs[c].size() / 2;
    wall_offset[c + 1] = wall_offset[c] + s.thread_wall_pairs[c].size() / 2;
  }
  s.canonical_a.resize(pair_offset[kSearchChunks]);
  s.canonical_b.resize(pair_offset[kSearchChunks]);
  s.canonical_shear.resize(pair_offset[kSearchChunks]);
  s.canonical_wall_pebble.resize(wall_offset[kSearchChunks]);
  s.canonical_wall.resize(wall_offset[kSearchChunks]);
  s.canonical_wall_shear.resize(wall_offset[kSearchChunks]);
#pragma omp parallel for schedule(dynamic, 1)
  for (int c = 0; c < kSearchChunks; ++c) {
    const auto& pairs = s.thread_pairs[c];
    for (std::size_t k = 0, out = pair_offset[c]; k < pairs.size(); k += 2, ++out) {
      s.canonical_a[out] = pairs[k];
      s.canonical_b[out] = pairs[k + 1];
      s.canonical_shear[out] =
          find_history(s.history_start, s.history_partner, s.history_shear, pairs[k], pairs[k + 1]);
    }
    const auto& walls = s.thread_wall_pairs[c];
    for (std::size_t k = 0, out = wall_offset[c]; k < walls.size(); k += 2, ++out) {
      s.canonical_wall_pebble[out] = walls[k];
      s.canonical_wall[out] = static_cast<std::uint16_t>(walls[k + 1]);
      s.canonical_wall_shear[out] = find_history(s.wall_history_start, s.wall_history_partner,
                                                 s.wall_history_shear, walls[k], walls[k + 1]);
    }
  }
  color_and_store(world);

  Pebbles& p = world.pebbles;
  std::copy(p.x.begin(), p.x.end(), p.x_at_build.begin());
  std::copy(p.y.begin(), p.y.end(), p.y_at_build.begin());
  Walls& w = world.walls;
  w.x0_at_build = w.x0;
  w.y0_at_build = w.y0;
  w.x1_at_build = w.x1;
  w.y1_at_build = w.y1;
  world.list_state.max_halo_excess =
      -0.5 * world.settings.skin;  // nothing moved: every excess is -halo
  world.list_state.max_wall_displacement = 0.0;
  world.list_state.rebuild_needed = false;
  world.list_state.pairs_refresh_needed = false;
  ++world.progress.rebuild_count;
}

void brute_force_pairs(const Pebbles& p, const Walls& w, double skin,
                       std::vector<std::pair<std::uint32_t, std::uint32_t>>& pebble_pairs,
                       std::vector<std::pair<std::uint32_t, std::uint16_t>>& wall_pairs) {
  pebble_pairs.clear();
  wall_pairs.clear();
  for (std::uint32_t a = 0; a < p.size(); ++a) {
    for (std::uint32_t b = a + 1; b < p.size(); ++b) {
      if (p.body[a] == p.body[b]) continue;
      const double dx = p.x[b] - p.x[a], dy = p.y[b] - p.y[a];
      const double limit = (p.radius[a] + p.halo[a]) + (p.radius[b] + p.halo[b]);
      if (dx * dx + dy * dy < limit * limit) pebble_pairs.emplace_back(a, b);
    }
    for (std::uint16_t wall = 0; wall < w.size(); ++wall) {
      if (!w.active[wall]) continue;
      double t;
      const double d2 = distance_squared_to_segment(p.x[a], p.y[a], w.x0[wall], w.y0[wall],
                                                    w.x1[wall], w.y1[wall], t);
      const double limit = (p.radius[a] + p.halo[a]) + 0.5 * skin;
      if (d2 < limit * limit) wall_pairs.emplace_back(a, wall);
    }
  }
}

}  // namespace gf
