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

namespace gf {

struct World;
class TeamBalance;

// Evaluate pebble pairs [begin, end) of world.pairs with dt (s) for the shear increment; each
// stores its history (shear, normal force, sliding flag) and its result for the gather (force on
// side a, the torques on both). Orphaned loops without a barrier: called by every thread of a
// team, or by one thread outside a parallel region. Each thread takes its run of the pairs from
// balance (core/parallel.h), or an equal split without one.
void evaluate_disk_pairs(World& world, double dt, std::ptrdiff_t begin, std::ptrdiff_t end,
                         const TeamBalance* balance = nullptr);
void evaluate_pebble_pairs(World& world, double dt, std::ptrdiff_t begin, std::ptrdiff_t end,
                           const TeamBalance* balance = nullptr);
// The near pairs of world.pairs (PairList::near_pair, broadphase/near_pairs.h) with the pebble
// kernel: each stores its history in its own place, as evaluate_pebble_pairs does, and its result
// at its near place in contact_result (PairList::near_pair).
// Orphaned, as above.
void evaluate_near_pebble_pairs(World& world, double dt, const TeamBalance* balance = nullptr);
// Nested sub-steps: the coarse pairs with the pebble kernel over the whole fast block, reading
// the compact copy (RateClasses::CoarseMotion: block_*); the same bits as the scalar kernel. The
// fine pairs in the block keep their shear but their result, normal force and sliding flag are
// overwritten: the inner sub-steps evaluate them again before anything reads those.
void evaluate_coarse_pairs_on_copy(World& world, double dt, const TeamBalance* balance = nullptr);

}  // namespace gf
