// Checkpoints: see io/checkpoint.h for the file layout and what each section holds.
#include "io/checkpoint.h"

#include <fcntl.h>
#include <signal.h>
#include <unistd.h>

#include <fmt/format.h>
#include <array>
#include <cerrno>
#include <csignal>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <type_traits>

#include "io/case.h"

namespace gf {

namespace fs = std::filesystem;

namespace {

constexpr char kMagic[8] = {'G', 'F', 'C', 'H', 'K', 'P', 'T', '\n'};
constexpr std::uint32_t kByteOrderMark = 0x01020304u;
constexpr std::size_t kHeaderSize = 24;  // magic, version, byte-order mark, payload length
constexpr std::size_t kTrailerSize = 8;  // checksum

// Tripwires: a member added to one of these types must be added to the lists below too (or be
// derived from the case), otherwise a resumed run would silently differ. The sizes are those of
// libstdc++ on a 64-bit target; other standard libraries skip the check.
#if defined(__GLIBCXX__) && !defined(_GLIBCXX_DEBUG) && UINTPTR_MAX == 0xffffffffffffffffu
static_assert(sizeof(Bodies) == 21 * 24, "Bodies changed: update io/checkpoint.cpp");
static_assert(sizeof(Pebbles) == 12 * 24, "Pebbles changed: update io/checkpoint.cpp");
static_assert(sizeof(Walls) == 23 * 24, "Walls changed: update io/checkpoint.cpp");
static_assert(sizeof(PairList) == 34 * 24 + 16, "PairList changed: update io/checkpoint.cpp");
static_assert(sizeof(CellGrid) == 3 * 8 + 2 * 4 + 5 * 24 + 8,
              "CellGrid changed: update io/checkpoint.cpp");
static_assert(sizeof(WorldConditions) == 4 * 8,
              "WorldConditions changed: update io/checkpoint.cpp");
static_assert(sizeof(PairParams) == 6 * 8, "PairParams changed: update io/checkpoint.cpp");
static_assert(sizeof(ContactCounts) == 3 * 8, "ContactCounts changed: update io/checkpoint.cpp");
static_assert(sizeof(CircleMeasurement) == 9 * 8,
              "CircleMeasurement changed: update io/checkpoint.cpp");
static_assert(sizeof(PressureRow) == 8 + 2 * 24, "PressureRow changed: update io/checkpoint.cpp");
static_assert(sizeof(DischargeRow) == 5 * 8, "DischargeRow changed: update io/checkpoint.cpp");
static_assert(sizeof(WallLoad) == 9 * 8, "WallLoad changed: update io/checkpoint.cpp");
static_assert(sizeof(WallLoadRow) == 10 * 8, "WallLoadRow changed: update io/checkpoint.cpp");
// StepProfile::substep_seconds (bench/ only) is not written: a resumed run's summary reads seconds.
static_assert(sizeof(StepProfile) == 8 * 8, "StepProfile changed: update io/checkpoint.cpp");
static_assert(sizeof(StaticState) ==
                  8 * 8 + 3 * 24 + sizeof(ContactCounts) + 3 * 8 + sizeof(WallLoad),
              "StaticState changed: update io/checkpoint.cpp");
static_assert(sizeof(SiloResults) == 648, "SiloResults changed: update io/checkpoint.cpp");
static_assert(sizeof(SiloScenario) ==
                  1096,  // strays_ is scratch; the wall lists come from the layout
              "SiloScenario changed: update SiloScenario::visit_state and this size");
// Of the multi-rate classes (RateClasses), State is written; Config comes from the case (its
// substeps are in the file and ignored on reading), Lists from each list build, Scratch from each
// step or list build; of Stats, fast_max_speed is in the file's layout (each step sets it again
// before it is read), the others are not written.
// BroadphaseScratch::thread_fill, pebble_slot and placed_* are scratch of a list build;
// settings.pair_kernel a choice of the benchmark's (a restored
// world takes the automatic choice, the default); kernel_choice a timing that changes no number (a
// restored world probes again from its start), balance the threads' shares, which change no number
// either (a restored world starts equal). The near pairs (PairList::near_valid ..
// near_body_entries, Pebbles::near_allow, ListState::max_near_excess) are found again on a restored
// world's first step, and the far pairs hold the apart state the kernel gives them, so they change
// no number either; NearPairChoice a speed choice (a restored world tries it afresh), WorldStats
// statistics, settings.near_pairs the benchmark's choice. BroadphaseScratch::fast_pebbles ..
// slow_reach are scratch of a fast pairs' rebuild, whose choice and block depend only on what is
// written (broadphase/fast_pairs.h). SceneInfo::uniform_disks is found again from the written
// bodies on a restored world's first step (prepare_force_accumulation).
static_assert(sizeof(World) == 6064, "World changed: update io/checkpoint.cpp");
#endif

template <class T>
struct IsVector : std::false_type {};
template <class T, class A>
struct IsVector<std::vector<T, A>> : std::true_type {};
template <class T>
struct IsArray : std::false_type {};
template <class T, std::size_t N>
struct IsArray<std::array<T, N>> : std::true_type {};
template <class T>
inline constexpr bool kPlain = (std::is_arithmetic_v<T> ||
                                std::is_enum_v<T>)&&!std::is_same_v<T, bool>;

// The members of the plain structs a checkpoint holds, for both directions: `ar` is a Writer
// (S const) or a Reader.
template <class S>
struct Fields;

template <>
struct Fields<ContactCounts> {
  template <class A, class S>
  static void visit(A& ar, S& s) {
    ar(s.particle_particle, s.particle_wall, s.body_pairs);
  }
};

template <>
struct Fields<CircleMeasurement> {
  template <class A, class S>
  static void visit(A& ar, S& s) {
    ar(s.centre_x, s.centre_y, s.radius, s.solid_area, s.porosity_2d, s.bodies, s.coordination,
       s.coordination_without_rattlers, s.rattlers);
  }
};

template <>
struct Fields<PressureRow> {
  template <class A, class S>
  static void visit(A& ar, S& s) {
    ar(s.time, s.left, s.right);
  }
};

template <>
struct Fields<DischargeRow> {
  template <class A, class S>
  static void visit(A& ar, S& s) {
    ar(s.time, s.bodies_in_silo, s.mass_in_silo, s.discharged_mass, s.mass_flow_rate);
  }
};

template <>
struct Fields<WallLoad> {
  template <class A, class S>
  static void visit(A& ar, S& s) {
    ar(s.weight, s.cylinder_vertical, s.cylinder_normal, s.hopper_vertical, s.outlet_vertical,
       s.contact_shear, s.contact_normal, s.contacts, s.sliding);
  }
};

template <>
struct Fields<WallLoadRow> {
  template <class A, class S>
  static void visit(A& ar, S& s) {
    ar(s.time, s.load);
  }
};

template <>
struct Fields<StaticState> {
  template <class A, class S>
  static void visit(A& ar, S& s) {
    ar(s.time, s.storage_height, s.circles, s.mean_porosity_2d, s.mean_porosity_3d,
       s.mean_coordination, s.mean_coordination_without_rattlers, s.contacts, s.global_coordination,
       s.pressure_left, s.pressure_right, s.bodies_in_silo, s.bodies_total, s.solid_area,
       s.bulk_density, s.wall_load);
  }
};

template <>
struct Fields<SiloResults> {
  template <class A, class S>
  static void visit(A& ar, S& s) {
    ar(s.template_names, s.filled_count, s.filled_mass, s.fill_end_time, s.settle_end_time,
       s.settle_converged, s.static_state, s.discharge_start_time, s.last_exit_time,
       s.time_to_95_percent, s.discharge_end_time, s.discharge_end_reason, s.discharged_count,
       s.residual_count, s.lost_count, s.discharged_mass, s.residual_mass, s.lost_mass, s.peak_left,
       s.peak_right, s.force_chain_recorded, s.force_chain_time, s.contacts_at_force_chain_time,
       s.bodies_at_force_chain_time, s.pressure, s.discharge, s.wall_load, s.kinematic_warnings,
       s.max_speed_seen);
  }
};

template <>
struct Fields<StepProfile> {
  template <class A, class S>
  static void visit(A& ar, S& s) {
    ar(s.seconds, s.steps, s.rebuilds);
  }
};

template <>
struct Fields<WorldConditions> {
  template <class A, class S>
  static void visit(A& ar, S& s) {
    ar(s.escaped_bodies, s.non_finite, s.overflow_contacts);
  }
};

template <>
struct Fields<RunDriverState> {
  template <class A, class S>
  static void visit(A& ar, S& s) {
    ar(s.next_snapshot, s.next_speed_picture, s.snapshot_times, s.profile, s.wall_seconds);
  }
};

class Writer {
 public:
  static constexpr std::uint32_t version = kCheckpointFormatVersion;
  template <class... T>
  void operator()(const T&... values) {
    (put(values), ...);
  }

