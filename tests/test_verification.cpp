// Verification against analytic answers, A-I: impacts, restitution with dashpots and with local
// damping, oblique impacts, rolling and sliding on an incline, free fall, rigid clumps, a resting
// column, energy conservation (each test states its formula and tolerance).
//
// Every expected value is computed here from a closed form; the engine only supplies the
// measured trajectory. Scenes are built programmatically (tests/scene_helpers.h), mostly with
// StiffnessCombination::contact so that the material's kn and ks are the contact values.
//
// Common scene: disks of r = 0.01 m, rho = 1000 kg/m^3, unit thickness:
//   m = rho pi r^2 = 0.314159 kg, I = m r^2 / 2.
// Impacts use an explicit step dt = t_c / 1000 (t_c = pi sqrt(m*/kn)) so that the sampling error
// of contact-resolved quantities is ~(pi/1000)^2 ~ 1e-5; tolerances below are stated per test.
//
// All tests run on one thread (ScopedThreads): results do not depend on the thread count
// (test_determinism.cpp), and the small scenes here run fastest serially.

#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

#include "core/world.h"
#include "engine/measure.h"
#include "engine/step.h"
#include "scene_helpers.h"

namespace {

using namespace gf;
using gf::test::pi;

constexpr double kRadius = 0.01;   // m
constexpr double kDensity = 1000;  // kg/m^3

double disk_mass() {
  return gf::test::disk_mass(kDensity, kRadius);
}

struct ImpactResult {
  long contact_steps = 0;    // steps after which the two sides overlap
  double max_overlap = 0.0;  // m, sampled after every step
};

// Steps until the contact (pebble 0 with pebble 1, or pebble 0 with wall 0) has been made and
// broken again, then one more step so that the velocities are the free ones after separation.
ImpactResult run_impact(World& w, bool with_wall, long max_steps = 2'000'000) {
  ImpactResult r;
  bool touched = false;
  for (long k = 0; k < max_steps; ++k) {
    step(w);
    const double d =
        with_wall ? gf::test::wall_overlap(w, 0, 0) : gf::test::pebble_overlap(w, 0, 1);
    if (d > 0.0) {
      touched = true;
      ++r.contact_steps;
      r.max_overlap = std::max(r.max_overlap, d);
    } else if (touched) {
      break;
    }
  }
  step(w);
  return r;
}

// A two-disk or disk-floor scene with contact-level kn, ks, friction mu, local damping alpha.
// Returns the definition with dt = t_c / steps_per_contact, t_c = pi sqrt(m*/kn).
WorldDef impact_def(bool with_wall, double kn, double ks, double mu, double alpha,
                    double steps_per_contact = 1000) {
  WorldDef def =
      gf::test::one_material_def(gf::test::material("m", kDensity, kn, ks, mu, alpha), kRadius);
  const double m = disk_mass();
  const double mstar = with_wall ? m : 0.5 * m;
  def.time_step = pi * std::sqrt(mstar / kn) / steps_per_contact;
  if (with_wall) def.walls = {gf::test::wall("floor", "m", -0.5, 0.0, 0.5, 0.0)};
  return def;
}

// Two disks on the x axis approaching head-on with speeds +v/2 and -v/2, a tiny gap apart.
void add_head_on_pair(World& w, double v) {
  add_body(w, 0, -kRadius - 5e-6, 0.0, 0.0, 0.5 * v, 0.0);
  add_body(w, 0, kRadius + 5e-6, 0.0, 0.0, -0.5 * v, 0.0);
}

// Least-squares fit s(t) = c0 + c1 (t - tm) + c2 (t - tm)^2; returns c2 (half the acceleration).
double fit_quadratic_coefficient(const std::vector<double>& t, const std::vector<double>& s) {
  double tm = 0.0;
  for (double x : t)
    tm += x;
  tm /= static_cast<double>(t.size());
  double a[3][3] = {}, b[3] = {};
  for (std::size_t i = 0; i < t.size(); ++i) {
    const double u = t[i] - tm;
    const double p[3] = {1.0, u, u * u};
    for (int r = 0; r < 3; ++r) {
      b[r] += p[r] * s[i];
      for (int c = 0; c < 3; ++c)
        a[r][c] += p[r] * p[c];
    }
  }
  for (int i = 0; i < 3; ++i)
    for (int j = i + 1; j < 3; ++j) {
      const double f = a[j][i] / a[i][i];
      for (int k = 0; k < 3; ++k)
        a[j][k] -= f * a[i][k];
      b[j] -= f * b[i];
    }
  double x[3];
  for (int i = 2; i >= 0; --i) {
    double v = b[i];
    for (int k = i + 1; k < 3; ++k)
      v -= a[i][k] * x[k];
    x[i] = v / a[i][i];
  }
  return x[2];
}

// Slope of a straight-line least-squares fit y(t).
double fit_slope(const std::vector<double>& t, const std::vector<double>& y) {
  double tm = 0.0, ym = 0.0;
  for (std::size_t i = 0; i < t.size(); ++i) {
    tm += t[i];
    ym += y[i];
  }
  tm /= static_cast<double>(t.size());
  ym /= static_cast<double>(t.size());
  double num = 0.0, den = 0.0;
  for (std::size_t i = 0; i < t.size(); ++i) {
    num += (t[i] - tm) * (y[i] - ym);
    den += (t[i] - tm) * (t[i] - tm);
  }
  return num / den;
}

// Elastic energy 0.5 kn overlap^2 over all touching pebble pairs and pebble-wall pairs, by brute
// force from positions (independent of the pair list). Frictionless scenes: no shear energy.
double elastic_energy(const World& w, double kn) {
  double e = 0.0;
  for (std::size_t a = 0; a < w.pebbles.size(); ++a) {
    for (std::size_t b = a + 1; b < w.pebbles.size(); ++b) {
      const double d = gf::test::pebble_overlap(w, a, b);
      if (d > 0.0) e += 0.5 * kn * d * d;
    }
    for (std::size_t k = 0; k < w.walls.size(); ++k) {
      const double d = gf::test::wall_overlap(w, a, k);
      if (d > 0.0) e += 0.5 * kn * d * d;
    }
  }
  return e;
}

// Total energy at the current positions x_n in the leapfrog's own measure: the kinetic part is
// 0.5 m v(n - 1/2) . v(n + 1/2) (the quantity the leapfrog conserves exactly for a quadratic
// potential; plain 0.5 m v^2 of a half-step velocity carries an O(dt) phase error). Takes one
// step to get v(n + 1/2).
double leapfrog_energy(World& w, double kn) {
  const double elastic = elastic_energy(w, kn);
  const std::vector<double> vx = w.bodies.vx, vy = w.bodies.vy, om = w.bodies.omega;
  step(w);
  double kinetic = 0.0;
  for (std::size_t b = 0; b < w.bodies.size(); ++b)
    kinetic += 0.5 * w.bodies.mass[b] * (vx[b] * w.bodies.vx[b] + vy[b] * w.bodies.vy[b]) +
               0.5 * w.bodies.inertia[b] * om[b] * w.bodies.omega[b];
  return elastic + kinetic;
}

}  // namespace

