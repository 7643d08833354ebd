// The Verlet pair list (broadphase/broadphase.h, pair_list.h): exactness against the O(N^2)
// reference, colour invariants, and contact history across rebuilds and re-orderings.
//
// Set comparisons are exact (the candidate test is a strict inequality on the same distances);
// history comparisons are bitwise (the history is copied, never recomputed). Where two runs are
// compared after different body orders, the tolerance is stated.

#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <map>
#include <random>
#include <set>
#include <utility>
#include <vector>

#include "broadphase/broadphase.h"
#include "contact/forces.h"
#include "core/world.h"
#include "engine/step.h"
#include "scene_helpers.h"

namespace {

using namespace gf;
using PebblePairs = std::vector<std::pair<std::uint32_t, std::uint32_t>>;
using WallPairs = std::vector<std::pair<std::uint32_t, std::uint16_t>>;

// The list's pairs as sorted (lower, higher) pebble pairs and (pebble, wall) pairs.
void list_pairs(const World& w, PebblePairs& pebbles, WallPairs& walls) {
  pebbles.clear();
  walls.clear();
  const PairList& pl = w.pairs;
  for (std::size_t k = 0; k < pl.pair_count(); ++k) {
    pebbles.emplace_back(std::min(pl.pebble_a[k], pl.pebble_b[k]),
                         std::max(pl.pebble_a[k], pl.pebble_b[k]));
  }
  for (std::size_t k = 0; k < pl.wall_pair_count(); ++k)
    walls.emplace_back(pl.wall_pebble[k], pl.wall_index[k]);
  std::sort(pebbles.begin(), pebbles.end());
  std::sort(walls.begin(), walls.end());
}

// Rebuilds the list (and what the force strategy needs, as step() does after a rebuild) and
// checks it against brute_force_pairs with the halos the build assigned.
void check_against_brute_force(World& w) {
  rebuild_pair_list(w);
  prepare_force_accumulation(w);
  PebblePairs list, brute;
  WallPairs list_walls, brute_walls;
  list_pairs(w, list, list_walls);
  brute_force_pairs(w.pebbles, w.walls, w.settings.skin, brute, brute_walls);
  std::sort(brute.begin(), brute.end());
  std::sort(brute_walls.begin(), brute_walls.end());
  // No duplicates in the list.
  CHECK(std::adjacent_find(list.begin(), list.end()) == list.end());
  CHECK(std::adjacent_find(list_walls.begin(), list_walls.end()) == list_walls.end());
  CHECK(list.size() == brute.size());
  CHECK(list == brute);
  CHECK(list_walls.size() == brute_walls.size());
  CHECK(list_walls == brute_walls);
}

// Colour invariants of the current list.
void check_colours(const World& w) {
  const PairList& pl = w.pairs;
  REQUIRE(pl.color_count >= 1);  // at least the overflow colour, always last
  REQUIRE(pl.pair_color_begin.size() == static_cast<std::size_t>(pl.color_count) + 1);
  REQUIRE(pl.wall_color_begin.size() == static_cast<std::size_t>(pl.color_count) + 1);
  // The ranges partition the lists: every pair is in exactly one colour.
  CHECK(pl.pair_color_begin.front() == 0);
  CHECK(pl.pair_color_begin.back() == pl.pair_count());
  CHECK(pl.wall_color_begin.front() == 0);
  CHECK(pl.wall_color_begin.back() == pl.wall_pair_count());
  CHECK(std::is_sorted(pl.pair_color_begin.begin(), pl.pair_color_begin.end()));
  CHECK(std::is_sorted(pl.wall_color_begin.begin(), pl.wall_color_begin.end()));
  // Within each regular colour no body appears twice, over its pebble pairs and wall pairs
  // together (a wall may appear any number of times).
  std::size_t violations = 0;
  for (int c = 0; c + 1 < pl.color_count; ++c) {
    std::set<std::uint32_t> seen;
    for (std::uint32_t k = pl.pair_color_begin[c]; k < pl.pair_color_begin[c + 1]; ++k) {
      if (!seen.insert(pl.body_a[k]).second) ++violations;
      if (!seen.insert(pl.body_b[k]).second) ++violations;
    }
    for (std::uint32_t k = pl.wall_color_begin[c]; k < pl.wall_color_begin[c + 1]; ++k)
      if (!seen.insert(pl.wall_body[k]).second) ++violations;
  }
  CHECK(violations == 0);
  // Bodies recorded with the pairs are the owners of the pebbles; never the same body.
  std::size_t same_body = 0, wrong_owner = 0;
  for (std::size_t k = 0; k < pl.pair_count(); ++k) {
    if (pl.body_a[k] == pl.body_b[k]) ++same_body;
    if (pl.body_a[k] != w.pebbles.body[pl.pebble_a[k]] ||
        pl.body_b[k] != w.pebbles.body[pl.pebble_b[k]])
      ++wrong_owner;
  }
  for (std::size_t k = 0; k < pl.wall_pair_count(); ++k)
    if (pl.wall_body[k] != w.pebbles.body[pl.wall_pebble[k]]) ++wrong_owner;
  CHECK(same_body == 0);
  CHECK(wrong_owner == 0);
  const std::size_t last = static_cast<std::size_t>(pl.color_count) - 1;
  const std::size_t overflow = (pl.pair_color_begin.back() - pl.pair_color_begin[last]) +
                               (pl.wall_color_begin.back() - pl.wall_color_begin[last]);
  CHECK(w.conditions.overflow_contacts == overflow);
}

// A random pack: disks from 0.5 mm to 5 mm (10:1, via a 5 mm template at scales 0.1..1 and a
// 0.5 mm template), three-pebble clumps at random angles, placed without overlap (random
// sequential addition on bounding circles), inside a box with two inclined walls crossing it.
// Gravity and light damping, so that advancing it makes the pack fall and collide.
World random_pack(std::uint64_t seed, int disks, int clumps) {
  WorldDef def;
  def.materials = {test::material("m", 2500, 1e5, 5e4, 0.3, 0.1)};
  def.templates = {test::disk_template("big", "m", 0.005),
                   test::disk_template("small", "m", 0.0005),
                   test::three_pebble_clump("grain", "m", 0.002, 0.0015)};
  def.gravity = {0.0, -9.81};
  test::add_box(def, "m", -0.09, -0.09, 0.09, 0.09);
  def.walls.push_back(test::wall("ramp", "m", -0.08, 0.02, 0.03, -0.04));
  def.walls.push_back(test::wall("shelf", "m", 0.0, 0.05, 0.08, 0.07));
  def.domain_min = {-0.1, -0.1};
  def.domain_max = {0.1, 0.1};
  def.force_strategy = ForceStrategy::colored;  // the colour invariants are checked on it
  def.multi_rate = false;                       // (colours need one global step)
  const double min_scale[] = {0.1, 1.0, 1.0};
  World w = build_world(def, min_scale);
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  struct Circle {
    double x, y, r;
  };
  std::vector<Circle> placed;
  auto free_spot = [&](double r, double& x, double& y) {
    for (int attempt = 0; attempt < 10000; ++attempt) {
      x = -0.09 + r + (0.18 - 2 * r) * unit(rng);
      y = -0.09 + r + (0.18 - 2 * r) * unit(rng);
      bool clear = true;
      for (const Circle& c : placed)
        if (std::hypot(c.x - x, c.y - y) < c.r + r) {
          clear = false;
          break;
        }
      if (clear) {
        placed.push_back({x, y, r});
        return true;
      }
    }
    return false;
  };
  double x = 0.0, y = 0.0;
  for (int k = 0; k < clumps; ++k)
    if (free_spot(0.0035, x, y))
      add_body(w, 2, x, y, 2.0 * test::pi * unit(rng), 0.1 * (unit(rng) - 0.5),
               0.1 * (unit(rng) - 0.5), 10.0 * (unit(rng) - 0.5));
  for (int k = 0; k < disks; ++k) {
    if (k % 3 == 0) {
      if (free_spot(0.0005, x, y)) add_body(w, 1, x, y, 0.0);
    } else {
      const double scale = 0.1 + 0.9 * unit(rng);
      if (free_spot(0.005 * scale, x, y)) add_body(w, 0, x, y, 0.0, 0.0, 0.0, 0.0, scale);
    }
  }
  return w;
}

}  // namespace

