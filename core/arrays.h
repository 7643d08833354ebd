// Growth of the arrays that follow the contact count.
#pragma once

#include <cstddef>
#include <vector>

namespace gf {

// Resizes v to n; when that outgrows the capacity, reserves an eighth more than n first. The
// contact count of a moving pack drifts up and down by a fraction of a percent between list
// rebuilds: an exact reserve would reallocate (and fault in fresh pages for) the arrays on every
// rebuild that gains a contact, and resize's own growth doubles the capacity.
template <typename T>
void resize_with_headroom(std::vector<T>& v, std::size_t n) {
  if (n > v.capacity()) v.reserve(n + n / 8);
  v.resize(n);
}

}  // namespace gf