// ----- A. Elastic normal impact
// -------------------------------------------------------------------

TEST_CASE("A: elastic head-on impact of two equal disks", "[verification]") {
  gf::test::ScopedThreads threads(1);
  const double kn = 1e5, v = 1.0;  // relative approach speed 1 m/s
  const WorldDef def = impact_def(false, kn, 0.0, 0.0, 0.0);
  World w = build_world(def);
  add_head_on_pair(w, v);
  const double m = disk_mass(), mstar = 0.5 * m;
  const double ke_before = test::kinetic_energy(w);
  const ImpactResult r = run_impact(w, false);
  const double dt = w.settings.dt;
  // Contact duration t_c = pi sqrt(m*/kn). Tolerance 2 dt: the contact starts and ends between
  // steps (up to one step each); the integration error is far smaller (O(dt^2)).
  const double tc = pi * std::sqrt(mstar / kn);
  CHECK(std::abs(static_cast<double>(r.contact_steps) * dt - tc) <= 2.0 * dt);
  // Max overlap v sqrt(m*/kn). Tolerance 1e-5 relative: sampling at 1000 points per contact
  // misses the peak by <= (pi/1000)^2/8 ~ 1.2e-6; the leapfrog amplitude error is O((w dt)^2).
  CHECK(r.max_overlap == Approx(v * std::sqrt(mstar / kn)).epsilon(1e-5));
  // Rebound: velocities reversed, e = 1. Tolerance 1e-6 relative: the energy error of a
  // resolved collision is O((w dt)^2) ~ 1e-5 times a small constant (measured ~4e-10).
  CHECK(w.bodies.vx[0] == Approx(-0.5 * v).epsilon(1e-6));
  CHECK(w.bodies.vx[1] == Approx(0.5 * v).epsilon(1e-6));
  CHECK(test::kinetic_energy(w) == Approx(ke_before).epsilon(1e-6));
  // Momentum: internal forces are equal and opposite: zero to rounding (1e-15 kg m/s absolute).
  CHECK(std::abs(m * (w.bodies.vx[0] + w.bodies.vx[1])) < 1e-15);
  CHECK(w.bodies.vy[0] == 0.0);
}

TEST_CASE("A: elastic normal impact of a disk on a wall (m* = m)", "[verification]") {
  gf::test::ScopedThreads threads(1);
  const double kn = 1e5, v = 1.0;
  const WorldDef def = impact_def(true, kn, 0.0, 0.0, 0.0);
  World w = build_world(def);
  add_body(w, 0, 0.0, kRadius + 5e-6, 0.0, 0.0, -v);
  const double m = disk_mass();
  const ImpactResult r = run_impact(w, true);
  const double dt = w.settings.dt;
  // Same tolerances and reasons as the two-disk case; m* = m (the wall does not move).
  CHECK(std::abs(static_cast<double>(r.contact_steps) * dt - pi * std::sqrt(m / kn)) <= 2.0 * dt);
  CHECK(r.max_overlap == Approx(v * std::sqrt(m / kn)).epsilon(1e-5));
  CHECK(w.bodies.vy[0] == Approx(v).epsilon(1e-6));
  CHECK(w.bodies.vx[0] == 0.0);
  CHECK(w.bodies.omega[0] == 0.0);
}

// ----- B. Viscous normal damping
// --------------------------------------------------------------------

// Restitution of the linear spring-dashpot without the no-tension clamp (the textbook formula).
double restitution_textbook(double zeta) {
  return std::exp(-pi * zeta / std::sqrt(1.0 - zeta * zeta));
}

// Restitution with the clamp F_n = max(0, kn d + c d'), which the engine applies. With
// d(t) = v0/wd exp(-zeta w t) sin(wd t), the total force kn d + c d' reaches zero before d does,
// at wd t* = pi - atan(2 zeta sqrt(1 - zeta^2) / (1 - 2 zeta^2)); from then on the bodies fly
// apart freely. At t*, cos(wd t*) = -(1 - 2 zeta^2) and sin(wd t*) = 2 zeta sqrt(1 - zeta^2), so
// |d'(t*)| = v0 exp(-zeta w t*) exactly, and
//   e = exp(-zeta/sqrt(1 - zeta^2) * (pi - atan(2 zeta sqrt(1 - zeta^2) / (1 - 2 zeta^2)))).
// (Schwager & Poeschel 2007, "Coefficient of restitution and linear-dashpot model revisited".)
double restitution_no_tension(double zeta) {
  const double s = std::sqrt(1.0 - zeta * zeta);
  return std::exp(-zeta / s * (pi - std::atan(2.0 * zeta * s / (1.0 - 2.0 * zeta * zeta))));
}

