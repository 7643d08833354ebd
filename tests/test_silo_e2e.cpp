// End to end: the grainflow binary runs the small silo cases (fill, settle, discharge) and the
// results obey the balances a silo must obey. The ball case runs as shipped (it is the README's
// default); the clump case runs with a third of its bodies, because its dust sets a time step 20x
// smaller than the grains' and the full small case takes minutes. Under the sanitizers
// (GRAINFLOW_SANITIZED set) both run with fewer bodies.
#include <sys/wait.h>
#include <algorithm>
#include <catch2/catch.hpp>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "engine/scenario.h"
#include "io/case.h"
#include "io/summary_schema.h"

#ifndef GRAINFLOW_SOURCE_DIR
#define GRAINFLOW_SOURCE_DIR "."
#endif
#ifndef GRAINFLOW_BINARY
#define GRAINFLOW_BINARY "grainflow"
#endif

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

bool sanitized() {
  return std::getenv("GRAINFLOW_SANITIZED") != nullptr;
}

json read_json(const fs::path& p) {
  std::ifstream in(p);
  REQUIRE(in.good());
  return json::parse(in);
}

std::vector<std::vector<double>> read_csv(const fs::path& p, std::vector<std::string>& header) {
  std::ifstream in(p);
  REQUIRE(in.good());
  std::string line;
  std::getline(in, line);
  header.clear();
  std::stringstream hs(line);
  for (std::string cell; std::getline(hs, cell, ',');)
    header.push_back(cell);
  std::vector<std::vector<double>> rows;
  while (std::getline(in, line)) {
    std::vector<double> row;
    std::stringstream ls(line);
    for (std::string cell; std::getline(ls, cell, ',');)
      row.push_back(std::stod(cell));
    rows.push_back(row);
  }
  return rows;
}

// Writes a copy of a shipped case with every generation count scaled (and the given keys
// replaced), and runs it. `width_scale` narrows the silo (both shipped small cases are 120 mm
// wide) and its measurement circles with it, so that they stay inside.
fs::path run_scaled_case(const std::string& case_name, double count_scale, int threads,
                         const json& patch = json::object(), const std::string& extra = "",
                         double width_scale = 1.0) {
  json c = read_json(fs::path(GRAINFLOW_SOURCE_DIR) / "cases" / (case_name + ".json"));
  c.merge_patch(patch);
  if (width_scale != 1.0) {
    REQUIRE(c["silo"]["half_width"] == "60 mm");
    c["silo"]["half_width"] = std::to_string(60.0 * width_scale) + " mm";
    for (json& circle : c["output"]["circles"]) {
      circle["centre"][0] = circle["centre"][0].get<double>() * width_scale;
      circle["radius"] = circle["radius"].get<double>() * width_scale;
    }
  }
  for (json& g : c["generation"])
    g["count"] = std::max<std::int64_t>(10, std::llround(g["count"].get<double>() * count_scale));
  const fs::path dir = fs::temp_directory_path() / ("grainflow_e2e_" + case_name);
  fs::remove_all(dir);
  fs::create_directories(dir);
  const fs::path case_path = dir / (case_name + ".json");
  std::ofstream(case_path) << c.dump(2);
  const fs::path out = dir / "out";
  const std::string command = std::string(GRAINFLOW_BINARY) + " run '" + case_path.string() +
                              "' --out '" + out.string() + "' --quiet --no-plots --threads " +
                              std::to_string(threads) + extra;
  INFO(command);
  REQUIRE(std::system(command.c_str()) == 0);
  return out;
}

// Every key of a summary is in the schema (io/summary_schema.cpp, cases/summary_schema.md),
// and its units block gives each key's unit.
void collect_paths(const json& v, const std::string& path, std::vector<std::string>& out) {
  if (v.is_object()) {
    for (const auto& [key, value] : v.items())
      collect_paths(value, path.empty() ? key : path + "." + key, out);
  } else if (v.is_array() && !v.empty() && v.front().is_object()) {
    for (const json& element : v)
      collect_paths(element, path + "[]", out);
  } else {
    out.push_back(path);
  }
}

