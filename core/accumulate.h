// Accumulation: a body's contact force from the stored results of its contacts (the gather
// strategy's third stage, after the pair search and the contact evaluation). The integrator's
// fused passes and the contact loops call it alike, so a contact's force reaches a body with the
// same bits whichever loop sums it.
#pragma once

#include <cstdint>

#include "core/pair_list.h"

namespace gf {

// The sum of one body's contacts from their stored results, in the order of its list:
// entries[begin .. end) of a gather list (PairList::body_entries' form: 2 k + side for pebble pair
// k, its force counted with the sign of the side; 2 P + j for wall pair j, the force the wall
// receives counted against the body). Every gather sums this way, so a contact's force reaches a
// body with the same bits whichever loop sums it.
struct ContactSum {
  double fx = 0.0, fy = 0.0, torque = 0.0;  // N/m, N m/m
};
// How a side-b entry's force gets its sign; both give the same bits (times -1.0 is exact).
// branch: g++ makes `side ? -1 : 1` a branch, which costs nothing where the predictor learns the
// sides: a disk's list holds its side-b entries (the disks before it in cell order), then its
// side-a ones. table: a multiply by a sign looked up, for a clump's list, whose three pebbles
// interleave the sides so that the branch mispredicts; on a disk's list the table is the slower
// one (bench/RESULTS.md, section 3).
enum class SideSign { branch, table };
// The stored results a gather reads (PairList: contact_result, wall_force_x/y,
// wall_contact_torque) and the walls' base 2 P of its entries.
struct GatherView {
  const ContactResult* result;
  const double *wall_force_x, *wall_force_y, *wall_torque;  // N/m, N m/m
  std::uint32_t wall_base;
};
inline GatherView gather_view(const PairList& pl) {
  return {pl.contact_result.data(), pl.wall_force_x.data(), pl.wall_force_y.data(),
          pl.wall_contact_torque.data(), static_cast<std::uint32_t>(2 * pl.pair_count())};
}
// (With near pairs, the lists number near pair j as j, whose result is stored at j:
// broadphase/near_pairs.h.)
template <SideSign Sign = SideSign::branch>
inline ContactSum sum_contacts(const GatherView& stored, const std::uint32_t* entries,
                               std::uint32_t begin, std::uint32_t end) {
  // The pebble pairs' entries come first (they are below 2P, the walls' base); a side-b entry
  // adds the force times -1 (the same bits as subtracting it) and its own torque column.
  static constexpr double kSideSign[2] = {1.0, -1.0};
  const std::uint32_t wall_base = stored.wall_base;
  const ContactResult* const result = stored.result;
  ContactSum sum;
  std::uint32_t e = begin;
  for (; e < end && entries[e] < wall_base; ++e) {
    const std::uint32_t entry = entries[e];
    const std::uint32_t k = entry >> 1, side = entry & 1u;
    const double sign = Sign == SideSign::table ? kSideSign[side] : (side ? -1.0 : 1.0);
    const ContactResult& r = result[k];
    sum.fx += sign * r.force_x;
    sum.fy += sign * r.force_y;
    sum.torque += r.torque[side];
  }
  for (; e < end; ++e) {
    const std::uint32_t j = entries[e] - wall_base;
    sum.fx -= stored.wall_force_x[j];
    sum.fy -= stored.wall_force_y[j];
    sum.torque += stored.wall_torque[j];
  }
  return sum;
}

}  // namespace gf
