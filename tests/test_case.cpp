// Case files: the shipped cases parse, units convert, and every kind of error names its key.
#include <catch2/catch.hpp>
#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <numbers>
#include <stdexcept>
#include <string>
#include <vector>

#include "io/case.h"
#include "io/case_json.h"
#include "io/cli_numbers.h"

#ifndef GRAINFLOW_SOURCE_DIR
#define GRAINFLOW_SOURCE_DIR "."
#endif

namespace {

using nlohmann::json;

std::string case_file(const std::string& name) {
  return std::string(GRAINFLOW_SOURCE_DIR) + "/cases/" + name;
}

json read_json(const std::string& name) {
  std::ifstream in(case_file(name));
  REQUIRE(in.good());
  return json::parse(in);
}

// A plain run with two disk bodies on a floor wall.
json plain_case() {
  return json::parse(R"({
    "materials": {
      "ball": {"density": 1000, "kn": 1e5, "ks": 5e4, "friction": 0.5, "local_damping": 0.05},
      "wall": {"kn": 1e6, "ks": 5e5, "friction": 0.6}
    },
    "templates": {
      "disk": {"material": "ball", "pebbles": [[0, 0, 0.005]]},
      "grain": {"material": "ball",
                "pebbles": [[-0.00128, 0, 0.00172], [0, 0, 0.002], [0.00128, 0, 0.00172]]}
    },
    "walls": [{"name": "floor", "start": [-0.1, 0], "end": [0.1, 0], "material": "wall"}],
    "bodies": [
      {"template": "disk", "position": [0, 0.01]},
      {"template": "disk", "position": [0.02, 0.01]}
    ],
    "domain": {"min": [-0.2, -0.1], "max": [0.2, 0.3]},
    "run": {"duration": "0.1 s"}
  })");
}

json silo_case() {
  return read_json("small_ball.json");
}

struct Failure {
  std::string path;     // DefinitionError::path
  std::string message;  // what() without the path
  std::string what;
};

Failure failure_of(const json& j) {
  try {
    gf::parse_case(j, "cases/x.json");
  } catch (const gf::DefinitionError& e) {
    const std::string what = e.what();
    return {e.path, what.substr(std::min(what.size(), e.path.size() + 2)), what};
  }
  return {"(no error)", "", ""};
}

Failure failure_of_text(const std::string& text) {
  try {
    gf::parse_case_text(text, "cases/x.json");
  } catch (const gf::DefinitionError& e) {
    const std::string what = e.what();
    return {e.path, what.substr(std::min(what.size(), e.path.size() + 2)), what};
  }
  return {"(no error)", "", ""};
}

bool contains(const std::string& haystack, const std::string& needle) {
  return haystack.find(needle) != std::string::npos;
}

const gf::MaterialDef& material(const gf::CaseDef& c, const std::string& name) {
  for (const auto& m : c.world.materials) {
    if (m.name == name) return m;
  }
  FAIL("no material " << name);
  throw std::logic_error("unreachable");
}

const gf::TemplateDef& template_def(const gf::CaseDef& c, const std::string& name) {
  for (const auto& t : c.world.templates) {
    if (t.name == name) return t;
  }
  FAIL("no template " << name);
  throw std::logic_error("unreachable");
}

}  // namespace

// ----- Shipped cases ---------------------------------------------------------------------------

// The shipped paper cases and their literal-protocol twins: the same Tables 1 and 2, silo and
// paper values; they differ in the fill protocol and in the outlet calibrated for each.
struct Protocol {
  const char* file;
  const char* name;
  double fill_friction, size_spread, outlet_width;
};

TEST_CASE("paper_ball.json and paper_ball_literal.json follow Tables 1 and 2", "[case]") {
  for (const Protocol& pr :
       {Protocol{"paper_ball.json", "paper_ball", 0.43, 0.1, 0.0415},
        Protocol{"paper_ball_literal.json", "paper_ball_literal", 0.0, 0.0, 0.0435}}) {
    INFO(pr.file);
    const gf::CaseDef c = gf::load_case(case_file(pr.file));
    CHECK(c.name == pr.name);
    const auto& ball = material(c, "ball");
    CHECK(ball.normal_stiffness == 3.2e5);
    CHECK(ball.shear_stiffness == 1.6e5);
    CHECK(ball.density == 1000.0);
    CHECK(ball.friction == 0.43);
    CHECK(ball.local_damping == 0.05);
    const auto& wall = material(c, "wall");
    CHECK(wall.normal_stiffness == 3.2e6);
    CHECK(wall.shear_stiffness == 1.6e6);
    CHECK(wall.friction == 0.62);
    REQUIRE(c.world.pairs.size() == 1);
    CHECK(c.world.pairs[0].friction == 0.62);
    CHECK_FALSE(c.world.pairs[0].normal_stiffness.has_value());
    CHECK(c.world.stiffness_combination == gf::StiffnessCombination::series);
    const auto& t = template_def(c, "ball");
    REQUIRE(t.pebbles.size() == 1);
    CHECK(t.pebbles[0].radius == 0.0025);
    CHECK(t.material == "ball");
    REQUIRE(c.silo.has_value());
    CHECK(c.silo->half_width == 0.25);
    CHECK(c.silo->cylinder_height == 1.0);
    CHECK(c.silo->hopper_half_angle_deg == 60.0);
    CHECK(c.silo->outlet_width == pr.outlet_width);  // calibrated on 29.1 s (bench/RESULTS.md)
    CHECK(c.silo->sections_per_side == 10);
    CHECK(c.silo->wall_material == "wall");
    REQUIRE(c.generation.size() == 1);
    CHECK(c.generation[0].count == 23000);
    CHECK(c.generation[0].size_spread == pr.size_spread);
    CHECK(c.fill.mode == gf::FillMode::central);
    CHECK(c.fill.friction == pr.fill_friction);
    CHECK_FALSE(c.plain_run.has_value());
    CHECK(c.world.gravity[1] == -9.81);
    CHECK(c.world.damping_mode == gf::DampingMode::per_component);
    CHECK(c.world.damp_gravity);
    CHECK(c.output.force_chain_time == 2.4);
    CHECK(c.output.pressure_interval == 0.01);
    REQUIRE(c.output.circles.size() == 9);
    CHECK(c.output.circles[0].radius == 0.05);
    CHECK(c.output.circles[8].centre[0] == 0.15);
    CHECK(c.output.circles[8].centre[1] == 0.7);
    CHECK(c.output.relative_compaction == 0.0);
    CHECK(c.paper.storage_height == 0.994);
    CHECK(c.paper.discharge_time == 29.1);
    CHECK(c.paper.porosity_3d == 0.4220);
    CHECK(c.paper.coordination_number == 3.67);
    CHECK(c.paper.contacts_at_force_chain_time == 31279.0);
    using P = std::vector<std::pair<int, double>>;
    CHECK(c.paper.peak_pressure == P{{1, 3455.140}, {3, 2170.029}, {5, 1501.752}, {7, 1232.434}});
    CHECK(c.paper.peak_pressure_test ==
          P{{1, 2845.540}, {3, 1906.340}, {5, 1679.017}, {7, 1056.897}});
    // Domain derived from the silo: hopper depth (0.25 - outlet / 2) / tan 60 deg.
    const double depth = (0.25 - 0.5 * pr.outlet_width) / std::tan(60.0 * std::numbers::pi / 180.0);
    CHECK(c.world.domain_min[0] == Approx(-0.30));
    CHECK(c.world.domain_max[0] == Approx(0.30));
    CHECK(c.world.domain_min[1] == Approx(-depth - 0.1 - 0.05));
    CHECK(c.world.domain_max[1] == Approx(1.0 + 0.5 + 0.05));  // closed by the lid
  }
}