TEST_CASE("broadphase: pair list equals the brute-force reference on random packs",
          "[broadphase]") {
  // Several seeds and densities; also after the pack has moved (falling, colliding) so that the
  // rebuild runs on a grid configured earlier. Exact set equality (see file header). The
  // rebuilds run on 2 threads (the candidate search is chunked in parallel), the motion on 1
  // (only the positions matter here; thread independence is test_determinism.cpp's job).
  for (std::uint64_t seed : {1u, 2u, 3u}) {
    World w = random_pack(seed, 200 * static_cast<int>(seed), 60);
    INFO("seed " << seed << ", pebbles " << w.pebbles.size());
    {
      gf::test::ScopedThreads threads(2);
      check_against_brute_force(w);
      check_colours(w);
    }
    CHECK(w.pairs.pair_count() > 0);
    CHECK(w.pairs.wall_pair_count() > 0);
    {
      gf::test::ScopedThreads threads(1);
      advance(w, 300);
    }
    gf::test::ScopedThreads threads(2);
    check_against_brute_force(w);
    check_colours(w);
  }
}

TEST_CASE(
    "broadphase: adaptive skin: fast pebbles get larger halos and wide searches, and the "
    "list equals the brute-force reference",
    "[broadphase]") {
  // The random pack of the test above with every body thrown at up to 15 m/s: at a step of
  // 1e-4 s and 10 steps of travel, a body faster than 0.5 m/s gets a halo above half the skin,
  // and one faster than a cell per 10 steps a halo of a whole cell, which makes it wide (searched
  // over every cell its reach touches). Exact set equality with the O(N^2) search using the same
  // halos, for pairs of two narrow, a narrow and a wide, and two wide pebbles.
  for (std::uint64_t seed : {4u, 5u}) {
    World w = random_pack(seed, 300, 60);
    w.settings.dt = 1e-4;
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<double> unit(0.0, 1.0);
    for (std::size_t b = 0; b < w.bodies.size(); ++b) {
      const double speed = 15.0 * unit(rng) * unit(rng), angle = 2.0 * test::pi * unit(rng);
      w.bodies.vx[b] = speed * std::cos(angle);
      w.bodies.vy[b] = speed * std::sin(angle);
    }
    gf::test::ScopedThreads threads(2);
    check_against_brute_force(w);
    check_colours(w);
    const double half_skin = 0.5 * w.settings.skin;
    std::size_t enlarged = 0, wide = 0;
    for (std::size_t q = 0; q < w.pebbles.size(); ++q) {
      enlarged += w.pebbles.halo[q] > half_skin;
      wide += w.scratch.placed_wide[q];  // one flag per pebble, in cell order
      // Halo = max(half the skin, 10 steps of travel), at most one cell.
      CHECK(w.pebbles.halo[q] >= half_skin);
      CHECK(w.pebbles.halo[q] <= w.grid.cell_size);
    }
    INFO("seed " << seed << ": " << enlarged << " enlarged halos, " << wide << " wide pebbles of "
                 << w.pebbles.size());
    CHECK(enlarged > w.pebbles.size() / 2);
    CHECK(wide > 20);
  }
}

