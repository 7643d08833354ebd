// ParaView output (io/vtk.h) read back by VTK itself, and pictures (io/pictures.h).
//
// The .vtp files are read with VTK's own vtkXMLPolyDataReader through tests/read_vtp.py
// (/usr/bin/python3 with python3-vtk9), which prints what VTK saw as JSON; every value is then
// compared with the World that was written. VTK reports no error code on a damaged file and may
// read wrong values silently, so the checks compare values, and a truncated file must be caught
// either by the ErrorEvent observer or by a value that differs.
//
// Expected values are computed here from the World's columns, independently of the writer: the
// pebble point velocity v + omega x (p - c), the kind from the template label, the touching
// contacts from the pair list.

#include <catch2/catch.hpp>

#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "core/world.h"
#include "engine/step.h"
#include "io/pictures.h"
#include "io/vtk.h"

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

#ifdef GRAINFLOW_SOURCE_DIR
const std::string kSourceDir = GRAINFLOW_SOURCE_DIR;
#else
const std::string kSourceDir = ".";
#endif
const std::string kPython = "/usr/bin/python3";
const std::string kReader = kSourceDir + "/tests/read_vtp.py";

constexpr double kTol = 1e-12;

// A temporary directory removed at the end of the test.
struct TempDir {
  fs::path path;
  explicit TempDir(const std::string& name) {
    path = fs::temp_directory_path() / (name + "_" + std::to_string(::getpid()));
    fs::remove_all(path);
    fs::create_directories(path);
  }
  ~TempDir() {
    std::error_code ignored;
    fs::remove_all(path, ignored);
  }
  std::string operator/(const std::string& file) const { return (path / file).string(); }
};

std::string shell_quote(const std::string& s) {
  std::string out = "'";
  for (char c : s)
    out += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return out + "'";
}

