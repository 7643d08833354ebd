// Union-of-disks geometry and template building (core/templates.h).
//
// Expected values come from closed forms worked out here, by a different route from the code
// under test (which integrates the union's boundary arcs with Green's theorem): whole disks,
// parallel-axis shifts, and circular segments cut by a chord, combined by inclusion-exclusion.
// Two tests compare with numerical quadrature instead (adaptive strips, and a plain grid).
//
// Circular segment used throughout: circle of radius r centred at the origin, the part with
// x >= c (-r < c < r). With theta = acos(c / r), s = sqrt(r^2 - c^2) (the half-chord):
//   area    = r^2 theta - s c                      (sector minus the triangle 0, (c, +-s))
//   int x   = 2 s^3 / 3
//   int x^2 = r^4 theta / 4 + r^2 s c / 4 - s c^3 / 2
//   int y^2 = r^4 theta / 4 - r^2 s c / 4 - s^3 c / 6
// (sector of half-angle theta: int x^2 = r^4/4 (theta + sin(2 theta)/2), int y^2 with a minus;
// triangle: int x^2 = s c^3 / 2, int y^2 = s^3 c / 6; for c < 0 the triangle is added, which the
// signed formulas already do). A lens of circles (0, r1) and (d, r2) is the segment of circle 1
// beyond their common chord x = a = (d^2 + r1^2 - r2^2) / (2 d) plus the mirrored segment of
// circle 2 beyond x'' = d - a, measured with x'' = d - x.
//
// Lengths are in metres, written as multiples of mm = 1e-3 m.
//
// Default tolerance 1e-12 relative: the code's result carries rounding of order 1e-15 (a few
// dozen operations on values near 1, angles from atan2), and the closed forms here about the
// same; 1e-12 leaves three orders of headroom while any wrong formula, arc or sign differs by
// more than 1e-6 in these layouts.

#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <numbers>
#include <span>
#include <stdexcept>
#include <utility>
#include <vector>

#include "core/templates.h"

namespace {

using gf::Disk;
using gf::UnionGeometry;
using std::numbers::pi;

constexpr double mm = 1e-3;

Approx near(double expected, double relative = 1e-12) {
  return Approx(expected).epsilon(relative).margin(0.0);
}

// Integrals of 1, x, x^2, y^2 over a region symmetric about the x axis (so int y = 0).
struct AxisMoments {
  double area = 0.0, first_x = 0.0, second_xx = 0.0, second_yy = 0.0;
};

AxisMoments operator+(AxisMoments a, const AxisMoments& b) {
  a.area += b.area;
  a.first_x += b.first_x;
  a.second_xx += b.second_xx;
  a.second_yy += b.second_yy;
  return a;
}

AxisMoments operator-(AxisMoments a, const AxisMoments& b) {
  a.area -= b.area;
  a.first_x -= b.first_x;
  a.second_xx -= b.second_xx;
  a.second_yy -= b.second_yy;
  return a;
}

// Disk of radius r centred at (cx, 0): int x^2 = pi r^4/4 + A cx^2 (parallel axis).
AxisMoments disk_moments(double r, double cx) {
  const double area = pi * r * r;
  return {area, area * cx, pi * r * r * r * r / 4.0 + area * cx * cx, pi * r * r * r * r / 4.0};
}

// Segment x >= c of the circle of radius r at the origin (formulas in the file comment).
AxisMoments segment_moments(double r, double c) {
  const double theta = std::acos(c / r);
  const double s = std::sqrt(r * r - c * c);
  const double r4 = r * r * r * r;
  return {r * r * theta - s * c, 2.0 * s * s * s / 3.0,
          r4 * theta / 4.0 + r * r * s * c / 4.0 - s * c * c * c / 2.0,
          r4 * theta / 4.0 - r * r * s * c / 4.0 - s * s * s * c / 6.0};
}

// Re-expresses moments measured with x'' = d - x in terms of x.
AxisMoments mirrored_to(const AxisMoments& m, double d) {
  return {m.area, d * m.area - m.first_x, d * d * m.area - 2.0 * d * m.first_x + m.second_xx,
          m.second_yy};
}

// Lens of circles (0, 0, r1) and (d, 0, r2), which must cross.
AxisMoments lens_moments(double r1, double r2, double d) {
  const double chord_x = (d * d + r1 * r1 - r2 * r2) / (2.0 * d);
  return segment_moments(r1, chord_x) + mirrored_to(segment_moments(r2, d - chord_x), d);
}

double polar_about_centroid(const AxisMoments& m) {
  const double centroid_x = m.first_x / m.area;
  return m.second_xx + m.second_yy - m.area * centroid_x * centroid_x;
}

UnionGeometry geometry_of(std::vector<Disk> disks) {
  return gf::union_of_disks(disks);
}

// The wheat grain of the paper: a 2 mm pebble at 0 and two 1.72 mm pebbles at x = +-1.28 mm.
std::vector<Disk> wheat_grain() {
  return {{0.0, 0.0, 2.0 * mm}, {1.28 * mm, 0.0, 1.72 * mm}, {-1.28 * mm, 0.0, 1.72 * mm}};
}

// An asymmetric clump of four pebbles (a big one, two overlapping it, one overlapping only
// a neighbour), used where no closed form is at hand.
std::vector<Disk> lumpy_clump() {
  return {{0.3 * mm, -0.2 * mm, 2.0 * mm},
          {2.1 * mm, 0.9 * mm, 1.4 * mm},
          {-1.0 * mm, 1.9 * mm, 0.8 * mm},
          {3.3 * mm, 2.2 * mm, 0.9 * mm}};
}

// Moments of a union by strips: for each x the union's slice is a set of y-intervals, integrated
// exactly in y; the x integral is adaptive Simpson between consecutive disk edges x = cx +- r.
// The slice lengths end like square roots at those edges, so each piece is mapped by
// x = x0 + (x1 - x0) (1 - cos u) / 2, u in [0, pi], which makes the integrand smooth there;
// what is left are kinks where circles cross, which the adaptive refinement resolves.
struct Moments {
  double area = 0.0, first_x = 0.0, first_y = 0.0, second_xx = 0.0, second_yy = 0.0;
};

Moments combine(const Moments& a, double wa, const Moments& b, double wb) {
  return {wa * a.area + wb * b.area, wa * a.first_x + wb * b.first_x,
          wa * a.first_y + wb * b.first_y, wa * a.second_xx + wb * b.second_xx,
          wa * a.second_yy + wb * b.second_yy};
}

Moments slice_moments(std::span<const Disk> disks, double x) {
  std::vector<std::pair<double, double>> spans;
  for (const Disk& d : disks) {
    const double dx = x - d.x;
    if (std::abs(dx) < d.radius) {
      const double half = std::sqrt(d.radius * d.radius - dx * dx);
      spans.emplace_back(d.y - half, d.y + half);
    }
  }
  std::sort(spans.begin(), spans.end());
  Moments m;
  auto add = [&](double y0, double y1) {
    const double length = y1 - y0;
    m.area += length;
    m.first_x += x * length;
    m.first_y += 0.5 * (y1 * y1 - y0 * y0);
    m.second_xx += x * x * length;
    m.second_yy += (y1 * y1 * y1 - y0 * y0 * y0) / 3.0;
  };
  for (std::size_t k = 0; k < spans.size();) {
    double y0 = spans[k].first, y1 = spans[k].second;
    for (++k; k < spans.size() && spans[k].first <= y1; ++k)
      y1 = std::max(y1, spans[k].second);
    add(y0, y1);
  }
  return m;
}

struct StripPiece {
  std::span<const Disk> disks;
  double x0, x1;
  double area_tolerance, moment_tolerance;  // absolute error allowed per unit of u

