// Contact kinematics against hand-worked values: one TEST_CASE per situation of Feng & Yuan 2019,
// section 3.2 (Eq. 3-21) plus the incremental displacement of section 3.3 (Eq. 22-23).
//
// Every expected value below is a literal worked out by hand (arithmetic in the comments); the
// functions under test are never used to produce an expectation.
//
// Conventions (contact/kinematics.h):
//   n points from side a to side b, t = (-n_y, n_x);
//   dv_c = (v_a + omega_a x r_a) - (v_b + omega_b x r_b), r = contact point - centre (or pivot);
//   omega x r = omega (-r_y, r_x).
// Two identities used in the comments: with (r x n) = r_x n_y - r_y n_x,
//   (omega x r) . n = omega (-r_y n_x + r_x n_y) = omega (r x n),
//   (omega x r) . t = omega ( r_y n_y + r_x n_x) = omega (r . n).
//
// Tolerance (all cases 1-5): 1e-12 relative, 1e-13 absolute. Most cases use n = (0.6, 0.8) so the
// normal is not axis-aligned (catches swapped components or a wrong sign of t). 0.6, 0.8 and
// similar decimals are not exact in binary64, so each result carries a few ulp of rounding
// (~1e-16 relative on O(1) values; the absolute part covers expected zeros, where cancellation
// leaves ~1e-16). 1e-12 is four orders above that and many orders below the smallest difference
// any wrong formula would make here (>= 0.2 m/s). Case 6 uses dyadic numbers and is exact.

#include <catch2/catch.hpp>

#include <cmath>

#include "contact/kinematics.h"

namespace {

using gf::contact::Vec2;

Approx near(double expected) {
  return Approx(expected).epsilon(1e-12).margin(1e-13);
}

void check_vec(const Vec2& actual, double x, double y) {
  CHECK(actual.x() == near(x));
  CHECK(actual.y() == near(y));
}

}  // namespace

