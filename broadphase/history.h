// The contact history carried from one pair list to the next: the touching pairs of the old list
// (shear != 0) as CSR over a key (a pebble, or a fast pebble's place), looked up by partner.
// The full build (broadphase.cpp) and the fast pairs' rebuild (fast_pairs.cpp) share it.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

namespace gf {

// Items [first, last) with shear(k) != 0 under slot key(k) < slots: their partner(k) and
// shear(k), in increasing item order within a slot. fill: scratch.
template <class Key, class Partner, class Shear>
void history_by_slot(std::size_t slots, std::size_t first, std::size_t last, Key key,
                     Partner partner, Shear shear, std::vector<std::uint32_t>& start,
                     std::vector<std::uint32_t>& partners, std::vector<double>& shears,
                     std::vector<std::uint32_t>& fill) {
  start.assign(slots + 1, 0);
  for (std::size_t k = first; k < last; ++k)
    if (shear(k) != 0.0) ++start[key(k) + 1];
  for (std::size_t i = 1; i <= slots; ++i)
    start[i] += start[i - 1];
  partners.resize(start[slots]);
  shears.resize(start[slots]);
  fill.assign(start.begin(), start.end() - 1);
  for (std::size_t k = first; k < last; ++k) {
    if (shear(k) == 0.0) continue;
    const std::uint32_t place = fill[key(k)]++;
    partners[place] = partner(k);
    shears[place] = shear(k);
  }
}

// The shear (N/m) stored for (slot, partner), 0 if none.
inline double find_history(const std::vector<std::uint32_t>& start,
                           const std::vector<std::uint32_t>& partner,
                           const std::vector<double>& shear, std::uint32_t slot,
                           std::uint32_t other) {
  for (std::uint32_t k = start[slot]; k < start[slot + 1]; ++k)
    if (partner[k] == other) return shear[k];
  return 0.0;
}

}  // namespace gf
