// Unit tests of the linear contact law (contact/linear.h), the material table
// (core/materials.h), the critical time step (core/timestep.h) and the local damping law
// (engine/integrate.h), all against numbers worked out by hand in the comments.
//
// Tolerance, unless a test says otherwise: 1e-12 relative (plus 1e-15 absolute for expected
// zeros). The functions under test do a handful of floating-point operations on O(1)..O(1e6)
// values, so their rounding is a few ulp (~1e-15 relative); 1e-12 leaves three orders of headroom,
// while any wrong formula or sign changes the results below by at least several percent.

#include <catch2/catch.hpp>

#include <cmath>
#include <numbers>
#include <string>

#include "contact/linear.h"
#include "core/materials.h"
#include "core/world.h"
#include "engine/integrate.h"
#include "scene_helpers.h"

namespace {

using gf::PairParams;
using gf::contact::linear_contact;

Approx near(double expected) {
  return Approx(expected).epsilon(1e-12).margin(1e-15);
}

// kn = 1e5 N/m, ks = 5e4 N/m, mu = 0.5; no dashpots unless set.
PairParams params() {
  PairParams p;
  p.normal_stiffness = 1e5;
  p.shear_stiffness = 5e4;
  p.friction = 0.5;
  p.case_friction = 0.5;
  return p;
}

}  // namespace

TEST_CASE("linear contact: normal spring force is kn * overlap", "[contact_law]") {
  // Tolerance 1e-12 relative (file header).
  const PairParams p = params();
  // kn * overlap = 1e5 * 1e-4 = 10 N/m; no tangential motion, no stored shear: shear 0.
  const auto f = linear_contact<false>(p, 1e-4, 0.3, 0.0, 0.0, 1e-4, 1.0);
  CHECK(f.normal == near(10.0));
  CHECK(f.shear == near(0.0));
  CHECK(f.shear_spring == near(0.0));
  CHECK_FALSE(f.sliding);
  // Without the dashpot the approach speed does not matter: still 10 N/m at -5 m/s.
  const auto g = linear_contact<false>(p, 1e-4, -5.0, 0.0, 0.0, 1e-4, 1.0);
  CHECK(g.normal == near(10.0));
  // Twice the overlap, twice the force: 1e5 * 2.5e-4 = 25 N/m.
  CHECK(linear_contact<false>(p, 2.5e-4, 0.0, 0.0, 0.0, 1e-4, 1.0).normal == near(25.0));
}

TEST_CASE("linear contact: incremental shear spring F_s <- F_s - ks vt dt", "[contact_law]") {
  // Tolerance 1e-12 relative (file header).
  const PairParams p = params();
  // overlap 1e-4: F_n = 10, limit mu F_n = 5.
  // stored 1.0, vt = 0.1 m/s, dt = 1e-4 s: 1.0 - 5e4 * 0.1 * 1e-4 = 1.0 - 0.5 = 0.5 (below 5).
  const auto f = linear_contact<false>(p, 1e-4, 0.0, 0.1, 1.0, 1e-4, 1.0);
  CHECK(f.shear_spring == near(0.5));
  CHECK(f.shear == near(0.5));
  CHECK_FALSE(f.sliding);
  // vt = -0.3: 1.0 + 5e4 * 0.3 * 1e-4 = 1.0 + 1.5 = 2.5.
  const auto g = linear_contact<false>(p, 1e-4, 0.0, -0.3, 1.0, 1e-4, 1.0);
  CHECK(g.shear_spring == near(2.5));
  // A new contact (stored 0) with vt = 0.2 and dt = 2e-4: -5e4 * 0.2 * 2e-4 = -2.0.
  const auto h = linear_contact<false>(p, 1e-4, 0.0, 0.2, 0.0, 2e-4, 1.0);
  CHECK(h.shear_spring == near(-2.0));
}

