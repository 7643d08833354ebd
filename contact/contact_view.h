// The columns the contact kernels read and write, as plain pointers. A kernel takes these views
// and never the World: the stage that calls it (contact/forces.cpp) builds them once per call,
// outside the loops, from the world's arrays or from a compact copy of them
// (RateClasses::CoarseMotion), so one kernel serves both.
#pragma once

#include <cstdint>

#include "core/materials.h"
#include "core/pair_list.h"
#include "core/world.h"

namespace gf {

// Pebble pairs k and the bodies and pebbles they index. restrict: no two columns alias, which
// lets the vector loops vectorize. The disk kernel reads neither the body indices nor the
// centroids (pebble k is body k). Units: m, m/s, rad/s, 1/(kg/m), N/m, N m/m.
struct PebblePairView {
  // The pairs: sides, material pair (index into pair_params).
  const std::uint32_t* __restrict pebble_a;
  const std::uint32_t* __restrict pebble_b;
  const std::uint32_t* __restrict body_a;
  const std::uint32_t* __restrict body_b;
  const std::uint32_t* __restrict params;
  // The pebbles: world positions and radii.
  const double* __restrict px;
  const double* __restrict py;
  const double* __restrict radius;
  // The bodies: centroids, velocities, inverse masses.
  const double* __restrict bx;
  const double* __restrict by;
  const double* __restrict vx;
  const double* __restrict vy;
  const double* __restrict omega;
  const double* __restrict inv_mass;
  const PairParams* __restrict pair_params;
  // Written: the history (shear spring, normal force, sliding flag) and the result for the
  // gather (force on side a, the torques on both bodies).
  double* __restrict shear;
  double* __restrict normal_force;
  std::uint8_t* __restrict sliding;
  ContactResult* __restrict result;
};

// Pebble-wall pairs k (the wall is side b), the walls they index and the columns of their
// pebbles and bodies (the same pebble and body columns as a PebblePairView's).
struct WallPairView {
  const std::uint32_t* pebble;
  const std::uint32_t* body;
  const std::uint16_t* wall;
  const std::uint32_t* params;  // index into wall_params
  // The walls: end points, velocity and spin about the pivot, free end points.
  const double *x0, *y0, *x1, *y1;
  const double *wall_vx, *wall_vy, *wall_omega, *pivot_x, *pivot_y;
  const std::uint8_t *cap_start, *cap_end;
  const PairParams* wall_params;
  // Written: the history, the force the wall receives and the contact point (for the per-wall
  // sums), and the torque on the body (for the gather).
  double *shear, *normal_force;
  std::uint8_t* sliding;
  double *force_x, *force_y, *point_x, *point_y, *torque;
};

// The scene's options that select a kernel's instantiation, found once per stage call: no branch
// on a feature inside a loop. one_material: every template has one material, so every pebble pair
// has the parameters `common`, read once instead of per pair. disk (valid): every body is this one
// disk (SceneInfo::uniform_disks), its radius and inverse mass read once.
struct PairKernelOptions {
  bool viscous = false;
  bool one_material = false;
  PairParams common{};
  UniformDisks disk{};
};

// The views of the world's own columns, and the scene's options.
PebblePairView pebble_pair_view(World& world);
WallPairView wall_pair_view(World& world);
PairKernelOptions pair_kernel_options(const World& world);
// The near pairs (PairList::near_pair): sides and parameters at their near places, the rest as
// pebble_pair_view's (the history at each pair's own place, the result at its near place).
PebblePairView near_pebble_pair_view(World& world);
// Nested sub-steps: the fast block's pairs from its first on (PairList::fast_pair_begin), their
// sides' places and the bodies' and pebbles' columns in the compact copy of the coarse level
// (RateClasses::CoarseMotion, CoarseCopy).
PebblePairView coarse_copy_pair_view(World& world);

}  // namespace gf
