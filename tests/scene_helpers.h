// Small helpers for building test scenes programmatically (no case files).
//
// Conventions (as the engine): 2D, unit thickness, SI units. A disk of radius r and density rho
// has m = rho pi r^2 (1 m) and I = m r^2 / 2. Helpers here only assemble definitions and read
// state; they never compute an expected value from the engine.
#pragma once

#include <cmath>
#include <cstdint>
#include <cstring>
#include <numbers>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

#include <omp.h>

#include "core/defs.h"
#include "core/world.h"

namespace gf::test {

inline constexpr double pi = std::numbers::pi;

// Mass and moment of inertia of a disk (unit thickness).
inline double disk_mass(double density, double radius) {
  return density * pi * radius * radius;
}
inline double disk_inertia(double mass, double radius) {
  return 0.5 * mass * radius * radius;
}

inline MaterialDef material(std::string name, double density, double kn, double ks,
                            double friction = 0.0, double local_damping = 0.0) {
  MaterialDef m;
  m.name = std::move(name);
  m.density = density;
  m.normal_stiffness = kn;
  m.shear_stiffness = ks;
  m.friction = friction;
  m.local_damping = local_damping;
  return m;
}

inline TemplateDef disk_template(std::string name, std::string material_name, double radius,
                                 std::string label = "disk") {
  TemplateDef t;
  t.name = std::move(name);
  t.material = std::move(material_name);
  t.pebbles = {PebbleDef{0.0, 0.0, radius}};
  t.label = std::move(label);
  return t;
}

inline TemplateDef clump_template(std::string name, std::string material_name,
                                  std::vector<PebbleDef> pebbles, std::string label = "grain") {
  TemplateDef t;
  t.name = std::move(name);
  t.material = std::move(material_name);
  t.pebbles = std::move(pebbles);
  t.label = std::move(label);
  return t;
}

// Three collinear pebbles of radius r at spacing s (the paper's grain shape family).
inline TemplateDef three_pebble_clump(std::string name, std::string material_name, double r,
                                      double spacing) {
  return clump_template(
      std::move(name), std::move(material_name),
      {PebbleDef{-spacing, 0.0, r}, PebbleDef{0.0, 0.0, r}, PebbleDef{spacing, 0.0, r}});
}

inline WallDef wall(std::string name, std::string material_name, double x0, double y0, double x1,
                    double y1) {
  WallDef w;
  w.name = std::move(name);
  w.material = std::move(material_name);
  w.start = {x0, y0};
  w.end = {x1, y1};
  return w;
}

// Four walls around [xmin, xmax] x [ymin, ymax], in the order floor, right, top, left.
inline void add_box(WorldDef& def, const std::string& material_name, double xmin, double ymin,
                    double xmax, double ymax) {
  def.walls.push_back(wall("floor", material_name, xmin, ymin, xmax, ymin));
  def.walls.push_back(wall("right", material_name, xmax, ymin, xmax, ymax));
  def.walls.push_back(wall("top", material_name, xmax, ymax, xmin, ymax));
  def.walls.push_back(wall("left", material_name, xmin, ymax, xmin, ymin));
}

// A definition with one material, one disk template ("disk"), no walls, no gravity, contact-level
// stiffness (so kn, ks are exactly the contact values) and the given domain half-size.
inline WorldDef one_material_def(const MaterialDef& m, double disk_radius,
                                 double half_domain = 1.0) {
  WorldDef def;
  def.materials = {m};
  def.stiffness_combination = StiffnessCombination::contact;
  def.templates = {disk_template("disk", m.name, disk_radius)};
  def.gravity = {0.0, 0.0};
  def.domain_min = {-half_domain, -half_domain};
  def.domain_max = {half_domain, half_domain};
  // The verification tolerances were worked out at a quarter of the stable step (the engine's
  // default is 0.5, chosen for silo packs by the speed-against-error sweep).
  def.safety_factor = 0.25;
  return def;
}

// ----- Reading state
// ------------------------------------------------------------------------------

inline double kinetic_energy(const World& w) {
  double e = 0.0;
  for (std::size_t b = 0; b < w.bodies.size(); ++b)
    e += 0.5 * w.bodies.mass[b] *
             (w.bodies.vx[b] * w.bodies.vx[b] + w.bodies.vy[b] * w.bodies.vy[b]) +
         0.5 * w.bodies.inertia[b] * w.bodies.omega[b] * w.bodies.omega[b];
  return e;
}

// Overlap of two pebbles (positive when touching), from their current world positions.
inline double pebble_overlap(const World& w, std::size_t a, std::size_t b) {
  return w.pebbles.radius[a] + w.pebbles.radius[b] -
         std::hypot(w.pebbles.x[b] - w.pebbles.x[a], w.pebbles.y[b] - w.pebbles.y[a]);
}

// Overlap of a pebble with a wall segment (clamped to the segment), positive when touching.
inline double wall_overlap(const World& w, std::size_t p, std::size_t wall) {
  const double ax = w.walls.x0[wall], ay = w.walls.y0[wall];
  const double ex = w.walls.x1[wall] - ax, ey = w.walls.y1[wall] - ay;
  double t = ((w.pebbles.x[p] - ax) * ex + (w.pebbles.y[p] - ay) * ey) / (ex * ex + ey * ey);
  t = std::fmin(1.0, std::fmax(0.0, t));
  return w.pebbles.radius[p] -
         std::hypot(ax + t * ex - w.pebbles.x[p], ay + t * ey - w.pebbles.y[p]);
}

// Index k of the pebble pair (a, b) in the pair list (either order), or -1.
inline long find_pair(const World& w, std::uint32_t a, std::uint32_t b) {
  const std::uint32_t lo = a < b ? a : b, hi = a < b ? b : a;
  for (std::size_t k = 0; k < w.pairs.pair_count(); ++k)
    if (w.pairs.pebble_a[k] == lo && w.pairs.pebble_b[k] == hi) return static_cast<long>(k);
  return -1;
}

inline long find_wall_pair(const World& w, std::uint32_t pebble, std::uint16_t wall) {
  for (std::size_t k = 0; k < w.pairs.wall_pair_count(); ++k)
    if (w.pairs.wall_pebble[k] == pebble && w.pairs.wall_index[k] == wall)
      return static_cast<long>(k);
  return -1;
}

// Bit-pattern hash (FNV-1a over 64-bit words, then a final avalanche): equal iff (almost surely)
// every value is bit-identical.
struct BitHash {
  std::uint64_t h = 0xcbf29ce484222325ull;
  void add_word(std::uint64_t v) {
    for (int i = 0; i < 8; ++i) {
      h ^= (v >> (8 * i)) & 0xffu;
      h *= 0x100000001b3ull;
    }
  }
  void add(double d) {
    std::uint64_t bits;
    std::memcpy(&bits, &d, sizeof bits);
    add_word(bits);
  }
  template <class T>
  void add_all(const std::vector<T>& values) {
    add_word(values.size());
    for (const T& v : values) {
      if constexpr (std::is_floating_point_v<T>)
        add(static_cast<double>(v));
      else
        add_word(static_cast<std::uint64_t>(v));
    }
  }
  std::uint64_t value() const {
    std::uint64_t z = h + 0x9e3779b97f4a7c15ull;
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
    return z ^ (z >> 31);
  }
};

// Sets the OpenMP thread count for the life of the object and restores it afterwards. The physics
// tests run on one thread: results are bitwise independent of the thread count (checked by
// test_determinism.cpp), and on a loaded 2-core machine the per-step parallel overhead of
// small scenes dominates their run time.
class ScopedThreads {
 public:
  explicit ScopedThreads(int threads) : previous_(omp_get_max_threads()) {
    omp_set_num_threads(threads);
  }
  ~ScopedThreads() { omp_set_num_threads(previous_); }
  ScopedThreads(const ScopedThreads&) = delete;
  ScopedThreads& operator=(const ScopedThreads&) = delete;

 private:
  int previous_;
};

}  // namespace gf::test