TEST_CASE("kinematics: pebbles of two clumps (Eq. 3-8)", "[kinematics]") {
  using namespace gf::contact;
  // Tolerance: 1e-12 relative / 1e-13 absolute (see file header).
  const Vec2 n(0.6, 0.8);
  // t = (-n_y, n_x) = (-0.8, 0.6)
  check_vec(tangent_of(n), -0.8, 0.6);

  // Clump a: centroid (0, 0), contact point c = (1, 2) on one of its pebbles, off the centroid:
  //   r_a = c - x_a = (1, 2); r_a . n = 0.6 + 1.6 = 2.2; r_a x n = 1*0.8 - 2*0.6 = -0.4 (!= 0, so
  //   r_a is not parallel to n).
  // Clump b: centroid (3, 1): r_b = c - x_b = (-2, 1); r_b . n = -1.2 + 0.8 = -0.4;
  //   r_b x n = -2*0.8 - 1*0.6 = -2.2 (not parallel to n). (x_b - c) . n = 0.4 > 0: b lies on the
  //   +n side of the contact, as n from a to b requires.
  const Vec2 ra(1.0, 2.0), rb(-2.0, 1.0);
  const Vec2 va(1.0, -2.0), vb(-0.5, 0.25);
  const double wa = 3.0, wb = -2.0;

  // Eq. 3: v_ca = v_a + w_a x r_a; w_a x r_a = 3 (-2, 1) = (-6, 3); v_ca = (1-6, -2+3) = (-5, 1).
  check_vec(point_velocity(va, wa, ra), -5.0, 1.0);
  // Eq. 4: w_b x r_b = -2 (-1, -2) = (2, 4); v_cb = (-0.5+2, 0.25+4) = (1.5, 4.25).
  check_vec(point_velocity(vb, wb, rb), 1.5, 4.25);

  const RelativeVelocity rv = relative_velocity(va, wa, ra, vb, wb, rb, n);
  // Eq. 5-6: dv_c = v_ca - v_cb = (-5-1.5, 1-4.25) = (-6.5, -3.25).
  check_vec(rv.full, -6.5, -3.25);
  // Eq. 7: dv_n = dv_c . n = -6.5*0.6 + (-3.25)*0.8 = -3.9 - 2.6 = -6.5.
  //   Term by term: (v_a - v_b) = (1.5, -2.25), . n = 0.9 - 1.8 = -0.9;
  //   (w_a x r_a) . n = w_a (r_a x n) = 3*(-0.4) = -1.2; (w_b x r_b) . n = -2*(-2.2) = 4.4;
  //   -0.9 + (-1.2) - 4.4 = -6.5. (Negative: the contact points are separating.)
  CHECK(rv.normal == near(-6.5));
  // Eq. 8: dv_t = dv_c . t = -6.5*(-0.8) + (-3.25)*0.6 = 5.2 - 1.95 = 3.25.
  //   Term by term: (v_a - v_b) . t = -1.2 - 1.35 = -2.55; (w_a x r_a) . t = w_a (r_a . n) =
  //   3*2.2 = 6.6; (w_b x r_b) . t = -2*(-0.4) = 0.8; -2.55 + 6.6 - 0.8 = 3.25.
  CHECK(rv.tangential == near(3.25));

  // The paper's ellipse-angle form. Eq. 7-8 write the rotation terms as
  //   w_a |r_a| sin(alpha) (normal) and w_a |r_a| cos(alpha) (tangential),
  // with alpha the angle between r_a and n. From the identities in the file header, this equals
  // the general projection exactly when alpha is the SIGNED angle measured counter-clockwise FROM
  // r_a TO n: r x n = |r| sin(alpha), r . n = |r| cos(alpha). Measured from n to r, sin flips sign.
  // Here: |r_a| = sqrt(5), sin(alpha) = -0.4/sqrt(5), cos(alpha) = 2.2/sqrt(5), so
  //   w_a |r_a| sin(alpha) = 3 * (-0.4) = -1.2 = (w_a x r_a) . n (negative: r_a lies
  //   counter-clockwise of n, so alpha < 0), and w_a |r_a| cos(alpha) = 6.6 = (w_a x r_a) . t.
  // The angle is computed independently with atan2 (not by the code under test).
  const double alpha = std::atan2(n.y(), n.x()) - std::atan2(ra.y(), ra.x());
  CHECK(alpha < 0.0);
  CHECK(wa * std::sqrt(5.0) * std::sin(alpha) == near(-1.2));
  CHECK(wa * std::sqrt(5.0) * std::cos(alpha) == near(6.6));
  CHECK(cross(wa, ra).dot(n) == near(-1.2));
  CHECK(cross(wa, ra).dot(tangent_of(n)) == near(6.6));
  // Same for b: beta from r_b to n, |r_b| = sqrt(5), sin(beta) = -2.2/sqrt(5),
  //   w_b |r_b| sin(beta) = -2 * (-2.2) = 4.4 = (w_b x r_b) . n; Eq. 7 subtracts it.
  const double beta = std::atan2(n.y(), n.x()) - std::atan2(rb.y(), rb.x());
  CHECK(wb * std::sqrt(5.0) * std::sin(beta) == near(4.4));
  CHECK(wb * std::sqrt(5.0) * std::cos(beta) == near(0.8));
  CHECK(cross(wb, rb).dot(n) == near(4.4));
}

