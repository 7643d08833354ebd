#include "engine/integrate.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>

#include "core/accumulate.h"
#include "core/parallel.h"
#include "core/pose.h"

namespace gf {

namespace {

// The cos and sin of a body's turn d (rad) in one step. A Taylor series is exact to rounding for
// |d| < 0.05 (the first omitted term is d^8/8! < 1e-15) and far cheaper than sin and cos; larger
// turns take the library functions. Apart from turn() so that a vector loop can take the series
// in every lane and the library for the rare large turn after it (move_coarse_slots).
inline __attribute__((always_inline)) void turn_series(double d, double& cd, double& sd) {
  const double d2 = d * d;
  cd = 1.0 - d2 * (0.5 - d2 * (1.0 / 24.0 - d2 * (1.0 / 720.0)));
  sd = d * (1.0 - d2 * (1.0 / 6.0 - d2 * (1.0 / 120.0 - d2 * (1.0 / 5040.0))));
}
inline bool turn_needs_library(double d) {
  return !(std::abs(d) < 0.05);
}

// (c, s) turned by the angle whose cos and sin are (cd, sd). The pair is renormalised so that
// rounding never accumulates into a scaling of the body.
inline __attribute__((always_inline)) void rotate(double& c, double& s, double cd, double sd) {
  const double nc = c * cd - s * sd, ns = s * cd + c * sd;
  const double correction = 1.5 - 0.5 * (nc * nc + ns * ns);  // one Newton step to |(c, s)| = 1
  c = nc * correction;
  s = ns * correction;
}

// turn() in a vector loop's lane: the series for every lane; a large turn leaves (c, s) as they
// are, for turn() in a loop after the vector one, and returns 1 (0 otherwise).
inline __attribute__((always_inline)) int turn_in_lane(double& c, double& s, double d) {
  double turn_cos, turn_sin;
  turn_series(d, turn_cos, turn_sin);
  double turned_c = c, turned_s = s;
  rotate(turned_c, turned_s, turn_cos, turn_sin);
  const bool library = turn_needs_library(d);
  c = library ? c : turned_c;
  s = library ? s : turned_s;
  return library ? 1 : 0;
}

// Turns (c, s) = (cos, sin) of a body's angle by the small increment d (rad).
inline __attribute__((always_inline)) void turn(double& c, double& s, double d) {
  double cd, sd;
  if (turn_needs_library(d)) {
    cd = std::cos(d);
    sd = std::sin(d);
  } else {
    turn_series(d, cd, sd);
  }
  rotate(c, s, cd, sd);
}

// Places pebble q of body `body` at its pose, (c, s) = (cos, sin) of the body's angle.
inline __attribute__((always_inline)) void place_pebble(const Bodies& b, Pebbles& p,
                                                        std::uint32_t body, double c, double s,
                                                        std::size_t q) {
  const Position at = pebble_position(b.x[body], b.y[body], c, s, p.offset_x[q], p.offset_y[q]);
  p.x[q] = at.x;
  p.y[q] = at.y;
}

// The body arrays one integration kernel touches.
struct BodyArrays {
  double *x, *y, *angle, *cos_angle, *sin_angle, *vx, *vy, *omega, *fx, *fy, *torque;
  const double *inv_mass, *inv_inertia, *mass, *alpha;
  double gx, gy;  // m/s^2
  explicit BodyArrays(World& world)
      : x(world.bodies.x.data()),
        y(world.bodies.y.data()),
        angle(world.bodies.angle.data()),
        cos_angle(world.bodies.cos_angle.data()),
        sin_angle(world.bodies.sin_angle.data()),
        vx(world.bodies.vx.data()),
        vy(world.bodies.vy.data()),
        omega(world.bodies.omega.data()),
        fx(world.bodies.fx.data()),
        fy(world.bodies.fy.data()),
        torque(world.bodies.torque.data()),
        inv_mass(world.bodies.inv_mass.data()),
        inv_inertia(world.bodies.inv_inertia.data()),
        mass(world.bodies.mass.data()),
        alpha(world.bodies.local_damping.data()),
        gx(world.settings.gravity.x()),
        gy(world.settings.gravity.y()) {}
};

// The force that kicks a body (N/m): its contact force (fx, fy) and its weight (mass, gravity
// gx, gy in m/s^2) under PFC local damping against its velocity (vx, vy) with coefficient alpha,
// per component or on the vector (Mode); the weight inside the damped force if DampGravity (PFC).
struct KickForce {
  double x, y;
};
template <DampingMode Mode, bool DampGravity>
inline __attribute__((always_inline)) KickForce damped_force(double fx, double fy, double vx,
                                                             double vy, double mass, double alpha,
                                                             double gx, double gy) {
  double force_x = fx, force_y = fy;
  if constexpr (DampGravity) {
    force_x += mass * gx;
    force_y += mass * gy;
  }
  if constexpr (Mode == DampingMode::per_component) {
    force_x = local_damping(force_x, vx, alpha);
    force_y = local_damping(force_y, vy, alpha);
  } else {
    const double power = force_x * vx + force_y * vy;
    const double factor = 1.0 - alpha * ((power > 0.0) - (power < 0.0));
    force_x *= factor;
    force_y *= factor;
  }
  if constexpr (!DampGravity) {
    force_x += mass * gx;
    force_y += mass * gy;
  }
  return {force_x, force_y};
}

// A body's mass (kg/m), local damping, inverse mass and inverse inertia.
struct BodyProperties {
  double mass, alpha, inv_mass, inv_inertia;
};

// Body k's properties from its columns.
inline __attribute__((always_inline)) BodyProperties column_properties(const BodyArrays& a,
                                                                       std::ptrdiff_t k) {
  return {a.mass[k], a.alpha[k], a.inv_mass[k], a.inv_inertia[k]};
}

// Body k by dt under the contact force (fx, fy; N/m) and moment (N m/m), with its properties
// (its columns', or a uniform scene's one disk's): damped kick, drift. Returns its squared speed
// (m^2/s^2).
template <DampingMode Mode, bool DampGravity, bool Clumps>
inline __attribute__((always_inline)) double kick_and_drift(const BodyArrays& a, std::ptrdiff_t k,
                                                            double dt, double fx, double fy,
                                                            double torque,
                                                            const BodyProperties& body) {
  const KickForce force =
      damped_force<Mode, DampGravity>(fx, fy, a.vx[k], a.vy[k], body.mass, body.alpha, a.gx, a.gy);
  const double moment = local_damping(torque, a.omega[k], body.alpha);
  a.vx[k] += force.x * body.inv_mass * dt;
  a.vy[k] += force.y * body.inv_mass * dt;
  a.omega[k] += moment * body.inv_inertia * dt;
  a.x[k] += a.vx[k] * dt;
  a.y[k] += a.vy[k] * dt;
  a.angle[k] += a.omega[k] * dt;
  if constexpr (Clumps) turn(a.cos_angle[k], a.sin_angle[k], a.omega[k] * dt);
  return a.vx[k] * a.vx[k] + a.vy[k] * a.vy[k];
}

// Body k by dt under its accumulated force: kick_and_drift, accumulators zeroed. Returns its
// squared speed (m^2/s^2).
template <DampingMode Mode, bool DampGravity, bool Clumps>
inline __attribute__((always_inline)) double advance_body(const BodyArrays& a, std::ptrdiff_t k,
                                                          double dt) {
  const double speed2 = kick_and_drift<Mode, DampGravity, Clumps>(
      a, k, dt, a.fx[k], a.fy[k], a.torque[k], column_properties(a, k));
  a.fx[k] = 0.0;
  a.fy[k] = 0.0;
  a.torque[k] = 0.0;
  return speed2;
}

// advance_body for the bodies list[first .. last) (Listed) or first .. last, in a vector loop:
// the turn's series in every lane, and a body whose turn is large keeps its (cos, sin) there and
// takes the library functions in a loop after it (as move_coarse_slots), the same bits as
// advance_body. Returns the largest squared speed (m^2/s^2). It writes advance_body's arithmetic
// out over restrict-qualified columns, which is faster than calling advance_body through
// BodyArrays (bench/RESULTS.md, section 3).
template <DampingMode Mode, bool DampGravity, bool Clumps, bool Listed>
double advance_run(const BodyArrays& a, const std::uint32_t* __restrict list, std::ptrdiff_t first,
                   std::ptrdiff_t last, double dt) {
  double* const __restrict x = a.x;
  double* const __restrict y = a.y;
  double* const __restrict angle = a.angle;
  double* const __restrict cos_angle = a.cos_angle;
  double* const __restrict sin_angle = a.sin_angle;
  double* const __restrict vx = a.vx;
  double* const __restrict vy = a.vy;
  double* const __restrict omega = a.omega;
  double* const __restrict fx = a.fx;
  double* const __restrict fy = a.fy;
  double* const __restrict torque = a.torque;
  const double* const __restrict inv_mass = a.inv_mass;
  const double* const __restrict inv_inertia = a.inv_inertia;
  const double* const __restrict mass = a.mass;
  const double* const __restrict alpha = a.alpha;
  const double gx = a.gx, gy = a.gy;
  double max_speed2 = 0.0;
  int large_turns = 0;  // bodies whose turn needs the library's cos and sin
#pragma omp simd reduction(max : max_speed2) reduction(+ : large_turns)
  for (std::ptrdiff_t i = first; i < last; ++i) {
    const std::ptrdiff_t k = Listed ? static_cast<std::ptrdiff_t>(list[i]) : i;
    const KickForce force =
        damped_force<Mode, DampGravity>(fx[k], fy[k], vx[k], vy[k], mass[k], alpha[k], gx, gy);
    const double moment = local_damping(torque[k], omega[k], alpha[k]);
    vx[k] += force.x * inv_mass[k] * dt;
    vy[k] += force.y * inv_mass[k] * dt;
    omega[k] += moment * inv_inertia[k] * dt;
    x[k] += vx[k] * dt;
    y[k] += vy[k] * dt;
    angle[k] += omega[k] * dt;
    if constexpr (Clumps) large_turns += turn_in_lane(cos_angle[k], sin_angle[k], omega[k] * dt);
    fx[k] = 0.0;
    fy[k] = 0.0;
    torque[k] = 0.0;
    const double speed2 = vx[k] * vx[k] + vy[k] * vy[k];
    max_speed2 = speed2 > max_speed2 ? speed2 : max_speed2;  // std::max(max_speed2, speed2)
  }
  if (large_turns > 0) [[unlikely]] {
    for (std::ptrdiff_t i = first; i < last; ++i) {
      const std::ptrdiff_t k = Listed ? static_cast<std::ptrdiff_t>(list[i]) : i;
      const double d = omega[k] * dt;  // the increment of the loop above, bit for bit
      if (turn_needs_library(d)) turn(cos_angle[k], sin_angle[k], d);
    }
  }
  return max_speed2;
}

// Advances the bodies list[0 .. n) (Listed) or 0 .. n (all) by dt. A scene of disks on one rate
// takes advance_disks instead, which places their pebbles in the same vector loop.
// Each thread advances its run of the list (balance's share) and reports its time there.
template <DampingMode Mode, bool DampGravity, bool Clumps, bool Listed>
double advance_bodies(const BodyArrays& arrays, TeamBalance& balance, double dt,
                      const std::uint32_t* list, std::ptrdiff_t n) {
  double max_speed2 = 0.0;
  // Short lists run on one thread (core/parallel.h).
#pragma omp parallel reduction(max : max_speed2) if (n > kParallelMinimum)
  {
    const std::pair<std::size_t, std::size_t> run = balance.share(static_cast<std::size_t>(n));
    const double start = omp_get_wtime();
    max_speed2 = advance_run<Mode, DampGravity, Clumps, Listed>(
        arrays, list, static_cast<std::ptrdiff_t>(run.first),
        static_cast<std::ptrdiff_t>(run.second), dt);
    balance.add_busy(omp_get_wtime() - start);
  }
  return std::sqrt(max_speed2);
}

// The moving walls by dt (s); returns the largest displacement of an active wall's end point since
// the last list build (m).
double advance_walls(Walls& w, double dt) {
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
  return std::sqrt(max_move2);
}

// The largest halo excesses (m) at a step's end: over every pebble (distance moved since the
// last build - halo), and, multi-rate, over the fast set's (the same + the body's margin:
// RateClasses::Scratch::excess_margin, -infinity for the other bodies).
struct HaloExcess {
  double all = -std::numeric_limits<double>::infinity();
  double fast_set = -std::numeric_limits<double>::infinity();
  double near = -std::numeric_limits<double>::infinity();  // against near_allow, Near only
};

// What the pebbles' pass reads and writes: the bodies' poses, the pebbles' bodies and offsets
// (m), their positions (written), their build positions and halos (m), each body's margin
// (RateClasses::Scratch::excess_margin: FastSet) and each pebble's near allowance (Near).
struct PebblePlacement {
  const double *body_x, *body_y, *cos_angle, *sin_angle;
  const std::uint32_t* body;
  const double *offset_x, *offset_y;
  double *x, *y;
  const double *x_at_build, *y_at_build, *halo, *margin, *near_allow;
  std::ptrdiff_t count;
};

PebblePlacement pebble_placement(World& world) {
  const Bodies& b = world.bodies;
  Pebbles& p = world.pebbles;
  return {b.x.data(),
          b.y.data(),
          b.cos_angle.data(),
          b.sin_angle.data(),
          p.body.data(),
          p.offset_x.data(),
          p.offset_y.data(),
          p.x.data(),
          p.y.data(),
          p.x_at_build.data(),
          p.y_at_build.data(),
          p.halo.data(),
          world.rates.scratch.excess_margin.data(),
          p.near_allow.data(),
          static_cast<std::ptrdiff_t>(p.size())};
}

// Pebble world positions; in a scene of disks only, pebble k is body k at offset zero. FastSet:
// the fast set's excess too, in the same pass. Near: the near pairs' check too
// (broadphase/near_pairs.h), from the same distance.
template <bool Clumps, bool FastSet, bool Near>
HaloExcess refresh_pebbles(const PebblePlacement& placement) {
  const PebblePlacement p = placement;  // a local copy: the column pointers stay loop-invariant
  double max_excess = -std::numeric_limits<double>::infinity();
  double fast_excess = -std::numeric_limits<double>::infinity();
  double near_excess = -std::numeric_limits<double>::infinity();
#pragma omp parallel for schedule(static) reduction(max : max_excess, fast_excess, near_excess)
  for (std::ptrdiff_t k = 0; k < p.count; ++k) {
    const std::uint32_t owner = Clumps ? p.body[k] : static_cast<std::uint32_t>(k);
    if constexpr (Clumps) {
      const Position at = pebble_position(p.body_x[owner], p.body_y[owner], p.cos_angle[owner],
                                          p.sin_angle[owner], p.offset_x[k], p.offset_y[k]);
      p.x[k] = at.x;
      p.y[k] = at.y;
    } else {
      p.x[k] = p.body_x[k];
      p.y[k] = p.body_y[k];
    }
    const double dx = p.x[k] - p.x_at_build[k], dy = p.y[k] - p.y_at_build[k];
    const double moved = std::sqrt(dx * dx + dy * dy);
    max_excess = std::max(max_excess, moved - p.halo[k]);
    if constexpr (FastSet) fast_excess = std::max(fast_excess, moved + p.margin[owner] - p.halo[k]);
    if constexpr (Near) near_excess = std::max(near_excess, moved - p.near_allow[k]);
  }
  return {max_excess, fast_excess, near_excess};
}

using PebblePass = HaloExcess (*)(const PebblePlacement&);

// The pebbles' pass for the scene (clumps, multi-rate, near pairs), chosen outside the loop.
PebblePass select_pebble_pass(const World& world) {
  static constexpr PebblePass passes[2][2][2] = {
      {{refresh_pebbles<false, false, false>, refresh_pebbles<false, false, true>},
       {refresh_pebbles<false, true, false>, refresh_pebbles<false, true, true>}},
      {{refresh_pebbles<true, false, false>, refresh_pebbles<true, false, true>},
       {refresh_pebbles<true, true, false>, refresh_pebbles<true, true, true>}}};
  const bool near =
      world.pairs.near_valid && world.pebbles.near_allow.size() == world.pebbles.size();
  return passes[world.scene.has_clumps ? 1 : 0][world.rates.config.active ? 1 : 0][near ? 1 : 0];
}

// What the disk pass reads besides the bodies' columns: a uniform scene's one disk, the stored
// contact results and each body's list of them (Gathers), the pebbles' positions (written: body k
// is pebble k), build positions and halos (m), and the number of bodies.
struct DiskPass {
  BodyProperties one_disk;
  GatherView stored;
  const std::uint32_t *start, *entries;
  double *x, *y;
  const double *x_at_build, *y_at_build, *halo;
  std::ptrdiff_t count;
};

DiskPass disk_pass(World& world) {
  const UniformDisks& disk = world.scene.uniform_disks;
  Pebbles& p = world.pebbles;
  return {{disk.mass, disk.local_damping, disk.inv_mass, disk.inv_inertia},
          gather_view(world.pairs),
          world.pairs.body_start.data(),
          world.pairs.body_entries.data(),
          p.x.data(),
          p.y.data(),
          p.x_at_build.data(),
          p.y_at_build.data(),
          p.halo.data(),
          static_cast<std::ptrdiff_t>(world.bodies.size())};
}

// A scene of disks on one rate: every body advanced and its pebble (body k at offset zero)
// placed in the same pass, the largest halo excess (m) taken there too: one sweep over the
// positions instead of a second one in refresh_pebbles. A vector loop: its translation unit
// rounds its lanes and its remainder alike (CMakeLists.txt). Orphaned: this thread's run
// (world.balance's share), timed for the balance; the maxima are this thread's.
//
// Gathers (the scene's step runs in one team: engine/step.cpp): the gather in the same pass. Each
// body sums its own contacts (sum_contacts over its list, as gather_in_team) and is kicked by the
// sum, so the force accumulators are neither written nor read; unfused, the gather writes them and
// this pass reads and zeroes them, 96 B per body on a pack beyond the caches (bench/RESULTS.md,
// section 3). In chunks: the sums (a scalar loop, each body's list its own length) into this
// thread's stack, then the vector loop over the chunk. Needs the accumulators at +0 (as every step
// leaves them) and the contact results stored (the team's barrier after the evaluation). The same
// bits as the unfused passes, whose `+0 + sum` is the sum itself (a sum that starts at +0 is never
// -0).
//
// Uniform (SceneInfo::uniform_disks): every body is the one disk, whose mass, damping and inverses
// are read once instead of from four columns.
template <DampingMode Mode, bool DampGravity, bool Gathers, bool Uniform>
void advance_disk_run(const BodyArrays& columns, const DiskPass& pass, TeamBalance& balance,
                      double dt, DiskMaxima& maxima) {
  // Local copies: the column pointers stay loop-invariant.
  const BodyArrays arrays = columns;
  const BodyProperties one_disk = pass.one_disk;
  const GatherView stored = pass.stored;
  const std::uint32_t* const start = pass.start;
  const std::uint32_t* const entries = pass.entries;
  double* const px = pass.x;
  double* const py = pass.y;
  const double* const x_at_build = pass.x_at_build;
  const double* const y_at_build = pass.y_at_build;
  const double* const halo = pass.halo;
  const std::ptrdiff_t n = pass.count;
  const std::pair<std::size_t, std::size_t> run = balance.share(static_cast<std::size_t>(n));
  const auto first = static_cast<std::ptrdiff_t>(run.first);
  const auto last = static_cast<std::ptrdiff_t>(run.second);
  const double start_time = omp_get_wtime();
  double max_speed2 = maxima.speed2, max_excess = maxima.halo_excess;
  // 3 x 8 kB on the stack, in L1 for the vector loop; much smaller chunks lose the fusion's gain
  // on the 1M scaling pack (bench/RESULTS.md, section 3).
  constexpr std::ptrdiff_t kChunk = 1024;
  double sum_fx[kChunk], sum_fy[kChunk], sum_torque[kChunk];
  for (std::ptrdiff_t chunk = first; chunk < last; chunk += kChunk) {
    const std::ptrdiff_t count = std::min(kChunk, last - chunk);
    if constexpr (Gathers) {
      for (std::ptrdiff_t i = 0; i < count; ++i) {
        const auto k = static_cast<std::size_t>(chunk + i);
        const ContactSum sum = sum_contacts(stored, entries, start[k], start[k + 1]);
        sum_fx[i] = sum.fx;
        sum_fy[i] = sum.fy;
        sum_torque[i] = sum.torque;
      }
    }
#pragma omp simd reduction(max : max_speed2, max_excess)
    for (std::ptrdiff_t i = 0; i < count; ++i) {
      const std::ptrdiff_t k = chunk + i;
      const BodyProperties body = Uniform ? one_disk : column_properties(arrays, k);
      const double speed2 = kick_and_drift<Mode, DampGravity, false>(
          arrays, k, dt, Gathers ? sum_fx[i] : arrays.fx[k], Gathers ? sum_fy[i] : arrays.fy[k],
          Gathers ? sum_torque[i] : arrays.torque[k], body);
      if constexpr (!Gathers) {  // as advance_body leaves them
        arrays.fx[k] = 0.0;
        arrays.fy[k] = 0.0;
        arrays.torque[k] = 0.0;
      }
      max_speed2 = speed2 > max_speed2 ? speed2 : max_speed2;
      px[k] = arrays.x[k];
      py[k] = arrays.y[k];
      const double dx = px[k] - x_at_build[k], dy = py[k] - y_at_build[k];
      const double excess = std::sqrt(dx * dx + dy * dy) - halo[k];
      max_excess = excess > max_excess ? excess : max_excess;
    }
  }
  maxima.speed2 = max_speed2;
  maxima.halo_excess = max_excess;
  balance.add_busy(omp_get_wtime() - start_time);
}

using DiskRun = void (*)(const BodyArrays&, const DiskPass&, TeamBalance&, double, DiskMaxima&);

// The disk pass for the scene's damping options and for a uniform scene or not, with the
// gather in it (Gathers) or not.
template <bool Gathers, bool Uniform>
DiskRun select_damped_disk_run(const WorldSettings& s) {
  static constexpr DiskRun runs[2][2] = {
      {advance_disk_run<DampingMode::per_component, false, Gathers, Uniform>,
       advance_disk_run<DampingMode::per_component, true, Gathers, Uniform>},
      {advance_disk_run<DampingMode::vector, false, Gathers, Uniform>,
       advance_disk_run<DampingMode::vector, true, Gathers, Uniform>}};
  return runs[s.damping_mode == DampingMode::per_component ? 0 : 1][s.damp_gravity ? 1 : 0];
}

template <bool Gathers = false>
DiskRun select_disk_run(const World& world) {
  return world.scene.uniform_disks.valid ? select_damped_disk_run<Gathers, true>(world.settings)
                                         : select_damped_disk_run<Gathers, false>(world.settings);
}

// The disk pass with a team of its own (integrate()); short lists on one thread.
DiskMaxima advance_disks(World& world) {
  const DiskRun run = select_disk_run(world);
  const BodyArrays arrays(world);
  const DiskPass pass = disk_pass(world);
  const double dt = world.settings.dt;
  const DiskMaxima none;  // the maxima of no body
  double max_speed2 = none.speed2, max_excess = none.halo_excess;
#pragma omp parallel reduction(max           \
                               : max_speed2, \
                                 max_excess) if (world.bodies.size() > kParallelMinimum)
  {
    DiskMaxima mine{max_speed2, max_excess};
    run(arrays, pass, world.balance, dt, mine);
    max_speed2 = mine.speed2;
    max_excess = mine.halo_excess;
  }
  return {max_speed2, max_excess};
}

using Kernel = double (*)(const BodyArrays&, TeamBalance&, double, const std::uint32_t*,
                          std::ptrdiff_t);

// The scene's options select one kernel here, outside the loops. Over all bodies (Listed
// false) it serves scenes with clumps; disks on one rate take advance_disks.
template <bool Listed>
Kernel select_kernel(const World& world) {
  const WorldSettings& s = world.settings;
  static constexpr Kernel kernels[2][2][2] = {
      {{advance_bodies<DampingMode::per_component, false, false, Listed>,
        advance_bodies<DampingMode::per_component, false, true, Listed>},
       {advance_bodies<DampingMode::per_component, true, false, Listed>,
        advance_bodies<DampingMode::per_component, true, true, Listed>}},
      {{advance_bodies<DampingMode::vector, false, false, Listed>,
        advance_bodies<DampingMode::vector, false, true, Listed>},
       {advance_bodies<DampingMode::vector, true, false, Listed>,
        advance_bodies<DampingMode::vector, true, true, Listed>}}};
  const int mode = s.damping_mode == DampingMode::per_component ? 0 : 1;
  return kernels[mode][s.damp_gravity ? 1 : 0][world.scene.has_clumps ? 1 : 0];
}

// |(x, y)| for the margins: sqrt of the sum of squares, not std::hypot, whose guard against
// overflow (no speed here comes near it) costs time.
inline double speed(double x, double y) {
  return std::sqrt(x * x + y * y);
}

// Only the fast bodies and their partners are seen between the checked positions; the other
// slow bodies are evaluated where the check saw them, so they need no margin (RateClasses).
// Twice the travel: dust squeezed out of a closing pore speeds up within a step (with one
// step's travel, skin overruns are several times more frequent). The fastest dust disk's margin
// applied to every pebble would make a fill rebuild on nearly every step; a dust disk's own
// speed alone misses contacts (a disk at rest is hit within the step). Each fast body's margin
// is therefore its own and its neighbours' (update_travel_margins). The check itself is taken
// where the pebbles are placed (refresh_pebbles).
//
// RateClasses::State::body_margin, at the step's end: what can move each fast body within the next
// step. The passes over the fast pairs are serial: each writes both sides of a pair.
void update_travel_margins(World& world) {
  RateClasses& rc = world.rates;
  const Bodies& b = world.bodies;
  const PairList& pl = world.pairs;
  const Walls& walls = world.walls;
  const double dt = world.settings.dt;
  std::vector<double>& bound = rc.scratch.speed_bound;  // m/s
  std::vector<double>& margin = rc.state.body_margin;
  bound.assign(b.size(), 0.0);
  margin.resize(b.size(), 0.0);
  auto lever = [&](std::uint32_t k) {
    return world.templates[b.template_id[k]].max_offset * b.scale[k];
  };
  auto is_fast = [&](std::uint32_t k) { return rc.config.template_fast[b.template_id[k]] != 0; };
  // Sized at each list build (prepare_rate_lists); a body added since then is outside the fast
  // set until the next build.
  if (rc.scratch.excess_margin.size() != b.size())
    rc.scratch.excess_margin.resize(b.size(), -std::numeric_limits<double>::infinity());
  double* const excess_margin = rc.scratch.excess_margin.data();
  // A fast body's own bound: pebble speed now, plus the velocity change of the last step as the
  // next one's. A slow partner hitting a disk at rest can give it twice its own speed (a paper
  // grain is 48 times heavier than a dust disk). One range for the team; each body its own.
  const auto fast = static_cast<std::ptrdiff_t>(rc.lists.fast_bodies.size());
  const auto count = fast + static_cast<std::ptrdiff_t>(rc.lists.partner_candidates.size());
#pragma omp parallel for schedule(static) if (count > kParallelMinimum)
  for (std::ptrdiff_t j = 0; j < count; ++j) {
    const auto i = static_cast<std::size_t>(j);
    if (j < fast) {
      const std::uint32_t k = rc.lists.fast_bodies[i];
      bound[k] = std::sqrt(b.vx[k] * b.vx[k] + b.vy[k] * b.vy[k]) +
                 std::abs(b.omega[k]) * lever(k) +
                 speed(b.vx[k] - rc.scratch.fast_vx0[i], b.vy[k] - rc.scratch.fast_vy0[i]);
      margin[k] = bound[k];
    } else {
      const std::uint32_t k = rc.lists.partner_candidates[i - rc.lists.fast_bodies.size()];
      // The velocity its next step starts from: the end velocity, swing included.
      const double linear = speed(b.vx[k] + rc.state.swing_vx[k], b.vy[k] + rc.state.swing_vy[k]);
      bound[k] = 2.0 * (linear + std::abs(b.omega[k] + rc.state.swing_omega[k]) * lever(k));
      // Its pebbles' check: twice its travel at its speed, turn times its largest lever.
      excess_margin[k] = partner_check_margin(world, k, linear);
    }
  }
  // One pair away, over every listed fast pair (the pairs that can touch before the next build).
  for (std::size_t c = pl.fast_pair_begin; c < pl.pair_count(); ++c) {
    const std::uint32_t ka = pl.body_a[c], kb = pl.body_b[c];
    margin[ka] = std::max(margin[ka], bound[kb]);
    margin[kb] = std::max(margin[kb], bound[ka]);
  }
  for (std::size_t c = pl.fast_wall_begin; c < pl.wall_pair_count(); ++c) {
    const std::uint32_t w = pl.wall_index[c], k = pl.wall_body[c];
    if (walls.motion[w] == 0) continue;
    const double arm =
        std::max(std::hypot(walls.x0[w] - walls.pivot_x[w], walls.y0[w] - walls.pivot_y[w]),
                 std::hypot(walls.x1[w] - walls.pivot_x[w], walls.y1[w] - walls.pivot_y[w]));
    margin[k] = std::max(
        margin[k], 2.0 * (std::hypot(walls.vx[w], walls.vy[w]) + std::abs(walls.omega[w]) * arm));
  }
  // Two pairs away, through fast neighbours: a disk hit within the step hits the next one.
  for (const std::uint32_t k : rc.lists.fast_bodies)
    bound[k] = margin[k];
  for (std::size_t c = pl.fast_pair_begin; c < pl.pair_count(); ++c) {
    const std::uint32_t ka = pl.body_a[c], kb = pl.body_b[c];
    if (!is_fast(ka) || !is_fast(kb)) continue;
    margin[ka] = std::max(margin[ka], bound[kb]);
    margin[kb] = std::max(margin[kb], bound[ka]);
  }
  for (const std::uint32_t k : rc.lists.fast_bodies) {
    margin[k] *= 2.0 * dt;
    excess_margin[k] = margin[k];
  }
}

}  // namespace