TEST_CASE("linear contact: Coulomb cap keeps the sign and sets the sliding flag", "[contact_law]") {
  // Tolerance 1e-12 relative (file header).
  const PairParams p = params();
  // F_n = 10, limit = 0.5 * 10 = 5.
  // stored 4, vt = -0.4, dt = 1e-4: trial 4 + 5e4 * 0.4 * 1e-4 = 4 + 2 = 6 > 5 -> +5, sliding.
  const auto up = linear_contact<false>(p, 1e-4, 0.0, -0.4, 4.0, 1e-4, 1.0);
  CHECK(up.shear_spring == near(5.0));
  CHECK(up.shear == near(5.0));
  CHECK(up.sliding);
  // Mirror: stored -4, vt = +0.4: trial -6 -> -5, sliding.
  const auto down = linear_contact<false>(p, 1e-4, 0.0, 0.4, -4.0, 1e-4, 1.0);
  CHECK(down.shear_spring == near(-5.0));
  CHECK(down.sliding);
  // Exactly at the limit (stored 5, vt 0): |5| > 5 is false: kept, not sliding.
  const auto at = linear_contact<false>(p, 1e-4, 0.0, 0.0, 5.0, 1e-4, 1.0);
  CHECK(at.shear_spring == near(5.0));
  CHECK_FALSE(at.sliding);
  // A far larger trial (stored 100) is capped to 5 as well.
  CHECK(linear_contact<false>(p, 1e-4, 0.0, 0.0, 100.0, 1e-4, 1.0).shear_spring == near(5.0));
  // Friction 0: the shear is always capped to (signed) zero and the contact slides.
  PairParams frictionless = p;
  frictionless.friction = 0.0;
  const auto z = linear_contact<false>(frictionless, 1e-4, 0.0, 0.1, 0.0, 1e-4, 1.0);
  CHECK(z.shear_spring == 0.0);
  CHECK(z.sliding);
}

TEST_CASE("linear contact: normal dashpot, no tension, shear dashpot", "[contact_law]") {
  // Tolerance 1e-12 relative (file header).
  PairParams p = params();
  p.normal_damping_ratio = 0.1;
  p.shear_damping_ratio = 0.2;
  const double m = 0.5;  // kg, effective mass
  // c_n = 2 zeta_n sqrt(m kn) = 2 * 0.1 * sqrt(0.5 * 1e5) = 0.2 * 223.6067977 = 44.72135955.
  // Approaching at 0.1 m/s: F_n = 10 + 4.472135955 = 14.472135955.
  const auto a = linear_contact<true>(p, 1e-4, 0.1, 0.0, 0.0, 1e-4, m);
  CHECK(a.normal == near(14.472135954999580));
  // Separating at 0.1 m/s: 10 - 4.472135955 = 5.527864045.
  const auto s = linear_contact<true>(p, 1e-4, -0.1, 0.0, 0.0, 1e-4, m);
  CHECK(s.normal == near(5.527864045000420));
  // Separating fast (1 m/s): 10 - 44.72 < 0: no tension, F_n = 0 exactly.
  const auto t = linear_contact<true>(p, 1e-4, -1.0, 0.0, 0.0, 1e-4, m);
  CHECK(t.normal == 0.0);
  // The Coulomb limit is on the spring part (PFC linear model: F_s^mu = mu F_n^l): a stored
  // shear of 4 < mu * kn * overlap = 5 survives even while the clamped total is zero.
  const auto t2 = linear_contact<true>(p, 1e-4, -1.0, 0.0, 4.0, 1e-4, m);
  CHECK(t2.shear_spring == near(4.0));
  CHECK_FALSE(t2.sliding);
  // Shear dashpot: c_s = 2 * 0.2 * sqrt(0.5 * 5e4) = 0.4 * 158.113883 = 63.2455532.
  // vt = 0.01, dt = 1e-4, stored 0: spring -5e4 * 0.01 * 1e-4 = -0.05;
  // applied = -0.05 - 63.2455532 * 0.01 = -0.682455532; the history stores the spring part.
  const auto d = linear_contact<true>(p, 1e-4, 0.0, 0.01, 0.0, 1e-4, m);
  CHECK(d.shear_spring == near(-0.05));
  CHECK(d.shear == near(-0.6824555320336759));
  CHECK_FALSE(d.sliding);
  // While sliding the shear dashpot is off: stored 4, vt = -0.4 -> capped at 5, applied 5.
  const auto sl = linear_contact<true>(p, 1e-4, 0.0, -0.4, 4.0, 1e-4, m);
  CHECK(sl.sliding);
  CHECK(sl.shear == near(5.0));
  // The undamped kernel ignores the ratios: 10 N/m at any approach speed.
  CHECK(linear_contact<false>(p, 1e-4, 0.1, 0.0, 0.0, 1e-4, m).normal == near(10.0));
}

