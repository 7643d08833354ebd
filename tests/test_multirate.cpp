// Multi-rate integration (core/world.h, RateClasses): the paper's dust sub-stepped inside the
// grains' step, checked against the single-rate reference (one global step set by the dust).
//
// Materials are the paper's Table 2 (grain kn 3.2e5 / ks 1.6e5, density 1000; dust 0.5 mm,
// kn 3.2e6 / ks 1.6e6, density 2000; wall kn 3.2e6 / ks 1.6e6), combined in series; the grain is
// the paper's three-pebble clump (2 mm and two 1.72 mm pebbles at +-1.28 mm).

#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>
#include <random>
#include <set>
#include <vector>

#include "broadphase/broadphase.h"
#include "broadphase/fast_pairs.h"
#include "contact/forces.h"
#include "core/parallel.h"
#include "core/timestep.h"
#include "core/world.h"
#include "engine/integrate.h"
#include "engine/measure.h"
#include "engine/step.h"
#include "scene_helpers.h"

namespace {

using namespace gf;

constexpr double kDustRadius = 0.25e-3;  // m

// The fast class's schemes: nested sub-steps (the default: dust on grains on the coarse level,
// dust against dust or walls on the inner one) and one level of sub-steps.
enum class Scheme { nested, one_level };
const char* scheme_name(Scheme s) {
  return s == Scheme::nested ? "nested sub-steps" : "one level";
}

WorldDef paper_materials_def(double local_damping, bool multi_rate,
                             Scheme scheme = Scheme::nested) {
  WorldDef def;
  def.materials = {test::material("grain", 1000, 3.2e5, 1.6e5, 0.3, local_damping),
                   test::material("dust", 2000, 3.2e6, 1.6e6, 0.3, local_damping),
                   test::material("wall", 0, 3.2e6, 1.6e6, 0.62)};
  def.stiffness_combination = StiffnessCombination::series;
  def.templates = {
      test::clump_template("grain", "grain",
                           {PebbleDef{-1.28e-3, 0.0, 1.72e-3}, PebbleDef{0.0, 0.0, 2e-3},
                            PebbleDef{1.28e-3, 0.0, 1.72e-3}}),
      test::disk_template("dust", "dust", kDustRadius, "dust")};
  def.multi_rate = multi_rate;
  def.skin = 0.5e-3;
  def.inner_substeps = scheme == Scheme::nested ? 0 : 1;
  return def;
}

// A box 40 mm x 60 mm with 40 grains on a staggered grid and 60 dust disks in the gaps, at rest.
World grain_and_dust_box(bool multi_rate, double local_damping = 0.05,
                         std::optional<double> time_step = {}, int substeps = 0,
                         Scheme scheme = Scheme::nested) {
  WorldDef def = paper_materials_def(local_damping, multi_rate, scheme);
  def.time_step = time_step;
  def.substeps = substeps;
  test::add_box(def, "wall", 0.0, 0.0, 0.04, 0.06);
  def.domain_min = {-0.01, -0.01};
  def.domain_max = {0.05, 0.07};
  World w = build_world(def);
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  for (int row = 0; row < 8; ++row)
    for (int col = 0; col < 5; ++col)
      add_body(w, 0, 0.0045 + col * 0.0075 + (row % 2) * 0.0015, 0.003 + row * 0.0055,
               0.3 * (unit(rng) - 0.5));
  int dust = 0;
  for (int row = 0; row < 8 && dust < 60; ++row)
    for (int col = 0; col < 8 && dust < 60; ++col, ++dust)
      add_body(w, 1, 0.0011 + col * 0.0051 + (row % 2) * 0.0007, 0.0059 + row * 0.0055, 0.0,
               0.2 * (unit(rng) - 0.5), 0.2 * (unit(rng) - 0.5));
  return w;
}

// The bits of what a run moves and remembers: poses, velocities, shear history, wall loads.
std::uint64_t state_hash(const World& w) {
  test::BitHash h;
  h.add_all(w.bodies.x);
  h.add_all(w.bodies.y);
  h.add_all(w.bodies.vx);
  h.add_all(w.bodies.vy);
  h.add_all(w.bodies.omega);
  h.add_all(w.pairs.shear);
  h.add_all(w.walls.force_y);
  return h.value();
}

void run_for(World& w, double seconds) {
  const auto steps = static_cast<std::uint64_t>(std::llround(seconds / w.settings.dt));
  advance(w, steps);
}

// The velocity a body's next step starts from: between steps a partner of the dust holds its
// mean velocity over the last step and its end velocity's swing waits apart
// (RateClasses::State::swing_vx); the swing is what the next kick adds back.
double end_velocity(const World& w, std::size_t b, int axis) {
  const RateClasses& rc = w.rates;
  const double swing = b < rc.state.swing_vx.size()
                           ? (axis == 0 ? rc.state.swing_vx[b] : rc.state.swing_vy[b])
                           : 0.0;
  return (axis == 0 ? w.bodies.vx[b] : w.bodies.vy[b]) + swing;
}

// The momentum the scheme exchanges, in the velocities it carries (the end velocities).
double total_momentum(const World& w, int axis) {
  double p = 0.0;
  for (std::size_t b = 0; b < w.bodies.size(); ++b)
    p += w.bodies.mass[b] * end_velocity(w, b, axis);
  return p;
}

double total_mass(const World& w) {
  double m = 0.0;
  for (double v : w.bodies.mass)
    m += v;
  return m;
}

}  // namespace

TEST_CASE("multi-rate: the paper's dust is the fast class, with the sub-step count from the limits",
          "[multirate]") {
  const test::ScopedThreads threads(1);
  const World multi = grain_and_dust_box(true, 0.05, {}, 0, Scheme::one_level);
  const World single = grain_and_dust_box(false);
  REQUIRE(multi.rates.config.active);
  CHECK(multi.rates.config.inner_substeps == 1);
  CHECK_FALSE(single.rates.config.active);
  CHECK(multi.rates.config.template_fast == std::vector<std::uint8_t>{0, 1});
  // By hand (physics notes, section 2): dust m = 2000 pi (0.25e-3)^2 = 3.927e-4 kg/m, w = 3/m
  // (disk, tangential mode with rotation); dust-dust kn in series 1.6e6 -> dt = 2/sqrt(1.6e6 *
  // 2 * 3/m) = 1.279e-5 s. The grain-grain limit 2.52e-4 s (test_templates checks the clump's
  // mass and inertia; here only its ratio to the dust matters).
  CHECK(single.settings.dt == Approx(0.25 * 1.2792e-5).epsilon(2e-4));
  CHECK(multi.rates.config.fast_critical_dt == Approx(1.2792e-5).epsilon(2e-4));
  CHECK(multi.rates.config.fast_limit == "dust - dust contact");
  CHECK(multi.rates.config.slow_limit == "grain - grain contact");
  // The step: safety_factor (0.5) x the grains' limit; the sub-step: fast_safety_factor (0.25)
  // x the dust's limit, and so is the single-rate step.
  CHECK(multi.settings.dt == Approx(0.5 * multi.rates.config.slow_critical_dt));
  CHECK(multi.rates.config.substeps ==
        static_cast<int>(
            std::ceil(multi.settings.dt / (0.25 * multi.rates.config.fast_critical_dt))));
  CHECK(multi.rates.config.substeps == 40);
  CHECK(multi.settings.dt / multi.rates.config.substeps <=
        0.25 * multi.rates.config.fast_critical_dt);

  // Nested (the default): the dust-grain contact's limit is 3.3 times the dust-dust one's.
  // By hand: the grain's worst inverse mass 1/m + rho^2/I = 1/0.0188681 + (3e-3)^2/6.25795e-8 =
  // 196.8 per kg/m, the dust's 3/m = 7639.6; kn in series 3.2e6 x 3.2e5 / 3.52e6 = 2.909e5 N/m;
  // dt = 2 / sqrt(2.909e5 x 7836.4) = 4.189e-5 s. Coarse sub-steps: ceil(1.26e-4 / (0.25 x
  // 4.189e-5)) = 13 of 9.69e-6 s; inner: ceil(9.69e-6 / (0.25 x 1.2792e-5)) = 4 of 2.42e-6 s.
  const World nested = grain_and_dust_box(true);
  CHECK(nested.rates.config.coarse_critical_dt == Approx(4.189e-5).epsilon(5e-4));
  CHECK(nested.rates.config.coarse_limit == "dust - grain contact");
  CHECK(nested.rates.config.substeps == 13);
  CHECK(nested.rates.config.inner_substeps == 4);
  CHECK(nested.settings.dt / nested.rates.config.substeps <=
        0.25 * nested.rates.config.coarse_critical_dt);
  CHECK(nested.settings.dt / (nested.rates.config.substeps * nested.rates.config.inner_substeps) <=
        0.25 * nested.rates.config.fast_critical_dt);
  // The kinds on the inner level: dust-dust and dust-wall; dust-grain is coarse.
  CHECK(nested.rates.config.fine_pair_kind == std::vector<std::uint8_t>{0, 0, 0, 1});
  CHECK(nested.rates.config.fine_wall_kind == std::vector<std::uint8_t>{0, 1});
}

