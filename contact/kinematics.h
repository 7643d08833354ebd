// Contact kinematics: the velocity of the contact point on each side and its normal and
// tangential parts (Feng & Yuan 2019, Eq. 3-21), in the general rigid-body form v + omega x r.
//
// Conventions used everywhere in grainflow:
//   - n is the unit normal pointing from side a to side b (from a pebble to its partner or wall);
//   - t = (-n_y, n_x), n rotated a quarter turn counter-clockwise;
//   - the relative velocity is that of a with respect to b at the contact point c:
//         dv_c = (v_a + omega_a x r_a) - (v_b + omega_b x r_b),  r_a = c - x_a, r_b = c - x_b
//     (Eq. 5-6, 9, 12, 17), so dv_n = dv_c . n > 0 when the two approach;
//   - in 2D omega x r = omega (-r_y, r_x).
// The paper writes the same quantity with ellipse angles alpha, beta (Eq. 7-8, 10-11, 18-19); the
// projection of omega x r on n and t is the general form of those terms, with alpha the signed
// angle measured counter-clockwise from r to n: (omega x r) . n = omega |r| sin(alpha). Several
// printed forms are not general: Eq. 12/14 use one lever r for both disks (right only for equal
// radii); Eq. 18 flips the signs of both rotation terms relative to Eq. 17 and Eq. 20 that of the
// wall term; Eq. 19 and 21 drop the wall's rotation term omega_b x r_w; Eq. 33 writes the
// translational velocity v where the angular velocity omega belongs (theta += omega dt).
// grainflow uses the general form throughout; tests/test_kinematics.cpp checks it against hand
// values and shows where the printed forms differ. n must be a unit vector.
//
// This file is the one copy of the kinematics: the scalar kernels (contact/forces.cpp: pebble
// pairs and walls) and the vectorized disk and pebble kernels (contact/vector_kernels.cpp) call
// contact_point, relative_normal_tangential and disk_normal_tangential below; the vector forms
// (relative_velocity) are built on them.
#pragma once

#include <Eigen/Core>

namespace gf::contact {

// ----- The evaluator every contact kernel runs --------------------------------------------------
// Plain doubles, inline: the scalar kernels and the vectorized ones (contact/vector_kernels.cpp,
// whose loops they are inlined into) compute a contact with these very operations, in this order,
// so that the tested formulas are the ones every kernel runs and the kernels' bits agree.

// The contact point in the middle of the overlap, from side a's pebble centre (m) along the unit
// normal n (a to b): c = p_a + n (r_a - overlap / 2).
struct ContactPoint {
  double x, y;
};
inline __attribute__((always_inline)) ContactPoint contact_point(double pa_x, double pa_y,
                                                                 double nx, double ny,
                                                                 double radius_a, double overlap) {
  const double to_contact = radius_a - 0.5 * overlap;
  return {pa_x + nx * to_contact, pa_y + ny * to_contact};
}

// The relative velocity of a with respect to b at the contact point, its normal part dv . n
// (positive while approaching) and its tangential part dv . t, t = (-n_y, n_x) (m/s). Each side
// moves with v + omega x r, omega x r = omega (-r_y, r_x), r its lever from its centroid (for a
// wall, from its pivot) to the contact point.
struct NormalTangential {
  double normal, tangential;
};
inline __attribute__((always_inline)) NormalTangential relative_normal_tangential(
    double va_x, double va_y, double omega_a, double ra_x, double ra_y, double vb_x, double vb_y,
    double omega_b, double rb_x, double rb_y, double nx, double ny) {
  const double dvx = (va_x - omega_a * ra_y) - (vb_x - omega_b * rb_y);
  const double dvy = (va_y + omega_a * ra_x) - (vb_y + omega_b * rb_x);
  return {dvx * nx + dvy * ny, dvx * -ny + dvy * nx};
}

// The same for two disks whose levers lie along the normal: r_a = l_a n, r_b = -l_b n, with
// l = radius - overlap / 2, so omega x r contributes omega_a l_a + omega_b l_b along t and nothing
// along n. Rounded differently from the general form (agreeing to rounding).
inline __attribute__((always_inline)) NormalTangential disk_normal_tangential(
    double va_x, double va_y, double omega_a, double lever_a, double vb_x, double vb_y,
    double omega_b, double lever_b, double nx, double ny) {
  const double dvx = va_x - vb_x, dvy = va_y - vb_y;
  return {dvx * nx + dvy * ny, dvy * nx - dvx * ny + omega_a * lever_a + omega_b * lever_b};
}

// The force on side a, -F_n n + F_s t (side b receives the opposite), and its moments r x f are
// written out in each kernel: g++ 12 turns a two-component helper's result into one packed
// fused multiply-add-subtract (vfmaddsub) even under -ffp-contract=off, which rounds differently.

// The moment of force f at lever r about z: r x f (N m/m).
inline __attribute__((always_inline)) double moment(double r_x, double r_y, double f_x,
                                                    double f_y) {
  return r_x * f_y - r_y * f_x;
}

// ----- The same in vector form, for tests and the readers of the paper's equations ----------

using Vec2 = Eigen::Vector2d;

// omega x r for a rotation about z in the plane.
inline Vec2 cross(double omega, const Vec2& r) {
  return {-omega * r.y(), omega * r.x()};
}

// Scalar z-component of r x f (torque of force f applied at lever r).
inline double cross(const Vec2& r, const Vec2& f) {
  return moment(r.x(), r.y(), f.x(), f.y());
}

inline Vec2 tangent_of(const Vec2& n) {
  return {-n.y(), n.x()};
}

// Velocity of the material point at lever r from the centre of a body (v, omega): Eq. 3, 4, 15.
inline Vec2 point_velocity(const Vec2& v, double omega, const Vec2& r) {
  return v + cross(omega, r);
}

struct RelativeVelocity {
  Vec2 full;          // dv_c (m/s)
  double normal;      // dv_c . n, positive while approaching (m/s)
  double tangential;  // dv_c . t (m/s)
};

// Relative velocity of side a with respect to b at the contact point.
//   va, omega_a, ra: velocity, angular velocity and lever (contact point - centre) of a;
//   likewise for b. For a wall, vb is its translation velocity, omega_b its angular velocity
//   and rb = contact point - pivot (Eq. 16: v_cb = omega_b x r_w).
// Its normal and tangential parts are relative_normal_tangential's.
inline RelativeVelocity relative_velocity(const Vec2& va, double omega_a, const Vec2& ra,
                                          const Vec2& vb, double omega_b, const Vec2& rb,
                                          const Vec2& n) {
  const Vec2 dv = point_velocity(va, omega_a, ra) - point_velocity(vb, omega_b, rb);
  const NormalTangential nt =
      relative_normal_tangential(va.x(), va.y(), omega_a, ra.x(), ra.y(), vb.x(), vb.y(), omega_b,
                                 rb.x(), rb.y(), n.x(), n.y());
  return {dv, nt.normal, nt.tangential};
}

// Incremental displacements over a step (Eq. 22-23): dr_n = dv_n dt, dr_t = dv_t dt.
struct DisplacementIncrement {
  double normal, tangential;  // m
};
inline DisplacementIncrement displacement_increment(const RelativeVelocity& rv, double dt) {
  return {rv.normal * dt, rv.tangential * dt};
}

}  // namespace gf::contact
