// The gather strategy's three pebble-pair kernels: the disk kernel and the vector pebble
// kernel (contact/vector_kernels.h) and the scalar general kernel
// (contact/forces.cpp), against hand-worked pairs and against each other on random packs.
//
// The disk kernel writes the rigid-body kinematics for levers along the normal; the other two
// evaluate v + omega x r with the levers as vectors. All are the same physics, rounded
// differently: the comparison tolerance is 1e-10 of the pack's largest force (tens of ulp of the
// sums of up to six contacts; any wrong sign or lever changes a force by whole percent).

#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <random>

#include "broadphase/broadphase.h"
#include "broadphase/near_pairs.h"
#include "contact/forces.h"
#include "engine/step.h"
#include "scene_helpers.h"

using namespace gf;

namespace {

void evaluate_forces(World& w) {
  std::fill(w.bodies.fx.begin(), w.bodies.fx.end(), 0.0);
  std::fill(w.bodies.fy.begin(), w.bodies.fy.end(), 0.0);
  std::fill(w.bodies.torque.begin(), w.bodies.torque.end(), 0.0);
  compute_contact_forces(w);
}

// One force evaluation from the same start bits for each (threads, kernel).
std::vector<World> evaluate_each(const World& start,
                                 std::initializer_list<std::pair<int, PairKernel>> runs) {
  std::vector<World> worlds;
  for (const auto& [threads, kernel] : runs) {
    test::ScopedThreads scoped(threads);
    World w = start;
    w.settings.pair_kernel = kernel;
    evaluate_forces(w);
    worlds.push_back(std::move(w));
  }
  return worlds;
}

// Exact: every body's force and torque and every pair's shear, normal force and sliding flag.
void check_same_forces_and_history(const World& a, const World& b) {
  CHECK(a.bodies.fx == b.bodies.fx);
  CHECK(a.bodies.fy == b.bodies.fy);
  CHECK(a.bodies.torque == b.bodies.torque);
  CHECK(a.pairs.shear == b.pairs.shear);
  CHECK(a.pairs.normal_force == b.pairs.normal_force);
  CHECK(a.pairs.sliding == b.pairs.sliding);
}

// What a random pack exercises: touching and sliding pairs, and its largest body force (N/m).
struct PackStats {
  std::size_t touching = 0, sliding = 0;
  double largest_force = 0.0;
};

PackStats pack_stats(const World& w) {
  PackStats stats;
  for (std::size_t k = 0; k < w.pairs.pair_count(); ++k) {
    stats.touching += w.pairs.normal_force[k] > 0.0;
    stats.sliding += w.pairs.sliding[k];
  }
  for (std::size_t b = 0; b < w.bodies.size(); ++b)
    stats.largest_force =
        std::max({stats.largest_force, std::abs(w.bodies.fx[b]), std::abs(w.bodies.fy[b])});
  return stats;
}

// An empty box of 0.2 m for a random pack: materials a and b (the templates' choice) and steel
// walls, with or without viscous dashpots.
World random_pack_world(bool viscous, std::vector<TemplateDef> templates) {
  WorldDef def;
  def.materials = {test::material("a", 1000, 1e5, 5e4, 0.4, 0.1),
                   test::material("b", 2000, 3e5, 1e5, 0.2, 0.1),
                   test::material("steel", 7800, 1e6, 5e5, 0.3)};
  def.templates = std::move(templates);
  test::add_box(def, "steel", 0.0, 0.0, 0.2, 0.2);
  def.domain_min = {-0.01, -0.01};
  def.domain_max = {0.21, 0.21};
  def.viscous.enabled = viscous;
  def.viscous.normal_ratio = 0.2;
  def.viscous.shear_ratio = 0.1;
  return build_world(def);
}

}  // namespace