TEST_CASE("multi-rate: a forced sub-step count above the fast limit is refused, naming it",
          "[multirate]") {
  // Building def must fail with a DefinitionError at `path` whose text names `limit` and `least`.
  auto check_refused = [](const WorldDef& def, const char* path, const char* limit,
                          const char* least) {
    try {
      (void)build_world(def);
      FAIL("expected a DefinitionError");
    } catch (const DefinitionError& e) {
      CHECK(e.path == path);
      CHECK_THAT(e.what(), Catch::Contains(limit) && Catch::Contains(least));
    }
  };
  WorldDef def = paper_materials_def(0.05, true, Scheme::one_level);
  def.substeps = 8;  // 8 sub-steps of 0.5 x 2.52e-4 s: 1.58e-5 s, above the dust's 1.28e-5 s
  check_refused(def, "integration.substeps", "dust - dust contact", "at least 10");
  // Nested: 2 coarse sub-steps of 6.3e-5 s exceed the dust-grain limit 4.19e-5 s.
  def.inner_substeps = 0;
  def.substeps = 2;
  check_refused(def, "integration.substeps", "dust - grain contact", "at least 4");
  // 4 coarse sub-steps of 3.15e-5 s split in 2 make 1.58e-5 s, above the dust-dust limit.
  def.substeps = 4;
  def.inner_substeps = 2;
  check_refused(def, "integration.inner_substeps", "dust - dust contact", "at least 3");
  def.substeps = 0;
  def.inner_substeps = 0;
  def.force_strategy = ForceStrategy::colored;
  CHECK_THROWS_WITH(build_world(def), Catch::Contains("gather"));
}

TEST_CASE("multi-rate: momentum changes only by gravity (no walls, no damping)", "[multirate]") {
  // A cloud of grains and dust thrown at each other in free space: every contact impulse must
  // cancel between the two sides, including grain-dust contacts resolved on the dust's sub-steps.
  // Expected: P(t) - P(0) = M g t exactly (leapfrog velocities are half-step values, but gravity
  // is constant, so the half-step offset cancels in the difference). Tolerance: the rounding
  // bound of the velocity updates, 4 eps sum over kicks of m |v| (each kick rounds v to eps |v|
  // per component, twice); a contact impulse applied to one side only would be ~1e-6 N s/m.
  const test::ScopedThreads threads(1);
  const Scheme scheme = GENERATE(Scheme::nested, Scheme::one_level);
  INFO(scheme_name(scheme));
  WorldDef def = paper_materials_def(0.0, true, scheme);
  def.domain_min = {-0.05, -0.1};
  def.domain_max = {0.05, 0.05};
  World w = build_world(def);
  REQUIRE(w.rates.config.active);
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  for (int i = 0; i < 16; ++i)
    add_body(w, 0, -0.012 + (i % 4) * 0.0075, -0.012 + (i / 4) * 0.0075, unit(rng) * 3.0,
             0.4 * (unit(rng) - 0.5), 0.4 * (unit(rng) - 0.5), 20.0 * (unit(rng) - 0.5));
  for (int i = 0; i < 36; ++i)
    add_body(w, 1, -0.0155 + (i % 6) * 0.0062, -0.0155 + (i / 6) * 0.0062, 0.0,
             1.0 * (unit(rng) - 0.5), 1.0 * (unit(rng) - 0.5));
  const double px0 = total_momentum(w, 0), py0 = total_momentum(w, 1), mass = total_mass(w);
  double kicked_momentum = 0.0;  // sum over kicks of m |v| (N s/m)
  std::uint64_t touching_dust_grain = 0;
  for (int k = 0; k < 800; ++k) {
    step(w);
    for (std::size_t b = 0; b < w.bodies.size(); ++b)
      kicked_momentum += w.bodies.mass[b] * std::hypot(w.bodies.vx[b], w.bodies.vy[b]) *
                         (w.rates.config.template_fast[w.bodies.template_id[b]]
                              ? w.rates.config.substeps * w.rates.config.inner_substeps  // at most
                              : 1);
    for (std::size_t c = w.pairs.fast_pair_begin; c < w.pairs.pair_count(); ++c)
      touching_dust_grain +=
          w.pairs.normal_force[c] > 0.0 &&
          (w.rates.config.template_fast[w.bodies.template_id[w.pairs.body_a[c]]] !=
           w.rates.config.template_fast[w.bodies.template_id[w.pairs.body_b[c]]]);
  }
  REQUIRE(touching_dust_grain > 10);  // the test exercises cross-class contacts
  const double t = w.progress.time;
  const double tolerance = 4.0 * std::numeric_limits<double>::epsilon() * kicked_momentum;
  CHECK(std::abs(total_momentum(w, 0) - px0) < tolerance);
  CHECK(std::abs(total_momentum(w, 1) - py0 - mass * -9.81 * t) < tolerance);
}

TEST_CASE("multi-rate: each dust disk's travel margin comes from what can reach it, not the class",
          "[multirate]") {
  // RateClasses::State::body_margin after one step, in free space (no gravity, no contact
  // touching), worked out by hand: twice dt times the largest of the disk's own speed (every speed
  // here is constant, so the last step's velocity change is 0), its fast neighbours' bounds up to
  // two listed pairs away and twice a listed partner grain's speed. Pairs are listed within half
  // the skin per side (adaptive skin off), so the 0.2 mm gaps are listed and a 0.9 mm one is not.
  // A class-wide margin, set by the fastest disk (5 m/s here), would widen every disk's halo
  // and force frequent rebuilds. Tolerance: a few roundings of exact inputs.
  const test::ScopedThreads threads(1);
  WorldDef def = paper_materials_def(0.05, true);
  def.gravity = {0.0, 0.0};
  def.adaptive_skin_steps = 0;
  def.domain_min = {-0.05, -0.05};
  def.domain_max = {0.05, 0.05};
  World w = build_world(def);
  REQUIRE(w.rates.config.active);
  const double gap = 0.2e-3, d = 2.0 * kDustRadius;  // m
  // A grain moving along its long axis' normal at 0.5 m/s, a disk at rest 0.2 mm off its end.
  const std::uint32_t grain = add_body(w, 0, 0.03, 0.0, 0.0, 0.0, 0.5);
  const std::uint32_t beside_grain =
      add_body(w, 1, 0.03 + 1.28e-3 + 1.72e-3 + gap + kDustRadius, 0.0, 0.0);
  const std::uint32_t alone = add_body(w, 1, -0.03, 0.0, 0.0);
  const std::uint32_t fast = add_body(w, 1, -0.03, 0.03, 0.0, 5.0, 0.0);
  // A chain of three disks 0.2 mm apart; the last moves across the chain at 1 m/s.
  const std::uint32_t chain_end = add_body(w, 1, 0.0, 0.03, 0.0);
  const std::uint32_t chain_middle = add_body(w, 1, d + gap, 0.03, 0.0);
  const std::uint32_t chain_mover = add_body(w, 1, 2.0 * (d + gap), 0.03, 0.0, 0.0, 1.0);
  step(w);
  const double dt = w.settings.dt;
  const std::vector<double>& margin = w.rates.state.body_margin;
  REQUIRE(margin.size() == w.bodies.size());
  CHECK(w.bodies.vy[grain] == 0.5);  // nothing touched
  CHECK(margin[alone] == 0.0);
  CHECK(margin[fast] == Approx(2.0 * dt * 5.0).epsilon(1e-12));
  CHECK(margin[beside_grain] == Approx(2.0 * dt * 2.0 * 0.5).epsilon(1e-12));
  CHECK(margin[chain_mover] == Approx(2.0 * dt * 1.0).epsilon(1e-12));
  CHECK(margin[chain_middle] == Approx(2.0 * dt * 1.0).epsilon(1e-12));
  CHECK(margin[chain_end] == Approx(2.0 * dt * 1.0).epsilon(1e-12));  // two pairs away
  // The class-wide margin (RateClasses::State::fast_margin), set by the fastest fast body.
  CHECK(w.rates.state.fast_margin == Approx(2.0 * dt * 5.0).epsilon(1e-12));
  // The next build gives the resting disk only half the skin as halo.
  w.list_state.rebuild_needed = true;
  step(w);
  CHECK(w.pebbles.halo[w.bodies.first_pebble[alone]] == 0.5 * def.skin);
}

