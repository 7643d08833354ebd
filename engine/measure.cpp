#include "engine/measure.h"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace gf {

namespace {

constexpr double kTwoPi = 2.0 * std::numbers::pi;

// 1/2 of the integral of (x dy - y dx) along the circle (cx, cy, r) from angle a to b (CCW).
double arc_green(const Disk& c, double a, double b) {
  return 0.5 * (c.radius * c.radius * (b - a) + c.radius * c.x * (std::sin(b) - std::sin(a)) -
                c.radius * c.y * (std::cos(b) - std::cos(a)));
}

bool inside(const Disk& d, double x, double y) {
  const double dx = x - d.x, dy = y - d.y;
  return dx * dx + dy * dy < d.radius * d.radius;
}

// Angles in [0, 2 pi) where circle a crosses circle b (none if they do not cross).
void crossings(const Disk& a, const Disk& b, std::vector<double>& angles) {
  const double dx = b.x - a.x, dy = b.y - a.y;
  const double d = std::hypot(dx, dy);
  if (d >= a.radius + b.radius || d <= std::abs(a.radius - b.radius) || d == 0.0) return;
  const double phi = std::atan2(dy, dx);
  const double alpha = std::acos(std::clamp(
      (a.radius * a.radius + d * d - b.radius * b.radius) / (2 * a.radius * d), -1.0, 1.0));
  for (double t : {phi - alpha, phi + alpha})
    angles.push_back(std::fmod(t + 2 * kTwoPi, kTwoPi));
}

// Sum of arc_green over the arcs of `circle` whose points satisfy keep(x, y).
template <class Keep>
double boundary_contribution(const Disk& circle, std::span<const Disk> others, const Disk* extra,
                             Keep keep) {
  std::vector<double> angles{0.0};
  for (const Disk& o : others)
    crossings(circle, o, angles);
  if (extra) crossings(circle, *extra, angles);
  std::sort(angles.begin(), angles.end());
  angles.push_back(kTwoPi);
  double sum = 0.0;
  for (std::size_t k = 0; k + 1 < angles.size(); ++k) {
    const double a = angles[k], b = angles[k + 1];
    if (b - a <= 0.0) continue;
    const double mid = 0.5 * (a + b);
    if (keep(circle.x + circle.radius * std::cos(mid), circle.y + circle.radius * std::sin(mid)))
      sum += arc_green(circle, a, b);
  }
  return sum;
}

}  // namespace

Energies kinetic_energy(const World& world) {
  // Between steps every body's velocity is its leapfrog velocity over the last step, the slow
  // partners of the dust included (their end-of-step swing is kept apart:
  // RateClasses::State::swing_vx).
  const Bodies& b = world.bodies;
  Energies e;
  for (std::size_t k = 0; k < b.size(); ++k) {
    e.translational += 0.5 * b.mass[k] * (b.vx[k] * b.vx[k] + b.vy[k] * b.vy[k]);
    e.rotational += 0.5 * b.inertia[k] * b.omega[k] * b.omega[k];
  }
  return e;
}

double wall_normal_pressure(const World& world, std::size_t wall) {
  const Walls& w = world.walls;
  const double ex = w.x1[wall] - w.x0[wall], ey = w.y1[wall] - w.y0[wall];
  const double length = std::hypot(ex, ey);
  const double normal_force = std::abs(w.force_x[wall] * ey - w.force_y[wall] * ex) / length;
  return normal_force / length;  // unit thickness: N/m over m
}

WallLoad measure_wall_load(const World& world, std::span<const std::size_t> cylinder,
                           std::span<const std::size_t> hopper, std::size_t outlet, double weight) {
  const Walls& w = world.walls;
  WallLoad load;
  load.weight = weight;
  std::vector<std::uint8_t> is_cylinder(w.size(), 0);
  for (const std::size_t k : cylinder) {
    is_cylinder[k] = 1;
    load.cylinder_vertical -= w.force_y[k];
    const double ex = w.x1[k] - w.x0[k], ey = w.y1[k] - w.y0[k];
    load.cylinder_normal += std::abs(w.force_x[k] * ey - w.force_y[k] * ex) / std::hypot(ex, ey);
  }
  for (const std::size_t k : hopper)
    load.hopper_vertical -= w.force_y[k];
  if (outlet < w.size() && w.active[outlet]) load.outlet_vertical = -w.force_y[outlet];
  const PairList& pl = world.pairs;
  for (std::size_t k = 0; k < pl.wall_pair_count(); ++k) {
    if (!is_cylinder[pl.wall_index[k]] || pl.wall_normal_force[k] <= 0.0) continue;
    ++load.contacts;
    load.sliding += pl.wall_sliding[k] ? 1u : 0u;
    load.contact_normal += pl.wall_normal_force[k];
    load.contact_shear += std::abs(pl.wall_shear[k]);
  }
  return load;
}

