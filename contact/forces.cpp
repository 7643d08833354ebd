#include "contact/forces.h"

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <stdexcept>

#include "contact/contact_view.h"
#include "contact/kinematics.h"
#include "contact/linear.h"
#include "contact/vector_kernels.h"
#include "core/arrays.h"
#include "core/parallel.h"

namespace gf {

namespace {

// What the scalar kernels and the gathers of one stage call read and write: the pebble pairs (and
// the pebble and body columns every contact reads: the wall pairs' too), the wall pairs, the
// bodies' accumulators (N/m, N m/m) and the stored results the gathers sum.
// The scene's options select the vector kernels' instantiation (PairKernelOptions).
struct ContactView {
  PebblePairView pairs;
  WallPairView walls;
  double *fx, *fy, *torque;
  GatherView stored;
  PairKernelOptions options;
  double dt;  // s, for the shear increment
};

ContactView contact_view(World& w, double dt) {
  return {pebble_pair_view(w),    wall_pair_view(w),    w.bodies.fx.data(),     w.bodies.fy.data(),
          w.bodies.torque.data(), gather_view(w.pairs), pair_kernel_options(w), dt};
}

// The force of one contact, on side a (N/m), and the torques on both bodies (N m/m).
struct ContactForce {
  double fx = 0.0, fy = 0.0, torque_a = 0.0, torque_b = 0.0;
  bool touching = false;
};

// A pebble pair's history after one evaluation (PairList: shear, normal_force, sliding).
struct PairHistory {
  double shear = 0.0, normal = 0.0;  // N/m
  std::uint8_t sliding = 0;
};

// One pebble-pebble candidate k from the shear history `shear_before` (N/m): geometry,
// kinematics, the linear law; its new history in `history` (apart: dropped, all zero).
template <bool Viscous>
inline ContactForce pebble_pair_force_from(const PebblePairView& v, std::size_t k, double dt,
                                           double shear_before, PairHistory& history) {
  const std::uint32_t a = v.pebble_a[k], b = v.pebble_b[k];
  const std::uint32_t body_a = v.body_a[k], body_b = v.body_b[k];
  const double dx = v.px[b] - v.px[a], dy = v.py[b] - v.py[a];
  const double radius_sum = v.radius[a] + v.radius[b];
  const double distance2 = dx * dx + dy * dy;
  if (distance2 >= radius_sum * radius_sum) {  // apart: the history is dropped
    history = {};
    return {};
  }
  const double distance = std::sqrt(distance2);
  // Coincident centres have no direction; any unit normal keeps the force finite.
  const double nx = distance > 0.0 ? dx / distance : 1.0;
  const double ny = distance > 0.0 ? dy / distance : 0.0;
  const double overlap = radius_sum - distance;
  // Contact point in the middle of the overlap; the levers run from each body's centroid to it.
  const contact::ContactPoint cp =
      contact::contact_point(v.px[a], v.py[a], nx, ny, v.radius[a], overlap);
  const double lever_ax = cp.x - v.bx[body_a], lever_ay = cp.y - v.by[body_a];
  const double lever_bx = cp.x - v.bx[body_b], lever_by = cp.y - v.by[body_b];
  const contact::NormalTangential rv = contact::relative_normal_tangential(
      v.vx[body_a], v.vy[body_a], v.omega[body_a], lever_ax, lever_ay, v.vx[body_b], v.vy[body_b],
      v.omega[body_b], lever_bx, lever_by, nx, ny);
  double effective_mass = 0.0;
  if constexpr (Viscous) effective_mass = 1.0 / (v.inv_mass[body_a] + v.inv_mass[body_b]);
  const contact::LinearContactForce f =
      contact::linear_contact<Viscous>(v.pair_params[v.params[k]], overlap, rv.normal,
                                       rv.tangential, shear_before, dt, effective_mass);
  history = {f.shear_spring, f.normal, f.sliding};
  // Force on a: pushed back along -n, shear along t = (-ny, nx); b gets the opposite.
  ContactForce out;
  out.fx = -f.normal * nx - f.shear * ny;
  out.fy = -f.normal * ny + f.shear * nx;
  out.torque_a = lever_ax * out.fy - lever_ay * out.fx;
  out.torque_b = -(lever_bx * out.fy - lever_by * out.fx);
  out.touching = true;
  return out;
}

// One pebble-pebble candidate k, its history stored at k.
template <bool Viscous>
inline ContactForce pebble_pair_force(const PebblePairView& v, std::size_t k, double dt) {
  PairHistory history;
  const ContactForce f = pebble_pair_force_from<Viscous>(v, k, dt, v.shear[k], history);
  v.shear[k] = history.shear;
  v.normal_force[k] = history.normal;
  v.sliding[k] = history.sliding;
  return f;
}

// One pebble-wall candidate k. The wall is side b; its point velocity is v_w + omega_w x r_w.
// Stores the force the wall receives and the contact point for the per-wall sums. With pebble a
// and its body as indices into the pebble and body columns of `bodies` (the pair list's own, or a
// compact copy's: coarse_copy_pair_view).
template <bool Viscous>
inline ContactForce wall_pair_force_at(const PebblePairView& bodies, const WallPairView& w,
                                       std::size_t k, std::uint32_t a, std::uint32_t body,
                                       double dt) {
  const std::uint16_t wall = w.wall[k];
  const double ex = w.x1[wall] - w.x0[wall], ey = w.y1[wall] - w.y0[wall];
  const double px = bodies.px[a], py = bodies.py[a], radius = bodies.radius[a];
  const double t_raw = ((px - w.x0[wall]) * ex + (py - w.y0[wall]) * ey) / (ex * ex + ey * ey);
  // Beyond an end point the pebble touches the corner only if that end point is free.
  const bool outside = (t_raw < 0.0 && !w.cap_start[wall]) || (t_raw > 1.0 && !w.cap_end[wall]);
  const double t = std::clamp(t_raw, 0.0, 1.0);
  const double dx = w.x0[wall] + t * ex - px, dy = w.y0[wall] + t * ey - py;
  const double distance2 = dx * dx + dy * dy;
  if (outside || distance2 >= radius * radius) {
    w.shear[k] = 0.0;
    w.normal_force[k] = 0.0;
    w.sliding[k] = 0;
    w.force_x[k] = 0.0;
    w.force_y[k] = 0.0;
    return {};
  }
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
  const contact::ContactPoint cp = contact::contact_point(px, py, nx, ny, radius, overlap);
  const double cx = cp.x, cy = cp.y;
  const double lever_ax = cx - bodies.bx[body], lever_ay = cy - bodies.by[body];
  const contact::NormalTangential rv = contact::relative_normal_tangential(
      bodies.vx[body], bodies.vy[body], bodies.omega[body], lever_ax, lever_ay, w.wall_vx[wall],
      w.wall_vy[wall], w.wall_omega[wall], cx - w.pivot_x[wall], cy - w.pivot_y[wall], nx, ny);
  double effective_mass = 0.0;
  if constexpr (Viscous) effective_mass = 1.0 / bodies.inv_mass[body];
  const contact::LinearContactForce f =
      contact::linear_contact<Viscous>(w.wall_params[w.params[k]], overlap, rv.normal,
                                       rv.tangential, w.shear[k], dt, effective_mass);
  w.shear[k] = f.shear_spring;
  w.normal_force[k] = f.normal;
  w.sliding[k] = f.sliding;
  ContactForce out;
  out.fx = -f.normal * nx - f.shear * ny;
  out.fy = -f.normal * ny + f.shear * nx;
  out.torque_a = lever_ax * out.fy - lever_ay * out.fx;
  out.touching = true;
  w.force_x[k] = -out.fx;
  w.force_y[k] = -out.fy;
  w.point_x[k] = cx;
  w.point_y[k] = cy;
  return out;
}

template <bool Viscous>
inline ContactForce wall_pair_force(const ContactView& v, std::size_t k) {
  return wall_pair_force_at<Viscous>(v.pairs, v.walls, k, v.walls.pebble[k], v.walls.body[k], v.dt);
}

inline void add_pair(const ContactView& v, std::size_t k, const ContactForce& f) {
  if (!f.touching) return;
  const std::uint32_t a = v.pairs.body_a[k], b = v.pairs.body_b[k];
  v.fx[a] += f.fx;
  v.fy[a] += f.fy;
  v.torque[a] += f.torque_a;
  v.fx[b] -= f.fx;
  v.fy[b] -= f.fy;
  v.torque[b] += f.torque_b;
}

inline void add_wall(const ContactView& v, std::size_t k, const ContactForce& f) {
  if (!f.touching) return;
  const std::uint32_t a = v.walls.body[k];
  v.fx[a] += f.fx;
  v.fy[a] += f.fy;
  v.torque[a] += f.torque_a;
}

// Colour by colour; within a colour no body appears twice, so the adds need no atomics. The
// order of the adds into one body is fixed by the colours: bitwise the same at any thread count.
// colors: pair_colors[c] .. pair_colors[c + 1] and wall_colors likewise for c < color_count, the
// last one the serial overflow colour.
template <bool Viscous>
void colored_forces(const ContactView& view, const std::uint32_t* pair_colors,
                    const std::uint32_t* wall_colors, int color_count) {
  const int regular_colors = color_count - 1;
#pragma omp parallel
  {
    for (int c = 0; c < regular_colors; ++c) {
      const auto pair_begin = static_cast<std::ptrdiff_t>(pair_colors[c]);
      const auto pair_end = static_cast<std::ptrdiff_t>(pair_colors[c + 1]);
      const auto wall_begin = static_cast<std::ptrdiff_t>(wall_colors[c]);
      const auto wall_end = static_cast<std::ptrdiff_t>(wall_colors[c + 1]);
      // Pebble and wall contacts of one colour share the body marks, so both loops may run
      // at once; the barrier after the second ends the colour.
#pragma omp for schedule(static) nowait
      for (std::ptrdiff_t k = pair_begin; k < pair_end; ++k) {
        const auto kk = static_cast<std::size_t>(k);
        add_pair(view, kk, pebble_pair_force<Viscous>(view.pairs, kk, view.dt));
      }
#pragma omp for schedule(static)
      for (std::ptrdiff_t k = wall_begin; k < wall_end; ++k) {
        const auto kk = static_cast<std::size_t>(k);
        add_wall(view, kk, wall_pair_force<Viscous>(view, kk));
      }
    }
#pragma omp single
    {
      const int overflow = color_count - 1;
      for (std::size_t k = pair_colors[overflow]; k < pair_colors[overflow + 1]; ++k)
        add_pair(view, k, pebble_pair_force<Viscous>(view.pairs, k, view.dt));
      for (std::size_t k = wall_colors[overflow]; k < wall_colors[overflow + 1]; ++k)
        add_wall(view, k, wall_pair_force<Viscous>(view, k));
    }
  }
}

inline void store_result(ContactResult* result, const ContactForce& f, std::size_t k) {
  result[k] = {f.fx, f.fy, {f.torque_a, f.torque_b}};
}

// This thread's run [first, second) of the items [begin, end) (thread_run, core/parallel.h).
inline std::pair<std::ptrdiff_t, std::ptrdiff_t> run_of(const TeamBalance* balance,
                                                        std::ptrdiff_t begin, std::ptrdiff_t end) {
  const auto n = static_cast<std::size_t>(std::max<std::ptrdiff_t>(end - begin, 0));
  const std::pair<std::size_t, std::size_t> share = thread_run(balance, n);
  return {begin + static_cast<std::ptrdiff_t>(share.first),
          begin + static_cast<std::ptrdiff_t>(share.second)};
}

// Evaluates pebble pairs [begin, end) (or, given pair_index, pairs pair_index[i] for i in that
// range) with the scalar kernel. Orphaned loop, no barrier; each thread its run (run_of).
// Given result_at_place (the near pairs' results: PairList::near_pair), the i-th pair's result goes
// to its place i there instead.
template <bool Viscous>
void evaluate_scalar_pairs(const PebblePairView& pairs, double dt, std::ptrdiff_t begin,
                           std::ptrdiff_t end, const std::uint32_t* pair_index,
                           const TeamBalance* balance, ContactResult* result_at_place = nullptr) {
  const auto [first, last] = run_of(balance, begin, end);
  for (std::ptrdiff_t i = first; i < last; ++i) {
    const std::size_t k = pair_index ? pair_index[i] : static_cast<std::size_t>(i);
    const ContactForce f = pebble_pair_force<Viscous>(pairs, k, dt);
    if (result_at_place)
      store_result(result_at_place, f, static_cast<std::size_t>(i));
    else
      store_result(pairs.result, f, k);
  }
}

// The pebble pairs of one set for the gather, with the given kernel: the range [begin, end), or
// the pairs pair_index lists there (a sub-step's set) with the scalar kernel, or (Near) the near
// pairs (PairList::near_pair: pair_index, [0, end)), whose sides the vector kernel reads from
// near_pairs (near_pebble_pair_view) and whose results go to their near places. Many listed
// pairs are apart: the scalar kernel's early exit costs less than the vector kernel's gathers and
// scatters of indexed pairs (bench/RESULTS.md, section 3).
struct PairSet {
  PairKernel kernel;
  std::ptrdiff_t begin, end;
  const std::uint32_t* pair_index;
  const PebblePairView* near_pairs;  // Near only
};

// Evaluates one set of pebble pairs (PairSet). Orphaned loop, no barrier.
template <bool Viscous, bool Near>
void evaluate_pair_set(const ContactView& view, const PairSet& set, const TeamBalance* balance) {
  if constexpr (Near) {
    if (set.kernel == PairKernel::scalar)
      evaluate_scalar_pairs<Viscous>(view.pairs, view.dt, 0, set.end, set.pair_index, balance,
                                     view.pairs.result);
    else
      evaluate_indexed_pebble_pairs(*set.near_pairs, set.pair_index, set.end, view.options, view.dt,
                                    balance);
  } else if (set.pair_index || set.kernel == PairKernel::scalar) {
    evaluate_scalar_pairs<Viscous>(view.pairs, view.dt, set.begin, set.end, set.pair_index,
                                   balance);
  } else if (set.kernel == PairKernel::automatic) {
    evaluate_disk_pairs(view.pairs, view.options, view.dt, set.begin, set.end, balance);
  } else {
    evaluate_pebble_pairs(view.pairs, view.options, view.dt, set.begin, set.end, balance);
  }
}

// Evaluates wall pairs [wall_begin, wall_end) (or, given wall_index, pairs wall_index[i] for i in
// that range); each stores the torque on its body for the gather (its force is stored with the
// pair). Given places (with wall_index), the i-th pair's pebble and body are pebble_place[i] and
// body_place[i] in the columns of `bodies` (a compact copy's: coarse_contacts_on_copy) instead of
// the pair list's. Orphaned loop without a barrier; each thread its run (run_of).
template <bool Viscous>
void evaluate_wall_pairs(const PebblePairView& bodies, const WallPairView& walls, double dt,
                         std::ptrdiff_t wall_begin, std::ptrdiff_t wall_end,
                         const std::uint32_t* wall_index, const TeamBalance* balance,
                         const std::uint32_t* pebble_place = nullptr,
                         const std::uint32_t* body_place = nullptr) {
  const auto [first, last] = run_of(balance, wall_begin, wall_end);
  for (std::ptrdiff_t i = first; i < last; ++i) {
    const std::size_t k = wall_index ? wall_index[i] : static_cast<std::size_t>(i);
    const std::uint32_t pebble = pebble_place ? pebble_place[i] : walls.pebble[k];
    const std::uint32_t body = body_place ? body_place[i] : walls.body[k];
    walls.torque[k] = wall_pair_force_at<Viscous>(bodies, walls, k, pebble, body, dt).torque_a;
  }
}

// Every body of a set sums its own contacts in the order of its list and adds them to its
// accumulators: body i of the set is i itself (Listed = false) or bodies[i]; its entries are
// entries[start[i] .. start[i + 1]). The summation order per body is fixed, so the bits are the
// same at any thread count (and any split: each thread its run, run_of). Orphaned loop without
// a barrier. Sign: sum_contacts'.
struct GatherSet {
  const std::uint32_t* bodies;  // Listed only
  std::ptrdiff_t count;
  const std::uint32_t *start, *entries;
};
template <bool Listed, SideSign Sign = SideSign::branch>
void gather_in_team(const ContactView& view, const GatherSet& set, const TeamBalance* balance) {
  const auto [first, last] = run_of(balance, 0, set.count);
  for (std::ptrdiff_t i = first; i < last; ++i) {
    const std::ptrdiff_t b = Listed ? static_cast<std::ptrdiff_t>(set.bodies[i]) : i;
    const ContactSum sum =
        sum_contacts<Sign>(view.stored, set.entries, set.start[i], set.start[i + 1]);
    view.fx[b] += sum.fx;
    view.fy[b] += sum.fy;
    view.torque[b] += sum.torque;
  }
}

// The wall pairs of one set: [begin, end), or the pairs index lists there.
struct WallSet {
  std::ptrdiff_t begin, end;
  const std::uint32_t* index;
};

// Evaluates one contact set (its pebble pairs and wall pairs) and ends with a barrier: every
// result stored. Orphaned loops: called by every thread of a team, or by one thread outside a
// parallel region. With balance, each thread takes its runs from it and reports the time it spent
// in them (TeamBalance::add_busy). Near: the pebble pairs are the near pairs.
template <bool Viscous, bool Near = false>
void evaluate_set_in_team(const ContactView& view, const PairSet& pairs, const WallSet& walls,
                          TeamBalance* balance) {
  const double evaluate_start = balance ? omp_get_wtime() : 0.0;
  evaluate_pair_set<Viscous, Near>(view, pairs, balance);
  evaluate_wall_pairs<Viscous>(view.pairs, view.walls, view.dt, walls.begin, walls.end, walls.index,
                               balance);
  if (balance) balance->add_busy(omp_get_wtime() - evaluate_start);
  team_barrier();
}

// evaluate_set_in_team, then every body of the set sums its own contacts (gather_in_team); ends
// with a barrier unless closing_barrier is false.
template <bool Viscous, bool Listed, SideSign Sign = SideSign::branch, bool Near = false>
void evaluate_and_gather_in_team(const ContactView& view, const PairSet& pairs,
                                 const WallSet& walls, const GatherSet& gather,
                                 TeamBalance* balance = nullptr, bool closing_barrier = true) {
  evaluate_set_in_team<Viscous, Near>(view, pairs, walls, balance);
  const double gather_start = balance ? omp_get_wtime() : 0.0;
  gather_in_team<Listed, Sign>(view, gather, balance);
  if (balance) balance->add_busy(omp_get_wtime() - gather_start);
  if (closing_barrier) team_barrier();
}

// The kernel for this step's slow pebble pairs: the disk kernel is automatic's for disks
// (PairKernel::automatic stands for it below); a scene with clumps takes the vector or the scalar
// pebble kernel, timed against each other on the probe steps (PairKernelChoice).
bool chooses_pair_kernel_by_time(const World& world) {
  return world.settings.pair_kernel == PairKernel::automatic && world.scene.has_clumps;
}

PairKernel slow_pair_kernel(const World& world, bool& timed) {
  timed = false;
  if (!chooses_pair_kernel_by_time(world)) return world.settings.pair_kernel;
  const PairKernelChoice& choice = world.kernel_choice;
  if (choice.step_in_period < PairKernelChoice::kProbeSteps) {
    timed = true;
    return choice.step_in_period % 2 == 0 ? PairKernel::scalar : PairKernel::pebble;
  }
  return choice.vector ? PairKernel::pebble : PairKernel::scalar;
}

void record_pair_kernel_time(World& world, PairKernel kernel, bool timed, double seconds) {
  if (!chooses_pair_kernel_by_time(world)) return;
  PairKernelChoice& choice = world.kernel_choice;
  ++choice.steps_with[kernel == PairKernel::pebble ? 1 : 0];
  if (timed) {
    choice.probe_seconds[kernel == PairKernel::pebble ? 1 : 0] += seconds;
    if (choice.step_in_period == PairKernelChoice::kProbeSteps - 1) {
      choice.vector = choice.probe_seconds[1] < choice.probe_seconds[0];
      choice.probe_seconds[0] = choice.probe_seconds[1] = 0.0;
    }
  }
  choice.step_in_period = (choice.step_in_period + 1) % PairKernelChoice::kProbeInterval;
}

// The slow set's pairs (every pair on one rate) evaluated with `kernel` and gathered onto every
// body, the threads' runs from balance (evaluate_and_gather_in_team). Team-callable. With valid
// near pairs (broadphase/near_pairs.h, near_pairs their view), only those, and each body's list
// without the others: the same bits.
template <bool Viscous, SideSign Sign>
void slow_contacts_in_team(const ContactView& view, const PairList& pl,
                           const PebblePairView& near_pairs, std::ptrdiff_t bodies,
                           PairKernel kernel, TeamBalance& balance, bool closing_barrier) {
  const WallSet walls{0, static_cast<std::ptrdiff_t>(pl.fast_wall_begin), nullptr};
  if (pl.near_valid) {
    const PairSet near{kernel, 0, static_cast<std::ptrdiff_t>(pl.near_pair.size()),
                       pl.near_pair.data(), &near_pairs};
    evaluate_and_gather_in_team<Viscous, false, Sign, true>(
        view, near, walls,
        GatherSet{nullptr, bodies, pl.near_body_start.data(), pl.near_body_entries.data()},
        &balance, closing_barrier);
    return;
  }
  const PairSet pairs{kernel, 0, static_cast<std::ptrdiff_t>(pl.fast_pair_begin), nullptr, nullptr};
  evaluate_and_gather_in_team<Viscous, false, Sign>(
      view, pairs, walls, GatherSet{nullptr, bodies, pl.body_start.data(), pl.body_entries.data()},
      &balance, closing_barrier);
}

// Each contact stores its result; each body then sums its own contacts. Multi-rate: the slow set
// only (fast_gathered_forces does the rest).
template <bool Viscous>
void gathered_forces(World& world) {
  const ContactView view = contact_view(world, world.settings.dt);
  const PebblePairView near_pairs = near_pebble_pair_view(world);
  const auto bodies = static_cast<std::ptrdiff_t>(world.bodies.size());
  bool timed = false;
  const PairKernel kernel = slow_pair_kernel(world, timed);
  const double start = timed ? omp_get_wtime() : 0.0;
  if (world.scene.has_clumps) {
#pragma omp parallel
    slow_contacts_in_team<Viscous, SideSign::table>(view, world.pairs, near_pairs, bodies, kernel,
                                                    world.balance, true);
  } else {
#pragma omp parallel
    slow_contacts_in_team<Viscous, SideSign::branch>(view, world.pairs, near_pairs, bodies, kernel,
                                                     world.balance, true);
  }
  record_pair_kernel_time(world, kernel, timed, timed ? omp_get_wtime() - start : 0.0);
}

// One sub-step of the fast set: the contacts that involve a fast body, with dt / substeps for the
// shear increment, gathered onto the fast bodies and their slow partners. Team-callable (the
// sub-steps run in one team: engine/step.cpp).
template <bool Viscous>
void fast_gathered_forces(World& world) {
  const RateClasses& rc = world.rates;
  const ContactView view = contact_view(world, world.settings.dt / rc.config.substeps);
  const PairList& pl = world.pairs;
  const PairSet pairs{PairKernel::scalar, 0,
                      static_cast<std::ptrdiff_t>(rc.lists.active_fast_pairs.size()),
                      rc.lists.active_fast_pairs.data(), nullptr};
  const WallSet walls{pl.fast_wall_begin, static_cast<std::ptrdiff_t>(pl.wall_pair_count()),
                      nullptr};
  const GatherSet gather{rc.lists.fast_gather_bodies.data(),
                         static_cast<std::ptrdiff_t>(rc.lists.fast_gather_bodies.size()),
                         rc.lists.fast_start.data(), rc.lists.fast_entries.data()};
  evaluate_and_gather_in_team<Viscous, true>(view, pairs, walls, gather);
}

// Nested sub-steps (RateClasses::Config::inner_substeps): the inner level's contacts, pairs and
// wall_pairs (by index), with dt for the shear increment, each storing its result; the slots sum
// their own as they move (integrate_nested_sub_step), so no gather pass of its own. A few hundred
// pairs: equal halves of the team. Team-callable; ends with a barrier. (The coarse level reads
// its compact copy: coarse_contacts_on_copy.)
template <bool Viscous>
void evaluate_level_contacts(World& world, double dt, const std::vector<std::uint32_t>& pairs,
                             const std::vector<std::uint32_t>& wall_pairs) {
  const ContactView view = contact_view(world, dt);
  evaluate_scalar_pairs<Viscous>(view.pairs, dt, 0, static_cast<std::ptrdiff_t>(pairs.size()),
                                 pairs.data(), nullptr);
  evaluate_wall_pairs<Viscous>(view.pairs, view.walls, dt, 0,
                               static_cast<std::ptrdiff_t>(wall_pairs.size()), wall_pairs.data(),
                               nullptr);
  team_barrier();
}

// Nested sub-steps: the coarse level's contacts, reading positions and velocities from the compact
// copy of its bodies and pebbles (RateClasses::CoarseMotion) instead of the body and pebble arrays
// they lie scattered in: the pebble pairs with the vector pebble kernel over the fast block (its
// fine pairs' lanes dropped), the wall pairs with the scalar kernel. The same values and
// operations, so the same bits as the scalar kernel over coarse_pairs and coarse_wall_pairs on
// the body arrays. Read from the scattered arrays, the vector kernel's gathers would make it
// slower than the scalar one (bench/RESULTS.md, section 3). Team-callable; ends with a barrier.
// The pebble pairs split by balance's shares (their time reported there), the wall pairs in
// equal halves.
template <bool Viscous>
void coarse_contacts_on_copy(World& world, double dt, TeamBalance* balance) {
  const RateClasses& rc = world.rates;
  const RateClasses::CoarseMotion& m = rc.lists.coarse_motion;
  const PairList& pl = world.pairs;
  const PebblePairView on_copy = coarse_copy_pair_view(world);
  const double start = balance ? omp_get_wtime() : 0.0;
  if (!rc.lists.coarse_pairs.empty())  // the copy may be empty
    evaluate_pebble_pairs_in_set(on_copy, m.block_in_set.data(),
                                 static_cast<std::ptrdiff_t>(pl.pair_count() - pl.fast_pair_begin),
                                 pair_kernel_options(world), dt, balance);
  if (balance) balance->add_busy(omp_get_wtime() - start);
  evaluate_wall_pairs<Viscous>(on_copy, wall_pair_view(world), dt, 0,
                               static_cast<std::ptrdiff_t>(rc.lists.coarse_wall_pairs.size()),
                               rc.lists.coarse_wall_pairs.data(), nullptr, m.wall_pebble.data(),
                               m.wall_body.data());
  team_barrier();
}

}  // namespace

namespace {

// Per-wall sums of wall pairs [begin, end) (or index[begin .. end)) times weight, in the fixed
// order of the list (deterministic, and cheap: few wall contacts).
void add_wall_sums(const PairList& pl, Walls& walls, std::size_t begin, std::size_t end,
                   double weight, const std::uint32_t* index = nullptr) {
  for (std::size_t i = begin; i < end; ++i) {
    const std::size_t k = index ? index[i] : i;
    if (pl.wall_normal_force[k] == 0.0 && pl.wall_force_x[k] == 0.0 && pl.wall_force_y[k] == 0.0)
      continue;
    const std::uint16_t w = pl.wall_index[k];
    walls.force_x[w] += weight * pl.wall_force_x[k];
    walls.force_y[w] += weight * pl.wall_force_y[k];
    walls.moment[w] += weight * ((pl.wall_point_x[k] - walls.pivot_x[w]) * pl.wall_force_y[k] -
                                 (pl.wall_point_y[k] - walls.pivot_y[w]) * pl.wall_force_x[k]);
  }
}

// Counting sort of contact sides by body over pebble pairs [p0, p1) (or pair_index[p0 .. p1))
// and wall pairs [w0, w1) (or wall_index[w0 .. w1)): start[i] .. start[i + 1] lists the entries of
// body slot_of[body] == i in increasing order of the pairs visited.
void build_body_lists(const PairList& pl, std::size_t p0, std::size_t p1, std::size_t w0,
                      std::size_t w1, const std::vector<std::uint32_t>& slot_of, std::size_t slots,
                      std::vector<std::uint32_t>& start, std::vector<std::uint32_t>& entries,
                      std::vector<std::uint32_t>& cursor, const std::uint32_t* pair_index = nullptr,
                      const std::uint32_t* wall_index = nullptr) {
  auto pair = [&](std::size_t i) { return pair_index ? pair_index[i] : i; };
  auto wall = [&](std::size_t i) { return wall_index ? wall_index[i] : i; };
  start.assign(slots + 1, 0);
  for (std::size_t i = p0; i < p1; ++i) {
    const std::size_t k = pair(i);
    ++start[slot_of[pl.body_a[k]] + 1];
    ++start[slot_of[pl.body_b[k]] + 1];
  }
  for (std::size_t i = w0; i < w1; ++i)
    ++start[slot_of[pl.wall_body[wall(i)]] + 1];
  for (std::size_t i = 1; i <= slots; ++i)
    start[i] += start[i - 1];
  entries.resize(start[slots]);
  cursor.assign(start.begin(), start.end() - 1);
  const std::size_t pairs = pl.pair_count();
  for (std::size_t i = p0; i < p1; ++i) {
    const std::size_t k = pair(i);
    entries[cursor[slot_of[pl.body_a[k]]]++] = static_cast<std::uint32_t>(2 * k);
    entries[cursor[slot_of[pl.body_b[k]]]++] = static_cast<std::uint32_t>(2 * k + 1);
  }
  for (std::size_t i = w0; i < w1; ++i) {
    const std::size_t k = wall(i);
    entries[cursor[slot_of[pl.wall_body[k]]]++] = static_cast<std::uint32_t>(2 * pairs + k);
  }
}

// The partners of the active fast pairs, the gather set they form with the fast bodies and its
// contact lists. Reads rc.lists.active_fast_pairs and, per body, scratch.body_flag (1: in an active
// pair or a fast wall pair).
void build_fast_lists(World& world) {
  RateClasses& rc = world.rates;
  const PairList& pl = world.pairs;
  const std::vector<std::uint8_t>& active = world.scratch.body_flag;
  rc.lists.partner_bodies.clear();
  rc.lists.idle_partner_bodies.clear();
  for (const std::uint32_t k : rc.lists.partner_candidates)
    (active[k] ? rc.lists.partner_bodies : rc.lists.idle_partner_bodies).push_back(k);
  // A body with a pending swing that is no partner now drifts with the slow bodies from its end
  // velocity: the swing goes back into its velocity here (the partners take theirs at their
  // kick). Both lists increase.
  Bodies& b = world.bodies;
  std::size_t next = 0;
  for (const std::uint32_t k : rc.state.swung_bodies) {
    while (next < rc.lists.partner_bodies.size() && rc.lists.partner_bodies[next] < k)
      ++next;
    if (next < rc.lists.partner_bodies.size() && rc.lists.partner_bodies[next] == k) continue;
    restore_end_velocity(b, rc, k);
  }
  // The gather set: fast bodies and active partners, merged in increasing order.
  rc.lists.fast_gather_bodies.resize(rc.lists.fast_bodies.size() + rc.lists.partner_bodies.size());
  std::merge(rc.lists.fast_bodies.begin(), rc.lists.fast_bodies.end(),
             rc.lists.partner_bodies.begin(), rc.lists.partner_bodies.end(),
             rc.lists.fast_gather_bodies.begin());
  std::vector<std::uint32_t>& slot_of = world.scratch.body_slot;
  slot_of.resize(world.bodies.size());
  for (std::size_t i = 0; i < rc.lists.fast_gather_bodies.size(); ++i)
    slot_of[rc.lists.fast_gather_bodies[i]] = static_cast<std::uint32_t>(i);
  build_body_lists(pl, 0, rc.lists.active_fast_pairs.size(), pl.fast_wall_begin,
                   pl.wall_pair_count(), slot_of, rc.lists.fast_gather_bodies.size(),
                   rc.lists.fast_start, rc.lists.fast_entries, world.scratch.color_fill,
                   rc.lists.active_fast_pairs.data());
  for (auto* v : {&rc.scratch.partner_fx, &rc.scratch.partner_fy, &rc.scratch.partner_torque,
                  &rc.scratch.partner_x0, &rc.scratch.partner_y0, &rc.scratch.partner_angle0})
    v->resize(rc.lists.partner_bodies.size());
}

}  // namespace

// Every fast pair and every partner candidate takes part in the sub-steps (their lists).
static void activate_every_fast_pair(World& world) {
  RateClasses& rc = world.rates;
  const PairList& pl = world.pairs;
  rc.lists.active_fast_pairs.resize(pl.pair_count() - pl.fast_pair_begin);
  for (std::size_t i = 0; i < rc.lists.active_fast_pairs.size(); ++i)
    rc.lists.active_fast_pairs[i] = static_cast<std::uint32_t>(pl.fast_pair_begin + i);
  std::vector<std::uint8_t>& active = world.scratch.body_flag;
  active.assign(world.bodies.size(), 0);
  for (const std::uint32_t k : rc.lists.partner_candidates)
    active[k] = 1;
  build_fast_lists(world);
}

namespace {

// Nested sub-steps, at a list build (every fast pair and candidate takes part): the levels. A
// fast body is fine if one of its pairs or wall pairs is of a kind that needs the inner sub-step
// (RateClasses::Config::fine_pair_kind), or if it moves fast (below); a fast pair is fine if it
// involves a fine body, and its slow side is then a fine partner; every other fast pair is coarse.
// A coarse pair never involves a fine body, so the inner sub-steps and the coarse bodies' motion
// touch disjoint data.
void build_nested_lists(World& world) {
  RateClasses& rc = world.rates;
  const Bodies& b = world.bodies;
  const PairList& pl = world.pairs;
  const std::size_t kinds = rc.config.template_fast.size();
  constexpr std::uint8_t kFine = 1, kFinePartner = 2;
  std::vector<std::uint8_t>& level = rc.scratch.body_level;
  level.assign(b.size(), 0);
  auto fast = [&](std::uint32_t body) { return rc.config.template_fast[b.template_id[body]] != 0; };
  for (std::size_t k = pl.fast_pair_begin; k < pl.pair_count(); ++k) {
    const std::uint32_t ba = pl.body_a[k], bb = pl.body_b[k];
    if (!rc.config.fine_pair_kind[b.template_id[ba] * kinds + b.template_id[bb]]) continue;
    if (fast(ba)) level[ba] = kFine;
    if (fast(bb)) level[bb] = kFine;
  }
  for (std::size_t k = pl.fast_wall_begin; k < pl.wall_pair_count(); ++k)
    if (rc.config.fine_wall_kind[b.template_id[pl.wall_body[k]]]) level[pl.wall_body[k]] = kFine;
  // The fast movers of the last list build (mark_fast_movers) take the inner level too.
  for (const std::uint32_t k : rc.lists.fast_bodies)
    if (k < rc.state.fine_by_speed.size() && rc.state.fine_by_speed[k] != 0) level[k] = kFine;
  // A pair with an inner-level side is evaluated on the inner level, and each level gathers onto
  // its own slots: so a fast body sharing a pair of any kind with an inner-level body takes the
  // inner level too (a slow one becomes a fine partner, below). Without this a coarse-kind pair
  // between two fast bodies on different levels (two dust sizes; or a fast mover against a
  // coarse-kind neighbour) would be gathered through the other level's slot index: the force
  // would go to another body, or past the end of the list. The level spreads along chains of
  // fast bodies, hence the worklist; none of the paper's scenes spreads it (their fast-fast pairs
  // are of a fine kind), and then it costs one pass over the fast pairs.
  std::vector<std::uint32_t> joined;
  for (std::size_t k = pl.fast_pair_begin; k < pl.pair_count(); ++k) {
    const std::uint32_t ba = pl.body_a[k], bb = pl.body_b[k];
    if (level[ba] == kFine && level[bb] != kFine && fast(bb)) {
      level[bb] = kFine;
      joined.push_back(bb);
    } else if (level[bb] == kFine && level[ba] != kFine && fast(ba)) {
      level[ba] = kFine;
      joined.push_back(ba);
    }
  }
  if (!joined.empty()) {
    // Each body's fast pairs (build_body_lists, every body its own slot), then the spread from
    // the bodies that joined.
    std::vector<std::uint32_t> own_slot(b.size()), first, entries, cursor;
    std::iota(own_slot.begin(), own_slot.end(), 0u);
    build_body_lists(pl, pl.fast_pair_begin, pl.pair_count(), 0, 0, own_slot, b.size(), first,
                     entries, cursor);
    while (!joined.empty()) {
      const std::uint32_t body = joined.back();
      joined.pop_back();
      for (std::uint32_t e = first[body]; e < first[body + 1]; ++e) {
        const std::uint32_t k = entries[e] >> 1;  // entries are 2 k + side
        const std::uint32_t other = pl.body_a[k] == body ? pl.body_b[k] : pl.body_a[k];
        if (level[other] == kFine || !fast(other)) continue;
        level[other] = kFine;
        joined.push_back(other);
      }
    }
  }
  rc.lists.coarse_pairs.clear();
  rc.lists.fine_pairs.clear();
  for (std::size_t k = pl.fast_pair_begin; k < pl.pair_count(); ++k) {
    const std::uint32_t ba = pl.body_a[k], bb = pl.body_b[k];
    if (level[ba] != kFine && level[bb] != kFine) {
      rc.lists.coarse_pairs.push_back(static_cast<std::uint32_t>(k));
      continue;
    }
    rc.lists.fine_pairs.push_back(static_cast<std::uint32_t>(k));
    if (!fast(ba)) level[ba] = kFinePartner;
    if (!fast(bb)) level[bb] = kFinePartner;
  }
  rc.lists.coarse_wall_pairs.clear();
  rc.lists.fine_wall_pairs.clear();
  for (std::size_t k = pl.fast_wall_begin; k < pl.wall_pair_count(); ++k)
    (level[pl.wall_body[k]] == kFine ? rc.lists.fine_wall_pairs : rc.lists.coarse_wall_pairs)
        .push_back(static_cast<std::uint32_t>(k));
  rc.lists.fine_bodies.clear();
  rc.lists.coarse_fast_bodies.clear();
  for (const std::uint32_t k : rc.lists.fast_bodies)
    (level[k] == kFine ? rc.lists.fine_bodies : rc.lists.coarse_fast_bodies).push_back(k);
  // The slots: a fast body (kNotPartner) or partner i, merged in increasing body order.
  auto merge_slots = [&](const std::vector<std::uint32_t>& fast_list, bool fine_partners,
                         std::vector<std::uint32_t>& body, std::vector<std::uint32_t>& partner) {
    std::size_t f = 0;
    for (std::size_t i = 0; i <= rc.lists.partner_bodies.size(); ++i) {
      const bool end = i == rc.lists.partner_bodies.size();
      const std::uint32_t k = end ? 0 : rc.lists.partner_bodies[i];
      if (!end && (level[k] == kFinePartner) != fine_partners) continue;
      for (; f < fast_list.size() && (end || fast_list[f] < k); ++f) {
        body.push_back(fast_list[f]);
        partner.push_back(RateClasses::kNotPartner);
      }
      if (end) break;
      body.push_back(k);
      partner.push_back(static_cast<std::uint32_t>(i));
    }
  };
  rc.lists.coarse_slot_body.clear();
  rc.lists.coarse_slot_partner.clear();
  const std::vector<std::uint32_t> none;
  merge_slots(none, true, rc.lists.coarse_slot_body,
              rc.lists.coarse_slot_partner);  // the fine partners
  rc.lists.fine_partner_slots = rc.lists.coarse_slot_body.size();
  merge_slots(rc.lists.coarse_fast_bodies, false, rc.lists.coarse_slot_body,
              rc.lists.coarse_slot_partner);
  rc.lists.fine_slot_body.clear();
  rc.lists.fine_slot_partner.clear();
  merge_slots(rc.lists.fine_bodies, true, rc.lists.fine_slot_body, rc.lists.fine_slot_partner);
  // Each level's contact lists over its slots.
  std::vector<std::uint32_t>& slot_of = world.scratch.body_slot;
  slot_of.resize(b.size());
  auto list_level = [&](const std::vector<std::uint32_t>& slot_body,
                        const std::vector<std::uint32_t>& pairs,
                        const std::vector<std::uint32_t>& wall_pairs,
                        std::vector<std::uint32_t>& start, std::vector<std::uint32_t>& entries) {
    for (std::size_t i = 0; i < slot_body.size(); ++i)
      slot_of[slot_body[i]] = static_cast<std::uint32_t>(i);
    build_body_lists(pl, 0, pairs.size(), 0, wall_pairs.size(), slot_of, slot_body.size(), start,
                     entries, world.scratch.color_fill, pairs.data(), wall_pairs.data());
  };
  list_level(rc.lists.coarse_slot_body, rc.lists.coarse_pairs, rc.lists.coarse_wall_pairs,
             rc.lists.coarse_start, rc.lists.coarse_entries);
  list_level(rc.lists.fine_slot_body, rc.lists.fine_pairs, rc.lists.fine_wall_pairs,
             rc.lists.fine_start, rc.lists.fine_entries);
  // The pebbles each slot's sub-steps place: a fast body's all, a partner's listed ones.
  std::vector<std::uint8_t>& listed = rc.scratch.pebble_listed;
  listed.assign(world.pebbles.size(), 0);
  for (std::size_t k = pl.fast_pair_begin; k < pl.pair_count(); ++k)
    listed[pl.pebble_a[k]] = listed[pl.pebble_b[k]] = 1;
  for (std::size_t k = pl.fast_wall_begin; k < pl.wall_pair_count(); ++k)
    listed[pl.wall_pebble[k]] = 1;
  auto list_pebbles = [&](const std::vector<std::uint32_t>& slot_body,
                          const std::vector<std::uint32_t>& slot_partner,
                          std::vector<std::uint32_t>& start, std::vector<std::uint32_t>& pebbles) {
    start.resize(slot_body.size() + 1);
    pebbles.clear();
    for (std::size_t i = 0; i < slot_body.size(); ++i) {
      start[i] = static_cast<std::uint32_t>(pebbles.size());
      const std::uint32_t k = slot_body[i];
      const bool partner = slot_partner[i] != RateClasses::kNotPartner;
      for (std::uint32_t q = b.first_pebble[k]; q < b.first_pebble[k] + b.pebble_count[k]; ++q)
        if (!partner || listed[q]) pebbles.push_back(q);
    }
    start[slot_body.size()] = static_cast<std::uint32_t>(pebbles.size());
  };
  list_pebbles(rc.lists.coarse_slot_body, rc.lists.coarse_slot_partner,
               rc.lists.coarse_pebble_start, rc.lists.coarse_pebbles);
  list_pebbles(rc.lists.fine_slot_body, rc.lists.fine_slot_partner, rc.lists.fine_pebble_start,
               rc.lists.fine_pebbles);
  // The compact copy of the coarse level's moving slots: their constants and listed pebbles.
  RateClasses::CoarseMotion& m = rc.lists.coarse_motion;
  RateClasses::CoarseCopy& copy = rc.scratch.coarse_copy;
  const std::size_t first = rc.lists.fine_partner_slots,
                    moving = rc.lists.coarse_slot_body.size() - first;
  m.body.assign(rc.lists.coarse_slot_body.begin() + static_cast<std::ptrdiff_t>(first),
                rc.lists.coarse_slot_body.end());
  m.partner.assign(rc.lists.coarse_slot_partner.begin() + static_cast<std::ptrdiff_t>(first),
                   rc.lists.coarse_slot_partner.end());
  for (auto* v : {&m.is_partner, &m.inv_inertia, &m.mass, &m.alpha, &copy.angle, &copy.cos_angle,
                  &copy.sin_angle, &copy.fx, &copy.fy, &copy.torque, &copy.share_fx, &copy.share_fy,
                  &copy.share_torque})
    v->resize(moving);
  // The columns the coarse contacts read also hold the kick-only slots (the tail).
  for (auto* v : {&m.inv_mass, &copy.x, &copy.y, &copy.vx, &copy.vy, &copy.omega})
    v->resize(moving + first);
  m.pebble_start.resize(moving + 1);
  m.pebble.clear();
  m.pebble_entry.clear();
  m.offset_x.clear();
  m.offset_y.clear();
  for (std::size_t i = 0; i < moving; ++i) {
    const std::uint32_t k = m.body[i];
    m.is_partner[i] = m.partner[i] != RateClasses::kNotPartner ? 1.0 : 0.0;
    m.inv_mass[i] = b.inv_mass[k];
    m.inv_inertia[i] = b.inv_inertia[k];
    m.mass[i] = b.mass[k];
    m.alpha[i] = b.local_damping[k];
    m.pebble_start[i] = static_cast<std::uint32_t>(m.pebble.size());
    for (std::uint32_t j = rc.lists.coarse_pebble_start[first + i];
         j < rc.lists.coarse_pebble_start[first + i + 1]; ++j) {
      const std::uint32_t q = rc.lists.coarse_pebbles[j];
      m.pebble.push_back(q);
      m.pebble_entry.push_back(static_cast<std::uint32_t>(i));
      m.offset_x.push_back(world.pebbles.offset_x[q]);
      m.offset_y.push_back(world.pebbles.offset_y[q]);
    }
  }
  m.pebble_start[moving] = static_cast<std::uint32_t>(m.pebble.size());
  // The tail (the kick-only slots, coarse slots [0, first), and their listed pebbles) and every
  // body's and pebble's place in the copy.
  for (std::size_t t = 0; t < first; ++t)
    m.inv_mass[moving + t] = b.inv_mass[rc.lists.coarse_slot_body[t]];
  std::vector<std::uint32_t>& body_place = world.scratch.body_slot;
  std::vector<std::uint32_t>& pebble_place = world.scratch.pebble_slot;
  pebble_place.resize(world.pebbles.size());
  for (std::size_t i = 0; i < moving; ++i)
    body_place[m.body[i]] = static_cast<std::uint32_t>(i);
  for (std::size_t t = 0; t < first; ++t)
    body_place[rc.lists.coarse_slot_body[t]] = static_cast<std::uint32_t>(moving + t);
  const std::size_t listed_count = m.pebble.size();
  m.pebble_radius.resize(listed_count + rc.lists.coarse_pebble_start[first]);
  copy.pebble_x.resize(m.pebble_radius.size());
  copy.pebble_y.resize(m.pebble_radius.size());
  for (std::size_t j = 0; j < m.pebble_radius.size(); ++j) {
    const std::uint32_t q =
        j < listed_count ? m.pebble[j] : rc.lists.coarse_pebbles[j - listed_count];
    pebble_place[q] = static_cast<std::uint32_t>(j);
    m.pebble_radius[j] = world.pebbles.radius[q];
  }
  const std::size_t block = pl.pair_count() - pl.fast_pair_begin;
  for (auto* v : {&m.block_pebble_a, &m.block_pebble_b, &m.block_body_a, &m.block_body_b})
    v->assign(block, 0);
  m.block_in_set.assign(block, 0.0);
  for (const std::uint32_t k : rc.lists.coarse_pairs) {
    const std::size_t j = k - pl.fast_pair_begin;
    m.block_pebble_a[j] = pebble_place[pl.pebble_a[k]];
    m.block_pebble_b[j] = pebble_place[pl.pebble_b[k]];
    m.block_body_a[j] = body_place[pl.body_a[k]];
    m.block_body_b[j] = body_place[pl.body_b[k]];
    m.block_in_set[j] = 1.0;
  }
  m.wall_pebble.resize(rc.lists.coarse_wall_pairs.size());
  m.wall_body.resize(rc.lists.coarse_wall_pairs.size());
  for (std::size_t i = 0; i < rc.lists.coarse_wall_pairs.size(); ++i) {
    const std::uint32_t k = rc.lists.coarse_wall_pairs[i];
    m.wall_pebble[i] = pebble_place[pl.wall_pebble[k]];
    m.wall_body[i] = body_place[pl.wall_body[k]];
  }
}

// Multi-rate bookkeeping at a list build: the body classes and the slow bodies that have pairs in
// the fast set (the partner candidates); every fast pair and candidate takes part in the
// sub-steps until the next build.
void prepare_rate_lists(World& world) {
  RateClasses& rc = world.rates;
  const Bodies& b = world.bodies;
  const PairList& pl = world.pairs;
  const std::size_t bodies = b.size();
  std::vector<std::uint8_t>& in_set = world.scratch.body_flag;
  in_set.assign(bodies, 0);
  for (std::size_t k = pl.fast_pair_begin; k < pl.pair_count(); ++k)
    in_set[pl.body_a[k]] = in_set[pl.body_b[k]] = 1;
  for (std::size_t k = pl.fast_wall_begin; k < pl.wall_pair_count(); ++k)
    in_set[pl.wall_body[k]] = 1;
  rc.lists.fast_bodies.clear();
  rc.lists.partner_candidates.clear();
  rc.lists.free_slow_bodies.clear();
  for (std::size_t k = 0; k < bodies; ++k) {
    const auto body = static_cast<std::uint32_t>(k);
    if (rc.config.template_fast[b.template_id[k]] != 0)
      rc.lists.fast_bodies.push_back(body);
    else
      (in_set[k] ? rc.lists.partner_candidates : rc.lists.free_slow_bodies).push_back(body);
  }
  // Bodies added since the last build have no swing (RateClasses::State::swing_vx).
  for (auto* v : {&rc.state.swing_vx, &rc.state.swing_vy, &rc.state.swing_omega})
    v->resize(bodies, 0.0);
  // Only the fast set is checked with a margin (update_travel_margins sets its bodies').
  rc.scratch.excess_margin.assign(bodies, -std::numeric_limits<double>::infinity());
  rc.scratch.fast_vx0.resize(rc.lists.fast_bodies.size());
  rc.scratch.fast_vy0.resize(rc.lists.fast_bodies.size());
  // Every fast pair and every candidate takes part: the lists hold until the next build.
  activate_every_fast_pair(world);
  if (rc.config.inner_substeps > 1) build_nested_lists(world);
}

// Every body's own contacts of the slow set (pairs [0, fast_pair_begin), wall pairs [0,
// fast_wall_begin)) as build_body_lists makes them with every body its own slot, in parallel:
// each thread counts its static range of pairs per body, the places follow in thread order (and
// a body's wall entries after its pair entries), and each thread fills its range again. The
// lists are the serial ones at any thread count. Also clears the stored results.
void build_own_body_lists(World& world) {
  PairList& pl = world.pairs;
  BroadphaseScratch& s = world.scratch;
  const std::size_t bodies = world.bodies.size();
  const std::size_t pairs = pl.fast_pair_begin, wall_pairs = pl.fast_wall_begin;
  const std::size_t all_pairs = pl.pair_count();
  resize_with_headroom(pl.contact_result, all_pairs);
  pl.wall_contact_torque.assign(pl.wall_pair_count(), 0.0);
  const auto all = static_cast<std::ptrdiff_t>(all_pairs);
#pragma omp parallel for schedule(static) if (all > kParallelMinimum)
  for (std::ptrdiff_t k = 0; k < all; ++k) {
    pl.contact_result[k] = {};
  }
  // A body's wall entries follow its pair entries: counted and filled on one thread.
  s.color_fill.assign(bodies, 0);
  for (std::size_t j = 0; j < wall_pairs; ++j)
    ++s.color_fill[pl.wall_body[j]];
  pl.body_start.resize(bodies + 1);
  fill_in_thread_order(
      pairs, bodies, s.thread_fill, pl.body_start.data(), s.color_fill.data(),
      [&](std::size_t k, std::uint32_t* fill) {
        ++fill[pl.body_a[k]];
        ++fill[pl.body_b[k]];
      },
      [&](std::uint32_t total) { resize_with_headroom(pl.body_entries, total); },
      [&](std::size_t k, std::uint32_t* fill) {
        pl.body_entries[fill[pl.body_a[k]]++] = static_cast<std::uint32_t>(2 * k);
        pl.body_entries[fill[pl.body_b[k]]++] = static_cast<std::uint32_t>(2 * k + 1);
      });
  for (std::size_t j = 0; j < wall_pairs; ++j)
    pl.body_entries[s.color_fill[pl.wall_body[j]]++] =
        static_cast<std::uint32_t>(2 * all_pairs + j);
}

}  // namespace

void prepare_force_accumulation(World& world) {
  world.list_state.accumulation_ready = true;
  world.scene.uniform_disks = find_uniform_disks(world);
  world.pairs.near_valid = false;  // found again from the new lists (broadphase/near_pairs.h)
  const ForceStrategy strategy = world.settings.force_strategy;
  if (strategy != ForceStrategy::gather) return;
  // Every body's contacts of the slow set (single rate: all of them), in increasing order.
  build_own_body_lists(world);
  if (world.rates.config.active) prepare_rate_lists(world);
}

void remake_nested_lists(World& world) {
  if (world.list_state.accumulation_ready) prepare_rate_lists(world);
}

void prepare_after_fast_rebuild(World& world, std::size_t old_pair_count) {
  PairList& pl = world.pairs;
  // A slow body's wall entries are 2P + j: P, the pair count, changed with the fast block.
  const auto old_base = static_cast<std::uint32_t>(2 * old_pair_count);
  const auto new_base = static_cast<std::uint32_t>(2 * pl.pair_count());
  auto move_wall_entries = [&](std::vector<std::uint32_t>& entries) {
    const auto n = static_cast<std::ptrdiff_t>(entries.size());
#pragma omp parallel for schedule(static) if (n > kParallelMinimum)
    for (std::ptrdiff_t e = 0; e < n; ++e) {
      const std::uint32_t entry = entries[static_cast<std::size_t>(e)];
      entries[static_cast<std::size_t>(e)] =
          entry >= old_base ? entry - old_base + new_base : entry;
    }
  };
  move_wall_entries(pl.body_entries);
  if (pl.near_valid) move_wall_entries(pl.near_body_entries);
  // The fast block's stored results cleared, as a full build clears every pair's.
  resize_with_headroom(pl.contact_result, pl.pair_count());
  std::fill(pl.contact_result.begin() + pl.fast_pair_begin, pl.contact_result.end(),
            ContactResult{});
  pl.wall_contact_torque.resize(pl.wall_pair_count());
  std::fill(pl.wall_contact_torque.begin() + pl.fast_wall_begin, pl.wall_contact_torque.end(), 0.0);
  prepare_rate_lists(world);
  world.list_state.accumulation_ready = true;
}

void compute_contact_forces(World& world) {
  const bool viscous = world.settings.viscous;
  // A pair list rebuilt outside step() (tests, tools) or restored from a checkpoint has no
  // per-body lists yet.
  if (!world.list_state.accumulation_ready) prepare_force_accumulation(world);
  if (world.rates.config.active && world.settings.force_strategy != ForceStrategy::gather)
    throw std::logic_error(
        "multi-rate integration needs the gather strategy (build_world refuses "
        "the others; the strategy was changed afterwards)");
  switch (world.settings.force_strategy) {
    case ForceStrategy::colored:
      if (world.pairs.color_count > 0) {
        const ContactView view = contact_view(world, world.settings.dt);
        const PairList& pl = world.pairs;
        (viscous ? colored_forces<true> : colored_forces<false>)(view, pl.pair_color_begin.data(),
                                                                 pl.wall_color_begin.data(),
                                                                 pl.color_count);
      }
      break;
    case ForceStrategy::gather:
      viscous ? gathered_forces<true>(world) : gathered_forces<false>(world);
      break;
  }
  sum_wall_forces(world);
}

bool gathers_disks_in_step_team(const World& world) {
  return !world.scene.has_clumps && !world.rates.config.active &&
         world.settings.force_strategy == ForceStrategy::gather &&
         world.settings.pair_kernel == PairKernel::automatic;
}

void evaluate_disk_contacts_in_team(World& world) {
  const ContactView view = contact_view(world, world.settings.dt);
  const PairList& pl = world.pairs;
  // As slow_contacts_in_team evaluates a scene of disks (no near pairs), without the gather.
  const PairSet pairs{PairKernel::automatic, 0, static_cast<std::ptrdiff_t>(pl.fast_pair_begin),
                      nullptr, nullptr};
  const WallSet walls{0, static_cast<std::ptrdiff_t>(pl.fast_wall_begin), nullptr};
  (world.settings.viscous ? evaluate_set_in_team<true>
                          : evaluate_set_in_team<false>)(view, pairs, walls, &world.balance);
}

void sum_wall_forces(World& world) {
  Walls& walls = world.walls;
  std::fill(walls.force_x.begin(), walls.force_x.end(), 0.0);
  std::fill(walls.force_y.begin(), walls.force_y.end(), 0.0);
  std::fill(walls.moment.begin(), walls.moment.end(), 0.0);
  add_wall_sums(world.pairs, world.walls, 0, world.pairs.fast_wall_begin, 1.0);
}

void compute_coarse_contact_forces(World& world) {
  if (!world.list_state.accumulation_ready && !omp_in_parallel()) prepare_force_accumulation(world);
  const RateClasses& rc = world.rates;
  const double h = world.settings.dt / rc.config.substeps;
  (world.settings.viscous ? coarse_contacts_on_copy<true>
                          : coarse_contacts_on_copy<false>)(world, h, &world.balance);
#pragma omp single nowait
  add_wall_sums(world.pairs, world.walls, 0, rc.lists.coarse_wall_pairs.size(),
                1.0 / rc.config.substeps, rc.lists.coarse_wall_pairs.data());
}

void compute_fine_contact_forces_in_team(World& world) {
  const RateClasses& rc = world.rates;
  const double h_inner = world.settings.dt / (rc.config.substeps * rc.config.inner_substeps);
  (world.settings.viscous ? evaluate_level_contacts<true>
                          : evaluate_level_contacts<false>)(world, h_inner, rc.lists.fine_pairs,
                                                            rc.lists.fine_wall_pairs);
#pragma omp single nowait
  add_wall_sums(world.pairs, world.walls, 0, rc.lists.fine_wall_pairs.size(),
                1.0 / (rc.config.substeps * rc.config.inner_substeps),
                rc.lists.fine_wall_pairs.data());
}

void compute_fast_contact_forces(World& world) {
  // step() prepared the lists with the slow contacts; a caller outside a team may not have.
  if (!world.list_state.accumulation_ready && !omp_in_parallel()) prepare_force_accumulation(world);
  world.settings.viscous ? fast_gathered_forces<true>(world) : fast_gathered_forces<false>(world);
  // The gather ended with a barrier; the next writes of these wall forces come after the
  // integration's barrier.
#pragma omp single nowait
  add_wall_sums(world.pairs, world.walls, world.pairs.fast_wall_begin,
                world.pairs.wall_pair_count(),
                1.0 / world.rates.config.substeps);  // the walls report the step's mean force
}

}  // namespace gf