  // The integrand in u: slice moments times dx/du.
  Moments at(double u) const {
    const double x = x0 + 0.5 * (x1 - x0) * (1.0 - std::cos(u));
    return combine(slice_moments(disks, x), 0.5 * (x1 - x0) * std::sin(u), Moments{}, 0.0);
  }

  static Moments simpson(double width, const Moments& f0, const Moments& fm, const Moments& f1) {
    return combine(combine(f0, 1.0, f1, 1.0), width / 6.0, fm, 4.0 * width / 6.0);
  }

  Moments adapt(double u0, double u1, const Moments& f0, const Moments& fm, const Moments& f1,
                const Moments& whole, int depth) const {
    const double um = 0.5 * (u0 + u1), width = u1 - u0;
    const Moments fl = at(0.5 * (u0 + um)), fr = at(0.5 * (um + u1));
    const Moments left = simpson(0.5 * width, f0, fl, fm);
    const Moments right = simpson(0.5 * width, fm, fr, f1);
    const Moments halves = combine(left, 1.0, right, 1.0);
    const double area_error = std::abs(halves.area - whole.area);
    const double moment_error =
        std::abs(halves.second_xx + halves.second_yy - whole.second_xx - whole.second_yy);
    if (depth >= 40 || (area_error < 15.0 * area_tolerance * width &&
                        moment_error < 15.0 * moment_tolerance * width))
      return halves;
    return combine(adapt(u0, um, f0, fl, fm, left, depth + 1), 1.0,
                   adapt(um, u1, fm, fr, f1, right, depth + 1), 1.0);
  }

