// The PFC linear contact law (Feng & Yuan 2019, Eq. 22-29), as stateless functions.
//
// In the order LAMMPS GRANULAR also uses: normal spring, optional normal dashpot, no tension,
// then the shear spring updated incrementally from its stored value, capped by Coulomb friction
// on the normal spring force, then the optional shear dashpot (switched off while sliding).
//
//   F_n = kn * overlap                                  (absolute, PFC lin_mode 0)
//   F_s <- F_s - ks * dv_t * dt                          (incremental, Eq. 25, 29)
//   |F_s| <= mu F_n, else F_s = mu F_n sign(F_s)         (slip)
//
// In 2D the shear force is a scalar along t = rot90(n); keeping the scalar while n turns is
// exactly "rotate the stored shear force into the current contact plane".
#pragma once

#include <algorithm>
#include <cmath>

#include "core/materials.h"

namespace gf::contact {

struct LinearContactForce {
  double normal;        // N/m, >= 0, pushes the two sides apart
  double shear;         // N/m, applied along t on side a (spring + dashpot)
  double shear_spring;  // N/m, the history to store
  bool sliding;
};

// overlap > 0 (m); approach_speed = dv_c . n (m/s); tangential_speed = dv_c . t (m/s);
// effective_mass = m_a m_b / (m_a + m_b) (kg; the body's mass for a wall contact), used only by
// the dashpots.
template <bool Viscous>
inline LinearContactForce linear_contact(const PairParams& p, double overlap, double approach_speed,
                                         double tangential_speed, double stored_shear, double dt,
                                         double effective_mass) {
  const double spring_normal = p.normal_stiffness * overlap;
  double normal = spring_normal;
  if constexpr (Viscous) {
    const double damping =
        2.0 * p.normal_damping_ratio * std::sqrt(effective_mass * p.normal_stiffness);
    normal = std::max(0.0, spring_normal + damping * approach_speed);  // no tension
  }
  double shear = stored_shear - p.shear_stiffness * tangential_speed * dt;
  const double limit = p.friction * spring_normal;
  const bool sliding = std::abs(shear) > limit;
  if (sliding) shear = std::copysign(limit, shear);
  double applied = shear;
  if constexpr (Viscous) {
    if (!sliding)
      applied -= 2.0 * p.shear_damping_ratio * std::sqrt(effective_mass * p.shear_stiffness) *
                 tangential_speed;
  }
  return {normal, applied, shear, sliding};
}

}  // namespace gf::contact