TEST_CASE("B: viscous normal damping: restitution of the clamped spring-dashpot",
          "[verification]") {
  gf::test::ScopedThreads threads(1);
  // The no-tension clamp is NOT a small effect: e is 0.5 %, 2.0 % and 8.6 % above the textbook
  // exp(-pi zeta / sqrt(1 - zeta^2)) at zeta = 0.05, 0.1, 0.2. The exact answer of the clamped
  // law is restitution_no_tension(); the test checks it within 2 zeta pi / N relative
  // (N = 1000 steps per contact): the dashpot force jumps to c v0 at first touch, which falls
  // between steps, and it uses the half-step velocity; both are first-order errors of size
  // ~ zeta w dt = zeta pi / N, with a sign that depends on the phase of the first touch
  // (measured 2e-5 .. 6.6e-4). The margin to the textbook value (>= 4e-3) is far larger.
  const double kn = 1e5;
  for (double zeta : {0.05, 0.1, 0.2}) {
    for (bool with_wall : {false, true}) {
      WorldDef def = impact_def(with_wall, kn, 0.0, 0.0, 0.0);
      def.viscous.enabled = true;
      def.viscous.normal_ratio = zeta;
      World w = build_world(def);
      double e = 0.0;
      if (with_wall) {
        add_body(w, 0, 0.0, kRadius + 5e-6, 0.0, 0.0, -1.0);
        run_impact(w, true);
        e = w.bodies.vy[0] / 1.0;
      } else {
        add_head_on_pair(w, 1.0);
        run_impact(w, false);
        e = (w.bodies.vx[1] - w.bodies.vx[0]) / 1.0;
      }
      INFO("zeta = " << zeta << (with_wall ? " (wall)" : " (pair)") << ", e = " << e
                     << ", clamped law " << restitution_no_tension(zeta) << ", textbook "
                     << restitution_textbook(zeta));
      CHECK(e == Approx(restitution_no_tension(zeta)).epsilon(2.0 * zeta * pi / 1000.0));
      CHECK(e > restitution_textbook(zeta));
    }
  }
}

// ----- C. PFC local damping
// -------------------------------------------------------------------------

TEST_CASE("C: local damping alpha = 0.05, axis-aligned impact: e = sqrt((1-a)/(1+a))",
          "[verification]") {
  gf::test::ScopedThreads threads(1);
  // Per component: the force is x(1 + alpha) while approaching and x(1 - alpha) while
  // separating, so e = sqrt((1 - alpha)/(1 + alpha)) = 0.951190 at alpha = 0.05.
  // Tolerance 1e-5 relative: the sign of F v uses the half-step velocity, so at the turning point
  // one step may use the wrong factor: an O(dt/t_c) = O(1e-3) effect on a fraction ~1e-3 of the
  // impulse (measured 2e-7).
  const double alpha = 0.05, kn = 1e5;
  const double expected = std::sqrt((1.0 - alpha) / (1.0 + alpha));
  CHECK(expected == Approx(0.951190).epsilon(1e-6));
  {
    World w = build_world(impact_def(false, kn, 0.0, 0.0, alpha));
    add_head_on_pair(w, 1.0);
    run_impact(w, false);
    CHECK((w.bodies.vx[1] - w.bodies.vx[0]) == Approx(expected).epsilon(1e-5));
  }
  {
    World w = build_world(impact_def(true, kn, 0.0, 0.0, alpha));
    add_body(w, 0, 0.0, kRadius + 5e-6, 0.0, 0.0, -1.0);
    run_impact(w, true);
    CHECK(w.bodies.vy[0] == Approx(expected).epsilon(1e-5));
  }
}

TEST_CASE("C: local damping on a 45-degree wall: per-component differs, vector mode does not",
          "[verification]") {
  gf::test::ScopedThreads threads(1);
  // A disk falls straight down (v = (0, -1)) on a frictionless wall inclined at 45 degrees.
  // Normal n = (-sin 45, cos 45): v_n = -0.7071, v_t = -0.7071 along the wall (cos 45, sin 45).
  // Vector mode damps F by (1 - alpha sign(F . v)); F is along n, so F . v = F_n v_n and the
  // normal restitution is exactly the axis-aligned value, while the tangential velocity is
  // untouched (frictionless). Tolerances: 1e-5 on e (as above); 1e-10 m/s on v_t (only rounding
  // of n puts any force along the wall).
  // Per-component mode damps x and y separately; here F_x v_x > 0 during the whole contact while
  // F_y v_y < 0 during approach, so the restitution and even the tangential velocity change
  // (measured e_n = 0.9955, v_t' = -0.640). The test only asserts that it differs from the
  // axis-aligned value by more than 1 %: this is the documented non-invariance of PFC's law.
  const double alpha = 0.05, kn = 1e5;
  const double expected = std::sqrt((1.0 - alpha) / (1.0 + alpha));
  const double c = std::sqrt(0.5), s = std::sqrt(0.5);
  for (DampingMode mode : {DampingMode::vector, DampingMode::per_component}) {
    WorldDef def = impact_def(true, kn, 0.0, 0.0, alpha);
    def.damping_mode = mode;
    def.walls = {test::wall("incline", "m", -0.5 * c, -0.5 * s, 0.5 * c, 0.5 * s)};
    World w = build_world(def);
    add_body(w, 0, -(kRadius + 5e-6) * s, (kRadius + 5e-6) * c, 0.0, 0.0, -1.0);
    run_impact(w, true);
    const double vn = -s * w.bodies.vx[0] + c * w.bodies.vy[0];  // rebound, along n
    const double vt = c * w.bodies.vx[0] + s * w.bodies.vy[0];
    const double e = vn / c;
    if (mode == DampingMode::vector) {
      CHECK(e == Approx(expected).epsilon(1e-5));
      CHECK(std::abs(vt - (-s)) < 1e-10);
    } else {
      INFO("per-component: e_n = " << e << ", v_t' = " << vt);
      CHECK(std::abs(e - expected) > 0.01);
    }
  }
}