  Moments integrate() const {
    const Moments f0 = at(0.0), fm = at(0.5 * pi), f1 = at(pi);
    return adapt(0.0, pi, f0, fm, f1, simpson(pi, f0, fm, f1), 0);
  }
};

Moments strip_moments(std::span<const Disk> disks) {
  std::vector<double> breaks;
  double scale = 0.0;
  for (const Disk& d : disks) {
    breaks.push_back(d.x - d.radius);
    breaks.push_back(d.x + d.radius);
    scale = std::max(scale, d.radius);
  }
  std::sort(breaks.begin(), breaks.end());
  // 1e-14 relative per unit of u, on pieces of width <= 2 scale.
  const double area_tolerance = 1e-14 * scale * scale;
  const double moment_tolerance = area_tolerance * scale * scale;
  Moments total;
  for (std::size_t k = 0; k + 1 < breaks.size(); ++k) {
    if (!(breaks[k + 1] > breaks[k])) continue;
    const StripPiece piece{disks, breaks[k], breaks[k + 1], area_tolerance, moment_tolerance};
    total = combine(total, 1.0, piece.integrate(), 1.0);
  }
  return total;
}

gf::TemplateDef definition(std::string name, std::vector<gf::PebbleDef> pebbles,
                           std::string label = "") {
  gf::TemplateDef def;
  def.name = std::move(name);
  def.material = "wheat";
  def.pebbles = std::move(pebbles);
  def.label = std::move(label);
  return def;
}

}  // namespace

TEST_CASE("union of no disks is empty", "[templates]") {
  const UnionGeometry g = geometry_of({});
  CHECK(g.area == 0.0);
  CHECK(g.polar_moment == 0.0);
}

TEST_CASE("single disk: area pi r^2, centroid at its centre, polar moment pi r^4 / 2",
          "[templates]") {
  // 1e-14 relative: one circle, a handful of roundings.
  const double r = 2.5 * mm;
  const UnionGeometry g = geometry_of({{0.4 * mm, -1.1 * mm, r}});
  CHECK(g.area == near(pi * r * r, 1e-14));
  CHECK(g.centroid_x == near(0.4 * mm, 1e-14));
  CHECK(g.centroid_y == near(-1.1 * mm, 1e-14));
  CHECK(g.polar_moment == near(pi * r * r * r * r / 2.0, 1e-14));
}

TEST_CASE("two disjoint disks: sum of areas, weighted centroid, parallel axis", "[templates]") {
  // Disks (0, 0, 1 mm) and (5 mm, 0, 2 mm): A = pi (1 + 4) mm^2 = 5 pi mm^2, centroid
  // x = 4 pi * 5 / (5 pi) = 4 mm. Polar: pi/2 (1 + 16) mm^4 + pi * 1 * 4^2 + 4 pi * 1^2
  // = 8.5 pi + 16 pi + 4 pi = 28.5 pi mm^4. Rotated by atan2(3, 4): centre 2 at (4, 3) mm, so
  // the centroid is at (3.2, 2.4) mm and the moments are unchanged.
  const double mm4 = mm * mm * mm * mm;
  const UnionGeometry g = geometry_of({{0.0, 0.0, 1.0 * mm}, {4.0 * mm, 3.0 * mm, 2.0 * mm}});
  CHECK(g.area == near(5.0 * pi * mm * mm));
  CHECK(g.centroid_x == near(3.2 * mm));
  CHECK(g.centroid_y == near(2.4 * mm));
  CHECK(g.polar_moment == near(28.5 * pi * mm4));

  SECTION("externally tangent: the touching point changes nothing") {
    // Centres 3 mm apart with radii 1 and 2 mm; same arithmetic with 3 for 5: centroid
    // x = 4 * 3 / 5 = 2.4 mm, polar = 8.5 pi + pi * 2.4^2 + 4 pi * 0.6^2 = 15.7 pi mm^4.
    const UnionGeometry t = geometry_of({{0.0, 0.0, 1.0 * mm}, {3.0 * mm, 0.0, 2.0 * mm}});
    CHECK(t.area == near(5.0 * pi * mm * mm));
    CHECK(t.centroid_x == near(2.4 * mm));
    CHECK(t.polar_moment == near(15.7 * pi * mm4));
  }
}

TEST_CASE("a disk inside another adds nothing", "[templates]") {
  const double big = 3.0 * mm;
  const double area = pi * big * big, polar = pi * big * big * big * big / 2.0;
  SECTION("strictly inside") {
    const UnionGeometry g = geometry_of({{0.5 * mm, 0.2 * mm, 1.0 * mm}, {0.0, 0.0, big}});
    CHECK(g.area == near(area));
    CHECK(g.centroid_x == Approx(0.0).margin(1e-15 * mm));
    CHECK(g.centroid_y == Approx(0.0).margin(1e-15 * mm));
    CHECK(g.polar_moment == near(polar));
  }
  SECTION("touching from inside (centre 2 mm off, radius 1 mm)") {
    const UnionGeometry g = geometry_of({{0.0, 0.0, big}, {2.0 * mm, 0.0, 1.0 * mm}});
    CHECK(g.area == near(area));
    CHECK(g.polar_moment == near(polar));
  }
  SECTION("covered by two others but by neither alone") {
    // Disks (+-1 mm, 0, 2 mm) cover the disk (0, 0, 1.5 mm): a point at angle t of its rim is
    // 3.25 + 3 cos t mm^2 (squared) from (-1, 0), <= 4 when cos t <= 0.25, and 3.25 - 3 cos t
    // from (1, 0), <= 4 when cos t >= -0.25: one of the two always holds. So the union is the
    // two big disks: 2 * 4 pi mm^2 minus their lens (d = 2 mm).
    const std::vector<Disk> disks{
        {-1.0 * mm, 0.0, 2.0 * mm}, {0.0, 0.0, 1.5 * mm}, {1.0 * mm, 0.0, 2.0 * mm}};
    const AxisMoments pair = disk_moments(2.0 * mm, -1.0 * mm) + disk_moments(2.0 * mm, 1.0 * mm) -
                             mirrored_to(lens_moments(2.0 * mm, 2.0 * mm, 2.0 * mm), 1.0 * mm);
    const UnionGeometry g = gf::union_of_disks(disks);
    CHECK(g.area == near(pair.area));
    CHECK(g.polar_moment == near(polar_about_centroid(pair)));
  }
}