  template <class T>
  void put(const T& v) {
    if constexpr (std::is_same_v<T, bool>) {
      const std::uint8_t b = v ? 1 : 0;
      raw(&b, 1);
    } else if constexpr (kPlain<T>) {
      raw(&v, sizeof v);
    } else if constexpr (std::is_same_v<T, std::string>) {
      put<std::uint64_t>(v.size());
      raw(v.data(), v.size());
    } else if constexpr (IsVector<T>::value) {
      using E = typename T::value_type;
      put<std::uint64_t>(v.size());
      if constexpr (kPlain<E>) {
        raw(v.data(), v.size() * sizeof(E));
      } else {
        for (const auto& e : v)
          put(e);
      }
    } else if constexpr (IsArray<T>::value) {
      for (const auto& e : v)
        put(e);
    } else {
      Fields<T>::visit(*this, v);
    }
  }

  // A count or value derived from the case: written, and compared on reading.
  void count(const char*, std::size_t n) { put<std::uint64_t>(n); }
  template <class T>
  void same(const char*, const T& v) {
    put(v);
  }

  void raw(const void* data, std::size_t n) {
    if (n == 0) return;
    const auto* c = static_cast<const unsigned char*>(data);
    bytes.insert(bytes.end(), c, c + n);
  }

  std::vector<unsigned char> bytes;
};

class Reader {
 public:
  Reader(std::span<const unsigned char> data, std::string where,
         std::uint32_t format_version = kCheckpointFormatVersion)
      : version(format_version), data_(data), where_(std::move(where)) {}