TEST_CASE("multi-rate: no touching pair is missing from the list at any sub-step", "[multirate]") {
  // Dust moves on the sub-steps, up to a step's travel beyond the positions the skin check saw;
  // the fast margin covers that (core/world.h, RateClasses). A dust disk at rest can be hit
  // and leave at the speed of the one that hit it, within the step, so the margin must come
  // from the fastest fast body, not from each body's own speed (which missed contacts in a
  // dense grain-and-dust pack: test_stability.cpp). Here a cloud of grains and dust at up to
  // 1.4 and 4.2 m/s collides in a box; before every sub-step's contacts every overlapping pebble
  // pair must be among those the sub-steps see: the slow pairs and the fast pairs. Zero
  // tolerance: one missing pair is a contact the engine did not see.
  // Nested sub-steps: checked before every coarse sub-step (the inner ones run inside
  // integrate_nested_sub_step); their pairs are a subset of the fast pairs listed.
  // The fast pairs are rebuilt alone where they alone need it (broadphase/fast_pairs.h).
  const test::ScopedThreads threads(1);
  const Scheme scheme = GENERATE(Scheme::one_level, Scheme::nested);
  const bool nested = scheme == Scheme::nested;
  WorldDef def = paper_materials_def(0.05, true, scheme);
  test::add_box(def, "wall", -0.03, -0.03, 0.03, 0.03);
  def.domain_min = {-0.04, -0.04};
  def.domain_max = {0.04, 0.04};
  World w = build_world(def);
  REQUIRE(w.rates.config.active);
  CHECK((w.rates.config.inner_substeps > 1) == nested);
  INFO(scheme_name(scheme));
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  for (int i = 0; i < 25; ++i)
    add_body(w, 0, -0.02 + (i % 5) * 0.01, -0.02 + (i / 5) * 0.01, unit(rng) * 3.0,
             2.0 * (unit(rng) - 0.5), 2.0 * (unit(rng) - 0.5), 20.0 * (unit(rng) - 0.5));
  // Four dust disks around the middle of each square of four grains (no initial overlap).
  for (int cell = 0; cell < 16; ++cell)
    for (int corner = 0; corner < 4; ++corner)
      add_body(w, 1, -0.015 + (cell % 4) * 0.01 + (corner % 2 ? 0.0015 : -0.0015),
               -0.015 + (cell / 4) * 0.01 + (corner / 2 ? 0.0015 : -0.0015), 0.0,
               6.0 * (unit(rng) - 0.5), 6.0 * (unit(rng) - 0.5));
  const Pebbles& p = w.pebbles;
  std::size_t missing = 0, touching = 0, misplaced = 0, excess_mismatches = 0;
  const int steps = 400;
  for (int k = 0; k < steps; ++k) {
    // One step by hand, as step() does it, with the check after every sub-step.
    if (pair_list_stale(w) && !rebuild_fast_pairs_and_lists(w)) rebuild_pair_list(w);
    if (!w.list_state.accumulation_ready) prepare_force_accumulation(w);
    // The rest of step() (engine/step.cpp), with the check before every sub-step's contacts.
    compute_contact_forces(w);
    // What the sub-steps see: the slow pairs (evaluated at the step's start, their bodies move
    // at most with the step) and the fast pairs (read before every sub-step).
    std::set<std::pair<std::uint32_t, std::uint32_t>> listed;
    std::vector<double> px, py;  // the pebbles where the sub-steps see them
    auto check_pairs = [&] {
      listed.clear();
      for (std::size_t c = 0; c < w.pairs.fast_pair_begin; ++c)
        listed.emplace(w.pairs.pebble_a[c], w.pairs.pebble_b[c]);
      for (const std::uint32_t c : w.rates.lists.active_fast_pairs)
        listed.emplace(w.pairs.pebble_a[c], w.pairs.pebble_b[c]);
      px = p.x;
      py = p.y;
      if (nested) {  // the coarse level's moving pebbles are placed in its compact copy
        const RateClasses::CoarseMotion& m = w.rates.lists.coarse_motion;
        const RateClasses::CoarseCopy& copy = w.rates.scratch.coarse_copy;
        for (std::size_t j = 0; j < m.pebble.size(); ++j) {
          px[m.pebble[j]] = copy.pebble_x[j];
          py[m.pebble[j]] = copy.pebble_y[j];
        }
      }
      for (std::uint32_t a = 0; a < p.size(); ++a)
        for (std::uint32_t b = a + 1; b < p.size(); ++b) {
          if (p.body[a] == p.body[b]) continue;
          const double reach = p.radius[a] + p.radius[b];
          if (std::pow(px[b] - px[a], 2) + std::pow(py[b] - py[a], 2) >= reach * reach) continue;
          ++touching;
          missing += listed.count({a, b}) == 0;
        }
    };
    kick_slow_partners(w);
    for (int sub = 0; sub < w.rates.config.substeps; ++sub) {
      check_pairs();
      if (nested) {
        compute_coarse_contact_forces(w);
        integrate_nested_sub_step(w, sub, compute_fine_contact_forces_in_team);
      } else {
        compute_fast_contact_forces(w);
        integrate_fast_bodies(w, sub);
      }
    }
    damp_slow_partners(w);
    integrate(w);
    // Every pebble at its body's pose, and the halo check over all of them: a pebble left
    // behind would be invisible to the broadphase. 1e-14 m: this file contracts a * b + c into
    // fused multiply-adds, the integrator does not (a few units in the last place of 0.04 m,
    // 7e-18 m each); a pebble one step behind is off by its travel, here above 1e-9 m.
    double excess = -std::numeric_limits<double>::infinity();
    for (std::uint32_t q = 0; q < p.size(); ++q) {
      const std::uint32_t body = p.body[q];
      const double c = w.bodies.cos_angle[body], s = w.bodies.sin_angle[body];
      misplaced +=
          std::abs(p.x[q] - (w.bodies.x[body] + c * p.offset_x[q] - s * p.offset_y[q])) > 1e-14 ||
          std::abs(p.y[q] - (w.bodies.y[body] + s * p.offset_x[q] + c * p.offset_y[q])) > 1e-14;
      const double dx = p.x[q] - p.x_at_build[q], dy = p.y[q] - p.y_at_build[q];
      excess = std::max(excess, std::sqrt(dx * dx + dy * dy) - p.halo[q]);
    }
    excess_mismatches += std::abs(excess - w.list_state.max_halo_excess) > 1e-14;
    w.progress.time += w.settings.dt;
    ++w.progress.step_count;
  }
  CHECK(misplaced == 0);
  CHECK(excess_mismatches == 0);
  INFO(touching << " touching pair-sub-steps, " << w.progress.rebuild_count << " rebuilds and "
                << w.stats.fast_rebuild_count << " of the fast pairs alone in " << steps
                << " steps, skin overruns " << w.conditions.skin_overruns);
  CHECK(touching > (nested ? 4000u : 10000u));  // 13 checks a step nested, 40 on one level
  CHECK(missing == 0);
  // Nor did a body outrun its halo, or a pair left out of a step's sub-steps touch at its end.
  CHECK(w.conditions.skin_overruns == 0);
  CHECK(w.stats.fast_rebuild_count > 0);
}

TEST_CASE("multi-rate: after bodies are removed or reordered the fast pairs wait for a full build",
          "[multirate]") {
  // Removing or reordering bodies renumbers the pebbles; the grid of the last full build names
  // them by their old numbers, so a rebuild of the fast pairs alone would search stale cells.
  // It must refuse until a full build has binned the pebbles again.
  const test::ScopedThreads threads(1);
  const bool reorder = GENERATE(false, true);
  INFO((reorder ? "reordered" : "one grain removed"));
  World w = grain_and_dust_box(true);
  advance(w, 200);
  REQUIRE(rebuild_fast_pairs_and_lists(w));  // allowed on the settling box
  if (reorder) {
    std::vector<std::uint32_t> reversed(w.bodies.size());
    for (std::size_t k = 0; k < reversed.size(); ++k)
      reversed[k] = static_cast<std::uint32_t>(reversed.size() - 1 - k);
    reorder_bodies(w, reversed);
  } else {
    std::vector<std::uint8_t> remove(w.bodies.size(), 0);
    remove[3] = 1;  // a grain
    remove_bodies(w, remove);
  }
  step(w);  // the list's colours and per-body lists redone for the new numbers
  CHECK_FALSE(rebuild_fast_pairs_and_lists(w));
  const std::uint64_t builds = w.progress.rebuild_count;
  w.list_state.rebuild_needed = true;
  step(w);  // a full build
  CHECK(w.progress.rebuild_count == builds + 1);
  CHECK(rebuild_fast_pairs_and_lists(w));
}