TEST_CASE("identical coincident disks count once", "[templates]") {
  const double r = 1.5 * mm;
  const Disk disk{1.0 * mm, 2.0 * mm, r};
  for (std::size_t copies : {2, 3}) {
    const UnionGeometry g = geometry_of(std::vector<Disk>(copies, disk));
    CHECK(g.area == near(pi * r * r, 1e-14));
    CHECK(g.centroid_x == near(1.0 * mm, 1e-14));
    CHECK(g.centroid_y == near(2.0 * mm, 1e-14));
    CHECK(g.polar_moment == near(pi * r * r * r * r / 2.0, 1e-14));
  }
}

TEST_CASE("two equal overlapping disks: 2 pi r^2 minus the lens", "[templates]") {
  // lens = 2 r^2 acos(d / 2r) - (d/2) sqrt(4 r^2 - d^2). r = 2 mm, d = 1.5 mm:
  // 8 acos(0.375) - 0.75 sqrt(13.75) = 8 * 1.186399552 - 0.75 * 3.708099244 = 6.710122
  // mm^2, union 25.132741 - 6.710122 = 18.422619 mm^2.
  const double r = 2.0 * mm, d = 1.5 * mm;
  const double lens =
      2.0 * r * r * std::acos(d / (2.0 * r)) - 0.5 * d * std::sqrt(4 * r * r - d * d);
  const double area = 2.0 * pi * r * r - lens;
  CHECK(area == near(18.422619e-6, 1e-6));  // the hand arithmetic above, to its 8 digits

  // Put the pair along 30 degrees from (1, -2) mm: the centroid is the midpoint.
  const double c = std::cos(pi / 6.0), s = std::sin(pi / 6.0);
  const double x0 = 1.0 * mm, y0 = -2.0 * mm;
  const UnionGeometry g = geometry_of({{x0, y0, r}, {x0 + d * c, y0 + d * s, r}});
  CHECK(g.area == near(area));
  CHECK(g.centroid_x == near(x0 + 0.5 * d * c));
  CHECK(g.centroid_y == near(y0 + 0.5 * d * s));

  // Polar moment from the segments: two disks minus the lens, about the midpoint.
  const AxisMoments union_moments =
      disk_moments(r, 0.0) + disk_moments(r, d) - lens_moments(r, r, d);
  CHECK(lens_moments(r, r, d).area == near(lens));  // segment formulas agree with the lens formula
  CHECK(g.polar_moment == near(polar_about_centroid(union_moments)));
}

TEST_CASE("two unequal overlapping disks, the small centre inside the big disk", "[templates]") {
  // r1 = 2 mm, r2 = 1 mm, d = 1.6 mm: chord at a = (2.56 + 4 - 1) / 3.2 = 1.7375 mm, so the small
  // circle's segment has c = d - a = -0.1375 mm < 0 (more than half of it is in the lens).
  const double r1 = 2.0 * mm, r2 = 1.0 * mm, d = 1.6 * mm;
  const AxisMoments expected =
      disk_moments(r1, 0.0) + disk_moments(r2, d) - lens_moments(r1, r2, d);
  const UnionGeometry g = geometry_of({{0.0, 0.0, r1}, {0.0, d, r2}});  // along y this time
  CHECK(g.area == near(expected.area));
  CHECK(g.centroid_x == Approx(0.0).margin(1e-15 * mm));
  CHECK(g.centroid_y == near(expected.first_x / expected.area));
  CHECK(g.polar_moment == near(polar_about_centroid(expected)));
}