TEST_CASE("broadphase: cells are numbered in strips, one to one, rows within a strip",
          "[broadphase]") {
  // cell_grid.h: strips of kStripColumns columns. Every index of an nx x ny grid is taken once,
  // column_row inverts index_of, a grid at most one strip wide is numbered by rows (every silo
  // keeps its order and its bits), and within a strip the east neighbour is the next index.
  for (const int nx :
       {1, 7, kStripColumns - 1, kStripColumns, kStripColumns + 1, 2 * kStripColumns + 37}) {
    CellGrid g;
    g.nx = nx;
    g.ny = 5;
    INFO("nx " << nx);
    std::vector<int> taken(g.cell_count(), 0);
    std::size_t misplaced = 0, not_inverse = 0, not_rows = 0, east_apart = 0;
    for (int j = 0; j < g.ny; ++j)
      for (int i = 0; i < g.nx; ++i) {
        const std::size_t c = g.index_of(i, j);
        if (c >= g.cell_count()) {
          ++misplaced;
          continue;
        }
        ++taken[c];
        int ci = -1, cj = -1;
        g.column_row(c, ci, cj);
        not_inverse += ci != i || cj != j;
        if (nx <= kStripColumns) not_rows += c != static_cast<std::size_t>(j) * nx + i;
        if (i < g.strip_last(i)) east_apart += g.index_of(i + 1, j) != c + 1;
      }
    CHECK(misplaced == 0);
    CHECK(std::count(taken.begin(), taken.end(), 1) == static_cast<long>(taken.size()));
    CHECK(not_inverse == 0);
    CHECK(not_rows == 0);
    CHECK(east_apart == 0);
  }
}