TEST_CASE("kinematics: disk against a clump (Eq. 9-11)", "[kinematics]") {
  using namespace gf::contact;
  // Tolerance: 1e-12 relative / 1e-13 absolute (see file header); the disk's normal rotation term
  // is an exact 0 by hand and ~1e-16 in doubles, covered by the absolute part.
  const Vec2 n(0.6, 0.8);  // t = (-0.8, 0.6)

  // Disk a: centre (0, 0), radius R_a = 0.5; contact point c = x_a + R_a n = (0.3, 0.4), so
  // r_a = (0.3, 0.4) = R_a n, parallel to n.
  const Vec2 ra(0.3, 0.4);
  const Vec2 va(2.0, 1.0);
  const double wa = 4.0;
  // w_a x r_a = 4 (-0.4, 0.3) = (-1.6, 1.2) = w_a R_a t = 2 (-0.8, 0.6): purely tangential.
  //   . n = -1.6*0.6 + 1.2*0.8 = -0.96 + 0.96 = 0;  . t = 1.28 + 0.72 = 2.0 = w_a R_a.
  CHECK(cross(wa, ra).dot(n) == near(0.0));
  CHECK(cross(wa, ra).dot(tangent_of(n)) == near(2.0));

  // Clump b: centroid x_b = c - r_b = (1.3, -0.1), lever r_b = (-1, 0.5) (a pebble off the
  // centroid): r_b . n = -0.6 + 0.4 = -0.2, r_b x n = -1*0.8 - 0.5*0.6 = -1.1.
  const Vec2 rb(-1.0, 0.5);
  const Vec2 vb(0.5, -1.0);
  const double wb = 2.0;
  // w_b x r_b = 2 (-0.5, -1) = (-1, -2); . n = w_b (r_b x n) = -2.2; . t = w_b (r_b . n) = -0.4.

  const RelativeVelocity rv = relative_velocity(va, wa, ra, vb, wb, rb, n);
  // Eq. 9: dv_c = (v_a - v_b) + (w_a x r_a - w_b x r_b)
  //   = (1.5, 2) + (-1.6, 1.2) - (-1, -2) = (1.5-1.6+1, 2+1.2+2) = (0.9, 5.2).
  check_vec(rv.full, 0.9, 5.2);
  // Eq. 10: dv_n = (v_a - v_b) . n - w_b |r_b| sin(beta) = (0.9 + 1.6) - (-2.2) = 4.7.
  //   Check: dv_c . n = 0.9*0.6 + 5.2*0.8 = 0.54 + 4.16 = 4.7. No w_a term.
  CHECK(rv.normal == near(4.7));
  // Eq. 11: dv_t = (v_a - v_b) . t + w_a R_a - w_b |r_b| cos(beta) = (-1.2 + 1.2) + 2.0 - (-0.4)
  //   = 2.4. Check: dv_c . t = 0.9*(-0.8) + 5.2*0.6 = -0.72 + 3.12 = 2.4.
  CHECK(rv.tangential == near(2.4));

  // The disk's spin never reaches the normal part: with w_a = 0 the normal is still 4.7, and only
  // the tangential part loses w_a R_a = 2.0 (2.4 - 2.0 = 0.4).
  const RelativeVelocity still = relative_velocity(va, 0.0, ra, vb, wb, rb, n);
  CHECK(still.normal == near(4.7));
  CHECK(still.tangential == near(0.4));
}