TEST_CASE("materials: series combination, min friction, explicit pairs", "[contact_law]") {
  // Tolerance 1e-12 relative (file header).
  gf::WorldDef def;
  def.materials = {gf::test::material("ball", 1000, 3.2e5, 1.6e5, 0.5, 0.05),
                   gf::test::material("steel", 7800, 3.2e6, 1.6e6, 0.3)};
  const gf::MaterialTable t = gf::build_material_table(def);
  const PairParams& bs = t.pairs[t.index(0, 1)];
  // kn = 3.2e5 * 3.2e6 / (3.2e5 + 3.2e6) = 1.024e12 / 3.52e6 = 290909.0909...
  CHECK(bs.normal_stiffness == near(290909.0909090909));
  // ks = 1.6e5 * 1.6e6 / 1.76e6 = 145454.5454...
  CHECK(bs.shear_stiffness == near(145454.5454545454));
  // Friction: min(0.5, 0.3) = 0.3, also kept as the case value.
  CHECK(bs.friction == near(0.3));
  CHECK(bs.case_friction == near(0.3));
  // Symmetric.
  CHECK(t.pairs[t.index(1, 0)].normal_stiffness == near(290909.0909090909));
  // Same material in series: 3.2e5 / 2 = 1.6e5; ks 8e4; friction 0.5.
  CHECK(t.pairs[t.index(0, 0)].normal_stiffness == near(1.6e5));
  CHECK(t.pairs[t.index(0, 0)].shear_stiffness == near(8e4));
  CHECK(t.pairs[t.index(0, 0)].friction == near(0.5));
  // The wall table follows the same rules.
  CHECK(t.wall_pairs[t.index(0, 1)].normal_stiffness == near(290909.0909090909));
  // No dashpots unless enabled.
  CHECK(bs.normal_damping_ratio == 0.0);

  SECTION("explicit pair overrides what it names, both orders") {
    gf::PairDef pd;
    pd.material_a = "steel";
    pd.material_b = "ball";
    pd.normal_stiffness = 1e5;
    pd.friction = 0.7;
    def.pairs = {pd};
    const gf::MaterialTable u = gf::build_material_table(def);
    for (auto [a, b] : {std::pair{0, 1}, std::pair{1, 0}}) {
      const PairParams& q = u.pairs[u.index(a, b)];
      CHECK(q.normal_stiffness == near(1e5));
      CHECK(q.shear_stiffness == near(145454.5454545454));  // not named: series value stays
      CHECK(q.friction == near(0.7));
      CHECK(q.case_friction == near(0.7));
    }
    CHECK(u.pairs[u.index(0, 0)].normal_stiffness == near(1.6e5));  // other pairs untouched
  }
  SECTION("viscous ratios are copied to every pair when enabled") {
    def.viscous.enabled = true;
    def.viscous.normal_ratio = 0.1;
    def.viscous.shear_ratio = 0.05;
    const gf::MaterialTable u = gf::build_material_table(def);
    CHECK(u.pairs[u.index(0, 1)].normal_damping_ratio == 0.1);
    CHECK(u.wall_pairs[u.index(0, 1)].shear_damping_ratio == 0.05);
  }
  SECTION("invalid material values are refused") {
    def.materials[0].normal_stiffness = 0.0;
    CHECK_THROWS_AS(gf::build_material_table(def), gf::DefinitionError);
    def.materials[0].normal_stiffness = 3.2e5;
    def.materials[0].local_damping = 1.0;
    CHECK_THROWS_AS(gf::build_material_table(def), gf::DefinitionError);
  }
}