double integrate(World& world) {
  RateClasses& rc = world.rates;
  double max_speed;
  if (rc.config.active) {
    // The slow bodies outside the fast set, and the partner candidates without a fast pair; the
    // partners moved on the sub-steps.
    const Kernel kernel = select_kernel<true>(world);
    const BodyArrays arrays(world);
    max_speed = std::max(
        kernel(arrays, world.balance, world.settings.dt, rc.lists.free_slow_bodies.data(),
               static_cast<std::ptrdiff_t>(rc.lists.free_slow_bodies.size())),
        kernel(arrays, world.balance, world.settings.dt, rc.lists.idle_partner_bodies.data(),
               static_cast<std::ptrdiff_t>(rc.lists.idle_partner_bodies.size())));
    rc.stats.slow_max_speed = std::max(max_speed, rc.stats.partner_max_speed);
    max_speed = std::max(rc.stats.slow_max_speed, rc.stats.fast_max_speed);
  } else if (!world.scene.has_clumps) {
    return finish_disk_step(world, advance_disks(world));
  } else {
    max_speed =
        select_kernel<false>(world)(BodyArrays(world), world.balance, world.settings.dt, nullptr,
                                    static_cast<std::ptrdiff_t>(world.bodies.size()));
  }
  world.list_state.max_wall_displacement = advance_walls(world.walls, world.settings.dt);
  if (rc.config.active) {
    // The margins read no pebble: taken first, the pebbles' pass checks the fast set with them.
    rc.state.fast_margin = 2.0 * world.settings.dt *
                           std::max(rc.stats.fast_max_speed, 2.0 * rc.stats.partner_max_speed);
    update_travel_margins(world);
  }
  const HaloExcess excess = select_pebble_pass(world)(pebble_placement(world));
  world.list_state.max_halo_excess = excess.all;
  world.list_state.max_near_excess = excess.near;
  if (rc.config.active) rc.state.fast_halo_excess = excess.fast_set;
  return max_speed;
}