std::string read_all(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

// Runs read_vtp.py on a file and returns its JSON. Fails the test (with the reader's stderr)
// if VTK is missing or the script does not produce JSON.
json read_with_vtk(const std::string& file, const TempDir& dir) {
  const std::string err_file = dir / "reader_stderr.txt";
  const std::string command = shell_quote(kPython) + " " + shell_quote(kReader) + " " +
                              shell_quote(file) + " 2>" + shell_quote(err_file);
  FILE* pipe = ::popen(command.c_str(), "r");
  REQUIRE(pipe != nullptr);
  std::string out;
  std::array<char, 65536> buffer{};
  std::size_t n;
  while ((n = std::fread(buffer.data(), 1, buffer.size(), pipe)) > 0)
    out.append(buffer.data(), n);
  const int status = ::pclose(pipe);
  const int code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  if (code == 3)
    FAIL(
        "/usr/bin/python3 cannot import VTK (vtkmodules.vtkIOXML): install python3-vtk9 "
        "(apt-get install -y python3-vtk9; the CI installs it). Reader said: "
        << out);
  if (code != 0 || out.empty())
    FAIL("tests/read_vtp.py failed on " << file << " (exit " << code << ", command " << command
                                        << "): " << read_all(err_file) << out);
  json j = json::parse(out, nullptr, false);
  if (j.is_discarded()) FAIL("tests/read_vtp.py printed no JSON for " << file << ": " << out);
  return j;
}

// ----- The tiny world --------------------------------------------------------------------------

gf::World make_world() {
  gf::WorldDef def;
  def.materials.push_back({"m", 1000.0, 1e5, 5e4, 0.5, 0.0});
  def.templates.push_back({"ball", "m", {{0.0, 0.0, 0.01}}, "disk"});
  def.templates.push_back({"grain", "m", {{-0.005, 0.0, 0.006}, {0.005, 0.0, 0.006}}, "grain"});
  def.templates.push_back({"fines", "m", {{0.0, 0.0, 0.004}}, "dust"});
  gf::WallDef floor;
  floor.name = "floor";
  floor.start = {-0.1, 0.0};
  floor.end = {0.1, 0.0};
  floor.material = "m";
  gf::WallDef left = floor;
  left.name = "left";
  left.start = {-0.1, 0.2};
  left.end = {-0.1, 0.0};
  gf::WallDef lid = floor;  // deactivated below: must not appear in the walls file
  lid.name = "lid";
  lid.start = {-0.1, 0.2};
  lid.end = {0.1, 0.2};
  def.walls = {floor, left, lid};
  def.domain_min = {-0.2, -0.1};
  def.domain_max = {0.2, 0.3};
  def.safety_factor = 0.25;  // the contacts below last the 5 steps at this step
  gf::World world = gf::build_world(def);
  const auto ball = static_cast<std::uint16_t>(gf::find_template(world, "ball"));
  const auto grain = static_cast<std::uint16_t>(gf::find_template(world, "grain"));
  const auto fines = static_cast<std::uint16_t>(gf::find_template(world, "fines"));
  // Overlapping slightly: ball-floor, ball-ball, grain-ball, fines-left wall, fines-floor.
  gf::add_body(world, ball, 0.0, 0.0098, 0.0, 0.01, -0.02, 0.5);
  gf::add_body(world, ball, 0.0198, 0.0099, 0.0, -0.01, 0.0, -0.3);
  gf::add_body(world, grain, 0.002, 0.0252, 0.3, 0.02, 0.01, 1.7);
  gf::add_body(world, fines, -0.0963, 0.0038, 0.0, 0.0, 0.0, 2.0);
  gf::deactivate_wall(world, 2);
  gf::advance(world, 5);
  return world;
}

int expected_kind(const std::string& label) {
  return label == "grain" ? 0 : label == "dust" ? 2 : 1;
}

// Mismatch collector: every differing value is a line, so a failure says what differs.
struct Diff {
  std::vector<std::string> lines;
  void value(const std::string& what, double got, double want, double tol = kTol) {
    if (!(std::abs(got - want) <= tol * std::max(1.0, std::abs(want))))
      lines.push_back(what + ": read " + std::to_string(got) + ", expected " +
                      std::to_string(want));
  }
  void check(const std::string& what, bool ok) {
    if (!ok) lines.push_back(what);
  }
  std::string text() const {
    std::string s;
    for (std::size_t k = 0; k < lines.size() && k < 30; ++k)
      s += lines[k] + "\n";
    if (lines.size() > 30) s += "... " + std::to_string(lines.size() - 30) + " more\n";
    return s;
  }
};

// An array of the reader's JSON, checked for type and shape; values flattened.
std::vector<double> array_values(Diff& d, const json& data, const std::string& name,
                                 const std::string& type, int components, std::size_t tuples) {
  if (!data.contains(name) || data[name].is_null()) {
    d.check("array " + name + " missing", false);
    return {};
  }
  const json& a = data[name];
  d.check(name + " has type " + a["type"].get<std::string>() + ", expected " + type,
          a["type"] == type || (type == "Int64" && a["type"] == "long long") ||
              (type == "Int32" && a["type"] == "int") ||
              (type == "Float64" && a["type"] == "double") ||
              (type == "UInt8" && a["type"] == "unsigned char"));
  d.check(name + " components", a["components"] == components);
  d.check(name + " tuples " + std::to_string(a["tuples"].get<std::size_t>()) +
              " != " + std::to_string(tuples),
          a["tuples"] == tuples);
  std::vector<double> v = a["values"].get<std::vector<double>>();
  if (v.size() != tuples * static_cast<std::size_t>(components)) {
    d.check(name + " value count", false);
    v.resize(tuples * static_cast<std::size_t>(components), std::nan(""));
  }
  return v;
}

void check_time(Diff& d, const json& r, const gf::World& world) {
  const std::vector<double> t = array_values(d, r["field_data"], "TimeValue", "Float64", 1, 1);
  if (!t.empty()) d.value("TimeValue", t[0], world.progress.time);
}

Diff compare_particles(const json& r, const gf::World& world) {
  Diff d;
  const gf::Bodies& b = world.bodies;
  const gf::Pebbles& p = world.pebbles;
  const std::size_t n = p.size();
  d.check("reader errors: " + r["errors"].dump(), r["errors"].empty());
  d.check("points " + r["points"].dump(), r["points"] == n);
  d.check("cells " + r["cells"].dump(), r["cells"] == n);
  d.check("verts " + r["verts"].dump(), r["verts"] == n);
  d.check("active scalars " + r["active_scalars"].dump(), r["active_scalars"] == "radius");
  d.check("active vectors " + r["active_vectors"].dump(), r["active_vectors"] == "velocity");
  check_time(d, r, world);
  if (r["points"] != n || r["point_coords"].size() != n) return d;
  const json& pd = r["point_data"];
  const auto radius = array_values(d, pd, "radius", "Float64", 1, n);
  const auto velocity = array_values(d, pd, "velocity", "Float64", 3, n);
  const auto omega = array_values(d, pd, "angular_velocity", "Float64", 1, n);
  const auto body_id = array_values(d, pd, "body_id", "Int64", 1, n);
  const auto kind = array_values(d, pd, "kind", "Int32", 1, n);
  const auto contacts = array_values(d, pd, "contact_count", "Int32", 1, n);
  if (!d.lines.empty()) return d;

  std::vector<int> want_contacts(n, 0);
  const gf::PairList& pl = world.pairs;
  for (std::size_t k = 0; k < pl.pair_count(); ++k)
    if (pl.normal_force[k] > 0.0) ++want_contacts[pl.pebble_a[k]], ++want_contacts[pl.pebble_b[k]];
  for (std::size_t k = 0; k < pl.wall_pair_count(); ++k)
    if (pl.wall_normal_force[k] > 0.0) ++want_contacts[pl.wall_pebble[k]];

  for (std::size_t k = 0; k < n; ++k) {
    const std::string at = "pebble " + std::to_string(k) + " ";
    const json& xyz = r["point_coords"][k];
    d.value(at + "x", xyz[0].get<double>(), p.x[k]);
    d.value(at + "y", xyz[1].get<double>(), p.y[k]);
    d.value(at + "z", xyz[2].get<double>(), 0.0);
    d.check(at + "vertex cell", r["cells_points"][k] == json::array({k}));
    const std::uint32_t o = p.body[k];
    d.value(at + "radius", radius[k], p.radius[k]);
    const double rx = p.x[k] - b.x[o], ry = p.y[k] - b.y[o];
    d.value(at + "vx", velocity[3 * k], b.vx[o] - b.omega[o] * ry);
    d.value(at + "vy", velocity[3 * k + 1], b.vy[o] + b.omega[o] * rx);
    d.value(at + "vz", velocity[3 * k + 2], 0.0);
    d.value(at + "omega", omega[k], b.omega[o]);
    d.value(at + "body_id", body_id[k], b.id[o], 0.0);
    d.value(at + "kind", kind[k], expected_kind(world.templates[b.template_id[o]].label), 0.0);
    d.value(at + "contact_count", contacts[k], want_contacts[k], 0.0);
  }
  return d;
}

Diff compare_contacts(const json& r, const gf::World& world) {
  Diff d;
  struct Want {
    double xa, ya, xb, yb, fn, fs;
    int sliding, wall;
  };
  std::vector<Want> want;
  const gf::PairList& pl = world.pairs;
  const gf::Pebbles& p = world.pebbles;
  for (std::size_t k = 0; k < pl.pair_count(); ++k) {
    if (!(pl.normal_force[k] > 0.0)) continue;
    const auto a = pl.pebble_a[k], b = pl.pebble_b[k];
    want.push_back(
        {p.x[a], p.y[a], p.x[b], p.y[b], pl.normal_force[k], pl.shear[k], pl.sliding[k], 0});
  }
  for (std::size_t k = 0; k < pl.wall_pair_count(); ++k) {
    if (!(pl.wall_normal_force[k] > 0.0)) continue;
    const auto a = pl.wall_pebble[k];
    want.push_back({p.x[a], p.y[a], pl.wall_point_x[k], pl.wall_point_y[k], pl.wall_normal_force[k],
                    pl.wall_shear[k], pl.wall_sliding[k], 1});
  }
  const std::size_t n = want.size();
  d.check("reader errors: " + r["errors"].dump(), r["errors"].empty());
  d.check("points " + r["points"].dump(), r["points"] == 2 * n);
  d.check("cells " + r["cells"].dump(), r["cells"] == n);
  d.check("lines " + r["lines"].dump(), r["lines"] == n);
  check_time(d, r, world);
  if (r["cells"] != n || r["points"] != 2 * n) return d;
  const json& cd = r["cell_data"];
  const auto fn = array_values(d, cd, "normal_force", "Float64", 1, n);
  const auto fs = array_values(d, cd, "shear_force", "Float64", 1, n);
  const auto sliding = array_values(d, cd, "sliding", "UInt8", 1, n);
  const auto is_wall = array_values(d, cd, "is_wall", "Int32", 1, n);
  if (!d.lines.empty()) return d;
  for (std::size_t c = 0; c < n; ++c) {
    const std::string at = "contact " + std::to_string(c) + " ";
    const json& ids = r["cells_points"][c];
    if (ids.size() != 2) {
      d.check(at + "is not a line", false);
      continue;
    }
    const json& pa = r["point_coords"][ids[0].get<std::size_t>()];
    const json& pb = r["point_coords"][ids[1].get<std::size_t>()];
    d.value(at + "xa", pa[0].get<double>(), want[c].xa);
    d.value(at + "ya", pa[1].get<double>(), want[c].ya);
    d.value(at + "xb", pb[0].get<double>(), want[c].xb);
    d.value(at + "yb", pb[1].get<double>(), want[c].yb);
    d.value(at + "za", pa[2].get<double>(), 0.0);
    d.value(at + "zb", pb[2].get<double>(), 0.0);
    d.value(at + "normal_force", fn[c], want[c].fn);
    d.value(at + "shear_force", fs[c], want[c].fs);
    d.value(at + "sliding", sliding[c], want[c].sliding, 0.0);
    d.value(at + "is_wall", is_wall[c], want[c].wall, 0.0);
  }
  return d;
}

Diff compare_walls(const json& r, const gf::World& world, const std::vector<double>& pressure) {
  Diff d;
  const gf::Walls& w = world.walls;
  std::vector<std::size_t> active;
  for (std::size_t k = 0; k < w.size(); ++k)
    if (w.active[k]) active.push_back(k);
  const std::size_t n = active.size();
  d.check("reader errors: " + r["errors"].dump(), r["errors"].empty());
  d.check("cells " + r["cells"].dump(), r["cells"] == n);
  d.check("lines " + r["lines"].dump(), r["lines"] == n);
  check_time(d, r, world);
  if (r["cells"] != n || r["points"] != 2 * n) return d;
  const json& cd = r["cell_data"];
  const auto p = array_values(d, cd, "normal_pressure", "Float64", 1, n);
  const auto f = array_values(d, cd, "force", "Float64", 3, n);
  const auto index = array_values(d, cd, "wall_index", "Int32", 1, n);
  if (!d.lines.empty()) return d;
  for (std::size_t c = 0; c < n; ++c) {
    const std::size_t k = active[c];
    const std::string at = "wall " + std::to_string(k) + " ";
    const json& ids = r["cells_points"][c];
    const json& pa = r["point_coords"][ids[0].get<std::size_t>()];
    const json& pb = r["point_coords"][ids[1].get<std::size_t>()];
    d.value(at + "x0", pa[0].get<double>(), w.x0[k]);
    d.value(at + "y0", pa[1].get<double>(), w.y0[k]);
    d.value(at + "x1", pb[0].get<double>(), w.x1[k]);
    d.value(at + "y1", pb[1].get<double>(), w.y1[k]);
    d.value(at + "pressure", p[c], pressure.empty() ? 0.0 : pressure[k]);
    d.value(at + "fx", f[3 * c], w.force_x[k]);
    d.value(at + "fy", f[3 * c + 1], w.force_y[k]);
    d.value(at + "fz", f[3 * c + 2], 0.0);
    d.value(at + "index", index[c], static_cast<double>(k), 0.0);
  }
  return d;
}

void truncate_copy(const std::string& from, const std::string& to, std::size_t cut) {
  std::string bytes = read_all(from);
  REQUIRE(bytes.size() > cut);
  bytes.resize(bytes.size() - cut);
  std::ofstream(to, std::ios::binary) << bytes;
}

struct PngSize {
  bool signature_ok = false;
  std::uint32_t width = 0, height = 0;
};

PngSize png_size(const std::string& path) {
  const std::string bytes = read_all(path);
  PngSize s;
  if (bytes.size() < 24) return s;
  const unsigned char sig[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  s.signature_ok = bytes.compare(0, 8, std::string(reinterpret_cast<const char*>(sig), 8)) == 0 &&
                   bytes.compare(12, 4, "IHDR") == 0;
  auto be32 = [&](std::size_t at) {
    std::uint32_t v = 0;
    for (std::size_t k = 0; k < 4; ++k)
      v = (v << 8) | static_cast<unsigned char>(bytes[at + k]);
    return v;
  };
  s.width = be32(16);
  s.height = be32(20);
  return s;
}

}  // namespace

TEST_CASE("VTK is importable by /usr/bin/python3 (python3-vtk9)", "[vtk]") {
  const int status = std::system(
      (shell_quote(kPython) + " -c 'import vtkmodules.vtkIOXML' >/dev/null 2>&1").c_str());
  if (status != 0)
    FAIL(
        "/usr/bin/python3 cannot import vtkmodules.vtkIOXML: install python3-vtk9 "
        "(apt-get install -y python3-vtk9; the CI installs it). The .vtp tests need it.");
  SUCCEED();
}

TEST_CASE("the tiny world has pebble and wall contacts", "[vtk]") {
  const gf::World world = make_world();
  int pebble = 0, wall = 0;
  for (double f : world.pairs.normal_force)
    pebble += f > 0.0;
  for (double f : world.pairs.wall_normal_force)
    wall += f > 0.0;
  CHECK(pebble >= 2);  // ball-ball, grain-ball
  CHECK(wall >= 3);    // two balls and the fines on the floor, fines on the left wall
  CHECK(world.walls.active[2] == 0);
  // Wall contact points (the contacts file's line ends) are inside the pebble, near its rim.
  const gf::PairList& pl = world.pairs;
  for (std::size_t k = 0; k < pl.wall_pair_count(); ++k) {
    if (!(pl.wall_normal_force[k] > 0.0)) continue;
    const auto q = pl.wall_pebble[k];
    const double r = world.pebbles.radius[q];
    const double d = std::hypot(pl.wall_point_x[k] - world.pebbles.x[q],
                                pl.wall_point_y[k] - world.pebbles.y[q]);
    CHECK(d <= r);
    CHECK(d > 0.8 * r);
  }
}

TEST_CASE(".vtp files read back by VTK hold exactly the World's values", "[vtk]") {
  const gf::World world = make_world();
  TempDir dir("grainflow_test_vtk");
  const std::vector<double> pressure{1234.5, -6.25e3, 99.0};  // the lid's is not written
  for (bool binary : {true, false}) {
    const std::string enc = binary ? "bin" : "ascii";
    SECTION(enc) {
      const std::string particles = dir / ("particles_" + enc + ".vtp");
      const std::string contacts = dir / ("contacts_" + enc + ".vtp");
      const std::string walls = dir / ("walls_" + enc + ".vtp");
      gf::write_particles_vtp(world, particles, binary);
      gf::write_contacts_vtp(world, contacts, binary);
      gf::write_walls_vtp(world, walls, binary, pressure);
      CHECK_FALSE(fs::exists(particles + ".tmp"));
      const std::string head = read_all(particles).substr(0, 400);
      CHECK((head.find("format=\"appended\"") != std::string::npos) == binary);

      const json read_particles = read_with_vtk(particles, dir);
      Diff d = compare_particles(read_particles, world);
      INFO(particles << "\n" << d.text());
      CHECK(d.lines.empty());
      // The comparison itself sees a change far below the tolerance of a sloppy check.
      gf::World changed = world;
      changed.bodies.omega[1] += 1e-9;
      CHECK_FALSE(compare_particles(read_particles, changed).lines.empty());
      d = compare_contacts(read_with_vtk(contacts, dir), world);
      INFO(contacts << "\n" << d.text());
      CHECK(d.lines.empty());
      d = compare_walls(read_with_vtk(walls, dir), world, pressure);
      INFO(walls << "\n" << d.text());
      CHECK(d.lines.empty());

      // No pressures given: zeros.
      gf::write_walls_vtp(world, walls, binary, {});
      d = compare_walls(read_with_vtk(walls, dir), world, {});
      INFO("no pressure\n" << d.text());
      CHECK(d.lines.empty());
    }
  }
}

TEST_CASE("a truncated binary .vtp is detected (error event or wrong values)", "[vtk]") {
  const gf::World world = make_world();
  TempDir dir("grainflow_test_vtk_trunc");
  const std::string good = dir / "particles.vtp";
  gf::write_particles_vtp(world, good, true);
  REQUIRE(compare_particles(read_with_vtk(good, dir), world).lines.empty());
  // The file ends with "\n  </AppendedData>\n</VTKFile>\n" (30 bytes) after the raw data.
  for (std::size_t cut : {3, 7, 29, 30 + 5, 30 + 8, 30 + 100}) {
    DYNAMIC_SECTION("cut " << cut << " bytes") {
      const std::string bad = dir / "truncated.vtp";
      truncate_copy(good, bad, cut);
      const json r = read_with_vtk(bad, dir);
      const Diff d = compare_particles(r, world);
      INFO("reader errors " << r["errors"].dump() << "\n" << d.text());
      CHECK_FALSE(d.lines.empty());
      // Cut into the raw data, VTK's own ErrorEvent must fire (the observer works).
      if (cut > 30) CHECK(r["errors"].dump().find("ErrorEvent") != std::string::npos);
    }
  }
}

TEST_CASE("a wrong wall pressure count is refused, an unwritable path names itself", "[vtk]") {
  const gf::World world = make_world();
  TempDir dir("grainflow_test_vtk_err");
  const std::vector<double> two{1.0, 2.0};
  CHECK_THROWS_AS(gf::write_walls_vtp(world, dir / "w.vtp", true, two), std::invalid_argument);
  const std::string missing = dir / "no_such_dir/particles.vtp";
  CHECK_THROWS_WITH(gf::write_particles_vtp(world, missing, true), Catch::Contains(missing));
  gf::PvdCollection pvd(dir / "no_such_dir/series.pvd");
  CHECK_THROWS_WITH(pvd.write(), Catch::Contains("no_such_dir/series.pvd"));
}

TEST_CASE("the .pvd collection parses and lists its files", "[vtk]") {
  gf::World world = make_world();
  TempDir dir("grainflow_test_pvd");
  gf::PvdCollection pvd(dir / "series.pvd");
  std::vector<double> times;
  for (int k = 0; k < 3; ++k) {
    const std::string name = "particles_" + std::to_string(k) + ".vtp";
    gf::write_particles_vtp(world, dir / name, k % 2 == 0);
    gf::write_walls_vtp(world, dir / ("walls_" + std::to_string(k) + ".vtp"), true, {});
    times.push_back(world.progress.time);
    pvd.add(world.progress.time, name, 0);
    pvd.add(world.progress.time, "walls_" + std::to_string(k) + ".vtp", 1);
    pvd.write();  // rewritten each time
    CHECK_FALSE(fs::exists(dir / "series.pvd.tmp"));
    gf::advance(world, 3);
  }
  CHECK(pvd.size() == 6);
  const json r = read_with_vtk(dir / "series.pvd", dir);
  INFO(r.dump().substr(0, 2000));
  CHECK(r["errors"].empty());
  REQUIRE(r["datasets"].size() == 6);
  for (std::size_t k = 0; k < 6; ++k) {
    const json& ds = r["datasets"][k];
    const std::string stem = (k % 2 == 0 ? "particles_" : "walls_") + std::to_string(k / 2);
    CHECK(ds["file"] == stem + ".vtp");
    CHECK(ds["part"] == static_cast<int>(k % 2));
    CHECK(ds["timestep"].get<double>() == Approx(times[k / 2]).epsilon(1e-15));
    CHECK(ds["exists"] == true);
    REQUIRE(ds["data"].is_object());
    CHECK(ds["data"]["errors"].empty());
    CHECK(ds["data"]["points"] == (k % 2 == 0 ? world.pebbles.size() : 4));
  }
}

TEST_CASE("pictures: PNG signature and size, SVG and PDF, errors", "[pictures]") {
  gf::World world = make_world();
  TempDir dir("grainflow_test_pictures");
  gf::PictureOptions options;
  options.width_px = 640;
  options.title = "tiny world";
  const std::string kind = dir / "pack_kind.png", speed = dir / "pack_speed.png",
                    chains = dir / "force_chains.png";
  gf::draw_pack(world, kind, options, gf::ColorBy::kind);
  gf::draw_pack(world, speed, options, gf::ColorBy::speed);
  gf::draw_force_chains(world, chains, options);
  for (const std::string& file : {kind, speed, chains}) {
    INFO(file);
    REQUIRE(fs::exists(file));
    CHECK(fs::file_size(file) > 1000);
    CHECK_FALSE(fs::exists(file + ".tmp"));
    const PngSize s = png_size(file);
    CHECK(s.signature_ok);
    CHECK(s.width == 640u);
    // The tiny world is 0.2 m x 0.2 m plus the legend band: a little wider than tall.
    CHECK(s.height >= 300u);
    CHECK(s.height <= 640u);
  }
  // A tall scene (one wall 2 m high) gives a tall picture, never more than 6 widths.
  gf::World tall = make_world();
  tall.walls.y0[1] = 2.0;
  const std::string tall_png = dir / "tall.png";
  gf::draw_pack(tall, tall_png, options, gf::ColorBy::kind);
  const PngSize t = png_size(tall_png);
  CHECK(t.width == 640u);
  CHECK(t.height > 2u * 640u);
  CHECK(t.height <= 6u * 640u);

  options.format = "svg";
  gf::draw_force_chains(world, dir / "chains.svg", options);
  CHECK(read_all(dir / "chains.svg").rfind("<?xml", 0) == 0);
  options.format = "pdf";
  gf::draw_pack(world, dir / "pack.pdf", options, gf::ColorBy::speed);
  CHECK(read_all(dir / "pack.pdf").rfind("%PDF", 0) == 0);

  options.format = "gif";
  CHECK_THROWS_AS(gf::draw_pack(world, dir / "x.gif", options, gf::ColorBy::kind),
                  std::runtime_error);
  options.format = "png";
  const std::string missing = dir / "no_such_dir/p.png";
  CHECK_THROWS_WITH(gf::draw_force_chains(world, missing, options), Catch::Contains(missing));
  options.format = "pdf";
  const std::string missing_pdf = dir / "no_such_dir/p.pdf";
  CHECK_THROWS_WITH(gf::draw_pack(world, missing_pdf, options, gf::ColorBy::kind),
                    Catch::Contains(missing_pdf));

  // An empty world still draws (nothing but the frame and legend).
  gf::World empty = make_world();
  std::vector<std::uint8_t> all(empty.bodies.size(), 1);
  gf::remove_bodies(empty, all);
  options.format = "png";
  gf::draw_force_chains(empty, dir / "empty.png", options);
  CHECK(png_size(dir / "empty.png").signature_ok);
}
