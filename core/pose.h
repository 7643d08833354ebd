// A pebble's world position from its body's pose: the one formula every placement uses (the
// integrator's passes, the dust's compact copy, positions set from outside the step).
#pragma once

namespace gf {

struct Position {
  double x, y;  // m
};

// The pebble at offset (offset_x, offset_y) in the body frame (m) of a body at (body_x, body_y)
// (m) whose angle has cos c and sin s.
inline __attribute__((always_inline)) Position pebble_position(double body_x, double body_y,
                                                               double c, double s, double offset_x,
                                                               double offset_y) {
  return {body_x + c * offset_x - s * offset_y, body_y + s * offset_x + c * offset_y};
}

}  // namespace gf
