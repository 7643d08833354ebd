#include "engine/silo.h"

#include <fmt/format.h>
#include <algorithm>
#include <cmath>
#include <numbers>

namespace gf {

double SiloLayout::interior_half_width(double y) const {
  if (y >= 0.0) return half_width;
  const double depth = -outlet_y;
  const double fraction = std::clamp((y - outlet_y) / depth, 0.0, 1.0);
  return outlet_half_width + fraction * (half_width - outlet_half_width);
}

SiloLayout make_silo(const SiloDef& silo, std::vector<WallDef>& walls) {
  if (!(silo.half_width > 0.0)) throw DefinitionError("silo.half_width", "must be positive");
  if (!(silo.cylinder_height > 0.0))
    throw DefinitionError("silo.cylinder_height", "must be positive");
  if (!(silo.outlet_width > 0.0 && silo.outlet_width < 2.0 * silo.half_width))
    throw DefinitionError("silo.outlet_width", "must be positive and narrower than the cylinder");
  if (!(silo.hopper_half_angle_deg > 0.0 && silo.hopper_half_angle_deg < 90.0))
    throw DefinitionError("silo.hopper_half_angle_deg", "must be in (0, 90) degrees");
  if (silo.sections_per_side < 1)
    throw DefinitionError("silo.sections_per_side", "must be at least 1");
  if (silo.extra_wall_height < 0.0)
    throw DefinitionError("silo.extra_wall_height", "must not be negative");

  SiloLayout layout;
  layout.half_width = silo.half_width;
  layout.cylinder_height = silo.cylinder_height;
  layout.top_y = silo.cylinder_height + silo.extra_wall_height;
  layout.outlet_half_width = 0.5 * silo.outlet_width;
  const double angle = silo.hopper_half_angle_deg * std::numbers::pi / 180.0;
  // The hopper wall drops by (half_width - outlet_half_width) / tan(angle from the vertical).
  layout.outlet_y = -(silo.half_width - layout.outlet_half_width) / std::tan(angle);
  layout.section_length = silo.cylinder_height / silo.sections_per_side;

  auto add = [&](std::array<double, 2> start, std::array<double, 2> end, std::string name,
                 std::string group) {
    WallDef w;
    w.name = std::move(name);
    w.start = start;
    w.end = end;
    w.material = silo.wall_material;
    w.group = std::move(group);
    walls.push_back(std::move(w));
    return walls.size() - 1;
  };
  const double hw = silo.half_width;
  // Sections run upward; the left wall's material side is +x, the right wall's -x.
  for (int k = 1; k <= silo.sections_per_side; ++k) {
    const double y0 = (k - 1) * layout.section_length, y1 = k * layout.section_length;
    layout.left_sections.push_back(
        add({-hw, y0}, {-hw, y1}, fmt::format("left_{}", k), fmt::format("left_section_{}", k)));
  }
  for (int k = 1; k <= silo.sections_per_side; ++k) {
    const double y0 = (k - 1) * layout.section_length, y1 = k * layout.section_length;
    layout.right_sections.push_back(
        add({hw, y0}, {hw, y1}, fmt::format("right_{}", k), fmt::format("right_section_{}", k)));
  }
  if (silo.extra_wall_height > 0.0) {
    add({-hw, silo.cylinder_height}, {-hw, layout.top_y}, "left_extension", "extension");
    add({hw, silo.cylinder_height}, {hw, layout.top_y}, "right_extension", "extension");
  }
  if (silo.lid) add({-hw, layout.top_y}, {hw, layout.top_y}, "lid", "lid");
  layout.left_hopper =
      add({-hw, 0.0}, {-layout.outlet_half_width, layout.outlet_y}, "left_hopper", "hopper");
  layout.right_hopper =
      add({hw, 0.0}, {layout.outlet_half_width, layout.outlet_y}, "right_hopper", "hopper");
  layout.outlet_plate =
      add({-layout.outlet_half_width, layout.outlet_y}, {layout.outlet_half_width, layout.outlet_y},
          "outlet_plate", "outlet_plate");
  return layout;
}

}  // namespace gf
