// Every contact kernel and force strategy reproduces the reference contact forces of
// tests/data/reference_contacts.json, which tests/make_reference_contacts.py works out from the
// formulas of the linear law alone (Feng & Yuan 2019, Eq. 3-29), without the engine's code:
// pairs of disks and of two-pebble bars, sticking and sliding, with and without dashpots, apart,
// and disks on walls. One typed test runs over every implementation (the gather strategy's three
// pebble-pair kernels and the colored strategy), as HOOMD-blue tests each of its implementations
// of one evaluator.
//
// Tolerance: 1e-11 of the case's normal stiffness force scale (kn x 1 mm) plus 1e-14 N/m: the
// reference and the kernels round differently (tens of ulp at most); a wrong sign, lever or
// cap changes a value by whole percent.
#include <catch2/catch.hpp>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <numbers>

#include "broadphase/broadphase.h"
#include "contact/forces.h"
#include "contact/vector_kernels.h"
#include "core/world.h"
#include "scene_helpers.h"

#ifndef GRAINFLOW_SOURCE_DIR
#define GRAINFLOW_SOURCE_DIR "."
#endif

using namespace gf;
using nlohmann::json;

namespace {

// The implementations: the gather strategy with each of its pebble-pair kernels (for a scene of
// disks, automatic is the disk kernel; with clumps, the clocked choice between the other two),
// and the other strategies.
struct DiskOrAutomatic {
  static constexpr ForceStrategy strategy = ForceStrategy::gather;
  static constexpr PairKernel kernel = PairKernel::automatic;
};
struct VectorPebble {
  static constexpr ForceStrategy strategy = ForceStrategy::gather;
  static constexpr PairKernel kernel = PairKernel::pebble;
};
struct Scalar {
  static constexpr ForceStrategy strategy = ForceStrategy::gather;
  static constexpr PairKernel kernel = PairKernel::scalar;
};
struct Colored {
  static constexpr ForceStrategy strategy = ForceStrategy::colored;
  static constexpr PairKernel kernel = PairKernel::automatic;
};

const json& reference() {
  static const json j = [] {
    std::ifstream in(std::filesystem::path(GRAINFLOW_SOURCE_DIR) / "tests" / "data" /
                     "reference_contacts.json");
    REQUIRE(in.good());
    return json::parse(in);
  }();
  return j;
}

// A world of the case's parameters: contact-level stiffness, one material, no gravity; the
// case's templates (a disk, a second disk size, a two-pebble bar), and its wall if any.
World case_world(const json& c, const json& wall) {
  const json& p = c["params"];
  MaterialDef m = test::material("m", p["density"], p["kn"], p["ks"], p["friction"]);
  WorldDef def = test::one_material_def(m, 0.01, 2.0);
  def.templates.clear();
  auto add_template = [&](const json& b, const std::string& name) {
    const double r = b["radius"];
    if (b["kind"] == "disk") {
      def.templates.push_back(test::disk_template(name, "m", r));
    } else {
      const double s = b["spacing"];
      def.templates.push_back(test::clump_template(name, "m", {{-s, 0.0, r}, {s, 0.0, r}}));
    }
  };
  add_template(c["a"], "a");
  if (c.contains("b")) add_template(c["b"], "b");
  if (!wall.is_null())
    def.walls.push_back(test::wall("w", "m", wall[0][0], wall[0][1], wall[1][0], wall[1][1]));
  if (p.contains("normal_ratio")) {
    def.viscous.enabled = true;
    def.viscous.normal_ratio = p["normal_ratio"];
    def.viscous.shear_ratio = p["shear_ratio"];
  }
  World w = build_world(def);
  w.settings.dt = p["dt"];
  return w;
}

std::uint32_t place(World& w, std::uint16_t t, const json& b) {
  return add_body(w, t, b["x"], b["y"], b["angle"], b["vx"], b["vy"], b["omega"]);
}

void evaluate(World& w) {
  std::fill(w.bodies.fx.begin(), w.bodies.fx.end(), 0.0);
  std::fill(w.bodies.fy.begin(), w.bodies.fy.end(), 0.0);
  std::fill(w.bodies.torque.begin(), w.bodies.torque.end(), 0.0);
  compute_contact_forces(w);
}

}  // namespace