TEST_CASE("paper_clump.json and paper_clump_literal.json follow Tables 1 and 2", "[case]") {
  for (const Protocol& pr :
       {Protocol{"paper_clump.json", "paper_clump", 0.3, 0.1, 0.0415},
        Protocol{"paper_clump_literal.json", "paper_clump_literal", 0.0, 0.0, 0.0435}}) {
    INFO(pr.file);
    const gf::CaseDef c = gf::load_case(case_file(pr.file));
    CHECK(c.name == pr.name);
    CHECK(c.fill.friction == pr.fill_friction);
    CHECK(c.silo->outlet_width == pr.outlet_width);
    const auto& grain = material(c, "grain");
    CHECK(grain.normal_stiffness == 3.2e5);
    CHECK(grain.shear_stiffness == 1.6e5);
    CHECK(grain.friction == 0.3);
    CHECK(grain.density == 1000.0);
    const auto& dust = material(c, "dust");
    CHECK(dust.density == 2000.0);
    CHECK(dust.normal_stiffness == 3.2e6);
    CHECK(dust.shear_stiffness == 1.6e6);
    CHECK(dust.local_damping == 0.05);
    const auto& g = template_def(c, "grain");
    REQUIRE(g.pebbles.size() == 3);
    CHECK(g.pebbles[0].x == -0.00128);
    CHECK(g.pebbles[0].radius == 0.00172);
    CHECK(g.pebbles[1].radius == 0.002);
    CHECK(g.label == "grain");
    CHECK(template_def(c, "dust").pebbles[0].radius == 0.00025);
    REQUIRE(c.generation.size() == 2);
    CHECK(c.generation[0].template_name == "grain");
    CHECK(c.generation[0].count == 24676);
    CHECK(c.generation[0].size_spread == pr.size_spread);
    CHECK(c.generation[1].count == 2382);
    CHECK(c.generation[1].size_spread == 0.0);  // the dust keeps its 0.5 mm
    REQUIRE(c.world.pairs.size() == 2);
    for (const auto& p : c.world.pairs)
      CHECK(p.friction == 0.62);
    CHECK(c.paper.storage_height == 1.013);
    CHECK(c.paper.discharge_time == 31.4);
    CHECK(c.paper.porosity_3d == 0.3913);
    CHECK(c.paper.coordination_number == 4.66);
    CHECK(c.paper.contacts_at_force_chain_time == 61403.0);
    REQUIRE(c.paper.peak_pressure.size() == 4);
    CHECK(c.paper.peak_pressure[0] == std::pair<int, double>{1, 3027.398});
    CHECK(c.paper.peak_pressure[3] == std::pair<int, double>{7, 1123.435});
    CHECK(c.paper.peak_pressure_test[2] == std::pair<int, double>{5, 1679.017});
  }
}

TEST_CASE("the small cases parse", "[case]") {
  const gf::CaseDef ball = gf::load_case(case_file("small_ball.json"));
  CHECK(ball.silo->half_width == 0.06);
  CHECK(ball.silo->cylinder_height == 0.3);
  CHECK(ball.silo->outlet_width == 0.03);
  CHECK(ball.generation[0].count == 1500);
  CHECK(ball.generation[0].size_spread == 0.1);  // paper_ball's fill protocol
  CHECK(ball.fill.friction == 0.43);
  CHECK(ball.output.circles.size() == 9);
  CHECK(ball.output.circles[0].radius == 0.02);
  CHECK(material(ball, "ball").normal_stiffness == 3.2e5);
  const gf::CaseDef clump = gf::load_case(case_file("small_clump.json"));
  CHECK(clump.generation.size() == 2);
  CHECK(clump.generation[0].count == 1200);
  CHECK(clump.generation[1].count == 120);
  CHECK(clump.generation[0].size_spread == 0.1);  // paper_clump's fill protocol
  CHECK(clump.fill.friction == 0.3);
  CHECK(template_def(clump, "grain").pebbles.size() == 3);
  CHECK(clump.silo->half_width == 0.06);
}

