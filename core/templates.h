// Particle templates: a disk, or a clump of overlapping rigid pebbles.
//
// A clump's area, centroid and moment of inertia come from the exact union of its pebbles, so an
// overlap is counted once (PFC's `clump ... calculate` does the same by subdivision). The union is
// integrated exactly with Green's theorem over the boundary arcs of the union (templates.cpp).
#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "core/defs.h"

namespace gf {

struct Disk {
  double x = 0.0, y = 0.0, radius = 0.0;  // m
};

// Geometry of a union of disks (unit thickness).
struct UnionGeometry {
  double area = 0.0;                          // m^2
  double centroid_x = 0.0, centroid_y = 0.0;  // m
  double polar_moment = 0.0;                  // integral of |r - centroid|^2 over the union, m^4
};

// Exact area, centroid and polar second moment of the union of the disks (overlaps once).
UnionGeometry union_of_disks(std::span<const Disk> disks);

struct Template {
  std::string name, label;
  BodyKind kind = BodyKind::disk;
  std::uint16_t material = 0;
  // Pebbles relative to the centroid of the union, in the body frame (m).
  std::vector<double> offset_x, offset_y, radius;
  double area = 0.0;             // m^2
  double mass = 0.0;             // kg (unit thickness: density * area * 1 m)
  double inertia = 0.0;          // kg m^2, about the centroid
  double bounding_radius = 0.0;  // max over pebbles of |offset| + radius (m)
  double max_offset = 0.0;       // max over pebbles of |offset| (m): a pebble's lever on a turn
  double min_radius = 0.0, max_radius = 0.0;  // of its pebbles (m)
  std::size_t pebble_count() const { return radius.size(); }
};

// Builds a template from its definition with the material's density: re-centres the pebbles on
// the union centroid. Throws std::invalid_argument if a radius is not positive, or there is no
// pebble, or the pebbles do not form one connected union.
Template make_template(const TemplateDef& def, std::uint16_t material, double density);

}  // namespace gf
