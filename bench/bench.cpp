// grainflow bench: steps per second on stored, deterministic start states.
//
// Each benchmark builds its start state from a case and a seed (the same bits every time), then
// times `steps` steps from a copy of it for every (thread count, force strategy) pair, in
// `repeat` rounds that each run every configuration once, and reports the median with the
// spread; ratios are taken within a round. The states:
//   ball      the paper's 23000 disks filled and settled in the silo (cases/paper_ball.json),
//             outlet closed
//   clump     24676 clumps + 2382 dust settled in the silo (cases/paper_clump.json)
//   flow      the ball silo 2 s after the outlet opened (a moving pack whose contacts change)
//   clump_flow  the clump silo 2 s after the outlet opened
//   small     the README's default case, settled (cases/small_ball.json), quick
//   scaleN    a pack of N disks (N = 4k, 16k, 64k, 256k, 1M) on a jittered triangular lattice in
//             a flat box 100 rows deep at the silo pack's density, settled under gravity
//   CASE.json any silo case, settled
// Silo states take a fill and a settle to make; they are cached in bench/packs/ (binary world
// states, checked against the case file) so later runs start at once.
#include "bench/bench.h"

#include <omp.h>
#include <sys/resource.h>

#include <fmt/format.h>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <numeric>

#include "bench/machine.h"
#include "bench/rate_error.h"
#include "engine/measure.h"
#include "engine/scenario.h"
#include "io/case.h"
#include "io/checkpoint.h"
#include "io/cli_numbers.h"
#include "io/records.h"

#ifndef GRAINFLOW_SOURCE_DIR
#define GRAINFLOW_SOURCE_DIR "."
#endif

