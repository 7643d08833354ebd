#include "contact/contact_view.h"

#include <algorithm>

namespace gf {

PebblePairView pebble_pair_view(World& world) {
  PairList& pl = world.pairs;
  const Bodies& bodies = world.bodies;
  const Pebbles& pebbles = world.pebbles;
  return {pl.pebble_a.data(),      pl.pebble_b.data(),     pl.body_a.data(),
          pl.body_b.data(),        pl.params.data(),       pebbles.x.data(),
          pebbles.y.data(),        pebbles.radius.data(),  bodies.x.data(),
          bodies.y.data(),         bodies.vx.data(),       bodies.vy.data(),
          bodies.omega.data(),     bodies.inv_mass.data(), world.materials.pairs.data(),
          pl.shear.data(),         pl.normal_force.data(), pl.sliding.data(),
          pl.contact_result.data()};
}

WallPairView wall_pair_view(World& world) {
  PairList& pl = world.pairs;
  const Walls& w = world.walls;
  return {pl.wall_pebble.data(),
          pl.wall_body.data(),
          pl.wall_index.data(),
          pl.wall_params.data(),
          w.x0.data(),
          w.y0.data(),
          w.x1.data(),
          w.y1.data(),
          w.vx.data(),
          w.vy.data(),
          w.omega.data(),
          w.pivot_x.data(),
          w.pivot_y.data(),
          w.cap_start.data(),
          w.cap_end.data(),
          world.materials.wall_pairs.data(),
          pl.wall_shear.data(),
          pl.wall_normal_force.data(),
          pl.wall_sliding.data(),
          pl.wall_force_x.data(),
          pl.wall_force_y.data(),
          pl.wall_point_x.data(),
          pl.wall_point_y.data(),
          pl.wall_contact_torque.data()};
}

PairKernelOptions pair_kernel_options(const World& world) {
  const std::uint16_t material = world.templates.empty() ? 0 : world.templates[0].material;
  PairKernelOptions options;
  options.viscous = world.settings.viscous;
  options.one_material =
      std::all_of(world.templates.begin(), world.templates.end(),
                  [material](const Template& t) { return t.material == material; });
  options.common = world.materials.pairs[world.materials.index(material, material)];
  options.disk = world.scene.uniform_disks;
  return options;
}

PebblePairView near_pebble_pair_view(World& world) {
  const PairList& pl = world.pairs;
  PebblePairView view = pebble_pair_view(world);
  view.pebble_a = pl.near_pebble_a.data();
  view.pebble_b = pl.near_pebble_b.data();
  view.body_a = pl.near_body_a.data();
  view.body_b = pl.near_body_b.data();
  view.params = pl.near_params.data();
  return view;
}

PebblePairView coarse_copy_pair_view(World& world) {
  PairList& pl = world.pairs;
  const RateClasses::CoarseMotion& m = world.rates.lists.coarse_motion;
  const RateClasses::CoarseCopy& copy = world.rates.scratch.coarse_copy;
  const std::size_t f = pl.fast_pair_begin;
  return {m.block_pebble_a.data(),
          m.block_pebble_b.data(),
          m.block_body_a.data(),
          m.block_body_b.data(),
          pl.params.data() + f,
          copy.pebble_x.data(),
          copy.pebble_y.data(),
          m.pebble_radius.data(),
          copy.x.data(),
          copy.y.data(),
          copy.vx.data(),
          copy.vy.data(),
          copy.omega.data(),
          m.inv_mass.data(),
          world.materials.pairs.data(),
          pl.shear.data() + f,
          pl.normal_force.data() + f,
          pl.sliding.data() + f,
          pl.contact_result.data() + f};
}

}  // namespace gf