TEST_CASE("kinematics: two disks of unequal radii (Eq. 12-14)", "[kinematics]") {
  using namespace gf::contact;
  // Tolerance: 1e-12 relative / 1e-13 absolute (see file header).
  const Vec2 n(0.6, 0.8);  // t = (-0.8, 0.6)

  // Disk a: centre (0, 0), R_a = 0.5, c = (0.3, 0.4), r_a = +R_a n = (0.3, 0.4).
  // Disk b: R_b = 0.25, centre x_b = c + R_b n = (0.45, 0.6), r_b = c - x_b = -R_b n = (-0.15,
  // -0.2). The two levers point in opposite directions along n and have different lengths.
  const Vec2 ra(0.3, 0.4), rb(-0.15, -0.2);
  const Vec2 va(1.0, 0.5), vb(-1.0, 1.0);
  const double wa = 2.0, wb = 8.0;
  // w_a x r_a = 2 (-0.4, 0.3) = (-0.8, 0.6) = +w_a R_a t = 1.0 t.
  // w_b x r_b = 8 (0.2, -0.15) = (1.6, -1.2) = -w_b R_b t = -2.0 t.
  // (v_a - v_b) = (2, -0.5): . n = 1.2 - 0.4 = 0.8; . t = -1.6 - 0.3 = -1.9.

  const RelativeVelocity rv = relative_velocity(va, wa, ra, vb, wb, rb, n);
  // Eq. 12 (general form): dv_c = (2, -0.5) + (-0.8, 0.6) - (1.6, -1.2) = (-0.4, 1.3).
  check_vec(rv.full, -0.4, 1.3);
  // Eq. 13: dv_n = (v_a - v_b) . n = 0.8. Check: -0.4*0.6 + 1.3*0.8 = -0.24 + 1.04 = 0.8.
  CHECK(rv.normal == near(0.8));
  // Eq. 14, correct form: dv_t = (v_a - v_b) . t + w_a R_a + w_b R_b = -1.9 + 1.0 + 2.0 = 1.1.
  //   Check: -0.4*(-0.8) + 1.3*0.6 = 0.32 + 0.78 = 1.1.
  CHECK(rv.tangential == near(1.1));

  // Rotation never enters the normal part (both levers are parallel to n): for any spins the
  // normal stays (v_a - v_b) . n = 0.8.
  for (const double sa : {-7.0, 0.0, 3.5}) {
    for (const double sb : {-1.25, 0.0, 11.0}) {
      CHECK(relative_velocity(va, sa, ra, vb, sb, rb, n).normal == near(0.8));
    }
  }

  // Eq. 12/14 as printed use ONE lever r for both disks: (w_a x r - w_b x r). Read with r = r_a,
  // that gives (w_a - w_b) R_a = (2 - 8)*0.5 = -3 and dv_t = -1.9 - 3 = -4.9, not 1.1: the b lever
  // is -R_b n, so the b spin ADDS w_b R_b to dv_t. The printed form is right only for equal radii
  // AND with the second r read as r_b = -r (then -w_b x r_b = +w_b R t). Unequal radii, as here,
  // show the difference; the library uses each body's own lever.
  CHECK(rv.tangential != near(-4.9));

  // Equal radii R = 0.5 (r_b = -r_a = (-0.3, -0.4)): dv_t = -1.9 + (w_a + w_b) R = -1.9 + 5 = 3.1.
  const RelativeVelocity eq = relative_velocity(va, wa, ra, vb, wb, Vec2(-0.3, -0.4), n);
  CHECK(eq.normal == near(0.8));
  CHECK(eq.tangential == near(3.1));
}

