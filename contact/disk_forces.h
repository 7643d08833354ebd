// The contact kernel of a scene made of disks only (every body one pebble at its centroid, so
// pebble k is body k: World::has_clumps false), for the gather strategy's slow set.
//
// The same physics as the general kernel (contact/forces.cpp: Eq. 3-29 in the rigid-body form
// v + omega x r), written for a disk: the lever of each side lies along the normal, so
//   dv_n = (v_a - v_b) . n,   dv_t = (v_a - v_b) . t + omega_a l_a + omega_b l_b,
//   torque on a = l_a F_s,    torque on b = l_b F_s,
// with l_a = r_a - overlap / 2, l_b = r_b - overlap / 2 (contact point in the middle of the
// overlap) and F_s the applied shear force along t. No branch on a pair's state: every pair is
// computed and the apart ones masked, so the loop vectorizes (bench/RESULTS.md, section 3,
// session 9). Its translation unit is compiled without floating-point contraction, so the
// vector lanes and the scalar remainder round alike: a pair's bits do not depend on where the
// threads' ranges split.
#pragma once

#include <cstddef>

namespace gf {

struct World;
struct PairList;

// Evaluates pebble pairs [begin, end) of world.pairs, stores each one's history (shear, normal
// force, sliding flag) and its result for the gather (force on side a, the torques on both).
// Orphaned loop without a barrier: called by every thread of a team, or by one thread.
void evaluate_disk_pairs(World& world, std::ptrdiff_t begin, std::ptrdiff_t end);

}  // namespace gf