TEST_CASE("multi-rate: the fast pairs rebuilt alone are the pairs within reach, the rest kept",
          "[multirate]") {
  // After a rebuild of the fast pairs alone (broadphase/fast_pairs.h) the fast pebbles' build
  // positions are where they are now and every other pebble's where the last full build saw it,
  // so the block must hold exactly the pairs with a fast side whose build positions lie within
  // (radius + halo) + (radius + halo), and the wall pairs of a fast pebble within radius + halo
  // + half the skin of the wall's build position: an O(N^2) count over every pebble pair, with
  // no tolerance (the same comparisons). The slow pairs and their history stay as they were, and
  // a touching fast pair keeps its shear. The box's grains and dust settle under gravity, so the
  // dust's checks ask for most rebuilds.
  const test::ScopedThreads threads(GENERATE(1, 2));
  World w = grain_and_dust_box(true);
  const Pebbles& p = w.pebbles;
  const PairList& pl = w.pairs;
  auto is_fast = [&](std::uint32_t q) {
    return w.rates.config.template_fast[w.bodies.template_id[p.body[q]]] != 0;
  };
  int checked = 0;
  std::size_t carried_in_all = 0;
  for (int k = 0; k < 3000 && checked < 5; ++k) {
    if (!pair_list_stale(w)) {
      step(w);
      continue;
    }
    // The list before, for what a rebuild of the fast pairs must keep.
    const std::size_t slow = pl.fast_pair_begin, slow_walls = pl.fast_wall_begin;
    const std::vector<std::uint32_t> slow_a(pl.pebble_a.begin(), pl.pebble_a.begin() + slow),
        slow_b(pl.pebble_b.begin(), pl.pebble_b.begin() + slow),
        slow_wall_pebble(pl.wall_pebble.begin(), pl.wall_pebble.begin() + slow_walls);
    const std::vector<double> slow_shear(pl.shear.begin(), pl.shear.begin() + slow);
    std::vector<std::pair<std::pair<std::uint32_t, std::uint32_t>, double>> old_shear;
    for (std::size_t c = slow; c < pl.pair_count(); ++c)
      if (pl.shear[c] != 0.0) old_shear.push_back({{pl.pebble_a[c], pl.pebble_b[c]}, pl.shear[c]});
    if (!rebuild_fast_pairs_and_lists(w)) {
      step(w);  // a full rebuild
      continue;
    }
    ++checked;
    INFO("fast pairs' rebuild " << checked << ", step " << k);
    // The slow pairs and their history as they were.
    REQUIRE(pl.fast_pair_begin == slow);
    REQUIRE(pl.fast_wall_begin == slow_walls);
    CHECK(std::equal(slow_a.begin(), slow_a.end(), pl.pebble_a.begin()));
    CHECK(std::equal(slow_b.begin(), slow_b.end(), pl.pebble_b.begin()));
    CHECK(std::equal(slow_shear.begin(), slow_shear.end(), pl.shear.begin()));
    CHECK(std::equal(slow_wall_pebble.begin(), slow_wall_pebble.end(), pl.wall_pebble.begin()));
    // The fast block against the reference.
    std::set<std::pair<std::uint32_t, std::uint32_t>> reference, block;
    for (std::uint32_t a = 0; a < p.size(); ++a)
      for (std::uint32_t b = a + 1; b < p.size(); ++b) {
        if (p.body[a] == p.body[b] || !(is_fast(a) || is_fast(b))) continue;
        const double dx = p.x_at_build[b] - p.x_at_build[a], dy = p.y_at_build[b] - p.y_at_build[a];
        const double reach = (p.radius[a] + p.halo[a]) + (p.radius[b] + p.halo[b]);
        if (dx * dx + dy * dy < reach * reach) reference.emplace(a, b);
      }
    for (std::size_t c = slow; c < pl.pair_count(); ++c) {
      CHECK(pl.pebble_a[c] < pl.pebble_b[c]);
      block.emplace(pl.pebble_a[c], pl.pebble_b[c]);
    }
    CHECK(block.size() == pl.pair_count() - slow);  // no pair twice
    CHECK(block == reference);
    std::set<std::pair<std::uint32_t, std::uint16_t>> wall_reference, wall_block;
    const Walls& walls = w.walls;
    for (std::uint32_t q = 0; q < p.size(); ++q) {
      if (!is_fast(q)) continue;
      for (std::uint16_t wall = 0; wall < walls.size(); ++wall) {
        double t;
        const double d2 = distance_squared_to_segment(
            p.x_at_build[q], p.y_at_build[q], walls.x0_at_build[wall], walls.y0_at_build[wall],
            walls.x1_at_build[wall], walls.y1_at_build[wall], t);
        const double reach = p.radius[q] + p.halo[q] + 0.5 * w.settings.skin;
        if (d2 < reach * reach) wall_reference.emplace(q, wall);
      }
    }
    for (std::size_t c = slow_walls; c < pl.wall_pair_count(); ++c)
      wall_block.emplace(pl.wall_pebble[c], pl.wall_index[c]);
    CHECK(wall_block == wall_reference);
    // Every touching fast pair that is still listed kept its shear; the others start from none.
    std::size_t carried = 0;  // here
    for (const auto& [pair, shear] : old_shear) {
      const long c = test::find_pair(w, pair.first, pair.second);
      if (c < 0) continue;
      ++carried;
      CHECK(pl.shear[static_cast<std::size_t>(c)] == shear);
    }
    carried_in_all += carried;
    std::size_t with_shear = 0;
    for (std::size_t c = slow; c < pl.pair_count(); ++c)
      with_shear += pl.shear[c] != 0.0;
    CHECK(with_shear == carried);
    step(w);
  }
  CHECK(checked == 5);
  CHECK(carried_in_all > 0);
}

TEST_CASE("multi-rate: dust squeezed out within a step meets a grain within that step",
          "[multirate]") {
  // Everything at rest: a dust disk pressed 0.1 mm into a grain (29 N/m) and a second grain
  // 0.05 mm above the disk. Within the first step the disk leaves at about 2.8 m/s (0.1 mm x
  // sqrt(k / m)) and covers the gap in about 6 of the 20 sub-steps: the upper grain must move
  // within that step, as it does in the single-rate run. Gravity and damping off: the
  // single-rate run is the reference, with one global step equal to the sub-step.
  // Nested, the disk touches grains only: it is coarse, and the step is that of one level of 13
  // sub-steps.
  const test::ScopedThreads threads(1);
  const Scheme scheme = GENERATE(Scheme::one_level, Scheme::nested);
  auto run = [scheme](bool multi_rate, std::uint64_t steps, std::optional<double> step_time) {
    WorldDef def = paper_materials_def(0.0, multi_rate, scheme);
    def.gravity = {0.0, 0.0};
    def.time_step = step_time;
    def.domain_min = {-0.02, -0.02};
    def.domain_max = {0.02, 0.02};
    World w = build_world(def);
    const double dust_y = 2e-3 + kDustRadius - 0.1e-3;  // 0.1 mm into the lower grain
    add_body(w, 0, 0.0, 0.0, 0.0);                      // the lower grain, flat
    add_body(w, 1, 0.0, dust_y, 0.0);
    add_body(w, 0, 0.0, dust_y + kDustRadius + 0.05e-3 + 2e-3, 0.0);  // 0.05 mm above the disk
    advance(w, steps);
    return w;
  };
  const World multi = run(true, 1, {});
  REQUIRE(multi.rates.config.active);
  INFO("sub-steps " << multi.rates.config.substeps << ", " << scheme_name(scheme));
  CHECK(multi.conditions.skin_overruns == 0);
  const World single = run(false, static_cast<std::uint64_t>(multi.rates.config.substeps),
                           multi.settings.dt / multi.rates.config.substeps);
  // The upper grain was pushed within the step. Its speed against the single-rate run's: the
  // grains touch nothing slow here, so their partner sub-steps are the single-rate steps and the
  // speeds agree to rounding; 5 % leaves room for the order of the sums, and fails by far if
  // the contact is missed (the upper grain stays at rest, the disk leaves upward at 2.7 m/s).
  // The multi-rate grains' end velocities: a partner's mean over a step in which it was pushed
  // is another number.
  REQUIRE(single.bodies.vy[2] > 0.0);
  CHECK(end_velocity(multi, 2, 1) == Approx(single.bodies.vy[2]).epsilon(0.05));
  CHECK(end_velocity(multi, 1, 1) == Approx(single.bodies.vy[1]).epsilon(0.05));
  // Momentum: no gravity, no walls, so it stays zero (to rounding of the 29 N/m forces).
  double momentum = 0.0;
  for (std::size_t k = 0; k < 3; ++k)
    momentum += multi.bodies.mass[k] * end_velocity(multi, k, 1);
  CHECK(std::abs(momentum) < 1e-12);
}

