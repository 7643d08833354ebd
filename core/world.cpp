// Building the world and the structural changes between steps (insert, delete, re-sort).
// Everything here is serial and in index order: that is what keeps runs bit-identical at any
// thread count.
#include "core/world.h"

#include <fmt/format.h>
#include <algorithm>
#include <cmath>
#include <limits>

#include "core/pose.h"
#include "core/timestep.h"

namespace gf {

namespace {

constexpr double kEndpointTolerance = 1e-9;  // m: end points closer than this are shared

void resize_walls(Walls& w, std::size_t n) {
  for (auto* v :
       {&w.x0, &w.y0, &w.x1, &w.y1, &w.vx, &w.vy, &w.omega, &w.pivot_x, &w.pivot_y, &w.force_x,
        &w.force_y, &w.moment, &w.x0_at_build, &w.y0_at_build, &w.x1_at_build, &w.y1_at_build})
    v->assign(n, 0.0);
  w.material.assign(n, 0);
  w.motion.assign(n, 0);
  w.active.assign(n, 1);
  w.cap_start.assign(n, 1);
  w.cap_end.assign(n, 1);
  w.name.assign(n, {});
  w.group.assign(n, {});
}

// Applies a gather (new[k] = old[source[k]]) to one column, through a scratch copy.
template <class T>
void gather(std::vector<T>& column, std::span<const std::uint32_t> source) {
  std::vector<T> old = std::move(column);
  column.resize(source.size());
  for (std::size_t k = 0; k < source.size(); ++k)
    column[k] = old[source[k]];
}

template <class T, class... Rest>
void gather_all(std::span<const std::uint32_t> source, std::vector<T>& first, Rest&... rest) {
  gather(first, source);
  if constexpr (sizeof...(rest) > 0) gather_all(source, rest...);
}

// Carries the pair list over a change of pebble and body indices: old_to_new maps old dense
// pebble indices to new ones (UINT32_MAX for removed pebbles). Entries whose pebbles survive are
// kept with their history and last forces, so the list still describes the contacts (for
// measurements and output) until the next rebuild; the colours are stale until then.
void remap_history(World& world, std::span<const std::uint32_t> pebble_old_to_new) {
  PairList& pl = world.pairs;
  const Pebbles& p = world.pebbles;
  constexpr std::uint32_t kGone = UINT32_MAX;
  std::size_t kept = 0;
  for (std::size_t k = 0; k < pl.pair_count(); ++k) {
    const std::uint32_t a = pebble_old_to_new[pl.pebble_a[k]];
    const std::uint32_t b = pebble_old_to_new[pl.pebble_b[k]];
    if (a == kGone || b == kGone) continue;
    // Pairs are stored as (lower, higher) pebble index. Swapping the two flips both n and
    // t = rot90(n) and the side the force acts on, so the scalar shear is unchanged.
    pl.pebble_a[kept] = std::min(a, b);
    pl.pebble_b[kept] = std::max(a, b);
    pl.body_a[kept] = p.body[pl.pebble_a[kept]];
    pl.body_b[kept] = p.body[pl.pebble_b[kept]];
    pl.params[kept] = pl.params[k];
    pl.shear[kept] = pl.shear[k];
    pl.normal_force[kept] = pl.normal_force[k];
    pl.sliding[kept] = pl.sliding[k];
    ++kept;
  }
  pl.resize_pairs(kept);
  std::size_t kept_wall = 0;
  for (std::size_t k = 0; k < pl.wall_pair_count(); ++k) {
    const std::uint32_t a = pebble_old_to_new[pl.wall_pebble[k]];
    if (a == kGone) continue;
    pl.wall_pebble[kept_wall] = a;
    pl.wall_body[kept_wall] = p.body[a];
    pl.wall_index[kept_wall] = pl.wall_index[k];
    pl.wall_params[kept_wall] = pl.wall_params[k];
    pl.wall_shear[kept_wall] = pl.wall_shear[k];
    pl.wall_normal_force[kept_wall] = pl.wall_normal_force[k];
    pl.wall_sliding[kept_wall] = pl.wall_sliding[k];
    pl.wall_force_x[kept_wall] = pl.wall_force_x[k];
    pl.wall_force_y[kept_wall] = pl.wall_force_y[k];
    pl.wall_point_x[kept_wall] = pl.wall_point_x[k];
    pl.wall_point_y[kept_wall] = pl.wall_point_y[k];
    ++kept_wall;
  }
  pl.resize_wall_pairs(kept_wall);
  pl.pair_color_begin.clear();
  pl.wall_color_begin.clear();
  pl.color_count = 0;
  pl.body_start.clear();
  pl.body_entries.clear();
  world.list_state.accumulation_ready = false;
  // Removing or reordering bodies moves no pebble: every pair that can touch before the skin
  // runs out is still in the list, so only the colours need redoing, not the search.
  world.list_state.pairs_refresh_needed = true;
}

}  // namespace

int find_template(const World& world, const std::string& name) {
  for (std::size_t t = 0; t < world.templates.size(); ++t)
    if (world.templates[t].name == name) return static_cast<int>(t);
  return -1;
}

void configure_fast_levels(World& world, int inner_request) {
  RateClasses& rc = world.rates;
  const double dt = world.settings.dt, f = rc.config.fast_safety_factor;
  const std::size_t n = rc.config.template_fast.size();
  // The fast contact kinds within kFineRatio of the shortest limit need the inner sub-step; the
  // shortest of the others sets the coarse level.
  rc.config.fine_pair_kind.assign(n * n, 0);
  rc.config.fine_wall_kind.assign(n, 0);
  rc.config.coarse_critical_dt = std::numeric_limits<double>::infinity();
  rc.config.coarse_limit.clear();
  const double fine_bound = kFineRatio * rc.config.fast_critical_dt;
  for (std::size_t a = 0; a < n; ++a) {
    if (!rc.config.template_fast[a]) continue;
    for (std::size_t b = 0; b < n; ++b) {
      const double limit = rc.config.pair_kind_limit[a * n + b];
      if (limit < fine_bound) {
        rc.config.fine_pair_kind[a * n + b] = rc.config.fine_pair_kind[b * n + a] = 1;
      } else if (limit < rc.config.coarse_critical_dt) {
        rc.config.coarse_critical_dt = limit;
        rc.config.coarse_limit = fmt::format("{} - {} contact", world.templates[a].name,
                                             world.templates[b].name);  // the fast one first
      }
    }
    const double wall = rc.config.wall_kind_limit[a];
    if (wall < fine_bound) {
      rc.config.fine_wall_kind[a] = 1;
    } else if (wall < rc.config.coarse_critical_dt) {
      rc.config.coarse_critical_dt = wall;
      rc.config.coarse_limit = fmt::format("{} - wall contact", world.templates[a].name);
    }
  }
  if (inner_request > 1 && !std::isfinite(rc.config.coarse_critical_dt))
    throw DefinitionError("integration.inner_substeps",
                          fmt::format("every fast contact kind needs the shortest sub-step (the "
                                      "{}), so there is no coarse level to nest in; remove the key",
                                      rc.config.fast_limit));
  const bool nested = inner_request != 1 && std::isfinite(rc.config.coarse_critical_dt);
  const double level_limit = nested ? rc.config.coarse_critical_dt : rc.config.fast_critical_dt;
  const std::string& level_what = nested ? rc.config.coarse_limit : rc.config.fast_limit;
  rc.config.substeps = rc.config.requested_substeps > 0
                           ? rc.config.requested_substeps
                           : static_cast<int>(std::ceil(dt / (f * level_limit)));
  if (dt / rc.config.substeps > level_limit)
    throw DefinitionError(
        "integration.substeps",
        fmt::format("{} sub-steps of {:.4g} s make {:.4g} s, above the stable limit {:.4g} s of "
                    "the {}; use at least {}",
                    rc.config.substeps, dt, dt / rc.config.substeps, level_limit, level_what,
                    static_cast<int>(std::ceil(dt / level_limit))));
  rc.config.inner_substeps = 1;
  if (nested) {
    const double h = dt / rc.config.substeps;
    rc.config.inner_substeps =
        inner_request > 0 ? inner_request
                          : static_cast<int>(std::ceil(h / (f * rc.config.fast_critical_dt)));
    if (h / rc.config.inner_substeps > rc.config.fast_critical_dt)
      throw DefinitionError(
          "integration.inner_substeps",
          fmt::format("{} inner sub-steps of the {:.4g} s sub-step make {:.4g} s, above the "
                      "stable limit {:.4g} s of the {}; use at least {}",
                      rc.config.inner_substeps, h, h / rc.config.inner_substeps,
                      rc.config.fast_critical_dt, rc.config.fast_limit,
                      static_cast<int>(std::ceil(h / rc.config.fast_critical_dt))));
  }
}

World build_world(const WorldDef& def, std::span<const double> template_min_scale) {
  World world;
  world.materials = build_material_table(def);
  const auto material_index = [&](const std::string& name, const std::string& path) {
    const int m = world.materials.find(name);
    if (m < 0) throw DefinitionError(path, fmt::format("unknown material \"{}\"", name));
    return static_cast<std::uint16_t>(m);
  };

  for (std::size_t t = 0; t < def.templates.size(); ++t) {
    const TemplateDef& td = def.templates[t];
    const std::string path = "templates." + td.name;
    const std::uint16_t m = material_index(td.material, path + ".material");
    const double density = world.materials.materials[m].density;
    if (!(density > 0.0))
      throw DefinitionError("materials." + td.material + ".density",
                            "must be positive for a particle material");
    for (std::size_t k = 0; k < t; ++k)
      if (def.templates[k].name == td.name) throw DefinitionError(path, "defined twice");
    try {
      world.templates.push_back(make_template(td, m, density));
    } catch (const DefinitionError&) {
      throw;
    } catch (const std::invalid_argument& e) {
      throw DefinitionError(path, e.what());
    }
  }
  if (world.templates.empty()) throw DefinitionError("templates", "at least one is needed");

  Walls& walls = world.walls;
  resize_walls(walls, def.walls.size());
  std::vector<std::uint16_t> wall_materials;
  for (std::size_t w = 0; w < def.walls.size(); ++w) {
    const WallDef& wd = def.walls[w];
    const std::string path = fmt::format("walls[{}]", w);
    walls.material[w] = material_index(wd.material, path + ".material");
    if (std::find(wall_materials.begin(), wall_materials.end(), walls.material[w]) ==
        wall_materials.end())
      wall_materials.push_back(walls.material[w]);
    walls.x0[w] = wd.start[0];
    walls.y0[w] = wd.start[1];
    walls.x1[w] = wd.end[0];
    walls.y1[w] = wd.end[1];
    if (std::hypot(wd.end[0] - wd.start[0], wd.end[1] - wd.start[1]) < kEndpointTolerance)
      throw DefinitionError(path, "has zero length");
    walls.motion[w] = static_cast<std::uint8_t>(wd.motion);
    if (wd.motion != WallMotion::fixed) {
      walls.vx[w] = wd.velocity[0];
      walls.vy[w] = wd.velocity[1];
    }
    if (wd.motion == WallMotion::rotate) walls.omega[w] = wd.angular_velocity;
    walls.pivot_x[w] = wd.pivot[0];
    walls.pivot_y[w] = wd.pivot[1];
    walls.name[w] = wd.name;
    walls.group[w] = wd.group;
  }
  update_wall_caps(walls);

  // Under contact-level stiffness, every pair that can meet needs its values.
  const std::size_t material_count = world.materials.count();
  auto require_pair = [&](const PairParams& p, std::size_t a, std::size_t b) {
    if (p.normal_stiffness < 0.0 || p.shear_stiffness < 0.0)
      throw DefinitionError(
          "contact.pairs",
          fmt::format("stiffness_combination is \"contact\" but the pair {} / {} has no kn and ks",
                      world.materials.materials[a].name, world.materials.materials[b].name));
  };
  for (const Template& ta : world.templates) {
    for (const Template& tb : world.templates)
      require_pair(world.materials.pairs[ta.material * material_count + tb.material], ta.material,
                   tb.material);
    for (std::uint16_t wm : wall_materials)
      require_pair(world.materials.wall_pairs[ta.material * material_count + wm], ta.material, wm);
  }

  WorldSettings& s = world.settings;
  s.gravity = {def.gravity[0], def.gravity[1]};
  s.damping_mode = def.damping_mode;
  s.damp_gravity = def.damp_gravity;
  s.viscous =
      def.viscous.enabled && (def.viscous.normal_ratio > 0.0 || def.viscous.shear_ratio > 0.0);
  s.domain_min = {def.domain_min[0], def.domain_min[1]};
  s.domain_max = {def.domain_max[0], def.domain_max[1]};
  if (!(s.domain_max.x() > s.domain_min.x() && s.domain_max.y() > s.domain_min.y()))
    throw DefinitionError("domain", "max must exceed min in x and y");
  s.sort_interval = def.sort_interval;
  s.adaptive_skin_steps = def.adaptive_skin_steps;
  s.force_strategy = def.force_strategy;

  world.scene.max_pebble_radius = 0.0;
  world.scene.min_pebble_radius = std::numeric_limits<double>::infinity();
  bool clump_templates = false;
  for (std::size_t t = 0; t < world.templates.size(); ++t) {
    const double lo = t < template_min_scale.size() ? template_min_scale[t] : 1.0;
    world.scene.min_pebble_radius =
        std::min(world.scene.min_pebble_radius, world.templates[t].min_radius * lo);
    world.scene.max_pebble_radius =
        std::max(world.scene.max_pebble_radius, world.templates[t].max_radius);
    clump_templates = clump_templates || world.templates[t].pebble_count() > 1;
  }
  const double skin_per_radius =
      clump_templates ? kDefaultClumpSkinPerRadius : kDefaultSkinPerRadius;
  s.skin = def.skin > 0.0 ? def.skin : skin_per_radius * world.scene.max_pebble_radius;

  const TimeStepEstimate estimate = estimate_critical_time_step(world.materials, world.templates,
                                                                wall_materials, template_min_scale);
  world.scene.critical_dt = estimate.critical;
  world.scene.critical_dt_limit = estimate.limiting;
  const RateEstimate rates =
      estimate_rate_classes(world.materials, world.templates, wall_materials, template_min_scale);
  RateClasses& rc = world.rates;
  rc.config.active = def.multi_rate && rates.any_fast() && std::isfinite(rates.slow.critical);
  if (def.substeps < 0) throw DefinitionError("integration.substeps", "must be >= 0");
  if (def.substeps > 0 && !rc.config.active)
    throw DefinitionError("integration.substeps",
                          def.multi_rate ? "no template is fast enough to be sub-stepped (every "
                                           "template's stable step is within a factor 4 of the "
                                           "largest); remove the key"
                                         : "needs integration.multi_rate true");
  if (rc.config.active && s.force_strategy != ForceStrategy::gather)
    throw DefinitionError(
        "integration.force_strategy",
        fmt::format("multi-rate integration (the {} needs sub-steps) works with the \"gather\" "
                    "strategy only; use it, or set integration.multi_rate false",
                    rates.fast.limiting));
  if (!(def.fast_safety_factor > 0.0 && def.fast_safety_factor <= 1.0))
    throw DefinitionError("integration.fast_safety_factor", "must be in (0, 1]");
  // With sub-steps, the step answers to the slow contacts only.
  const double limit = rc.config.active ? rates.slow.critical : estimate.critical;
  const std::string& limiting = rc.config.active ? rates.slow.limiting : estimate.limiting;
  if (def.time_step) {
    if (!(*def.time_step > 0.0)) throw DefinitionError("integration.time_step", "must be positive");
    if (*def.time_step > limit)
      throw DefinitionError(
          "integration.time_step",
          fmt::format("{:.4g} s is above the stable limit {:.4g} s (set by the {}); use at most "
                      "{:.4g} s or omit it to get {} x the limit",
                      *def.time_step, limit, limiting, limit, def.safety_factor));
    s.dt = *def.time_step;
  } else {
    if (!(def.safety_factor > 0.0 && def.safety_factor <= 1.0))
      throw DefinitionError("integration.safety_factor", "must be in (0, 1]");
    s.dt = def.safety_factor * limit;
    // One global step in a scene with a fast class: its contacts get their own safety factor.
    if (!rc.config.active && rates.any_fast())
      s.dt = std::min({s.dt, def.fast_safety_factor * rates.fast.critical,
                       def.safety_factor * rates.slow.critical});
  }
  if (rc.config.active) {
    rc.config.template_fast = rates.fast_template;
    rc.config.slow_critical_dt = rates.slow.critical;
    rc.config.fast_critical_dt = rates.fast.critical;
    rc.config.slow_limit = rates.slow.limiting;
    rc.config.fast_limit = rates.fast.limiting;
    rc.config.slow_min_radius = rc.config.fast_min_radius = std::numeric_limits<double>::infinity();
    for (std::size_t t = 0; t < world.templates.size(); ++t) {
      const double r = world.templates[t].min_radius *
                       (t < template_min_scale.size() ? template_min_scale[t] : 1.0);
      double& class_min =
          rc.config.template_fast[t] ? rc.config.fast_min_radius : rc.config.slow_min_radius;
      class_min = std::min(class_min, r);
    }
    rc.config.fast_safety_factor = def.fast_safety_factor;
    rc.config.requested_substeps = def.substeps;
    rc.config.pair_kind_limit = rates.pair_limit;
    rc.config.wall_kind_limit = rates.wall_limit;
    if (def.inner_substeps < 0) throw DefinitionError("integration.inner_substeps", "must be >= 0");
    configure_fast_levels(world, def.inner_substeps);
  }
  return world;
}

std::uint32_t add_body(World& world, std::uint16_t template_id, double x, double y, double angle,
                       double vx, double vy, double omega, double scale) {
  const Template& t = world.templates.at(template_id);
  Bodies& b = world.bodies;
  Pebbles& p = world.pebbles;
  const auto index = static_cast<std::uint32_t>(b.size());
  const double mass = t.mass * scale * scale;
  const double inertia = t.inertia * scale * scale * scale * scale;
  b.x.push_back(x);
  b.y.push_back(y);
  b.angle.push_back(angle);
  b.cos_angle.push_back(std::cos(angle));
  b.sin_angle.push_back(std::sin(angle));
  b.vx.push_back(vx);
  b.vy.push_back(vy);
  b.omega.push_back(omega);
  b.fx.push_back(0.0);
  b.fy.push_back(0.0);
  b.torque.push_back(0.0);
  b.mass.push_back(mass);
  b.inertia.push_back(inertia);
  b.inv_mass.push_back(1.0 / mass);
  b.inv_inertia.push_back(1.0 / inertia);
  b.local_damping.push_back(world.materials.materials[t.material].local_damping);
  b.first_pebble.push_back(static_cast<std::uint32_t>(p.size()));
  b.pebble_count.push_back(static_cast<std::uint16_t>(t.pebble_count()));
  b.template_id.push_back(template_id);
  b.scale.push_back(static_cast<float>(scale));
  b.id.push_back(world.progress.next_body_id++);

  const double c = b.cos_angle.back(), s = b.sin_angle.back();
  if (t.pebble_count() > 1) world.scene.has_clumps = true;
  for (std::size_t k = 0; k < t.pebble_count(); ++k) {
    const double ox = t.offset_x[k] * scale, oy = t.offset_y[k] * scale;
    p.offset_x.push_back(ox);
    p.offset_y.push_back(oy);
    p.radius.push_back(t.radius[k] * scale);
    p.x.push_back(x + c * ox - s * oy);
    p.y.push_back(y + s * ox + c * oy);
    p.body.push_back(index);
    p.material.push_back(t.material);
    p.slot.push_back(static_cast<std::uint8_t>(k));
    p.x_at_build.push_back(p.x.back());
    p.y_at_build.push_back(p.y.back());
    p.halo.push_back(0.5 * world.settings.skin);
    world.scene.max_pebble_radius = std::max(world.scene.max_pebble_radius, t.radius[k] * scale);
    world.scene.min_pebble_radius = std::min(world.scene.min_pebble_radius, t.radius[k] * scale);
  }
  world.list_state.rebuild_needed = true;
  return index;
}

void update_pebble_positions(World& world) {
  const Bodies& b = world.bodies;
  Pebbles& p = world.pebbles;
  for (std::size_t k = 0; k < p.size(); ++k) {
    const std::uint32_t owner = p.body[k];
    const double c = b.cos_angle[owner], s = b.sin_angle[owner];
    const Position at = pebble_position(b.x[owner], b.y[owner], c, s, p.offset_x[k], p.offset_y[k]);
    p.x[k] = at.x;
    p.y[k] = at.y;
  }
  // Bodies placed from outside the step: the near pairs are found again before the next one.
  world.pairs.near_valid = false;
}

UniformDisks find_uniform_disks(const World& world) {
  const Bodies& b = world.bodies;
  const Pebbles& p = world.pebbles;
  if (world.scene.has_clumps || b.size() == 0 || p.size() != b.size()) return {};
  const UniformDisks first{true,          p.radius[0],      b.mass[0],
                           b.inv_mass[0], b.inv_inertia[0], b.local_damping[0]};
  // Exact comparisons: the kernels must compute with the very values of every body.
  auto all_equal = [](const std::vector<double>& column, double value) {
    return std::all_of(column.begin(), column.end(), [value](double v) { return v == value; });
  };
  if (all_equal(p.radius, first.radius) && all_equal(b.mass, first.mass) &&
      all_equal(b.inv_mass, first.inv_mass) && all_equal(b.inv_inertia, first.inv_inertia) &&
      all_equal(b.local_damping, first.local_damping))
    return first;
  return {};
}

void reorder_bodies(World& world, std::span<const std::uint32_t> new_order) {
  Bodies& b = world.bodies;
  Pebbles& p = world.pebbles;
  const std::size_t body_count = new_order.size();
  // Pebble gather list in the new body order, and the old -> new pebble map for the history.
  std::vector<std::uint32_t> pebble_source;
  pebble_source.reserve(p.size());
  std::vector<std::uint32_t> pebble_old_to_new(p.size(), UINT32_MAX);
  std::vector<std::uint32_t> new_first(body_count);
  for (std::size_t k = 0; k < body_count; ++k) {
    const std::uint32_t old = new_order[k];
    new_first[k] = static_cast<std::uint32_t>(pebble_source.size());
    for (std::uint32_t q = 0; q < b.pebble_count[old]; ++q) {
      pebble_old_to_new[b.first_pebble[old] + q] = static_cast<std::uint32_t>(pebble_source.size());
      pebble_source.push_back(b.first_pebble[old] + q);
    }
  }
  if (std::vector<double>& margin = world.rates.state.body_margin; !margin.empty()) {
    margin.resize(b.size(), 0.0);  // bodies added since the last step have none yet
    gather_all(new_order, margin);
  }
  if (RateClasses& rc = world.rates; !rc.state.swing_vx.empty()) {
    for (auto* swing : {&rc.state.swing_vx, &rc.state.swing_vy, &rc.state.swing_omega}) {
      swing->resize(b.size(), 0.0);  // bodies added since the last build have none
      gather_all(new_order, *swing);
    }
    // The pending swings under the bodies' new numbers, in increasing order.
    rc.state.swung_bodies.clear();
    for (std::uint32_t k = 0; k < body_count; ++k)
      if (rc.state.swing_vx[k] != 0.0 || rc.state.swing_vy[k] != 0.0 ||
          rc.state.swing_omega[k] != 0.0)
        rc.state.swung_bodies.push_back(k);
  }
  if (std::vector<std::uint8_t>& marked = world.rates.state.fine_by_speed; !marked.empty()) {
    marked.resize(b.size(), 0);  // nor a mark, until the build their insertion asks for
    gather_all(new_order, marked);
  }
  gather_all(new_order, b.x, b.y, b.angle, b.cos_angle, b.sin_angle, b.vx, b.vy, b.omega, b.fx,
             b.fy, b.torque, b.inv_mass, b.inv_inertia, b.local_damping, b.mass, b.inertia);
  gather_all(new_order, b.pebble_count, b.template_id, b.scale, b.id);
  b.first_pebble = std::move(new_first);
  gather_all(std::span<const std::uint32_t>(pebble_source), p.x, p.y, p.radius, p.offset_x,
             p.offset_y, p.x_at_build, p.y_at_build, p.halo);
  gather_all(std::span<const std::uint32_t>(pebble_source), p.material, p.slot);
  p.body.resize(pebble_source.size());
  for (std::size_t k = 0; k < body_count; ++k)
    for (std::uint32_t q = 0; q < b.pebble_count[k]; ++q)
      p.body[b.first_pebble[k] + q] = static_cast<std::uint32_t>(k);
  remap_history(world, pebble_old_to_new);
  // The grid's lists name the pebbles by their old numbers: a rebuild of the fast pairs alone
  // must not read them (broadphase/fast_pairs.h refuses an empty grid); the next full build bins
  // every pebble again.
  world.grid.cell_pebbles.clear();
  world.grid.pebble_cell.clear();
}

void remove_bodies(World& world, std::span<const std::uint8_t> remove_flag) {
  std::vector<std::uint32_t> kept;
  kept.reserve(world.bodies.size());
  for (std::uint32_t k = 0; k < world.bodies.size(); ++k)
    if (!remove_flag[k]) kept.push_back(k);
  if (kept.size() == world.bodies.size()) return;
  reorder_bodies(world, kept);
}

namespace {

// m/s: a fast body above this speed takes the inner level: more than an eighth of its class's
// smallest radius per coarse sub-step (3.5 m/s for the paper's dust at 7 coarse sub-steps). The
// step's travel check (a quarter radius per sub-step) then holds while it less than doubles its
// speed before the next build. Dust squeezed out of closing pores in the small clump silo moves
// at about twice that speed, too fast for the coarse sub-step alone.
double fast_mover_speed(const World& world) {
  const RateClasses& rc = world.rates;
  return 0.125 * rc.config.fast_min_radius / (world.settings.dt / rc.config.substeps);
}

}  // namespace

void mark_fast_movers(World& world) {
  RateClasses& rc = world.rates;
  const Bodies& b = world.bodies;
  if (!rc.config.active ||
      rc.config.inner_substeps <= 1) {  // one level: nothing to mark, nothing to carry
    rc.state.fine_by_speed.clear();
    return;
  }
  rc.state.fine_by_speed.assign(b.size(), 0);
  const double fast_speed = fast_mover_speed(world);
  for (std::size_t k = 0; k < b.size(); ++k)
    if (rc.config.template_fast[b.template_id[k]] != 0 &&
        b.vx[k] * b.vx[k] + b.vy[k] * b.vy[k] > fast_speed * fast_speed)
      rc.state.fine_by_speed[k] = 1;
}

bool mark_new_fast_movers(World& world) {
  RateClasses& rc = world.rates;
  const Bodies& b = world.bodies;
  if (!rc.config.active || rc.config.inner_substeps <= 1 ||
      rc.state.fine_by_speed.size() != b.size())
    return false;
  const double fast_speed = fast_mover_speed(world);
  bool marked = false;
  for (const std::uint32_t k : rc.lists.coarse_fast_bodies)
    if (b.vx[k] * b.vx[k] + b.vy[k] * b.vy[k] > fast_speed * fast_speed) {
      rc.state.fine_by_speed[k] = 1;
      marked = true;
    }
  return marked;
}

void sort_bodies_spatially(World& world) {
  const Bodies& b = world.bodies;
  const std::size_t n = b.size();
  if (n == 0) return;
  // Cells of the pair-list size, numbered as the grid numbers them (in strips, CellGrid); a
  // stable counting sort keeps ties in index order.
  const double h = std::max(world.grid.cell_size, 2.0 * world.scene.max_pebble_radius);
  const Vec2 lo = world.settings.domain_min, hi = world.settings.domain_max;
  const int nx = std::max(1, static_cast<int>(std::ceil((hi.x() - lo.x()) / h)));
  const int ny = std::max(1, static_cast<int>(std::ceil((hi.y() - lo.y()) / h)));
  std::vector<std::uint32_t> key(n);
  std::vector<std::uint32_t> count(static_cast<std::size_t>(nx) * ny + 1, 0);
  for (std::size_t k = 0; k < n; ++k) {
    const int ix = std::clamp(static_cast<int>(std::floor((b.x[k] - lo.x()) / h)), 0, nx - 1);
    const int iy = std::clamp(static_cast<int>(std::floor((b.y[k] - lo.y()) / h)), 0, ny - 1);
    key[k] = static_cast<std::uint32_t>(strip_cell_index(ix, iy, nx, ny));
    ++count[key[k] + 1];
  }
  for (std::size_t c = 1; c < count.size(); ++c)
    count[c] += count[c - 1];
  std::vector<std::uint32_t> order(n);
  for (std::uint32_t k = 0; k < n; ++k)
    order[count[key[k]]++] = k;
  reorder_bodies(world, order);
}

void update_wall_caps(Walls& walls) {
  const std::size_t n = walls.size();
  auto end_point = [&](std::size_t w, int end) {
    return end == 0 ? Vec2{walls.x0[w], walls.y0[w]} : Vec2{walls.x1[w], walls.y1[w]};
  };
  for (std::size_t w = 0; w < n; ++w) {
    for (int end = 0; end < 2; ++end) {
      // A free end point is a corner a pebble can touch. Where walls meet, the corner belongs
      // to one of them only (the lower index), and to none if they are collinear, so that a
      // pebble at a joint never feels the corner twice.
      bool cap = true;
      const Vec2 point = end_point(w, end);
      const Vec2 dir_w = (end_point(w, 1) - end_point(w, 0)).normalized();
      for (std::size_t other = 0; other < n && cap; ++other) {
        if (other == w || !walls.active[other]) continue;
        for (int other_end = 0; other_end < 2; ++other_end) {
          if ((end_point(other, other_end) - point).norm() > kEndpointTolerance) continue;
          const Vec2 dir_o = (end_point(other, 1) - end_point(other, 0)).normalized();
          const bool collinear = std::abs(dir_w.x() * dir_o.y() - dir_w.y() * dir_o.x()) < 1e-9;
          if (collinear || other < w) cap = false;
        }
      }
      (end == 0 ? walls.cap_start : walls.cap_end)[w] = cap ? 1 : 0;
    }
  }
}

void deactivate_wall(World& world, std::size_t wall) {
  world.walls.active.at(wall) = 0;
  world.walls.force_x[wall] = world.walls.force_y[wall] = world.walls.moment[wall] = 0.0;
  update_wall_caps(world.walls);
  world.grid.walls_valid = false;
  world.list_state.rebuild_needed = true;
}

void set_particle_friction(World& world, double friction) {
  for (PairParams& p : world.materials.pairs)
    p.friction = friction;
}

void restore_friction(World& world) {
  for (PairParams& p : world.materials.pairs)
    p.friction = p.case_friction;
}

}  // namespace gf