TEST_CASE("materials: contact-level stiffness mode", "[contact_law]") {
  // Tolerance 1e-12 relative (file header).
  gf::WorldDef def;
  def.materials = {gf::test::material("ball", 1000, 3.2e5, 1.6e5, 0.5),
                   gf::test::material("steel", 7800, 3.2e6, 1.6e6, 0.3)};
  def.stiffness_combination = gf::StiffnessCombination::contact;
  def.templates = {gf::test::disk_template("disk", "ball", 0.005)};
  def.walls = {gf::test::wall("floor", "steel", -0.5, 0.0, 0.5, 0.0)};
  // Same material: the given values are the contact values (3.2e5, not 1.6e5).
  const gf::MaterialTable t = gf::build_material_table(def);
  CHECK(t.pairs[t.index(0, 0)].normal_stiffness == near(3.2e5));
  CHECK(t.pairs[t.index(0, 0)].shear_stiffness == near(1.6e5));
  // The ball meets the steel wall but the mixed pair has no explicit values: refused, naming it.
  try {
    (void)gf::build_world(def);
    FAIL("build_world accepted a mixed pair without contact-level values");
  } catch (const gf::DefinitionError& e) {
    CHECK(e.path == "contact.pairs");
    CHECK(std::string(e.what()).find("ball") != std::string::npos);
    CHECK(std::string(e.what()).find("steel") != std::string::npos);
  }
  // With an explicit pair it is accepted and uses exactly those values.
  gf::PairDef pd;
  pd.material_a = "ball";
  pd.material_b = "steel";
  pd.normal_stiffness = 2e6;
  pd.shear_stiffness = 1e6;
  def.pairs = {pd};
  const gf::World w = gf::build_world(def);
  const PairParams& q = w.materials.wall_pairs[w.materials.index(0, 1)];
  CHECK(q.normal_stiffness == near(2e6));
  CHECK(q.shear_stiffness == near(1e6));
  CHECK(q.friction == near(0.3));  // not named: min(0.5, 0.3)
}

TEST_CASE("damping ratio from restitution", "[contact_law]") {
  // The engine's normal law has no tension (F_n = max(0, kn d + c d')), so the restitution of a
  // ratio zeta is e = exp(-zeta / s (pi - atan2(2 zeta s, 1 - 2 zeta^2))), s = sqrt(1 - zeta^2)
  // (Schwager & Poeschel 2007), not the textbook exp(-pi zeta / s). Tolerance 1e-12 relative.
  const auto clamped = [](double zeta) {
    const double s = std::sqrt(1.0 - zeta * zeta);
    return std::exp(-zeta / s *
                    (std::numbers::pi - std::atan2(2.0 * zeta * s, 1.0 - 2.0 * zeta * zeta)));
  };
  CHECK(gf::damping_ratio_from_restitution(1.0) == 0.0);
  // e = 0.5: the root of clamped(zeta) = 0.5, found independently by bisection in Python:
  // zeta = 0.2552756376486518 (the textbook formula would give 0.2154537619662468).
  CHECK(gf::damping_ratio_from_restitution(0.5) == near(0.2552756376486518));
  CHECK(gf::restitution_from_damping_ratio(0.2552756376486518) == near(0.5));
  for (double e : {0.15, 0.3, 0.7, 0.9, 0.99}) {
    const double zeta = gf::damping_ratio_from_restitution(e);
    CHECK(clamped(zeta) == near(e));
  }
  CHECK_THROWS_AS(gf::damping_ratio_from_restitution(0.1), std::invalid_argument);
  CHECK_THROWS_AS(gf::damping_ratio_from_restitution(1.1), std::invalid_argument);
}