ContactCounts count_contacts(const World& world) {
  const PairList& pl = world.pairs;
  ContactCounts counts;
  std::vector<std::uint64_t> body_pairs;
  for (std::size_t k = 0; k < pl.pair_count(); ++k) {
    if (pl.normal_force[k] <= 0.0) continue;
    ++counts.particle_particle;
    const std::uint64_t lo = std::min(pl.body_a[k], pl.body_b[k]);
    const std::uint64_t hi = std::max(pl.body_a[k], pl.body_b[k]);
    body_pairs.push_back(lo << 32 | hi);
  }
  for (std::size_t k = 0; k < pl.wall_pair_count(); ++k)
    if (pl.wall_normal_force[k] > 0.0) ++counts.particle_wall;
  std::sort(body_pairs.begin(), body_pairs.end());
  counts.body_pairs = static_cast<std::uint64_t>(std::unique(body_pairs.begin(), body_pairs.end()) -
                                                 body_pairs.begin());
  return counts;
}

std::vector<std::uint32_t> body_contact_numbers(const World& world) {
  const PairList& pl = world.pairs;
  std::vector<std::uint64_t> body_pairs;
  for (std::size_t k = 0; k < pl.pair_count(); ++k) {
    if (pl.normal_force[k] <= 0.0) continue;
    const std::uint64_t lo = std::min(pl.body_a[k], pl.body_b[k]);
    const std::uint64_t hi = std::max(pl.body_a[k], pl.body_b[k]);
    body_pairs.push_back(lo << 32 | hi);
  }
  std::sort(body_pairs.begin(), body_pairs.end());
  body_pairs.erase(std::unique(body_pairs.begin(), body_pairs.end()), body_pairs.end());
  std::vector<std::uint32_t> numbers(world.bodies.size(), 0);
  for (std::uint64_t key : body_pairs) {
    ++numbers[key >> 32];
    ++numbers[key & 0xffffffffu];
  }
  return numbers;
}

double union_area_inside_circle(std::span<const Disk> disks, const Disk& circle) {
  // Green's theorem over the boundary of (union of disks) n circle: the arcs of each disk that
  // lie outside every other disk and inside the circle, plus the arcs of the circle that lie
  // inside some disk. Both keep their counter-clockwise orientation.
  double area = 0.0;
  std::vector<Disk> others;
  for (std::size_t i = 0; i < disks.size(); ++i) {
    others.clear();
    for (std::size_t j = 0; j < disks.size(); ++j)
      if (j != i) others.push_back(disks[j]);
    area += boundary_contribution(disks[i], others, &circle, [&](double x, double y) {
      if (!inside(circle, x, y)) return false;
      for (const Disk& o : others)
        if (inside(o, x, y)) return false;
      return true;
    });
  }
  area += boundary_contribution(circle, disks, nullptr, [&](double x, double y) {
    for (const Disk& d : disks)
      if (inside(d, x, y)) return true;
    return false;
  });
  return area;
}