  std::uint32_t version;  // of the file being read

  template <class... T>
  void operator()(T&... values) {
    (get(values), ...);
  }

  template <class T>
  void get(T& v) {
    if constexpr (std::is_same_v<T, bool>) {
      std::uint8_t b = 0;
      raw(&b, 1);
      if (b > 1) bad("a flag is neither 0 nor 1");
      v = b != 0;
    } else if constexpr (kPlain<T>) {
      raw(&v, sizeof v);
    } else if constexpr (std::is_same_v<T, std::string>) {
      const std::size_t n = length(1);
      v.assign(reinterpret_cast<const char*>(data_.data() + pos_), n);
      pos_ += n;
    } else if constexpr (IsVector<T>::value) {
      using E = typename T::value_type;
      if constexpr (kPlain<E>) {
        const std::size_t n = length(sizeof(E));
        v.resize(n);
        raw(v.data(), n * sizeof(E));
      } else {
        const std::size_t n = length(1);  // every element takes at least a byte
        v.clear();
        v.resize(n);
        for (auto& e : v)
          get(e);
      }
    } else if constexpr (IsArray<T>::value) {
      for (auto& e : v)
        get(e);
    } else {
      Fields<T>::visit(*this, v);
    }
  }

  void count(const char* what, std::size_t expected) {
    std::uint64_t n = 0;
    get(n);
    if (n != expected)
      throw CheckpointError(fmt::format(
          "{}: the checkpoint has {} {} but the case {}: it was written for another case", where_,
          n, what, expected));
  }
  template <class T>
  void same(const char* what, const T& expected) {
    T v{};
    get(v);
    if (std::memcmp(&v, &expected, sizeof(T)) != 0)
      throw CheckpointError(fmt::format(
          "{}: the {} of the checkpoint ({}) differs from the case's ({}): it was written for "
          "another case or by another version of grainflow",
          where_, what, v, expected));
  }

  void finish() const {
    if (pos_ != data_.size())
      throw CheckpointError(
          fmt::format("{}: {} unexpected bytes at the end", where_, data_.size() - pos_));
  }

  // The file, and the place in it, of what cannot be read.
  [[noreturn]] void bad(const std::string& what) const {
    throw CheckpointError(fmt::format("{}: malformed ({} at byte {})", where_, what, pos_));
  }

 private:
  void raw(void* out, std::size_t n) {
    if (n > data_.size() - pos_) bad("ends early");
    if (n) std::memcpy(out, data_.data() + pos_, n);
    pos_ += n;
  }
  // A length prefix, checked against what is left (so a bad one never allocates wildly).
  std::size_t length(std::size_t element_size) {
    std::uint64_t n = 0;
    get(n);
    if (n > (data_.size() - pos_) / element_size) bad("a length runs past the end");
    return static_cast<std::size_t>(n);
  }