TEST_CASE("multi-rate: a grain-and-dust pack converges to the single-rate run as the step shrinks",
          "[multirate]") {
  // The box settles for 0.4 s under the single-rate reference, so that every run starts from a
  // state of the reference physics: the grains rest on each other and on the walls while the
  // dust still rattles in the pores. From it the run goes on for 0.01 s with the same dust
  // sub-step h = 3.2e-6 s (0.25 x the dust limit) and a grain step of 40 h (the default: 0.5 x
  // the grain limit), 20 h, 10 h, 5 h, 2 h and h (one sub-step) against one global step h. The
  // multi-rate error comes from holding the grains' own contacts over their step, so it must
  // shrink with the grain step. Tolerances: the floor force (mean over the 0.01 s) within 1 % of
  // the reference at the default step (it carries the weight; 0.2 % measured, 0.4-0.5 % from
  // packs settled for 0.5-0.8 s); the dust's kinetic energy, the rattling itself and chaotic in
  // detail, within 30 % (0.03 % measured; 17 % in the sanitizer build, whose rounding settles
  // another pack). The grain positions are compared 1 ms in (8 grain steps at the default): the
  // largest centroid difference is of first order in the grain step (fitted order within
  // 0.8-1.3), below 1 % of the default step's at one sub-step (rounding: the scheme is then the
  // single-rate step), and below 5 micrometres at the default step. Measured: 0.152, 0.082,
  // 0.037, 0.018, 0.0037, 0.0002 um, order 1.22 over the first five. At 10 ms the comparison
  // would measure the pack's chaos more than the step: stick-slip flips of contacts near the
  // Coulomb limit make the differences saturate (one pack: order 0.46 with 1.3 um left at one
  // sub-step), hence 1 ms. A pack settled multi-rate is another matter: its floor
  // force sits 1-3 % off the single-rate settle's (bench/RESULTS.md, section 5).
  const test::ScopedThreads threads(1);
  World settled = grain_and_dust_box(false);
  run_for(settled, 0.4);
  const double h = settled.settings.dt / settled.rates.config.substeps;
  auto from_settled = [&](World w) {
    w.bodies = settled.bodies;
    w.pebbles = settled.pebbles;
    w.pairs = settled.pairs;  // the rebuild carries the contact history over
    w.progress.time = settled.progress.time;
    w.list_state.rebuild_needed = true;
    return w;
  };
  struct Result {
    World world;
    double floor_force = 0.0, dust_energy = 0.0;
    std::vector<double> early_x, early_y;  // m, body centroids 1 ms in
  };
  auto run = [&](World w) {
    Result r{std::move(w), 0.0, 0.0, {}, {}};
    const auto steps = static_cast<std::uint64_t>(std::llround(0.01 / r.world.settings.dt));
    const auto early = static_cast<std::uint64_t>(std::llround(0.001 / r.world.settings.dt));
    for (std::uint64_t k = 0; k < steps; ++k) {
      step(r.world);
      r.floor_force -= r.world.walls.force_y[0];  // the floor is wall 0; it is pushed down
      if (k + 1 == early) {
        r.early_x = r.world.bodies.x;
        r.early_y = r.world.bodies.y;
      }
    }
    r.floor_force /= static_cast<double>(steps);
    for (std::size_t b = 0; b < r.world.bodies.size(); ++b)
      if (r.world.bodies.template_id[b] == 1)
        r.dust_energy += 0.5 * r.world.bodies.mass[b] *
                         (std::pow(r.world.bodies.vx[b], 2) + std::pow(r.world.bodies.vy[b], 2));
    return r;
  };
  const Result reference = run(from_settled(grain_and_dust_box(false, 0.05, h)));
  REQUIRE_FALSE(reference.world.rates.config.active);
  auto grain_error = [&](const Result& r) {
    double worst = 0.0;
    for (std::size_t b = 0; b < r.world.bodies.size(); ++b)
      if (r.world.bodies.template_id[b] == 0)
        worst = std::max(worst, std::hypot(r.early_x[b] - reference.early_x[b],
                                           r.early_y[b] - reference.early_y[b]));
    return worst;
  };
  std::vector<double> errors;
  const std::vector<int> substep_counts = {40, 20, 10, 5, 2, 1};
  for (const int substeps : substep_counts) {
    const Result r = run(
        from_settled(grain_and_dust_box(true, 0.05, substeps * h, substeps, Scheme::one_level)));
    REQUIRE(r.world.rates.config.substeps == substeps);
    errors.push_back(grain_error(r));
    INFO(substeps << " sub-steps: grain error " << errors.back() * 1e6 << " um, floor "
                  << r.floor_force << " (reference " << reference.floor_force << "), dust KE "
                  << r.dust_energy << " (reference " << reference.dust_energy << ")");
    CHECK(r.world.conditions.skin_overruns == 0);
    if (substeps == 40) {
      CHECK(r.floor_force == Approx(reference.floor_force).epsilon(0.01));
      CHECK(r.dust_energy == Approx(reference.dust_energy).epsilon(0.3));
      CHECK(errors.back() < 5e-6);
    }
  }
  {
    // Nested sub-steps at the default grain step 40 h: 13 coarse sub-steps of 3.08 h for the
    // dust on grains, 4 inner ones of 0.77 h for the dust against dust and walls. The same
    // tolerances as one level at 40 h.
    const Result r = run(from_settled(grain_and_dust_box(true, 0.05, 40 * h)));
    REQUIRE(r.world.rates.config.inner_substeps > 1);
    const double error = grain_error(r);
    INFO("nested " << r.world.rates.config.substeps << " x " << r.world.rates.config.inner_substeps
                   << ": grain error " << error * 1e6 << " um, floor " << r.floor_force
                   << " (reference " << reference.floor_force << "), dust KE " << r.dust_energy
                   << " (reference " << reference.dust_energy << ")");
    CHECK(r.world.conditions.skin_overruns == 0);
    CHECK(r.floor_force == Approx(reference.floor_force).epsilon(0.01));
    CHECK(r.dust_energy == Approx(reference.dust_energy).epsilon(0.3));
    CHECK(error < 5e-6);
  }
  // First order in the grain step: the least-squares slope of log(error) against log(N). One
  // sub-step is the single-rate scheme itself; what is left there is rounding, amplified by the
  // stick-slip of the friction (the lists are rebuilt at other steps, so sums run in another
  // order). The pairwise ratios scatter, so the test fits every count whose error stands above
  // three times the one-sub-step error (at least three of them: a floor would flatten the fit).
  // That floor is rounding (0.0002 um) because the partners' slow kick is deferred to the first
  // move (engine/integrate.cpp, start_partner_step): given before the first sub-step's
  // contacts, which would read the kicked velocity, it would make one sub-step differ from the
  // single-rate step.
  double sx = 0.0, sy = 0.0, sxx = 0.0, sxy = 0.0;
  double count = 0.0;
  for (std::size_t k = 0; k + 1 < errors.size(); ++k) {
    if (errors[k] < 3.0 * errors.back()) continue;
    count += 1.0;
    const double x = std::log(substep_counts[k]), y = std::log(errors[k]);
    sx += x;
    sy += y;
    sxx += x * x;
    sxy += x * y;
  }
  const double order = (count * sxy - sx * sy) / (count * sxx - sx * sx);
  INFO("grain errors (um) at 40, 20, 10, 5, 2, 1 sub-steps: "
       << errors[0] * 1e6 << ", " << errors[1] * 1e6 << ", " << errors[2] * 1e6 << ", "
       << errors[3] * 1e6 << ", " << errors[4] * 1e6 << ", " << errors[5] * 1e6 << "; order "
       << order << " over " << count << " counts");
  REQUIRE(count >= 3.0);
  CHECK(order > 0.8);
  CHECK(order < 1.3);
  CHECK(errors[5] < 0.01 * errors[0]);
}