TEST_CASE("critical time step of a disk pair and a disk-wall pair", "[contact_law]") {
  // Tolerance 1e-12 relative (file header).
  // Disk r = 0.01 m, rho = 1000: m = 1000 * pi * 1e-4 = 0.314159265 kg, I = m r^2 / 2.
  // Worst inverse mass per disk w = 1/m + r^2/I = 3/m. Contact kn = 1e5, ks = 5e4 (contact mode):
  // k = max(kn, ks) = 1e5, two disks: omega^2 = k (w + w) = 6 k / m,
  // dt = 2 / sqrt(6e5 / 0.314159265) = 2 / 1381.98 = 1.44720251e-3 s.
  gf::WorldDef def = gf::test::one_material_def(gf::test::material("m", 1000, 1e5, 5e4), 0.01);
  const double m = gf::test::disk_mass(1000, 0.01);
  {
    const gf::World w = gf::build_world(def);
    CHECK(w.scene.critical_dt == near(2.0 / std::sqrt(1e5 * 6.0 / m)));
    CHECK(w.scene.critical_dt == near(1.4472025091165353e-3));
    CHECK(w.scene.critical_dt_limit.find("disk - disk") != std::string::npos);
    // Default: dt = 0.25 x critical.
    CHECK(w.settings.dt == near(0.25 * 1.4472025091165353e-3));
  }
  // Shear stiffer than normal: k = ks = 2e5 sets it: 2 / sqrt(1.2e6 / m).
  def.materials[0].shear_stiffness = 2e5;
  CHECK(gf::build_world(def).scene.critical_dt == near(2.0 / std::sqrt(2e5 * 6.0 / m)));
  def.materials[0].shear_stiffness = 5e4;
  // A wall of a stiffer material: disk-wall k = 1e6 (explicit pair), w = 3/m (the wall is
  // immovable): dt = 2 / sqrt(3e6 / m) = 6.47208638e-4 s < the pair's 1.447e-3 s.
  def.materials.push_back(gf::test::material("steel", 7800, 1e6, 1e6));
  gf::PairDef pd;
  pd.material_a = "m";
  pd.material_b = "steel";
  pd.normal_stiffness = 1e6;
  pd.shear_stiffness = 1e6;
  def.pairs = {pd};
  def.walls = {gf::test::wall("floor", "steel", -0.5, 0.0, 0.5, 0.0)};
  const gf::World w = gf::build_world(def);
  CHECK(w.scene.critical_dt == near(2.0 / std::sqrt(1e6 * 3.0 / m)));
  CHECK(w.scene.critical_dt == near(6.472086375185665e-4));
  CHECK(w.scene.critical_dt_limit.find("wall") != std::string::npos);
}

TEST_CASE("local damping law: F (1 - alpha sign(F v))", "[contact_law]") {
  // Tolerance 1e-12 relative (file header).
  const double alpha = 0.2;
  // Force along the motion (power > 0): reduced, 10 * 0.8 = 8.
  CHECK(gf::local_damping(10.0, 3.0, alpha) == near(8.0));
  CHECK(gf::local_damping(-10.0, -3.0, alpha) == near(-8.0));
  // Force against the motion (power < 0): amplified, 10 * 1.2 = 12.
  CHECK(gf::local_damping(10.0, -3.0, alpha) == near(12.0));
  CHECK(gf::local_damping(-10.0, 3.0, alpha) == near(-12.0));
  // At rest or without force: unchanged.
  CHECK(gf::local_damping(10.0, 0.0, alpha) == 10.0);
  CHECK(gf::local_damping(0.0, 3.0, alpha) == 0.0);
  // alpha = 0: identity.
  CHECK(gf::local_damping(10.0, -3.0, 0.0) == 10.0);
}