TEST_CASE("kinematics: clump against a rotating wall (Eq. 15-19)", "[kinematics]") {
  using namespace gf::contact;
  // Tolerance: 1e-12 relative / 1e-13 absolute (see file header).
  const Vec2 n(0.6, 0.8);  // from the clump (a) to the wall (b); t = (-0.8, 0.6)

  // Contact point c = (1, 2).
  // Clump a: centroid (0.5, 0): r_a = (0.5, 2); r_a . n = 0.3 + 1.6 = 1.9;
  //   r_a x n = 0.5*0.8 - 2*0.6 = -0.8 (not parallel to n).
  // Wall b: pivot (x_b, y_b) = (-1, 3), off the wall's line: r_w = c - pivot = (2, -1);
  //   r_w . n = 1.2 - 0.8 = 0.4 (!= 0, so the wall's rotation has a tangential part);
  //   r_w x n = 2*0.8 - (-1)*0.6 = 2.2.
  const Vec2 ra(0.5, 2.0), rw(2.0, -1.0);
  const Vec2 va(1.0, 1.0);
  const Vec2 vb(0.0, 0.0);  // the wall does not translate
  const double wa = -1.0, wb = 0.5;

  // Eq. 15: w_a x r_a = -1 (-2, 0.5) = (2, -0.5); v_ca = (3, 0.5).
  check_vec(point_velocity(va, wa, ra), 3.0, 0.5);
  // Eq. 16: v_cb = w_b x r_w = 0.5 (1, 2) = (0.5, 1).
  check_vec(point_velocity(vb, wb, rw), 0.5, 1.0);

  const RelativeVelocity rv = relative_velocity(va, wa, ra, vb, wb, rw, n);
  // Eq. 17: dv_c = v_a + w_a x r_a - w_b x r_w = (1+2-0.5, 1-0.5-1) = (2.5, -0.5).
  check_vec(rv.full, 2.5, -0.5);
  // Eq. 18 (normal): v_a . n = 0.6 + 0.8 = 1.4; (w_a x r_a) . n = w_a (r_a x n) = 0.8;
  //   (w_b x r_w) . n = w_b (r_w x n) = 1.1; dv_n = 1.4 + 0.8 - 1.1 = 1.1.
  //   Check: 2.5*0.6 + (-0.5)*0.8 = 1.5 - 0.4 = 1.1.
  //   (Eq. 18 prints "- w_a x r_a sin(alpha) + w_b x r_w", the opposite signs of Eq. 17; the
  //   library follows Eq. 17, consistent with Eq. 6.)
  CHECK(rv.normal == near(1.1));
  // Tangential, correct form: v_a . t = -0.8 + 0.6 = -0.2; (w_a x r_a) . t = w_a (r_a . n) = -1.9;
  //   (w_b x r_w) . t = w_b (r_w . n) = 0.5*0.4 = 0.2; dv_t = -0.2 - 1.9 - 0.2 = -2.3.
  //   Check: 2.5*(-0.8) + (-0.5)*0.6 = -2.0 - 0.3 = -2.3.
  CHECK(rv.tangential == near(-2.3));

  // TYPO in Eq. 19: it prints dv_t = v_a . t - w_a x r_a cos(alpha) with no wall term, i.e. it
  // drops -(w_b x r_w) . t. That term is nonzero whenever the pivot is off the wall's line
  // (r_w . n != 0), here 0.2 m/s. The printed form would give -0.2 - 1.9 = -2.1; the library
  // includes the wall term (v + omega x r on both sides) and gives -2.3.
  CHECK(cross(wb, rw).dot(tangent_of(n)) == near(0.2));
  CHECK(rv.tangential != near(-2.1));
  // The wall's own contribution to dv_t, isolated: with w_b = 0 the tangential part is -2.1, so
  // the library's wall term is -2.3 - (-2.1) = -0.2 = -(w_b x r_w) . t.
  const RelativeVelocity fixed_wall = relative_velocity(va, wa, ra, vb, 0.0, rw, n);
  CHECK(fixed_wall.tangential == near(-2.1));
  CHECK(rv.tangential - fixed_wall.tangential == near(-0.2));
}

