#include "engine/integrate.h"

#include <algorithm>
#include <cmath>

namespace gf {

namespace {

// Turns (c, s) = (cos, sin) of a body's angle by the small increment d (rad). A Taylor series is
// exact to rounding for |d| < 0.05 (the first omitted term is d^8/8! < 1e-15) and far cheaper
// than sin and cos; larger turns take the library functions. The pair is renormalised so that
// rounding never accumulates into a scaling of the body.
inline void turn(double& c, double& s, double d) {
  double cd, sd;
  if (std::abs(d) < 0.05) {
    const double d2 = d * d;
    cd = 1.0 - d2 * (0.5 - d2 * (1.0 / 24.0 - d2 * (1.0 / 720.0)));
    sd = d * (1.0 - d2 * (1.0 / 6.0 - d2 * (1.0 / 120.0 - d2 * (1.0 / 5040.0))));
  } else {
    cd = std::cos(d);
    sd = std::sin(d);
  }
  const double nc = c * cd - s * sd, ns = s * cd + c * sd;
  const double correction = 1.5 - 0.5 * (nc * nc + ns * ns);  // one Newton step to |(c, s)| = 1
  c = nc * correction;
  s = ns * correction;
}

template <DampingMode Mode, bool DampGravity, bool Clumps>
double advance_bodies(World& world) {
  Bodies& b = world.bodies;
  const double dt = world.settings.dt;
  const double gx = world.settings.gravity.x(), gy = world.settings.gravity.y();
  const auto n = static_cast<std::ptrdiff_t>(b.size());
  double* x = b.x.data();
  double* y = b.y.data();
  double* angle = b.angle.data();
  double* cos_angle = b.cos_angle.data();
  double* sin_angle = b.sin_angle.data();
  double* vx = b.vx.data();
  double* vy = b.vy.data();
  double* omega = b.omega.data();
  double* fx = b.fx.data();
  double* fy = b.fy.data();
  double* torque = b.torque.data();
  const double* inv_mass = b.inv_mass.data();
  const double* inv_inertia = b.inv_inertia.data();
  const double* mass = b.mass.data();
  const double* alpha = b.local_damping.data();
  double max_speed2 = 0.0;
#pragma omp parallel for schedule(static) reduction(max : max_speed2)
  for (std::ptrdiff_t k = 0; k < n; ++k) {
    double force_x = fx[k], force_y = fy[k];
    if constexpr (DampGravity) {
      force_x += mass[k] * gx;
      force_y += mass[k] * gy;
    }
    if constexpr (Mode == DampingMode::per_component) {
      force_x = local_damping(force_x, vx[k], alpha[k]);
      force_y = local_damping(force_y, vy[k], alpha[k]);
    } else {
      const double power = force_x * vx[k] + force_y * vy[k];
      const double factor = 1.0 - alpha[k] * ((power > 0.0) - (power < 0.0));
      force_x *= factor;
      force_y *= factor;
    }
    if constexpr (!DampGravity) {
      force_x += mass[k] * gx;
      force_y += mass[k] * gy;
    }
    const double moment = local_damping(torque[k], omega[k], alpha[k]);
    vx[k] += force_x * inv_mass[k] * dt;
    vy[k] += force_y * inv_mass[k] * dt;
    omega[k] += moment * inv_inertia[k] * dt;
    x[k] += vx[k] * dt;
    y[k] += vy[k] * dt;
    angle[k] += omega[k] * dt;
    if constexpr (Clumps) turn(cos_angle[k], sin_angle[k], omega[k] * dt);
    fx[k] = 0.0;
    fy[k] = 0.0;
    torque[k] = 0.0;
    max_speed2 = std::max(max_speed2, vx[k] * vx[k] + vy[k] * vy[k]);
  }
  return std::sqrt(max_speed2);
}

void advance_walls(World& world) {
  Walls& w = world.walls;
  const double dt = world.settings.dt;
  double max_move2 = 0.0;
  for (std::size_t k = 0; k < w.size(); ++k) {
    if (w.motion[k] == static_cast<std::uint8_t>(WallMotion::fixed)) continue;
    // Translate everything (the pivot too), then rotate the end points about the pivot.
    const double ddx = w.vx[k] * dt, ddy = w.vy[k] * dt;
    w.pivot_x[k] += ddx;
    w.pivot_y[k] += ddy;
    const double c = std::cos(w.omega[k] * dt), s = std::sin(w.omega[k] * dt);
    auto move = [&](double& px, double& py) {
      const double rx = px + ddx - w.pivot_x[k], ry = py + ddy - w.pivot_y[k];
      px = w.pivot_x[k] + c * rx - s * ry;
      py = w.pivot_y[k] + s * rx + c * ry;
    };
    move(w.x0[k], w.y0[k]);
    move(w.x1[k], w.y1[k]);
    if (!w.active[k]) continue;
    auto moved2 = [](double ax, double ay, double bx, double by) {
      return (ax - bx) * (ax - bx) + (ay - by) * (ay - by);
    };
    max_move2 = std::max({max_move2, moved2(w.x0[k], w.y0[k], w.x0_at_build[k], w.y0_at_build[k]),
                          moved2(w.x1[k], w.y1[k], w.x1_at_build[k], w.y1_at_build[k])});
  }
  world.max_wall_displacement = std::sqrt(max_move2);
}

// Pebble world positions; in a scene of disks only, pebble k is body k at offset zero.
template <bool Clumps>
double refresh_pebbles(World& world) {
  const Bodies& b = world.bodies;
  Pebbles& p = world.pebbles;
  const auto n = static_cast<std::ptrdiff_t>(p.size());
  double max_move2 = 0.0;
#pragma omp parallel for schedule(static) reduction(max : max_move2)
  for (std::ptrdiff_t k = 0; k < n; ++k) {
    if constexpr (Clumps) {
      const std::uint32_t owner = p.body[k];
      const double c = b.cos_angle[owner], s = b.sin_angle[owner];
      p.x[k] = b.x[owner] + c * p.offset_x[k] - s * p.offset_y[k];
      p.y[k] = b.y[owner] + s * p.offset_x[k] + c * p.offset_y[k];
    } else {
      p.x[k] = b.x[k];
      p.y[k] = b.y[k];
    }
    const double dx = p.x[k] - p.x_at_build[k], dy = p.y[k] - p.y_at_build[k];
    max_move2 = std::max(max_move2, dx * dx + dy * dy);
  }
  return std::sqrt(max_move2);
}

}  // namespace

double integrate(World& world) {
  const WorldSettings& s = world.settings;
  // The scene's options select one kernel here, outside the loops.
  using Kernel = double (*)(World&);
  static constexpr Kernel kernels[2][2][2] = {
      {{advance_bodies<DampingMode::per_component, false, false>,
        advance_bodies<DampingMode::per_component, false, true>},
       {advance_bodies<DampingMode::per_component, true, false>,
        advance_bodies<DampingMode::per_component, true, true>}},
      {{advance_bodies<DampingMode::vector, false, false>,
        advance_bodies<DampingMode::vector, false, true>},
       {advance_bodies<DampingMode::vector, true, false>,
        advance_bodies<DampingMode::vector, true, true>}}};
  const int mode = s.damping_mode == DampingMode::per_component ? 0 : 1;
  const double max_speed = kernels[mode][s.damp_gravity ? 1 : 0][world.has_clumps ? 1 : 0](world);
  advance_walls(world);
  world.max_pebble_displacement =
      world.has_clumps ? refresh_pebbles<true>(world) : refresh_pebbles<false>(world);
  return max_speed;
}

}  // namespace gf