// The slow partners of the fast set move on the sub-steps but are damped as in a single-rate
// step: kicks without damping, then at the end of the step one correction by PFC's local
// damping of the step's total force (slow force, gravity, mean fast force) against the
// partner's mean velocity over the step. Damping each kick on its own would not do: the slow
// and the fast forces on a partner carrying dust nearly cancel, and damping both would add a
// spurious force of 2 alpha times their size. Nor does the velocity the partner ends its last
// sub-step with: it carries the swing of the slow kick (about slow force x dt / mass; a grain
// lying on dust ends every step at +g dt / 2 though it stays put), so its sign does not follow
// the motion and a grain on two dust disks would keep bouncing under damping (the single-rate
// run comes to rest; tests/test_multirate.cpp).
namespace {

// Partner i of the step: its start pose and damped force kept, its velocity back at its end
// velocity (the swing added to the mean the slow contacts read; zero for a body that was no
// partner on the last step), then its undamped slow kick. With moves > 0 the kick is deferred to
// the partner's first move of the step, which kicks by its accumulated force times dt / moves:
// the slow force (and gravity) are left there times `moves`. The first sub-step's contacts then
// read the velocity that brought the partner where it is, as every later sub-step's do (their
// shear springs grow by that velocity times the sub-step); kicked here, a partner's first
// sub-step would slide each dust contact's spring by the slow kick times the sub-step. With moves
// == 0 (a partner joining within a step, which drifts to catch up) the kick is taken now.
inline void start_partner_step(Bodies& b, RateClasses& rc, std::size_t i, double dt, double gx,
                               double gy, bool damp_gravity, double moves) {
  const std::uint32_t k = rc.lists.partner_bodies[i];
  rc.scratch.partner_x0[i] = b.x[k];
  rc.scratch.partner_y0[i] = b.y[k];
  rc.scratch.partner_angle0[i] = b.angle[k];
  restore_end_velocity(b, rc, k);
  if (moves > 0.0) {
    // The moves add their share (1 / moves) of the preloaded force to the damped force: that
    // holds here the rest of it, gravity if the scene does not damp it.
    rc.scratch.partner_fx[i] = damp_gravity ? 0.0 : -b.mass[k] * gx;
    rc.scratch.partner_fy[i] = damp_gravity ? 0.0 : -b.mass[k] * gy;
    rc.scratch.partner_torque[i] = 0.0;
    b.fx[k] = (b.fx[k] + b.mass[k] * gx) * moves;
    b.fy[k] = (b.fy[k] + b.mass[k] * gy) * moves;
    b.torque[k] *= moves;
    return;
  }
  // The damped force: contacts, and gravity if the scene damps it.
  rc.scratch.partner_fx[i] = b.fx[k] + (damp_gravity ? b.mass[k] * gx : 0.0);
  rc.scratch.partner_fy[i] = b.fy[k] + (damp_gravity ? b.mass[k] * gy : 0.0);
  rc.scratch.partner_torque[i] = b.torque[k];
  b.vx[k] += (b.fx[k] * b.inv_mass[k] + gx) * dt;
  b.vy[k] += (b.fy[k] * b.inv_mass[k] + gy) * dt;
  b.omega[k] += b.torque[k] * b.inv_inertia[k] * dt;
  b.fx[k] = b.fy[k] = b.torque[k] = 0.0;
}

// The kick-only slots (the fine partners) and their listed pebbles into the tail of the compact
// copy, where the coarse contacts read them: after the partners' slow kick, and after each coarse
// sub-step's inner sub-steps moved them. An equal split of the team; no barrier.
void load_coarse_tail(const Bodies& b, const Pebbles& p, RateClasses& rc) {
  const RateClasses::CoarseMotion& m = rc.lists.coarse_motion;
  RateClasses::CoarseCopy& copy = rc.scratch.coarse_copy;
  const std::size_t moving = m.size(), listed = m.pebble.size();
  const auto bodies = static_cast<std::ptrdiff_t>(rc.lists.fine_partner_slots);
#pragma omp for schedule(static) nowait
  for (std::ptrdiff_t t = 0; t < bodies; ++t) {
    const std::uint32_t k = rc.lists.coarse_slot_body[static_cast<std::size_t>(t)];
    const std::size_t i = moving + static_cast<std::size_t>(t);
    copy.x[i] = b.x[k];
    copy.y[i] = b.y[k];
    copy.vx[i] = b.vx[k];
    copy.vy[i] = b.vy[k];
    copy.omega[i] = b.omega[k];
  }
  const auto pebbles =
      static_cast<std::ptrdiff_t>(rc.lists.coarse_pebble_start[rc.lists.fine_partner_slots]);
#pragma omp for schedule(static) nowait
  for (std::ptrdiff_t t = 0; t < pebbles; ++t) {
    const std::uint32_t q = rc.lists.coarse_pebbles[static_cast<std::size_t>(t)];
    copy.pebble_x[listed + static_cast<std::size_t>(t)] = p.x[q];
    copy.pebble_y[listed + static_cast<std::size_t>(t)] = p.y[q];
  }
}

// Nested sub-steps, after the partners' slow kick: the coarse level's moving slots into their
// compact copy (RateClasses::CoarseMotion), with their listed pebbles and the tail. This thread's
// share (balance's, as the moves take it; the shares change only between steps); no barrier.
void load_coarse_motion(Bodies& b, const Pebbles& p, RateClasses& rc, const TeamBalance& balance) {
  const RateClasses::CoarseMotion& m = rc.lists.coarse_motion;
  RateClasses::CoarseCopy& copy = rc.scratch.coarse_copy;
  const auto [begin, end] = balance.share(m.size());
  for (std::size_t i = begin; i < end; ++i) {
    const std::uint32_t k = m.body[i], partner = m.partner[i];
    copy.x[i] = b.x[k];
    copy.y[i] = b.y[k];
    copy.angle[i] = b.angle[k];
    copy.cos_angle[i] = b.cos_angle[k];
    copy.sin_angle[i] = b.sin_angle[k];
    copy.vx[i] = b.vx[k];
    copy.vy[i] = b.vy[k];
    copy.omega[i] = b.omega[k];
    copy.fx[i] = b.fx[k];
    copy.fy[i] = b.fy[k];
    copy.torque[i] = b.torque[k];
    b.fx[k] = b.fy[k] = b.torque[k] = 0.0;  // as a move leaves them: the copy accumulates
    const bool is_partner = partner != RateClasses::kNotPartner;
    copy.share_fx[i] = is_partner ? rc.scratch.partner_fx[partner] : 0.0;
    copy.share_fy[i] = is_partner ? rc.scratch.partner_fy[partner] : 0.0;
    copy.share_torque[i] = is_partner ? rc.scratch.partner_torque[partner] : 0.0;
  }
  // The entries' listed pebbles, where the coarse contacts read them.
  for (std::uint32_t j = m.pebble_start[begin]; j < m.pebble_start[end]; ++j) {
    copy.pebble_x[j] = p.x[m.pebble[j]];
    copy.pebble_y[j] = p.y[m.pebble[j]];
  }
  load_coarse_tail(b, p, rc);
}

}  // namespace