  std::span<const unsigned char> data_;
  std::string where_;
  std::size_t pos_ = 0;
};

// Every World member that evolves during a run (W is World or const World).
template <class A, class W>
void world_fields(A& ar, W& w) {
  ar.count("templates", w.templates.size());
  ar.count("materials", w.materials.count());
  ar.count("walls", w.walls.name.size());
  ar.same("time step", w.settings.dt);
  ar.same("Verlet skin", w.settings.skin);
  if (ar.version >= 3) ar.same("adaptive skin steps", w.settings.adaptive_skin_steps);
  ar.same("critical time step", w.scene.critical_dt);
  // Friction in force (the fill sets the particle value; pair counts follow the material count).
  for (auto& p : w.materials.pairs)
    ar(p.friction);
  for (auto& p : w.materials.wall_pairs)
    ar(p.friction);

  auto& b = w.bodies;
  ar(b.x, b.y, b.angle, b.cos_angle, b.sin_angle, b.vx, b.vy, b.omega, b.fx, b.fy, b.torque,
     b.inv_mass, b.inv_inertia, b.local_damping, b.mass, b.inertia, b.first_pebble, b.pebble_count,
     b.template_id, b.scale, b.id);
  auto& p = w.pebbles;
  ar(p.x, p.y, p.radius, p.offset_x, p.offset_y, p.body, p.material, p.slot, p.x_at_build,
     p.y_at_build);
  // Version 2 had one uniform skin: every halo was half of it.
  if (ar.version >= 3) {
    ar(p.halo);
  } else if constexpr (!std::is_const_v<W>) {
    p.halo.assign(p.x.size(), 0.5 * w.settings.skin);
  }
  auto& wl = w.walls;  // name and group come from the case
  ar(wl.x0, wl.y0, wl.x1, wl.y1, wl.material, wl.motion, wl.vx, wl.vy, wl.omega, wl.pivot_x,
     wl.pivot_y, wl.active, wl.cap_start, wl.cap_end, wl.force_x, wl.force_y, wl.moment,
     wl.x0_at_build, wl.y0_at_build, wl.x1_at_build, wl.y1_at_build);
  auto& pl = w.pairs;
  ar(pl.pebble_a, pl.pebble_b, pl.body_a, pl.body_b, pl.params, pl.shear, pl.normal_force,
     pl.sliding);
  ar(pl.wall_pebble, pl.wall_body, pl.wall_index, pl.wall_params, pl.wall_shear,
     pl.wall_normal_force, pl.wall_sliding, pl.wall_force_x, pl.wall_force_y, pl.wall_point_x,
     pl.wall_point_y);
  // The contact results as four columns (the file's layout since version 1).
  std::vector<double> result_x, result_y, result_torque_a, result_torque_b;
  if constexpr (std::is_const_v<W>) {
    // With near pairs, a slow pair's result is at its near place, or the apart pair's (zero):
    // the values a full evaluation stores (broadphase/near_pairs.h).
    for (std::size_t k = 0; k < pl.contact_result.size(); ++k) {
      const bool near_slot = pl.near_valid && k < pl.near_place.size();
      const ContactResult r = !near_slot ? pl.contact_result[k]
                              : pl.near_place[k] == PairList::kFar
                                  ? ContactResult{}
                                  : pl.contact_result[pl.near_place[k]];
      result_x.push_back(r.force_x);
      result_y.push_back(r.force_y);
      result_torque_a.push_back(r.torque[0]);
      result_torque_b.push_back(r.torque[1]);
    }
  }
  ar(result_x, result_y, result_torque_a, result_torque_b);
  if constexpr (!std::is_const_v<W>) {
    if (result_y.size() != result_x.size() || result_torque_a.size() != result_x.size() ||
        result_torque_b.size() != result_x.size())
      ar.bad("contact result columns of different lengths");
    pl.contact_result.resize(result_x.size());
    for (std::size_t k = 0; k < result_x.size(); ++k)
      pl.contact_result[k] = {result_x[k], result_y[k], {result_torque_a[k], result_torque_b[k]}};
  }
  ar(pl.wall_contact_torque, pl.body_start, pl.body_entries, pl.pair_color_begin,
     pl.wall_color_begin, pl.color_count, pl.fast_pair_begin, pl.fast_wall_begin);
  // The sub-step counts are derived from the case by the binary (configure_fast_levels) and
  // are not state: a checkpoint of another count is read, and its count ignored.
  int written_substeps = w.rates.config.substeps;
  ar(written_substeps);
  if (ar.version >= 4) {
    ar(w.rates.state.fast_margin, w.rates.state.fast_halo_excess, w.rates.stats.fast_max_speed,
       w.rates.state.body_margin, w.rates.state.fine_by_speed);
    // Version 4 kept the partners' end velocities in the body arrays: read as a world without
    // pending swings, its next step's slow contacts read those, as version 4's engine did.
    if (ar.version >= 5)
      ar(w.rates.state.swing_vx, w.rates.state.swing_vy, w.rates.state.swing_omega,
         w.rates.state.swung_bodies);
  } else if (ar.version == 3) {
    ar(w.rates.state.fast_margin, w.rates.state.fast_halo_excess, w.rates.stats.fast_max_speed);
  } else {
    ar(w.rates.state.fast_margin, w.rates.stats.fast_max_speed);  // version 2's reach margin
  }
  // The grid as the last build left it: its configuration decides whether the next build
  // reconfigures, and the body sort reads its cell size.
  auto& g = w.grid;
  ar(g.origin_x, g.origin_y, g.cell_size, g.nx, g.ny, g.cell_start, g.cell_pebbles, g.pebble_cell,
     g.wall_start, g.cell_walls, g.walls_valid);
  ar(w.conditions, w.progress.time, w.progress.step_count, w.progress.next_body_id,
     w.list_state.rebuild_needed, w.list_state.pairs_refresh_needed, w.list_state.max_halo_excess,
     w.list_state.max_wall_displacement, w.progress.rebuild_count, w.scene.max_pebble_radius,
     w.scene.min_pebble_radius, w.scene.has_clumps);
  if constexpr (!std::is_const_v<W>) {
    // A grid wider than one strip may come from a file that numbered it by rows (cell_grid.h
    // numbers it by strips): its wall lists are made again at the next build, which gives a
    // file written by strips the same lists.
    if (g.nx > kStripColumns) g.walls_valid = false;
    // Version 3 had one margin for the whole fast class: every body gets it (wider than its own).
    if (ar.version < 4 && w.rates.config.active) {
      w.rates.state.body_margin.assign(w.bodies.size(), w.rates.state.fast_margin);
      mark_fast_movers(w);  // as version 3's reader did at every restore: the speeds now
    }
    if (ar.version < 3) {
      // Version 2 stored the largest displacement since the build where the halo excess is
      // now, and checked every pebble against half the skin plus the reach margin.
      const double moved = w.list_state.max_halo_excess;
      w.list_state.max_halo_excess = moved - 0.5 * w.settings.skin;
      w.rates.state.fast_halo_excess = moved + w.rates.state.fast_margin - 0.5 * w.settings.skin;
    }
  }
}

// The restored world must be one the engine can step: consistent column sizes and indices in
// range (the checksum already guards against damage; this guards against a mismatch).
void check_world(const World& w, const std::string& where) {
  auto fail = [&](const std::string& what) {
    throw CheckpointError(fmt::format("{}: inconsistent world state ({})", where, what));
  };
  const Bodies& b = w.bodies;
  const std::size_t nb = b.x.size();
  for (std::size_t n : {b.y.size(),
                        b.angle.size(),
                        b.cos_angle.size(),
                        b.sin_angle.size(),
                        b.vx.size(),
                        b.vy.size(),
                        b.omega.size(),
                        b.fx.size(),
                        b.fy.size(),
                        b.torque.size(),
                        b.inv_mass.size(),
                        b.inv_inertia.size(),
                        b.local_damping.size(),
                        b.mass.size(),
                        b.inertia.size(),
                        b.first_pebble.size(),
                        b.pebble_count.size(),
                        b.template_id.size(),
                        b.scale.size(),
                        b.id.size()})
    if (n != nb) fail("body columns of different lengths");
  const Pebbles& p = w.pebbles;
  const std::size_t np = p.x.size();
  for (std::size_t n :
       {p.y.size(), p.radius.size(), p.offset_x.size(), p.offset_y.size(), p.body.size(),
        p.material.size(), p.slot.size(), p.x_at_build.size(), p.y_at_build.size(), p.halo.size()})
    if (n != np) fail("pebble columns of different lengths");
  // Bodies added after the last step have no travel margin yet; none may have one beyond them.
  if (w.rates.state.body_margin.size() > nb) fail("more travel margins than bodies");
  if (w.rates.state.fine_by_speed.size() > nb) fail("more fast-mover marks than bodies");
  const RateClasses& rc = w.rates;
  if (rc.state.swing_vx.size() > nb || rc.state.swing_vy.size() != rc.state.swing_vx.size() ||
      rc.state.swing_omega.size() != rc.state.swing_vx.size())
    fail("partner swing columns of different lengths, or longer than the bodies'");
  for (std::size_t i = 0; i < rc.state.swung_bodies.size(); ++i)
    if (rc.state.swung_bodies[i] >= rc.state.swing_vx.size() ||
        (i > 0 && rc.state.swung_bodies[i] <= rc.state.swung_bodies[i - 1]))
      fail("a pending swing's body out of range or out of order");
  std::size_t next = 0;
  for (std::size_t k = 0; k < nb; ++k) {
    if (b.first_pebble[k] != next) fail("bodies' pebbles are not contiguous");
    if (b.template_id[k] >= w.templates.size()) fail("a template index out of range");
    next += b.pebble_count[k];
  }
  if (next != np) fail("pebble count differs from the bodies'");
  for (std::size_t k = 0; k < np; ++k)
    if (p.body[k] >= nb || p.material[k] >= w.materials.count())
      fail("a pebble index out of range");
  const Walls& wl = w.walls;
  const std::size_t nw = wl.name.size();
  for (std::size_t n :
       {wl.x0.size(),         wl.y0.size(),          wl.x1.size(),          wl.y1.size(),
        wl.material.size(),   wl.motion.size(),      wl.vx.size(),          wl.vy.size(),
        wl.omega.size(),      wl.pivot_x.size(),     wl.pivot_y.size(),     wl.active.size(),
        wl.cap_start.size(),  wl.cap_end.size(),     wl.force_x.size(),     wl.force_y.size(),
        wl.moment.size(),     wl.x0_at_build.size(), wl.y0_at_build.size(), wl.x1_at_build.size(),
        wl.y1_at_build.size()})
    if (n != nw) fail("wall columns of different lengths");
  const PairList& pl = w.pairs;
  const std::size_t npairs = pl.pebble_a.size();
  for (std::size_t n : {pl.pebble_b.size(), pl.body_a.size(), pl.body_b.size(), pl.params.size(),
                        pl.shear.size(), pl.normal_force.size(), pl.sliding.size()})
    if (n != npairs) fail("pair columns of different lengths");
  for (std::size_t k = 0; k < npairs; ++k)
    if (pl.pebble_a[k] >= np || pl.pebble_b[k] >= np || pl.body_a[k] >= nb || pl.body_b[k] >= nb ||
        pl.params[k] >= w.materials.pairs.size())
      fail("a pair index out of range");
  const std::size_t nwall_pairs = pl.wall_pebble.size();
  for (std::size_t n :
       {pl.wall_body.size(), pl.wall_index.size(), pl.wall_params.size(), pl.wall_shear.size(),
        pl.wall_normal_force.size(), pl.wall_sliding.size(), pl.wall_force_x.size(),
        pl.wall_force_y.size(), pl.wall_point_x.size(), pl.wall_point_y.size()})
    if (n != nwall_pairs) fail("wall pair columns of different lengths");
  for (std::size_t k = 0; k < nwall_pairs; ++k)
    if (pl.wall_pebble[k] >= np || pl.wall_body[k] >= nb || pl.wall_index[k] >= nw ||
        pl.wall_params[k] >= w.materials.wall_pairs.size())
      fail("a wall pair index out of range");
  const CellGrid& g = w.grid;
  if (g.nx < 0 || g.ny < 0) fail("negative grid size");
  if (g.cell_start.size() == g.cell_count() + 1) {
    if (g.wall_start.size() != g.cell_start.size()) fail("grid arrays of different lengths");
    if (g.walls_valid) {
      if (g.cell_walls.size() != g.wall_start.back()) fail("grid wall lists");
      for (std::uint16_t wall : g.cell_walls)
        if (wall >= nw) fail("a grid wall index out of range");
    }
  } else if (g.walls_valid) {
    fail("wall lists marked valid on an unconfigured grid");
  }
}

// ----- The file container.

std::vector<unsigned char> make_file(
    const std::vector<std::pair<std::string, std::vector<unsigned char>>>& sections) {
  std::uint64_t payload = 0;
  for (const auto& [tag, bytes] : sections)
    payload += 4 + 8 + bytes.size();
  Writer f;
  f.raw(kMagic, sizeof kMagic);
  f.put(kCheckpointFormatVersion);
  f.put(kByteOrderMark);
  f.put(payload);
  for (const auto& [tag, bytes] : sections) {
    f.raw(tag.data(), 4);
    f.put<std::uint64_t>(bytes.size());
    f.raw(bytes.data(), bytes.size());
  }
  f.put(fnv1a64(std::span<const unsigned char>(f.bytes)));
  return std::move(f.bytes);
}

void write_file_atomically(const std::string& path, std::span<const unsigned char> bytes) {
  const std::string tmp = path + ".tmp";
  const auto error = [&](const std::string& what) {
    const std::string message =
        fmt::format("cannot write the checkpoint {}: {} ({})", path, what, std::strerror(errno));
    ::unlink(tmp.c_str());
    return CheckpointError(message);
  };
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) throw error("cannot create " + tmp);
  std::size_t done = 0;
  while (done < bytes.size()) {
    const ssize_t n = ::write(fd, bytes.data() + done, bytes.size() - done);
    if (n < 0) {
      if (errno == EINTR) continue;
      ::close(fd);
      throw error("write failed");
    }
    done += static_cast<std::size_t>(n);
  }
  if (::fsync(fd) != 0) {
    ::close(fd);
    throw error("fsync failed");
  }
  if (::close(fd) != 0) throw error("close failed");
  if (std::rename(tmp.c_str(), path.c_str()) != 0) throw error("rename failed");
  // Make the rename itself durable.
  fs::path dir = fs::path(path).parent_path();
  if (dir.empty()) dir = ".";
  const int dfd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dfd >= 0) {
    ::fsync(dfd);
    ::close(dfd);
  }
}

