// The gather strategy's vectorized pebble-pair kernels. Both are the physics of the scalar general
// kernel (contact/forces.cpp: Eq. 3-29 in the rigid-body form v + omega x r), written without a
// branch on a pair's state: every listed pair is computed and the apart ones masked, so the loops
// vectorize (bench/RESULTS.md, section 3).
//
// - The disk kernel, for a scene of disks only (every body one pebble at its centroid, so pebble
//   k is body k: SceneInfo::has_clumps false). The lever of each side lies along the normal, so
//     dv_n = (v_a - v_b) . n,   dv_t = (v_a - v_b) . t + omega_a l_a + omega_b l_b,
//     torque on a = l_a F_s,    torque on b = l_b F_s,
//   with l_a = r_a - overlap / 2, l_b = r_b - overlap / 2 (contact point in the middle of the
//   overlap) and F_s the applied shear force along t. Rounded differently from the general
//   kernel: the two agree to rounding (tests/test_disk_kernel.cpp).
// - The pebble kernel, for pebbles of clumps (and any scene, with settings.pair_kernel pebble):
//   the levers run from each body's centroid to the contact point, as vectors. It does the scalar
//   general kernel's operations in the same order, so the two give the same bits.
//
// The translation units of these kernels and of the scalar one are compiled without
// floating-point contraction (CMakeLists.txt): the vector lanes and the scalar remainder round
// alike, so a pair's bits do not depend on where the threads' ranges split.
#pragma once

#include <cstddef>
#include <cstdint>

#include "contact/contact_view.h"

namespace gf {

class TeamBalance;

// Evaluate pebble pairs [begin, end) of `pairs` with dt (s) for the shear increment; each stores
// its history (shear, normal force, sliding flag) and its result for the gather (force on side a,
// the torques on both). The scene's options select the instantiation. Orphaned loops without a
// barrier: called by every thread of a team, or by one thread outside a parallel region. Each
// thread takes its run of the pairs from balance (core/parallel.h), or an equal split without one.
void evaluate_disk_pairs(const PebblePairView& pairs, const PairKernelOptions& options, double dt,
                         std::ptrdiff_t begin, std::ptrdiff_t end,
                         const TeamBalance* balance = nullptr);
void evaluate_pebble_pairs(const PebblePairView& pairs, const PairKernelOptions& options, double dt,
                           std::ptrdiff_t begin, std::ptrdiff_t end,
                           const TeamBalance* balance = nullptr);
// Indexed pairs with the pebble kernel: place j in [0, count) reads its sides and parameters at j
// (pebble_a .. params) and stores its result at j, but its history at pair_of_place[j] (shear,
// normal_force, sliding): the near pairs (PairList::near_pair, broadphase/near_pairs.h), whose
// view is near_pebble_pair_view's. The same bits as evaluate_pebble_pairs. Orphaned, as above.
void evaluate_indexed_pebble_pairs(const PebblePairView& pairs, const std::uint32_t* pair_of_place,
                                   std::ptrdiff_t count, const PairKernelOptions& options,
                                   double dt, const TeamBalance* balance = nullptr);
// Pebble pairs [0, count) with the pebble kernel, of which only those with in_set[k] = 1.0 keep
// their new shear; the others keep their shear, but their result, normal force and sliding flag
// are overwritten, so the caller evaluates them again before anything reads those. The nested
// sub-steps' coarse pairs over the whole fast block, on the compact copy of their bodies
// (coarse_copy_pair_view); the same bits as the scalar kernel. Orphaned, as above.
void evaluate_pebble_pairs_in_set(const PebblePairView& pairs, const double* in_set,
                                  std::ptrdiff_t count, const PairKernelOptions& options, double dt,
                                  const TeamBalance* balance = nullptr);

}  // namespace gf