TEST_CASE("multi-rate: a dust disk bouncing on a wall and on a resting grain keeps its restitution",
          "[multirate]") {
  // Local damping 0.05 sets the restitution (PFC: e = 0.9512 for an undamped-spring impact,
  // test_verification checks that); here only the multi-rate run against the single-rate one:
  // rebound speed / impact speed within 0.5 % of each other. Gravity off, so the speeds before
  // and after the contact are constant and read exactly.
  //
  // Nested sub-steps: on the wall the disk is on the inner level (a dust-wall contact), at 0.19 of
  // that contact's limit, and must give the single-rate restitution within the same 0.5 %. On a
  // grain it is on the coarse level: the dust-grain contact is resolved at the coarse sub-step,
  // 0.23 of its own limit (as every grain contact is at 0.25 of its own), so its restitution is
  // that of a single-rate run at that step (within 0.5 %), and differs from the single-rate run
  // at the dust's step by that contact's time resolution: measured 0.9072 against 0.9142
  // (-0.77 %; the one-level scheme 0.9127); 1 % is allowed for it.
  //
  // The reference is single rate at 0.25 of the dust's limit. At fast_safety_factor 0.5 (a
  // case's choice; bench/RESULTS.md, section 5, measures it on paper_clump) this
  // scene takes 7 x 3 sub-steps, the wall contact at 0.38 of its limit (the inner level: the
  // restitution of a single-rate run at the inner step, within 0.5 %, and of the reference, within
  // 0.5 %), the grain contact at 0.46 of its own, where a single-rate run at that step is refused
  // (above the dust-dust limit). On the grain the restitution then comes out 1.55 % above the
  // reference (0.9284 against 0.9142; 2 % allowed), the one level's on the wall 0.86 % below (1 %).
  const double fast_factor = GENERATE(0.25, 0.5);
  INFO("fast_safety_factor " << fast_factor);
  const test::ScopedThreads threads(1);
  auto bounce = [fast_factor](bool multi_rate, bool on_grain, Scheme scheme = Scheme::nested,
                              std::optional<double> time_step = {}) {
    WorldDef def = paper_materials_def(0.05, multi_rate, scheme);
    def.fast_safety_factor = fast_factor;
    def.time_step = time_step;
    def.gravity = {0.0, 0.0};
    def.walls.push_back(test::wall("floor", "wall", -0.02, 0.0, 0.02, 0.0));
    def.domain_min = {-0.03, -0.01};
    def.domain_max = {0.03, 0.03};
    World w = build_world(def);
    double target = 0.0;  // top of what the dust lands on
    if (on_grain) {
      // A grain lying on the floor, flat (its 2 mm pebble's bottom at y = 0, pressed in by its
      // weight is not needed: gravity is off, so it rests exactly touching).
      add_body(w, 0, 0.0, 2e-3, 0.0);
      target = 4e-3;
    }
    const double impact_speed = 0.5;
    add_body(w, 1, 0.0, target + kDustRadius + 1e-3, 0.0, 0.0, -impact_speed);
    const std::uint32_t dust = static_cast<std::uint32_t>(w.bodies.size() - 1);
    for (int k = 0; k < 200000 &&
                    !(w.bodies.vy[dust] > 0 && w.pebbles.y[dust] > target + kDustRadius + 0.5e-3);
         ++k)
      step(w);
    return w.bodies.vy[dust] / impact_speed;
  };
  WorldDef nested_def = paper_materials_def(0.05, true);
  nested_def.fast_safety_factor = fast_factor;
  const World nested_world = build_world(nested_def);
  REQUIRE(nested_world.rates.config.inner_substeps > 1);
  const double coarse_step = nested_world.settings.dt / nested_world.rates.config.substeps;
  const double inner_step = coarse_step / nested_world.rates.config.inner_substeps;
  for (const bool on_grain : {false, true}) {
    // The reference: single rate at 0.25 of the dust's limit, the finest the cases ran at.
    const double e_single =
        bounce(false, on_grain, Scheme::nested, 0.25 * nested_world.rates.config.fast_critical_dt);
    const double e_one_level = bounce(true, on_grain, Scheme::one_level);
    const double e_nested = bounce(true, on_grain, Scheme::nested);
    // A single-rate run at the coarse sub-step, where it is below the global limit.
    const bool coarse_allowed = coarse_step < nested_world.scene.critical_dt;
    const double e_single_coarse =
        coarse_allowed ? bounce(false, on_grain, Scheme::nested, coarse_step) : 0.0;
    const double e_single_inner = bounce(false, on_grain, Scheme::nested, inner_step);
    INFO((on_grain ? "on a grain" : "on the wall")
         << ": e single " << e_single << ", one level " << e_one_level << ", nested " << e_nested
         << ", single at the coarse sub-step " << e_single_coarse << ", at the inner one "
         << e_single_inner << "; " << nested_world.rates.config.substeps << " x "
         << nested_world.rates.config.inner_substeps);
    CHECK(e_single > 0.5);
    CHECK(e_one_level == Approx(e_single).epsilon(fast_factor > 0.25 ? 0.01 : 0.005));
    if (on_grain) {
      if (coarse_allowed) CHECK(e_nested == Approx(e_single_coarse).epsilon(0.005));
      CHECK(e_nested == Approx(e_single).epsilon(fast_factor > 0.25 ? 0.02 : 0.01));
    } else {
      CHECK(e_nested == Approx(e_single_inner).epsilon(0.005));
      CHECK(e_nested == Approx(e_single).epsilon(0.005));
    }
  }
}

TEST_CASE("multi-rate: a grain resting on dust comes to rest, though its kick swings it",
          "[multirate]") {
  // A grain lies on two dust disks on the floor. The dust contacts are fast (sub-stepped), the
  // grain's only slow force is gravity, kicked once per step: within each step its velocity
  // swings by g dt while its position comes back, so at rest it ends every step at +g dt / 2
  // (0.6 mm/s at the default step), halving with the step. Its mean velocity over the step,
  // (x_end - x_start) / dt, is what its local damping, its slow contacts and kinetic_energy()
  // use, and what the body arrays hold between steps (the swing waits apart). With the
  // end-of-step velocity in the damping's sign the grain keeps bouncing on the dust at 0.3-0.8
  // mm/s (0.15 um) after 0.2 s under damping 0.7, at the default and at half the step, where the
  // single-rate run is at rest to 1e-14 m/s. Tolerances: the end-of-step speed within 0.3-0.7
  // g dt and halving (20 %) with the step (measured 0.49 and 0.48 g dt); the mean speed below
  // 1e-3 g dt (measured ~1e-4); the measured kinetic energy of the grain below 1e-4 of what the
  // end-of-step velocity gives.
  // Nested, the two disks touch the floor: they and the grain are on the inner level.
  const test::ScopedThreads threads(1);
  const Scheme scheme = GENERATE(Scheme::nested, Scheme::one_level);
  INFO(scheme_name(scheme));
  auto settle = [scheme](double step_scale) {
    WorldDef def = paper_materials_def(0.7, true, scheme);
    def.walls.push_back(test::wall("floor", "wall", -0.02, 0.0, 0.02, 0.0));
    def.domain_min = {-0.03, -0.01};
    def.domain_max = {0.03, 0.03};
    World w = build_world(def);
    if (step_scale != 1.0) {  // the same dust sub-step, a smaller grain step
      w.settings.dt *= step_scale;
      w.rates.config.substeps = static_cast<int>(std::lround(w.rates.config.substeps * step_scale));
    }
    add_body(w, 0, 0.0, 2 * kDustRadius + 1.72e-3, 0.0);  // side pebbles on the dust
    add_body(w, 1, -1.28e-3, kDustRadius, 0.0);
    add_body(w, 1, 1.28e-3, kDustRadius, 0.0);
    run_for(w, 0.2);
    return w;
  };
  const World w = settle(1.0);
  REQUIRE(w.rates.config.active);
  REQUIRE(w.rates.lists.partner_bodies.size() == 1);
  const double g_dt = 9.81 * w.settings.dt;
  const double end_speed = std::hypot(end_velocity(w, 0, 0), end_velocity(w, 0, 1));
  const double end_energy = 0.5 * w.bodies.mass[0] * end_speed * end_speed;
  const double mean_speed = std::hypot(w.bodies.vx[0], w.bodies.vy[0]);
  // The dust's own energy, then the grain's as kinetic_energy() counts it.
  double dust_energy = 0.0;
  for (std::size_t b = 1; b < 3; ++b)
    dust_energy += 0.5 * w.bodies.mass[b] *
                   (w.bodies.vx[b] * w.bodies.vx[b] + w.bodies.vy[b] * w.bodies.vy[b]);
  const double measured_grain_energy = kinetic_energy(w).translational - dust_energy;
  const World half = settle(0.5);
  const double half_end_speed = std::hypot(end_velocity(half, 0, 0), end_velocity(half, 0, 1));
  INFO("end-of-step speed " << end_speed << " m/s (g dt " << g_dt << "), at half the step "
                            << half_end_speed << "; mean over the step " << mean_speed
                            << "; grain energy measured " << measured_grain_energy
                            << " J/m, from the end-of-step velocity " << end_energy);
  CHECK(end_speed > 0.3 * g_dt);
  CHECK(end_speed < 0.7 * g_dt);
  CHECK(half_end_speed == Approx(0.5 * end_speed).epsilon(0.2));
  CHECK(mean_speed < 1e-3 * g_dt);
  CHECK(std::abs(measured_grain_energy) < 1e-4 * end_energy);
}