// ----- D. Oblique impacts on a wall
// ---------------------------------------------------------------

namespace {

struct Oblique {
  double vt, vn, omega, vt_in, vn_in, overlap_ratio;  // overlap_ratio = delta_max / r
};

// Disk (no spin) hitting the floor at angle theta from the normal with speed 1 m/s.
Oblique oblique_impact(double theta_deg, double kn, double ks_ratio, double mu) {
  World w = build_world(impact_def(true, kn, ks_ratio * kn, mu, 0.0));
  const double th = theta_deg * pi / 180.0;
  Oblique o;
  o.vt_in = std::sin(th);
  o.vn_in = std::cos(th);
  add_body(w, 0, 0.0, kRadius + 1e-7, 0.0, o.vt_in, -o.vn_in);
  run_impact(w, true);
  o.vt = w.bodies.vx[0];
  o.vn = w.bodies.vy[0];
  o.omega = w.bodies.omega[0];
  o.overlap_ratio = o.vn_in * std::sqrt(disk_mass() / kn) / kRadius;
  return o;
}

}  // namespace

TEST_CASE("D: oblique impact, gross sliding regime", "[verification]") {
  gf::test::ScopedThreads threads(1);
  // mu = 0.1, ks/kn = 0.5, e = 1. Gross sliding when tan(theta) >= 3 mu (1 + e) = 0.6
  // (theta >= 31 deg); tested at 60-85 deg (tan >= 1.73, three times the threshold). Then the
  // friction impulse is mu times the normal impulse 2 m v_n throughout:
  //   v_t' = v_t - 2 mu v_n,   R omega' = -(m R^2 / I) 2 mu v_n = -4 mu v_n (clockwise).
  // The contact point sits in the middle of the overlap, so the lever is r - delta/2, not r;
  // with delta = delta_m sin(w t) and F_n = kn delta the torque impulse is
  //   mu (r J - kn/2 int delta^2 dt) = mu J r (1 - pi delta_m / (8 r)),
  // a 3.5 % correction at theta = 60 deg (delta_m = 0.089 r): the expectation includes it.
  // Tolerances: v_n' and v_t' 1e-5 m/s (measured ~1e-7: O((w dt)^2)); spin 1e-3 relative.
  const double mu = 0.1;
  for (double theta : {60.0, 70.0, 80.0, 85.0}) {
    const Oblique o = oblique_impact(theta, 1e5, 0.5, mu);
    INFO("theta = " << theta);
    CHECK(std::abs(o.vn - o.vn_in) < 1e-5);
    CHECK(std::abs(o.vt - (o.vt_in - 2.0 * mu * o.vn_in)) < 1e-5);
    const double spin = -4.0 * mu * o.vn_in * (1.0 - pi * o.overlap_ratio / 8.0);
    CHECK(o.omega * kRadius == Approx(spin).epsilon(1e-3));
  }
}

TEST_CASE("D: oblique impact, sticking regime with ks/kn = 1/3", "[verification]") {
  gf::test::ScopedThreads threads(1);
  // Below tan(theta) = 3 mu the rigid theory ends with the disk rolling, v_t' = (2/3) v_t. A
  // compliant tangential spring does not: while stuck, the contact point velocity
  // v_c = v_t + omega R oscillates with w_t^2 = ks (1/m + R^2/I) = 3 ks / m, while the contact
  // lasts pi / w_n, w_n^2 = kn / m. With ks/kn = 1/3 (w_t = w_n) the shear force is
  // proportional to the normal force, stays below mu F_n throughout if tan(theta) <= 3 mu, and
  // ends at zero with v_c reversed: v_c' = -v_c. Angular momentum about the contact point
  // (R d(omega) = 2 dv_t for a disk) then gives
  //   v_t' = v_t / 3,   R omega' = -(4/3) v_t.
  // Tested at 5 and 10 deg with mu = 0.1 (tan = 0.09, 0.18 <= 0.3). kn = 1e8 keeps the overlap
  // small (delta_m = 0.56 % r): the lever r - delta/2 detunes w_t and the torque by O(delta/r),
  // so the tolerance is 2 delta_m / r relative (measured 0.6 % on v_t', 0.07 % on the spin).
  const double mu = 0.1;
  for (double theta : {5.0, 10.0}) {
    const Oblique o = oblique_impact(theta, 1e8, 1.0 / 3.0, mu);
    INFO("theta = " << theta << ", delta_m/r = " << o.overlap_ratio);
    CHECK(std::abs(o.vn - o.vn_in) < 1e-5);
    CHECK(o.vt == Approx(o.vt_in / 3.0).epsilon(2.0 * o.overlap_ratio));
    CHECK(o.omega * kRadius == Approx(-4.0 / 3.0 * o.vt_in).epsilon(2.0 * o.overlap_ratio));
  }
}

