#include "core/materials.h"

#include <fmt/format.h>
#include <cmath>
#include <numbers>

namespace gf {

int MaterialTable::find(const std::string& name) const {
  for (std::size_t i = 0; i < materials.size(); ++i)
    if (materials[i].name == name) return static_cast<int>(i);
  return -1;
}

double restitution_from_damping_ratio(double zeta) {
  if (!(zeta >= 0.0 && zeta < 1.0))
    throw std::invalid_argument(fmt::format("damping ratio must be in [0, 1), got {}", zeta));
  const double s = std::sqrt(1.0 - zeta * zeta);
  return std::exp(-zeta / s *
                  (std::numbers::pi - std::atan2(2.0 * zeta * s, 1.0 - 2.0 * zeta * zeta)));
}

double damping_ratio_from_restitution(double restitution) {
  if (!(restitution >= kMinimumRestitution && restitution <= 1.0))
    throw std::invalid_argument(
        fmt::format("restitution must be in [{}, 1], got {}", kMinimumRestitution, restitution));
  if (restitution == 1.0) return 0.0;
  // e(zeta) falls monotonically on [0, 1); e(0.999) = 0.1355 < kMinimumRestitution, so the root
  // lies in the bracket.
  double lo = 0.0, hi = 0.999;
  for (int it = 0; it < 200 && hi - lo > 1e-16; ++it) {
    const double mid = 0.5 * (lo + hi);
    (restitution_from_damping_ratio(mid) > restitution ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

namespace {

// Springs in series: two entity springs pressed together act as one softer spring.
double in_series(double k_a, double k_b) {
  return k_a * k_b / (k_a + k_b);
}

}  // namespace

MaterialTable build_material_table(const WorldDef& def) {
  MaterialTable table;
  table.materials = def.materials;
  const std::size_t count = def.materials.size();
  for (std::size_t i = 0; i < count; ++i) {
    const MaterialDef& m = def.materials[i];
    const std::string path = "materials." + m.name;
    if (!(m.normal_stiffness > 0.0)) throw DefinitionError(path + ".kn", "must be positive");
    if (!(m.shear_stiffness >= 0.0)) throw DefinitionError(path + ".ks", "must not be negative");
    if (!(m.friction >= 0.0)) throw DefinitionError(path + ".friction", "must not be negative");
    if (!(m.local_damping >= 0.0 && m.local_damping < 1.0))
      throw DefinitionError(path + ".local_damping", "must be in [0, 1)");
    for (std::size_t j = 0; j < i; ++j)
      if (def.materials[j].name == m.name) throw DefinitionError(path, "defined twice");
  }

  table.pairs.resize(count * count);
  for (std::size_t a = 0; a < count; ++a) {
    for (std::size_t b = 0; b < count; ++b) {
      const MaterialDef& ma = def.materials[a];
      const MaterialDef& mb = def.materials[b];
      PairParams p;
      if (def.stiffness_combination == StiffnessCombination::series) {
        p.normal_stiffness = in_series(ma.normal_stiffness, mb.normal_stiffness);
        p.shear_stiffness = mb.shear_stiffness + ma.shear_stiffness > 0.0
                                ? in_series(ma.shear_stiffness, mb.shear_stiffness)
                                : 0.0;
      } else if (a == b) {
        p.normal_stiffness = ma.normal_stiffness;
        p.shear_stiffness = ma.shear_stiffness;
      } else {
        p.normal_stiffness = -1.0;  // must come from an explicit pair below
        p.shear_stiffness = -1.0;
      }
      p.friction = std::min(ma.friction, mb.friction);
      table.pairs[a * count + b] = p;
    }
  }

  for (std::size_t k = 0; k < def.pairs.size(); ++k) {
    const PairDef& pd = def.pairs[k];
    const std::string path = fmt::format("contact.pairs[{}]", k);
    const int a = table.find(pd.material_a), b = table.find(pd.material_b);
    if (a < 0) throw DefinitionError(path, fmt::format("unknown material \"{}\"", pd.material_a));
    if (b < 0) throw DefinitionError(path, fmt::format("unknown material \"{}\"", pd.material_b));
    for (auto [i, j] : {std::pair{a, b}, std::pair{b, a}}) {
      PairParams& p =
          table.pairs[static_cast<std::size_t>(i) * count + static_cast<std::size_t>(j)];
      if (pd.normal_stiffness) {
        if (!(*pd.normal_stiffness > 0.0)) throw DefinitionError(path + ".kn", "must be positive");
        p.normal_stiffness = *pd.normal_stiffness;
      }
      if (pd.shear_stiffness) {
        if (!(*pd.shear_stiffness >= 0.0))
          throw DefinitionError(path + ".ks", "must not be negative");
        p.shear_stiffness = *pd.shear_stiffness;
      }
      if (pd.friction) {
        if (!(*pd.friction >= 0.0))
          throw DefinitionError(path + ".friction", "must not be negative");
        p.friction = *pd.friction;
      }
    }
  }

  // Under "contact", a mixed pair without explicit values keeps kn = ks = -1: build_world refuses
  // it if the two materials can actually meet.
  for (std::size_t a = 0; a < count; ++a)
    for (std::size_t b = 0; b < count; ++b) {
      PairParams& p = table.pairs[a * count + b];
      p.case_friction = p.friction;
      if (def.viscous.enabled) {
        p.normal_damping_ratio = def.viscous.normal_ratio;
        p.shear_damping_ratio = def.viscous.shear_ratio;
      }
    }
  // The same rules give particle-wall contacts; the table is kept separately (see header).
  table.wall_pairs = table.pairs;
  return table;
}

}  // namespace gf