TEMPLATE_TEST_CASE("reference contacts: every kernel and strategy gives the worked forces",
                   "[contact_law]", DiskOrAutomatic, VectorPebble, Scalar, Colored) {
  test::ScopedThreads one(1);
  for (const json& c : reference()["pairs"]) {
    INFO(c["name"].get<std::string>());
    World w = case_world(c, json());
    w.settings.force_strategy = TestType::strategy;
    w.settings.pair_kernel = TestType::kernel;
    const std::uint32_t a = place(w, 0, c["a"]);
    const std::uint32_t b = place(w, 1, c["b"]);
    rebuild_pair_list(w);
    const std::uint32_t pa = w.bodies.first_pebble[a] + c["pebble_a"].get<std::uint32_t>();
    const std::uint32_t pb = w.bodies.first_pebble[b] + c["pebble_b"].get<std::uint32_t>();
    const long k = test::find_pair(w, pa, pb);
    REQUIRE(k >= 0);
    // The list orders a pair by pebble index; the reference's side a is pebble pa.
    const bool flipped = w.pairs.pebble_a[static_cast<std::size_t>(k)] != pa;
    w.pairs.shear[static_cast<std::size_t>(k)] =
        flipped ? -c["stored_shear"].get<double>() : c["stored_shear"].get<double>();
    evaluate(w);
    const json& e = c["expect"];
    const double scale = c["params"]["kn"].get<double>() * 1e-3;
    const auto near = [&](double v) { return Approx(v).epsilon(0).margin(1e-11 * scale + 1e-14); };
    CHECK(w.bodies.fx[a] == near(e["force_a"][0]));
    CHECK(w.bodies.fy[a] == near(e["force_a"][1]));
    CHECK(w.bodies.torque[a] == near(e["torque_a"]));
    CHECK(w.bodies.fx[b] == near(e["force_b"][0]));
    CHECK(w.bodies.fy[b] == near(e["force_b"][1]));
    CHECK(w.bodies.torque[b] == near(e["torque_b"]));
    const auto kk = static_cast<std::size_t>(k);
    CHECK(w.pairs.normal_force[kk] == near(e["normal_force"]));
    CHECK((flipped ? -w.pairs.shear[kk] : w.pairs.shear[kk]) == near(e["shear"]));
    CHECK(static_cast<bool>(w.pairs.sliding[kk]) == e["sliding"].get<bool>());
  }
  for (const json& c : reference()["walls"]) {
    INFO(c["name"].get<std::string>());
    World w = case_world(c, c["wall"]);
    w.settings.force_strategy = TestType::strategy;
    w.settings.pair_kernel = TestType::kernel;
    const std::uint32_t a = place(w, 0, c["a"]);
    rebuild_pair_list(w);
    const long k = test::find_wall_pair(w, w.bodies.first_pebble[a], 0);
    REQUIRE(k >= 0);
    w.pairs.wall_shear[static_cast<std::size_t>(k)] = c["stored_shear"];
    evaluate(w);
    const json& e = c["expect"];
    const double scale = c["params"]["kn"].get<double>() * 1e-3;
    const auto near = [&](double v) { return Approx(v).epsilon(0).margin(1e-11 * scale + 1e-14); };
    CHECK(w.bodies.fx[a] == near(e["force_a"][0]));
    CHECK(w.bodies.fy[a] == near(e["force_a"][1]));
    CHECK(w.bodies.torque[a] == near(e["torque_a"]));
    const auto kk = static_cast<std::size_t>(k);
    CHECK(w.pairs.wall_normal_force[kk] == near(e["normal_force"]));
    CHECK(w.pairs.wall_shear[kk] == near(e["shear"]));
    CHECK(static_cast<bool>(w.pairs.wall_sliding[kk]) == e["sliding"].get<bool>());
    // The wall receives the opposite of the pebble's force.
    CHECK(w.walls.force_x[0] == near(-e["force_a"][0].get<double>()));
    CHECK(w.walls.force_y[0] == near(-e["force_a"][1].get<double>()));
  }
}

