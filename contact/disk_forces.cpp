#include "contact/disk_forces.h"

#include <algorithm>
#include <cmath>
#include <cstdint>

#include "contact/linear.h"
#include "engine/world.h"

namespace gf {

namespace {

// Columns the kernel reads and writes; restrict: no two alias, which lets the loop vectorize.
struct DiskColumns {
  const std::uint32_t* __restrict disk_a;
  const std::uint32_t* __restrict disk_b;
  const std::uint32_t* __restrict params;
  const double* __restrict x;
  const double* __restrict y;
  const double* __restrict radius;
  const double* __restrict vx;
  const double* __restrict vy;
  const double* __restrict omega;
  const double* __restrict inv_mass;
  const PairParams* __restrict pair_params;
  double* __restrict shear;
  double* __restrict normal_force;
  std::uint8_t* __restrict sliding;
  ContactResult* __restrict result;
};

// One pair k. OneMaterial: every pair has the parameters first (one material in the scene),
// read once instead of per pair.
template <bool Viscous, bool OneMaterial>
inline __attribute__((always_inline)) std::int32_t disk_pair(const DiskColumns& c,
                                                             const PairParams& first, double dt,
                                                             std::ptrdiff_t k) {
  const std::uint32_t a = c.disk_a[k], b = c.disk_b[k];
  const PairParams& p = OneMaterial ? first : c.pair_params[c.params[k]];
  const double dx = c.x[b] - c.x[a], dy = c.y[b] - c.y[a];
  const double radius_a = c.radius[a], radius_b = c.radius[b];
  const double radius_sum = radius_a + radius_b;
  const double distance2 = dx * dx + dy * dy;
  const bool touching = distance2 < radius_sum * radius_sum;
  const double distance = std::sqrt(distance2);
  // Coincident centres have no direction; any unit normal keeps the force finite.
  const bool has_direction = distance > 0.0;
  const double nx = has_direction ? dx / distance : 1.0;
  const double ny = has_direction ? dy / distance : 0.0;
  const double overlap = radius_sum - distance;
  const double lever_a = radius_a - 0.5 * overlap, lever_b = radius_b - 0.5 * overlap;
  const double dvx = c.vx[a] - c.vx[b], dvy = c.vy[a] - c.vy[b];
  const double approach_speed = dvx * nx + dvy * ny;
  const double tangential_speed = dvy * nx - dvx * ny + c.omega[a] * lever_a + c.omega[b] * lever_b;
  double effective_mass = 0.0;
  if constexpr (Viscous) effective_mass = 1.0 / (c.inv_mass[a] + c.inv_mass[b]);
  const contact::LinearContactForce law = contact::linear_contact<Viscous>(
      p, overlap, approach_speed, tangential_speed, c.shear[k], dt, effective_mass);
  const double normal = law.normal, applied = law.shear;
  // Force on a: pushed back along -n, shear along t = (-ny, nx); b gets the opposite. Apart
  // pairs drop their history and give nothing.
  c.shear[k] = touching ? law.shear_spring : 0.0;
  c.normal_force[k] = touching ? normal : 0.0;
  ContactResult& r = c.result[k];
  r.force_x = touching ? -normal * nx - applied * ny : 0.0;
  r.force_y = touching ? -normal * ny + applied * nx : 0.0;
  r.torque[0] = touching ? lever_a * applied : 0.0;
  r.torque[1] = touching ? lever_b * applied : 0.0;
  return touching && law.sliding ? 1 : 0;  // the sliding flag, stored by the caller
}

template <bool Viscous, bool OneMaterial>
void disk_pairs(const DiskColumns& columns, const PairParams& common, double dt,
                std::ptrdiff_t begin, std::ptrdiff_t end) {
  // A local copy: the vectorizer needs the column pointers loop-invariant, and the stores could
  // alias the caller's struct.
  const DiskColumns c = columns;
  const PairParams first = common;
  // Chunks of pairs: a vector loop over the chunk, its sliding flags kept as 32-bit lanes on the
  // stack, then stored as bytes. With byte stores in the vector loop, it took 64 lanes and
  // spilled its registers.
  constexpr std::ptrdiff_t kChunk = 256;
  const std::ptrdiff_t chunks = (end - begin + kChunk - 1) / kChunk;
#pragma omp for schedule(static) nowait
  for (std::ptrdiff_t chunk = 0; chunk < chunks; ++chunk) {
    const std::ptrdiff_t first_pair = begin + chunk * kChunk;
    const std::ptrdiff_t count = std::min(kChunk, end - first_pair);
    std::int32_t sliding[kChunk];
#pragma omp simd
    for (std::ptrdiff_t i = 0; i < count; ++i)
      sliding[i] = disk_pair<Viscous, OneMaterial>(c, first, dt, first_pair + i);
    for (std::ptrdiff_t i = 0; i < count; ++i)
      c.sliding[first_pair + i] = static_cast<std::uint8_t>(sliding[i]);
  }
}

}  // namespace

void evaluate_disk_pairs(World& world, std::ptrdiff_t begin, std::ptrdiff_t end) {
  PairList& pl = world.pairs;
  const Bodies& bodies = world.bodies;
  const DiskColumns columns{pl.pebble_a.data(),
                            pl.pebble_b.data(),
                            pl.params.data(),
                            world.pebbles.x.data(),
                            world.pebbles.y.data(),
                            world.pebbles.radius.data(),
                            bodies.vx.data(),
                            bodies.vy.data(),
                            bodies.omega.data(),
                            bodies.inv_mass.data(),
                            world.materials.pairs.data(),
                            pl.shear.data(),
                            pl.normal_force.data(),
                            pl.sliding.data(),
                            pl.contact_result.data()};
  const double dt = world.settings.dt;
  // Every body of one material (every template's): every pair has that material's parameters.
  const std::uint16_t material = world.templates.empty() ? 0 : world.templates[0].material;
  const bool one_material =
      std::all_of(world.templates.begin(), world.templates.end(),
                  [material](const Template& t) { return t.material == material; });
  const PairParams& common = world.materials.pairs[world.materials.index(material, material)];
  if (world.settings.viscous)
    one_material ? disk_pairs<true, true>(columns, common, dt, begin, end)
                 : disk_pairs<true, false>(columns, common, dt, begin, end);
  else
    one_material ? disk_pairs<false, true>(columns, common, dt, begin, end)
                 : disk_pairs<false, false>(columns, common, dt, begin, end);
}

}  // namespace gf