TEST_CASE("D: oblique impacts 5-85 deg, ks/kn = 0.5: invariants", "[verification]") {
  gf::test::ScopedThreads threads(1);
  // With ks/kn = 0.5 and mu = 0.1 over the whole range of angles:
  //  - e_n = 1 (no normal dissipation): |v_n' - v_n| < 1e-5 m/s;
  //  - no energy gain: KE' <= KE (1 + 1e-6) (friction only dissipates; 1e-6 covers the O(dt^2)
  //    integration error);
  //  - the contact force acts at the contact point, at lever r - delta/2 from the centre, so
  //    angular momentum about it gives R d(omega) = 2 (rho_eff / r) dv_t with
  //    rho_eff in [r - delta_m / 2, r] (checked with 1e-6 slack);
  //  - at small angles (5, 15 deg) the contact point velocity reverses (v_c' < 0), the
  //    tangential-compliance (Maw) signature: the rigid "rolling" answer v_t' = (2/3) v_t does
  //    not hold there (measured v_t'/v_t = 0.30 at 5 deg); only the sliding regime matches rigid
  //    theory for this stiffness ratio.
  const double mu = 0.1;
  for (double theta = 5.0; theta <= 85.0; theta += 10.0) {
    const Oblique o = oblique_impact(theta, 1e5, 0.5, mu);
    INFO("theta = " << theta << ": v_t' = " << o.vt << ", R omega' = " << o.omega * kRadius);
    CHECK(std::abs(o.vn - o.vn_in) < 1e-5);
    const double m = disk_mass(), inertia = test::disk_inertia(m, kRadius);
    const double ke_in = 0.5 * m;  // |v| = 1
    const double ke_out = 0.5 * m * (o.vt * o.vt + o.vn * o.vn) + 0.5 * inertia * o.omega * o.omega;
    CHECK(ke_out <= ke_in * (1.0 + 1e-6));
    const double dvt = o.vt - o.vt_in;
    const double ratio = o.omega * kRadius / (2.0 * dvt);
    CHECK(ratio <= 1.0 + 1e-6);
    CHECK(ratio >= 1.0 - 0.5 * o.overlap_ratio - 1e-6);
    if (theta <= 15.0) CHECK(o.vt + o.omega * kRadius < 0.0);
  }
}

// ----- E. Disk on an incline
// ----------------------------------------------------------------------

namespace {

struct InclineResult {
  double acceleration;      // m/s^2, along the incline (downhill positive), fitted
  double angular_accel;     // rad/s^2 (negative: clockwise, rolling downhill to the right)
  double v_end, omega_end;  // at the end of the window
  bool sliding_end;
};

InclineResult incline(double theta_deg, double mu) {
  const double kn = 1e6, g = 9.81, th = theta_deg * pi / 180.0;
  WorldDef def =
      test::one_material_def(test::material("m", kDensity, kn, 0.5 * kn, mu, 0.0), kRadius, 2.0);
  def.gravity = {0.0, -g};
  const double c = std::cos(th), s = std::sin(th);
  // Downhill direction d = (c, -s), outward normal n = (s, c).
  def.walls = {test::wall("incline", "m", -1.5 * c, 1.5 * s, 1.5 * c, -1.5 * s)};
  World w = build_world(def);
  // Start at the static normal overlap m g cos / kn, so that the normal spring does not ring.
  const double delta = disk_mass() * g * c / kn;
  add_body(w, 0, (kRadius - delta) * s, (kRadius - delta) * c, 0.0);
  std::vector<double> t, pos, om;
  const double t_begin = 0.02, t_end = 0.3;
  while (w.progress.time < t_end) {
    step(w);
    if (w.progress.time >= t_begin) {
      t.push_back(w.progress.time);
      pos.push_back(w.bodies.x[0] * c - w.bodies.y[0] * s);
      om.push_back(w.bodies.omega[0]);
    }
  }
  InclineResult r;
  r.acceleration = 2.0 * fit_quadratic_coefficient(t, pos);
  r.angular_accel = fit_slope(t, om);
  r.v_end = w.bodies.vx[0] * c - w.bodies.vy[0] * s;
  r.omega_end = w.bodies.omega[0];
  r.sliding_end = w.pairs.wall_pair_count() > 0 && w.pairs.wall_sliding[0] != 0;
  return r;
}

}  // namespace

TEST_CASE("E: disk rolling without slip on an incline: a = 2/3 g sin(theta)", "[verification]") {
  gf::test::ScopedThreads threads(1);
  // mu = 0.5; theta = 20 and 30 deg: tan(theta) = 0.36, 0.58 <= 1.5 mu, so even the start-up
  // oscillation of the shear spring (which swings the friction force between 0 and twice the
  // rolling value (1/3) m g sin) stays below mu m g cos: the disk never slips.
  // a is fitted to s(t) over t = 0.02..0.3 s (~100 periods of the shear-spring oscillation,
  // which the fit averages out). Tolerance 5e-4 relative: the lever r - delta/2 with the static
  // overlap delta = m g cos / kn = 3e-4 r lowers a by delta/(2r) * 2/3 ~ 1e-4 (measured 1e-4);
  // the residual oscillation in the fit is smaller.
  const double g = 9.81;
  for (double theta : {20.0, 30.0}) {
    const InclineResult r = incline(theta, 0.5);
    const double s = std::sin(theta * pi / 180.0);
    INFO("theta = " << theta << ": a = " << r.acceleration);
    CHECK(r.acceleration == Approx(2.0 / 3.0 * g * s).epsilon(5e-4));
    // Rolling: omega R = -v (clockwise). Tolerance 1 %: the stuck shear spring still rings, so
    // the contact point velocity oscillates about zero (measured 0.2 %).
    CHECK(r.omega_end * kRadius == Approx(-r.v_end).epsilon(1e-2));
    CHECK_FALSE(r.sliding_end);
  }
}