CircleMeasurement measure_circle(const World& world, double centre_x, double centre_y,
                                 double radius, std::span<const std::uint32_t> contact_numbers) {
  CircleMeasurement m;
  m.centre_x = centre_x;
  m.centre_y = centre_y;
  m.radius = radius;
  const Bodies& b = world.bodies;
  const Pebbles& p = world.pebbles;
  const Disk circle{centre_x, centre_y, radius};
  std::vector<Disk> pebbles;
  std::uint64_t contacts = 0, contacts_kept = 0;
  for (std::size_t k = 0; k < b.size(); ++k) {
    const std::uint32_t first = b.first_pebble[k], count = b.pebble_count[k];
    const Template& t = world.templates[b.template_id[k]];
    const double scale = b.scale[k];
    const double reach = t.bounding_radius * scale;
    const double d = std::hypot(b.x[k] - centre_x, b.y[k] - centre_y);
    if (d < radius) {
      ++m.bodies;
      contacts += contact_numbers[k];
      if (contact_numbers[k] >= 2)
        contacts_kept += contact_numbers[k];
      else
        ++m.rattlers;
    }
    if (d >= radius + reach) continue;  // entirely outside
    if (d + reach <= radius) {          // entirely inside
      m.solid_area += t.area * scale * scale;
      continue;
    }
    pebbles.clear();
    for (std::uint32_t q = first; q < first + count; ++q)
      pebbles.push_back({p.x[q], p.y[q], p.radius[q]});
    m.solid_area += union_area_inside_circle(pebbles, circle);
  }
  m.porosity_2d = 1.0 - m.solid_area / (std::numbers::pi * radius * radius);
  m.coordination = m.bodies ? static_cast<double>(contacts) / m.bodies : 0.0;
  const std::uint32_t kept = m.bodies - m.rattlers;
  m.coordination_without_rattlers = kept ? static_cast<double>(contacts_kept) / kept : 0.0;
  return m;
}

double porosity_3d_from_2d(double porosity_2d, double relative_compaction) {
  const double base = 2.0 / std::sqrt(std::numbers::pi * std::sqrt(3.0));
  const double xi =
      base +
      relative_compaction * (base - std::sqrt(2.0) / std::sqrt(std::numbers::pi * std::sqrt(3.0)));
  return 1.0 - xi * (1.0 - porosity_2d);
}

std::vector<std::uint8_t> bodies_touching(const World& world) {
  const PairList& pl = world.pairs;
  std::vector<std::uint8_t> touching(world.bodies.size(), 0);
  for (std::size_t k = 0; k < pl.pair_count(); ++k)
    if (pl.normal_force[k] > 0.0) touching[pl.body_a[k]] = touching[pl.body_b[k]] = 1;
  for (std::size_t k = 0; k < pl.wall_pair_count(); ++k)
    if (pl.wall_normal_force[k] > 0.0) touching[pl.wall_body[k]] = 1;
  return touching;
}

double surface_height(const World& world, std::span<const std::uint8_t> touching, double x_min,
                      double x_max, int bins) {
  std::vector<double> top(static_cast<std::size_t>(bins), -std::numeric_limits<double>::infinity());
  const Pebbles& p = world.pebbles;
  const double width = (x_max - x_min) / bins;
  for (std::size_t k = 0; k < p.size(); ++k) {
    if (p.x[k] < x_min || p.x[k] >= x_max || !touching[p.body[k]]) continue;
    const auto bin = std::min(static_cast<std::size_t>((p.x[k] - x_min) / width),
                              static_cast<std::size_t>(bins - 1));
    top[bin] = std::max(top[bin], p.y[k] + p.radius[k]);
  }
  double sum = 0.0;
  int used = 0;
  for (double t : top)
    if (std::isfinite(t)) {
      sum += t;
      ++used;
    }
  return used ? sum / used : 0.0;
}

double janssen_pressure(double depth, double unit_weight, double half_width, double wall_friction,
                        double lateral_ratio) {
  if (depth <= 0.0) return 0.0;
  return unit_weight * half_width / wall_friction *
         (1.0 - std::exp(-wall_friction * lateral_ratio * depth / half_width));
}

double fit_janssen_ratio(std::span<const double> depths, std::span<const double> pressures,
                         double unit_weight, double half_width, double wall_friction) {
  auto misfit = [&](double k) {
    double sum = 0.0;
    for (std::size_t i = 0; i < depths.size(); ++i) {
      const double r =
          janssen_pressure(depths[i], unit_weight, half_width, wall_friction, k) - pressures[i];
      sum += r * r;
    }
    return sum;
  };
  // Golden-section search: the misfit is unimodal in K for a saturating profile.
  double lo = 0.05, hi = 3.0;
  const double g = (std::sqrt(5.0) - 1.0) / 2.0;
  double a = hi - g * (hi - lo), b = lo + g * (hi - lo);
  double fa = misfit(a), fb = misfit(b);
  for (int it = 0; it < 100; ++it) {
    if (fa < fb) {
      hi = b;
      b = a;
      fb = fa;
      a = hi - g * (hi - lo);
      fa = misfit(a);
    } else {
      lo = a;
      a = b;
      fa = fb;
      b = lo + g * (hi - lo);
      fb = misfit(b);
    }
  }
  return 0.5 * (lo + hi);
}

}  // namespace gf
