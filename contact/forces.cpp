#include "contact/forces.h"

#include <cmath>

#include "contact/kinematics.h"
#include "contact/linear.h"

namespace gf {

namespace {

// Raw column pointers for the kernels: the loops below touch nothing else.
struct ForceView {
  const double *px, *py, *radius;
  const double *bx, *by, *bvx, *bvy, *bomega, *inv_mass;
  double *fx, *fy, *torque;
  const PairParams* pair_params;
  const PairParams* wall_params;
  double dt;
};

ForceView make_view(World& w) {
  return {w.pebbles.x.data(),
          w.pebbles.y.data(),
          w.pebbles.radius.data(),
          w.bodies.x.data(),
          w.bodies.y.data(),
          w.bodies.vx.data(),
          w.bodies.vy.data(),
          w.bodies.omega.data(),
          w.bodies.inv_mass.data(),
          w.bodies.fx.data(),
          w.bodies.fy.data(),
          w.bodies.torque.data(),
          w.materials.pairs.data(),
          w.materials.wall_pairs.data(),
          w.settings.dt};
}

// One pebble-pebble candidate k of the pair list.
template <bool Viscous>
inline void pebble_pair_force(const ForceView& v, PairList& pl, std::size_t k) {
  const std::uint32_t a = pl.pebble_a[k], b = pl.pebble_b[k];
  const double dx = v.px[b] - v.px[a], dy = v.py[b] - v.py[a];
  const double radius_sum = v.radius[a] + v.radius[b];
  const double distance2 = dx * dx + dy * dy;
  if (distance2 >= radius_sum * radius_sum) {  // apart: the history is dropped
    pl.shear[k] = 0.0;
    pl.normal_force[k] = 0.0;
    pl.sliding[k] = 0;
    return;
  }
  const std::uint32_t body_a = pl.body_a[k], body_b = pl.body_b[k];
  const double distance = std::sqrt(distance2);
  // Coincident centres have no direction; any unit normal keeps the force finite.
  const double nx = distance > 0.0 ? dx / distance : 1.0;
  const double ny = distance > 0.0 ? dy / distance : 0.0;
  const double overlap = radius_sum - distance;
  // Contact point in the middle of the overlap.
  const double to_contact = v.radius[a] - 0.5 * overlap;
  const double cx = v.px[a] + nx * to_contact, cy = v.py[a] + ny * to_contact;
  const contact::Vec2 lever_a{cx - v.bx[body_a], cy - v.by[body_a]};
  const contact::Vec2 lever_b{cx - v.bx[body_b], cy - v.by[body_b]};
  const contact::Vec2 normal{nx, ny};
  const contact::RelativeVelocity rv =
      contact::relative_velocity({v.bvx[body_a], v.bvy[body_a]}, v.bomega[body_a], lever_a,
                                 {v.bvx[body_b], v.bvy[body_b]}, v.bomega[body_b], lever_b, normal);
  double effective_mass = 0.0;
  if constexpr (Viscous) effective_mass = 1.0 / (v.inv_mass[body_a] + v.inv_mass[body_b]);
  const contact::LinearContactForce f =
      contact::linear_contact<Viscous>(v.pair_params[pl.params[k]], overlap, rv.normal,
                                       rv.tangential, pl.shear[k], v.dt, effective_mass);
  pl.shear[k] = f.shear_spring;
  pl.normal_force[k] = f.normal;
  pl.sliding[k] = f.sliding;
  // Force on a: pushed back along -n, shear along t = (-ny, nx).
  const double force_x = -f.normal * nx - f.shear * ny;
  const double force_y = -f.normal * ny + f.shear * nx;
  v.fx[body_a] += force_x;
  v.fy[body_a] += force_y;
  v.torque[body_a] += lever_a.x() * force_y - lever_a.y() * force_x;
  v.fx[body_b] -= force_x;
  v.fy[body_b] -= force_y;
  v.torque[body_b] -= lever_b.x() * force_y - lever_b.y() * force_x;
}

// One pebble-wall candidate k. The wall is side b; its point velocity is v_w + omega_w x r_w.
template <bool Viscous>
inline void wall_pair_force(const ForceView& v, const Walls& walls, PairList& pl, std::size_t k) {
  const std::uint32_t a = pl.wall_pebble[k];
  const std::uint16_t wall = pl.wall_index[k];
  const double ex = walls.x1[wall] - walls.x0[wall], ey = walls.y1[wall] - walls.y0[wall];
  const double px = v.px[a], py = v.py[a], radius = v.radius[a];
  const double t_raw =
      ((px - walls.x0[wall]) * ex + (py - walls.y0[wall]) * ey) / (ex * ex + ey * ey);
  // Beyond an end point the pebble touches the corner only if that end point is free.
  const bool outside =
      (t_raw < 0.0 && !walls.cap_start[wall]) || (t_raw > 1.0 && !walls.cap_end[wall]);
  const double t = std::clamp(t_raw, 0.0, 1.0);
  const double dx = walls.x0[wall] + t * ex - px, dy = walls.y0[wall] + t * ey - py;
  const double distance2 = dx * dx + dy * dy;
  if (outside || distance2 >= radius * radius) {
    pl.wall_shear[k] = 0.0;
    pl.wall_normal_force[k] = 0.0;
    pl.wall_sliding[k] = 0;
    pl.wall_force_x[k] = 0.0;
    pl.wall_force_y[k] = 0.0;
    return;
  }
  const std::uint32_t body = pl.wall_body[k];
  const double distance = std::sqrt(distance2);
  double nx, ny;
  if (distance > 0.0) {
    nx = dx / distance;
    ny = dy / distance;
  } else {  // centre on the wall line: push along the wall's left normal
    const double length = std::sqrt(ex * ex + ey * ey);
    nx = ey / length;
    ny = -ex / length;
  }
  const double overlap = radius - distance;
  const double to_contact = radius - 0.5 * overlap;
  const double cx = px + nx * to_contact, cy = py + ny * to_contact;
  const contact::Vec2 lever_a{cx - v.bx[body], cy - v.by[body]};
  const contact::Vec2 lever_wall{cx - walls.pivot_x[wall], cy - walls.pivot_y[wall]};
  const contact::RelativeVelocity rv = contact::relative_velocity(
      {v.bvx[body], v.bvy[body]}, v.bomega[body], lever_a, {walls.vx[wall], walls.vy[wall]},
      walls.omega[wall], lever_wall, {nx, ny});
  double effective_mass = 0.0;
  if constexpr (Viscous) effective_mass = 1.0 / v.inv_mass[body];
  const contact::LinearContactForce f =
      contact::linear_contact<Viscous>(v.wall_params[pl.wall_params[k]], overlap, rv.normal,
                                       rv.tangential, pl.wall_shear[k], v.dt, effective_mass);
  pl.wall_shear[k] = f.shear_spring;
  pl.wall_normal_force[k] = f.normal;
  pl.wall_sliding[k] = f.sliding;
  const double force_x = -f.normal * nx - f.shear * ny;
  const double force_y = -f.normal * ny + f.shear * nx;
  v.fx[body] += force_x;
  v.fy[body] += force_y;
  v.torque[body] += lever_a.x() * force_y - lever_a.y() * force_x;
  pl.wall_force_x[k] = -force_x;
  pl.wall_force_y[k] = -force_y;
  pl.wall_point_x[k] = cx;
  pl.wall_point_y[k] = cy;
}

template <bool Viscous>
void colored_forces(World& world) {
  const ForceView view = make_view(world);
  PairList& pl = world.pairs;
  const Walls& walls = world.walls;
  const int regular_colors = pl.color_count - 1;
#pragma omp parallel
  {
    for (int c = 0; c < regular_colors; ++c) {
      const auto pair_begin = static_cast<std::ptrdiff_t>(pl.pair_color_begin[c]);
      const auto pair_end = static_cast<std::ptrdiff_t>(pl.pair_color_begin[c + 1]);
      const auto wall_begin = static_cast<std::ptrdiff_t>(pl.wall_color_begin[c]);
      const auto wall_end = static_cast<std::ptrdiff_t>(pl.wall_color_begin[c + 1]);
      // Pebble and wall contacts of one colour share the body marks, so both loops may run
      // at once; the barrier after the second ends the colour.
#pragma omp for schedule(static) nowait
      for (std::ptrdiff_t k = pair_begin; k < pair_end; ++k)
        pebble_pair_force<Viscous>(view, pl, static_cast<std::size_t>(k));
#pragma omp for schedule(static)
      for (std::ptrdiff_t k = wall_begin; k < wall_end; ++k)
        wall_pair_force<Viscous>(view, walls, pl, static_cast<std::size_t>(k));
    }
#pragma omp single
    {
      const int overflow = pl.color_count - 1;
      for (std::size_t k = pl.pair_color_begin[overflow]; k < pl.pair_color_begin[overflow + 1];
           ++k)
        pebble_pair_force<Viscous>(view, pl, k);
      for (std::size_t k = pl.wall_color_begin[overflow]; k < pl.wall_color_begin[overflow + 1];
           ++k)
        wall_pair_force<Viscous>(view, walls, pl, k);
    }
  }
}

}  // namespace

void compute_contact_forces(World& world) {
  if (world.pairs.color_count > 0) {
    if (world.settings.viscous)
      colored_forces<true>(world);
    else
      colored_forces<false>(world);
  }
  // Per-wall sums in the fixed order of the list (deterministic, and cheap: few wall contacts).
  Walls& walls = world.walls;
  std::fill(walls.force_x.begin(), walls.force_x.end(), 0.0);
  std::fill(walls.force_y.begin(), walls.force_y.end(), 0.0);
  std::fill(walls.moment.begin(), walls.moment.end(), 0.0);
  const PairList& pl = world.pairs;
  for (std::size_t k = 0; k < pl.wall_pair_count(); ++k) {
    if (pl.wall_normal_force[k] == 0.0 && pl.wall_force_x[k] == 0.0 && pl.wall_force_y[k] == 0.0)
      continue;
    const std::uint16_t w = pl.wall_index[k];
    walls.force_x[w] += pl.wall_force_x[k];
    walls.force_y[w] += pl.wall_force_y[k];
    walls.moment[w] += (pl.wall_point_x[k] - walls.pivot_x[w]) * pl.wall_force_y[k] -
                       (pl.wall_point_y[k] - walls.pivot_y[w]) * pl.wall_force_x[k];
  }
}

}  // namespace gf