// The vector kernels take views of plain arrays, not a world: the two touching pebbles of each
// pebble-pair case as pebbles 0 and 1 of bodies 0 and 1, their bodies' centroids and velocities,
// evaluated by the disk kernel (disk cases) and the pebble kernel (every case). Same tolerance.
TEST_CASE("reference contacts: the vector kernels evaluate views of plain arrays",
          "[contact_law]") {
  test::ScopedThreads one(1);
  for (const json& c : reference()["pairs"]) {
    INFO(c["name"].get<std::string>());
    const json& p = c["params"];
    const double density = p["density"];
    // Body centroid, the listed pebble's centre (a bar's pebbles sit at +-spacing along its
    // angle), radius, velocities and inverse mass (a disk's at unit thickness).
    double bx[2], by[2], px[2], py[2], radius[2], vx[2], vy[2], omega[2], inv_mass[2];
    bool disks = true;
    for (int side = 0; side < 2; ++side) {
      const json& b = c[side == 0 ? "a" : "b"];
      const double r = b["radius"], angle = b["angle"];
      bx[side] = b["x"];
      by[side] = b["y"];
      vx[side] = b["vx"];
      vy[side] = b["vy"];
      omega[side] = b["omega"];
      radius[side] = r;
      if (b["kind"] == "disk") {
        px[side] = bx[side];
        py[side] = by[side];
        inv_mass[side] = 1.0 / (density * std::numbers::pi * r * r);
      } else {
        disks = false;
        const double s = b["spacing"];
        const double along = c[side == 0 ? "pebble_a" : "pebble_b"].get<int>() == 0 ? -s : s;
        px[side] = bx[side] + along * std::cos(angle);
        py[side] = by[side] + along * std::sin(angle);
        // A bar's mass enters only the dashpots, which no bar case has.
        REQUIRE_FALSE(p.contains("normal_ratio"));
        inv_mass[side] = 0.0;
      }
    }
    PairParams params;
    params.normal_stiffness = p["kn"];
    params.shear_stiffness = p["ks"];
    params.friction = params.case_friction = p["friction"];
    PairKernelOptions options;
    options.viscous = p.contains("normal_ratio");
    if (options.viscous) {
      params.normal_damping_ratio = p["normal_ratio"];
      params.shear_damping_ratio = p["shear_ratio"];
    }
    options.one_material = true;
    options.common = params;
    const std::uint32_t pebble_a[1] = {0}, pebble_b[1] = {1}, body_a[1] = {0}, body_b[1] = {1},
                        param_index[1] = {0};
    auto check = [&](bool disk_kernel) {
      double shear[1] = {c["stored_shear"].get<double>()}, normal_force[1] = {-1.0};
      std::uint8_t sliding[1] = {2};
      ContactResult result[1] = {};
      const PebblePairView view{
          pebble_a, pebble_b, body_a,  body_b, param_index,  px,      py,    radius, bx, by, vx, vy,
          omega,    inv_mass, &params, shear,  normal_force, sliding, result};
      if (disk_kernel)
        evaluate_disk_pairs(view, options, p["dt"], 0, 1);
      else
        evaluate_pebble_pairs(view, options, p["dt"], 0, 1);
      const json& e = c["expect"];
      const double scale = p["kn"].get<double>() * 1e-3;
      const auto near = [&](double v) {
        return Approx(v).epsilon(0).margin(1e-11 * scale + 1e-14);
      };
      CHECK(result[0].force_x == near(e["force_a"][0]));
      CHECK(result[0].force_y == near(e["force_a"][1]));
      CHECK(result[0].torque[0] == near(e["torque_a"]));
      CHECK(result[0].torque[1] == near(e["torque_b"]));
      CHECK(normal_force[0] == near(e["normal_force"]));
      CHECK(shear[0] == near(e["shear"]));
      CHECK(static_cast<bool>(sliding[0]) == e["sliding"].get<bool>());
    };
    if (disks) {
      INFO("disk kernel");
      check(true);
    }
    INFO("pebble kernel");
    check(false);
  }
}