TEST_CASE("defaults apply and the name comes from the file", "[case]") {
  const gf::CaseDef c = gf::parse_case(plain_case(), "cases/x.json");
  CHECK(c.name == "x");
  REQUIRE(c.plain_run.has_value());
  CHECK(c.plain_run->duration == 0.1);
  CHECK_FALSE(c.silo.has_value());
  CHECK(c.world.gravity == std::array<double, 2>{0.0, -9.81});
  CHECK(c.world.safety_factor == 0.5);
  CHECK_FALSE(c.world.time_step.has_value());
  CHECK(c.world.walls.size() == 1);
  CHECK(c.world.walls[0].motion == gf::WallMotion::fixed);
  CHECK(c.bodies.size() == 2);
  CHECK(c.world.domain_max[1] == 0.3);
  CHECK(material(c, "wall").density == 0.0);
  CHECK(material(c, "wall").local_damping == 0.0);
  CHECK(template_def(c, "disk").label == "disk");
  CHECK_FALSE(c.world.viscous.enabled);
}

// ----- Units -----------------------------------------------------------------------------------

TEST_CASE("unit strings convert to SI", "[case][units]") {
  json j = plain_case();
  j["templates"]["disk"]["pebbles"][0] = {"1 mm", "-2 cm", "5 mm"};
  j["materials"]["ball"]["density"] = "1 g/cm^3";
  j["materials"]["ball"]["kn"] = "0.32 MN/m";
  j["materials"]["ball"]["ks"] = "160 kN/m";
  j["bodies"][0]["angle"] = "90 deg";
  j["bodies"][0]["velocity"] = {"250 mm/s", "-1 m/s"};
  j["bodies"][0]["angular_velocity"] = "180 deg/s";
  j["bodies"][1]["angle"] = 0.5;
  j["bodies"][1]["position"] = {"20mm", "10 mm"};
  j["integration"] = {{"gravity", {0, "-9.81 m/s^2"}},
                      {"time_step", "10 us"},
                      {"skin", "0.5 mm"},
                      {"adaptive_skin_steps", 4}};
  j["run"]["duration"] = "250 ms";
  const gf::CaseDef c = gf::parse_case(j, "x.json");
  const auto& p = template_def(c, "disk").pebbles[0];
  CHECK(p.x == 0.001);
  CHECK(p.y == -0.02);
  CHECK(p.radius == 0.005);
  CHECK(material(c, "ball").density == 1000.0);
  CHECK(material(c, "ball").normal_stiffness == 3.2e5);
  CHECK(material(c, "ball").shear_stiffness == 1.6e5);
  CHECK(c.bodies[0].angle == Approx(std::numbers::pi / 2));
  CHECK(c.bodies[0].velocity[0] == 0.25);
  CHECK(c.bodies[0].angular_velocity == Approx(std::numbers::pi));
  CHECK(c.bodies[1].angle == 0.5);  // plain numbers are radians unless the key ends in _deg
  CHECK(c.bodies[1].position[0] == 0.02);
  CHECK(c.world.gravity[1] == -9.81);
  CHECK(c.world.time_step == 1e-5);
  CHECK(c.world.skin == 0.0005);
  CHECK(c.world.adaptive_skin_steps == 4);
  CHECK(c.plain_run->duration == 0.25);
  CHECK(gf::parse_case(plain_case(), "x.json").world.adaptive_skin_steps == 20);  // the default
  j["integration"]["adaptive_skin_steps"] = -1;
  CHECK_THROWS_WITH(gf::parse_case(j, "x.json"),
                    Catch::Contains("integration.adaptive_skin_steps"));
}

TEST_CASE("angles in _deg keys default to degrees", "[case][units]") {
  json j = silo_case();
  j["silo"]["hopper_half_angle_deg"] = "60 deg";
  CHECK(gf::parse_case(j, "x.json").silo->hopper_half_angle_deg == 60.0);
  j["silo"]["hopper_half_angle_deg"] = 45;
  CHECK(gf::parse_case(j, "x.json").silo->hopper_half_angle_deg == 45.0);
  j["silo"]["hopper_half_angle_deg"] = "1.0471975511965976 rad";
  CHECK(gf::parse_case(j, "x.json").silo->hopper_half_angle_deg == Approx(60.0));
  j["silo"]["hopper_half_angle_deg"] = 120;
  const Failure f = failure_of(j);
  CHECK(f.path == "silo.hopper_half_angle_deg");
  CHECK(contains(f.message, "(0, 90)"));
}

TEST_CASE("pressures, energies and times in other sections", "[case][units]") {
  json j = silo_case();
  j["paper"] = {{"peak_pressure", {{"1", "3 kPa"}, {"10", 2}, {"2", "1500 Pa"}}}};
  j["stages"]["settle"]["kinetic_energy_per_body"] = "2 uJ";
  j["output"]["pressure_interval"] = "20 ms";
  const gf::CaseDef c = gf::parse_case(j, "x.json");
  using P = std::vector<std::pair<int, double>>;
  CHECK(c.paper.peak_pressure == P{{1, 3000.0}, {2, 1500.0}, {10, 2.0}});
  CHECK(c.settle.kinetic_energy_per_body == 2e-6);
  CHECK(c.output.pressure_interval == 0.02);
}

