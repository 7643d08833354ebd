// The plane silo of Feng & Yuan (2019), Fig. 1: a cylinder (two vertical walls) on a symmetric
// hopper with a centred outlet, closed by an outlet plate until the discharge starts.
//
//        x = -half_width          x = +half_width
//        _____________________    lid (optional), y = cylinder_height + extra_wall_height
//   top  |  extension walls  |
//        |-------------------|    y = cylinder_height
//        | section 10        |
//        |   ...   (0.1 m)   |    pressure sections, numbered 1 (lowest) to 10 (top)
//        | section 1         |
//   y=0  \                   /    hopper transition
//         \   60 deg from   /
//          \   vertical    /
//           \_____________/       outlet plate, y = outlet_y, width outlet_width
#pragma once

#include <vector>

#include "core/defs.h"

namespace gf {

struct SiloLayout {
  double half_width = 0.0, cylinder_height = 0.0, top_y = 0.0;  // m
  double outlet_y = 0.0, outlet_half_width = 0.0;               // m
  double section_length = 0.0;                                  // m
  std::vector<std::size_t> left_sections, right_sections;       // wall indices, section 1 first
  std::size_t outlet_plate = 0;                                 // wall index
  std::size_t left_hopper = 0, right_hopper = 0;

  // Height of the centre of section k (1-based) above the hopper transition (m).
  double section_centre(int k) const { return (k - 0.5) * section_length; }
  // Horizontal half-width of the silo's interior at height y (m); hopper below y = 0.
  double interior_half_width(double y) const;
};

// Appends the silo's walls to `walls` (material from the SiloDef) and returns where they are.
// Throws DefinitionError("silo....") on an impossible geometry.
SiloLayout make_silo(const SiloDef& silo, std::vector<WallDef>& walls);

}  // namespace gf