void check_schema(const json& s) {
  REQUIRE(s.contains("units"));
  const auto keys = gf::summary_keys();
  const auto find_key = [&](const std::string& path) {
    return std::find_if(keys.begin(), keys.end(), [&](const gf::SummaryKey& k) {
      return gf::summary_path_matches(k.path, path);
    });
  };
  // Every value outside the units block is a schema key, and the units block names its unit.
  std::vector<std::string> paths;
  for (const auto& [key, value] : s.items())
    if (key != "units") collect_paths(value, key, paths);
  for (const std::string& path : paths) {
    INFO("summary.json key " << path);
    const auto it = find_key(path);
    REQUIRE(it != keys.end());
    REQUIRE(s["units"].contains(std::string(it->path)));
    CHECK(s["units"][std::string(it->path)].get<std::string>() == it->unit);
  }
  // The units block itself names only schema keys (a stale entry would describe nothing).
  for (const auto& [key, value] : s["units"].items()) {
    INFO("units block entry " << key);
    CHECK(std::find_if(keys.begin(), keys.end(),
                       [&](const gf::SummaryKey& k) { return k.path == key; }) != keys.end());
  }
}

void check_silo_results(const fs::path& out) {
  const json s = read_json(out / "summary.json");
  check_schema(s);
  // The summary's main keys (cases/summary_schema.md lists them all; "paper" only for a case
  // that lists the paper's values).
  for (const char* key :
       {"filled", "time_step", "steps", "wall_clock_seconds", "threads", "static", "discharge",
        "monitor_points", "force_chain", "static_pressure", "checks"})
    CHECK(s.contains(key));
  for (const char* key : {"storage_height", "circles", "porosity_2d", "porosity_3d", "coordination",
                          "coordination_without_rattlers", "contacts"})
    CHECK(s["static"].contains(key));
  for (const char* key : {"discharge_time", "time_to_95_percent", "residual_mass_fraction",
                          "mean_flow_rate", "discharged_count", "residual_count"})
    CHECK(s["discharge"].contains(key));
  CHECK(s["static"]["circles"].size() == 9);
  CHECK(s["force_chain"]["recorded"].get<bool>());

  const auto filled = s["filled"]["count"].get<std::uint64_t>();
  const double filled_mass = s["filled"]["mass"].get<double>();
  // Everything that was filled is in the silo before the discharge, and nothing was lost.
  CHECK(s["static"]["bodies_in_silo"].get<std::uint64_t>() == filled);
  CHECK(s["checks"]["lost_bodies"].get<std::uint64_t>() == 0);
  // Every body leaves or stays as residual, by count and by mass. The mass is summed in two
  // orders (per body at the fill, per body at deletion): rounding only, 1e-9 relative.
  const auto discharged = s["discharge"]["discharged_count"].get<std::uint64_t>();
  const auto residual = s["discharge"]["residual_count"].get<std::uint64_t>();
  CHECK(discharged + residual == filled);
  const double mass_out = s["discharge"]["discharged_mass"].get<double>() +
                          s["discharge"]["residual_mass"].get<double>();
  CHECK(mass_out == Approx(filled_mass).epsilon(1e-9));
  CHECK(s["discharge"]["discharge_time"].get<double>() > 0.0);

  // Static pressures: positive on every section under the fill, and falling upward. Single
  // sections fluctuate with the local packing, so the trend is checked on every other section
  // from the bottom and by a least-squares slope over all covered sections.
  const double surface = s["static"]["storage_height"].get<double>();
  std::vector<double> heights, pressures;
  for (auto& [k, point] : s["monitor_points"].items()) {
    const double h = point["height"].get<double>();
    if (h > surface - 0.02) continue;  // sections the pack covers
    heights.push_back(h);
    pressures.push_back(point["static"].get<double>());
  }
  REQUIRE(heights.size() >= 3);
  for (double p : pressures)
    CHECK(p > 0.0);
  std::vector<std::pair<double, double>> hp;
  for (std::size_t i = 0; i < heights.size(); ++i)
    hp.emplace_back(heights[i], pressures[i]);
  std::sort(hp.begin(), hp.end());
  // The bottom section against the top covered one. Adjacent sections are not compared: in the
  // 70 mm clump silo (3 covered sections) three fills gave 739.7 / 528.4 / 391.2, 645.7 / 646.2
  // / 193.9 and 587.4 / 629.8 / ... Pa from the bottom up; near the hopper the pressure saturates
  // and scatters with the fill, and the bottom section can carry less than the one above it.
  CHECK(hp.front().second > hp.back().second);
  // The reduced packs of the sanitizer runs are only a few disks wide and arch: there the
  // middle-to-top comparison is noise, and the trend is left to the slope below.
  if (!sanitized()) CHECK(hp[hp.size() / 2].second > hp.back().second);
  double mh = 0, mp = 0;
  for (auto& [h, p] : hp) {
    mh += h / hp.size();
    mp += p / hp.size();
  }
  double cov = 0;
  for (auto& [h, p] : hp)
    cov += (h - mh) * (p - mp);
  CHECK(cov < 0.0);

  // The time series files.
  std::vector<std::string> header;
  const auto pressure = read_csv(out / "pressure.csv", header);
  CHECK(header.size() == 21);
  CHECK(header[1] == "left_1");
  CHECK(header[20] == "right_10");
  CHECK(pressure.size() > 10);
  const auto discharge = read_csv(out / "discharge.csv", header);
  REQUIRE(discharge.size() > 2);
  for (std::size_t r = 1; r < discharge.size(); ++r)
    CHECK(discharge[r][3] >= discharge[r - 1][3]);
  CHECK(fs::exists(out / "vtk" / "series.pvd"));
  CHECK(fs::exists(out / "pictures" / "force_chains.png"));
  CHECK(fs::exists(out / "pictures" / "static_pack.png"));
}

}  // namespace