void kick_slow_partners(World& world) {
  RateClasses& rc = world.rates;
  Bodies& b = world.bodies;
  const double dt = world.settings.dt;
  const double gx = world.settings.gravity.x(), gy = world.settings.gravity.y();
  const bool damp_gravity = world.settings.damp_gravity;
  // The sub-steps' speed maxima start here (the loop's barrier publishes the reset).
#pragma omp single nowait
  rc.stats.fast_max_speed = rc.stats.partner_max_speed = rc.stats.fast_max_travel = 0.0;
  const auto fast_count = static_cast<std::ptrdiff_t>(rc.lists.fast_bodies.size());
#pragma omp for schedule(static) nowait
  for (std::ptrdiff_t i = 0; i < fast_count; ++i) {  // for update_travel_margins
    const std::uint32_t k = rc.lists.fast_bodies[static_cast<std::size_t>(i)];
    rc.scratch.fast_vx0[static_cast<std::size_t>(i)] = b.vx[k];
    rc.scratch.fast_vy0[static_cast<std::size_t>(i)] = b.vy[k];
  }
  const auto n = static_cast<std::ptrdiff_t>(rc.lists.partner_bodies.size());
#pragma omp for schedule(static) nowait
  for (std::ptrdiff_t j = 0; j < n; ++j)
    start_partner_step(b, rc, static_cast<std::size_t>(j), dt, gx, gy, damp_gravity,
                       static_cast<double>(rc.config.substeps));
#pragma omp single nowait
  rc.state.swung_bodies.clear();  // every pending swing taken (build_fast_lists folded the others)
  team_barrier();
  if (rc.config.inner_substeps > 1) {
    // The fine partners move on the inner sub-steps only: their first move is the first inner
    // one, dt / (substeps x inner_substeps).
    const auto kick_only = static_cast<std::ptrdiff_t>(rc.lists.fine_partner_slots);
    const double inner = rc.config.inner_substeps;
#pragma omp for schedule(static) nowait
    for (std::ptrdiff_t slot = 0; slot < kick_only; ++slot) {
      const std::uint32_t k = rc.lists.coarse_slot_body[static_cast<std::size_t>(slot)];
      b.fx[k] *= inner;
      b.fy[k] *= inner;
      b.torque[k] *= inner;
    }
    load_coarse_motion(b, world.pebbles, rc, world.balance);
    team_barrier();
  }
}

