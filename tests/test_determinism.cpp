// Bitwise reproducibility across thread counts: the same 500-body settling pack (clumps, disks,
// dust, walls) run with 1 and with 2 OpenMP threads from the same start must give identical
// bits, for both force strategies (gather, the default, and colored).
//
// Tolerance: none, exact. What is compared: a hash of the bit patterns of every body's
// position, angle, (cos, sin), velocity and spin, and the ids; and, element by element, the
// pair list (pebble pairs, wall pairs, shear history, normal forces), its colour ranges and the
// wall forces. Body re-sorting (every 10 rebuilds here) and many pair-list rebuilds happen
// during the run, so the structural changes are covered as well. The threads' work shares
// (TeamBalance, core/parallel.h) are checked here too: uneven shares give the same bits, and
// the shares follow a thread that is made slower.

#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <random>
#include <utility>
#include <vector>

#include "broadphase/broadphase.h"
#include "contact/forces.h"
#include "core/world.h"
#include "engine/step.h"
#include "io/checkpoint.h"
#include "scene_helpers.h"

namespace {

using namespace gf;
namespace fs = std::filesystem;

World settling_pack(ForceStrategy strategy, bool multi_rate) {
  const double box_w = 0.12, box_h = 0.2;
  WorldDef def;
  def.materials = {test::material("grain", 2500, 1e5, 5e4, 0.4, 0.1),
                   test::material("dust", 2500, 5e5, 2.5e5, 0.4, 0.1),
                   test::material("steel", 7800, 1e6, 5e5, 0.3)};
  def.templates = {test::three_pebble_clump("grain", "grain", 0.002, 0.001),
                   test::disk_template("disk", "grain", 0.002),
                   test::disk_template("dust", "dust", 0.0005, "dust")};
  test::add_box(def, "steel", 0.0, 0.0, box_w, box_h);
  // A ramp across the lower left corner and a shelf on the right.
  def.walls.push_back(test::wall("ramp", "steel", 0.0, 0.03, 0.03, 0.0));
  def.walls.push_back(test::wall("shelf", "steel", 0.09, 0.1, 0.12, 0.08));
  def.domain_min = {-0.01, -0.01};
  def.domain_max = {box_w + 0.01, box_h + 0.01};
  def.sort_interval = 10;
  def.force_strategy = strategy;
  def.multi_rate = multi_rate;
  const double min_scale[] = {1.0, 0.8, 1.0};
  World w = build_world(def, min_scale);
  // A dense start: one body per cell of a 6.2 mm grid (bounding circles 3 mm at most, so
  // neighbours start >= 0.2 mm apart), skipping cells that touch a wall, in a shuffled order of
  // 150 clumps, 200 disks (scale 0.8-1.2) and 150 dust; random angles, velocities and spins.
  std::mt19937_64 rng(99);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  std::vector<std::uint16_t> kinds;
  kinds.insert(kinds.end(), 150, 0);
  kinds.insert(kinds.end(), 200, 1);
  kinds.insert(kinds.end(), 150, 2);
  std::shuffle(kinds.begin(), kinds.end(), rng);
  const double cell = 0.0062;
  std::size_t next = 0;
  for (int j = 0; next < kinds.size(); ++j) {
    for (int i = 0; (i + 1) * cell <= box_w && next < kinds.size(); ++i) {
      const double x = (i + 0.5) * cell, y = (j + 0.5) * cell;
      bool clear = true;
      for (std::size_t k = 4; k < w.walls.size(); ++k) {
        double t_param;
        if (distance_squared_to_segment(x, y, w.walls.x0[k], w.walls.y0[k], w.walls.x1[k],
                                        w.walls.y1[k], t_param) < 0.25 * cell * cell)
          clear = false;
      }
      if (!clear) continue;
      const std::uint16_t t = kinds[next++];
      const double scale = t == 1 ? 0.8 + 0.4 * unit(rng) : 1.0;
      add_body(w, t, x, y, 2.0 * test::pi * unit(rng), 0.2 * (unit(rng) - 0.5),
               0.2 * (unit(rng) - 0.5), 20.0 * (unit(rng) - 0.5), scale);
    }
  }
  return w;
}

std::uint64_t body_hash(const World& w) {
  test::BitHash h;
  const Bodies& b = w.bodies;
  h.add_all(b.x);
  h.add_all(b.y);
  h.add_all(b.angle);
  h.add_all(b.cos_angle);
  h.add_all(b.sin_angle);
  h.add_all(b.vx);
  h.add_all(b.vy);
  h.add_all(b.omega);
  h.add_all(b.id);
  return h.value();
}

// The common start: the grid start let fall for 0.25 s (on one thread), so that the runs begin
// from a pack that is still settling, with many contacts loaded in shear. Built once per rate
// mode: single rate (for both deterministic strategies) and multi-rate (gather; the dust is
// sub-stepped).
const World& settled_start(bool multi_rate = false) {
  auto make = [](bool multi) {
    test::ScopedThreads scoped(1);
    World w = settling_pack(ForceStrategy::gather, multi);
    while (w.progress.time < 0.25)
      step(w);
    return w;
  };
  static const World single = make(false);
  static const World multi = make(true);
  return multi_rate ? multi : single;
}

// shares: the threads' fixed work shares (TeamBalance::set_shares); empty, the measured ones.
World run(ForceStrategy strategy, int threads, int steps, bool multi_rate = false,
          const std::vector<double>& shares = {}) {
  test::ScopedThreads scoped(threads);
  World w = settled_start(multi_rate);  // a copy: same bits for every run
  if (!shares.empty()) w.balance.set_shares(shares);
  w.settings.force_strategy = strategy;
  w.list_state.rebuild_needed = true;  // rebuild (and prepare the strategy) before the first step
  advance(w, static_cast<std::uint64_t>(steps));
  return w;
}

template <class T>
bool same_bits(const std::vector<T>& a, const std::vector<T>& b) {
  if (a.size() != b.size()) return false;
  test::BitHash ha, hb;
  ha.add_all(a);
  hb.add_all(b);
  return ha.value() == hb.value() && a == b;  // doubles: == also requires equal values
}

void compare(const World& a, const World& b) {
  CHECK(a.progress.step_count == b.progress.step_count);
  CHECK(a.progress.rebuild_count == b.progress.rebuild_count);
  CHECK(body_hash(a) == body_hash(b));
  const PairList &pa = a.pairs, &pb = b.pairs;
  CHECK(same_bits(pa.pebble_a, pb.pebble_a));
  CHECK(same_bits(pa.pebble_b, pb.pebble_b));
  CHECK(same_bits(pa.body_a, pb.body_a));
  CHECK(same_bits(pa.body_b, pb.body_b));
  CHECK(same_bits(pa.shear, pb.shear));
  CHECK(same_bits(pa.normal_force, pb.normal_force));
  CHECK(same_bits(pa.wall_pebble, pb.wall_pebble));
  CHECK(same_bits(pa.wall_index, pb.wall_index));
  CHECK(same_bits(pa.wall_shear, pb.wall_shear));
  CHECK(same_bits(pa.wall_normal_force, pb.wall_normal_force));
  CHECK(pa.color_count == pb.color_count);
  CHECK(same_bits(pa.pair_color_begin, pb.pair_color_begin));
  CHECK(same_bits(pa.wall_color_begin, pb.wall_color_begin));
  CHECK(same_bits(a.walls.force_x, b.walls.force_x));
  CHECK(same_bits(a.walls.force_y, b.walls.force_y));
}

// A copy of start advanced by `steps` at `threads` threads, with fixed work shares if given.
World advance_copy(const World& start, int threads, std::uint64_t steps,
                   const std::vector<double>& shares = {}) {
  test::ScopedThreads scoped(threads);
  World w = start;
  if (!shares.empty()) w.balance.set_shares(shares);
  advance(w, steps);
  return w;
}

std::string file_bytes(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

std::size_t touching_pairs(const World& w) {
  std::size_t touching = 0;
  for (double f : w.pairs.normal_force)
    touching += f > 0.0;
  return touching;
}

}  // namespace

TEST_CASE("determinism: 1 and 2 threads give identical bits (gather strategy, default)",
          "[determinism]") {
  // 500 bodies, 2000 steps (the dense start collapses under gravity: many contacts, rebuilds
  // and re-sorts).
  const World one = run(ForceStrategy::gather, 1, 2000);
  const World two = run(ForceStrategy::gather, 2, 2000);
  REQUIRE(one.bodies.size() == 500);
  const std::size_t touching = touching_pairs(one);
  INFO("rebuilds " << one.progress.rebuild_count << ", pairs " << one.pairs.pair_count()
                   << ", wall pairs " << one.pairs.wall_pair_count());
  // The run is not trivial: contacts exist and the list was rebuilt and re-sorted many times.
  CHECK(one.progress.rebuild_count - settled_start().progress.rebuild_count > 20);
  CHECK(touching > 500);
  compare(one, two);
}

TEST_CASE("determinism: 1 and 2 threads give identical bits (colored strategy)", "[determinism]") {
  const World one = run(ForceStrategy::colored, 1, 1000);
  const World two = run(ForceStrategy::colored, 2, 1000);
  compare(one, two);
}

TEST_CASE("determinism: 1 and 2 threads give identical bits (gather strategy, multi-rate dust)",
          "[determinism]") {
  // The same pack with the dust sub-stepped: fast and partner lists, sub-step gathers and the
  // partners' damping correction must all be independent of the thread count.
  const World one = run(ForceStrategy::gather, 1, 300, true);
  const World two = run(ForceStrategy::gather, 2, 300, true);
  REQUIRE(one.rates.config.active);
  CHECK(one.rates.config.substeps > 1);
  CHECK_FALSE(one.rates.lists.partner_bodies.empty());
  compare(one, two);
}

TEST_CASE("determinism: 1 and 2 threads give identical bits (a scene of disks only)",
          "[determinism]") {
  // Disks only take the vectorized disk kernel and the vectorized integrator loop; 1600 bodies
  // (more than kParallelMinimum, so the integrator's loop is split between the threads too),
  // two materials and sizes 1.6-2.4 mm, dropped from a grid into a box and let fall for 0.1 s
  // on one thread; then 600 steps at each thread count.
  WorldDef def;
  def.materials = {test::material("a", 2500, 1e5, 5e4, 0.4, 0.1),
                   test::material("b", 1500, 2e5, 1e5, 0.3, 0.1),
                   test::material("steel", 7800, 1e6, 5e5, 0.3)};
  def.templates = {test::disk_template("a", "a", 0.002), test::disk_template("b", "b", 0.002)};
  test::add_box(def, "steel", 0.0, 0.0, 0.2, 0.3);
  def.domain_min = {-0.01, -0.01};
  def.domain_max = {0.21, 0.31};
  def.sort_interval = 10;
  const double min_scale[] = {0.8, 0.8};
  World start = build_world(def, min_scale);
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  for (int j = 0; j < 40; ++j)
    for (int i = 0; i < 40; ++i)
      add_body(start, static_cast<std::uint16_t>(unit(rng) < 0.5), 0.0025 + 0.005 * i,
               0.0025 + 0.005 * j, 0.0, 0.2 * (unit(rng) - 0.5), 0.2 * (unit(rng) - 0.5),
               20.0 * (unit(rng) - 0.5), 0.8 + 0.4 * unit(rng));
  {
    test::ScopedThreads scoped(1);
    while (start.progress.time < 0.1)
      step(start);
  }
  auto run_disks = [&](int threads, const std::vector<double>& shares = {}) {
    return advance_copy(start, threads, 600, shares);
  };
  const World one = run_disks(1);
  const World two = run_disks(2);
  // The disk kernel's vector loop and the integrator's split wherever the shares put the cut.
  const World uneven = run_disks(2, {0.137, 0.863});
  const World reversed = run_disks(2, {0.791, 0.209});
  REQUIRE_FALSE(one.scene.has_clumps);
  REQUIRE(one.bodies.size() == 1600);
  const std::size_t touching = touching_pairs(one);
  CHECK(touching > 1600);
  CHECK(one.progress.rebuild_count - start.progress.rebuild_count > 5);
  REQUIRE(gathers_disks_in_step_team(start));  // each body sums its contacts as it moves
  compare(one, two);
  compare(one, uneven);
  compare(one, reversed);
}

TEST_CASE("determinism: a scene of identical disks reads them once, at any thread count",
          "[determinism]") {
  // A scene of one disk (the literal ball model, the scaling packs) reads its radius, mass,
  // inertia and damping once (SceneInfo::uniform_disks) instead of per body: 1600 identical disks
  // dropped into a box and let fall, with and without viscous dashpots (whose effective mass
  // reads the inverse masses), give the same bits at 1 and 2 threads and with uneven shares;
  // one body of another size makes the scene mixed at the next list build.
  for (const bool viscous : {false, true}) {
    WorldDef def;
    def.materials = {test::material("a", 2500, 1e5, 5e4, 0.4, 0.1),
                     test::material("steel", 7800, 1e6, 5e5, 0.3)};
    def.templates = {test::disk_template("a", "a", 0.002)};
    def.viscous = {viscous, viscous ? 0.2 : 0.0, viscous ? 0.1 : 0.0};
    test::add_box(def, "steel", 0.0, 0.0, 0.2, 0.3);
    def.domain_min = {-0.01, -0.01};
    def.domain_max = {0.21, 0.31};
    def.sort_interval = 10;
    World start = build_world(def);
    std::mt19937_64 rng(8);
    std::uniform_real_distribution<double> unit(0.0, 1.0);
    for (int j = 0; j < 40; ++j)
      for (int i = 0; i < 40; ++i)
        add_body(start, 0, 0.0025 + 0.005 * i, 0.0025 + 0.005 * j, 0.0, 0.2 * (unit(rng) - 0.5),
                 0.2 * (unit(rng) - 0.5), 20.0 * (unit(rng) - 0.5));
    {
      test::ScopedThreads scoped(1);
      while (start.progress.time < 0.05)
        step(start);
    }
    INFO("viscous " << viscous);
    REQUIRE(start.settings.viscous == viscous);
    REQUIRE(start.scene.uniform_disks.valid);
    CHECK(start.scene.uniform_disks.radius == 0.002);
    const World uniform = advance_copy(start, 1, 600);
    CHECK(uniform.scene.uniform_disks.valid);
    CHECK(touching_pairs(uniform) > 1600);
    compare(uniform, advance_copy(start, 2, 600));
    compare(uniform, advance_copy(start, 2, 600, {0.3, 0.7}));
  }
  WorldDef def;
  def.materials = {test::material("a", 2500, 1e5, 5e4, 0.4, 0.1)};
  def.templates = {test::disk_template("a", "a", 0.002)};
  def.domain_min = {-0.1, -0.1};
  def.domain_max = {0.1, 0.1};
  const double min_scale[] = {0.5};
  World w = build_world(def, min_scale);
  add_body(w, 0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
  add_body(w, 0, 0.01, 0.0, 0.0, 0.0, 0.0, 0.0);
  step(w);
  CHECK(w.scene.uniform_disks.valid);
  add_body(w, 0, 0.02, 0.0, 0.0, 0.0, 0.0, 0.0, 0.9);
  step(w);
  CHECK_FALSE(w.scene.uniform_disks.valid);
}

TEST_CASE("determinism: 1 and 2 threads give identical bits on a domain several strips wide",
          "[determinism]") {
  // A band 3 m wide (667 cells of 4.5 mm: two strips of the cell numbering, broadphase/
  // cell_grid.h) of clumps and disks dropped onto its floor, thrown sideways so that bodies
  // cross the strip edge, with a sort every 2 rebuilds: the list built and the bodies re-sorted
  // across the edge many times. 2000 steps at each thread count, and with uneven shares.
  WorldDef def;
  def.materials = {test::material("a", 2500, 1e5, 5e4, 0.4, 0.1),
                   test::material("steel", 7800, 1e6, 5e5, 0.3)};
  def.templates = {test::three_pebble_clump("grain", "a", 0.0011, 0.0008),
                   test::disk_template("disk", "a", 0.002)};
  test::add_box(def, "steel", -1.49, 0.0, 1.49, 0.05);
  def.domain_min = {-1.5, -0.01};
  def.domain_max = {1.5, 0.06};
  def.sort_interval = 2;
  def.multi_rate = false;
  World start = build_world(def);
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  for (int j = 0; j < 4; ++j)
    for (int i = 0; i < 600; ++i)
      if (unit(rng) < 0.7)
        add_body(start, static_cast<std::uint16_t>(unit(rng) < 0.5), -1.48 + 0.0049 * i,
                 0.003 + 0.005 * j, 2.0 * test::pi * unit(rng), 2.0 * (unit(rng) - 0.5),
                 0.2 * (unit(rng) - 0.5), 20.0 * (unit(rng) - 0.5));
  const World one = advance_copy(start, 1, 2000);
  const World two = advance_copy(start, 2, 2000);
  const World uneven = advance_copy(start, 2, 2000, {0.3, 0.7});
  REQUIRE(one.grid.nx > kStripColumns);
  const std::size_t touching = touching_pairs(one);
  INFO(one.bodies.size() << " bodies, " << one.progress.rebuild_count << " rebuilds, " << touching
                         << " touching pairs");
  CHECK(one.progress.rebuild_count > 10);
  CHECK(touching > 500);
  compare(one, two);
  compare(one, uneven);
}

TEST_CASE("determinism: uneven thread shares give the bits of one thread", "[determinism]") {
  // The slow contacts, the gather and the integration split where TeamBalance says; a body's
  // or a pair's result must not depend on which thread computes it. Single rate and multi-rate.
  compare(run(ForceStrategy::gather, 1, 600),
          run(ForceStrategy::gather, 2, 600, false, {0.2, 0.8}));
  compare(run(ForceStrategy::gather, 1, 300, true),
          run(ForceStrategy::gather, 2, 300, true, {0.85, 0.15}));
}

TEST_CASE("parallel: each thread's run covers its part of a range once, for any shares",
          "[determinism]") {
  for (const std::vector<double>& shares :
       std::vector<std::vector<double>>{{0.5, 0.5}, {0.1, 0.9}, {0.999, 0.001}, {0.2, 0.3, 0.5}}) {
    TeamBalance balance;
    balance.set_shares(shares);
    const int team = static_cast<int>(shares.size());
    for (const std::size_t n : {0, 1, 2, 3, 7, 1000, 1023}) {
      std::vector<std::pair<std::size_t, std::size_t>> runs(shares.size());
      int seen_team = 0;
#pragma omp parallel num_threads(team)
      {
        runs[static_cast<std::size_t>(omp_get_thread_num())] = balance.share(n);
#pragma omp single
        seen_team = omp_get_num_threads();
      }
      if (seen_team != team) continue;  // the runtime gave a smaller team: nothing to check
      INFO("n " << n << ", shares " << shares.size());
      CHECK(runs.front().first == 0);
      CHECK(runs.back().second == n);
      for (std::size_t t = 0; t + 1 < runs.size(); ++t)
        CHECK(runs[t].second == runs[t + 1].first);
      for (std::size_t t = 0; t < runs.size(); ++t) {
        CHECK(runs[t].first <= runs[t].second);
        // Within one item of the asked share (the cut is rounded down).
        const double asked = shares[t] * static_cast<double>(n);
        CHECK(std::abs(static_cast<double>(runs[t].second - runs[t].first) - asked) <= 1.0);
      }
    }
  }
  // Outside a team: the whole range.
  TeamBalance balance;
  balance.set_shares({0.3, 0.7});
  CHECK(balance.share(10) == std::pair<std::size_t, std::size_t>{0, 10});
}

TEST_CASE("parallel: the shares follow a thread that runs at half the speed", "[determinism]") {
  // Two threads take their runs of 600 items; an item costs thread 0 twice the arithmetic it
  // costs thread 1, as on a core at half the clock. Each thread's speed is then half the other's,
  // so its share should go to 1/3: each window moves it half way, and after 12 windows it is
  // within 0.001 of that. Tolerance 0.05: the clocks on a shared machine are noisy (a thread
  // preempted in every window would slow the move; the best window of eight is used).
  test::ScopedThreads scoped(2);
  TeamBalance balance;
  balance.rebalance();  // takes the team size: equal shares
  double sink = 0.0;    // the chains' results, kept so that the arithmetic is done
  for (int step = 0; step < 12 * 8; ++step) {
#pragma omp parallel num_threads(2)
    {
      const std::pair<std::size_t, std::size_t> run = balance.share(600);
      const double start = omp_get_wtime();
      const int cost = omp_get_thread_num() == 0 ? 2 : 1;
      double x = 1.0;
      for (std::size_t i = run.first; i < run.second; ++i)
        for (int k = 0; k < 400 * cost; ++k)
          x = x * 0.999999 + 1e-7;  // a dependent chain: the same time per item every time
      balance.add_busy(omp_get_wtime() - start);
#pragma omp atomic
      sink += x;
    }
    balance.rebalance();
  }
  const std::vector<double> shares = balance.shares();
  REQUIRE(shares.size() == 2);
  CHECK(shares[0] == Approx(1.0 / 3.0).margin(0.05));
  CHECK(shares[0] + shares[1] == Approx(1.0));
  CHECK(sink > 0.0);
}

TEST_CASE("determinism: the same run twice gives identical bits", "[determinism]") {
  // Also on 2 threads: nothing depends on scheduling.
  const World a = run(ForceStrategy::gather, 2, 500);
  const World b = run(ForceStrategy::gather, 2, 500);
  compare(a, b);
}

TEST_CASE("near pairs: the bits of every listed pair, at 1 and 2 threads", "[determinism]") {
  // broadphase/near_pairs.h: a scene with clumps evaluates only the pairs that can touch before
  // the next near refresh, and each body sums only those; the far ones hold the apart state.
  // Exact: the settling pack (its bodies still falling and spinning, so the near pairs are found
  // again between list builds) with the near pairs on every step against every listed pair on
  // every step, single rate and with the dust sub-stepped. A world state written with near
  // pairs is the same file as one written without (the far pairs' results as an apart pair's).
  for (const bool multi_rate : {false, true}) {
    INFO((multi_rate ? "multi-rate" : "single rate"));
    const int steps = multi_rate ? 300 : 1000;
    auto run_near = [&](NearPairs mode, int threads) {
      test::ScopedThreads scoped(threads);
      World w = settled_start(multi_rate);
      w.settings.near_pairs = mode;
      w.list_state.rebuild_needed = true;
      advance(w, static_cast<std::uint64_t>(steps));
      return w;
    };
    const World all = run_near(NearPairs::off, 1);
    const World near_one = run_near(NearPairs::always, 1);
    const World near_two = run_near(NearPairs::always, 2);
    const World automatic = run_near(NearPairs::automatic, 2);
    const std::uint64_t rebuilds =
        near_one.progress.rebuild_count - settled_start(multi_rate).progress.rebuild_count;
    const std::uint64_t refreshes =
        near_one.stats.near_refresh_count - settled_start(multi_rate).stats.near_refresh_count;
    INFO(rebuilds << " rebuilds, " << refreshes << " near refreshes, "
                  << near_one.pairs.near_pair.size() << " near pairs of "
                  << near_one.pairs.fast_pair_begin << " slow pairs");
    CHECK(all.stats.near_refresh_count == settled_start(multi_rate).stats.near_refresh_count);
    REQUIRE(near_one.pairs.near_valid);
    CHECK(refreshes > rebuilds + 10);  // refreshed between list builds too
    CHECK(near_one.pairs.near_pair.size() < near_one.pairs.fast_pair_begin);
    compare(all, near_one);
    compare(all, near_two);
    compare(all, automatic);
    CHECK(same_bits(all.pairs.sliding, near_one.pairs.sliding));
    const fs::path dir = fs::temp_directory_path() / "grainflow_near_pairs_test";
    fs::create_directories(dir);
    const std::string case_path = std::string(GRAINFLOW_SOURCE_DIR) + "/cases/small_clump.json";
    save_world_state((dir / "all.state").string(), all, case_path);
    save_world_state((dir / "near.state").string(), near_one, case_path);
    CHECK(file_bytes(dir / "all.state") == file_bytes(dir / "near.state"));
    fs::remove_all(dir);
  }
}

TEST_CASE("determinism: the settling pack's state has its recorded hash", "[determinism]") {
  // A fixed expected state, as Box2D's determinism test keeps one: the settling pack (clumps,
  // disks of 0.8-1.2 x 2 mm, dust, walls) after 0.25 s of fall and 300 more steps on one
  // thread, single rate and with the dust sub-stepped. Any change of the bits (a kernel's
  // arithmetic, a summation order, the integrator, the list's order) changes these hashes; a
  // change that is meant to change the results updates them here, in the same commit, with the
  // reason in its message. The contact kernels (contact/vector_kernels.cpp, contact/forces.cpp)
  // and the integrator are built without contraction into fused multiply-adds, so their bits do
  // not depend on the vector width; the other files keep the compiler's default contraction, so
  // a build for a CPU with FMA (Release, -march=native here) and one without (the sanitizer
  // build) each have their own hash.
#if defined(__FMA__)
  constexpr std::uint64_t kSingleRate = 0xe6506b569519b638ull;
  constexpr std::uint64_t kMultiRate = 0x8bfcc96a1ef4dc47ull;
#else
  constexpr std::uint64_t kSingleRate = 0xf11f635852748d4dull;
  constexpr std::uint64_t kMultiRate = 0xd4c651f59908726bull;
#endif
  const World single = run(ForceStrategy::gather, 1, 300, false);
  const World multi = run(ForceStrategy::gather, 1, 300, true);
  INFO("single rate 0x" << std::hex << body_hash(single) << ", multi-rate 0x" << body_hash(multi));
  CHECK(body_hash(single) == kSingleRate);
  CHECK(body_hash(multi) == kMultiRate);
}