TEST_CASE("a unit of the wrong dimension is rejected", "[case][units]") {
  json j = plain_case();
  j["materials"]["ball"]["kn"] = "5 mm";
  Failure f = failure_of(j);
  CHECK(f.path == "materials.ball.kn");
  CHECK(contains(f.message, "\"mm\" is a unit of length"));
  CHECK(contains(f.message, "N/m, kN/m, MN/m"));

  j = plain_case();
  j["materials"]["ball"]["density"] = "3 N/m";
  f = failure_of(j);
  CHECK(f.path == "materials.ball.density");
  CHECK(contains(f.message, "kg/m^3, g/cm^3"));

  j = plain_case();
  j["materials"]["ball"]["friction"] = "0.5 mm";
  f = failure_of(j);
  CHECK(f.path == "materials.ball.friction");
  CHECK(contains(f.message, "no unit"));

  j = plain_case();
  j["bodies"][0]["position"][1] = "1 furlong";
  f = failure_of(j);
  CHECK(f.path == "bodies[0].position[1]");
  CHECK(contains(f.message, "unknown unit \"furlong\""));
  CHECK(contains(f.message, "m, cm, mm, um"));

  j = plain_case();
  j["run"]["duration"] = "5";
  f = failure_of(j);
  CHECK(f.path == "run.duration");
  CHECK(contains(f.message, "has no unit"));

  j = plain_case();
  j["run"]["duration"] = "fast s";
  f = failure_of(j);
  CHECK(f.path == "run.duration");
  CHECK(contains(f.message, "cannot read"));

  j = plain_case();
  j["bodies"][0]["angle"] = "1 m";
  CHECK(failure_of(j).path == "bodies[0].angle");
}

// ----- Error classes ---------------------------------------------------------------------------

TEST_CASE("unknown keys are rejected at every level", "[case][errors]") {
  json j = plain_case();
  j["materialz"] = json::object();
  Failure f = failure_of(j);
  CHECK(f.path == "materialz");
  CHECK(contains(f.message, "unknown key"));
  CHECK(contains(f.message, "did you mean \"materials\"?"));

  j = plain_case();
  j["materials"]["ball"]["frction"] = 0.4;
  f = failure_of(j);
  CHECK(f.path == "materials.ball.frction");
  CHECK(contains(f.message, "did you mean \"friction\"?"));

  j = plain_case();
  j["templates"]["disk"]["pebbles"][0] = {{"r", 0.005}, {"z", 0}};
  CHECK(failure_of(j).path == "templates.disk.pebbles[0].z");

  j = plain_case();
  j["walls"][0]["motion"] = {{"type", "fixed"}, {"spin", 1}};
  CHECK(failure_of(j).path == "walls[0].motion.spin");

  j = plain_case();
  j["integration"] = {{"dt", 1e-5}};
  CHECK(failure_of(j).path == "integration.dt");

  j = silo_case();
  j["stages"]["fill"]["speed"] = 1;
  CHECK(failure_of(j).path == "stages.fill.speed");

  j = silo_case();
  j["output"]["circles"][0]["center"] = {0, 0};
  f = failure_of(j);
  CHECK(f.path == "output.circles[0].center");
  CHECK(contains(f.message, "did you mean \"centre\"?"));

  j = silo_case();
  j["silo"]["height"] = 1;
  CHECK(failure_of(j).path == "silo.height");

  j = silo_case();
  j["paper"] = {{"porosity", 0.4}};
  CHECK(failure_of(j).path == "paper.porosity");

  j = plain_case();
  j["contact"] = {{"viscous", {{"ratio", 0.1}}}};
  CHECK(failure_of(j).path == "contact.viscous.ratio");
}

TEST_CASE("wrong types are rejected", "[case][errors]") {
  json j = plain_case();
  j["materials"]["ball"]["kn"] = true;
  Failure f = failure_of(j);
  CHECK(f.path == "materials.ball.kn");
  CHECK(contains(f.message, "(got a boolean)"));

  j = plain_case();
  j["templates"]["disk"]["pebbles"] = "one";
  f = failure_of(j);
  CHECK(f.path == "templates.disk.pebbles");
  CHECK(contains(f.message, "must be an array"));

  j = plain_case();
  j["materials"]["ball"] = json::array();
  CHECK(failure_of(j).path == "materials.ball");

  j = plain_case();
  j["walls"] = json::object();
  CHECK(failure_of(j).path == "walls");

  j = plain_case();
  j["integration"] = {{"damp_gravity", "yes"}};
  CHECK(failure_of(j).path == "integration.damp_gravity");

  j = plain_case();
  j["bodies"][0]["position"] = {0};
  f = failure_of(j);
  CHECK(f.path == "bodies[0].position");
  CHECK(contains(f.message, "[x, y]"));

  j = plain_case();
  j["templates"]["disk"]["pebbles"][0] = {0, 0.005};
  CHECK(failure_of(j).path == "templates.disk.pebbles[0]");

  j = plain_case();
  j["name"] = 3;
  CHECK(failure_of(j).path == "name");

  j = silo_case();
  j["generation"][0]["count"] = 2.5;
  f = failure_of(j);
  CHECK(f.path == "generation[0].count");
  CHECK(contains(f.message, "must be an integer"));

  j = silo_case();
  j["generation"][0]["count"] = "1500";
  CHECK(failure_of(j).path == "generation[0].count");

  j = silo_case();
  j["generation"][0]["count"] = 1500.0;  // an integral float is accepted
  CHECK(gf::parse_case(j, "x.json").generation[0].count == 1500);

  CHECK(failure_of(json::array()).path == "(top level)");
}