TEST_CASE("broadphase: a domain several strips wide finds every pair across the strips' edges",
          "[broadphase]") {
  // A band 5 m wide and 0.06 m deep: 1111 cells across, three strips (512, 512 and the rest). Disks
  // and clumps on a jittered lattice that runs through the strips' edges, a wall across all of
  // them, and half the bodies thrown at up to 4 m/s so that their pebbles are wide (their search
  // spans the edges too) while the others use the half stencil. Exact set equality with the O(N^2)
  // reference, before and after the band has moved.
  WorldDef def;
  def.materials = {test::material("m", 2500, 1e5, 5e4, 0.3, 0.1)};
  def.templates = {test::disk_template("disk", "m", 0.002),
                   test::three_pebble_clump("grain", "m", 0.0011, 0.0008)};
  def.gravity = {0.0, -9.81};
  test::add_box(def, "m", -2.49, -0.025, 2.49, 0.025);
  def.walls.push_back(test::wall("ramp", "m", -2.3, -0.02, 2.4, 0.015));
  def.domain_min = {-2.5, -0.03};
  def.domain_max = {2.5, 0.03};
  def.multi_rate = false;
  World w = build_world(def);
  w.settings.dt = 1e-4;
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  // A triangular lattice 4.3 mm apart, closer than the 4.5 mm cells: neighbours at rest are
  // listed (reach 2.25 mm each) across every side and corner of a cell, the strips' edges too.
  const double spacing = 0.0043, row_height = spacing * std::sqrt(3.0) / 2.0;
  int row = 0;
  for (double y = -0.022; y < 0.022; y += row_height, ++row)
    for (double x = -2.485 + (row % 2) * 0.5 * spacing; x < 2.485; x += spacing) {
      if (unit(rng) < 0.3) continue;
      // Half of them at rest: narrow pebbles, found by the half stencil's runs.
      const double speed = unit(rng) < 0.5 ? 0.0 : 4.0 * unit(rng) * unit(rng);
      const double angle = 2.0 * test::pi * unit(rng);
      const std::uint16_t kind = unit(rng) < 0.3 ? 1 : 0;
      add_body(w, kind, x + 0.0002 * (unit(rng) - 0.5), y + 0.0002 * (unit(rng) - 0.5),
               2.0 * test::pi * unit(rng), speed * std::cos(angle), speed * std::sin(angle),
               20.0 * (unit(rng) - 0.5));
    }
  gf::test::ScopedThreads threads(2);
  check_against_brute_force(w);
  REQUIRE(w.grid.nx > 2 * kStripColumns);
  std::size_t wide = 0;
  for (std::size_t q = 0; q < w.pebbles.size(); ++q)
    wide += w.scratch.placed_wide[q];
  INFO(w.bodies.size() << " bodies, " << w.pebbles.size() << " pebbles, " << wide << " wide, "
                       << w.pairs.pair_count() << " pairs, " << w.grid.nx << " cells across");
  CHECK(wide > 1000);
  CHECK(wide < w.pebbles.size() - 1000);
  CHECK(w.pairs.pair_count() > w.pebbles.size());
  CHECK(w.pairs.wall_pair_count() > 100);
  advance(w, 50);
  sort_bodies_spatially(w);
  check_against_brute_force(w);
}

TEST_CASE("broadphase: adaptive skin: no touching pair is ever missing from the list",
          "[broadphase]") {
  // The list is complete while every pebble has moved less than its halo since the build. A
  // violent scene checks that: the random pack thrown at up to 8 m/s, bouncing off the walls and
  // each other for 300 steps. After every step, every pair of pebbles that overlaps and every
  // pebble that overlaps a wall must be in the list the next step will use (step() rebuilds it
  // first when it is stale).
  World w = random_pack(6, 300, 60);
  std::mt19937_64 rng(6);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  for (std::size_t b = 0; b < w.bodies.size(); ++b) {
    w.bodies.vx[b] = 8.0 * (unit(rng) - 0.5);
    w.bodies.vy[b] = 8.0 * (unit(rng) - 0.5);
  }
  gf::test::ScopedThreads threads(1);
  const Pebbles& p = w.pebbles;
  const Walls& walls = w.walls;
  std::size_t missing = 0, touching = 0;
  const std::uint64_t rebuilds_before = w.progress.rebuild_count;
  for (int k = 0; k < 300; ++k) {
    step(w);
    if (pair_list_stale(w)) rebuild_pair_list(w);  // as the next step() would
    std::set<std::pair<std::uint32_t, std::uint32_t>> listed;
    for (std::size_t c = 0; c < w.pairs.pair_count(); ++c)
      listed.emplace(w.pairs.pebble_a[c], w.pairs.pebble_b[c]);
    std::set<std::pair<std::uint32_t, std::uint16_t>> listed_walls;
    for (std::size_t c = 0; c < w.pairs.wall_pair_count(); ++c)
      listed_walls.emplace(w.pairs.wall_pebble[c], w.pairs.wall_index[c]);
    for (std::uint32_t a = 0; a < p.size(); ++a) {
      for (std::uint32_t b = a + 1; b < p.size(); ++b) {
        if (p.body[a] == p.body[b]) continue;
        const double reach = p.radius[a] + p.radius[b];
        if (std::pow(p.x[b] - p.x[a], 2) + std::pow(p.y[b] - p.y[a], 2) >= reach * reach) continue;
        ++touching;
        missing += listed.count({a, b}) == 0;
      }
      for (std::uint16_t wall = 0; wall < walls.size(); ++wall) {
        double t;
        if (walls.active[wall] &&
            distance_squared_to_segment(p.x[a], p.y[a], walls.x0[wall], walls.y0[wall],
                                        walls.x1[wall], walls.y1[wall],
                                        t) < p.radius[a] * p.radius[a])
          missing += listed_walls.count({a, wall}) == 0;
      }
    }
  }
  INFO(touching << " touching pair-steps, " << w.progress.rebuild_count - rebuilds_before
                << " rebuilds");
  CHECK(touching > 1000);
  CHECK(missing == 0);
  // The fast start makes rebuilds frequent, but not every step: the halos carry the fast bodies.
  CHECK(w.progress.rebuild_count - rebuilds_before < 150);
}

