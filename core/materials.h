// Contact parameters per pair of materials, resolved once when the world is built.
//
// The paper (Tables 1 and 2) gives entity stiffnesses; PFC combines them as springs in series and
// takes the smaller friction. A case may instead give contact-level values per pair.
#pragma once

#include <cstdint>
#include <vector>

#include "core/defs.h"

namespace gf {

struct PairParams {
  double normal_stiffness = 0.0;      // kn of the contact, N/m
  double shear_stiffness = 0.0;       // ks of the contact, N/m
  double friction = 0.0;              // in force now (the fill may set it to 0)
  double case_friction = 0.0;         // the case's value, restored after the fill
  double normal_damping_ratio = 0.0;  // zeta_n (0 unless viscous damping is enabled)
  double shear_damping_ratio = 0.0;   // zeta_s
};

// Two tables resolved by the same rules: particle-particle contacts and particle-wall contacts
// (kept apart so that the fill can switch inter-particle friction off without touching walls).
struct MaterialTable {
  std::vector<MaterialDef> materials;
  std::vector<PairParams> pairs;       // particle-particle, materials.size()^2, row-major
  std::vector<PairParams> wall_pairs;  // [particle material][wall material]
  std::size_t count() const { return materials.size(); }
  std::uint32_t index(std::size_t a, std::size_t b) const {
    return static_cast<std::uint32_t>(a * materials.size() + b);
  }
  int find(const std::string& name) const;  // -1 if absent
};

// Resolves every pair. Throws std::invalid_argument on an unknown material name in a PairDef,
// or on a mixed pair without explicit values under StiffnessCombination::contact.
MaterialTable build_material_table(const WorldDef& def);

// Restitution of the engine's normal law, the linear spring-dashpot with no tension
// (F_n = max(0, kn d + c d'), c = 2 zeta sqrt(m* kn)), for zeta in [0, 1). The clamp makes the
// contact end when the total force reaches zero, before the overlap does, at
// wd t* = pi - atan2(2 zeta s, 1 - 2 zeta^2), s = sqrt(1 - zeta^2), where |d'| = v0 exp(-zeta w
// t*):
//   e = exp(-zeta / s * (pi - atan2(2 zeta s, 1 - 2 zeta^2)))
// (Schwager & Poeschel 2007). It is 0.5 %, 2 % and 9 % above the textbook
// exp(-pi zeta / s) at zeta = 0.05, 0.1, 0.2, and falls to exp(-2) = 0.135 as zeta -> 1.
double restitution_from_damping_ratio(double zeta);

// The damping ratio that gives restitution e under that law (bisection to rounding). e must be
// in [kMinimumRestitution, 1]; throws std::invalid_argument otherwise.
inline constexpr double kMinimumRestitution = 0.14;
double damping_ratio_from_restitution(double restitution);

}  // namespace gf
