#include "core/templates.h"

#include <fmt/format.h>
#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>

namespace gf {

namespace {

constexpr double pi = std::numbers::pi;

// A piece of the union's boundary: the arc of circle `disk` from angle mid - half to mid + half,
// counter-clockwise (the union on its left).
struct BoundaryArc {
  std::size_t disk;
  double mid, half;  // rad
};

// Disk i adds nothing to the union if another disk contains it (touching from inside counts).
// Of identical disks only the first is kept.
std::vector<bool> find_redundant(std::span<const Disk> disks) {
  const std::size_t count = disks.size();
  std::vector<bool> redundant(count, false);
  for (std::size_t i = 0; i < count; ++i) {
    if (!(disks[i].radius > 0.0)) {
      redundant[i] = true;  // empty
      continue;
    }
    for (std::size_t j = 0; j < count && !redundant[i]; ++j) {
      if (j == i || !(disks[j].radius > 0.0)) continue;
      const double distance = std::hypot(disks[j].x - disks[i].x, disks[j].y - disks[i].y);
      const bool identical = distance == 0.0 && disks[i].radius == disks[j].radius;
      if (identical) {
        redundant[i] = j < i;
      } else if (distance + disks[i].radius <= disks[j].radius) {
        redundant[i] = true;
      }
    }
  }
  return redundant;
}

// Area of a triangle from its sides, in Kahan's arrangement that stays accurate for needle-thin
// triangles (nearly tangent circles).
double triangle_area(double a, double b, double c) {
  if (a < b) std::swap(a, b);
  if (a < c) std::swap(a, c);
  if (b < c) std::swap(b, c);
  const double product = (a + (b + c)) * (c - (a - b)) * (c + (a - b)) * (a + (b - c));
  return 0.25 * std::sqrt(std::max(product, 0.0));
}

// Angular intervals of circle i lying inside the disks that cross it, as [start, end] with start
// in [0, 2 pi) and end = start + width (end may pass 2 pi).
struct Interval {
  double start, end;
};

std::vector<Interval> covered_intervals(std::span<const Disk> disks,
                                        const std::vector<bool>& redundant, std::size_t i) {
  std::vector<Interval> covered;
  const Disk& circle = disks[i];
  for (std::size_t j = 0; j < disks.size(); ++j) {
    if (j == i || redundant[j]) continue;
    const Disk& other = disks[j];
    const double dx = other.x - circle.x, dy = other.y - circle.y;
    const double distance = std::hypot(dx, dy);
    // Disjoint or externally tangent: no arc is covered (a tangent point has no length).
    // Containment cannot happen here: such disks were found redundant.
    if (!(distance < circle.radius + other.radius)) continue;
    if (!(distance > std::abs(circle.radius - other.radius))) continue;
    // Half-angle, seen from this circle's centre, of the part inside the other disk: the
    // intersection points sit at projection `along` on the line of centres and height `height`.
    const double along = 0.5 * (distance + (circle.radius - other.radius) *
                                               (circle.radius + other.radius) / distance);
    const double height = 2.0 * triangle_area(circle.radius, other.radius, distance) / distance;
    const double half_angle = std::atan2(height, along);
    const double direction = std::atan2(dy, dx);
    double start = direction - half_angle;
    if (start < 0.0) start += 2.0 * pi;
    covered.push_back({start, start + 2.0 * half_angle});
  }
  return covered;
}

// Uncovered arcs of every kept circle: the complement of the union of its covered intervals.
std::vector<BoundaryArc> boundary_arcs(std::span<const Disk> disks) {
  const std::vector<bool> redundant = find_redundant(disks);
  std::vector<BoundaryArc> arcs;
  for (std::size_t i = 0; i < disks.size(); ++i) {
    if (redundant[i]) continue;
    std::vector<Interval> covered = covered_intervals(disks, redundant, i);
    if (covered.empty()) {
      arcs.push_back({i, 0.0, pi});
      continue;
    }
    std::sort(covered.begin(), covered.end(),
              [](const Interval& a, const Interval& b) { return a.start < b.start; });
    // Sweep from the smallest start. Intervals running past 2 pi wrap round and also cover the
    // beginning of the sweep, up to their end - 2 pi.
    const double sweep_start = covered.front().start;
    const double sweep_end = sweep_start + 2.0 * pi;
    double covered_to = covered.front().end;
    for (const Interval& interval : covered)
      covered_to = std::max(covered_to, interval.end - 2.0 * pi);
    auto add_gap = [&](double from, double to) {
      if (to > from) arcs.push_back({i, 0.5 * (from + to), 0.5 * (to - from)});
    };
    for (std::size_t k = 1; k < covered.size(); ++k) {
      if (covered[k].start > covered_to) add_gap(covered_to, covered[k].start);
      covered_to = std::max(covered_to, covered[k].end);
    }
    add_gap(covered_to, sweep_end);
  }
  return arcs;
}

// Integrals over [mid - half, mid + half] of cos^k t and sin^k t, k = 1..4, written with the
// half-width so a short arc keeps its relative accuracy (no difference of nearly equal sines).
struct TrigIntegrals {
  double cos1, cos2, cos3, cos4, sin1, sin2, sin3, sin4;
};

TrigIntegrals trig_integrals(double mid, double half) {
  // A whole circle (half = pi) has sin(k half) = 0 exactly; std::sin(pi) would leave 1e-16.
  const bool whole = half == pi;
  const double s1 = whole ? 0.0 : std::sin(half), s2 = whole ? 0.0 : std::sin(2.0 * half),
               s3 = whole ? 0.0 : std::sin(3.0 * half), s4 = whole ? 0.0 : std::sin(4.0 * half);
  const double cm = std::cos(mid), sm = std::sin(mid), c2m = std::cos(2.0 * mid),
               c3m = std::cos(3.0 * mid), s3m = std::sin(3.0 * mid), c4m = std::cos(4.0 * mid);
  TrigIntegrals t;
  t.cos1 = 2.0 * cm * s1;
  t.sin1 = 2.0 * sm * s1;
  t.cos2 = half + 0.5 * c2m * s2;
  t.sin2 = half - 0.5 * c2m * s2;
  t.cos3 = 1.5 * cm * s1 + c3m * s3 / 6.0;
  t.sin3 = 1.5 * sm * s1 - s3m * s3 / 6.0;
  t.cos4 = 0.75 * half + 0.5 * c2m * s2 + c4m * s4 / 16.0;
  t.sin4 = 0.75 * half - 0.5 * c2m * s2 + c4m * s4 / 16.0;
  return t;
}

// Green's theorem sums over the boundary, with circle centres taken relative to (origin_x,
// origin_y). On an arc x = cx + r cos t, y = cy + r sin t, dx = -r sin t dt, dy = r cos t dt:
//   area  = 1/2 loop(x dy - y dx) = r/2 int(r + cx cos t + cy sin t) dt
//   int x = loop(x^2/2 dy)        = r/2 int(cx^2 cos + 2 cx r cos^2 + r^2 cos^3)
//   int y = -loop(y^2/2 dx)       = r/2 int(cy^2 sin + 2 cy r sin^2 + r^2 sin^3)
//   int x^2 = loop(x^3/3 dy)      = r/3 int(cx^3 cos + 3 cx^2 r cos^2 + 3 cx r^2 cos^3 + r^3 cos^4)
//   int y^2 = -loop(y^3/3 dx)     = r/3 int(cy^3 sin + 3 cy^2 r sin^2 + 3 cy r^2 sin^3 + r^3 sin^4)
struct Moments {
  double area = 0.0, first_x = 0.0, first_y = 0.0, second_xx = 0.0, second_yy = 0.0;
};

Moments integrate(std::span<const Disk> disks, const std::vector<BoundaryArc>& arcs,
                  double origin_x, double origin_y) {
  Moments sum;
  for (const BoundaryArc& arc : arcs) {
    const Disk& disk = disks[arc.disk];
    const double cx = disk.x - origin_x, cy = disk.y - origin_y, r = disk.radius;
    const TrigIntegrals t = trig_integrals(arc.mid, arc.half);
    sum.area += 0.5 * r * (2.0 * r * arc.half + cx * t.cos1 + cy * t.sin1);
    sum.first_x += 0.5 * r * (cx * cx * t.cos1 + 2.0 * cx * r * t.cos2 + r * r * t.cos3);
    sum.first_y += 0.5 * r * (cy * cy * t.sin1 + 2.0 * cy * r * t.sin2 + r * r * t.sin3);
    sum.second_xx += r / 3.0 *
                     (cx * cx * cx * t.cos1 + 3.0 * cx * cx * r * t.cos2 +
                      3.0 * cx * r * r * t.cos3 + r * r * r * t.cos4);
    sum.second_yy += r / 3.0 *
                     (cy * cy * cy * t.sin1 + 3.0 * cy * cy * r * t.sin2 +
                      3.0 * cy * r * r * t.sin3 + r * r * r * t.sin4);
  }
  return sum;
}

}  // namespace

UnionGeometry union_of_disks(std::span<const Disk> disks) {
  UnionGeometry geometry;
  const std::vector<BoundaryArc> arcs = boundary_arcs(disks);
  if (arcs.empty()) return geometry;

  // First pass about a mean of the centres weighted by r^2 times the arc angle (near the
  // centroid, so the moments stay of the size of the union however far it is from the origin).
  double weight = 0.0, mean_x = 0.0, mean_y = 0.0;
  for (const BoundaryArc& arc : arcs) {
    const Disk& disk = disks[arc.disk];
    const double w = disk.radius * disk.radius * arc.half;
    weight += w;
    mean_x += w * disk.x;
    mean_y += w * disk.y;
  }
  mean_x /= weight;
  mean_y /= weight;
  const Moments about_mean = integrate(disks, arcs, mean_x, mean_y);
  geometry.area = about_mean.area;
  geometry.centroid_x = mean_x + about_mean.first_x / about_mean.area;
  geometry.centroid_y = mean_y + about_mean.first_y / about_mean.area;

  // Second pass about the centroid itself: the parallel-axis shift that remains is tiny, so
  // subtracting it loses nothing.
  const Moments about_centroid = integrate(disks, arcs, geometry.centroid_x, geometry.centroid_y);
  const double offset_x = about_centroid.first_x / about_centroid.area;
  const double offset_y = about_centroid.first_y / about_centroid.area;
  geometry.polar_moment = about_centroid.second_xx + about_centroid.second_yy -
                          about_centroid.area * (offset_x * offset_x + offset_y * offset_y);
  return geometry;
}

namespace {

// Pebbles are connected when they overlap or touch. The slack (1e-9 of the radius sum) only
// absorbs the rounding of decimal coordinates, so "touching" pebbles written to a few digits pass.
bool is_connected(const std::vector<PebbleDef>& pebbles) {
  const std::size_t count = pebbles.size();
  std::vector<bool> reached(count, false);
  std::vector<std::size_t> frontier{0};
  reached[0] = true;
  std::size_t reached_count = 1;
  while (!frontier.empty()) {
    const std::size_t i = frontier.back();
    frontier.pop_back();
    for (std::size_t j = 0; j < count; ++j) {
      if (reached[j]) continue;
      const double distance = std::hypot(pebbles[j].x - pebbles[i].x, pebbles[j].y - pebbles[i].y);
      const double reach = pebbles[i].radius + pebbles[j].radius;
      if (distance <= reach * (1.0 + 1e-9)) {
        reached[j] = true;
        ++reached_count;
        frontier.push_back(j);
      }
    }
  }
  return reached_count == count;
}

}  // namespace

Template make_template(const TemplateDef& def, std::uint16_t material, double density) {
  auto fail = [&](const std::string& why) {
    throw std::invalid_argument(fmt::format("template '{}': {}", def.name, why));
  };
  if (def.pebbles.empty()) fail("has no pebbles");
  // Bodies store their pebble count in 16 bits (world.h).
  if (def.pebbles.size() > 65535)
    fail(fmt::format("has {} pebbles, at most 65535", def.pebbles.size()));
  for (std::size_t k = 0; k < def.pebbles.size(); ++k) {
    const PebbleDef& p = def.pebbles[k];
    if (!(std::isfinite(p.radius) && p.radius > 0.0))
      fail(fmt::format("pebble {} has radius {}; it must be positive and finite", k, p.radius));
    if (!(std::isfinite(p.x) && std::isfinite(p.y)))
      fail(fmt::format("pebble {} has a non-finite position ({}, {})", k, p.x, p.y));
  }
  if (!is_connected(def.pebbles))
    fail(
        "its pebbles do not form one connected union (every pebble must overlap or touch another "
        "of the same piece)");

  std::vector<Disk> disks;
  disks.reserve(def.pebbles.size());
  for (const PebbleDef& p : def.pebbles)
    disks.push_back({p.x, p.y, p.radius});
  const UnionGeometry geometry = union_of_disks(disks);

  Template t;
  t.name = def.name;
  t.kind = def.pebbles.size() == 1 ? BodyKind::disk : BodyKind::clump;
  t.label = !def.label.empty() ? def.label : (t.kind == BodyKind::disk ? "disk" : "grain");
  t.material = material;
  t.area = geometry.area;
  t.mass = density * geometry.area;  // unit thickness, 1 m
  t.inertia = density * geometry.polar_moment;
  t.min_radius = def.pebbles.front().radius;
  t.max_radius = def.pebbles.front().radius;
  for (const Disk& disk : disks) {
    const double offset_x = disk.x - geometry.centroid_x;
    const double offset_y = disk.y - geometry.centroid_y;
    t.offset_x.push_back(offset_x);
    t.offset_y.push_back(offset_y);
    t.radius.push_back(disk.radius);
    t.bounding_radius = std::max(t.bounding_radius, std::hypot(offset_x, offset_y) + disk.radius);
    t.max_offset = std::max(t.max_offset, std::hypot(offset_x, offset_y));
    t.min_radius = std::min(t.min_radius, disk.radius);
    t.max_radius = std::max(t.max_radius, disk.radius);
  }
  return t;
}

}  // namespace gf