TEST_CASE("three collinear 2 mm disks at 1 mm spacing", "[templates]") {
  // Disks A (-1), B (0), C (1) mm, r = 2 mm. A and C meet inside B: a point within 2 mm of both
  // has |p|^2 = (|p-a|^2 + |p-c|^2)/2 - 1 <= 3 mm^2 < 4 mm^2 (parallelogram law). So the triple
  // overlap equals A ∩ C and inclusion-exclusion leaves
  //   union = 3 pi r^2 - |A ∩ B| - |B ∩ C| = 12 pi - 2 lens(d = 1)
  //   lens(1) = 8 acos(1/4) - 0.5 sqrt(15) = 10.544928573 - 1.936491673 = 8.608436900 mm^2
  //   union = 37.699111843 - 17.216873801 = 20.482238042 mm^2.
  // Same for every moment: int f over A + B + C minus int f over A ∩ B and B ∩ C.
  const double r = 2.0 * mm;
  const AxisMoments lens_bc = lens_moments(r, r, 1.0 * mm);
  const AxisMoments lens_ab = mirrored_to(lens_bc, 0.0);  // x -> -x
  const AxisMoments expected = disk_moments(r, -1.0 * mm) + disk_moments(r, 0.0) +
                               disk_moments(r, 1.0 * mm) - lens_ab - lens_bc;
  CHECK(expected.area == near(20.482238042e-6, 1e-9));  // the hand arithmetic, to its 11 digits

  const UnionGeometry g = geometry_of({{-1.0 * mm, 0.0, r}, {0.0, 0.0, r}, {1.0 * mm, 0.0, r}});
  CHECK(g.area == near(expected.area));
  CHECK(g.centroid_x == Approx(0.0).margin(1e-15 * mm));
  CHECK(g.polar_moment == near(polar_about_centroid(expected)));
  // The physics notes quote 20.47 mm^2 (pebble sum 37.70 mm^2): 0.06 % below the exact value,
  // consistent with a rounded or numerical figure; 0.1 % tolerance.
  CHECK(g.area == near(20.47e-6, 1e-3));
  CHECK(3.0 * pi * r * r == near(37.70e-6, 1e-4));
}

TEST_CASE("the paper's wheat grain: 6 x 4 mm, area close to 18.84 mm^2", "[templates]") {
  // Big pebble B (0, 2 mm), small S+ and S- (+-1.28 mm, 1.72 mm). Extent: 1.28 + 1.72 = 3 mm
  // each side (length 6 mm); the small pebbles reach only |y| = 1.72 mm, so the width is B's
  // 4 mm. S+ and S- overlap each other (2.56 < 3.44 mm), but only inside B: a point within
  // 1.72 mm of both has |p|^2 = (|p-s+|^2 + |p-s-|^2)/2 - 1.28^2 <= 1.72^2 - 1.28^2 = 1.32 mm^2
  // < 4 mm^2. So union = B + (S+ minus lens(B, S+)) + (S- likewise):
  //   lens(2, 1.72, 1.28): chord at a = (1.6384 + 4 - 2.9584) / 2.56 = 1.046875 mm,
  //   segment of B beyond a: theta1 = acos(0.5234375) = 1.019916; segment of S beyond
  //   1.28 - a = 0.233125: theta2 = acos(0.233125 / 1.72) = acos(0.135538) = 1.434840;
  //   lens = 4 theta1 + 2.9584 theta2 - sqrt(2.44 * 1.56 * 1 * 5) / 2
  //        = 4.079664 + 4.244831 - 2.181284 = 6.143211 mm^2,
  //   cap = 2.9584 pi - 6.143211 = 9.294088 - 6.143211 = 3.150877 mm^2,
  //   union = 4 pi + 2 * 3.150877 = 12.566371 + 6.301753 = 18.868124 mm^2.
  const double big = 2.0 * mm, small = 1.72 * mm, offset = 1.28 * mm;
  const AxisMoments lens = lens_moments(big, small, offset);
  const AxisMoments cap_right = disk_moments(small, offset) - lens;
  const AxisMoments cap_left = mirrored_to(cap_right, 0.0);
  const AxisMoments expected = disk_moments(big, 0.0) + cap_right + cap_left;

  // The lens area by the textbook formula, as a check of the segment helper.
  const double d = offset;
  const double lens_area =
      big * big * std::acos((d * d + big * big - small * small) / (2 * d * big)) +
      small * small * std::acos((d * d + small * small - big * big) / (2 * d * small)) -
      0.5 *
          std::sqrt((-d + big + small) * (d + big - small) * (d - big + small) * (d + big + small));
  CHECK(lens.area == near(lens_area));
  CHECK(expected.area == near(18.868124e-6, 1e-6));  // the hand arithmetic above, to 8 digits

  const UnionGeometry g = geometry_of(wheat_grain());
  CHECK(g.area == near(expected.area));
  CHECK(g.centroid_x == Approx(0.0).margin(1e-15 * mm));
  CHECK(g.centroid_y == Approx(0.0).margin(1e-15 * mm));
  CHECK(g.polar_moment == near(expected.second_xx + expected.second_yy));

  // Paper: 18.84 mm^2. The exact union, 18.8681 mm^2, is 0.15 % above it (the paper's figure is
  // presumably from a coarser calculation); 1 % tolerance.
  CHECK(g.area == near(18.84e-6, 1e-2));
}