TEST_CASE("e2e: the small ball silo fills, settles and discharges consistently", "[e2e]") {
  // Under the sanitizers: 30 % of the disks in a 70 mm silo (the pack still covers several
  // sections), force chains 0.5 s after the opening (the small silo empties quickly).
  // Paper values (the paper_ball case's) so that the comparison block is written and checked.
  json patch = json::parse(R"({"paper": {"storage_height": "0.994 m", "discharge_time": "29.1 s",
    "porosity_3d": 0.4220, "coordination_number": 3.67, "contacts_at_force_chain_time": 31279,
    "peak_pressure": {"1": 3455.140, "3": 2170.029, "5": 1501.752, "7": 1232.434},
    "peak_pressure_test": {"1": 2845.540, "3": 1906.340, "5": 1679.017, "7": 1056.897}}})");
  if (sanitized()) patch.merge_patch(json{{"output", {{"force_chain_time", "0.5 s"}}}});
  const fs::path out = run_scaled_case("small_ball", sanitized() ? 0.3 : 1.0, 2, patch, "",
                                       sanitized() ? 35.0 / 60.0 : 1.0);
  check_silo_results(out);
  const json s = read_json(out / "summary.json");
  CHECK(s["paper"].contains("eq34_error_vs_test"));
  CHECK(s["paper"].contains("eq34_error_vs_test_100ms"));
  CHECK(s["paper"]["peak_pressure_points_note"].get<std::string>().find("0.03 m each") !=
        std::string::npos);
}

TEST_CASE("e2e: the small clump-and-dust silo fills, settles and discharges consistently",
          "[e2e]") {
  // A third of the bodies in a silo of 70 mm instead of 120 mm, so that the pack still covers
  // several pressure sections; the force chains are recorded 0.5 s after the opening, since this
  // small silo empties in a few seconds.
  // Under the sanitizers a quarter of the bodies in a 50 mm silo.
  const json patch = {{"output", {{"force_chain_time", "0.5 s"}}}};
  const fs::path out = run_scaled_case("small_clump", sanitized() ? 0.25 : 0.34, 2, patch,
                                       " --picture-format pdf", (sanitized() ? 25.0 : 35.0) / 60.0);
  check_silo_results(out);
  const json s = read_json(out / "summary.json");
  CHECK(s["filled"]["per_template"]["dust"]["count"].get<int>() > 0);
  CHECK_FALSE(s.contains("paper"));  // small_clump lists no paper values to compare with
  CHECK(s["multi_rate"]["substeps"].get<int>() > 1);  // the dust was sub-stepped
  CHECK(s["checks"]["kinematic_warnings"].get<int>() == 0);
  // --picture-format pdf: a PDF beside every cairo PNG.
  for (const char* name : {"static_pack", "force_chains"}) {
    std::ifstream pdf(out / "pictures" / (std::string(name) + ".pdf"), std::ios::binary);
    std::string head(5, '\0');
    pdf.read(head.data(), 5);
    CHECK(head == "%PDF-");
    CHECK(fs::exists(out / "pictures" / (std::string(name) + ".png")));
  }
}