std::vector<unsigned char> meta_section(const std::string& kind, const CaseIdentity& case_id,
                                        const World& world, const std::string& phase) {
  Writer m;
  m(kind, fs::absolute(case_id.path).lexically_normal().string(), case_id.hash,
    world.progress.step_count, world.progress.time, phase);
  return std::move(m.bytes);
}

std::vector<unsigned char> world_section(const World& world) {
  Writer w;
  world_fields(w, world);
  return std::move(w.bytes);
}

const std::vector<unsigned char>& find_section(const Checkpoint& c, const char* tag) {
  for (const auto& [t, bytes] : c.sections)
    if (t == tag) return bytes;
  throw CheckpointError(fmt::format("checkpoint {}: no {} section", c.path, tag));
}

void restore_world(const Checkpoint& c, World& world) {
  const std::string where = fmt::format("checkpoint {} (world state)", c.path);
  Reader r(find_section(c, "WRLD"), where, c.format_version);
  world_fields(r, world);
  r.finish();
  check_world(world, where);
}

volatile std::sig_atomic_t g_signal = 0;
struct sigaction g_old_int {
}, g_old_term{};

extern "C" void grainflow_on_signal(int sig) {
  g_signal = sig;
  static const char kInt[] =
      "\ngrainflow: SIGINT received: writing a checkpoint after the current steps (again to quit "
      "at once)\n";
  static const char kTerm[] =
      "\ngrainflow: SIGTERM received: writing a checkpoint after the current steps\n";
  const ssize_t r = sig == SIGINT ? ::write(STDERR_FILENO, kInt, sizeof kInt - 1)
                                  : ::write(STDERR_FILENO, kTerm, sizeof kTerm - 1);
  (void)r;
}

}  // namespace