TEST_CASE("polar moment against numerical quadrature", "[templates]") {
  SECTION("asymmetric clump vs adaptive strips") {
    // The strip sums are exact in y; adaptive Simpson in x is asked for 1e-14 relative per unit
    // of the mapped variable, and agrees with the code to ~1e-14 here. 1e-11 relative leaves
    // room for that and is still far below what any wrong arc would change (~1e-3).
    const std::vector<Disk> disks = lumpy_clump();
    const Moments m = strip_moments(disks);
    const double cx = m.first_x / m.area, cy = m.first_y / m.area;
    const double polar = m.second_xx + m.second_yy - m.area * (cx * cx + cy * cy);
    const UnionGeometry g = gf::union_of_disks(disks);
    CHECK(g.area == near(m.area, 1e-11));
    CHECK(g.centroid_x == near(cx, 1e-11));
    CHECK(g.centroid_y == near(cy, 1e-11));
    CHECK(g.polar_moment == near(polar, 1e-11));
  }
  SECTION("thirty random disks (fixed seed) vs adaptive strips") {
    // Many arcs, triple points, contained and disjoint disks together. Same tolerance.
    std::uint64_t state = 0x9e3779b97f4a7c15ULL;
    auto uniform = [&state]() {  // splitmix64, reproducible everywhere
      state += 0x9e3779b97f4a7c15ULL;
      std::uint64_t z = state;
      z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
      z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
      z ^= z >> 31;
      return static_cast<double>(z >> 11) * 0x1.0p-53;
    };
    std::vector<Disk> disks;
    for (int k = 0; k < 30; ++k)
      disks.push_back({10.0 * mm * uniform(), 10.0 * mm * uniform(), mm * (0.3 + 2.0 * uniform())});
    const Moments m = strip_moments(disks);
    const double cx = m.first_x / m.area, cy = m.first_y / m.area;
    const double polar = m.second_xx + m.second_yy - m.area * (cx * cx + cy * cy);
    const UnionGeometry g = gf::union_of_disks(disks);
    CHECK(g.area == near(m.area, 1e-11));
    CHECK(g.centroid_x == near(cx, 1e-11));
    CHECK(g.centroid_y == near(cy, 1e-11));
    CHECK(g.polar_moment == near(polar, 1e-11));
  }
  SECTION("covered intervals on both sides of the +-180 degree direction vs adaptive strips") {
    // Seen from the 1 mm disk, the 1.6 mm disk lies 0.8 mm off at -179 degrees and covers
    // acos((1 + 0.64 - 2.56) / 1.6) = 125.1 degrees either side of it; the 1 mm disk 1.95 mm off
    // at +179 degrees covers acos((1 + 3.8025 - 1) / 3.9) = 12.8 degrees either side and pokes
    // out of the first (1.151 + 1 > 1.6 mm). The intervals' starts, -304.1 and 166.2 degrees
    // before wrapping into [0, 360), are more than a turn apart. Same tolerance.
    const double a = pi / 180.0;
    const std::vector<Disk> disks{{0.0, 0.0, 1.0 * mm},
                                  {-0.8 * mm * std::cos(a), -0.8 * mm * std::sin(a), 1.6 * mm},
                                  {-1.95 * mm * std::cos(a), 1.95 * mm * std::sin(a), 1.0 * mm}};
    const Moments m = strip_moments(disks);
    const double cx = m.first_x / m.area, cy = m.first_y / m.area;
    const double polar = m.second_xx + m.second_yy - m.area * (cx * cx + cy * cy);
    const UnionGeometry g = gf::union_of_disks(disks);
    CHECK(g.area == near(m.area, 1e-11));
    CHECK(g.centroid_x == near(cx, 1e-11));
    CHECK(g.centroid_y == near(cy, 1e-11));
    CHECK(g.polar_moment == near(polar, 1e-11));
  }
  SECTION("wheat grain vs a 4000 x 4000 midpoint grid") {
    // Loose cross-check by brute force over the 6 x 4 mm box. The grid misclassifies cells cut by
    // the boundary; the errors largely cancel, leaving ~1e-6 relative; 1e-4 tolerance.
    const std::vector<Disk> disks = wheat_grain();
    const int cells = 4000;
    const double x0 = -3.0 * mm, y0 = -2.0 * mm, dx = 6.0 * mm / cells, dy = 4.0 * mm / cells;
    double count = 0.0, second = 0.0;
    for (int i = 0; i < cells; ++i) {
      const double x = x0 + (i + 0.5) * dx;
      for (int j = 0; j < cells; ++j) {
        const double y = y0 + (j + 0.5) * dy;
        bool inside = false;
        for (const Disk& d : disks)
          inside = inside || (x - d.x) * (x - d.x) + (y - d.y) * (y - d.y) < d.radius * d.radius;
        if (inside) {
          count += 1.0;
          second += x * x + y * y;  // the centroid is at the origin by symmetry
        }
      }
    }
    const UnionGeometry g = gf::union_of_disks(disks);
    CHECK(g.area == near(count * dx * dy, 1e-4));
    CHECK(g.polar_moment == near(second * dx * dy, 1e-4));
  }
}