TEST_CASE("disk kernel: two disks of unequal radii, worked by hand", "[kinematics]") {
  // kn = 1e5, ks = 5e4 N/m (contact level), friction 0.5. Disk a: r = 0.01 m at (0, 0); disk b:
  // r = 0.005 m at 0.0145 m along n = (0.6, 0.8), so the overlap is 0.0005 m, t = (-0.8, 0.6).
  // The contact point is in the middle of the overlap: levers l_a = 0.01 - 0.00025 = 0.00975,
  // l_b = 0.005 - 0.00025 = 0.00475 m.
  // v_a = (1, 0.5), v_b = (-1, 1), omega_a = 2, omega_b = 8 rad/s:
  //   (v_a - v_b) = (2, -0.5): dv_n = 1.2 - 0.4 = 0.8; (v_a - v_b) . t = -1.6 - 0.3 = -1.9;
  //   dv_t = -1.9 + 2 * 0.00975 + 8 * 0.00475 = -1.9 + 0.0195 + 0.038 = -1.8425 m/s.
  // F_n = 1e5 * 0.0005 = 50 N/m. With dt = 1e-5 s: F_s = -5e4 * (-1.8425) * 1e-5 = 0.92125 N/m,
  // below mu F_n = 25 (not sliding).
  // Force on a = -F_n n + F_s t = (-30 - 0.737, -40 + 0.55275) = (-30.737, -39.44725);
  // torque on a = l_a F_s = 0.00975 * 0.92125 = 0.0089821875; on b = l_b F_s = 0.0043759375.
  for (const PairKernel kernel : {PairKernel::automatic, PairKernel::pebble, PairKernel::scalar}) {
    WorldDef def = test::one_material_def(test::material("m", 1000, 1e5, 5e4, 0.5), 0.01);
    def.templates.push_back(test::disk_template("small", "m", 0.005));
    World w = build_world(def);
    w.settings.dt = 1e-5;
    w.settings.pair_kernel = kernel;
    add_body(w, 0, 0.0, 0.0, 0.0, 1.0, 0.5, 2.0);
    add_body(w, 1, 0.0145 * 0.6, 0.0145 * 0.8, 0.0, -1.0, 1.0, 8.0);
    rebuild_pair_list(w);
    evaluate_forces(w);
    INFO("kernel " << static_cast<int>(kernel) << " (0 disk, 1 vector pebble, 2 scalar)");
    const auto near = [](double v) { return Approx(v).epsilon(1e-9).margin(1e-12); };
    CHECK(w.bodies.fx[0] == near(-30.737));
    CHECK(w.bodies.fy[0] == near(-39.44725));
    CHECK(w.bodies.fx[1] == near(30.737));
    CHECK(w.bodies.fy[1] == near(39.44725));
    CHECK(w.bodies.torque[0] == near(0.0089821875));
    CHECK(w.bodies.torque[1] == near(0.0043759375));
    REQUIRE(w.pairs.pair_count() == 1);
    CHECK(w.pairs.shear[0] == near(0.92125));
    CHECK(w.pairs.normal_force[0] == near(50.0));
    CHECK(w.pairs.sliding[0] == 0);
  }
}

TEST_CASE("disk kernel: the vector pebble kernel's forces on a random pack", "[kinematics]") {
  // 400 disks of two materials and two sizes (r 2-3 mm) on a jittered lattice in a box, about
  // half of the listed pairs touching, random velocities and spins (some pairs slide), a few
  // steps run so that the shear springs carry history; then one force evaluation by each kernel
  // from the same bits. With and without viscous dashpots, at 1 and 2 threads.
  for (const bool viscous : {false, true}) {
    World start = random_pack_world(viscous, {test::disk_template("small", "a", 0.002),
                                              test::disk_template("large", "b", 0.003)});
    std::mt19937_64 rng(7);
    std::uniform_real_distribution<double> unit(-1.0, 1.0);
    for (int i = 0; i < 20; ++i)
      for (int j = 0; j < 20; ++j)
        add_body(start, static_cast<std::uint16_t>((i + j) % 2),
                 0.006 + 0.0049 * i + 0.0003 * unit(rng), 0.006 + 0.0049 * j + 0.0003 * unit(rng),
                 0.0, 0.3 * unit(rng), 0.3 * unit(rng), 50.0 * unit(rng));
    for (int s = 0; s < 5; ++s)
      step(start);
    const std::vector<World> worlds = evaluate_each(
        start, {{1, PairKernel::automatic}, {1, PairKernel::pebble}, {2, PairKernel::automatic}});
    const World& disk = worlds[0];
    const World& pebble = worlds[1];
    const PackStats stats = pack_stats(pebble);
    INFO("viscous " << viscous << ": " << disk.pairs.pair_count() << " pairs, " << stats.touching
                    << " touching, " << stats.sliding << " sliding, largest force "
                    << stats.largest_force);
    REQUIRE(stats.touching > 200);
    REQUIRE(stats.sliding > 5);
    const double largest = stats.largest_force;
    const double tolerance = 1e-10 * largest;
    std::size_t worst_body = 0;
    double worst = 0.0;
    for (std::size_t b = 0; b < disk.bodies.size(); ++b) {
      const double d =
          std::max({std::abs(disk.bodies.fx[b] - pebble.bodies.fx[b]),
                    std::abs(disk.bodies.fy[b] - pebble.bodies.fy[b]),
                    std::abs(disk.bodies.torque[b] - pebble.bodies.torque[b]) / 0.003});
      if (d > worst) {
        worst = d;
        worst_body = b;
      }
    }
    INFO("worst difference " << worst << " at body " << worst_body);
    CHECK(worst < tolerance);
    std::size_t flags_differ = 0;
    for (std::size_t k = 0; k < disk.pairs.pair_count(); ++k) {
      CHECK(std::abs(disk.pairs.shear[k] - pebble.pairs.shear[k]) < tolerance);
      flags_differ += disk.pairs.sliding[k] != pebble.pairs.sliding[k];
    }
    CHECK(flags_differ == 0);
    // The disk kernel's bits at 2 threads are its bits at 1 (the vector lanes and the scalar
    // remainder round alike wherever the threads' ranges split).
    const World& disk2 = worlds[2];
    CHECK(disk2.bodies.fx == disk.bodies.fx);
    CHECK(disk2.bodies.fy == disk.bodies.fy);
    CHECK(disk2.bodies.torque == disk.bodies.torque);
    CHECK(disk2.pairs.shear == disk.pairs.shear);
  }
}