TEST_CASE("multi-rate: bit-identical at 1 and 2 threads", "[multirate][determinism]") {
  // This box's fast set is below kParallelMinimum: its sub-steps run without a team and the
  // slow step's stages with one (the next test runs the sub-steps in a team).
  const Scheme scheme = GENERATE(Scheme::nested, Scheme::one_level);
  auto run = [scheme](int thread_count) {
    const test::ScopedThreads threads(thread_count);
    World w = grain_and_dust_box(true, 0.05, {}, 0, scheme);
    run_for(w, 0.03);
    return state_hash(w);
  };
  INFO(scheme_name(scheme));
  CHECK(run(1) == run(2));
}

// A box 168 mm x 128 mm: 300 grains on an 8 mm lattice and 900 dust disks in its gaps (beside,
// above and diagonal to each grain, 0.75-2.4 mm clear), with small random velocities. Its fast
// set (the dust and the grains it touches, with their pairs) is above kParallelMinimum, so the
// sub-steps run in a thread team at two threads; grain_and_dust_box's is below it.
World large_grain_and_dust_box(Scheme scheme) {
  WorldDef def = paper_materials_def(0.05, true, scheme);
  test::add_box(def, "wall", 0.0, 0.0, 0.168, 0.128);
  def.domain_min = {-0.01, -0.01};
  def.domain_max = {0.178, 0.138};
  World w = build_world(def);
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  for (int row = 0; row < 15; ++row)
    for (int col = 0; col < 20; ++col) {
      const double x = 0.008 + col * 0.008, y = 0.006 + row * 0.008;
      add_body(w, 0, x, y, 0.3 * (unit(rng) - 0.5), 0.1 * (unit(rng) - 0.5),
               0.1 * (unit(rng) - 0.5));
      for (const auto& [dx, dy] : {std::pair{0.004, 0.0}, {0.0, 0.004}, {0.004, 0.004}})
        add_body(w, 1, x + dx, y + dy, 0.0, 0.5 * (unit(rng) - 0.5), 0.5 * (unit(rng) - 0.5));
    }
  return w;
}

TEST_CASE("multi-rate: the sub-steps' thread team gives the bits of one thread", "[multirate]") {
  // The team path (engine/step.cpp: the spinning barrier, the orphaned loops, the inner level
  // in the team) only runs above kParallelMinimum.
  const Scheme scheme = GENERATE(Scheme::nested, Scheme::one_level);
  INFO(scheme_name(scheme));
  struct Outcome {
    std::uint64_t hash = 0;
    std::uint64_t skin_overruns = 0;
    std::size_t team_work = 0;
    std::uint64_t fast_rebuilds = 0;  // of the fast pairs alone (broadphase/fast_pairs.h)
  };
  // shares: the threads' fixed work shares (TeamBalance), which split the coarse level's
  // contacts and moves and the slow step's stages; empty, the measured ones.
  auto run = [scheme](int thread_count, const std::vector<double>& shares) {
    const test::ScopedThreads threads(thread_count);
    World w = large_grain_and_dust_box(scheme);
    if (!shares.empty()) w.balance.set_shares(shares);
    advance(w, 150);
    Outcome out;
    out.fast_rebuilds = w.stats.fast_rebuild_count;
    out.team_work =
        w.rates.lists.active_fast_pairs.size() + w.rates.lists.fast_gather_bodies.size();
    // Every pebble beyond its halo before each of 30 steps: a step that does not rebuild the
    // list first (the one after an overrun does) counts one overrun at the fast set's check.
    const std::uint64_t before = w.conditions.skin_overruns;
    for (int k = 0; k < 30; ++k) {
      std::fill(w.pebbles.halo.begin(), w.pebbles.halo.end(), 0.0);
      step(w);
    }
    out.skin_overruns = w.conditions.skin_overruns - before;
    out.hash = state_hash(w);
    return out;
  };
  const Outcome one = run(1, {});
  INFO("fast-set work " << one.team_work << ", overruns " << one.skin_overruns << ", "
                        << one.fast_rebuilds << " rebuilds of the fast pairs alone");
  CHECK(one.team_work > static_cast<std::size_t>(kParallelMinimum));
  CHECK(one.fast_rebuilds > 0);
  // One pass of the fast set's check saw pebbles beyond their halos; the selection's end-of-step
  // check of left-out pairs may add its own.
  CHECK(one.skin_overruns >= 1);
  const Outcome two = run(2, {});
  CHECK(two.hash == one.hash);
  CHECK(two.skin_overruns == one.skin_overruns);
  const Outcome uneven = run(2, {0.23, 0.77});
  CHECK(uneven.hash == one.hash);
  CHECK(uneven.skin_overruns == one.skin_overruns);
}

TEST_CASE("multi-rate: nested sub-steps check every body of the fast set for a skin overrun",
          "[multirate]") {
  // The last moves check each body's pebbles against their halos as they place them (the
  // coarse level's slots and the inner level's). One pebble of one body of each kind gets a zero
  // halo after a step; the next step (whose start sees no excess, so does not rebuild) must count
  // one overrun, and none without the zero halo. A check that skipped a kind would miss it.
  const test::ScopedThreads threads(GENERATE(1, 2));
  World base = large_grain_and_dust_box(Scheme::nested);
  advance(base, 40);
  const RateClasses& rc = base.rates;
  REQUIRE(rc.config.inner_substeps > 1);
  const std::uint64_t quiet_before = base.conditions.skin_overruns;
  {
    World quiet = base;
    step(quiet);
    REQUIRE(quiet.conditions.skin_overruns == quiet_before);
  }
  // One body of each kind: a coarse fast body, a coarse partner, an inner fast body, an inner
  // partner (the kick-only coarse slots are the inner partners).
  const RateClasses::CoarseMotion& m = rc.lists.coarse_motion;
  std::vector<std::pair<const char*, std::uint32_t>> picks;
  auto pick_coarse = [&](bool partner, const char* what) {
    for (std::size_t i = 0; i < m.size(); ++i)
      if ((m.partner[i] != RateClasses::kNotPartner) == partner) {
        picks.push_back({what, m.body[i]});
        return;
      }
  };
  auto pick_fine = [&](bool partner, const char* what) {
    for (std::size_t i = 0; i < rc.lists.fine_slot_body.size(); ++i)
      if ((rc.lists.fine_slot_partner[i] != RateClasses::kNotPartner) == partner) {
        picks.push_back({what, rc.lists.fine_slot_body[i]});
        return;
      }
  };
  pick_coarse(false, "coarse fast body");
  pick_coarse(true, "coarse partner");
  pick_fine(false, "inner fast body");
  pick_fine(true, "inner partner");
  REQUIRE(picks.size() == 4);
  for (const auto& [what, body] : picks) {
    INFO(what << " " << body);
    World w = base;
    // Its last pebble: a grain's end pebble moves with its turn as well.
    const std::uint32_t q = w.bodies.first_pebble[body] + w.bodies.pebble_count[body] - 1;
    w.pebbles.halo[q] = 0.0;
    step(w);
    CHECK(w.conditions.skin_overruns == quiet_before + 1);
  }
}