TEST_CASE("E: disk sliding down an incline: a = g (sin - mu cos)", "[verification]") {
  gf::test::ScopedThreads threads(1);
  // tan(theta) > 3 mu: (45 deg, mu 0.2) and (30 deg, mu 0.1). Friction is mu m g cos throughout,
  // so a = g (sin - mu cos) and the angular acceleration is mu m g cos R / I = 2 mu g cos / R
  // (lever r - delta/2: relative 1.5e-4 smaller). Tolerances 1e-4 on a (measured 1e-7: the only
  // error is the start-up, excluded from the window) and 1e-3 on the angular acceleration.
  const double g = 9.81;
  for (auto [theta, mu] : {std::pair{45.0, 0.2}, std::pair{30.0, 0.1}}) {
    const InclineResult r = incline(theta, mu);
    const double s = std::sin(theta * pi / 180.0), c = std::cos(theta * pi / 180.0);
    INFO("theta = " << theta << ", mu = " << mu << ": a = " << r.acceleration);
    CHECK(r.acceleration == Approx(g * (s - mu * c)).epsilon(1e-4));
    CHECK(-r.angular_accel == Approx(2.0 * mu * g * c / kRadius).epsilon(1e-3));
    CHECK(r.v_end + r.omega_end * kRadius > 0.0);  // the contact point slides downhill
    CHECK(r.sliding_end);
  }
}

// ----- F. Free fall with local damping
// ------------------------------------------------------------

TEST_CASE("F: free fall with local damping: a = (1 - alpha) g, or g if gravity is undamped",
          "[verification]") {
  gf::test::ScopedThreads threads(1);
  // One disk, no contacts, dt = 1e-4 s, alpha = 0.1, n = 1000 steps. The damping sign uses the
  // stored velocity; starting at v0 = -1e-3 m/s (already falling), every step is damped:
  //   v_n = v0 - n (1 - alpha) g dt,  y_n = y0 + n v0 dt - (1 - alpha) g dt^2 n (n + 1) / 2.
  // Starting from rest the first step has sign(F v) = 0 and is undamped (PFC's sign(0) = 0):
  //   v_n = -g dt - (n - 1)(1 - alpha) g dt.
  // Tolerance 1e-12 relative: n = 1000 additions of equal increments, each rounded (~1e-16).
  const double g = 9.81, dt = 1e-4, alpha = 0.1, v0 = -1e-3;
  const int n = 1000;
  for (DampingMode mode : {DampingMode::per_component, DampingMode::vector}) {
    for (bool damp_gravity : {true, false}) {
      WorldDef def =
          test::one_material_def(test::material("m", kDensity, 1e5, 0.0, 0.0, alpha), kRadius, 2.0);
      def.gravity = {0.0, -g};
      def.time_step = dt;
      def.damping_mode = mode;
      def.damp_gravity = damp_gravity;
      World w = build_world(def);
      add_body(w, 0, 0.0, 0.0, 0.0, 0.0, v0);
      add_body(w, 0, 1.0, 0.0, 0.0, 0.0, 0.0);  // from rest
      advance(w, n);
      const double a = damp_gravity ? (1.0 - alpha) * g : g;
      INFO("damp_gravity = " << damp_gravity);
      CHECK(w.bodies.vy[0] == Approx(v0 - n * a * dt).epsilon(1e-12));
      CHECK(w.bodies.y[0] == Approx(n * v0 * dt - a * dt * dt * n * (n + 1) / 2.0).epsilon(1e-10));
      const double first = -g * dt;  // undamped first step from rest
      CHECK(w.bodies.vy[1] == Approx(first - (n - 1) * a * dt).epsilon(1e-12));
      CHECK(w.bodies.vx[0] == 0.0);
    }
  }
}

// ----- G. Freely spinning clump
// -------------------------------------------------------------------