TEST_CASE("missing required keys are reported with their path", "[case][errors]") {
  json j = plain_case();
  j["materials"]["ball"].erase("kn");
  Failure f = failure_of(j);
  CHECK(f.what == "materials.ball.kn: required key is missing");

  j = plain_case();
  j.erase("materials");
  CHECK(failure_of(j).path == "materials");

  j = plain_case();
  j["walls"][0].erase("material");
  CHECK(failure_of(j).path == "walls[0].material");

  j = plain_case();
  j["templates"]["disk"].erase("pebbles");
  CHECK(failure_of(j).path == "templates.disk.pebbles");

  j = plain_case();
  j["bodies"][1].erase("position");
  CHECK(failure_of(j).path == "bodies[1].position");

  j = plain_case();
  j.erase("domain");
  CHECK(failure_of(j).path == "domain");

  j = plain_case();
  j.erase("run");
  CHECK(failure_of(j).path == "stages");

  j = silo_case();
  j.erase("silo");
  CHECK(failure_of(j).path == "silo");

  j = silo_case();
  j["silo"].erase("wall_material");
  CHECK(failure_of(j).path == "silo.wall_material");

  j = plain_case();
  j["walls"][0]["motion"] = {{"type", "translate"}};
  CHECK(failure_of(j).path == "walls[0].motion.velocity");

  j = plain_case();
  j["walls"][0]["motion"] = {{"type", "rotate"}, {"angular_velocity", 1}};
  CHECK(failure_of(j).path == "walls[0].motion.pivot");
}

TEST_CASE("stiffness, density and radius must be positive", "[case][errors]") {
  json j = plain_case();
  j["materials"]["ball"]["kn"] = -3;
  CHECK(failure_of(j).what == "materials.ball.kn: must be positive (got -3)");

  j = plain_case();
  j["materials"]["wall"]["ks"] = 0;
  CHECK(failure_of(j).what == "materials.wall.ks: must be positive (got 0)");

  j = plain_case();
  j["materials"]["ball"]["density"] = "-1 g/cm^3";
  CHECK(failure_of(j).what == "materials.ball.density: must be positive (got -1 g/cm^3)");

  j = plain_case();
  j["templates"]["grain"]["pebbles"][2][2] = 0;
  CHECK(failure_of(j).what == "templates.grain.pebbles[2].r: must be positive (got 0)");

  j = plain_case();
  j["templates"]["disk"]["pebbles"][0] = {{"x", 0}, {"r", "-1 mm"}};
  CHECK(failure_of(j).path == "templates.disk.pebbles[0].r");

  j = silo_case();
  j["silo"]["half_width"] = 0;
  CHECK(failure_of(j).path == "silo.half_width");

  j = plain_case();
  j["contact"] = {{"pairs", {{{"materials", {"ball", "wall"}}, {"kn", -1}}}}};
  CHECK(failure_of(j).path == "contact.pairs[0].kn");

  j = plain_case();
  j["run"]["duration"] = 0;
  CHECK(failure_of(j).path == "run.duration");

  j = plain_case();
  j["integration"] = {{"time_step", "-1 us"}};
  CHECK(failure_of(j).path == "integration.time_step");
}

TEST_CASE("damping must be in [0, 1) and friction in [0, 10]", "[case][errors]") {
  json j = plain_case();
  j["materials"]["ball"]["local_damping"] = 1;
  CHECK(failure_of(j).what == "materials.ball.local_damping: must be in [0, 1) (got 1)");

  j = plain_case();
  j["materials"]["ball"]["local_damping"] = -0.1;
  CHECK(failure_of(j).path == "materials.ball.local_damping");

  j = plain_case();
  j["contact"] = {{"viscous", {{"normal_ratio", 1.5}}}};
  CHECK(failure_of(j).path == "contact.viscous.normal_ratio");

  j = plain_case();
  j["materials"]["ball"]["friction"] = -0.1;
  CHECK(failure_of(j).what ==
        "materials.ball.friction: must be in [0, 10] (a Coulomb friction coefficient) (got -0.1)");

  j = plain_case();
  j["contact"] = {{"pairs", {{{"materials", {"ball", "wall"}}, {"friction", -1}}}}};
  CHECK(failure_of(j).path == "contact.pairs[0].friction");

  j = silo_case();
  j["stages"]["fill"]["friction"] = -0.5;
  CHECK(failure_of(j).path == "stages.fill.friction");

  j = silo_case();
  j["generation"][0]["size_spread"] = 1;
  CHECK(failure_of(j).path == "generation[0].size_spread");
}

TEST_CASE("unknown material and template names list the known ones", "[case][errors]") {
  json j = plain_case();
  j["walls"][0]["material"] = "steel";
  CHECK(failure_of(j).what == "walls[0].material: unknown material \"steel\" (known: ball, wall)");

  j = plain_case();
  j["templates"]["disk"]["material"] = "rubber";
  CHECK(failure_of(j).path == "templates.disk.material");

  j = plain_case();
  j["contact"] = {{"pairs", {{{"materials", {"ball", "steel"}}, {"friction", 0.2}}}}};
  CHECK(failure_of(j).path == "contact.pairs[0].materials[1]");

  j = silo_case();
  j["silo"]["wall_material"] = "steel";
  CHECK(failure_of(j).path == "silo.wall_material");

  j = plain_case();
  j["bodies"][1]["template"] = "pebble";
  CHECK(failure_of(j).what ==
        "bodies[1].template: unknown template \"pebble\" (known: disk, grain)");

  j = silo_case();
  j["generation"][0]["template"] = "disk";
  CHECK(failure_of(j).path == "generation[0].template");

  // A template needs a material with a density.
  j = plain_case();
  j["templates"]["disk"]["material"] = "wall";
  Failure f = failure_of(j);
  CHECK(f.path == "templates.disk.material");
  CHECK(contains(f.message, "no density"));
}