TEST_CASE("broadphase: the default skin is 0.8 radii for disks, 0.25 for a scene with clumps",
          "[broadphase]") {
  // integration.skin = 0 chooses from the largest pebble radius (core/defs.h): the
  // small_ball and small_clump sweeps (bench/RESULTS.md, sections 3 and 4).
  // Exact: one product of the radius by a constant, the same in the engine and here.
  WorldDef def = test::one_material_def(test::material("m", 1000, 1e5, 5e4, 0.3), 0.005, 0.1);
  def.skin = 0.0;
  CHECK(build_world(def).settings.skin == 0.8 * 0.005);
  def.templates.push_back(test::three_pebble_clump("grain", "m", 0.002, 0.00128));
  CHECK(build_world(def).settings.skin == 0.25 * 0.005);  // the largest pebble is still the disk
  def.skin = 0.003;
  CHECK(build_world(def).settings.skin == 0.003);  // a given skin is kept
}

TEST_CASE("broadphase: bodies and walls outside the domain box still find their pairs",
          "[broadphase]") {
  // Pebbles outside the domain box are clamped into the border cells. For pebble pairs that is
  // exact (cell_grid.h). A pebble-wall pair must be found as well: here a wall that lies
  // outside the domain (build_world accepts it) and pebbles touching it, plus two pebbles far
  // outside touching each other. Expected: the list equals brute force, as for any pack.
  // (At the time of writing the two outside wall pairs are missed: a clamped pebble is searched
  // against the wall list of its border cell, which rasterize_walls builds from the distance
  // of the walls to that cell's centre, so a wall near the pebble but far from the cell is
  // never tested.)
  WorldDef def = test::one_material_def(test::material("m", 1000, 1e5, 5e4, 0.3), 0.005, 0.1);
  def.walls = {test::wall("outside", "m", 0.15, -0.2, 0.15, 0.2),
               test::wall("inside", "m", -0.05, -0.05, 0.05, -0.05)};
  World w = build_world(def);
  add_body(w, 0, 0.146, 0.0, 0.0);   // outside the box, touching the outside wall
  add_body(w, 0, 0.152, 0.05, 0.0);  // beyond that wall, touching it
  add_body(w, 0, 0.0, -0.047, 0.0);  // inside, touching the inside wall
  add_body(w, 0, 0.5, 0.5, 0.0);     // far outside, the two touch each other
  add_body(w, 0, 0.505, 0.5, 0.0);
  check_against_brute_force(w);
  CHECK(w.conditions.escaped_bodies == 4);
}

