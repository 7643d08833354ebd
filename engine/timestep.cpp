#include "engine/timestep.h"

#include <fmt/format.h>
#include <algorithm>
#include <cmath>

namespace gf {

namespace {

// Inverse effective mass at the worst point of a template scaled by s: m ~ s^2, I ~ s^4, rho ~ s.
double worst_inverse_mass(const Template& t, double scale) {
  const double mass = t.mass * scale * scale;
  const double inertia = t.inertia * scale * scale * scale * scale;
  const double lever = t.bounding_radius * scale;
  return 1.0 / mass + lever * lever / inertia;
}

}  // namespace

TimeStepEstimate estimate_critical_time_step(const MaterialTable& materials,
                                             const std::vector<Template>& templates,
                                             std::span<const std::uint16_t> wall_materials,
                                             std::span<const double> template_min_scale) {
  TimeStepEstimate estimate;
  auto scale_of = [&](std::size_t t) {
    return t < template_min_scale.size() ? template_min_scale[t] : 1.0;
  };
  auto consider = [&](double stiffness, double inverse_mass, const std::string& what) {
    if (stiffness <= 0.0 || inverse_mass <= 0.0) return;
    const double dt = 2.0 / std::sqrt(stiffness * inverse_mass);
    if (dt < estimate.critical) {
      estimate.critical = dt;
      estimate.limiting = what;
    }
  };
  for (std::size_t a = 0; a < templates.size(); ++a) {
    const double wa = worst_inverse_mass(templates[a], scale_of(a));
    for (std::size_t b = a; b < templates.size(); ++b) {
      const double wb = worst_inverse_mass(templates[b], scale_of(b));
      const PairParams& p =
          materials.pairs[materials.index(templates[a].material, templates[b].material)];
      consider(std::max(p.normal_stiffness, p.shear_stiffness), wa + wb,
               fmt::format("{} - {} contact", templates[a].name, templates[b].name));
    }
    for (std::uint16_t wall_material : wall_materials) {
      const PairParams& p =
          materials.wall_pairs[materials.index(templates[a].material, wall_material)];
      consider(std::max(p.normal_stiffness, p.shear_stiffness), wa,
               fmt::format("{} - wall ({}) contact", templates[a].name,
                           materials.materials[wall_material].name));
    }
  }
  return estimate;
}

}  // namespace gf