TEST_CASE("duplicate names are rejected", "[case][errors]") {
  json j = plain_case();
  j["walls"].push_back(j["walls"][0]);
  Failure f = failure_of(j);
  CHECK(f.path == "walls[1].name");
  CHECK(contains(f.message, "also walls[0]"));

  j = plain_case();
  j["contact"] = {{"pairs",
                   {{{"materials", {"ball", "wall"}}, {"friction", 0.6}},
                    {{"materials", {"wall", "ball"}}, {"friction", 0.5}}}}};
  f = failure_of(j);
  CHECK(f.path == "contact.pairs[1].materials");
  CHECK(contains(f.message, "contact.pairs[0]"));

  j = silo_case();
  j["generation"].push_back(j["generation"][0]);
  CHECK(failure_of(j).path == "generation[1].template");

  // Duplicate keys in the text (nlohmann alone would keep the last one).
  f = failure_of_text(R"({"materials": {"ball": {"kn": 1}, "ball": {"kn": 2}}})");
  CHECK(f.path == "materials.ball");
  CHECK(contains(f.message, "duplicate key"));
  CHECK(failure_of_text(R"({"walls": [{"name": "a"}, {"name": "b", "name": "c"}]})").path ==
        "walls[1].name");
  CHECK(failure_of_text(R"({"x": [1, [2, 3], {"y": 1, "y": 2}]})").path == "x[2].y");

  j = plain_case();
  j["materials"]["bad name"] = j["materials"]["ball"];
  CHECK(failure_of(j).path == "materials.bad name");
}

TEST_CASE("bad enum strings list the choices", "[case][errors]") {
  json j = plain_case();
  j["contact"] = {{"stiffness_combination", "parallel"}};
  CHECK(failure_of(j).what ==
        "contact.stiffness_combination: bad value \"parallel\" (one of: series, contact)");

  j = plain_case();
  j["integration"] = {{"damping_mode", "scalar"}};
  CHECK(failure_of(j).path == "integration.damping_mode");

  j = plain_case();
  j["walls"][0]["motion"] = {{"type", "spin"}};
  CHECK(failure_of(j).path == "walls[0].motion.type");

  j = silo_case();
  j["stages"]["fill"]["mode"] = "pour";
  Failure f = failure_of(j);
  CHECK(f.path == "stages.fill.mode");
  CHECK(contains(f.message, "central, rain"));
}

TEST_CASE("overlapping explicit bodies are an error unless allowed", "[case][errors]") {
  json j = plain_case();
  j["bodies"][1]["position"] = {0.009, 0.01};
  Failure f = failure_of(j);
  CHECK(f.path == "bodies[1]");
  CHECK(contains(f.message, "overlaps bodies[0]"));

  j["allow_initial_overlap"] = true;
  CHECK(gf::parse_case(j, "x.json").allow_initial_overlap);

  j = plain_case();
  j["bodies"][1]["position"] = {0.01, 0.01};  // touching is fine
  CHECK_NOTHROW(gf::parse_case(j, "x.json"));

  j = plain_case();
  j["bodies"].push_back({{"template", "disk"}, {"position", {-0.005, 0.015}}});
  f = failure_of(j);
  CHECK(f.path == "bodies[2]");
  CHECK(contains(f.message, "overlaps bodies[0]"));
}

TEST_CASE("overlap uses the template's union centroid and the body angle", "[case][errors]") {
  json j = plain_case();
  // Two equal pebbles 3 mm apart: the centroid is midway, so the pebbles sit at +-1.5 mm.
  j["templates"]["pair"] = {{"material", "ball"}, {"pebbles", {{0, 0, 0.002}, {0.003, 0, 0.002}}}};
  j["templates"]["small"] = {{"material", "ball"}, {"pebbles", {{0, 0, 0.002}}}};
  j["bodies"] = {{{"template", "pair"}, {"position", {0, 0.05}}},
                 {{"template", "small"}, {"position", {0.0055, 0.05}}}};
  CHECK_NOTHROW(gf::parse_case(j, "x.json"));  // exactly touching: 0.0055 - 0.0015 = 0.004
  j["bodies"][1]["position"] = {0.0054, 0.05};
  CHECK(failure_of(j).path == "bodies[1]");

  // Turned by 90 deg the pebbles are at (0, +-1.5 mm).
  j["bodies"][0]["angle"] = "90 deg";
  j["bodies"][1]["position"] = {0.0045, 0.0515};
  CHECK_NOTHROW(gf::parse_case(j, "x.json"));
  j["bodies"][1]["position"] = {0.0035, 0.0515};
  CHECK(failure_of(j).path == "bodies[1]");

  // Unequal pebbles: compare with a numerical centroid of the union.
  const double r0 = 0.002, r1 = 0.0012, x1 = 0.0025;
  double area = 0.0, moment = 0.0;
  const int n = 1200;
  const double x_lo = -r0, x_hi = x1 + r1, y_lo = -r0, y_hi = r0;
  for (int a = 0; a < n; ++a) {
    for (int b = 0; b < n; ++b) {
      const double x = x_lo + (a + 0.5) * (x_hi - x_lo) / n;
      const double y = y_lo + (b + 0.5) * (y_hi - y_lo) / n;
      if (x * x + y * y < r0 * r0 || (x - x1) * (x - x1) + y * y < r1 * r1) {
        area += 1.0;
        moment += x;
      }
    }
  }
  const double centroid = moment / area;
  j["templates"]["pair"]["pebbles"] = {{0, 0, r0}, {x1, 0, r1}};
  j["bodies"][0]["angle"] = 0;
  // The big pebble's centre sits at -centroid: put the small body just clear of its left edge.
  j["bodies"][1]["position"] = {-centroid - r0 - 0.002 - 2e-6, 0.05};
  CHECK_NOTHROW(gf::parse_case(j, "x.json"));
  j["bodies"][1]["position"] = {-centroid - r0 - 0.002 + 2e-6, 0.05};
  CHECK(failure_of(j).path == "bodies[1]");
}