TEST_CASE("pebble kernels: a clump's off-centre pebble against a disk, worked by hand",
          "[kinematics]") {
  // kn = 1e5, ks = 5e4 N/m (contact level), friction 0.5, dt = 1e-5 s. Clump a: two pebbles of
  // r = 0.01 m at (-0.0075, 0) and (0.0075, 0) about its centroid, which sits at the origin
  // (angle 0). Disk b: r = 0.005 m at 0.0145 m from pebble (0.0075, 0) along n = (0.6, 0.8), so at
  // (0.0162, 0.0116), overlap 0.0005 m, t = (-0.8, 0.6); the other pebble is 0.0264 m away.
  // Contact point c = (0.0075, 0) + 0.00975 n = (0.01335, 0.0078): the levers are
  // r_a = c - x_a = (0.01335, 0.0078), not along n, and r_b = c - x_b = (-0.00285, -0.0038).
  // v_a = (1, 0.5), omega_a = 2; v_b = (-1, 1), omega_b = 8 rad/s:
  //   point velocity a = v_a + (-omega r_y, omega r_x) = (1 - 0.0156, 0.5 + 0.0267) = (0.9844,
  //   0.5267) point velocity b = (-1 + 0.0304, 1 - 0.0228) = (-0.9696, 0.9772) dv = (1.954,
  //   -0.4505): dv_n = 1.1724 - 0.3604 = 0.812, dv_t = -1.5632 - 0.2703 = -1.8335.
  // F_n = 50 N/m; F_s = -5e4 * (-1.8335) * 1e-5 = 0.91675 N/m < mu F_n = 25.
  // Force on a = -F_n n + F_s t = (-30.7334, -39.44995).
  // Torque on a = r_a x f = 0.01335 * (-39.44995) - 0.0078 * (-30.7334) = -0.2869363125; on b
  // = r_b x (-f) = 0.00475 * F_s = 0.0043545625 (its lever is along n).
  for (const PairKernel kernel : {PairKernel::pebble, PairKernel::scalar}) {
    WorldDef def = test::one_material_def(test::material("m", 1000, 1e5, 5e4, 0.5), 0.005);
    def.templates.push_back(test::clump_template(
        "bar", "m", {PebbleDef{-0.0075, 0.0, 0.01}, PebbleDef{0.0075, 0.0, 0.01}}));
    World w = build_world(def);
    w.settings.dt = 1e-5;
    w.settings.pair_kernel = kernel;
    const std::uint32_t clump = add_body(w, 1, 0.0, 0.0, 0.0, 1.0, 0.5, 2.0);
    const std::uint32_t disk = add_body(w, 0, 0.0162, 0.0116, 0.0, -1.0, 1.0, 8.0);
    REQUIRE(w.scene.has_clumps);
    REQUIRE(w.bodies.x[clump] == Approx(0.0).margin(1e-15));
    rebuild_pair_list(w);
    evaluate_forces(w);
    INFO("kernel " << static_cast<int>(kernel) << " (1 vector pebble, 2 scalar)");
    const auto near = [](double v) { return Approx(v).epsilon(1e-9).margin(1e-12); };
    CHECK(w.bodies.fx[clump] == near(-30.7334));
    CHECK(w.bodies.fy[clump] == near(-39.44995));
    CHECK(w.bodies.fx[disk] == near(30.7334));
    CHECK(w.bodies.fy[disk] == near(39.44995));
    CHECK(w.bodies.torque[clump] == near(-0.2869363125));
    CHECK(w.bodies.torque[disk] == near(0.0043545625));
  }
}

