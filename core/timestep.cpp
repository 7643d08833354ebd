#include "core/timestep.h"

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

namespace {

// Calls visit(dt, a, b, wall, what) for every template pair (a, b) and template-wall pair
// (a, a, wall true) that can meet.
template <class Visit>
void visit_contact_limits(const MaterialTable& materials, const std::vector<Template>& templates,
                          std::span<const std::uint16_t> wall_materials,
                          std::span<const double> template_min_scale, Visit&& visit) {
  auto scale_of = [&](std::size_t t) {
    return t < template_min_scale.size() ? template_min_scale[t] : 1.0;
  };
  auto limit = [](double stiffness, double inverse_mass) {
    return stiffness > 0.0 && inverse_mass > 0.0 ? 2.0 / std::sqrt(stiffness * inverse_mass)
                                                 : std::numeric_limits<double>::infinity();
  };
  for (std::size_t a = 0; a < templates.size(); ++a) {
    const double wa = worst_inverse_mass(templates[a], scale_of(a));
    for (std::size_t b = a; b < templates.size(); ++b) {
      const double wb = worst_inverse_mass(templates[b], scale_of(b));
      const PairParams& p =
          materials.pairs[materials.index(templates[a].material, templates[b].material)];
      visit(limit(std::max(p.normal_stiffness, p.shear_stiffness), wa + wb), a, b, false,
            fmt::format("{} - {} contact", templates[a].name, templates[b].name));
    }
    for (std::uint16_t wall_material : wall_materials) {
      const PairParams& p =
          materials.wall_pairs[materials.index(templates[a].material, wall_material)];
      visit(limit(std::max(p.normal_stiffness, p.shear_stiffness), wa), a, a, true,
            fmt::format("{} - wall ({}) contact", templates[a].name,
                        materials.materials[wall_material].name));
    }
  }
}

void consider(TimeStepEstimate& estimate, double dt, const std::string& what) {
  if (dt < estimate.critical) {
    estimate.critical = dt;
    estimate.limiting = what;
  }
}

}  // namespace

TimeStepEstimate estimate_critical_time_step(const MaterialTable& materials,
                                             const std::vector<Template>& templates,
                                             std::span<const std::uint16_t> wall_materials,
                                             std::span<const double> template_min_scale) {
  TimeStepEstimate estimate;
  visit_contact_limits(materials, templates, wall_materials, template_min_scale,
                       [&](double dt, std::size_t, std::size_t, bool, const std::string& what) {
                         consider(estimate, dt, what);
                       });
  return estimate;
}

RateEstimate estimate_rate_classes(const MaterialTable& materials,
                                   const std::vector<Template>& templates,
                                   std::span<const std::uint16_t> wall_materials,
                                   std::span<const double> template_min_scale) {
  // A template's own limit: its contacts with its own kind and with the walls.
  std::vector<double> own(templates.size(), std::numeric_limits<double>::infinity());
  visit_contact_limits(materials, templates, wall_materials, template_min_scale,
                       [&](double dt, std::size_t a, std::size_t b, bool, const std::string&) {
                         if (a == b) own[a] = std::min(own[a], dt);
                       });
  double largest = 0.0;
  for (double dt : own)
    if (std::isfinite(dt)) largest = std::max(largest, dt);
  RateEstimate estimate;
  const std::size_t n = templates.size();
  estimate.pair_limit.assign(n * n, std::numeric_limits<double>::infinity());
  estimate.wall_limit.assign(n, std::numeric_limits<double>::infinity());
  estimate.fast_template.assign(n, 0);
  for (std::size_t t = 0; t < templates.size(); ++t)
    estimate.fast_template[t] = own[t] * kFastRatio < largest ? 1 : 0;
  visit_contact_limits(
      materials, templates, wall_materials, template_min_scale,
      [&](double dt, std::size_t a, std::size_t b, bool wall, const std::string& what) {
        const bool fast = estimate.fast_template[a] || estimate.fast_template[b];
        consider(fast ? estimate.fast : estimate.slow, dt, what);
        if (wall) {
          estimate.wall_limit[a] = std::min(estimate.wall_limit[a], dt);
        } else {
          estimate.pair_limit[a * n + b] = estimate.pair_limit[b * n + a] = dt;
        }
      });
  return estimate;
}

}  // namespace gf