TEST_CASE("e2e: check prints the derived quantities and bad input exits with 2", "[e2e]") {
  const fs::path dir = fs::temp_directory_path() / "grainflow_e2e_check";
  fs::create_directories(dir);
  const std::string ok_cmd =
      std::string(GRAINFLOW_BINARY) + " check '" +
      (fs::path(GRAINFLOW_SOURCE_DIR) / "cases" / "paper_clump.json").string() + "' > '" +
      (dir / "check.txt").string() + "'";
  REQUIRE(std::system(ok_cmd.c_str()) == 0);
  std::ifstream in(dir / "check.txt");
  const std::string text((std::istreambuf_iterator<char>(in)), {});
  CHECK(text.find("critical") != std::string::npos);
  CHECK(text.find("dust - dust contact") != std::string::npos);
  CHECK(text.find("inertia") != std::string::npos);

  json c = read_json(fs::path(GRAINFLOW_SOURCE_DIR) / "cases" / "small_ball.json");
  c["integration"]["time_step"] = "1 ms";  // above the 0.286 ms stable limit
  std::ofstream(dir / "fast.json") << c.dump();
  const std::string bad_cmd = std::string(GRAINFLOW_BINARY) + " check '" +
                              (dir / "fast.json").string() + "' 2> '" + (dir / "err.txt").string() +
                              "'";
  const int status = std::system(bad_cmd.c_str());
  CHECK(WEXITSTATUS(status) == 2);
  std::ifstream err(dir / "err.txt");
  const std::string message((std::istreambuf_iterator<char>(err)), {});
  CHECK(message.find("integration.time_step") != std::string::npos);
  CHECK(message.find("stable limit") != std::string::npos);
}

TEST_CASE("silo: a body that leaves the domain below the open outlet is discharged, not lost",
          "[e2e]") {
  // A grain can leave the outlet sideways fast enough to cross the domain's side before it
  // falls to the delete line (small_clump: 1.1 m/s, 50 mm out). Below the outlet it has left
  // the silo through it; anywhere else, leaving the domain is a loss.
  std::ifstream in(fs::path(GRAINFLOW_SOURCE_DIR) / "cases" / "small_ball.json");
  json c = json::parse(in);
  c["generation"][0]["count"] = 120;
  const gf::CaseDef def = gf::parse_case_text(c.dump(), "small_ball (120 disks)");
  gf::SiloLayout layout;
  gf::World world = gf::build_case_world(def, &layout);
  gf::SiloScenario scenario(world, def, layout);
  while (scenario.phase() != gf::Phase::discharge && scenario.phase() != gf::Phase::done)
    scenario.advance(500);
  REQUIRE(scenario.phase() == gf::Phase::discharge);
  INFO("discharge began at t = " << scenario.results().discharge_start_time << " s, step "
                                 << world.progress.step_count);
  const auto discharged = scenario.results().discharged_count;
  const auto lost = scenario.results().lost_count;
  const std::size_t bodies = world.bodies.size();
  REQUIRE(bodies >= 2);
  // Body 0 beside the domain, 10 mm below the outlet; body 1 above the domain's top.
  world.bodies.x[0] = world.settings.domain_min.x() - 0.01;
  world.bodies.y[0] = layout.outlet_y - 0.01;
  world.bodies.x[1] = 0.0;
  world.bodies.y[1] = world.settings.domain_max.y() + 0.01;
  for (std::size_t k : {0, 1})
    world.bodies.vx[k] = world.bodies.vy[k] = 0.0;
  scenario.advance(2);  // the teleport shows in the pebbles, then the rebuild finds them out
  CHECK(scenario.results().discharged_count >= discharged + 1);
  CHECK(scenario.results().lost_count == lost + 1);
  CHECK(world.bodies.size() <= bodies - 2);
}
