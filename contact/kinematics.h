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
#pragma once

#include <Eigen/Core>

namespace gf::contact {

using Vec2 = Eigen::Vector2d;

// omega x r for a rotation about z in the plane.
inline Vec2 cross(double omega, const Vec2& r) {
  return {-omega * r.y(), omega * r.x()};
}

// Scalar z-component of r x f (torque of force f applied at lever r).
inline double cross(const Vec2& r, const Vec2& f) {
  return r.x() * f.y() - r.y() * f.x();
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

// Relative velocity of side a with respect to side b at the contact point.
//   va, omega_a, ra: velocity, angular velocity and lever (contact point - centre) of a;
//   likewise for b. For a wall, vb is its translation velocity, omega_b its angular velocity
//   and rb = contact point - pivot (Eq. 16: v_cb = omega_b x r_w).
inline RelativeVelocity relative_velocity(const Vec2& va, double omega_a, const Vec2& ra,
                                          const Vec2& vb, double omega_b, const Vec2& rb,
                                          const Vec2& n) {
  const Vec2 dv = point_velocity(va, omega_a, ra) - point_velocity(vb, omega_b, rb);
  return {dv, dv.dot(n), dv.dot(tangent_of(n))};
}

// Incremental displacements over a step (Eq. 22-23): dr_n = dv_n dt, dr_t = dv_t dt.
struct DisplacementIncrement {
  double normal, tangential;  // m
};
inline DisplacementIncrement displacement_increment(const RelativeVelocity& rv, double dt) {
  return {rv.normal * dt, rv.tangential * dt};
}

}  // namespace gf::contact
