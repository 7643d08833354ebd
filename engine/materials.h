// Contact parameters per pair of materials, resolved once when the world is built.
//
// The paper (Tables 1 and 2) gives entity stiffnesses; PFC combines them as springs in series and
// takes the smaller friction. A case may instead give contact-level values per pair.
#pragma once

#include <cstdint>
#include <vector>

#include "engine/defs.h"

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

// Damping ratio from a coefficient of restitution for a linear spring-dashpot contact:
// zeta = -ln(e) / sqrt(pi^2 + ln(e)^2).
double damping_ratio_from_restitution(double restitution);

}  // namespace gf