TEST_CASE("broadphase: a body with more than 63 contacts fills the overflow colour",
          "[broadphase]") {
  gf::test::ScopedThreads threads(1);
  // A big disk (R = 10 mm) ringed by 80 small disks (r = 0.4 mm) touching it: the big body
  // is in 80 contacts, the colouring has 63 regular colours, so at least 17 contacts go to the
  // last (overflow) colour. The colour invariants must hold and the overflow must be processed:
  // the total force on the big disk from the symmetric ring is zero (to rounding: 1e-9 of one
  // contact's force), and the colored strategy gives the same forces as gather (1e-12 relative:
  // only the order of additions differs).
  const double big = 0.01, small = 0.0004, kn = 1e5;
  WorldDef def = test::one_material_def(test::material("m", 2500, kn, 0.0), big, 0.05);
  def.templates.push_back(test::disk_template("small", "m", small));
  std::vector<std::vector<double>> vx, vy;
  def.multi_rate = false;  // the same single-rate step for both strategies
  for (ForceStrategy strategy : {ForceStrategy::gather, ForceStrategy::colored}) {
    def.force_strategy = strategy;
    World w = build_world(def);
    add_body(w, 0, 0.0, 0.0, 0.0);
    const int ring = 80;
    const double distance = big + small - 1e-5;  // 10 um overlap each
    for (int k = 0; k < ring; ++k) {
      const double a = 2.0 * test::pi * k / ring;
      add_body(w, 1, distance * std::cos(a), distance * std::sin(a), 0.0);
    }
    step(w);                                   // rebuilds, computes forces, integrates
    if (strategy == ForceStrategy::colored) {  // only this strategy colours the list
      check_colours(w);
      const int overflow = w.pairs.color_count - 1;
      const std::size_t in_overflow =
          w.pairs.pair_color_begin[overflow + 1] - w.pairs.pair_color_begin[overflow];
      CHECK(w.pairs.color_count == 64);
      CHECK(in_overflow >= 17);
      CHECK(w.conditions.overflow_contacts == in_overflow);
    }
    // Every contact was evaluated: all 80 carry the normal force kn * 1e-5 = 1 N/m.
    std::size_t loaded = 0;
    for (std::size_t k = 0; k < w.pairs.pair_count(); ++k)
      if (w.pairs.normal_force[k] == Approx(kn * 1e-5).epsilon(1e-6)) ++loaded;
    CHECK(loaded == 80);
    // Velocity of the big disk after one step: net force ~0 (symmetric ring).
    CHECK(std::abs(w.bodies.vx[0]) < 1e-9 * kn * 1e-5 * w.settings.dt / w.bodies.mass[0] * 80);
    vx.push_back(w.bodies.vx);
    vy.push_back(w.bodies.vy);
  }
  // Each small disk is pushed outward along its own direction: compare every body (the
  // velocities of overflow-coloured bodies would be 0 if the overflow were skipped).
  std::size_t mismatches = 0;
  for (std::size_t b = 1; b < vx[0].size(); ++b)
    if (std::abs(vx[1][b] - vx[0][b]) > 1e-12 * std::hypot(vx[0][b], vy[0][b]) ||
        std::abs(vy[1][b] - vy[0][b]) > 1e-12 * std::hypot(vx[0][b], vy[0][b]))
      ++mismatches;
  CHECK(mismatches == 0);
}

namespace {

// Four bodies resting under gravity, each placed at its static overlap, with slow tangential
// motion so that every contact is loaded in shear while it sticks (friction 0.5, no damping):
//   body 0: disk r = 5 mm on the floor at x = 0 (carries body 1);
//   body 1: disk on top of body 0, exactly above it, drifting sideways at 1e-4 m/s;
//   body 2: disk on the floor at x = -0.05 m, moving at 2e-3 m/s;
//   body 3: three-pebble clump lying on the floor at x = 0.05 m, moving at -2e-3 m/s.
// Contacts with shear after a few steps: 0-1, 0-floor, 2-floor, and the clump's 3 pebbles on
// the floor: 6.
World history_scene() {
  const double r = 0.005, kn = 1e5, g = 9.81;
  WorldDef def;
  def.materials = {test::material("m", 2500, kn, 5e4, 0.5)};
  def.stiffness_combination = StiffnessCombination::contact;
  def.templates = {test::disk_template("disk", "m", r),
                   test::three_pebble_clump("grain", "m", 0.002, 0.0015)};
  def.gravity = {0.0, -g};
  def.walls = {test::wall("floor", "m", -0.1, 0.0, 0.1, 0.0)};
  def.domain_min = {-0.12, -0.02};
  def.domain_max = {0.12, 0.1};
  def.sort_interval = 0;
  World w = build_world(def);
  const double m = w.templates[0].mass, clump_mass = w.templates[1].mass;
  const double y0 = r - 2.0 * m * g / kn;
  add_body(w, 0, 0.0, y0, 0.0);
  add_body(w, 0, 0.0, y0 + 2.0 * r - m * g / kn, 0.0, 1e-4, 0.0);
  add_body(w, 0, -0.05, r - m * g / kn, 0.0, 2e-3, 0.0);
  add_body(w, 1, 0.05, 0.002 - clump_mass * g / (3.0 * kn), 0.0, -2e-3, 0.0);
  return w;
}

std::map<std::pair<std::uint32_t, std::uint32_t>, double> shears_by_id(const World& w) {
  // Keyed by (body id, pebble slot) of side a and, for walls, (wall index) with a marker.
  std::map<std::pair<std::uint32_t, std::uint32_t>, double> out;
  const PairList& pl = w.pairs;
  auto key = [&](std::uint32_t pebble) {
    return w.bodies.id[w.pebbles.body[pebble]] * 16u + w.pebbles.slot[pebble];
  };
  for (std::size_t k = 0; k < pl.pair_count(); ++k) {
    const std::uint32_t a = key(pl.pebble_a[k]), b = key(pl.pebble_b[k]);
    if (pl.shear[k] != 0.0) out[{std::min(a, b), std::max(a, b)}] = pl.shear[k];
  }
  for (std::size_t k = 0; k < pl.wall_pair_count(); ++k)
    if (pl.wall_shear[k] != 0.0)
      out[{key(pl.wall_pebble[k]), 0xFFFF0000u + pl.wall_index[k]}] = pl.wall_shear[k];
  return out;
}

}  // namespace