TEST_CASE("kinematics: disk against a rotating wall (Eq. 20-21)", "[kinematics]") {
  using namespace gf::contact;
  // Tolerance: 1e-12 relative / 1e-13 absolute (see file header).
  const Vec2 n(0.6, 0.8);  // from the disk (a) to the wall (b); t = (-0.8, 0.6)

  // Disk a: centre (0, 0), R_a = 0.5, c = (0.3, 0.4), r_a = R_a n = (0.3, 0.4).
  // Wall b: pivot (1.3, -1.6), r_w = c - pivot = (-1, 2); r_w . n = -0.6 + 1.6 = 1.0;
  //   r_w x n = -1*0.8 - 2*0.6 = -2.0.
  const Vec2 ra(0.3, 0.4), rw(-1.0, 2.0);
  const Vec2 va(-1.0, 2.0);
  const Vec2 vb(0.0, 0.0);
  const double wa = 6.0, wb = -0.25;
  // w_a x r_a = 6 (-0.4, 0.3) = (-2.4, 1.8) = w_a R_a t = 3 t: . n = 0, . t = 3.
  // w_b x r_w = -0.25 (-2, -1) = (0.5, 0.25): . n = w_b (r_w x n) = 0.5, . t = w_b (r_w . n) =
  //   -0.25.
  // v_a . n = -0.6 + 1.6 = 1.0; v_a . t = 0.8 + 1.2 = 2.0.
  check_vec(point_velocity(vb, wb, rw), 0.5, 0.25);

  const RelativeVelocity rv = relative_velocity(va, wa, ra, vb, wb, rw, n);
  // dv_c = v_a + w_a x r_a - w_b x r_w = (-1-2.4-0.5, 2+1.8-0.25) = (-3.9, 3.55).
  check_vec(rv.full, -3.9, 3.55);
  // Eq. 20 (normal): v_a . n + 0 - (w_b x r_w) . n = 1.0 - 0.5 = 0.5.
  //   Check: -3.9*0.6 + 3.55*0.8 = -2.34 + 2.84 = 0.5.
  //   The disk's spin gives no normal term (lever along n). Eq. 20 prints "+ w_b x r_w . n";
  //   relative to Eq. 17 the sign of the wall term is flipped (it would give 1.5).
  CHECK(rv.normal == near(0.5));
  // Eq. 21 (tangential), correct form: v_a . t + w_a R_a - (w_b x r_w) . t = 2.0 + 3 + 0.25 = 5.25.
  //   Check: -3.9*(-0.8) + 3.55*0.6 = 3.12 + 2.13 = 5.25.
  //   Eq. 21 prints only v_a . t + w_a x r . t = 5.0: like Eq. 19 it drops the wall term
  //   (-0.25 here, so subtracting it adds 0.25).
  CHECK(rv.tangential == near(5.25));
  CHECK(rv.tangential != near(5.0));

  // Spin of the disk changes only the tangential part: w_a = 0 -> normal 0.5, tangential 2.25.
  const RelativeVelocity still = relative_velocity(va, 0.0, ra, vb, wb, rw, n);
  CHECK(still.normal == near(0.5));
  CHECK(still.tangential == near(2.25));
}

TEST_CASE("kinematics: incremental displacement and the leapfrog update (Eq. 22-23, 30-33)",
          "[kinematics]") {
  using namespace gf::contact;
  // Tolerance: none (exact equality). dv_n = -6.5, dv_t = 3.25 and dt = 2^-13 s are dyadic, so
  // each product is exact in binary64 and there is nothing to round.
  //
  // Eq. 30-33 are the leapfrog (velocity Verlet in staggered form) update: velocities at half
  // steps, positions and angles at whole steps,
  //   v(t + dt/2) = v(t - dt/2) + (sum F / m) dt,   x(t + dt) = x(t) + v(t + dt/2) dt,
  //   w(t + dt/2) = w(t - dt/2) + (sum M / I) dt,   theta(t + dt) = theta(t) + w(t + dt/2) dt.
  // TYPO in Eq. 33: it prints theta_a(t + dt) = theta_a(t) + v_a(t + dt/2) dt, with the
  // translational velocity v where the angular velocity w belongs (v is m/s, theta is rad: the
  // printed form is not even dimensionally consistent). grainflow uses theta += w dt.
  //
  // Eq. 22-23: dr_n = dv_n dt, dr_t = dv_t dt.
  const double dt = 1.0 / 8192.0;  // 2^-13 s = 1.220703125e-4 s
  const RelativeVelocity rv{Vec2(-6.5, -3.25), -6.5, 3.25};
  const DisplacementIncrement d = displacement_increment(rv, dt);
  // dr_n = -6.5 / 8192 = -0.00079345703125 m; dr_t = 3.25 / 8192 = 0.000396728515625 m.
  CHECK(d.normal == -0.00079345703125);
  CHECK(d.tangential == 0.000396728515625);
  // Zero step, zero increment.
  const DisplacementIncrement d0 = displacement_increment(rv, 0.0);
  CHECK(d0.normal == 0.0);
  CHECK(d0.tangential == 0.0);
  // The increments are taken from the projected parts, not from the full vector: with a full
  // vector that disagrees, the result is unchanged.
  const RelativeVelocity odd{Vec2(100.0, -100.0), -6.5, 3.25};
  const DisplacementIncrement d2 = displacement_increment(odd, dt);
  CHECK(d2.normal == -0.00079345703125);
  CHECK(d2.tangential == 0.000396728515625);
}