void restore_end_velocities(World& world) {
  RateClasses& rc = world.rates;
  Bodies& b = world.bodies;
  for (const std::uint32_t k : rc.state.swung_bodies)
    restore_end_velocity(b, rc, k);
  rc.state.swung_bodies.clear();
}

void damp_slow_partners(World& world) {
  RateClasses& rc = world.rates;
  Bodies& b = world.bodies;
  const double dt = world.settings.dt;
  const bool per_component = world.settings.damping_mode == DampingMode::per_component;
  auto sign = [](double v) { return static_cast<double>((v > 0.0) - (v < 0.0)); };
  const auto n = static_cast<std::ptrdiff_t>(rc.lists.partner_bodies.size());
#pragma omp for schedule(static) nowait
  for (std::ptrdiff_t j = 0; j < n; ++j) {
    const auto i = static_cast<std::size_t>(j);
    const std::uint32_t k = rc.lists.partner_bodies[i];
    const double alpha = b.local_damping[k];
    const double fx = rc.scratch.partner_fx[i], fy = rc.scratch.partner_fy[i];
    // The mean velocity over the sub-steps, before the correction.
    const double ux = (b.x[k] - rc.scratch.partner_x0[i]) / dt,
                 uy = (b.y[k] - rc.scratch.partner_y0[i]) / dt;
    const double u_omega = (b.angle[k] - rc.scratch.partner_angle0[i]) / dt;
    double damping_x, damping_y;  // the damping force (N/m): F (1 - alpha s) - F = -alpha s F
    if (per_component) {
      damping_x = -alpha * sign(fx * ux) * fx;
      damping_y = -alpha * sign(fy * uy) * fy;
    } else {
      const double s = sign(fx * ux + fy * uy);
      damping_x = -alpha * s * fx;
      damping_y = -alpha * s * fy;
    }
    const double damping_moment =
        -alpha * sign(rc.scratch.partner_torque[i] * u_omega) * rc.scratch.partner_torque[i];
    // In the leapfrog the step's velocity acts over the whole step: the position follows.
    const double dvx = damping_x * b.inv_mass[k] * dt, dvy = damping_y * b.inv_mass[k] * dt;
    const double domega = damping_moment * b.inv_inertia[k] * dt;
    b.x[k] += dvx * dt;
    b.y[k] += dvy * dt;
    b.angle[k] += domega * dt;
    if (world.scene.has_clumps) turn(b.cos_angle[k], b.sin_angle[k], domega * dt);
    // The body keeps its mean velocity (the correction moved it by dv dt), the swing of its end
    // velocity waits for the next kick (RateClasses::State::swing_vx).
    const double mean_vx = ux + dvx, mean_vy = uy + dvy, mean_omega = u_omega + domega;
    rc.state.swing_vx[k] = (b.vx[k] + dvx) - mean_vx;
    rc.state.swing_vy[k] = (b.vy[k] + dvy) - mean_vy;
    rc.state.swing_omega[k] = (b.omega[k] + domega) - mean_omega;
    b.vx[k] = mean_vx;
    b.vy[k] = mean_vy;
    b.omega[k] = mean_omega;
  }
#pragma omp single nowait
  rc.state.swung_bodies.assign(rc.lists.partner_bodies.begin(), rc.lists.partner_bodies.end());
  team_barrier();
}