TEST_CASE("rotation and translation leave area and polar moment unchanged", "[templates]") {
  const std::vector<Disk> disks = lumpy_clump();
  const UnionGeometry original = gf::union_of_disks(disks);
  SECTION("rotated by 37 degrees about the origin") {
    // Rotating the centres rounds them by ~1e-16 relative; 1e-12 covers that.
    const double angle = 37.0 * pi / 180.0, c = std::cos(angle), s = std::sin(angle);
    std::vector<Disk> rotated;
    for (const Disk& d : disks)
      rotated.push_back({c * d.x - s * d.y, s * d.x + c * d.y, d.radius});
    const UnionGeometry g = gf::union_of_disks(rotated);
    CHECK(g.area == near(original.area));
    CHECK(g.polar_moment == near(original.polar_moment));
    CHECK(g.centroid_x == near(c * original.centroid_x - s * original.centroid_y));
    CHECK(g.centroid_y == near(s * original.centroid_x + c * original.centroid_y));
  }
  SECTION("moved to (0.7, -0.7) m") {
    // Centres near 1 m carry ~1e-16 m of rounding, 1e-13 of these mm sizes: 1e-11 tolerance.
    std::vector<Disk> moved;
    for (const Disk& d : disks)
      moved.push_back({d.x + 0.7, d.y - 0.7, d.radius});
    const UnionGeometry g = gf::union_of_disks(moved);
    CHECK(g.area == near(original.area, 1e-11));
    CHECK(g.polar_moment == near(original.polar_moment, 1e-11));
    CHECK(g.centroid_x - 0.7 == Approx(original.centroid_x).margin(1e-14));
    CHECK(g.centroid_y + 0.7 == Approx(original.centroid_y).margin(1e-14));
  }
}

TEST_CASE("make_template: a single disk", "[templates]") {
  // r = 2.5 mm, density 1000 kg/m^3, unit thickness: m = 1000 pi 0.0025^2 = 1.963495e-2 kg,
  // I = m r^2 / 2 = 6.135923e-8 kg m^2. 1e-14 relative: a few roundings.
  const double r = 2.5 * mm;
  const gf::Template t = gf::make_template(definition("pea", {{0.01, -0.02, r}}), 3, 1000.0);
  CHECK(t.name == "pea");
  CHECK(t.label == "disk");
  CHECK(t.kind == gf::BodyKind::disk);
  CHECK(t.material == 3);
  REQUIRE(t.pebble_count() == 1);
  CHECK(t.offset_x[0] == Approx(0.0).margin(1e-18));
  CHECK(t.offset_y[0] == Approx(0.0).margin(1e-18));
  CHECK(t.radius[0] == r);
  CHECK(t.area == near(pi * r * r, 1e-14));
  CHECK(t.mass == near(1000.0 * pi * 0.0025 * 0.0025, 1e-14));
  CHECK(t.mass == near(1.963495e-2, 1e-6));  // the rounded hand value
  CHECK(t.inertia == near(t.mass * r * r / 2.0, 1e-14));
  CHECK(t.inertia == near(6.135923e-8, 1e-6));
  CHECK(t.bounding_radius == near(r, 1e-14));
  CHECK(t.min_radius == r);
  CHECK(t.max_radius == r);
}

TEST_CASE("make_template: a clump is re-centred on its union centroid", "[templates]") {
  // Two overlapping unequal pebbles (2 mm and 1 mm, centres 1.6 mm apart along 30 degrees from
  // (4, 5) mm). Their union centroid lies on the line of centres at
  // t = first_x / area of the two-disk closed form (segments), so the offsets are known exactly.
  const double r1 = 2.0 * mm, r2 = 1.0 * mm, d = 1.6 * mm;
  const AxisMoments union_moments =
      disk_moments(r1, 0.0) + disk_moments(r2, d) - lens_moments(r1, r2, d);
  const double along = union_moments.first_x / union_moments.area;  // from pebble 1
  const double c = std::cos(pi / 6.0), s = std::sin(pi / 6.0);
  const double x1 = 4.0 * mm, y1 = 5.0 * mm;
  const double density = 1350.0;
  const gf::Template t = gf::make_template(
      definition("bean", {{x1, y1, r1}, {x1 + d * c, y1 + d * s, r2}}, "pod"), 1, density);
  CHECK(t.kind == gf::BodyKind::clump);
  CHECK(t.label == "pod");
  REQUIRE(t.pebble_count() == 2);
  // Offsets: pebble 1 at -along, pebble 2 at d - along on the 30-degree line. 1e-12 of the size.
  const double margin = 1e-12 * mm;
  CHECK(t.offset_x[0] == Approx(-along * c).margin(margin));
  CHECK(t.offset_y[0] == Approx(-along * s).margin(margin));
  CHECK(t.offset_x[1] == Approx((d - along) * c).margin(margin));
  CHECK(t.offset_y[1] == Approx((d - along) * s).margin(margin));
  // Area-weighted: the union of the offsets has its centroid at the origin.
  std::vector<Disk> offsets;
  for (std::size_t k = 0; k < 2; ++k)
    offsets.push_back({t.offset_x[k], t.offset_y[k], t.radius[k]});
  const UnionGeometry recentred = gf::union_of_disks(offsets);
  CHECK(recentred.centroid_x == Approx(0.0).margin(margin));
  CHECK(recentred.centroid_y == Approx(0.0).margin(margin));

  CHECK(t.area == near(union_moments.area));
  CHECK(t.mass == near(density * union_moments.area));
  CHECK(t.inertia == near(density * polar_about_centroid(union_moments)));
  CHECK(t.bounding_radius == near(std::max(along + r1, d - along + r2)));
  CHECK(t.min_radius == r2);
  CHECK(t.max_radius == r1);
}