std::uint64_t fnv1a64(std::span<const unsigned char> bytes, std::uint64_t hash) {
  for (unsigned char c : bytes) {
    hash ^= c;
    hash *= 1099511628211ull;
  }
  return hash;
}

std::uint64_t fnv1a64(std::string_view text, std::uint64_t hash) {
  return fnv1a64(std::span<const unsigned char>(reinterpret_cast<const unsigned char*>(text.data()),
                                                text.size()),
                 hash);
}

std::string read_case_bytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw CheckpointError(path + ": cannot open the case file");
  std::ostringstream buffer;
  buffer << in.rdbuf();
  if (in.bad()) throw CheckpointError(path + ": cannot read the case file");
  return buffer.str();
}

Checkpoint read_checkpoint(const std::string& path) {
  Checkpoint c;
  c.path = path;
  const auto fail = [&](const std::string& what) {
    return CheckpointError(fmt::format("checkpoint {}: {}", path, what));
  };
  std::vector<unsigned char> file;
  {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw fail("cannot open it (" + std::string(std::strerror(errno)) + ")");
    file.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
    if (in.bad()) throw fail("cannot read it");
  }
  const std::size_t magic_bytes = std::min(file.size(), sizeof kMagic);
  if (magic_bytes > 0 && std::memcmp(file.data(), kMagic, magic_bytes) != 0)
    throw fail("not a grainflow checkpoint (wrong magic)");
  if (file.size() < kHeaderSize)
    throw fail(fmt::format("truncated ({} bytes, shorter than the header)", file.size()));
  std::uint32_t version = 0, mark = 0;
  std::uint64_t payload = 0;
  std::memcpy(&version, file.data() + 8, 4);
  std::memcpy(&mark, file.data() + 12, 4);
  std::memcpy(&payload, file.data() + 16, 8);
  if (mark != kByteOrderMark) {
    if (mark == __builtin_bswap32(kByteOrderMark))
      throw fail("written on a machine of the other byte order");
    throw fail("corrupt header (byte-order mark)");
  }
  if (version < kOldestReadableFormatVersion || version > kCheckpointFormatVersion)
    throw fail(fmt::format(
        "format version {}, but this grainflow reads versions {} to {}: it was written by "
        "another version of grainflow",
        version, kOldestReadableFormatVersion, kCheckpointFormatVersion));
  c.format_version = version;
  const std::uint64_t expected = kHeaderSize + payload + kTrailerSize;
  if (payload > file.size() || file.size() < expected)
    throw fail(
        fmt::format("truncated ({} of {} bytes): the write was interrupted or the file was cut",
                    file.size(), expected));
  if (file.size() > expected)
    throw fail(
        fmt::format("corrupt ({} unexpected bytes after the checksum)", file.size() - expected));
  std::uint64_t stored = 0;
  std::memcpy(&stored, file.data() + kHeaderSize + payload, 8);
  const std::uint64_t computed =
      fnv1a64(std::span<const unsigned char>(file.data(), kHeaderSize + payload));
  if (stored != computed) throw fail("corrupt (checksum mismatch)");

  const unsigned char* at = file.data() + kHeaderSize;
  std::uint64_t left = payload;
  while (left > 0) {
    std::uint64_t n = 0;
    if (left < 12) throw fail("corrupt (a section header runs past the end)");
    std::memcpy(&n, at + 4, 8);
    if (n > left - 12) throw fail("corrupt (a section runs past the end)");
    c.sections.emplace_back(std::string(reinterpret_cast<const char*>(at), 4),
                            std::vector<unsigned char>(at + 12, at + 12 + n));
    at += 12 + n;
    left -= 12 + n;
  }
  Reader meta(find_section(c, "META"), fmt::format("checkpoint {} (META)", path));
  meta(c.info.kind, c.info.case_path, c.info.case_hash, c.info.step_count, c.info.time,
       c.info.phase);
  meta.finish();
  if (c.info.kind != "run" && c.info.kind != "world")
    throw fail("unknown kind \"" + c.info.kind + "\"");
  return c;
}