namespace {

// A partner's drift by h at its velocity (Bodies or BodyArrays).
template <bool Clumps, class Arrays>
inline __attribute__((always_inline)) void drift(Arrays& a, std::uint32_t k, double h) {
  a.x[k] += a.vx[k] * h;
  a.y[k] += a.vy[k] * h;
  a.angle[k] += a.omega[k] * h;
  if constexpr (Clumps) turn(a.cos_angle[k], a.sin_angle[k], a.omega[k] * h);
}

// Partner i (body k) by h: the undamped kick of its accumulated fast force, share of which joins
// the step's force to damp (damp_slow_partners); accumulators zeroed.
inline __attribute__((always_inline)) void kick_partner(const BodyArrays& a, RateClasses& rc,
                                                        std::size_t i, std::uint32_t k,
                                                        double share, double h) {
  rc.scratch.partner_fx[i] += share * a.fx[k];
  rc.scratch.partner_fy[i] += share * a.fy[k];
  rc.scratch.partner_torque[i] += share * a.torque[k];
  a.vx[k] += a.fx[k] * a.inv_mass[k] * h;
  a.vy[k] += a.fy[k] * a.inv_mass[k] * h;
  a.omega[k] += a.torque[k] * a.inv_inertia[k] * h;
  a.fx[k] = a.fy[k] = a.torque[k] = 0.0;
}

// Places the pebbles of one body at its pose.
template <bool Clumps>
inline __attribute__((always_inline)) void place_body_pebbles(const Bodies& b, Pebbles& p,
                                                              std::uint32_t body) {
  if constexpr (Clumps) {
    const double c = b.cos_angle[body], s = b.sin_angle[body];
    for (std::uint32_t q = b.first_pebble[body]; q < b.first_pebble[body] + b.pebble_count[body];
         ++q)
      place_pebble(b, p, body, c, s, q);
  } else {
    p.x[body] = b.x[body];
    p.y[body] = b.y[body];
  }
}

// Places the pebbles pebbles[begin .. end) of one body at its pose (a nested level's listed ones).
template <bool Clumps>
inline __attribute__((always_inline)) void place_listed_pebbles(const Bodies& b, Pebbles& p,
                                                                std::uint32_t body,
                                                                const std::uint32_t* pebbles,
                                                                std::uint32_t begin,
                                                                std::uint32_t end) {
  if constexpr (Clumps) {
    const double c = b.cos_angle[body], s = b.sin_angle[body];
    for (std::uint32_t i = begin; i < end; ++i)
      place_pebble(b, p, body, c, s, pebbles[i]);
  } else {
    p.x[body] = b.x[body];
    p.y[body] = b.y[body];
  }
}

// True if a pebble of the body is further from where the list was built than its halo.
inline bool beyond_halo(const Bodies& b, const Pebbles& p, std::uint32_t body) {
  bool beyond = false;
  for (std::uint32_t q = b.first_pebble[body]; q < b.first_pebble[body] + b.pebble_count[body];
       ++q) {
    const double dx = p.x[q] - p.x_at_build[q], dy = p.y[q] - p.y_at_build[q];
    beyond |= dx * dx + dy * dy > p.halo[q] * p.halo[q];
  }
  return beyond;
}

// After a barrier that published every thread's fast_overrun_seen: one thread counts the step's
// skin overrun, if any, and clears the flag. No barrier.
void record_fast_set_overrun(RateClasses& rc, WorldConditions& conditions) {
#pragma omp single nowait
  {
    if (rc.scratch.fast_overrun_seen) ++conditions.skin_overruns;
    rc.scratch.fast_overrun_seen = false;
  }
}

// At the step's end: a pebble of the fast set beyond its halo counts one skin overrun. The
// fast bodies, then the partners, as one range shared by the team (on one thread the others
// would wait). Orphaned loop; ends with a barrier. (Nested sub-steps check each body as its last
// move places its pebbles instead.)
void count_fast_set_overrun(const Bodies& b, const Pebbles& p, RateClasses& rc,
                            WorldConditions& conditions) {
  const auto fast = static_cast<std::ptrdiff_t>(rc.lists.fast_bodies.size());
  const auto count = fast + static_cast<std::ptrdiff_t>(rc.lists.partner_bodies.size());
  bool overrun = false;
#pragma omp for schedule(static) nowait
  for (std::ptrdiff_t i = 0; i < count; ++i) {
    const std::uint32_t body = i < fast
                                   ? rc.lists.fast_bodies[static_cast<std::size_t>(i)]
                                   : rc.lists.partner_bodies[static_cast<std::size_t>(i - fast)];
    overrun |= beyond_halo(b, p, body);
  }
  if (overrun) {
#pragma omp atomic write
    rc.scratch.fast_overrun_seen = true;
  }
  team_barrier();
  record_fast_set_overrun(rc, conditions);
  team_barrier();
}

// A sub-step of the fast bodies (damped kick, drift) and of their partners (undamped kick by
// the fast contacts, drift), each followed by its pebbles: the next sub-step's contacts read
// them. Orphaned loops, no barrier between the two lists (disjoint bodies); the maxima are
// merged in a critical section (max is exact in any order: the bits do not depend on it).
// a: the bodies' columns (b's); dt (s), the step.
template <DampingMode Mode, bool DampGravity, bool Clumps>
void advance_fast_set(const BodyArrays& a, const Bodies& b, Pebbles& p, RateClasses& rc,
                      WorldConditions& conditions, double dt, int substep) {
  const double h = dt / rc.config.substeps;
  const double share = 1.0 / rc.config.substeps;
  double fast_speed2 = 0.0, partner_speed2 = 0.0;
  const auto fast = static_cast<std::ptrdiff_t>(rc.lists.fast_bodies.size());
  const auto partners = static_cast<std::ptrdiff_t>(rc.lists.partner_bodies.size());
#pragma omp for schedule(static) nowait
  for (std::ptrdiff_t j = 0; j < fast; ++j) {
    const auto i = static_cast<std::size_t>(j);
    const std::uint32_t k = rc.lists.fast_bodies[i];
    fast_speed2 = std::max(fast_speed2, advance_body<Mode, DampGravity, Clumps>(a, k, h));
    place_body_pebbles<Clumps>(b, p, k);
  }
#pragma omp for schedule(static) nowait
  for (std::ptrdiff_t j = 0; j < partners; ++j) {
    const auto i = static_cast<std::size_t>(j);
    const std::uint32_t k = rc.lists.partner_bodies[i];
    kick_partner(a, rc, i, k, share, h);
    drift<Clumps>(a, k, h);
    partner_speed2 = std::max(partner_speed2, a.vx[k] * a.vx[k] + a.vy[k] * a.vy[k]);
    place_body_pebbles<Clumps>(b, p, k);
  }
#pragma omp critical(gf_fast_speeds)
  {
    rc.stats.fast_max_speed = std::max(rc.stats.fast_max_speed, std::sqrt(fast_speed2));
    rc.stats.partner_max_speed = std::max(rc.stats.partner_max_speed, std::sqrt(partner_speed2));
  }
  team_barrier();
  // The halo is checked at the step's end, where a pebble has usually come furthest.
  if (substep + 1 < rc.config.substeps) return;
  count_fast_set_overrun(b, p, rc, conditions);
}

// The speed maxima of a coarse move (m^2/s^2, m), merged by the caller.
struct CoarseMaxima {
  double fast_speed2 = 0.0, partner_speed2 = 0.0, travel = 0.0;
  bool overrun = false;  // the last move: a pebble beyond its halo (count_fast_set_overrun's test)
};

// The coarse level's moving slots by h, on their compact copy (RateClasses::CoarseMotion): each
// sums its coarse contacts, then a fast body's damped kick and drift (advance_body), a partner's
// undamped kick of its coarse contacts and drift (kick_partner, drift), in the same order in vector
// loops (this file builds without contraction: the lanes round as the scalar code does). Then
// the listed pebbles are placed in the copy, where the next coarse contacts read them; on the
// step's last move (last) everything goes back instead: the listed pebbles, the bodies' state,
// the force shares and every pebble of a partner. This thread's share of the entries only; no
// barrier. The contacts' stored results in `stored`; gravity (gx, gy) in m/s^2.
template <DampingMode Mode, bool DampGravity, bool Clumps>
CoarseMaxima move_coarse_slots(Bodies& b, Pebbles& p, RateClasses& rc, const GatherView& stored,
                               const TeamBalance& balance, double gx, double gy, double h,
                               double share, bool last) {
  const RateClasses::CoarseMotion& m = rc.lists.coarse_motion;
  RateClasses::CoarseCopy& copy = rc.scratch.coarse_copy;
  // Not a structured binding: clang 14 refuses one inside an OpenMP loop. The share
  // load_coarse_motion took.
  const std::pair<std::size_t, std::size_t> range = balance.share(m.size());
  const std::size_t begin = range.first, end = range.second;
  double* const __restrict x = copy.x.data();
  double* const __restrict y = copy.y.data();
  double* const __restrict angle = copy.angle.data();
  double* const __restrict vx = copy.vx.data();
  double* const __restrict vy = copy.vy.data();
  double* const __restrict omega = copy.omega.data();
  double* const __restrict fx = copy.fx.data();
  double* const __restrict fy = copy.fy.data();
  double* const __restrict torque = copy.torque.data();
  double* const __restrict share_fx = copy.share_fx.data();
  double* const __restrict share_fy = copy.share_fy.data();
  double* const __restrict share_torque = copy.share_torque.data();
  double* const __restrict cos_angle = copy.cos_angle.data();
  double* const __restrict sin_angle = copy.sin_angle.data();
  const double* const __restrict is_partner = m.is_partner.data();
  const double* const __restrict inv_mass = m.inv_mass.data();
  const double* const __restrict inv_inertia = m.inv_inertia.data();
  const double* const __restrict mass = m.mass.data();
  const double* const __restrict alpha = m.alpha.data();
  // Each entry's coarse contacts, summed in the order of its list (as every gather sums).
  const std::uint32_t* const start = rc.lists.coarse_start.data() + rc.lists.fine_partner_slots;
  for (std::size_t i = begin; i < end; ++i) {
    const ContactSum sum =
        sum_contacts(stored, rc.lists.coarse_entries.data(), start[i], start[i + 1]);
    fx[i] += sum.fx;
    fy[i] += sum.fy;
    torque[i] += sum.torque;
  }
  double fast_speed2 = 0.0, partner_speed2 = 0.0, travel = 0.0;
  int large_turns = 0;  // lanes whose turn needs the library's cos and sin
#pragma omp simd reduction(max : fast_speed2, partner_speed2, travel) reduction(+ : large_turns)
  for (std::size_t i = begin; i < end; ++i) {
    const bool partner = is_partner[i] != 0.0;
    // A fast body's force is advance_body's; a partner's, its contacts' alone (undamped).
    const KickForce damped =
        damped_force<Mode, DampGravity>(fx[i], fy[i], vx[i], vy[i], mass[i], alpha[i], gx, gy);
    const double moment = partner ? torque[i] : local_damping(torque[i], omega[i], alpha[i]);
    const double force_x = partner ? fx[i] : damped.x;
    const double force_y = partner ? fy[i] : damped.y;
    share_fx[i] += share * fx[i];  // read for partners only
    share_fy[i] += share * fy[i];
    share_torque[i] += share * torque[i];
    vx[i] += force_x * inv_mass[i] * h;
    vy[i] += force_y * inv_mass[i] * h;
    omega[i] += moment * inv_inertia[i] * h;
    fx[i] = 0.0;
    fy[i] = 0.0;
    torque[i] = 0.0;
    x[i] += vx[i] * h;
    y[i] += vy[i] * h;
    angle[i] += omega[i] * h;
    if constexpr (Clumps) large_turns += turn_in_lane(cos_angle[i], sin_angle[i], omega[i] * h);
    const double speed2 = vx[i] * vx[i] + vy[i] * vy[i];
    const double fast_only = partner ? 0.0 : speed2, partner_only = partner ? speed2 : 0.0;
    const double step_travel = partner ? 0.0 : std::sqrt(speed2) * h;
    fast_speed2 = fast_speed2 > fast_only ? fast_speed2 : fast_only;
    partner_speed2 = partner_speed2 > partner_only ? partner_speed2 : partner_only;
    travel = travel > step_travel ? travel : step_travel;
  }
  if (large_turns > 0) [[unlikely]] {
    for (std::size_t i = begin; i < end; ++i) {
      const double d = omega[i] * h;  // the increment of the loop above, bit for bit
      if (turn_needs_library(d)) turn(cos_angle[i], sin_angle[i], d);
    }
  }
  // The listed pebbles (a fast body's all): in the copy, where the next coarse contacts read
  // them (coarse_contacts_on_copy); after the step's last move, in the pebble arrays.
  double* const pebble_x = last ? p.x.data() : copy.pebble_x.data();
  double* const pebble_y = last ? p.y.data() : copy.pebble_y.data();
  for (std::uint32_t j = m.pebble_start[begin]; j < m.pebble_start[end]; ++j) {
    const std::uint32_t i = m.pebble_entry[j];
    const std::size_t place = last ? m.pebble[j] : j;
    if constexpr (Clumps) {
      const Position at =
          pebble_position(x[i], y[i], cos_angle[i], sin_angle[i], m.offset_x[j], m.offset_y[j]);
      pebble_x[place] = at.x;
      pebble_y[place] = at.y;
    } else {
      pebble_x[place] = x[i];
      pebble_y[place] = y[i];
    }
  }
  // The body arrays take the copy back after the step's last move only; each body's pebbles, all
  // placed now, are checked against their halos there.
  bool overrun = false;
  if (last) {
    for (std::size_t i = begin; i < end; ++i) {
      const std::uint32_t k = m.body[i];
      b.x[k] = x[i];
      b.y[k] = y[i];
      b.vx[k] = vx[i];
      b.vy[k] = vy[i];
      b.omega[k] = omega[i];
      b.angle[k] = angle[i];
      b.cos_angle[k] = cos_angle[i];
      b.sin_angle[k] = sin_angle[i];
      const std::uint32_t partner = m.partner[i];
      if (partner != RateClasses::kNotPartner) {
        rc.scratch.partner_fx[partner] = share_fx[i];
        rc.scratch.partner_fy[partner] = share_fy[i];
        rc.scratch.partner_torque[partner] = share_torque[i];
        place_body_pebbles<Clumps>(b, p, k);
      }
      overrun |= beyond_halo(b, p, k);
    }
  }
  return {fast_speed2, partner_speed2, travel, overrun};
}

// Nested sub-steps (RateClasses::Config::inner_substeps > 1): coarse sub-step `substep`, after its
// contacts (compute_coarse_contact_forces). The fine partners first add their coarse contacts
// to their next inner kick and the coarse fast bodies and partners kick and drift by h on their
// compact copy (move_coarse_slots); then the inner sub-steps (the fine contacts, the fine bodies'
// damped kick and drift, the fine partners' undamped kick and drift by h / inner_substeps). The two
// sets share no body and no pair (build_nested_lists), so the coarse motion need not wait for
// the inner level.
// Each body's arithmetic is the same whichever thread does it, and the maxima are exact in any
// order: the bits do not depend on the threads.
template <DampingMode Mode, bool DampGravity, bool Clumps>
void advance_nested_sub_step(World& world, int substep, InnerContacts inner_contacts) {
  RateClasses& rc = world.rates;
  const BodyArrays a(world);
  const Bodies& b = world.bodies;
  Pebbles& p = world.pebbles;
  const int inner = rc.config.inner_substeps;
  const double h = world.settings.dt / rc.config.substeps, h_inner = h / inner;
  const double share = 1.0 / rc.config.substeps, inner_share = share / inner;
  double fast_speed2 = 0.0, partner_speed2 = 0.0, travel = 0.0;  // this thread's maxima
  const GatherView stored = gather_view(world.pairs);
  const bool last_coarse = substep + 1 == rc.config.substeps;
  // The fine partners sum their coarse contacts for their first inner kick; the coarse fast
  // bodies and partners sum theirs and move by h (this thread's share of each; the inner level
  // touches neither their bodies nor their pairs, so they move first, while their sums are in
  // cache). Both by world.balance's shares, timed for it.
  const double coarse_start = omp_get_wtime();
  const std::pair<std::size_t, std::size_t> kick_run =
      world.balance.share(rc.lists.fine_partner_slots);
  // A fine partner's coarse kick joins its first inner kick (as its slow kick: start_partner_step),
  // so that the inner contacts read the velocity of its last drift: its coarse contacts times the
  // inner sub-steps of h, which that kick multiplies by h / inner_substeps.
  const double inner_moves = inner;
  for (std::size_t slot = kick_run.first; slot < kick_run.second; ++slot) {
    const std::uint32_t k = rc.lists.coarse_slot_body[slot];
    const ContactSum sum =
        sum_contacts(stored, rc.lists.coarse_entries.data(), rc.lists.coarse_start[slot],
                     rc.lists.coarse_start[slot + 1]);
    a.fx[k] += sum.fx * inner_moves;
    a.fy[k] += sum.fy * inner_moves;
    a.torque[k] += sum.torque * inner_moves;
  }
  const CoarseMaxima coarse = move_coarse_slots<Mode, DampGravity, Clumps>(
      world.bodies, p, rc, stored, world.balance, world.settings.gravity.x(),
      world.settings.gravity.y(), h, share, last_coarse);
  world.balance.add_busy(omp_get_wtime() - coarse_start);
  fast_speed2 = coarse.fast_speed2;
  partner_speed2 = coarse.partner_speed2;
  travel = coarse.travel;
  bool overrun = coarse.overrun;  // this thread's: any pebble beyond its halo after its last move
  team_barrier();
  // One slot of the inner level by h_inner, after summing its contacts. Inlined: as a call it
  // reloads the column pointers on every slot (the same bits either way). A partner places only
  // its listed pebbles (RateClasses::Lists::fine_pebbles) but on its last move of the step
  // (every_pebble), when it places them all.
  auto advance_slot = [&](std::size_t slot, bool every_pebble) __attribute__((always_inline)) {
    const std::uint32_t k = rc.lists.fine_slot_body[slot],
                        partner = rc.lists.fine_slot_partner[slot];
    const ContactSum sum = sum_contacts(stored, rc.lists.fine_entries.data(),
                                        rc.lists.fine_start[slot], rc.lists.fine_start[slot + 1]);
    a.fx[k] += sum.fx;
    a.fy[k] += sum.fy;
    a.torque[k] += sum.torque;
    if (partner == RateClasses::kNotPartner) {
      const double speed2 = advance_body<Mode, DampGravity, Clumps>(a, k, h_inner);
      fast_speed2 = std::max(fast_speed2, speed2);
      travel = std::max(travel, std::sqrt(speed2) * h_inner);
      place_body_pebbles<Clumps>(b, p, k);
      return;
    }
    kick_partner(a, rc, partner, k, inner_share, h_inner);
    drift<Clumps>(a, k, h_inner);
    partner_speed2 = std::max(partner_speed2, a.vx[k] * a.vx[k] + a.vy[k] * a.vy[k]);
    if (every_pebble)
      place_body_pebbles<Clumps>(b, p, k);
    else
      place_listed_pebbles<Clumps>(b, p, k, rc.lists.fine_pebbles.data(),
                                   rc.lists.fine_pebble_start[slot],
                                   rc.lists.fine_pebble_start[slot + 1]);
  };
  // The inner level runs with the whole team: on one thread beside the coarse motion it is
  // slower and slows the coarse moves down too (bench/RESULTS.md, section 3).
  const auto fine = static_cast<std::ptrdiff_t>(rc.lists.fine_slot_body.size());
  for (int sub = 0; sub < inner; ++sub) {
    inner_contacts(world);
    const bool last_move = last_coarse && sub + 1 == inner;
#pragma omp for schedule(static) nowait
    for (std::ptrdiff_t j = 0; j < fine; ++j)
      advance_slot(static_cast<std::size_t>(j), last_move);
    // After the last move, this thread's slots (the same static split) against their halos:
    // apart from the move, whose loop is slower with the test in it.
    if (last_move) {
#pragma omp for schedule(static) nowait
      for (std::ptrdiff_t j = 0; j < fine; ++j)
        overrun |= beyond_halo(b, p, rc.lists.fine_slot_body[static_cast<std::size_t>(j)]);
    }
    team_barrier();
  }
  // The fine partners moved: the next coarse contacts read them from the copy.
  if (!last_coarse) load_coarse_tail(b, p, rc);
#pragma omp critical(gf_fast_speeds)
  {
    rc.stats.fast_max_speed = std::max(rc.stats.fast_max_speed, std::sqrt(fast_speed2));
    rc.stats.partner_max_speed = std::max(rc.stats.partner_max_speed, std::sqrt(partner_speed2));
    rc.stats.fast_max_travel = std::max(rc.stats.fast_max_travel, travel);
    rc.scratch.fast_overrun_seen = rc.scratch.fast_overrun_seen || overrun;
  }
  team_barrier();
  // At the step's end, as count_fast_set_overrun counts: the last moves checked every pebble of
  // the fast set (the coarse slots and the fine ones are all of it). Nothing reads the count or
  // the flag before the partners' damping ends at a barrier.
  if (last_coarse) record_fast_set_overrun(rc, world.conditions);
}

// The sub-step kernel for the scene's options, selected outside the loops (as select_kernel).
template <bool Nested, DampingMode Mode, bool DampGravity, bool Clumps>
void sub_step(World& world, int substep, InnerContacts inner_contacts) {
  if constexpr (Nested) {
    advance_nested_sub_step<Mode, DampGravity, Clumps>(world, substep, inner_contacts);
  } else {
    advance_fast_set<Mode, DampGravity, Clumps>(BodyArrays(world), world.bodies, world.pebbles,
                                                world.rates, world.conditions, world.settings.dt,
                                                substep);
  }
}

template <bool Nested>
void run_sub_step(World& world, int substep, InnerContacts inner_contacts) {
  using SubStepKernel = void (*)(World&, int, InnerContacts);
  static constexpr SubStepKernel kernels[2][2][2] = {
      {{sub_step<Nested, DampingMode::per_component, false, false>,
        sub_step<Nested, DampingMode::per_component, false, true>},
       {sub_step<Nested, DampingMode::per_component, true, false>,
        sub_step<Nested, DampingMode::per_component, true, true>}},
      {{sub_step<Nested, DampingMode::vector, false, false>,
        sub_step<Nested, DampingMode::vector, false, true>},
       {sub_step<Nested, DampingMode::vector, true, false>,
        sub_step<Nested, DampingMode::vector, true, true>}}};
  const WorldSettings& s = world.settings;
  const int mode = s.damping_mode == DampingMode::per_component ? 0 : 1;
  kernels[mode][s.damp_gravity ? 1 : 0][world.scene.has_clumps ? 1 : 0](world, substep,
                                                                        inner_contacts);
}

}  // namespace

void gather_and_advance_disks_in_team(World& world, DiskMaxima& maxima) {
  select_disk_run<true>(world)(BodyArrays(world), disk_pass(world), world.balance,
                               world.settings.dt, maxima);
}

double finish_disk_step(World& world, const DiskMaxima& maxima) {
  world.list_state.max_wall_displacement = advance_walls(world.walls, world.settings.dt);
  world.list_state.max_halo_excess = maxima.halo_excess;
  return std::sqrt(maxima.speed2);
}

void integrate_nested_sub_step(World& world, int substep, InnerContacts inner_contacts) {
  run_sub_step<true>(world, substep, inner_contacts);
}

void integrate_fast_bodies(World& world, int substep) {
  run_sub_step<false>(world, substep, nullptr);
}

}  // namespace gf