TEST_CASE("broadphase: contact history persists across a rebuild", "[broadphase]") {
  gf::test::ScopedThreads threads(1);
  World w = history_scene();
  advance(w, 20);
  const auto before = shears_by_id(w);
  // 1 pebble pair + 2 disk-wall + 3 clump-wall contacts carry shear.
  REQUIRE(before.size() == 6);
  // A direct rebuild copies every touching contact's shear: bitwise equal.
  rebuild_pair_list(w);
  prepare_force_accumulation(w);
  CHECK(shears_by_id(w) == before);
  // Twin runs: one forced to rebuild before every step, one not. Identical bits after 50 steps
  // (same list contents in the same canonical order, so the same sums).
  World a = history_scene(), b = history_scene();
  for (int k = 0; k < 50; ++k) {
    step(a);
    b.list_state.rebuild_needed = true;
    step(b);
  }
  CHECK(b.progress.rebuild_count >= 50);
  CHECK(a.progress.rebuild_count < b.progress.rebuild_count);
  CHECK(shears_by_id(a) == shears_by_id(b));
  for (std::size_t i = 0; i < a.bodies.size(); ++i) {
    CHECK(a.bodies.x[i] == b.bodies.x[i]);
    CHECK(a.bodies.vy[i] == b.bodies.vy[i]);
    CHECK(a.bodies.omega[i] == b.bodies.omega[i]);
  }
}

TEST_CASE("broadphase: contact history follows the bodies through reorder and spatial sort",
          "[broadphase]") {
  gf::test::ScopedThreads threads(1);
  World w = history_scene();
  advance(w, 20);
  const auto before = shears_by_id(w);
  REQUIRE(before.size() == 6);
  const std::vector<std::uint32_t> old_ids = w.bodies.id;

  SECTION("reversing permutation") {
    std::vector<std::uint32_t> order(w.bodies.size());
    for (std::size_t k = 0; k < order.size(); ++k)
      order[k] = static_cast<std::uint32_t>(order.size() - 1 - k);
    reorder_bodies(w, order);
    for (std::size_t k = 0; k < order.size(); ++k)
      CHECK(w.bodies.id[k] == old_ids[order[k]]);
    // Nothing moved: the list stays complete under the new indices and needs only its colours
    // and per-body lists redone, not a new search.
    CHECK(w.list_state.pairs_refresh_needed);
    CHECK_FALSE(w.list_state.rebuild_needed);
    CHECK(shears_by_id(w) == before);
    refresh_pair_list(w);
    prepare_force_accumulation(w);
    CHECK(shears_by_id(w) == before);
    rebuild_pair_list(w);
    prepare_force_accumulation(w);
    // Same contacts (by body id and pebble slot), same shear bits, at new dense indices.
    CHECK(shears_by_id(w) == before);
    // The clump's pebbles moved from 3..5 to 0..2 (it was body 3, the last).
    CHECK(w.bodies.first_pebble[0] == 0);
    CHECK(w.bodies.pebble_count[0] == 3);
  }
  SECTION("spatial sort") {
    sort_bodies_spatially(w);
    rebuild_pair_list(w);
    prepare_force_accumulation(w);
    CHECK(shears_by_id(w) == before);
  }
  SECTION("the run continues as without the reorder") {
    // Tolerance 1e-12 relative after 100 more steps: the physics is the same, but a body's
    // contacts may be summed in another order at new indices (rounding only).
    World twin = history_scene();
    advance(twin, 20);
    std::vector<std::uint32_t> order(w.bodies.size());
    for (std::size_t k = 0; k < order.size(); ++k)
      order[k] = static_cast<std::uint32_t>(order.size() - 1 - k);
    reorder_bodies(w, order);
    advance(w, 100);
    advance(twin, 100);
    for (std::size_t k = 0; k < order.size(); ++k) {
      const std::size_t t = order[k];  // twin index of the body now at k
      CHECK(w.bodies.x[k] == Approx(twin.bodies.x[t]).epsilon(1e-12));
      CHECK(w.bodies.y[k] == Approx(twin.bodies.y[t]).epsilon(1e-12));
      CHECK(w.bodies.vx[k] == Approx(twin.bodies.vx[t]).epsilon(1e-12).margin(1e-15));
      CHECK(w.bodies.vy[k] == Approx(twin.bodies.vy[t]).epsilon(1e-12).margin(1e-15));
      CHECK(w.bodies.omega[k] == Approx(twin.bodies.omega[t]).epsilon(1e-12).margin(1e-12));
    }
  }
}