TEST_CASE("multi-rate: dust that speeds up between list builds takes the inner level at once",
          "[multirate]") {
  // A dust disk 0.1 mm off a grain's end (their pair listed, of the coarse kind) is on the coarse
  // level. Given a speed above the fast-mover threshold (an eighth of its radius per coarse
  // sub-step) between two steps, as dust squeezed out of a closing pore gets within a step, it
  // must be on the inner level for the next step, before any list build: the re-levelling at
  // the step's start (mark_new_fast_movers). Without it the disk would stay coarse up to the
  // next build, and the kinematic check would count its fast sub-steps (the reduced clump silo:
  // 5 warnings a run at fast_safety_factor 0.25 and 124 at 0.5 without it, 0 and 24 with it).
  const test::ScopedThreads threads(1);
  WorldDef def = paper_materials_def(0.0, true);
  def.gravity = {0.0, 0.0};
  def.domain_min = {-0.02, -0.02};
  def.domain_max = {0.02, 0.02};
  World w = build_world(def);
  REQUIRE(w.rates.config.inner_substeps > 1);
  add_body(w, 0, 0.0, 0.0, 0.0);
  const std::uint32_t dust = add_body(w, 1, 3.0e-3 + kDustRadius + 0.1e-3, 0.0, 0.0);
  auto on_level = [&](const std::vector<std::uint32_t>& bodies) {
    return std::find(bodies.begin(), bodies.end(), dust) != bodies.end();
  };
  for (int k = 0; k < 3; ++k)
    step(w);
  REQUIRE(on_level(w.rates.lists.coarse_fast_bodies));
  REQUIRE_FALSE(on_level(w.rates.lists.fine_bodies));
  const double threshold =
      0.125 * w.rates.config.fast_min_radius / (w.settings.dt / w.rates.config.substeps);  // m/s
  w.bodies.vx[dust] = 1.5 * threshold;  // away from the grain
  const std::uint64_t builds = w.progress.rebuild_count, fast_builds = w.stats.fast_rebuild_count;
  step(w);
  INFO("threshold " << threshold << " m/s, list builds " << builds << " -> "
                    << w.progress.rebuild_count << ", of the fast pairs alone " << fast_builds
                    << " -> " << w.stats.fast_rebuild_count);
  // No build of either kind on the way (each marks the fast movers): the re-levelling did it.
  CHECK(w.progress.rebuild_count == builds);
  CHECK(w.stats.fast_rebuild_count == fast_builds);
  CHECK(w.rates.state.fine_by_speed[dust] == 1);
  CHECK(on_level(w.rates.lists.fine_bodies));
  CHECK_FALSE(on_level(w.rates.lists.coarse_fast_bodies));
  // Below the threshold nothing is marked: a disk at rest beside it stays coarse.
  const std::uint32_t slow_dust = add_body(w, 1, -(3.0e-3 + kDustRadius + 0.1e-3), 0.0, 0.0);
  for (int k = 0; k < 3; ++k)
    step(w);
  CHECK(std::find(w.rates.lists.coarse_fast_bodies.begin(), w.rates.lists.coarse_fast_bodies.end(),
                  slow_dust) != w.rates.lists.coarse_fast_bodies.end());
}

TEST_CASE("multi-rate: a coarse-kind pair of two fast bodies on different levels", "[multirate]") {
  // Two dust sizes, both fast: 0.1 mm against 0.1 mm (and 0.1 against 0.5) needs the inner
  // sub-step, 0.5 against 0.5 only the coarse one. Disk B1 (0.5 mm) touches a small disk, so it
  // is on the inner level; B2 (0.5 mm) touches only B1. Their pair is of a coarse kind between
  // an inner-level body and a coarse-level one: each level's gather must find both sides among
  // its own slots, and no contact impulse may go astray (momentum, no gravity, no damping).
  const test::ScopedThreads threads(1);
  WorldDef def = paper_materials_def(0.0, true);
  def.templates.push_back(test::disk_template("coarse dust", "dust", 0.5e-3, "dust"));
  def.templates[1].pebbles[0].radius = 0.1e-3;  // the small dust
  def.gravity = {0.0, 0.0};
  def.domain_min = {-0.02, -0.02};
  def.domain_max = {0.02, 0.02};
  World w = build_world(def);
  REQUIRE(w.rates.config.active);
  REQUIRE(w.rates.config.inner_substeps > 1);
  const std::size_t kinds = w.templates.size();
  REQUIRE(w.rates.config.template_fast[1] != 0);
  REQUIRE(w.rates.config.template_fast[2] != 0);
  REQUIRE(w.rates.config.fine_pair_kind[1 * kinds + 1] == 1);
  REQUIRE(w.rates.config.fine_pair_kind[1 * kinds + 2] == 1);
  REQUIRE(w.rates.config.fine_pair_kind[2 * kinds + 2] == 0);
  add_body(w, 0, 0.01, 0.01, 0.0);                  // id 0: a grain far away
  add_body(w, 2, 0.0, 0.0, 0.0, 0.05, 0.0);         // id 1: B1
  add_body(w, 2, 0.00099, 0.0, 0.0, -0.05, 0.01);   // id 2: B2, 10 um into B1
  add_body(w, 1, -0.00059, 0.0, 0.0, 0.02, -0.03);  // id 3: the small disk, 10 um into B1
  const double px0 = total_momentum(w, 0), py0 = total_momentum(w, 1);
  for (int k = 0; k < 20; ++k) {
    step(w);
    const RateClasses& rc = w.rates;
    std::vector<std::uint8_t> fine_slot(w.bodies.size(), 0), coarse_slot(w.bodies.size(), 0);
    for (const std::uint32_t b : rc.lists.fine_slot_body)
      fine_slot[b] = 1;
    for (const std::uint32_t b : rc.lists.coarse_slot_body)
      coarse_slot[b] = 1;
    for (const std::uint32_t c : rc.lists.fine_pairs) {
      CHECK(fine_slot[w.pairs.body_a[c]] == 1);
      CHECK(fine_slot[w.pairs.body_b[c]] == 1);
    }
    for (const std::uint32_t c : rc.lists.coarse_pairs) {
      CHECK(coarse_slot[w.pairs.body_a[c]] == 1);
      CHECK(coarse_slot[w.pairs.body_b[c]] == 1);
    }
  }
  // Tolerance: a few ulp of the momenta exchanged (about 1e-6 N s/m here); one side of one
  // contact's impulse lost would be ~1e-9 or more.
  CHECK(std::abs(total_momentum(w, 0) - px0) < 1e-15);
  CHECK(std::abs(total_momentum(w, 1) - py0) < 1e-15);
  // B2 met B1 head on at 0.1 m/s for about 70 us (its contact's half period) and so left along
  // +x. (The slot check above catches a list build that puts B1 on the inner level and B2 on
  // the coarse one; momentum alone would not, as B1 would take both sides of their impulse.)
  for (std::size_t b = 0; b < w.bodies.size(); ++b)
    if (w.bodies.id[b] == 2) CHECK(w.bodies.vx[b] > 0.0);
}

TEST_CASE("multi-rate: each nested level places a partner's listed pebbles and a fast body's all",
          "[multirate]") {
  // The sub-steps move a grain touching dust but place only its pebbles that a fast pair or fast
  // wall pair lists (the others are read by no sub-step; the last sub-step places them all, and
  // the test "every pebble at its body's pose" checks the step's end). Here the lists: for every
  // slot of both levels, exactly those pebbles of a partner, every pebble of a fast body.
  const test::ScopedThreads threads(1);
  World w = grain_and_dust_box(true);
  run_for(w, 0.01);
  const RateClasses& rc = w.rates;
  REQUIRE(rc.config.inner_substeps > 1);
  const PairList& pl = w.pairs;
  std::vector<std::uint8_t> listed(w.pebbles.size(), 0);
  for (std::size_t k = pl.fast_pair_begin; k < pl.pair_count(); ++k)
    listed[pl.pebble_a[k]] = listed[pl.pebble_b[k]] = 1;
  for (std::size_t k = pl.fast_wall_begin; k < pl.wall_pair_count(); ++k)
    listed[pl.wall_pebble[k]] = 1;
  std::size_t partner_pebbles = 0, placed_partner_pebbles = 0;
  auto check_level = [&](const std::vector<std::uint32_t>& slot_body,
                         const std::vector<std::uint32_t>& slot_partner,
                         const std::vector<std::uint32_t>& start,
                         const std::vector<std::uint32_t>& pebbles) {
    REQUIRE(start.size() == slot_body.size() + 1);
    for (std::size_t i = 0; i < slot_body.size(); ++i) {
      const std::uint32_t body = slot_body[i];
      const bool partner = slot_partner[i] != RateClasses::kNotPartner;
      std::vector<std::uint32_t> expected;
      for (std::uint32_t q = w.bodies.first_pebble[body];
           q < w.bodies.first_pebble[body] + w.bodies.pebble_count[body]; ++q)
        if (!partner || listed[q]) expected.push_back(q);
      const std::vector<std::uint32_t> got(pebbles.begin() + start[i],
                                           pebbles.begin() + start[i + 1]);
      CHECK(got == expected);
      if (partner) {
        partner_pebbles += w.bodies.pebble_count[body];
        placed_partner_pebbles += got.size();
        CHECK_FALSE(got.empty());  // a partner is in the set through a listed pebble
      }
    }
  };
  check_level(rc.lists.coarse_slot_body, rc.lists.coarse_slot_partner, rc.lists.coarse_pebble_start,
              rc.lists.coarse_pebbles);
  check_level(rc.lists.fine_slot_body, rc.lists.fine_slot_partner, rc.lists.fine_pebble_start,
              rc.lists.fine_pebbles);
  // The saving the lists are for: grains touching dust list fewer than their three pebbles.
  CHECK(partner_pebbles > 0);
  CHECK(placed_partner_pebbles < partner_pebbles);
}