void check_case_unchanged(const Checkpoint& checkpoint, std::uint64_t hash) {
  if (hash != checkpoint.info.case_hash)
    throw CheckpointError(fmt::format(
        "checkpoint {}: the case file changed since the checkpoint was written ({}); put it back "
        "as it was, or start the run afresh",
        checkpoint.path, checkpoint.info.case_path));
}

void write_run_checkpoint(const std::string& path, const CaseIdentity& case_id, const World& world,
                          const SiloScenario& scenario, const RunDriverState& driver) {
  std::vector<std::pair<std::string, std::vector<unsigned char>>> sections;
  sections.emplace_back("META", meta_section("run", case_id, world, phase_name(scenario.phase())));
  sections.emplace_back("WRLD", world_section(world));
  Writer s;
  scenario.visit_state(s);
  sections.emplace_back("SCEN", std::move(s.bytes));
  Writer d;
  d(driver);
  sections.emplace_back("DRVR", std::move(d.bytes));
  const std::vector<unsigned char> file = make_file(sections);
  write_file_atomically(path, file);
}

void restore_run_checkpoint(const Checkpoint& c, World& world, SiloScenario& scenario,
                            RunDriverState& driver) {
  if (c.info.kind != "run")
    throw CheckpointError(fmt::format(
        "checkpoint {}: holds a {} state, not a run that can be resumed", c.path, c.info.kind));
  restore_world(c, world);
  {
    const std::string where = fmt::format("checkpoint {} (scenario state)", c.path);
    Reader r(find_section(c, "SCEN"), where);
    scenario.visit_state(r);
    r.finish();
    if (static_cast<int>(scenario.phase()) > static_cast<int>(Phase::done))
      throw CheckpointError(where + ": unknown phase");
    if (scenario.results().template_names.size() != world.templates.size())
      throw CheckpointError(where + ": template count differs from the case's");
  }
  Reader r(find_section(c, "DRVR"), fmt::format("checkpoint {} (run driver state)", c.path));
  r(driver);
  r.finish();
}