TEST_CASE("G: freely spinning and translating clump stays rigid; I omega is conserved",
          "[verification]") {
  gf::test::ScopedThreads threads(1);
  // Three non-collinear overlapping pebbles (a connected union), no gravity, no contacts.
  // Checked after n steps, for a small turn per step (Taylor path, 5e-4 rad) and a large one
  // (0.2 rad, library sin/cos path):
  //  - omega is bit-identical (no torque, so I omega is exactly conserved);
  //  - distances between pebble centres: 1e-12 relative (positions come from the unit
  //    (cos, sin) pair, renormalised every step, so only rounding ~1e-16 enters);
  //  - the angle is the sum of n equal increments: 1e-10 relative (rounding accumulates
  //    at most ~n ulp);
  //  - (cos, sin) stored with the body match cos(angle), sin(angle) to 1e-9 absolute (the
  //    incremental rotation accumulates ~n * 1e-16 of phase), and have unit norm to 1e-14;
  //  - pebble world positions = centroid + R(angle) offset to 1e-9 * |offset|;
  //  - the centroid moves at constant velocity: 1e-12 relative.
  struct Case {
    double omega, dt;
    int steps;
  };
  for (const Case cs : {Case{50.0, 1e-5, 100000}, Case{2000.0, 1e-4, 10000}}) {
    WorldDef def = test::one_material_def(test::material("m", kDensity, 1e5, 5e4), kRadius, 0.3);
    def.templates = {
        test::clump_template("tri", "m",
                             {PebbleDef{0.0, 0.0, 0.002}, PebbleDef{0.0025, 0.0, 0.002},
                              PebbleDef{0.001, 0.002, 0.0015}})};
    def.time_step = cs.dt;
    World w = build_world(def);
    const double vx = 0.1, vy = -0.2, angle0 = 0.3;
    add_body(w, 0, 0.0, 0.0, angle0, vx, vy, cs.omega);
    REQUIRE(w.pebbles.size() == 3);
    auto distance = [&](int a, int b) {
      return std::hypot(w.pebbles.x[a] - w.pebbles.x[b], w.pebbles.y[a] - w.pebbles.y[b]);
    };
    const double d01 = distance(0, 1), d02 = distance(0, 2), d12 = distance(1, 2);
    const double inertia = w.bodies.inertia[0];
    advance(w, static_cast<std::uint64_t>(cs.steps));
    INFO("omega = " << cs.omega << ", dt = " << cs.dt);
    CHECK(w.bodies.omega[0] == cs.omega);
    CHECK(w.bodies.inertia[0] * w.bodies.omega[0] == inertia * cs.omega);
    CHECK(distance(0, 1) == Approx(d01).epsilon(1e-12));
    CHECK(distance(0, 2) == Approx(d02).epsilon(1e-12));
    CHECK(distance(1, 2) == Approx(d12).epsilon(1e-12));
    const double angle = angle0 + cs.omega * cs.dt * cs.steps;
    CHECK(w.bodies.angle[0] == Approx(angle).epsilon(1e-10));
    const double c = w.bodies.cos_angle[0], s = w.bodies.sin_angle[0];
    CHECK(std::abs(c - std::cos(w.bodies.angle[0])) < 1e-9);
    CHECK(std::abs(s - std::sin(w.bodies.angle[0])) < 1e-9);
    CHECK(std::abs(c * c + s * s - 1.0) < 1e-14);
    const double ca = std::cos(angle), sa = std::sin(angle);
    for (std::size_t p = 0; p < 3; ++p) {
      const double ox = w.pebbles.offset_x[p], oy = w.pebbles.offset_y[p];
      const double scale = std::hypot(ox, oy) + 1e-300;
      CHECK(std::abs(w.pebbles.x[p] - (w.bodies.x[0] + ca * ox - sa * oy)) < 1e-9 * scale);
      CHECK(std::abs(w.pebbles.y[p] - (w.bodies.y[0] + sa * ox + ca * oy)) < 1e-9 * scale);
    }
    const double t = cs.dt * cs.steps;
    CHECK(w.bodies.x[0] == Approx(vx * t).epsilon(1e-12));
    CHECK(w.bodies.y[0] == Approx(vy * t).epsilon(1e-12));
  }
}

// ----- H. Resting column -------------------------------------------------------------------------

namespace {

constexpr double kColumnGravity = 9.81;  // m/s^2

// Ten disks stacked on a floor, gravity, local damping 0.7 to settle fast, stepped for 3 s (over
// 100 periods of the column's slowest mode, 2 pi / 267 rad/s, each damping it strongly).
World settled_column_of_ten() {
  const double kn = 1e6;
  WorldDef def =
      test::one_material_def(test::material("m", kDensity, kn, 0.5 * kn, 0.5, 0.7), kRadius, 1.0);
  def.gravity = {0.0, -kColumnGravity};
  def.walls = {test::wall("floor", "m", -0.5, 0.0, 0.5, 0.0)};
  World w = build_world(def);
  for (int k = 0; k < 10; ++k)
    add_body(w, 0, 0.0, kRadius + 2.0 * kRadius * k, 0.0);
  while (w.progress.time < 3.0)
    step(w);
  return w;
}

}  // namespace

TEST_CASE("H: resting column of 10 disks: floor force = total weight", "[verification]") {
  gf::test::ScopedThreads threads(1);
  // The settled column is static: the floor receives the total weight, force_y = -10 m g (1e-6
  // relative, as the task asks; the residual is the remaining m a of the settling, far below
  // that), force_x = 0 (the column is exactly vertical: every normal is (0, 1) to rounding), and
  // contact k (between disks k, k+1) carries the weight of the 9 - k disks above it.
  const double g = kColumnGravity;
  World w = settled_column_of_ten();
  const double m = disk_mass();
  const double weight = 10.0 * m * g;
  CHECK(w.walls.force_y[0] == Approx(-weight).epsilon(1e-6));
  CHECK(std::abs(w.walls.force_x[0]) < 1e-9 * weight);
  double max_speed = 0.0;
  for (std::size_t b = 0; b < w.bodies.size(); ++b)
    max_speed = std::max(max_speed, std::hypot(w.bodies.vx[b], w.bodies.vy[b]));
  CHECK(max_speed < 1e-6);
  for (std::uint32_t k = 0; k + 1 < 10; ++k) {
    const long pair = test::find_pair(w, k, k + 1);
    REQUIRE(pair >= 0);
    CHECK(w.pairs.normal_force[static_cast<std::size_t>(pair)] ==
          Approx((9.0 - k) * m * g).epsilon(1e-6));
  }
}

TEST_CASE("H: the surface height counts the bodies of the pack, not one in flight above it",
          "[verification]") {
  gf::test::ScopedThreads threads(1);
  // The column of H at rest, then a disk released 0.5 m above it (as a dust disk bouncing on a
  // pack's surface is, most of the time). The surface is the column's top pebble, y + r of disk 9
  // (a few nm below 20 r from the springs' compression); counting every body would give the
  // disk in flight instead.
  World w = settled_column_of_ten();
  const double column_top = w.pebbles.y[9] + kRadius;
  add_body(w, 0, 0.5 * kRadius, column_top + 0.5, 0.0);
  step(w);
  const std::vector<std::uint8_t> touching = bodies_touching(w);
  CHECK(touching[10] == 0);
  CHECK(touching[0] == 1);
  CHECK(touching[9] == 1);
  // One column over the disks' width: its top is the column's, to the one step's settling (the
  // column is at rest: < 1e-9 m).
  CHECK(surface_height(w, touching, -2.0 * kRadius, 2.0 * kRadius, 1) ==
        Approx(column_top).margin(1e-9));
  const std::vector<std::uint8_t> everyone(w.bodies.size(), 1);
  CHECK(surface_height(w, everyone, -2.0 * kRadius, 2.0 * kRadius, 1) > column_top + 0.49);
}