TEST_CASE("pebble kernels: vector and scalar give the same bits on a random clump pack",
          "[kinematics]") {
  // 300 three-pebble clumps and 100 disks, two materials, on a jittered lattice in a box, random
  // angles, velocities and spins, a few steps for shear history; then one force evaluation by
  // the vector pebble kernel at 1 and 2 threads and by the scalar kernel, over every listed pair
  // and over the near pairs only. The two kernels do the same operations in the same order and
  // both are compiled without contraction (CMakeLists.txt), so every result is the same to the
  // bit: the kernel a scene takes never changes its numbers.
  for (const bool viscous : {false, true}) {
    World start = random_pack_world(viscous, {test::three_pebble_clump("grain", "a", 0.002, 0.0015),
                                              test::disk_template("ball", "b", 0.0025)});
    std::mt19937_64 rng(11);
    std::uniform_real_distribution<double> unit(-1.0, 1.0);
    for (int i = 0; i < 20; ++i)
      for (int j = 0; j < 20; ++j)
        add_body(start, static_cast<std::uint16_t>((i + 3 * j) % 4 == 0 ? 1 : 0),
                 0.008 + 0.0052 * i + 0.0003 * unit(rng), 0.008 + 0.0052 * j + 0.0003 * unit(rng),
                 3.2 * unit(rng), 0.3 * unit(rng), 0.3 * unit(rng), 50.0 * unit(rng));
    for (int s = 0; s < 5; ++s)
      step(start);
    REQUIRE(start.scene.has_clumps);
    REQUIRE_FALSE(start.rates.config.active);
    // Every listed pair (the near pairs dropped), then the near pairs only (found again here:
    // broadphase/near_pairs.h), each with both kernels.
    start.pairs.near_valid = false;
    World near_start = start;
    refresh_near_pairs(near_start);
    REQUIRE(near_start.pairs.near_pair.size() < near_start.pairs.pair_count());
    const std::vector<World> worlds = evaluate_each(
        start, {{1, PairKernel::automatic}, {2, PairKernel::automatic}, {1, PairKernel::scalar}});
    const std::vector<World> near_worlds =
        evaluate_each(near_start, {{2, PairKernel::automatic}, {1, PairKernel::scalar}});
    const World& vector = worlds[0];
    const World& scalar = worlds[2];
    for (const World& near : near_worlds)
      check_same_forces_and_history(near, vector);
    const PackStats stats = pack_stats(vector);
    INFO("viscous " << viscous << ": " << vector.pairs.pair_count() << " pairs, " << stats.touching
                    << " touching, " << stats.sliding << " sliding, largest force "
                    << stats.largest_force);
    REQUIRE(stats.touching > 200);
    REQUIRE(stats.sliding > 5);
    check_same_forces_and_history(vector, scalar);
    // The vector kernel's bits at 2 threads are its bits at 1.
    const World& vector2 = worlds[1];
    CHECK(vector2.bodies.fx == vector.bodies.fx);
    CHECK(vector2.bodies.fy == vector.bodies.fy);
    CHECK(vector2.bodies.torque == vector.bodies.torque);
    CHECK(vector2.pairs.shear == vector.pairs.shear);
  }
}

TEST_CASE("pebble kernels: the automatic choice, timed, changes no bit", "[kinematics]") {
  // A scene with clumps times the vector and the scalar pebble kernels on alternate steps and
  // keeps the faster (PairKernelChoice). 40 steps cover the 16 probe steps, both kernels and the
  // choice; the world after them must equal, bit for bit, the one stepped with either kernel
  // forced.
  World start = random_pack_world(false, {test::three_pebble_clump("grain", "a", 0.002, 0.0015),
                                          test::disk_template("ball", "b", 0.0025)});
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  for (int i = 0; i < 15; ++i)
    for (int j = 0; j < 15; ++j)
      add_body(start, static_cast<std::uint16_t>((i + j) % 3 == 0 ? 1 : 0),
               0.008 + 0.0052 * i + 0.0003 * unit(rng), 0.008 + 0.0052 * j + 0.0003 * unit(rng),
               3.2 * unit(rng), 0.3 * unit(rng), 0.3 * unit(rng), 50.0 * unit(rng));
  REQUIRE(start.scene.has_clumps);
  static_assert(PairKernelChoice::kProbeSteps < 40);
  std::vector<World> worlds;
  for (const PairKernel kernel : {PairKernel::automatic, PairKernel::pebble, PairKernel::scalar}) {
    World w = start;
    w.settings.pair_kernel = kernel;
    for (int s = 0; s < 40; ++s)
      step(w);
    worlds.push_back(std::move(w));
  }
  CHECK(worlds[0].kernel_choice.step_in_period == 40);
  for (const World* other : {&worlds[1], &worlds[2]}) {
    CHECK(worlds[0].bodies.x == other->bodies.x);
    CHECK(worlds[0].bodies.vx == other->bodies.vx);
    CHECK(worlds[0].bodies.omega == other->bodies.omega);
    CHECK(worlds[0].pairs.shear == other->pairs.shear);
  }
}