void save_world_state(const std::string& path, const World& world, const std::string& case_path) {
  const CaseIdentity id{case_path, fnv1a64(read_case_bytes(case_path))};
  std::vector<std::pair<std::string, std::vector<unsigned char>>> sections;
  sections.emplace_back("META", meta_section("world", id, world, ""));
  sections.emplace_back("WRLD", world_section(world));
  write_file_atomically(path, make_file(sections));
}

World load_world_state(const std::string& path, const std::string& case_path) {
  const Checkpoint c = read_checkpoint(path);
  if (c.info.kind != "world")
    throw CheckpointError(
        fmt::format("checkpoint {}: holds a {} checkpoint, not a world state", path, c.info.kind));
  const std::string text = read_case_bytes(case_path);
  check_case_unchanged(c, fnv1a64(text));
  const CaseDef def = parse_case_text(text, case_path);
  World world = build_case_world(def, nullptr);
  restore_world(c, world);
  return world;
}

SignalCatcher::SignalCatcher() {
  g_signal = 0;
  struct sigaction sa {};
  sa.sa_handler = grainflow_on_signal;
  sigemptyset(&sa.sa_mask);
  sa.sa_flags = SA_RESETHAND | SA_RESTART;  // a second signal takes the default action
  sigaction(SIGINT, &sa, &g_old_int);
  sigaction(SIGTERM, &sa, &g_old_term);
}

SignalCatcher::~SignalCatcher() {
  sigaction(SIGINT, &g_old_int, nullptr);
  sigaction(SIGTERM, &g_old_term, nullptr);
}

int SignalCatcher::pending() {
  return static_cast<int>(g_signal);
}

}  // namespace gf