TEST_CASE("geometric sanity checks", "[case][errors]") {
  json j = plain_case();
  j["walls"][0]["end"] = j["walls"][0]["start"];
  Failure f = failure_of(j);
  CHECK(f.path == "walls[0]");
  CHECK(contains(f.message, "zero length"));

  j = plain_case();
  j["domain"]["max"] = {0.2, -0.1};
  f = failure_of(j);
  CHECK(f.path == "domain");
  CHECK(contains(f.message, "min must be below max"));

  j = silo_case();
  j["silo"]["outlet_width"] = "130 mm";
  f = failure_of(j);
  CHECK(f.path == "silo.outlet_width");
  CHECK(contains(f.message, "narrower than the cylinder"));

  j = silo_case();
  j["stages"]["fill"]["inlet_width"] = 0.5;
  CHECK(failure_of(j).path == "stages.fill.inlet_width");

  j = silo_case();
  j["generation"][0]["count"] = 0;
  CHECK(failure_of(j).what == "generation[0].count: must be positive (got 0)");

  j = silo_case();
  j["generation"][0]["count"] = -5;
  CHECK(failure_of(j).path == "generation[0].count");

  j = silo_case();
  j["silo"]["sections_per_side"] = 0;
  CHECK(failure_of(j).path == "silo.sections_per_side");

  j = plain_case();
  j["bodies"][0]["position"] = {0.5, 0.0};
  f = failure_of(j);
  CHECK(f.path == "bodies[0].position");
  CHECK(contains(f.message, "outside the domain"));

  j = plain_case();
  j["templates"]["grain"]["pebbles"][2] = {0.01, 0, 0.00172};
  f = failure_of(j);
  CHECK(f.path == "templates.grain.pebbles[2]");
  CHECK(contains(f.message, "does not overlap"));

  j = plain_case();
  j["templates"]["disk"]["pebbles"] = json::array();
  CHECK(failure_of(j).path == "templates.disk.pebbles");

  j = silo_case();
  j["stages"]["fill"]["drop_height"] = "-1 mm";
  CHECK(failure_of(j).path == "stages.fill.drop_height");

  j = silo_case();
  j["stages"]["settle"]["min_time"] = "30 s";
  CHECK(failure_of(j).path == "stages.settle.min_time");

  j = plain_case();
  j["integration"] = {{"safety_factor", 1.5}};
  CHECK(failure_of(j).path == "integration.safety_factor");

  j = silo_case();
  j["paper"] = {{"peak_pressure", {{"one", 100}}}};
  CHECK(failure_of(j).path == "paper.peak_pressure.one");
}

TEST_CASE("stages and run exclude each other", "[case][errors]") {
  json j = plain_case();
  j["stages"] = json::object();
  CHECK(failure_of(j).path == "run");

  j = plain_case();
  j["generation"] = {{{"template", "disk"}, {"count", 10}}};
  CHECK(failure_of(j).path == "generation");

  j = plain_case();
  j["silo"] = silo_case()["silo"];
  j["silo"]["wall_material"] = "wall";
  CHECK(failure_of(j).path == "silo");

  j = silo_case();
  j.erase("generation");
  CHECK(failure_of(j).path == "generation");

  j = silo_case();
  j["generation"] = json::array();
  CHECK(failure_of(j).path == "generation");

  j = silo_case();
  j["stages"] = json::object();  // all stages take their defaults
  const gf::CaseDef c = gf::parse_case(j, "x.json");
  CHECK(c.fill.max_time == gf::FillDef{}.max_time);
  CHECK(c.discharge.stop_after_idle == gf::DischargeDef{}.stop_after_idle);

  j = silo_case();
  j["domain"] = {{"min", {-1, -1}}, {"max", {1, 2}}};
  CHECK(gf::parse_case(j, "x.json").world.domain_max[1] == 2.0);
}

TEST_CASE("contact-level stiffness needs every mixed pair", "[case]") {
  json j = plain_case();
  j["contact"] = {{"stiffness_combination", "contact"}};
  Failure f = failure_of(j);
  CHECK(f.path == "contact.pairs");
  CHECK(contains(f.message, "ball-wall"));

  j["contact"]["pairs"] = {{{"materials", {"wall", "ball"}}, {"kn", "2e5 N/m"}, {"ks", 1e5}}};
  const gf::CaseDef c = gf::parse_case(j, "x.json");
  CHECK(c.world.stiffness_combination == gf::StiffnessCombination::contact);
  CHECK(c.world.pairs[0].normal_stiffness == 2e5);
  CHECK_FALSE(c.world.pairs[0].friction.has_value());

  j["contact"]["pairs"] = {{{"materials", {"wall", "ball"}}}};
  CHECK(failure_of(j).path == "contact.pairs[0]");

  // Only pairs that can meet: a second wall material needs no wall-wall pair, but needs ball-steel.
  j["contact"]["pairs"] = {{{"materials", {"wall", "ball"}}, {"kn", 2e5}, {"ks", 1e5}}};
  j["materials"]["steel"] = j["materials"]["wall"];
  CHECK_NOTHROW(gf::parse_case(j, "x.json"));
  j["walls"].push_back(
      {{"name", "side"}, {"start", {0.1, 0}}, {"end", {0.1, 0.1}}, {"material", "steel"}});
  f = failure_of(j);
  CHECK(f.path == "contact.pairs");
  CHECK(contains(f.message, "missing: ball-steel"));
  CHECK_FALSE(contains(f.message, "steel-wall"));
}

