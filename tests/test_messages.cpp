// What a user reads: the command line's messages and exit codes, the refusals of cases that
// cannot fit or hold implausible values, the README's example messages, and the summary.json
// schema (cases/summary_schema.md).
#include <sys/wait.h>
#include <unistd.h>

#include <catch2/catch.hpp>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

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

std::string read_file(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

fs::path work_dir(const std::string& name) {
  const fs::path dir =
      fs::temp_directory_path() / ("grainflow_messages_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

struct Result {
  int code = -1;
  std::string out, err;
};

// Runs the binary in `dir` with the arguments (through the shell); stdout and stderr captured.
Result grainflow(const fs::path& dir, const std::string& args) {
  const std::string command = "cd '" + dir.string() + "' && " + GRAINFLOW_BINARY + " " + args +
                              " > stdout.txt 2> stderr.txt";
  INFO(command);
  const int status = std::system(command.c_str());
  REQUIRE(WIFEXITED(status));
  return {WEXITSTATUS(status), read_file(dir / "stdout.txt"), read_file(dir / "stderr.txt")};
}

json small_ball() {
  return json::parse(read_file(fs::path(GRAINFLOW_SOURCE_DIR) / "cases" / "small_ball.json"));
}

std::string first_line(const std::string& s) {
  return s.substr(0, s.find('\n'));
}

}  // namespace

TEST_CASE("messages: options without their value, a file as --out, a missing plot folder",
          "[messages]") {
  const fs::path dir = work_dir("cli");
  std::ofstream(dir / "case.json") << small_ball().dump();
  for (const char* option : {"--threads", "--out", "--picture-format", "--checkpoint-every"}) {
    const Result r = grainflow(dir, std::string("run case.json ") + option);
    CHECK(r.code == 2);
    CHECK(first_line(r.err) == std::string("grainflow: option ") + option + " needs a value");
  }
  std::ofstream(dir / "a_file") << "not a folder\n";
  Result r = grainflow(dir, "run case.json --out a_file");
  CHECK(r.code == 2);
  CHECK(r.err == "grainflow: --out a_file: exists and is not a folder\n");
  r = grainflow(dir, "plot no_such_run");
  CHECK(r.code == 2);
  // The real cause only: no word of matplotlib.
  CHECK(r.err == "grainflow: plot: no_such_run is not a folder (give a run's output folder)\n");
}

TEST_CASE("messages: a generation that cannot fit into its silo is refused before it runs",
          "[messages]") {
  const fs::path dir = work_dir("capacity");
  json c = small_ball();
  c["generation"][0]["count"] = 100000;
  std::ofstream(dir / "big.json") << c.dump();
  const Result r = grainflow(dir, "check big.json");
  CHECK(r.code == 2);
  // 100000 disks of 5 mm +-10 % are 1.97 m^2 (pi r^2 x (1 + 0.1^2 / 3) each); the 120 mm silo
  // holds 0.056 m^2 up to its walls' top.
  CHECK(first_line(r.err) ==
        "big.json: generation: 100000 bodies of 1.97 m^2 in all cannot fit into the silo: its "
        "interior up to the top of its walls (silo.cylinder_height + silo.extra_wall_height = "
        "0.45 m, silo.half_width = 0.06 m, the hopper included) is 0.05595 m^2, which holds at "
        "most 0.04812 m^2 of bodies at a packing fraction of 0.86; use fewer bodies or a larger "
        "silo");
  // Every shipped case fits.
  for (const auto& entry : fs::directory_iterator(fs::path(GRAINFLOW_SOURCE_DIR) / "cases")) {
    if (entry.path().extension() != ".json") continue;
    const Result ok = grainflow(dir, "check '" + entry.path().string() + "'");
    INFO(entry.path() << ": " << ok.err);
    CHECK(ok.code == 0);
  }
}

TEST_CASE("messages: implausible values are refused with the key and the range", "[messages]") {
  struct Bad {
    const char* pointer;  // JSON pointer into small_ball.json
    json value;
    const char* message;
  };
  const std::vector<Bad> bad = {
      {"/integration/gravity/1", -1e300,
       "integration.gravity[1]: must be within +-1000 m/s^2 (the plausible range of an "
       "acceleration; cases/README.md) (got -1e300)"},
      {"/materials/ball/friction", 1e300,
       "materials.ball.friction: must be in [0, 10] (a Coulomb friction coefficient) (got 1e300)"},
      {"/materials/ball/friction", -0.1,
       "materials.ball.friction: must be in [0, 10] (a Coulomb friction coefficient) (got -0.1)"},
      {"/output/circles/0/radius", 1e300,
       "output.circles[0].radius: must be within +-1000 m (the plausible range of a length; "
       "cases/README.md) (got 1e300)"},
      {"/materials/ball/kn", "3.2e15 N/m",
       "materials.ball.kn: must be within +-1e12 N/m (the plausible range of a stiffness; "
       "cases/README.md) (got \"3.2e15 N/m\")"},
      {"/materials/ball/density", 2e6,
       "materials.ball.density: must be within +-1e5 kg/m^3 (the plausible range of a density; "
       "cases/README.md) (got 2e6)"},
  };
  for (const Bad& b : bad) {
    json c = small_ball();
    c[json::json_pointer(b.pointer)] = b.value;
    INFO(b.pointer);
    try {
      gf::parse_case_text(c.dump(), "x.json");
      FAIL("accepted");
    } catch (const gf::DefinitionError& e) {
      CHECK(std::string(e.what()) == b.message);
    }
  }
  // A circle that does not lie inside the silo.
  const fs::path dir = work_dir("circle");
  json c = small_ball();
  c["output"]["circles"][0]["radius"] = 0.1;
  std::ofstream(dir / "c.json") << c.dump();
  const Result r = grainflow(dir, "check c.json");
  CHECK(r.code == 2);
  CHECK(first_line(r.err) ==
        "c.json: output.circles[0]: the circle (centre [-0.035, 0.05] m, radius 0.1 m) must lie "
        "inside the silo: |x| + radius <= silo.half_width = 0.06 m, and between the outlet "
        "(y = -0.02598 m) and the top of the walls (y = 0.45 m)");
}

TEST_CASE("messages: numbers are shown in a short form", "[messages]") {
  CHECK(gf::short_number(-3.2e5) == "-3.2e5");
  CHECK(gf::short_number(1e300) == "1e300");
  CHECK(gf::short_number(1e-6) == "1e-6");
  CHECK(gf::short_number(2.5e-5) == "2.5e-5");
  CHECK(gf::short_number(0.43) == "0.43");
  CHECK(gf::short_number(12345.5) == "12345.5");
  CHECK(gf::short_number(-3.0) == "-3");
  CHECK(gf::short_number(0.0) == "0");
}

TEST_CASE("messages: the README's example messages are what the program prints", "[messages]") {
  // The README shows `grainflow check bad.json` on a case whose kn is -3.2e5.
  const std::string readme = read_file(fs::path(GRAINFLOW_SOURCE_DIR) / "README.md");
  const std::size_t at = readme.find("\nbad.json: ");
  REQUIRE(at != std::string::npos);
  const std::string shown = readme.substr(at + 1, readme.find('\n', at + 1) - at - 1);
  const fs::path dir = work_dir("readme");
  json c = small_ball();
  c["materials"]["ball"]["kn"] = -3.2e5;
  std::ofstream(dir / "bad.json") << c.dump();
  const Result r = grainflow(dir, "check bad.json");
  CHECK(r.code == 2);
  CHECK(first_line(r.err) == shown);
}

TEST_CASE("summary schema: cases/summary_schema.md is the table, and every key has a unit",
          "[messages]") {
  CHECK(read_file(fs::path(GRAINFLOW_SOURCE_DIR) / "cases" / "summary_schema.md") ==
        gf::summary_schema_markdown());
  for (const gf::SummaryKey& k : gf::summary_keys()) {
    INFO(k.path);
    CHECK_FALSE(k.unit.empty());
    CHECK_FALSE(k.meaning.empty());
  }
  CHECK(gf::summary_path_matches("monitor_points.*.static", "monitor_points.3.static"));
  CHECK(gf::summary_path_matches("static.circles[].radius", "static.circles[].radius"));
  CHECK_FALSE(gf::summary_path_matches("monitor_points.*.static", "monitor_points.3.peak"));
  CHECK_FALSE(gf::summary_path_matches("stage_seconds.*", "stage_seconds"));
}