TEST_CASE("make_template: the wheat grain", "[templates]") {
  std::vector<gf::PebbleDef> pebbles;
  for (const Disk& d : wheat_grain())
    pebbles.push_back({d.x, d.y, d.radius});
  const gf::Template t = gf::make_template(definition("wheat", pebbles), 0, 1000.0);
  CHECK(t.label == "grain");
  CHECK(t.kind == gf::BodyKind::clump);
  CHECK(t.bounding_radius == near(3.0 * mm));  // half of the 6 mm length
  CHECK(t.min_radius == 1.72 * mm);
  CHECK(t.max_radius == 2.0 * mm);
  CHECK(t.mass == near(1000.0 * gf::union_of_disks(wheat_grain()).area, 1e-15));
}

TEST_CASE("make_template: connectivity", "[templates]") {
  SECTION("touching pebbles are connected") {
    // 1 mm pebbles at x = 0 and 2 mm: touching exactly; area 2 pi mm^2.
    const gf::Template t = gf::make_template(
        definition("dumbbell", {{0.0, 0.0, 1.0 * mm}, {2.0 * mm, 0.0, 1.0 * mm}}), 0, 1000.0);
    CHECK(t.area == near(2.0 * pi * mm * mm));
  }
  SECTION("a chain is connected though its ends are apart") {
    CHECK_NOTHROW(gf::make_template(
        definition("chain",
                   {{0.0, 0.0, 1.0 * mm}, {3.0 * mm, 0.0, 1.0 * mm}, {1.5 * mm, 0.0, 1.0 * mm}}),
        0, 1000.0));
  }
  SECTION("two separate pieces are refused") {
    // Pairs {0, 1} and {2, 3} each overlap, but the pairs are 5 mm apart.
    CHECK_THROWS_AS(gf::make_template(definition("broken", {{0.0, 0.0, 1.0 * mm},
                                                            {1.0 * mm, 0.0, 1.0 * mm},
                                                            {7.0 * mm, 0.0, 1.0 * mm},
                                                            {8.0 * mm, 0.0, 1.0 * mm}}),
                                      0, 1000.0),
                    std::invalid_argument);
    CHECK_THROWS_WITH(
        gf::make_template(definition("apart", {{0.0, 0.0, 1.0 * mm}, {2.001 * mm, 0.0, 1.0 * mm}}),
                          0, 1000.0),
        Catch::Contains("apart") && Catch::Contains("connected"));
  }
}

TEST_CASE("make_template: invalid pebbles", "[templates]") {
  using gf::make_template;
  CHECK_THROWS_WITH(make_template(definition("nothing", {}), 0, 1000.0),
                    Catch::Contains("nothing") && Catch::Contains("no pebbles"));
  CHECK_THROWS_WITH(
      make_template(definition("flat", {{0.0, 0.0, 1.0 * mm}, {0.5 * mm, 0.0, 0.0}}), 0, 1000.0),
      Catch::Contains("flat") && Catch::Contains("radius"));
  CHECK_THROWS_AS(make_template(definition("negative", {{0.0, 0.0, -1.0 * mm}}), 0, 1000.0),
                  std::invalid_argument);
  CHECK_THROWS_AS(make_template(definition("nan", {{0.0, 0.0, std::nan("")}}), 0, 1000.0),
                  std::invalid_argument);
  CHECK_THROWS_AS(make_template(definition("inf", {{0.0, 0.0, HUGE_VAL}}), 0, 1000.0),
                  std::invalid_argument);
  CHECK_THROWS_AS(make_template(definition("lost", {{std::nan(""), 0.0, 1.0 * mm}}), 0, 1000.0),
                  std::invalid_argument);
}
