// The Verlet pair list: candidate pebble-pebble and pebble-wall pairs within reach + skin, with
// the contact history of each candidate, partitioned into colours for the parallel force loop.
//
// Built from a uniform cell grid (cell_grid.h) filled by counting sort. It is rebuilt only when
// some pebble has moved more than half the skin since the last build (or a wall has moved, or
// the set of bodies changed), so most steps reuse it and only evaluate the pairs it holds.
//
// Storage, all in colour order:
//
//   pebble pairs  k = 0 .. P-1 : pebble_a < pebble_b (dense pebble indices), body_a, body_b,
//                                material pair index, shear (history), normal_force, sliding
//   wall pairs    k = 0 .. Q-1 : pebble, body, wall, shear, normal_force, sliding, force on wall
//
//   colour c holds pebble pairs [pair_color_begin[c], pair_color_begin[c+1]) and wall pairs
//   [wall_color_begin[c], wall_color_begin[c+1]); no body appears twice within a colour, so a
//   colour's contacts can add forces to both bodies in parallel without atomics. The last colour
//   (overflow) may repeat bodies and is processed by one thread.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "core/arrays.h"

namespace gf {

// One pebble pair's result for the gather strategy, in one aligned half cache line.
struct alignas(32) ContactResult {
  double force_x, force_y;  // on side a, N/m
  double torque[2];         // on side a's body and side b's, N m/m
};

struct PairList {
  // Pebble-pebble candidates.
  std::vector<std::uint32_t> pebble_a, pebble_b;
  std::vector<std::uint32_t> body_a, body_b;
  std::vector<std::uint32_t> params;  // index into MaterialTable::pairs
  std::vector<double> shear;          // shear force on a along t (N/m), the history
  std::vector<double> normal_force;   // normal force of the last step (N/m), 0 if apart
  std::vector<std::uint8_t> sliding;  // 1 if at the Coulomb limit in the last step

  // Pebble-wall candidates.
  std::vector<std::uint32_t> wall_pebble, wall_body;
  std::vector<std::uint16_t> wall_index;
  std::vector<std::uint32_t> wall_params;
  std::vector<double> wall_shear, wall_normal_force;
  std::vector<std::uint8_t> wall_sliding;
  // Force this contact exerts on its wall (N/m) and the contact point (m), summed per wall after
  // the parallel loop in a fixed order.
  std::vector<double> wall_force_x, wall_force_y, wall_point_x, wall_point_y;

  // Per-contact results for the gather strategy: the force on side a (N/m) and the torque on
  // each side's body (N m/m), side by side in 32 bytes, so that the gather reads one cache line
  // per entry; a wall contact's force on its pebble is -wall_force.
  std::vector<ContactResult> contact_result;
  std::vector<double> wall_contact_torque;
  // Per body, its contacts for the gather: entry 2k (side a of pair k), 2k+1 (side b), or
  // 2P + j (wall pair j), in increasing order; body b's run is [body_start[b], body_start[b+1]).
  std::vector<std::uint32_t> body_start, body_entries;

  // Colour ranges, color_count + 1 entries each; the last colour is the serial overflow.
  std::vector<std::uint32_t> pair_color_begin, wall_color_begin;
  int color_count = 0;  // including the overflow colour
  // Multi-rate (RateClasses): pairs [0, fast_pair_begin) and wall pairs [0, fast_wall_begin) are
  // among slow bodies, the rest involve a fast body. Single rate: the ends of the lists.
  std::uint32_t fast_pair_begin = 0, fast_wall_begin = 0;

  // The near pairs (broadphase/near_pairs.h): of the slow pebble pairs [0, fast_pair_begin),
  // the ones that can touch before the next near refresh, in increasing order (near_pair), with
  // copies of their pebble, body and parameter columns for the kernel; near_place maps a slow
  // pair to its place j there, or kFar. Near pair j stores its result for the gather at
  // contact_result[j] (the slow pairs' own places there are unused while near_valid). The far pairs
  // are apart until the next refresh and hold the apart pair's state (no shear, no force).
  // near_body_start / near_body_entries: body_start / body_entries without the far pairs' entries,
  // in the same order, a near pair's entry 2 j + side for its place j. Valid while near_valid:
  // every list build and refresh clears it (prepare_force_accumulation).
  static constexpr std::uint32_t kFar = 0xffffffffu;
  bool near_valid = false;
  std::vector<std::uint32_t> near_pair, near_place;
  std::vector<std::uint32_t> near_pebble_a, near_pebble_b, near_body_a, near_body_b, near_params;
  std::vector<std::uint32_t> near_body_start, near_body_entries;

  std::size_t pair_count() const { return pebble_a.size(); }
  std::size_t wall_pair_count() const { return wall_pebble.size(); }
  // Every pebble-pair column (pebble_a .. sliding), or every wall-pair one (wall_pebble ..
  // wall_point_y), resized to n, with headroom when it grows.
  void resize_pairs(std::size_t n) {
    for (auto* column : {&pebble_a, &pebble_b, &body_a, &body_b, &params})
      resize_with_headroom(*column, n);
    resize_with_headroom(shear, n);
    resize_with_headroom(normal_force, n);
    resize_with_headroom(sliding, n);
  }
  void resize_wall_pairs(std::size_t n) {
    for (auto* column : {&wall_pebble, &wall_body, &wall_params})
      resize_with_headroom(*column, n);
    resize_with_headroom(wall_index, n);
    for (auto* column : {&wall_shear, &wall_normal_force, &wall_force_x, &wall_force_y,
                         &wall_point_x, &wall_point_y})
      resize_with_headroom(*column, n);
    resize_with_headroom(wall_sliding, n);
  }
};

}  // namespace gf