TEST_CASE("broadphase: history is dropped once a pair separates", "[broadphase]") {
  gf::test::ScopedThreads threads(1);
  // Disk 1 of the history scene (on top of disk 0) is thrown upward at 0.05 m/s: once the two no
  // longer overlap, the still-listed candidate pair has shear 0 and normal force 0 (exact), a
  // forced rebuild does not bring the old shear back, and when gravity brings the disk down
  // again the spring starts from zero: after the first step in contact the shear is exactly
  // one increment, -ks v_t dt (1e-12 relative), with v_t the relative tangential speed the
  // contact sees (worked out below from the kinematic definition).
  World w = history_scene();
  advance(w, 20);
  long k = test::find_pair(w, 0, 1);
  REQUIRE(k >= 0);
  REQUIRE(w.pairs.shear[static_cast<std::size_t>(k)] != 0.0);
  w.bodies.vy[1] = 0.05;
  int guard = 0;
  while (test::pebble_overlap(w, 0, 1) > 0.0 && guard++ < 1000)
    step(w);
  step(w);  // forces evaluated with the pair apart
  k = test::find_pair(w, 0, 1);
  REQUIRE(k >= 0);  // still a candidate (within the skin)
  CHECK(w.pairs.shear[static_cast<std::size_t>(k)] == 0.0);
  CHECK(w.pairs.normal_force[static_cast<std::size_t>(k)] == 0.0);
  w.list_state.rebuild_needed = true;
  step(w);
  k = test::find_pair(w, 0, 1);
  REQUIRE(k >= 0);
  CHECK(w.pairs.shear[static_cast<std::size_t>(k)] == 0.0);
  // Falling back, with a sideways speed of 1e-3 m/s for the upper disk.
  w.bodies.vx[1] = 1e-3;
  guard = 0;
  while (test::pebble_overlap(w, 0, 1) <= 0.0 && guard++ < 100000)
    step(w);
  REQUIRE(test::pebble_overlap(w, 0, 1) > 0.0);
  // The next step evaluates the new contact for the first time (a = pebble 0, b = pebble 1):
  // n from a to b, t = (-n_y, n_x), contact point c = x_a + n (r - overlap/2), levers
  // r_a = c - x_a, r_b = c - x_b, dv = (v_a + w_a x r_a) - (v_b + w_b x r_b), v_t = dv . t.
  const double dx = w.pebbles.x[1] - w.pebbles.x[0], dy = w.pebbles.y[1] - w.pebbles.y[0];
  const double len = std::hypot(dx, dy), nx = dx / len, ny = dy / len;
  const double to_contact = w.pebbles.radius[0] - 0.5 * test::pebble_overlap(w, 0, 1);
  const double rax = nx * to_contact, ray = ny * to_contact;
  const double rbx = rax - dx, rby = ray - dy;
  const double dvx =
      (w.bodies.vx[0] - w.bodies.omega[0] * ray) - (w.bodies.vx[1] - w.bodies.omega[1] * rby);
  const double dvy =
      (w.bodies.vy[0] + w.bodies.omega[0] * rax) - (w.bodies.vy[1] + w.bodies.omega[1] * rbx);
  const double vt = dvx * (-ny) + dvy * nx;
  step(w);
  k = test::find_pair(w, 0, 1);
  REQUIRE(k >= 0);
  CHECK(w.pairs.shear[static_cast<std::size_t>(k)] ==
        Approx(-5e4 * vt * w.settings.dt).epsilon(1e-12));
}
