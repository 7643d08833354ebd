// The disk kernel (contact/disk_forces.h) against a hand-worked pair and against the general
// pebble kernel (contact/forces.cpp) on a random pack.
//
// The disk kernel writes the rigid-body kinematics for levers along the normal; the general one
// evaluates v + omega x r with the levers as vectors. Both are the same physics, rounded
// differently: the comparison tolerance is 1e-10 of the pack's largest force (tens of ulp of the
// sums of up to six contacts; any wrong sign or lever changes a force by whole percent).

#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <random>

#include "broadphase/broadphase.h"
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
  for (const bool general : {false, true}) {
    WorldDef def = test::one_material_def(test::material("m", 1000, 1e5, 5e4, 0.5), 0.01);
    def.templates.push_back(test::disk_template("small", "m", 0.005));
    World w = build_world(def);
    w.settings.dt = 1e-5;
    w.settings.general_kernel = general;
    add_body(w, 0, 0.0, 0.0, 0.0, 1.0, 0.5, 2.0);
    add_body(w, 1, 0.0145 * 0.6, 0.0145 * 0.8, 0.0, -1.0, 1.0, 8.0);
    rebuild_pair_list(w);
    evaluate_forces(w);
    INFO((general ? "general kernel" : "disk kernel"));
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

TEST_CASE("disk kernel: the general kernel's forces on a random pack", "[kinematics]") {
  // 400 disks of two materials and two sizes (r 2-3 mm) on a jittered lattice in a box, about
  // half of the listed pairs touching, random velocities and spins (some pairs slide), a few
  // steps run so that the shear springs carry history; then one force evaluation by each kernel
  // from the same bits. With and without viscous dashpots, at 1 and 2 threads.
  for (const bool viscous : {false, true}) {
    WorldDef def;
    def.materials = {test::material("a", 1000, 1e5, 5e4, 0.4, 0.1),
                     test::material("b", 2000, 3e5, 1e5, 0.2, 0.1),
                     test::material("steel", 7800, 1e6, 5e5, 0.3)};
    def.templates = {test::disk_template("small", "a", 0.002),
                     test::disk_template("large", "b", 0.003)};
    test::add_box(def, "steel", 0.0, 0.0, 0.2, 0.2);
    def.domain_min = {-0.01, -0.01};
    def.domain_max = {0.21, 0.21};
    def.viscous.enabled = viscous;
    def.viscous.normal_ratio = 0.2;
    def.viscous.shear_ratio = 0.1;
    World start = build_world(def);
    std::mt19937_64 rng(7);
    std::uniform_real_distribution<double> unit(-1.0, 1.0);
    for (int i = 0; i < 20; ++i)
      for (int j = 0; j < 20; ++j)
        add_body(start, static_cast<std::uint16_t>((i + j) % 2),
                 0.006 + 0.0049 * i + 0.0003 * unit(rng), 0.006 + 0.0049 * j + 0.0003 * unit(rng),
                 0.0, 0.3 * unit(rng), 0.3 * unit(rng), 50.0 * unit(rng));
    for (int s = 0; s < 5; ++s)
      step(start);
    std::vector<World> worlds;
    for (const int threads : {1, 2})
      for (const bool general : {false, true}) {
        test::ScopedThreads scoped(threads);
        World w = start;
        w.settings.general_kernel = general;
        evaluate_forces(w);
        worlds.push_back(std::move(w));
      }
    const World& disk = worlds[0];
    const World& general = worlds[1];
    std::size_t touching = 0, sliding = 0;
    double largest = 0.0;
    for (std::size_t k = 0; k < disk.pairs.pair_count(); ++k) {
      touching += disk.pairs.normal_force[k] > 0.0;
      sliding += disk.pairs.sliding[k];
    }
    for (std::size_t b = 0; b < disk.bodies.size(); ++b)
      largest = std::max({largest, std::abs(general.bodies.fx[b]), std::abs(general.bodies.fy[b])});
    INFO("viscous " << viscous << ": " << disk.pairs.pair_count() << " pairs, " << touching
                    << " touching, " << sliding << " sliding, largest force " << largest);
    REQUIRE(touching > 200);
    REQUIRE(sliding > 5);
    const double tolerance = 1e-10 * largest;
    std::size_t worst_body = 0;
    double worst = 0.0;
    for (std::size_t b = 0; b < disk.bodies.size(); ++b) {
      const double d =
          std::max({std::abs(disk.bodies.fx[b] - general.bodies.fx[b]),
                    std::abs(disk.bodies.fy[b] - general.bodies.fy[b]),
                    std::abs(disk.bodies.torque[b] - general.bodies.torque[b]) / 0.003});
      if (d > worst) {
        worst = d;
        worst_body = b;
      }
    }
    INFO("worst difference " << worst << " at body " << worst_body);
    CHECK(worst < tolerance);
    std::size_t flags_differ = 0;
    for (std::size_t k = 0; k < disk.pairs.pair_count(); ++k) {
      CHECK(std::abs(disk.pairs.shear[k] - general.pairs.shear[k]) < tolerance);
      flags_differ += disk.pairs.sliding[k] != general.pairs.sliding[k];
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