namespace gf {

namespace fs = std::filesystem;

namespace {

constexpr const char* kBenchUsage = R"(usage: grainflow bench [NAME|CASE.json ...] [options]

benchmarks (default: ball flow clump):
  ball      paper's 23000 disks settled in the silo (outlet closed)
  clump     24676 clumps + 2382 dust settled in the silo
  grains    the clump pack without its dust (24676 clumps, single rate)
  flow      the ball silo 2 s after the outlet opened
  clump_flow  the clump silo 2 s after the outlet opened (made once: ~10 min)
  small     the README's default case, settled (quick)
  scaling   scale4k scale16k scale64k scale256k scale1m: disk packs in a flat box
  machine   what the machine delivers: STREAM triad bandwidth (DRAM, L2), FMA peak, the
            triad by working set, a barrier's cost, DRAM bandwidth by the number of arrays
            swept at once, scattered line reads
  rates     multi-rate against single-rate on the clump pack: the same window of time from the
            same bits (wall pressures, discharge; --window S, default 0.05; --open: outlet open;
            --substeps LIST: dust sub-step schemes to try at the case's grain step: N for
            one level, NxM for N coarse sub-steps of M inner ones; --spread-runs K: the
            first scheme K more times, each with another grain moved by 1 nm, for the chaos
            spread of a long window; --no-reference-spread: without the perturbed
            single-rate run, which costs as much as the reference)
  CASE.json a silo case of your own, settled

options:
  --steps N          steps timed per run (default 2000; scaling: 2e7 / bodies, at least 50)
  --threads LIST     thread counts, e.g. 1,2 (default 1,2)
  --strategy LIST    force strategies: gather,colored (default both);
                     gather+flat: multi-rate with one level of sub-steps
                     (integration.inner_substeps 1), against the case's nested ones;
                     gather+general: the vector pebble kernel (contact/vector_kernels.h)
                     for every step, instead of the disk kernel (disks) or the timed
                     choice between it and the scalar one (clumps);
                     gather+scalar: the scalar general kernel (contact/forces.cpp)
                     for every step;
                     gather+equal: the threads' shares fixed equal, instead of moved
                     towards each core's measured speed (TeamBalance, core/parallel.h);
                     gather+all: every listed pair on every step, without the near pairs
                     of a scene with clumps (broadphase/near_pairs.h);
                     gather+near: the near pairs on every step, even where the automatic
                     rule rests them;
  --skin-steps N     integration.adaptive_skin_steps for every run instead of the pack's
                     (0: every pebble gets half the skin)
  --skins LIST       Verlet skins in mm, e.g. 0.5,1,2: each strategy runs with each of them
                     (integration.skin; the grid's cells follow), in the same rounds
                     (default: the pack's own)
  --substeps LIST    multi-rate packs (clump, clump_flow): timed once per dust sub-step scheme
                     (N or NxM, as for rates) from the same start state, labelled "clump 5x3"
  --sort-interval N  integration.sort_interval (list rebuilds between spatial sorts) for every
                     run instead of the pack's (0: never)
  --repeat K         rounds; each runs every configuration once, and the median of the
                     rounds is reported, ratios taken within a round (default 5)
  --json FILE        also write the results as JSON
  --packs DIR        where settled start states are cached (default bench/packs)
)";

const char* strategy_name(ForceStrategy s) {
  switch (s) {
    case ForceStrategy::colored:
      return "colored";
    case ForceStrategy::gather:
      return "gather";
  }
  return "?";
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

// Bytes held by the world's arrays (capacity), an estimate of its memory.
std::size_t world_bytes(const World& w) {
  std::size_t total = 0;
  auto add = [&](const auto& v) { total += v.capacity() * sizeof(v[0]); };
  const Bodies& b = w.bodies;
  for (const auto* v :
       {&b.x, &b.y, &b.angle, &b.cos_angle, &b.sin_angle, &b.vx, &b.vy, &b.omega, &b.fx, &b.fy,
        &b.torque, &b.inv_mass, &b.inv_inertia, &b.local_damping, &b.mass, &b.inertia})
    add(*v);
  add(b.first_pebble);
  add(b.pebble_count);
  add(b.template_id);
  add(b.scale);
  add(b.id);
  const Pebbles& p = w.pebbles;
  for (const auto* v : {&p.x, &p.y, &p.radius, &p.offset_x, &p.offset_y, &p.x_at_build,
                        &p.y_at_build, &p.halo, &p.near_allow})
    add(*v);
  add(p.body);
  add(p.material);
  add(p.slot);
  const PairList& pl = w.pairs;
  for (const auto* v :
       {&pl.pebble_a, &pl.pebble_b, &pl.body_a, &pl.body_b, &pl.params, &pl.wall_pebble,
        &pl.wall_body, &pl.wall_params, &pl.body_start, &pl.body_entries, &pl.near_pair,
        &pl.near_place, &pl.near_pebble_a, &pl.near_pebble_b, &pl.near_body_a, &pl.near_body_b,
        &pl.near_params, &pl.near_body_start, &pl.near_body_entries})
    add(*v);
  for (const auto* v :
       {&pl.shear, &pl.normal_force, &pl.wall_shear, &pl.wall_normal_force, &pl.wall_force_x,
        &pl.wall_force_y, &pl.wall_point_x, &pl.wall_point_y, &pl.wall_contact_torque})
    add(*v);
  add(pl.contact_result);
  add(w.grid.cell_start);
  add(w.grid.cell_pebbles);
  add(w.grid.pebble_cell);
  add(w.grid.wall_start);
  add(w.grid.cell_walls);
  return total;
}

long peak_rss_kib() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return usage.ru_maxrss;
}

// A silo case filled and settled (the scenario run until the outlet opens), outlet closed again;
// with flow_seconds > 0, the discharge then runs that long.
World settled_silo(const std::string& case_path, double flow_seconds, const fs::path& packs,
                   const std::string& label) {
  const std::string cache =
      (packs / fmt::format("{}{}.state", label, flow_seconds > 0 ? "_flow" : "")).string();
  if (fs::exists(cache)) {
    try {
      World w = load_world_state(cache, case_path);
      std::fprintf(stderr, "bench: %s: start state from %s\n", label.c_str(), cache.c_str());
      return w;
    } catch (const std::exception& e) {
      std::fprintf(stderr, "bench: %s: cached state refused (%s); making it again\n", label.c_str(),
                   e.what());
    }
  }
  const CaseDef def = load_case(case_path);
  SiloLayout layout;
  World world = build_case_world(def, &layout);
  SiloScenario scenario(world, def, layout);
  std::fprintf(stderr, "bench: %s: filling and settling %s (once; cached in %s)\n", label.c_str(),
               case_path.c_str(), cache.c_str());
  const auto start = std::chrono::steady_clock::now();
  while (scenario.phase() == Phase::fill || scenario.phase() == Phase::settle)
    scenario.advance(1000);
  if (flow_seconds > 0) {
    const double stop = world.progress.time + flow_seconds;
    while (world.progress.time < stop && scenario.phase() == Phase::discharge)
      scenario.advance(100);
  } else {
    // Close the outlet again: the benchmark times a pack at rest.
    world.walls.active[layout.outlet_plate] = 1;
    update_wall_caps(world.walls);
    world.grid.walls_valid = false;
    world.list_state.rebuild_needed = true;
  }
  std::fprintf(stderr, "bench: %s: ready after %.0f s (t = %.2f s simulated, %zu bodies)\n",
               label.c_str(),
               std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count(),
               world.progress.time, world.bodies.size());
  fs::create_directories(packs);
  save_world_state(cache, world, case_path);
  return world;
}

// N disks of the paper's ball (r = 2.5 mm, Table 1/2) on a jittered triangular lattice, at the
// density of the settled silo pack, in a flat box: always 100 rows (0.43 m) deep, as wide as N
// needs, so that every size has the same depth, contacts per disk and settling dynamics (with a
// fixed aspect ratio the 1M pack would be metres deep and slow to settle, and the sizes could not
// be compared).
World lattice_pack(std::size_t count) {
  WorldDef def;
  def.materials = {{"ball", 1000.0, 3.2e5, 1.6e5, 0.43, 0.05},
                   {"wall", 0.0, 3.2e6, 1.6e6, 0.62, 0.0}};
  def.pairs = {{"ball", "wall", std::nullopt, std::nullopt, 0.62}};
  def.templates = {{"ball", "ball", {{0.0, 0.0, 0.0025}}, "disk"}};
  const double radius = 0.0025;
  const double spacing = 2.0 * radius * 1.002;  // nearly touching: a pack, not a gas
  const double row_height = spacing * std::sqrt(3.0) / 2.0;
  constexpr std::size_t kRows = 100;
  const std::size_t columns = std::max<std::size_t>(1, (count + kRows - 1) / kRows);
  const std::size_t rows = (count + columns - 1) / columns;
  const double width = (columns + 1) * spacing, height = (rows + 1) * row_height;
  auto wall = [](std::string name, std::array<double, 2> a, std::array<double, 2> b) {
    WallDef w;
    w.name = std::move(name);
    w.start = a;
    w.end = b;
    w.material = "wall";
    return w;
  };
  def.walls = {wall("floor", {0.0, 0.0}, {width, 0.0}),
               wall("left", {0.0, 0.0}, {0.0, height + 0.1}),
               wall("right", {width, 0.0}, {width, height + 0.1})};
  def.domain_min = {-0.05, -0.05};
  def.domain_max = {width + 0.05, height + 0.2};
  World world = build_world(def);
  std::uint64_t state = 12345;
  auto uniform = [&] {
    std::uint64_t z = (state += 0x9e3779b97f4a7c15ull);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
    return static_cast<double>((z ^ (z >> 31)) >> 11) * 0x1.0p-53;
  };
  std::size_t placed = 0;
  for (std::size_t r = 0; r < rows && placed < count; ++r)
    for (std::size_t c = 0; c < columns && placed < count; ++c, ++placed) {
      const double x = spacing * (c + (r % 2 ? 1.0 : 0.5)) + 1e-4 * (uniform() - 0.5);
      const double y = radius * 1.001 + r * row_height;
      add_body(world, 0, x, y, 0.0);
    }
  // Let gravity load the contacts so the pack carries its weight like the silo's, with the
  // bodies in cell order, as a run keeps them (sort_interval). 2000 steps: after fewer the packs
  // are still closing gaps, the widest the most, so their list rebuilds would differ by size and
  // not be the memory's doing. After 2000 none of them rebuilds within 1000 steps
  // (bench/RESULTS.md, section 3).
  sort_bodies_spatially(world);
  advance(world, 2000);
  sort_bodies_spatially(world);
  return world;
}

struct Config {
  int threads;
  ForceStrategy strategy;
  bool one_level = false;  // multi-rate: every fast contact on the sub-steps (not nested)
  PairKernel pair_kernel = PairKernel::automatic;  // WorldSettings::pair_kernel
  int skin_steps = -1;        // WorldSettings::adaptive_skin_steps; -1: the pack's own
  int sort_interval = -1;     // WorldSettings::sort_interval; -1: the pack's own
  double skin = -1.0;         // m, WorldSettings::skin; -1: the pack's own
  bool equal_shares = false;  // the threads' shares fixed equal (no TeamBalance)
  NearPairs near_pairs = NearPairs::automatic;  // WorldSettings::near_pairs
};

struct Result {
  std::string bench;
  int threads;
  std::string strategy;
  std::size_t bodies, pebbles;
  std::uint64_t steps;
  double steps_per_second, spread_low, spread_high;  // median and the min-max of the repeats
  double ns_per_pebble_step;
  std::array<double, 3> stage_fraction;    // broadphase, forces, integrate (of the timed total)
  std::array<double, 3> substep_fraction;  // multi-rate: the part of each in the sub-steps
  // Multi-rate: fast pairs in the sub-steps on the last timed step, of all fast pairs, and the
  // steps whose guard fell back to every fast pair.
  double fast_pairs = 0.0;
  int substeps = 0, inner_substeps = 1;  // multi-rate: the sub-step counts timed
  double other_fraction;
  double contacts_per_pebble, pairs_per_pebble, steps_per_rebuild;
  // Near pairs (Tally's): refreshes over the timed steps, per pebble at the end.
  std::uint64_t near_refreshes = 0;
  double near_pairs_per_pebble = 0.0, slow_pairs_per_pebble = 0.0;
  std::uint64_t full_rebuilds = 0;  // full list builds over the runs (Tally's)
  std::uint64_t fast_rebuilds = 0;  // multi-rate: rebuilds of the fast pairs alone (Tally's)
  double bytes_per_body;
  long peak_rss_kib;
  std::vector<double> rates;  // steps/s of each round
};

// What the runs of one configuration add up to, round after round.
struct Tally {
  std::vector<double> rates;  // steps/s of each run, in round order
  StepProfile profile;
  double seconds = 0.0;
  std::uint64_t rebuilds = 0;
  std::uint64_t kernel_steps[2] = {0, 0};  // clumps, automatic: PairKernelChoice::steps_with
  double contacts = 0.0, pairs = 0.0, fast_pairs = 0.0;
  std::size_t bytes = 0;
  int substeps = 0, inner_substeps = 1;
  std::vector<double> shares;  // the threads' work shares at the end of the last run
  // Near pairs (broadphase/near_pairs.h): refreshes over the runs, and per pebble at the last
  // run's end, the near pairs (0 while resting) and the slow pairs listed.
  std::uint64_t near_refreshes = 0;
  double near_pairs = 0.0, slow_pairs = 0.0;
  std::uint64_t fast_rebuilds = 0;  // of the fast pairs alone, over the runs
};

// One timed run of `steps` steps from a copy of the start state.
void run_once(const World& start, const Config& config, std::uint64_t steps, Tally& tally) {
  omp_set_num_threads(config.threads);
  World world = start;  // the same start bits every time
  world.settings.force_strategy = config.strategy;
  if (world.rates.config.active && config.one_level) configure_fast_levels(world, 1);
  world.settings.pair_kernel = config.pair_kernel;
  world.settings.near_pairs = config.near_pairs;
  world.balance.set_enabled(!config.equal_shares);
  if (config.skin_steps >= 0) world.settings.adaptive_skin_steps = config.skin_steps;
  if (config.sort_interval >= 0) world.settings.sort_interval = config.sort_interval;
  if (config.skin > 0.0) {
    world.settings.skin = config.skin;
    world.grid.cell_start.clear();  // the next build sizes the cells for this skin
  }
  tally.substeps = world.rates.config.substeps;
  tally.inner_substeps = world.rates.config.inner_substeps;
  world.list_state.accumulation_ready = false;  // the fast lists follow the setting
  world.list_state.rebuild_needed = true;
  step(world);  // the first rebuild with this strategy, not timed
  const PairKernelChoice untimed = world.kernel_choice;
  const std::uint64_t untimed_near_refreshes = world.stats.near_refresh_count;
  const std::uint64_t untimed_fast_rebuilds = world.stats.fast_rebuild_count;
  StepProfile profile;
  const auto t0 = std::chrono::steady_clock::now();
  advance(world, steps, &profile);
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  tally.rates.push_back(static_cast<double>(steps) / seconds);
  for (std::size_t s = 0; s < 3; ++s) {
    tally.profile.seconds[s] += profile.seconds[s];
    tally.profile.substep_seconds[s] += profile.substep_seconds[s];
  }
  tally.seconds += seconds;
  tally.rebuilds += profile.rebuilds;
  for (int k = 0; k < 2; ++k)
    tally.kernel_steps[k] += world.kernel_choice.steps_with[k] - untimed.steps_with[k];
  tally.fast_pairs = static_cast<double>(world.pairs.pair_count() - world.pairs.fast_pair_begin);
  const ContactCounts cc = count_contacts(world);
  tally.contacts = static_cast<double>(cc.total()) / static_cast<double>(world.pebbles.size());
  tally.pairs = static_cast<double>(world.pairs.pair_count() + world.pairs.wall_pair_count()) /
                static_cast<double>(world.pebbles.size());
  tally.bytes = world_bytes(world);
  tally.near_refreshes += world.stats.near_refresh_count - untimed_near_refreshes;
  tally.fast_rebuilds += world.stats.fast_rebuild_count - untimed_fast_rebuilds;
  const auto pebbles = static_cast<double>(world.pebbles.size());
  tally.near_pairs =
      world.pairs.near_valid ? static_cast<double>(world.pairs.near_pair.size()) / pebbles : 0.0;
  tally.slow_pairs = static_cast<double>(world.pairs.fast_pair_begin) / pebbles;
  tally.shares = world.balance.shares();
}

Result summarize(const std::string& name, const World& start, const Config& config,
                 std::uint64_t steps, const Tally& tally) {
  const auto runs = static_cast<double>(tally.rates.size());
  Result res;
  res.bench = name;
  res.threads = config.threads;
  res.substeps = tally.substeps;
  res.inner_substeps = tally.inner_substeps;
  res.strategy = std::string(strategy_name(config.strategy)) +
                 (config.one_level                           ? "+flat"
                  : config.pair_kernel == PairKernel::pebble ? "+general"
                  : config.pair_kernel == PairKernel::scalar ? "+scalar"
                  : config.equal_shares                      ? "+equal"
                  : config.near_pairs == NearPairs::off      ? "+all"
                  : config.near_pairs == NearPairs::always   ? "+near"
                                                             : "") +
                 (config.skin > 0.0 ? fmt::format("@{:g}mm", config.skin * 1e3) : "");
  res.bodies = start.bodies.size();
  res.pebbles = start.pebbles.size();
  res.steps = steps;
  res.rates = tally.rates;
  res.steps_per_second = median(tally.rates);
  res.spread_low = *std::min_element(tally.rates.begin(), tally.rates.end());
  res.spread_high = *std::max_element(tally.rates.begin(), tally.rates.end());
  res.ns_per_pebble_step = 1e9 / (res.steps_per_second * static_cast<double>(res.pebbles));
  double staged = 0.0;
  for (std::size_t s = 0; s < 3; ++s) {
    res.stage_fraction[s] = tally.profile.seconds[s] / tally.seconds;
    res.substep_fraction[s] = tally.profile.substep_seconds[s] / tally.seconds;
    staged += res.stage_fraction[s];
  }
  res.other_fraction = std::max(0.0, 1.0 - staged);
  res.fast_pairs = tally.fast_pairs;
  res.contacts_per_pebble = tally.contacts;
  res.pairs_per_pebble = tally.pairs;
  res.steps_per_rebuild =
      tally.rebuilds ? static_cast<double>(steps) * runs / static_cast<double>(tally.rebuilds)
                     : INFINITY;
  res.bytes_per_body = static_cast<double>(tally.bytes) / static_cast<double>(res.bodies);
  res.near_refreshes = tally.near_refreshes;
  res.full_rebuilds = tally.rebuilds;
  res.fast_rebuilds = tally.fast_rebuilds;
  res.near_pairs_per_pebble = tally.near_pairs;
  res.slow_pairs_per_pebble = tally.slow_pairs;
  res.peak_rss_kib = peak_rss_kib();
  return res;
}

// The ratio of two configurations timed in the same rounds: the median of the per-round ratios
// (a round runs every configuration once, minutes apart at most, so the host's drift over an
// hour cancels), with their min and max.
struct Ratio {
  double median, low, high;
};
Ratio same_round_ratio(const std::vector<double>& numerator,
                       const std::vector<double>& denominator) {
  std::vector<double> r;
  for (std::size_t k = 0; k < std::min(numerator.size(), denominator.size()); ++k)
    r.push_back(numerator[k] / denominator[k]);
  return {median(r), *std::min_element(r.begin(), r.end()), *std::max_element(r.begin(), r.end())};
}

// The items of a comma-separated command-line list ("a,b,c"; an empty string is one empty item).
std::vector<std::string> split_list(const std::string& list) {
  std::vector<std::string> items;
  std::size_t pos = 0;
  while (true) {
    const std::size_t comma = list.find(',', pos);
    items.push_back(list.substr(pos, comma - pos));
    if (comma == std::string::npos) return items;
    pos = comma + 1;
  }
}

// A comma list of counts of at least 1 (--threads).
std::vector<int> parse_count_list(const std::string& s, const std::string& option) {
  std::vector<int> out;
  for (const std::string& item : split_list(s))
    out.push_back(static_cast<int>(cli::whole_number(item, option, 1, 4096)));
  return out;
}

}  // namespace

int bench_main(const std::vector<std::string>& args) {
  std::vector<std::string> names;
  std::uint64_t steps = 0;
  std::vector<int> threads = {1, 2};
  std::vector<Config> strategies = {{0, ForceStrategy::gather}, {0, ForceStrategy::colored}};
  int repeat = 5;
  int skin_steps = -1;        // --skin-steps; -1: the pack's own
  int sort_interval = -1;     // --sort-interval; -1: the pack's own
  std::vector<double> skins;  // m, --skins; empty: the pack's own
  double window = 0.05;       // s, bench rates
  bool open_outlet = false;
  std::vector<SubstepScheme> substep_counts;  // bench rates
  SpreadRuns spread;                          // bench rates
  std::string json_path;
  fs::path packs = fs::path(GRAINFLOW_SOURCE_DIR) / "bench" / "packs";
  try {
    for (std::size_t i = 0; i < args.size(); ++i) {
      const std::string& a = args[i];
      auto value = [&]() -> const std::string& {
        if (i + 1 >= args.size()) throw std::invalid_argument(a + " needs a value");
        return args[++i];
      };
      if (a == "-h" || a == "--help") {
        std::fputs(kBenchUsage, stdout);
        return 0;
      } else if (a == "--steps") {
        steps = static_cast<std::uint64_t>(cli::whole_number(value(), a, 1));
      } else if (a == "--threads") {
        threads = parse_count_list(value(), a);
      } else if (a == "--repeat") {
        repeat = static_cast<int>(cli::whole_number(value(), a, 1, 1000000));
      } else if (a == "--json") {
        json_path = value();
      } else if (a == "--skin-steps") {
        skin_steps = static_cast<int>(cli::whole_number(value(), a, 0, 1000000000));
      } else if (a == "--sort-interval") {
        sort_interval = static_cast<int>(cli::whole_number(value(), a, 0, 1000000000));
      } else if (a == "--skins") {
        for (const std::string& item : split_list(value())) {
          // Plain numbers only: "0.5mm" or "1e-3 m" would otherwise be read by their digits.
          const double mm = cli::real_number(item, "--skins (lengths in mm)");
          if (!(mm > 0.0))
            throw std::invalid_argument("--skins takes positive lengths, got " + item);
          skins.push_back(mm * 1e-3);
        }
      } else if (a == "--packs") {
        packs = value();
      } else if (a == "--strategy") {
        strategies.clear();
        for (const std::string& n : split_list(value())) {
          if (n == "gather")
            strategies.push_back({0, ForceStrategy::gather});
          else if (n == "gather+flat")
            strategies.push_back({0, ForceStrategy::gather, true});
          else if (n == "gather+general")
            strategies.push_back({0, ForceStrategy::gather, false, PairKernel::pebble});
          else if (n == "gather+scalar")
            strategies.push_back({0, ForceStrategy::gather, false, PairKernel::scalar});
          else if (n == "gather+all" || n == "gather+near") {
            Config near{0, ForceStrategy::gather};
            near.near_pairs = n == "gather+all" ? NearPairs::off : NearPairs::always;
            strategies.push_back(near);
          } else if (n == "gather+equal") {
            Config equal{0, ForceStrategy::gather};
            equal.equal_shares = true;
            strategies.push_back(equal);
          } else if (n == "colored")
            strategies.push_back({0, ForceStrategy::colored});
          else
            throw std::invalid_argument("unknown strategy " + n);
        }
      } else if (a == "--window") {
        window = cli::real_number(value(), a);
        if (!(window > 0.0)) throw std::invalid_argument("--window takes a positive time (s)");
      } else if (a == "--substeps") {
        // N (one level) or N x M (N coarse sub-steps of M inner ones), comma-separated.
        for (const std::string& item : split_list(value())) {
          const std::size_t x = item.find('x');
          SubstepScheme scheme;
          const std::string what = "--substeps (N or NxM items)";
          scheme.substeps = static_cast<int>(cli::whole_number(item.substr(0, x), what, 1, 1000));
          scheme.inner_substeps =
              x == std::string::npos
                  ? 1
                  : static_cast<int>(cli::whole_number(item.substr(x + 1), what, 1, 1000));
          substep_counts.push_back(scheme);
        }
      } else if (a == "--open") {
        open_outlet = true;
      } else if (a == "--spread-runs") {
        spread.multi_spread = static_cast<int>(cli::whole_number(value(), a, 0, 100));
      } else if (a == "--no-reference-spread") {
        spread.reference_spread = false;
      } else if (!a.empty() && a[0] == '-') {
        throw std::invalid_argument("unknown option " + a);
      } else if (a == "scaling") {
        for (const char* n : {"scale4k", "scale16k", "scale64k", "scale256k", "scale1m"})
          names.push_back(n);
      } else {
        names.push_back(a);
      }
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "grainflow bench: %s\n", e.what());
    return 2;
  }
  if (const auto it = std::find(names.begin(), names.end(), "machine"); it != names.end()) {
    names.erase(it);
    probe_machine(threads);
    if (names.empty()) return 0;
  }
  const fs::path cases = fs::path(GRAINFLOW_SOURCE_DIR) / "cases";
  if (const auto it = std::find(names.begin(), names.end(), "rates"); it != names.end()) {
    names.erase(it);
    try {
      omp_set_num_threads(threads.back());
      const int code =
          rate_error_main(settled_silo((cases / "paper_clump.json").string(), 0.0, packs, "clump"),
                          window, open_outlet, substep_counts, spread);
      if (code != 0 || names.empty()) return code;
    } catch (const std::exception& e) {
      std::fprintf(stderr, "grainflow bench: %s\n", e.what());
      return 1;
    }
  }
  if (names.empty()) names = {"ball", "flow", "clump"};
  const std::map<std::string, std::size_t> scale_counts = {{"scale4k", 4000},
                                                           {"scale16k", 16000},
                                                           {"scale64k", 64000},
                                                           {"scale256k", 256000},
                                                           {"scale1m", 1000000}};
  std::vector<Result> results;
  char cpu[256] = "unknown";
  if (std::FILE* f = std::fopen("/proc/cpuinfo", "r")) {
    char line[512];
    while (std::fgets(line, sizeof line, f))
      if (std::sscanf(line, "model name : %255[^\n]", cpu) == 1) break;
    std::fclose(f);
  }
  std::printf(
      "grainflow bench | %s | %d cores | median of %d rounds, each running every "
      "configuration once\n",
      cpu, omp_get_num_procs(), repeat);
  std::printf("%-10s %7s %8s %3s %-14s %10s %17s %9s %24s %6s %6s %7s %8s\n", "bench", "bodies",
              "pebbles", "thr", "strategy", "steps/s", "(min-max)", "ns/peb-st",
              "broad/force/integ/other %", "ctc/p", "pair/p", "st/rebd", "B/body");
  // Every start state is made first; then each round runs every configuration once, so that a
  // drift of the host's speed (large within an hour on a shared VM) falls on all of them alike,
  // and each ratio is taken within a round.
  struct Job {
    std::size_t bench;
    Config config;
    Tally tally;
  };
  struct Bench {
    std::string name;
    World start;
    std::uint64_t steps;
  };
  std::vector<Bench> benches;
  std::vector<Job> jobs;
  try {
    for (const std::string& name : names) {
      World start;
      if (name == "ball") {
        start = settled_silo((cases / "paper_ball.json").string(), 0.0, packs, "ball");
      } else if (name == "flow") {
        start = settled_silo((cases / "paper_ball.json").string(), 2.0, packs, "ball");
      } else if (name == "clump") {
        start = settled_silo((cases / "paper_clump.json").string(), 0.0, packs, "clump");
      } else if (name == "clump_flow") {
        start = settled_silo((cases / "paper_clump.json").string(), 2.0, packs, "clump");
      } else if (name == "grains") {
        // The clump pack without its dust: 24676 grains alone at the case's step, the set
        // LAMMPS was timed on (bench/RESULTS.md), and the clumps' own cost per pebble.
        start = settled_silo((cases / "paper_clump.json").string(), 0.0, packs, "clump");
        std::vector<std::uint8_t> dust(start.bodies.size(), 0);
        for (std::size_t k = 0; k < dust.size(); ++k)
          dust[k] = start.rates.config.active &&
                    start.rates.config.template_fast[start.bodies.template_id[k]];
        remove_bodies(start, dust);
        start.rates.config.active = false;  // no fast class left: the single-rate step
        start.list_state.rebuild_needed = true;
      } else if (name == "small") {
        start = settled_silo((cases / "small_ball.json").string(), 0.0, packs, "small");
      } else if (scale_counts.count(name)) {
        start = lattice_pack(scale_counts.at(name));
      } else if (name.size() > 5 && name.ends_with(".json")) {
        start = settled_silo(name, 0.0, packs, fs::path(name).stem().string());
      } else {
        std::fprintf(stderr, "grainflow bench: unknown benchmark %s\n", name.c_str());
        return 2;
      }
      const std::uint64_t n_steps =
          steps ? steps
                : (scale_counts.count(name)
                       ? std::max<std::uint64_t>(50, 20000000 / start.bodies.size())
                       : 2000);
      // With --substeps, a multi-rate pack is timed once per dust sub-step scheme, from the same
      // start state (the pack's own scheme is not timed unless listed).
      std::vector<std::pair<std::string, World>> variants;
      if (!substep_counts.empty() && start.rates.config.active) {
        for (const SubstepScheme& scheme : substep_counts) {
          World copy = start;
          copy.rates.config.requested_substeps = scheme.substeps;
          configure_fast_levels(copy, scheme.inner_substeps);
          copy.list_state.rebuild_needed = true;
          copy.list_state.accumulation_ready = false;
          variants.emplace_back(fmt::format("{} {}x{}", name, copy.rates.config.substeps,
                                            copy.rates.config.inner_substeps),
                                std::move(copy));
        }
      } else {
        if (!substep_counts.empty())
          std::printf("  %s: no fast class; --substeps does not apply, timed as it is\n",
                      name.c_str());
        variants.emplace_back(name, std::move(start));
      }
      for (auto& [label, pack] : variants) {
        for (const Config& variant : strategies) {
          if (pack.rates.config.active && variant.strategy != ForceStrategy::gather) {
            std::printf("  %s: multi-rate runs the gather strategy only; %s skipped\n",
                        label.c_str(), strategy_name(variant.strategy));
            continue;
          }
          if (!pack.rates.config.active && variant.one_level) {
            std::printf("  %s: no fast class; gather+flat skipped\n", label.c_str());
            continue;
          }
          const std::vector<double> skin_list = skins.empty() ? std::vector<double>{-1.0} : skins;
          for (const double skin : skin_list)
            for (int t : threads) {
              Config config = variant;
              config.threads = t;
              config.skin_steps = skin_steps;
              config.sort_interval = sort_interval;
              config.skin = skin;
              jobs.push_back({benches.size(), config, {}});
            }
        }
        benches.push_back({label, std::move(pack), n_steps});
      }
    }
    for (int round = 0; round < repeat; ++round) {
      const auto t0 = std::chrono::steady_clock::now();
      for (Job& job : jobs)
        run_once(benches[job.bench].start, job.config, benches[job.bench].steps, job.tally);
      std::fprintf(stderr, "bench: round %d of %d, %.0f s\n", round + 1, repeat,
                   std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "grainflow bench: %s\n", e.what());
    return 1;
  }
  for (std::size_t bi = 0; bi < benches.size(); ++bi) {
    const Bench& bench = benches[bi];
    std::vector<Result> mine;
    for (const Job& job : jobs) {
      if (job.bench != bi) continue;
      const Result r = summarize(bench.name, bench.start, job.config, bench.steps, job.tally);
      std::printf(
          "%-10s %7zu %8zu %3d %-14s %10.0f %8.0f-%-8.0f %9.2f %5.0f/%5.0f/%5.0f/%5.0f %6.2f "
          "%6.2f %7.1f %8.0f\n",
          r.bench.c_str(), r.bodies, r.pebbles, r.threads, r.strategy.c_str(), r.steps_per_second,
          r.spread_low, r.spread_high, r.ns_per_pebble_step, 100 * r.stage_fraction[0],
          100 * r.stage_fraction[1], 100 * r.stage_fraction[2], 100 * r.other_fraction,
          r.contacts_per_pebble, r.pairs_per_pebble, r.steps_per_rebuild, r.bytes_per_body);
      if (job.tally.shares.size() > 1) {
        std::string shares;
        for (const double share : job.tally.shares)
          shares += fmt::format("{}{:.3f}", shares.empty() ? "" : " / ", share);
        std::printf("  %s %d thr %s: the threads' work shares at the end: %s\n", r.bench.c_str(),
                    r.threads, r.strategy.c_str(), shares.c_str());
      }
      const std::uint64_t* kernel_steps = job.tally.kernel_steps;
      if (kernel_steps[0] + kernel_steps[1] > 0)
        std::printf(
            "  %s %d thr %s: the timed kernel choice took the vector pebble kernel on %llu of "
            "%llu steps\n",
            r.bench.c_str(), r.threads, r.strategy.c_str(),
            static_cast<unsigned long long>(kernel_steps[1]),
            static_cast<unsigned long long>(kernel_steps[0] + kernel_steps[1]));
      if (r.near_refreshes > 0)
        std::printf(
            "  %s %d thr %s: near pairs %.2f per pebble (of %.2f slow pairs listed) at the end; "
            "%llu near refreshes in %llu steps\n",
            r.bench.c_str(), r.threads, r.strategy.c_str(), r.near_pairs_per_pebble,
            r.slow_pairs_per_pebble, static_cast<unsigned long long>(r.near_refreshes),
            static_cast<unsigned long long>(r.steps * static_cast<std::uint64_t>(repeat)));
      if (bench.start.rates.config.active)
        std::printf(
            "  %s %d thr %s: %llu full list builds and %llu of the fast pairs alone in %llu "
            "steps\n",
            r.bench.c_str(), r.threads, r.strategy.c_str(),
            static_cast<unsigned long long>(r.full_rebuilds),
            static_cast<unsigned long long>(r.fast_rebuilds),
            static_cast<unsigned long long>(r.steps * static_cast<std::uint64_t>(repeat)));
      if (bench.start.rates.config.active)
        std::printf(
            "  %s %d thr: the %d x %d sub-steps take %.0f %% of the step (fast contacts "
            "%.0f %%, moving the dust and its partners %.0f %%, nested: with the inner "
            "contacts and every level's sums); %.0f fast pairs in them\n",
            r.bench.c_str(), r.threads, r.substeps, r.inner_substeps,
            100 * (r.substep_fraction[1] + r.substep_fraction[2]), 100 * r.substep_fraction[1],
            100 * r.substep_fraction[2], r.fast_pairs);
      mine.push_back(r);
    }
    // Ratios within the rounds: thread speed-up per configuration, each configuration against
    // the first one listed (gather, at the first of --skins).
    if (mine.empty()) continue;
    const std::string reference = mine.front().strategy;
    for (const Result& r : mine) {
      for (const Result& base : mine) {
        if (base.strategy == r.strategy && base.threads == 1 && r.threads > 1) {
          const Ratio q = same_round_ratio(r.rates, base.rates);
          std::printf("  %s %s: %d-thread speed-up %.2f (%.2f-%.2f)\n", bench.name.c_str(),
                      r.strategy.c_str(), r.threads, q.median, q.low, q.high);
        }
        if (base.threads == r.threads && base.strategy == reference && r.strategy != reference) {
          const Ratio q = same_round_ratio(r.rates, base.rates);
          std::printf("  %s %d thr: %s / %s = %.2f (%.2f-%.2f)\n", bench.name.c_str(), r.threads,
                      r.strategy.c_str(), reference.c_str(), q.median, q.low, q.high);
        }
      }
    }
    results.insert(results.end(), mine.begin(), mine.end());
  }
  // Scaling: each size's ns per pebble-step against the 16k pack's, within the rounds (the
  // target: within 25 % from 16k to 1M).
  for (const Result& r : results) {
    if (!scale_counts.count(r.bench) || r.bench == "scale16k") continue;
    for (const Result& base : results) {
      if (base.bench != "scale16k" || base.threads != r.threads || base.strategy != r.strategy)
        continue;
      // ns per pebble-step scale as pebbles / rate: the ratio of (base rate x base pebbles) over
      // (rate x pebbles), round by round.
      std::vector<double> ns, base_ns;
      for (double rate : r.rates)
        ns.push_back(1e9 / (rate * static_cast<double>(r.pebbles)));
      for (double rate : base.rates)
        base_ns.push_back(1e9 / (rate * static_cast<double>(base.pebbles)));
      const Ratio q = same_round_ratio(ns, base_ns);
      std::printf("  %s %d thr %s: ns per pebble-step / scale16k's = %.2f (%.2f-%.2f)\n",
                  r.bench.c_str(), r.threads, r.strategy.c_str(), q.median, q.low, q.high);
    }
  }
  std::printf("peak memory %.1f MiB\n", peak_rss_kib() / 1024.0);
  if (!json_path.empty()) {
    std::vector<Record> records;
    auto count = [](auto v) { return static_cast<double>(v); };
    for (const Result& r : results)
      records.push_back({{"bench", r.bench},
                         {"threads", count(r.threads)},
                         {"strategy", r.strategy},
                         {"bodies", count(r.bodies)},
                         {"pebbles", count(r.pebbles)},
                         {"steps", count(r.steps)},
                         {"repeat", count(repeat)},
                         {"steps_per_second_median", r.steps_per_second},
                         {"steps_per_second_min", r.spread_low},
                         {"steps_per_second_max", r.spread_high},
                         {"steps_per_second_rounds", r.rates},
                         {"ns_per_pebble_step", r.ns_per_pebble_step},
                         {"stage_fraction.broadphase", r.stage_fraction[0]},
                         {"stage_fraction.forces", r.stage_fraction[1]},
                         {"stage_fraction.integrate", r.stage_fraction[2]},
                         {"stage_fraction.other", r.other_fraction},
                         {"substep_fraction.forces", r.substep_fraction[1]},
                         {"substep_fraction.integrate", r.substep_fraction[2]},
                         {"fast_pairs", r.fast_pairs},
                         {"contacts_per_pebble", r.contacts_per_pebble},
                         {"pairs_per_pebble", r.pairs_per_pebble},
                         {"steps_per_rebuild", r.steps_per_rebuild},
                         {"near_refreshes", count(r.near_refreshes)},
                         {"fast_pair_rebuilds", count(r.fast_rebuilds)},
                         {"near_pairs_per_pebble", r.near_pairs_per_pebble},
                         {"slow_pairs_per_pebble", r.slow_pairs_per_pebble},
                         {"bytes_per_body", r.bytes_per_body},
                         {"peak_rss_kib", count(r.peak_rss_kib)},
                         {"cpu", std::string(cpu)}});
    write_records_json(json_path, records);
  }
  return 0;
}

}  // namespace gf
