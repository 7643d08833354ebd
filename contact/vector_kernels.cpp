#include "contact/vector_kernels.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <type_traits>
#include <utility>

#include "contact/kinematics.h"
#include "contact/linear.h"
#include "core/parallel.h"

namespace gf {

namespace {

// Two pebbles a, b: touching or not, the unit normal from a to b and the overlap (m; negative
// when apart, and then masked by the caller).
struct PairGeometry {
  bool touching;
  double nx, ny, overlap;
};

// radius_of(q): pebble q's radius (m), read after the positions (the order the lanes load in
// matters to the pebble kernels' speed).
template <class RadiusOf>
inline __attribute__((always_inline)) PairGeometry pair_geometry(const PebblePairView& c,
                                                                 std::uint32_t a, std::uint32_t b,
                                                                 RadiusOf radius_of) {
  const double dx = c.px[b] - c.px[a], dy = c.py[b] - c.py[a];
  const double radius_sum = radius_of(a) + radius_of(b);
  const double distance2 = dx * dx + dy * dy;
  const double distance = std::sqrt(distance2);
  // Coincident centres have no direction; any unit normal keeps the force finite.
  const bool has_direction = distance > 0.0;
  return {distance2 < radius_sum * radius_sum, has_direction ? dx / distance : 1.0,
          has_direction ? dy / distance : 0.0, radius_sum - distance};
}

// One pair k of a scene of disks (pebble index = body index). OneMaterial: every pair has the
// parameters first (one material in the scene), read once instead of per pair. Uniform: every
// disk is `disk` (SceneInfo::uniform_disks), its radius and inverse mass read once.
template <bool Viscous, bool OneMaterial, bool Uniform>
inline __attribute__((always_inline)) std::int32_t disk_pair(const PebblePairView& c,
                                                             const PairParams& first,
                                                             const UniformDisks& disk, double dt,
                                                             std::ptrdiff_t k) {
  const std::uint32_t a = c.pebble_a[k], b = c.pebble_b[k];
  const PairParams& p = OneMaterial ? first : c.pair_params[c.params[k]];
  auto radius_of = [&](std::uint32_t q) { return Uniform ? disk.radius : c.radius[q]; };
  const PairGeometry g = pair_geometry(c, a, b, radius_of);
  const bool touching = g.touching;
  const double nx = g.nx, ny = g.ny, overlap = g.overlap;
  const double radius_a = radius_of(a), radius_b = radius_of(b);
  const double lever_a = radius_a - 0.5 * overlap, lever_b = radius_b - 0.5 * overlap;
  const contact::NormalTangential rv = contact::disk_normal_tangential(
      c.vx[a], c.vy[a], c.omega[a], lever_a, c.vx[b], c.vy[b], c.omega[b], lever_b, nx, ny);
  const double approach_speed = rv.normal, tangential_speed = rv.tangential;
  double effective_mass = 0.0;
  if constexpr (Viscous)
    effective_mass =
        Uniform ? 1.0 / (disk.inv_mass + disk.inv_mass) : 1.0 / (c.inv_mass[a] + c.inv_mass[b]);
  const contact::LinearContactForce law = contact::linear_contact<Viscous>(
      p, overlap, approach_speed, tangential_speed, c.shear[k], dt, effective_mass);
  const double normal = law.normal, applied = law.shear;
  // Force on a: pushed back along -n, shear along t = (-ny, nx); b gets the opposite. Apart
  // pairs drop their history and give nothing.
  c.shear[k] = touching ? law.shear_spring : 0.0;
  c.normal_force[k] = touching ? normal : 0.0;
  ContactResult& r = c.result[k];
  r.force_x = touching ? -normal * nx - applied * ny : 0.0;
  r.force_y = touching ? -normal * ny + applied * nx : 0.0;
  r.torque[0] = touching ? lever_a * applied : 0.0;
  r.torque[1] = touching ? lever_b * applied : 0.0;
  return touching && law.sliding ? 1 : 0;  // the sliding flag, stored by the caller
}

// What one pebble pair of a scene with clumps writes: its history (shear spring, normal force:
// N/m), its result for the gather (force on side a, N/m; torques on both bodies, N m/m) and its
// sliding flag.
struct PebblePairValues {
  double shear, normal_force, force_x, force_y, torque_a, torque_b;
  std::int32_t sliding;
};

// One pair k of a scene with clumps, from the shear spring it starts the step with: the levers
// from each body's centroid to the contact point. OneMaterial as above.
template <bool Viscous, bool OneMaterial>
inline __attribute__((always_inline)) PebblePairValues pebble_pair_values(const PebblePairView& c,
                                                                          const PairParams& first,
                                                                          double dt,
                                                                          std::ptrdiff_t k,
                                                                          double shear_before) {
  const std::uint32_t a = c.pebble_a[k], b = c.pebble_b[k];
  const std::uint32_t body_a = c.body_a[k], body_b = c.body_b[k];
  const PairParams& p = OneMaterial ? first : c.pair_params[c.params[k]];
  const PairGeometry g = pair_geometry(c, a, b, [&](std::uint32_t q) { return c.radius[q]; });
  const bool touching = g.touching;
  const double nx = g.nx, ny = g.ny, overlap = g.overlap;
  // Contact point in the middle of the overlap; the levers run from each body's centroid to it.
  const contact::ContactPoint cp =
      contact::contact_point(c.px[a], c.py[a], nx, ny, c.radius[a], overlap);
  const double lever_ax = cp.x - c.bx[body_a], lever_ay = cp.y - c.by[body_a];
  const double lever_bx = cp.x - c.bx[body_b], lever_by = cp.y - c.by[body_b];
  const contact::NormalTangential rv = contact::relative_normal_tangential(
      c.vx[body_a], c.vy[body_a], c.omega[body_a], lever_ax, lever_ay, c.vx[body_b], c.vy[body_b],
      c.omega[body_b], lever_bx, lever_by, nx, ny);
  const double approach_speed = rv.normal, tangential_speed = rv.tangential;
  double effective_mass = 0.0;
  if constexpr (Viscous) effective_mass = 1.0 / (c.inv_mass[body_a] + c.inv_mass[body_b]);
  const contact::LinearContactForce law = contact::linear_contact<Viscous>(
      p, overlap, approach_speed, tangential_speed, shear_before, dt, effective_mass);
  const double normal = law.normal, applied = law.shear;
  // Force on a: pushed back along -n, shear along t; b gets the opposite. Apart pairs drop
  // their history and give nothing.
  const double force_x = -normal * nx - applied * ny;
  const double force_y = -normal * ny + applied * nx;
  return {touching ? law.shear_spring : 0.0,
          touching ? normal : 0.0,
          touching ? force_x : 0.0,
          touching ? force_y : 0.0,
          touching ? lever_ax * force_y - lever_ay * force_x : 0.0,
          touching ? -(lever_bx * force_y - lever_by * force_x) : 0.0,
          touching && law.sliding ? 1 : 0};
}

// One pair k of a scene with clumps, stored. Returns the sliding flag, stored by the caller.
// InSet: a pair whose in_set flag is false keeps its shear (its lane is computed and dropped);
// its other outputs are overwritten with that lane's values, so the caller must recompute them
// before anything reads them (the nested sub-steps' fine pairs: evaluate_pebble_pairs_in_set).
template <bool Viscous, bool OneMaterial, bool InSet = false>
inline __attribute__((always_inline)) std::int32_t pebble_pair(const PebblePairView& c,
                                                               const PairParams& first, double dt,
                                                               std::ptrdiff_t k,
                                                               bool in_set = true) {
  const PebblePairValues v = pebble_pair_values<Viscous, OneMaterial>(c, first, dt, k, c.shear[k]);
  ContactResult& r = c.result[k];
  if constexpr (InSet)
    c.shear[k] = in_set ? v.shear : c.shear[k];
  else
    c.shear[k] = v.shear;
  c.normal_force[k] = v.normal_force;
  r.force_x = v.force_x;
  r.force_y = v.force_y;
  r.torque[0] = v.torque_a;
  r.torque[1] = v.torque_b;
  return v.sliding;
}

enum class Shape { disk, pebble };

// InSet (pebbles only): pair k keeps its shear unless in_set[k - begin] is 1.0 (pebble_pair).
// Uniform (disks only): every disk is `disk` (disk_pair).
template <Shape S, bool Viscous, bool OneMaterial, bool InSet = false, bool Uniform = false>
inline __attribute__((always_inline)) void evaluate_chunks(const PebblePairView& columns,
                                                           const PairParams& common,
                                                           const UniformDisks& disk, double dt,
                                                           std::ptrdiff_t begin, std::ptrdiff_t end,
                                                           const TeamBalance* balance,
                                                           const double* __restrict in_set) {
  static_assert(!InSet || S == Shape::pebble);
  static_assert(!Uniform || S == Shape::disk);
  // Local copies: the vectorizer needs the column pointers loop-invariant, and the stores could
  // alias the caller's struct.
  const PebblePairView c = columns;
  const PairParams first = common;
  const UniformDisks one_disk = disk;
  // Chunks of pairs: a vector loop over the chunk, its sliding flags kept as 32-bit lanes on the
  // stack, then stored as bytes: byte stores in the vector loop would make it 64 lanes wide and
  // spill its registers.
  constexpr std::ptrdiff_t kChunk = 256;
  const std::ptrdiff_t chunks = (end - begin + kChunk - 1) / kChunk;
  // This thread's run of chunks (TeamBalance's, or an equal split).
  const std::pair<std::size_t, std::size_t> share =
      thread_run(balance, static_cast<std::size_t>(chunks));
  for (auto chunk = static_cast<std::ptrdiff_t>(share.first);
       chunk < static_cast<std::ptrdiff_t>(share.second); ++chunk) {
    const std::ptrdiff_t first_pair = begin + chunk * kChunk;
    const std::ptrdiff_t count = std::min(kChunk, end - first_pair);
    std::int32_t sliding[kChunk];
    if constexpr (InSet) {
      const double* __restrict chunk_in_set = in_set + (first_pair - begin);
#pragma omp simd
      for (std::ptrdiff_t i = 0; i < count; ++i)
        sliding[i] = pebble_pair<Viscous, OneMaterial, true>(c, first, dt, first_pair + i,
                                                             chunk_in_set[i] != 0.0);
    } else if constexpr (S == Shape::disk) {
#pragma omp simd
      for (std::ptrdiff_t i = 0; i < count; ++i)
        sliding[i] =
            disk_pair<Viscous, OneMaterial, Uniform>(c, first, one_disk, dt, first_pair + i);
    } else {
#pragma omp simd
      for (std::ptrdiff_t i = 0; i < count; ++i)
        sliding[i] = pebble_pair<Viscous, OneMaterial>(c, first, dt, first_pair + i);
    }
    for (std::ptrdiff_t i = 0; i < count; ++i)
      c.sliding[first_pair + i] = static_cast<std::uint8_t>(sliding[i]);
  }
}

// The vector width of each kernel, the faster one on this project's AMD EPYC (bench/RESULTS.md,
// section 3; the same bits at any width, since the lanes round alike). The disk kernel keeps the
// 512-bit vectors of -march=native, its translation unit told not to use the hardware gathers
// (CMakeLists.txt: g++ loads the lanes one by one instead). The pebble kernel, with twice the
// columns, spills its registers in 512-bit vectors, so it runs in 256-bit ones.
// Not inlined: inlined into its caller, it would take the caller's width.
#if defined(__GNUC__) && !defined(__clang__)
#define GRAINFLOW_PEBBLE_VECTOR_WIDTH __attribute__((noinline, target("prefer-vector-width=256")))
#else
#define GRAINFLOW_PEBBLE_VECTOR_WIDTH
#endif

template <bool Viscous, bool OneMaterial, bool Uniform>
void evaluate_disk_chunks(const PebblePairView& columns, const PairParams& common,
                          const UniformDisks& disk, double dt, std::ptrdiff_t begin,
                          std::ptrdiff_t end, const TeamBalance* balance) {
  evaluate_chunks<Shape::disk, Viscous, OneMaterial, false, Uniform>(columns, common, disk, dt,
                                                                     begin, end, balance, nullptr);
}

template <bool Viscous, bool OneMaterial, bool InSet>
GRAINFLOW_PEBBLE_VECTOR_WIDTH void evaluate_pebble_chunks(const PebblePairView& columns,
                                                          const PairParams& common, double dt,
                                                          std::ptrdiff_t begin, std::ptrdiff_t end,
                                                          const TeamBalance* balance,
                                                          const double* __restrict in_set) {
  evaluate_chunks<Shape::pebble, Viscous, OneMaterial, InSet>(columns, common, UniformDisks{}, dt,
                                                              begin, end, balance, in_set);
}

// Indexed pairs (evaluate_indexed_pebble_pairs: the near pairs): lane i reads its pebbles, bodies
// and parameters at its place j, where it stores its result too, and its shear at its pair index
// index[j], where its history goes: a vector loop into the chunk's arrays, then a scalar loop that
// stores them in the pairs' places (scattered stores in the vector loop make an indexed kernel
// slower than the scalar one: bench/RESULTS.md, section 3). The same operations as pebble_pair's:
// the same bits.
template <bool Viscous, bool OneMaterial>
GRAINFLOW_PEBBLE_VECTOR_WIDTH void evaluate_indexed_pebble_chunks(
    const PebblePairView& columns, const PairParams& common, double dt, std::ptrdiff_t count_all,
    const std::uint32_t* full_index, const TeamBalance* balance) {
  const PebblePairView c = columns;
  const PairParams first = common;
  const std::uint32_t* __restrict index = full_index;
  constexpr std::ptrdiff_t kChunk = 256;
  const std::ptrdiff_t chunks = (count_all + kChunk - 1) / kChunk;
  const std::pair<std::size_t, std::size_t> share =
      thread_run(balance, static_cast<std::size_t>(chunks));
  for (auto chunk = static_cast<std::ptrdiff_t>(share.first);
       chunk < static_cast<std::ptrdiff_t>(share.second); ++chunk) {
    const std::ptrdiff_t first_pair = chunk * kChunk;
    const std::ptrdiff_t count = std::min(kChunk, count_all - first_pair);
    double shear[kChunk], normal_force[kChunk];
    std::int32_t sliding[kChunk];
#pragma omp simd
    for (std::ptrdiff_t i = 0; i < count; ++i) {
      const std::ptrdiff_t j = first_pair + i;
      const PebblePairValues v =
          pebble_pair_values<Viscous, OneMaterial>(c, first, dt, j, c.shear[index[j]]);
      shear[i] = v.shear;
      normal_force[i] = v.normal_force;
      sliding[i] = v.sliding;
      ContactResult& r = c.result[j];
      r.force_x = v.force_x;
      r.force_y = v.force_y;
      r.torque[0] = v.torque_a;
      r.torque[1] = v.torque_b;
    }
    for (std::ptrdiff_t i = 0; i < count; ++i) {
      const std::uint32_t k = index[first_pair + i];
      c.shear[k] = shear[i];
      c.normal_force[k] = normal_force[i];
      c.sliding[k] = static_cast<std::uint8_t>(sliding[i]);
    }
  }
}

// Disks: with the one disk of a uniform scene (disk.valid) or the columns.
template <Shape S, bool Viscous, bool OneMaterial, bool InSet = false>
void evaluate_pairs(const PebblePairView& columns, const PairParams& common,
                    const UniformDisks& disk, double dt, std::ptrdiff_t begin, std::ptrdiff_t end,
                    const TeamBalance* balance, const double* in_set = nullptr) {
  if constexpr (S == Shape::disk) {
    if (disk.valid)
      evaluate_disk_chunks<Viscous, OneMaterial, true>(columns, common, disk, dt, begin, end,
                                                       balance);
    else
      evaluate_disk_chunks<Viscous, OneMaterial, false>(columns, common, disk, dt, begin, end,
                                                        balance);
  } else {
    evaluate_pebble_chunks<Viscous, OneMaterial, InSet>(columns, common, dt, begin, end, balance,
                                                        in_set);
  }
}

// Calls kernel(viscous, one_material) with std::bool_constant tags for the scene's options,
// chosen once per call: no branch on a feature inside the loop.
template <class Kernel>
void with_options(const PairKernelOptions& options, Kernel&& kernel) {
  if (options.viscous)
    options.one_material ? kernel(std::true_type{}, std::true_type{})
                         : kernel(std::true_type{}, std::false_type{});
  else
    options.one_material ? kernel(std::false_type{}, std::true_type{})
                         : kernel(std::false_type{}, std::false_type{});
}

// The kernel for the scene's options over pairs [begin, end) of `pairs`.
template <Shape S, bool InSet = false>
void dispatch(const PebblePairView& pairs, const PairKernelOptions& options, double dt,
              std::ptrdiff_t begin, std::ptrdiff_t end, const TeamBalance* balance,
              const double* in_set = nullptr) {
  with_options(options, [&](auto viscous, auto one_material) {
    evaluate_pairs<S, decltype(viscous)::value, decltype(one_material)::value, InSet>(
        pairs, options.common, options.disk, dt, begin, end, balance, in_set);
  });
}

}  // namespace

void evaluate_disk_pairs(const PebblePairView& pairs, const PairKernelOptions& options, double dt,
                         std::ptrdiff_t begin, std::ptrdiff_t end, const TeamBalance* balance) {
  dispatch<Shape::disk>(pairs, options, dt, begin, end, balance);
}

void evaluate_pebble_pairs(const PebblePairView& pairs, const PairKernelOptions& options, double dt,
                           std::ptrdiff_t begin, std::ptrdiff_t end, const TeamBalance* balance) {
  dispatch<Shape::pebble>(pairs, options, dt, begin, end, balance);
}

void evaluate_indexed_pebble_pairs(const PebblePairView& pairs, const std::uint32_t* pair_of_place,
                                   std::ptrdiff_t count, const PairKernelOptions& options,
                                   double dt, const TeamBalance* balance) {
  with_options(options, [&](auto viscous, auto one_material) {
    evaluate_indexed_pebble_chunks<decltype(viscous)::value, decltype(one_material)::value>(
        pairs, options.common, dt, count, pair_of_place, balance);
  });
}

void evaluate_pebble_pairs_in_set(const PebblePairView& pairs, const double* in_set,
                                  std::ptrdiff_t count, const PairKernelOptions& options, double dt,
                                  const TeamBalance* balance) {
  dispatch<Shape::pebble, true>(pairs, options, dt, 0, count, balance, in_set);
}

}  // namespace gf