TEST_CASE("viscous damping from ratios or restitution", "[case]") {
  json j = plain_case();
  j["contact"] = {{"viscous", {{"restitution", 0.5}}}};
  gf::CaseDef c = gf::parse_case(j, "x.json");
  CHECK(c.world.viscous.enabled);
  // The ratio that gives e = 0.5 under the engine's no-tension dashpot (test_contact_law.cpp).
  CHECK(c.world.viscous.normal_ratio == Approx(0.2552756376486518));
  CHECK(c.world.viscous.shear_ratio == 0.0);

  j["contact"]["viscous"]["shear_ratio"] = 0.1;
  c = gf::parse_case(j, "x.json");
  CHECK(c.world.viscous.shear_ratio == 0.1);

  j["contact"]["viscous"] = {{"restitution", 1}, {"shear_restitution", 0.5}};
  c = gf::parse_case(j, "x.json");
  CHECK(c.world.viscous.normal_ratio == 0.0);
  CHECK(c.world.viscous.shear_ratio == Approx(0.2552756376486518));

  j["contact"]["viscous"] = {{"restitution", 0}};
  CHECK(failure_of(j).path == "contact.viscous.restitution");
  j["contact"]["viscous"] = {{"restitution", 0.5}, {"normal_ratio", 0.2}};
  CHECK(failure_of(j).path == "contact.viscous.restitution");
  j["contact"]["viscous"] = {{"normal_ratio", 0.2}, {"shear_ratio", 0.1}};
  c = gf::parse_case(j, "x.json");
  CHECK(c.world.viscous.normal_ratio == 0.2);
}

TEST_CASE("wall motion", "[case]") {
  json j = plain_case();
  j["walls"][0]["motion"] = {
      {"type", "rotate"}, {"angular_velocity", "90 deg/s"}, {"pivot", {0, "10 mm"}}};
  j["walls"][0]["group"] = "outlet_plate";
  gf::CaseDef c = gf::parse_case(j, "x.json");
  CHECK(c.world.walls[0].motion == gf::WallMotion::rotate);
  CHECK(c.world.walls[0].angular_velocity == Approx(std::numbers::pi / 2));
  CHECK(c.world.walls[0].pivot[1] == 0.01);
  CHECK(c.world.walls[0].group == "outlet_plate");

  j["walls"][0]["motion"] = {{"type", "translate"}, {"velocity", {"-5 mm/s", 0}}};
  c = gf::parse_case(j, "x.json");
  CHECK(c.world.walls[0].velocity[0] == -0.005);

  j["walls"][0]["motion"] = {{"type", "fixed"}, {"velocity", {1, 0}}};
  Failure f = failure_of(j);
  CHECK(f.path == "walls[0].motion.velocity");
  CHECK(contains(f.message, "only for motion type"));

  j["walls"][0]["motion"] = {{"type", "translate"}, {"velocity", {1, 0}}, {"pivot", {0, 0}}};
  CHECK(failure_of(j).path == "walls[0].motion.pivot");
}

// ----- JSON text -------------------------------------------------------------------------------

TEST_CASE("syntax errors carry line:column", "[case][syntax]") {
  Failure f = failure_of_text("{\n  \"materials\": {\n    \"ball\": {\"kn\": 1e5,}\n  }\n}\n");
  CHECK(f.path == "3:24");
  CHECK(contains(f.message, "JSON syntax error"));

  f = failure_of_text("{\"run\": {\"duration\": 1}");
  CHECK(f.path == "1:24");  // just past the last character

  // Columns count characters, not bytes.
  f = failure_of_text("{\"d\\u00e9\": \"\xc3\xa9\xc3\xa9\", x}");
  CHECK(f.path == "1:19");

  f = failure_of_text("\n\n   nonsense");
  CHECK(f.path.rfind("3:", 0) == 0);

  CHECK(failure_of_text("[]").path == "(top level)");
}

TEST_CASE("load_case reports unreadable files and parses text", "[case]") {
  CHECK_THROWS_AS(gf::load_case("/nonexistent/case.json"), std::runtime_error);
  const std::string text = plain_case().dump(2);
  CHECK(gf::parse_case_text(text, "dir/plain.json").name == "plain");
}

TEST_CASE("Command-line numbers: the whole argument is the number, or it is refused by name",
          "[case]") {
  using gf::cli::real_number;
  using gf::cli::whole_number;
  CHECK(whole_number("2", "--threads", 1, 4096) == 2);
  CHECK(whole_number("0", "--skin-steps", 0) == 0);
  CHECK(whole_number("-3", "--x") == -3);
  // std::stoi took the digits of these and ignored the rest; stoull wrapped "-5" to 2^64 - 5.
  for (const char* bad : {"2x", "2 ", " 2", "+2", "1e3", "2.5", "", "-", "0x10", "--1"}) {
    INFO("'" << bad << "'");
    CHECK_THROWS_WITH(whole_number(bad, "--threads"),
                      Catch::Contains("--threads") && Catch::Contains("whole number"));
  }
  CHECK_THROWS_WITH(whole_number("0", "--threads", 1, 4096),
                    Catch::Contains("from 1 to 4096, got 0"));
  CHECK_THROWS_WITH(whole_number("-5", "--steps", 1), Catch::Contains("from 1 up, got -5"));
  CHECK_THROWS_WITH(whole_number("99999999999999999999", "--steps"),
                    Catch::Contains("whole number"));
  CHECK(real_number("0.5", "--skins") == 0.5);
  CHECK(real_number("1e-3", "--skins") == 1e-3);
  CHECK(real_number("-2", "--x") == -2.0);
  for (const char* bad : {"0.5mm", "1e-3 m", " 1", "", "nan", "inf", "1e999", "1,5", "0x10"}) {
    INFO("'" << bad << "'");
    CHECK_THROWS_WITH(real_number(bad, "--skins"),
                      Catch::Contains("--skins") && Catch::Contains("plain number"));
  }
}