// ----- I. Energy conservation
// ---------------------------------------------------------------------

TEST_CASE("I: the leapfrog invariant of a compressed 1D chain is exact", "[verification]") {
  gf::test::ScopedThreads threads(1);
  // Ten disks in a row between two walls, all contacts pre-compressed (1 % of r), small random
  // velocities along the row: a linear system (normals fixed along x, contacts never open). For
  // a quadratic potential the leapfrog conserves Q = sum 0.5 m v(n-1/2).v(n+1/2) + U(x_n)
  // exactly, so any deviation beyond rounding means the integrator or the forces are not the
  // plain central-difference scheme. Default safety factor, 1e5 steps. Tolerance 1e-10
  // relative (rounding of ~1e5 steps; measured 2.5e-12).
  const double kn = 1e5, r = 0.005, eps = 0.01;
  const int n = 10;
  WorldDef def = test::one_material_def(test::material("m", kDensity, kn, 0.0), r, 1.0);
  const double d = 2.0 * r * (1.0 - eps);
  const double length = 2.0 * r * (1.0 - eps) + (n - 1) * d;
  def.walls = {test::wall("left", "m", 0.0, -0.05, 0.0, 0.05),
               test::wall("right", "m", length, 0.05, length, -0.05)};
  World w = build_world(def);
  std::mt19937_64 rng(5);
  std::normal_distribution<double> normal(0.0, 1.0);
  for (int i = 0; i < n; ++i)
    add_body(w, 0, r * (1.0 - eps) + i * d, 0.0, 0.0, 0.01 * normal(rng));
  const double q0 = leapfrog_energy(w, kn);
  double worst = 0.0;
  for (int k = 0; k < 1000; ++k) {
    advance(w, 99);
    worst = std::max(worst, std::abs(leapfrog_energy(w, kn) - q0) / q0);
  }
  CHECK(worst < 1e-10);
}

TEST_CASE("I: undamped frictionless pack of 200 disks conserves energy", "[verification]") {
  gf::test::ScopedThreads threads(1);
  // 200 disks (r = 5 mm) in a triangular lattice, 20 x 10, pre-compressed by 1 % of the
  // diameter inside a box, with random velocities (sigma 0.02 m/s per component, kinetic energy
  // ~2 % of the total): a frictionless, undamped, gravity-free pack whose contacts stay
  // (almost all) closed. Default safety factor (0.25), 1e5 steps.
  // Energy = kinetic (translation + rotation, in the leapfrog measure above) + 0.5 kn delta^2
  // over all touching pebble pairs and pebble-wall pairs, by brute force from positions.
  // Drift = mean over the last 10 % of 500 samples minus mean over the first 10 %, relative to
  // the initial energy: < 1e-3 (the task's 0.1 %). The sampled energy also carries an O(dt^2)
  // bias that depends on how the vibration energy is spread over the modes (it shifts as the
  // initial state thermalises; measured drift 2e-4, scaling with dt^2).
  // Note: a collisional (gas-like) pack does not meet this at the default safety factor, see
  // the report: ~11 steps per binary contact give a 0.2-2 % energy error per collision.
  const double kn = 1e5, r = 0.005, eps = 0.01;
  WorldDef def = test::one_material_def(test::material("m", kDensity, kn, 0.0), r, 1.0);
  const int nx = 20, ny = 10;
  const double d = 2.0 * r * (1.0 - eps);
  const double wall_overlap = r * eps * std::sqrt(3.0);
  const double row = d * std::sqrt(3.0) / 2.0;
  const double width = 2.0 * (r - wall_overlap) + (nx - 0.5) * d;
  const double height = 2.0 * (r - wall_overlap) + (ny - 1) * row;
  def.walls.clear();
  test::add_box(def, "m", 0.0, 0.0, width, height);
  def.domain_min = {-0.01, -0.01};
  def.domain_max = {width + 0.01, height + 0.01};
  World w = build_world(def);
  std::mt19937_64 rng(11);
  std::normal_distribution<double> normal(0.0, 1.0);
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i)
      add_body(w, 0, (r - wall_overlap) + i * d + (j % 2) * 0.5 * d, (r - wall_overlap) + j * row,
               0.0, 0.02 * normal(rng), 0.02 * normal(rng));
  REQUIRE(w.bodies.size() == 200);
  std::vector<double> energy;
  for (int k = 0; k < 500; ++k) {
    energy.push_back(leapfrog_energy(w, kn));
    advance(w, 199);
  }
  REQUIRE(w.progress.step_count == 100000);
  double first = 0.0, last = 0.0;
  for (int k = 0; k < 50; ++k) {
    first += energy[static_cast<std::size_t>(k)] / 50.0;
    last += energy[static_cast<std::size_t>(450 + k)] / 50.0;
  }
  INFO("E0 = " << energy[0] << ", drift = " << (last - first) / energy[0]);
  CHECK(std::abs(last - first) < 1e-3 * energy[0]);
  // Nothing escaped and everything stayed finite.
  for (std::size_t b = 0; b < w.bodies.size(); ++b) {
    CHECK(std::isfinite(w.bodies.x[b]));
    CHECK((w.bodies.x[b] > 0.0 && w.bodies.x[b] < width && w.bodies.y[b] > 0.0 &&
           w.bodies.y[b] < height));
  }
}
