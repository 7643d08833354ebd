// Case files: JSON -> gf::CaseDef, with every key checked (see cases/README.md for the schema).
//
// The parser walks the document with small typed readers. Each object is opened with the list of
// keys it may have, so an unknown key is reported before anything else in that object; each value
// is read with its dimension (units) and range. Errors are gf::DefinitionError(path, message) with
// the key path in the case's vocabulary: "materials.ball.kn", "walls[3].material".
#include "io/case.h"

#include "core/materials.h"
#include "core/templates.h"

#include <algorithm>
#include <array>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <initializer_list>
#include <limits>
#include <map>
#include <nlohmann/json.hpp>
#include <numbers>
#include <optional>
#include <set>
#include <span>
#include <sstream>
#include <stdexcept>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "io/case_json.h"

namespace gf {

std::string short_number(double x) {
  if (!std::isfinite(x)) return std::isnan(x) ? "nan" : (x > 0 ? "inf" : "-inf");
  if (x == 0.0) return "0";
  char buffer[64];
  const double magnitude = std::abs(x);
  if (magnitude >= 1e-4 && magnitude < 1e5) {
    const auto r = std::to_chars(buffer, buffer + sizeof buffer, x, std::chars_format::fixed);
    return std::string(buffer, r.ptr);
  }
  // Shortest scientific digits, then the exponent without its '+' and leading zeros.
  const auto r = std::to_chars(buffer, buffer + sizeof buffer, x, std::chars_format::scientific);
  const std::string text(buffer, r.ptr);
  const std::size_t e = text.find('e');
  std::string exponent = text.substr(e + 1);
  const bool negative = exponent[0] == '-';
  exponent.erase(0, exponent[0] == '-' || exponent[0] == '+' ? 1 : 0);
  exponent.erase(0, std::min(exponent.find_first_not_of('0'), exponent.size() - 1));
  return text.substr(0, e) + "e" + (negative ? "-" : "") + exponent;
}

namespace {

using nlohmann::json;
using Vec2 = std::array<double, 2>;

[[noreturn]] void fail(const std::string& path, const std::string& message) {
  throw DefinitionError(path, message);
}

std::string join_key(const std::string& path, std::string_view key) {
  std::string out = path;
  if (!out.empty()) out += '.';
  out += key;
  return out;
}

std::string join_index(const std::string& path, std::size_t i) {
  return path + "[" + std::to_string(i) + "]";
}

std::string in_quotes(std::string_view s) {
  // Built by appending: g++ 12 warns falsely (-Wrestrict) on "\"" + std::string(s).
  std::string out;
  out.reserve(s.size() + 2);
  out += '"';
  out += s;
  out += '"';
  return out;
}

template <class Range>
std::string join_list(const Range& items) {
  std::string out;
  for (const auto& item : items) {
    if (!out.empty()) out += ", ";
    out += item;
  }
  return out.empty() ? "none" : out;
}

// Shortest text that reads back as the same double.
std::string number_text(double x) {
  std::array<char, 64> buffer{};
  auto result = std::to_chars(buffer.data(), buffer.data() + buffer.size(), x);
  return std::string(buffer.data(), result.ptr);
}

// How a value was written, for messages: strings without quotes, anything else as JSON.
std::string shown(const json& v) {
  if (v.is_number_float()) return short_number(v.get<double>());
  return v.is_string() ? v.get<std::string>() : v.dump();
}

std::string kind_of(const json& v) {
  switch (v.type()) {
    case json::value_t::null:
      return "null";
    case json::value_t::boolean:
      return "a boolean";
    case json::value_t::string:
      return "a string";
    case json::value_t::array:
      return "an array";
    case json::value_t::object:
      return "an object";
    case json::value_t::binary:
      return "binary data";
    default:
      return "a number";
  }
}

std::string got_kind(const json& v) {
  return " (got " + kind_of(v) + ")";
}

std::size_t edit_distance(std::string_view a, std::string_view b) {
  std::vector<std::size_t> row(b.size() + 1);
  for (std::size_t j = 0; j <= b.size(); ++j)
    row[j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i) {
    std::size_t diagonal = row[0];
    row[0] = i;
    for (std::size_t j = 1; j <= b.size(); ++j) {
      const std::size_t above = row[j];
      const std::size_t substitute = diagonal + (a[i - 1] == b[j - 1] ? 0 : 1);
      row[j] = std::min({above + 1, row[j - 1] + 1, substitute});
      diagonal = above;
    }
  }
  return row[b.size()];
}

// ----- Units ----------------------------------------------------------------------------------

enum class Dim {
  none,
  length,
  stiffness,
  density,
  time,
  velocity,
  acceleration,
  angle,      // radians
  angle_deg,  // degrees (keys ending in _deg)
  angular_velocity,
  pressure,
  energy,
  rate,
};

// value_SI = number * mul / div (dividing by an exact power of ten rounds correctly: "5 mm" is
// exactly the double 0.005).
struct Unit {
  std::string_view name;
  double mul, div;
};

constexpr double kPi = std::numbers::pi;
constexpr Unit kLength[] = {{"m", 1, 1}, {"cm", 1, 1e2}, {"mm", 1, 1e3}, {"um", 1, 1e6}};
constexpr Unit kStiffness[] = {{"N/m", 1, 1}, {"kN/m", 1e3, 1}, {"MN/m", 1e6, 1}};
constexpr Unit kDensity[] = {{"kg/m^3", 1, 1}, {"g/cm^3", 1e3, 1}};
constexpr Unit kTime[] = {{"s", 1, 1}, {"ms", 1, 1e3}, {"us", 1, 1e6}};
constexpr Unit kVelocity[] = {{"m/s", 1, 1}, {"mm/s", 1, 1e3}};
constexpr Unit kAcceleration[] = {{"m/s^2", 1, 1}};
constexpr Unit kAngle[] = {{"rad", 1, 1}, {"deg", kPi, 180}};
constexpr Unit kAngleDeg[] = {{"deg", 1, 1}, {"rad", 180, kPi}};
constexpr Unit kAngularVelocity[] = {{"rad/s", 1, 1}, {"deg/s", kPi, 180}};
constexpr Unit kPressure[] = {{"Pa", 1, 1}, {"kPa", 1e3, 1}};
constexpr Unit kEnergy[] = {{"J", 1, 1}, {"mJ", 1, 1e3}, {"uJ", 1, 1e6}};
constexpr Unit kRate[] = {{"1/s", 1, 1}};

struct DimInfo {
  std::string_view name;
  std::span<const Unit> units;  // units[0] is what a plain number means
};

DimInfo info(Dim dim) {
  switch (dim) {
    case Dim::none:
      return {"dimensionless", {}};
    case Dim::length:
      return {"length", kLength};
    case Dim::stiffness:
      return {"stiffness", kStiffness};
    case Dim::density:
      return {"density", kDensity};
    case Dim::time:
      return {"time", kTime};
    case Dim::velocity:
      return {"velocity", kVelocity};
    case Dim::acceleration:
      return {"acceleration", kAcceleration};
    case Dim::angle:
      return {"angle", kAngle};
    case Dim::angle_deg:
      return {"angle", kAngleDeg};
    case Dim::angular_velocity:
      return {"angular velocity", kAngularVelocity};
    case Dim::pressure:
      return {"pressure", kPressure};
    case Dim::energy:
      return {"energy", kEnergy};
    case Dim::rate:
      return {"rate", kRate};
  }
  return {"dimensionless", {}};
}

constexpr Dim kAllDims[] = {Dim::length,   Dim::stiffness,    Dim::density, Dim::time,
                            Dim::velocity, Dim::acceleration, Dim::angle,   Dim::angular_velocity,
                            Dim::pressure, Dim::energy,       Dim::rate};

std::string unit_list(Dim dim) {
  std::vector<std::string> names;
  for (const Unit& u : info(dim).units)
    names.emplace_back(u.name);
  return join_list(names);
}

// "a length (m, cm, mm, um; plain numbers are in m)"
std::string accepted(Dim dim) {
  const DimInfo d = info(dim);
  const bool vowel = d.name.front() == 'a' || d.name.front() == 'e';
  return std::string(vowel ? "an " : "a ") + std::string(d.name) + " (" + unit_list(dim) +
         "; plain numbers are in " + std::string(d.units[0].name) + ")";
}

std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t'))
    s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t'))
    s.remove_suffix(1);
  return s;
}

// A dimensional value: a plain JSON number (in the first unit of the dimension) or a string
// "<number> <unit>".
// The largest magnitude a value of each dimension may have in a case (SI): beyond it the case
// describes no granular flow this engine is meant for (cases/README.md, "Plausible ranges").
double plausible_limit(Dim dim) {
  switch (dim) {
    case Dim::length:
      return 1e3;  // m
    case Dim::stiffness:
      return 1e12;  // N/m
    case Dim::density:
      return 1e5;  // kg/m^3
    case Dim::time:
      return 1e6;  // s
    case Dim::velocity:
      return 1e3;  // m/s
    case Dim::acceleration:
      return 1e3;  // m/s^2, about 100 g
    case Dim::angle:
    case Dim::angle_deg:
      return 1e6;  // rad or deg
    case Dim::angular_velocity:
      return 1e6;  // rad/s
    case Dim::pressure:
      return 1e10;  // Pa
    case Dim::energy:
      return 1e6;  // J
    case Dim::rate:
      return 1e9;  // 1/s
    case Dim::none:
      return std::numeric_limits<double>::infinity();
  }
  return std::numeric_limits<double>::infinity();
}

double plausible(double x, Dim dim, const std::string& path, const std::string& as_written) {
  const double limit = plausible_limit(dim);
  if (std::abs(x) > limit) {
    const DimInfo d = info(dim);
    const bool vowel = d.name.front() == 'a' || d.name.front() == 'e';
    fail(path, "must be within +-" + short_number(limit) + " " + std::string(d.units[0].name) +
                   " (the plausible range of " + (vowel ? "an " : "a ") + std::string(d.name) +
                   "; cases/README.md) (got " + as_written + ")");
  }
  return x;
}

double quantity(const json& v, const std::string& path, Dim dim) {
  if (v.is_number()) {
    const double x = v.get<double>();
    if (!std::isfinite(x)) fail(path, "must be finite (got " + shown(v) + ")");
    return plausible(x, dim, path, shown(v));
  }
  if (dim == Dim::none) {
    fail(path,
         "must be a plain number (dimensionless: no unit)" +
             (v.is_string() ? " (got " + in_quotes(v.get<std::string>()) + ")" : got_kind(v)));
  }
  if (!v.is_string()) {
    fail(path, "must be a number or a string \"<number> <unit>\"" + got_kind(v) +
                   "; this key takes " + accepted(dim));
  }
  const std::string text = v.get<std::string>();
  const std::string_view s = trim(text);
  double number = 0.0;
  const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), number);
  if (ec != std::errc() || end == s.data()) {
    fail(path, "cannot read " + in_quotes(text) + " as \"<number> <unit>\"; this key takes " +
                   accepted(dim));
  }
  if (!std::isfinite(number)) fail(path, "must be finite (got " + in_quotes(text) + ")");
  const std::string_view unit = trim(s.substr(static_cast<std::size_t>(end - s.data())));
  if (unit.empty()) {
    fail(path, in_quotes(text) + " has no unit; this key takes " + accepted(dim));
  }
  for (const Unit& u : info(dim).units) {
    if (u.name == unit)
      return plausible(u.mul == 1.0 ? number / u.div : number * u.mul / u.div, dim, path,
                       in_quotes(text));
  }
  for (Dim other : kAllDims) {
    for (const Unit& u : info(other).units) {
      if (u.name == unit) {
        fail(path, in_quotes(unit) + " is a unit of " + std::string(info(other).name) +
                       ", but this key takes " + accepted(dim));
      }
    }
  }
  fail(path, "unknown unit " + in_quotes(unit) + "; this key takes " + accepted(dim));
}

// ----- Plain values ---------------------------------------------------------------------------

std::int64_t integer(const json& v, const std::string& path) {
  if (v.is_number_unsigned()) {
    const auto u = v.get<std::uint64_t>();
    if (u > static_cast<std::uint64_t>(std::numeric_limits<std::int64_t>::max())) {
      fail(path, "is too large (got " + shown(v) + ")");
    }
    return static_cast<std::int64_t>(u);
  }
  if (v.is_number_integer()) return v.get<std::int64_t>();
  if (v.is_number_float()) {
    const double x = v.get<double>();
    if (std::isfinite(x) && x == std::floor(x) && std::abs(x) < 9.0e15) {
      return static_cast<std::int64_t>(x);
    }
    fail(path, "must be an integer (got " + shown(v) + ")");
  }
  fail(path, "must be an integer" + got_kind(v));
}

bool boolean(const json& v, const std::string& path) {
  if (!v.is_boolean()) fail(path, "must be true or false" + got_kind(v));
  return v.get<bool>();
}

std::string text(const json& v, const std::string& path) {
  if (!v.is_string()) fail(path, "must be a string" + got_kind(v));
  return v.get<std::string>();
}

// Names of materials, templates and walls appear in key paths, so they are kept simple.
void check_name(const std::string& name, const std::string& path) {
  if (name.empty()) fail(path, "a name must not be empty");
  for (char ch : name) {
    const bool ok = (ch >= 'a' && ch <= 'z') || (ch >= 'A' && ch <= 'Z') ||
                    (ch >= '0' && ch <= '9') || ch == '_' || ch == '-';
    if (!ok) {
      fail(path, "name " + in_quotes(name) + " may only use letters, digits, '_' and '-'");
    }
  }
}

enum class Check {
  any,
  positive,      // > 0
  non_negative,  // >= 0
  damping,       // [0, 1)
  fraction,      // [0, 1]
  friction,      // [0, 10]: a Coulomb coefficient
};

void apply(Check check, double x, const json& v, const std::string& path) {
  const std::string got = " (got " + shown(v) + ")";
  switch (check) {
    case Check::any:
      return;
    case Check::positive:
      if (!(x > 0.0)) fail(path, "must be positive" + got);
      return;
    case Check::non_negative:
      if (x < 0.0) fail(path, "must not be negative" + got);
      return;
    case Check::damping:
      if (!(x >= 0.0 && x < 1.0)) fail(path, "must be in [0, 1)" + got);
      return;
    case Check::fraction:
      if (!(x >= 0.0 && x <= 1.0)) fail(path, "must be in [0, 1]" + got);
      return;
    case Check::friction:
      if (!(x >= 0.0 && x <= 10.0))
        fail(path, "must be in [0, 10] (a Coulomb friction coefficient)" + got);
      return;
  }
}

Vec2 vec2(const json& v, const std::string& path, Dim dim) {
  if (!v.is_array() || v.size() != 2) {
    fail(path, "must be a pair [x, y]" +
                   (v.is_array() ? " (got " + std::to_string(v.size()) + " values)" : got_kind(v)));
  }
  return {quantity(v[0], join_index(path, 0), dim), quantity(v[1], join_index(path, 1), dim)};
}

const json& array_at(const json& v, const std::string& path) {
  if (!v.is_array()) fail(path, "must be an array" + got_kind(v));
  return v;
}

// A JSON object with a fixed set of allowed keys.
class Obj {
 public:
  Obj(const json& j, std::string path, std::initializer_list<std::string_view> keys)
      : j_(j), path_(std::move(path)) {
    if (!j.is_object())
      fail(path_.empty() ? "(top level)" : path_, "must be an object" + got_kind(j));
    for (const auto& item : j.items()) {
      const std::string& key = item.key();
      if (std::find(keys.begin(), keys.end(), key) != keys.end()) continue;
      std::string message = "unknown key";
      std::string_view best;
      std::size_t best_distance = 3;
      for (std::string_view k : keys) {
        const std::size_t d = edit_distance(key, k);
        if (d < best_distance) best_distance = d, best = k;
      }
      if (!best.empty()) message += "; did you mean " + in_quotes(best) + "?";
      message += " (keys here: " + join_list(keys) + ")";
      fail(at(key), message);
    }
  }

  const std::string& path() const { return path_; }
  std::string at(std::string_view key) const { return join_key(path_, key); }
  bool has(std::string_view key) const { return find(key) != nullptr; }

  const json* find(std::string_view key) const {
    const auto it = j_.find(std::string(key));
    return it == j_.end() ? nullptr : &*it;
  }

  const json& need(std::string_view key) const {
    const json* v = find(key);
    if (v == nullptr) fail(at(key), "required key is missing");
    return *v;
  }

  std::optional<double> opt(std::string_view key, Dim dim, Check check = Check::any) const {
    const json* v = find(key);
    if (v == nullptr) return std::nullopt;
    const double x = quantity(*v, at(key), dim);
    apply(check, x, *v, at(key));
    return x;
  }
  double get(std::string_view key, Dim dim, double fallback, Check check = Check::any) const {
    return opt(key, dim, check).value_or(fallback);
  }
  double req(std::string_view key, Dim dim, Check check = Check::any) const {
    need(key);
    return *opt(key, dim, check);
  }

  std::optional<Vec2> opt_vec(std::string_view key, Dim dim) const {
    const json* v = find(key);
    if (v == nullptr) return std::nullopt;
    return vec2(*v, at(key), dim);
  }
  Vec2 req_vec(std::string_view key, Dim dim) const { return vec2(need(key), at(key), dim); }

  std::optional<std::int64_t> opt_int(std::string_view key, std::int64_t min) const {
    const json* v = find(key);
    if (v == nullptr) return std::nullopt;
    const std::int64_t n = integer(*v, at(key));
    if (n < min) {
      fail(at(key), (min == 1   ? std::string("must be positive")
                     : min == 0 ? std::string("must not be negative")
                                : "must be at least " + std::to_string(min)) +
                        " (got " + shown(*v) + ")");
    }
    return n;
  }

  std::optional<bool> opt_bool(std::string_view key) const {
    const json* v = find(key);
    if (v == nullptr) return std::nullopt;
    return boolean(*v, at(key));
  }

  std::optional<std::string> opt_string(std::string_view key) const {
    const json* v = find(key);
    if (v == nullptr) return std::nullopt;
    return text(*v, at(key));
  }
  std::string req_string(std::string_view key) const { return text(need(key), at(key)); }

  template <class E>
  E choice(std::string_view key, std::initializer_list<std::pair<std::string_view, E>> options,
           E fallback) const {
    const json* v = find(key);
    if (v == nullptr) return fallback;
    std::vector<std::string> names;
    for (const auto& option : options)
      names.emplace_back(option.first);
    if (!v->is_string()) fail(at(key), "must be one of " + join_list(names) + got_kind(*v));
    const std::string s = v->get<std::string>();
    for (const auto& option : options) {
      if (option.first == s) return option.second;
    }
    fail(at(key), "bad value " + in_quotes(s) + " (one of: " + join_list(names) + ")");
  }

 private:
  const json& j_;
  std::string path_;
};

// ----- Geometry -------------------------------------------------------------------------------

// Centroid of the exact union of the pebbles (core/templates.h, the engine's own geometry): the
// engine re-centres templates on it, so explicit bodies' positions refer to it.
Vec2 union_centroid(const std::vector<PebbleDef>& pebbles) {
  std::vector<Disk> disks;
  for (const PebbleDef& p : pebbles)
    disks.push_back({p.x, p.y, p.radius});
  const UnionGeometry g = union_of_disks(disks);
  if (!(g.area > 0.0)) return {0.0, 0.0};
  return {g.centroid_x, g.centroid_y};
}

// Connected union: every pebble overlaps the rest through a chain of overlapping pebbles.
void check_connected(const std::vector<PebbleDef>& pebbles, const std::string& path) {
  std::vector<bool> reached(pebbles.size(), false);
  std::vector<std::size_t> todo{0};
  reached[0] = true;
  while (!todo.empty()) {
    const std::size_t i = todo.back();
    todo.pop_back();
    for (std::size_t j = 0; j < pebbles.size(); ++j) {
      if (reached[j]) continue;
      const double d = std::hypot(pebbles[j].x - pebbles[i].x, pebbles[j].y - pebbles[i].y);
      if (d < pebbles[i].radius + pebbles[j].radius) {
        reached[j] = true;
        todo.push_back(j);
      }
    }
  }
  for (std::size_t j = 0; j < pebbles.size(); ++j) {
    if (!reached[j]) {
      fail(join_index(path, j), "does not overlap the other pebbles (a clump must be one piece)");
    }
  }
}

// ----- The case -------------------------------------------------------------------------------

class CaseParser {
 public:
  explicit CaseParser(const std::string& source_name) {
    c_.name = std::filesystem::path(source_name).stem().string();
    if (c_.name.empty()) c_.name = "case";
  }

  CaseDef parse(const json& j) {
    const Obj root(j, "",
                   {"name", "description", "materials", "contact", "templates", "walls", "silo",
                    "bodies", "allow_initial_overlap", "generation", "stages", "run", "integration",
                    "domain", "output", "paper"});
    if (auto name = root.opt_string("name")) c_.name = *name;
    root.opt_string("description");
    materials(root);
    contact(root);
    templates(root);
    walls(root);
    if (const json* v = root.find("silo")) silo(*v);
    check_contact_pairs();
    bodies(root);
    generation(root);
    stages_or_run(root);
    if (const json* v = root.find("integration")) integration(*v);
    domain(root);
    if (const json* v = root.find("output")) output(*v);
    if (const json* v = root.find("paper")) paper(*v);
    check_bodies();
    return std::move(c_);
  }

 private:
  CaseDef c_;
  std::vector<std::string> material_names_;
  std::map<std::string, std::size_t> template_index_;

  const MaterialDef* material(const std::string& name) const {
    for (const MaterialDef& m : c_.world.materials) {
      if (m.name == name) return &m;
    }
    return nullptr;
  }

  void check_material(const std::string& name, const std::string& path) const {
    if (material(name) == nullptr) {
      fail(path,
           "unknown material " + in_quotes(name) + " (known: " + join_list(material_names_) + ")");
    }
  }

  void check_template(const std::string& name, const std::string& path) const {
    if (template_index_.count(name) == 0) {
      std::vector<std::string> known;
      for (const auto& entry : template_index_)
        known.push_back(entry.first);
      fail(path, "unknown template " + in_quotes(name) + " (known: " + join_list(known) + ")");
    }
  }

  void materials(const Obj& root) {
    const json& all = root.need("materials");
    if (!all.is_object()) fail("materials", "must be an object name -> material" + got_kind(all));
    if (all.empty()) fail("materials", "needs at least one material");
    for (const auto& item : all.items()) {
      const std::string path = join_key("materials", item.key());
      check_name(item.key(), path);
      const Obj m(item.value(), path, {"density", "kn", "ks", "friction", "local_damping"});
      MaterialDef d;
      d.name = item.key();
      d.density = m.get("density", Dim::density, 0.0, Check::positive);
      d.normal_stiffness = m.req("kn", Dim::stiffness, Check::positive);
      d.shear_stiffness = m.req("ks", Dim::stiffness, Check::positive);
      d.friction = m.req("friction", Dim::none, Check::friction);
      d.local_damping = m.get("local_damping", Dim::none, 0.0, Check::damping);
      c_.world.materials.push_back(d);
      material_names_.push_back(d.name);
    }
  }

  void contact(const Obj& root) {
    WorldDef& w = c_.world;
    if (const json* v = root.find("contact")) {
      const Obj co(*v, "contact", {"stiffness_combination", "pairs", "viscous"});
      w.stiffness_combination = co.choice(
          "stiffness_combination",
          {{"series", StiffnessCombination::series}, {"contact", StiffnessCombination::contact}},
          StiffnessCombination::series);
      if (const json* pairs = co.find("pairs")) {
        const std::string pairs_path = co.at("pairs");
        std::map<std::pair<std::string, std::string>, std::size_t> seen;
        const json& list = array_at(*pairs, pairs_path);
        for (std::size_t i = 0; i < list.size(); ++i) {
          const Obj p(list[i], join_index(pairs_path, i), {"materials", "kn", "ks", "friction"});
          const json& names = p.need("materials");
          if (!names.is_array() || names.size() != 2) {
            fail(p.at("materials"), "must be a pair of material names [a, b]" +
                                        (names.is_array() ? std::string() : got_kind(names)));
          }
          PairDef d;
          d.material_a = text(names[0], join_index(p.at("materials"), 0));
          d.material_b = text(names[1], join_index(p.at("materials"), 1));
          check_material(d.material_a, join_index(p.at("materials"), 0));
          check_material(d.material_b, join_index(p.at("materials"), 1));
          d.normal_stiffness = p.opt("kn", Dim::stiffness, Check::positive);
          d.shear_stiffness = p.opt("ks", Dim::stiffness, Check::positive);
          d.friction = p.opt("friction", Dim::none, Check::friction);
          if (!d.normal_stiffness && !d.shear_stiffness && !d.friction) {
            fail(p.path(), "gives none of kn, ks, friction");
          }
          const auto key = std::minmax(d.material_a, d.material_b);
          const auto [it, fresh] = seen.emplace(std::make_pair(key.first, key.second), i);
          if (!fresh) {
            fail(p.at("materials"), "the pair " + d.material_a + "-" + d.material_b +
                                        " is already given in " +
                                        join_index(pairs_path, it->second));
          }
          w.pairs.push_back(d);
        }
      }
      if (const json* visc = co.find("viscous")) viscous(*visc);
    }
  }

  // Under contact-level stiffness every pair of different materials that can meet (body-body,
  // body-wall) needs explicit kn and ks; build_world refuses it otherwise.
  void check_contact_pairs() const {
    const WorldDef& w = c_.world;
    if (w.stiffness_combination != StiffnessCombination::contact) return;
    std::set<std::string> bodies, walls;
    for (const TemplateDef& t : w.templates)
      bodies.insert(t.material);
    for (const WallDef& wall : w.walls)
      walls.insert(wall.material);
    if (c_.silo) walls.insert(c_.silo->wall_material);
    std::set<std::pair<std::string, std::string>> needed;
    for (const std::string& a : bodies) {
      for (const std::string& b : bodies) {
        if (a < b) needed.emplace(a, b);
      }
      for (const std::string& b : walls) {
        if (a != b) needed.insert(std::minmax(a, b));
      }
    }
    std::vector<std::string> missing;
    for (const auto& pair : needed) {
      const std::string& a = pair.first;
      const std::string& b = pair.second;
      const bool given = std::any_of(w.pairs.begin(), w.pairs.end(), [&](const PairDef& p) {
        const bool match =
            (p.material_a == a && p.material_b == b) || (p.material_a == b && p.material_b == a);
        return match && p.normal_stiffness && p.shear_stiffness;
      });
      if (!given) missing.push_back(a + "-" + b);
    }
    if (!missing.empty()) {
      fail("contact.pairs",
           "stiffness_combination \"contact\" needs kn and ks in contact.pairs for every pair of "
           "different materials that can meet; missing: " +
               join_list(missing));
    }
  }

  void viscous(const json& v) {
    const Obj vo(v, "contact.viscous",
                 {"normal_ratio", "shear_ratio", "restitution", "shear_restitution"});
    ViscousDampingDef& d = c_.world.viscous;
    d.enabled = true;
    const auto from_restitution = [&](std::string_view key) {
      const double e = vo.req(key, Dim::none);
      if (!(e > 0.0 && e <= 1.0)) {
        fail(vo.at(key), "must be in (0, 1] (got " + shown(*vo.find(key)) + ")");
      }
      if (e < kMinimumRestitution) {
        fail(vo.at(key), "must be at least " + number_text(kMinimumRestitution) +
                             ": a lower restitution needs an overdamped dashpot (give the ratio "
                             "instead, e.g. normal_ratio)");
      }
      return damping_ratio_from_restitution(e);
    };
    if (vo.has("normal_ratio") && vo.has("restitution")) {
      fail(vo.at("restitution"), "give either normal_ratio or restitution, not both");
    }
    if (vo.has("shear_ratio") && vo.has("shear_restitution")) {
      fail(vo.at("shear_restitution"), "give either shear_ratio or shear_restitution, not both");
    }
    if (vo.has("restitution")) {
      d.normal_ratio = from_restitution("restitution");
    } else {
      d.normal_ratio = vo.get("normal_ratio", Dim::none, 0.0, Check::damping);
    }
    if (vo.has("shear_restitution")) {
      d.shear_ratio = from_restitution("shear_restitution");
    } else {
      d.shear_ratio = vo.get("shear_ratio", Dim::none, 0.0, Check::damping);
    }
  }

  void templates(const Obj& root) {
    const json* all = root.find("templates");
    if (all == nullptr) return;
    if (!all->is_object()) fail("templates", "must be an object name -> template" + got_kind(*all));
    for (const auto& item : all->items()) {
      const std::string path = join_key("templates", item.key());
      check_name(item.key(), path);
      const Obj t(item.value(), path, {"material", "pebbles", "label"});
      TemplateDef d;
      d.name = item.key();
      d.material = t.req_string("material");
      check_material(d.material, t.at("material"));
      if (!(material(d.material)->density > 0.0)) {
        fail(t.at("material"), "material " + in_quotes(d.material) +
                                   " has no density (bodies need materials." + d.material +
                                   ".density)");
      }
      const std::string pebbles_path = t.at("pebbles");
      const json& list = array_at(t.need("pebbles"), pebbles_path);
      if (list.empty()) fail(pebbles_path, "needs at least one pebble");
      for (std::size_t i = 0; i < list.size(); ++i) {
        const std::string p = join_index(pebbles_path, i);
        const json& e = list[i];
        PebbleDef pebble;
        if (e.is_array()) {
          if (e.size() != 3) {
            fail(p, "must be [x, y, r] (got " + std::to_string(e.size()) + " values)");
          }
          pebble.x = quantity(e[0], join_key(p, "x"), Dim::length);
          pebble.y = quantity(e[1], join_key(p, "y"), Dim::length);
          pebble.radius = quantity(e[2], join_key(p, "r"), Dim::length);
          apply(Check::positive, pebble.radius, e[2], join_key(p, "r"));
        } else if (e.is_object()) {
          const Obj po(e, p, {"x", "y", "r"});
          pebble.x = po.get("x", Dim::length, 0.0);
          pebble.y = po.get("y", Dim::length, 0.0);
          pebble.radius = po.req("r", Dim::length, Check::positive);
        } else {
          fail(p, "must be [x, y, r] or {\"x\", \"y\", \"r\"}" + got_kind(e));
        }
        d.pebbles.push_back(pebble);
      }
      check_connected(d.pebbles, pebbles_path);
      d.label = t.opt_string("label").value_or(d.name);
      template_index_[d.name] = c_.world.templates.size();
      c_.world.templates.push_back(std::move(d));
    }
  }

  void walls(const Obj& root) {
    const json* all = root.find("walls");
    if (all == nullptr) return;
    const json& list = array_at(*all, "walls");
    std::map<std::string, std::size_t> names;
    for (std::size_t i = 0; i < list.size(); ++i) {
      const Obj w(list[i], join_index("walls", i),
                  {"name", "start", "end", "material", "motion", "group"});
      WallDef d;
      d.name = w.opt_string("name").value_or("wall_" + std::to_string(i));
      check_name(d.name, w.at("name"));
      const auto [it, fresh] = names.emplace(d.name, i);
      if (!fresh) {
        fail(w.at("name"), "duplicate wall name " + in_quotes(d.name) + " (also walls[" +
                               std::to_string(it->second) + "])");
      }
      d.start = w.req_vec("start", Dim::length);
      d.end = w.req_vec("end", Dim::length);
      if (std::hypot(d.end[0] - d.start[0], d.end[1] - d.start[1]) < 1e-9) {
        fail(w.path(), "has zero length (start and end are less than 1 nm apart)");
      }
      d.material = w.req_string("material");
      check_material(d.material, w.at("material"));
      if (const json* m = w.find("motion")) motion(*m, w.at("motion"), d);
      d.group = w.opt_string("group").value_or("");
      c_.world.walls.push_back(std::move(d));
    }
  }

  static void motion(const json& v, const std::string& path, WallDef& d) {
    const Obj m(v, path, {"type", "velocity", "angular_velocity", "pivot"});
    m.need("type");
    d.motion = m.choice("type",
                        {{"fixed", WallMotion::fixed},
                         {"translate", WallMotion::translate},
                         {"rotate", WallMotion::rotate}},
                        WallMotion::fixed);
    const auto forbid = [&](std::string_view key, const char* allowed) {
      if (m.has(key)) fail(m.at(key), std::string("only for motion type ") + allowed);
    };
    switch (d.motion) {
      case WallMotion::fixed:
        forbid("velocity", "translate or rotate");
        forbid("angular_velocity", "rotate");
        forbid("pivot", "rotate");
        break;
      case WallMotion::translate:
        d.velocity = m.req_vec("velocity", Dim::velocity);
        forbid("angular_velocity", "rotate");
        forbid("pivot", "rotate");
        break;
      case WallMotion::rotate:
        d.angular_velocity = m.req("angular_velocity", Dim::angular_velocity);
        d.pivot = m.req_vec("pivot", Dim::length);
        d.velocity = m.opt_vec("velocity", Dim::velocity).value_or(Vec2{0.0, 0.0});
        break;
    }
  }

  void silo(const json& v) {
    const Obj s(v, "silo",
                {"half_width", "cylinder_height", "extra_wall_height", "hopper_half_angle_deg",
                 "outlet_width", "sections_per_side", "wall_material", "delete_below", "lid"});
    SiloDef d;
    d.half_width = s.get("half_width", Dim::length, d.half_width, Check::positive);
    d.cylinder_height = s.get("cylinder_height", Dim::length, d.cylinder_height, Check::positive);
    d.extra_wall_height =
        s.get("extra_wall_height", Dim::length, d.extra_wall_height, Check::non_negative);
    d.hopper_half_angle_deg =
        s.get("hopper_half_angle_deg", Dim::angle_deg, d.hopper_half_angle_deg);
    if (!(d.hopper_half_angle_deg > 0.0 && d.hopper_half_angle_deg < 90.0)) {
      fail(s.at("hopper_half_angle_deg"), "must be in (0, 90) degrees from the vertical (got " +
                                              shown(*s.find("hopper_half_angle_deg")) + ")");
    }
    d.outlet_width = s.get("outlet_width", Dim::length, d.outlet_width, Check::positive);
    if (d.outlet_width >= 2.0 * d.half_width) {
      fail(s.at("outlet_width"), "the outlet (" + number_text(d.outlet_width) +
                                     " m) must be narrower than the cylinder (2 x half_width = " +
                                     number_text(2.0 * d.half_width) + " m)");
    }
    d.sections_per_side = static_cast<int>(std::min<std::int64_t>(
        s.opt_int("sections_per_side", 1).value_or(d.sections_per_side), 1000000));
    d.wall_material = s.req_string("wall_material");
    check_material(d.wall_material, s.at("wall_material"));
    d.delete_below = s.get("delete_below", Dim::length, d.delete_below, Check::positive);
    d.lid = s.opt_bool("lid").value_or(d.lid);
    c_.silo = d;
  }

  void bodies(const Obj& root) {
    if (auto flag = root.opt_bool("allow_initial_overlap")) c_.allow_initial_overlap = *flag;
    const json* all = root.find("bodies");
    if (all == nullptr) return;
    const json& list = array_at(*all, "bodies");
    for (std::size_t i = 0; i < list.size(); ++i) {
      const Obj b(list[i], join_index("bodies", i),
                  {"template", "position", "angle", "velocity", "angular_velocity"});
      BodyDef d;
      d.template_name = b.req_string("template");
      check_template(d.template_name, b.at("template"));
      d.position = b.req_vec("position", Dim::length);
      d.angle = b.get("angle", Dim::angle, 0.0);
      d.velocity = b.opt_vec("velocity", Dim::velocity).value_or(Vec2{0.0, 0.0});
      d.angular_velocity = b.get("angular_velocity", Dim::angular_velocity, 0.0);
      c_.bodies.push_back(d);
    }
  }

  void generation(const Obj& root) {
    const json* all = root.find("generation");
    if (all == nullptr) return;
    const json& list = array_at(*all, "generation");
    std::map<std::string, std::size_t> seen;
    for (std::size_t i = 0; i < list.size(); ++i) {
      const Obj g(list[i], join_index("generation", i), {"template", "count", "size_spread"});
      GenerationDef d;
      d.template_name = g.req_string("template");
      check_template(d.template_name, g.at("template"));
      const auto [it, fresh] = seen.emplace(d.template_name, i);
      if (!fresh) {
        fail(g.at("template"), "template " + in_quotes(d.template_name) +
                                   " is already generated by generation[" +
                                   std::to_string(it->second) + "]");
      }
      g.need("count");
      d.count = *g.opt_int("count", 1);
      d.size_spread = g.get("size_spread", Dim::none, 0.0, Check::damping);
      c_.generation.push_back(d);
    }
  }

  void stages_or_run(const Obj& root) {
    const json* stages = root.find("stages");
    const json* run = root.find("run");
    if (stages != nullptr && run != nullptr) {
      fail("run", "give either \"stages\" (silo pipeline) or \"run\" (plain run), not both");
    }
    if (stages == nullptr && run == nullptr) {
      fail("stages", "required key is missing (or give \"run\" for a plain run)");
    }
    if (run != nullptr) {
      const Obj r(*run, "run", {"duration"});
      PlainRunDef d;
      d.duration = r.req("duration", Dim::time, Check::positive);
      if (c_.silo) fail("silo", "only with \"stages\"; a plain run gives its walls in \"walls\"");
      if (!c_.generation.empty() || root.has("generation")) {
        fail("generation",
             "only with \"stages\" (the fill stage creates these bodies); a plain "
             "run places its bodies in \"bodies\"");
      }
      c_.plain_run = d;
      return;
    }
    const Obj s(*stages, "stages", {"fill", "settle", "discharge"});
    if (!c_.silo) fail("silo", "required key is missing (silo stages need a silo)");
    if (c_.generation.empty()) {
      fail("generation", root.has("generation")
                             ? "needs at least one entry for silo stages"
                             : "required key is missing (the fill stage needs bodies to create)");
    }
    if (const json* v = s.find("fill")) fill(*v);
    if (const json* v = s.find("settle")) settle(*v);
    if (const json* v = s.find("discharge")) discharge(*v);
  }

  void fill(const json& v) {
    const Obj f(v, "stages.fill",
                {"mode", "inlet_width", "inlet_height", "drop_height", "insertion_rate",
                 "inlet_velocity", "friction", "max_time", "settle_speed", "seed"});
    FillDef& d = c_.fill;
    d.mode = f.choice("mode", {{"central", FillMode::central}, {"rain", FillMode::rain}}, d.mode);
    d.inlet_width = f.get("inlet_width", Dim::length, d.inlet_width, Check::positive);
    if (d.inlet_width > 2.0 * c_.silo->half_width) {
      fail(f.at("inlet_width"), "the inlet (" + number_text(d.inlet_width) +
                                    " m) is wider than the cylinder (2 x half_width = " +
                                    number_text(2.0 * c_.silo->half_width) + " m)");
    }
    d.inlet_height = f.get("inlet_height", Dim::length, d.inlet_height, Check::positive);
    d.drop_height = f.get("drop_height", Dim::length, d.drop_height, Check::non_negative);
    d.insertion_rate = f.get("insertion_rate", Dim::rate, d.insertion_rate, Check::non_negative);
    d.inlet_velocity =
        f.get("inlet_velocity", Dim::velocity, d.inlet_velocity, Check::non_negative);
    d.friction = f.get("friction", Dim::none, d.friction, Check::friction);
    d.max_time = f.get("max_time", Dim::time, d.max_time, Check::positive);
    d.settle_speed = f.get("settle_speed", Dim::velocity, d.settle_speed, Check::positive);
    if (auto seed = f.opt_int("seed", 0)) d.seed = static_cast<std::uint64_t>(*seed);
  }

  void settle(const json& v) {
    const Obj s(v, "stages.settle",
                {"kinetic_energy_per_body", "rms_speed", "min_time", "max_time"});
    SettleDef& d = c_.settle;
    d.kinetic_energy_per_body =
        s.get("kinetic_energy_per_body", Dim::energy, d.kinetic_energy_per_body, Check::positive);
    d.rms_speed = s.get("rms_speed", Dim::velocity, d.rms_speed, Check::positive);
    d.min_time = s.get("min_time", Dim::time, d.min_time, Check::non_negative);
    d.max_time = s.get("max_time", Dim::time, d.max_time, Check::positive);
    if (d.min_time > d.max_time) {
      fail(s.at("min_time"), "must not exceed max_time (" + number_text(d.min_time) + " s > " +
                                 number_text(d.max_time) + " s)");
    }
  }

  void discharge(const json& v) {
    const Obj s(v, "stages.discharge", {"max_time", "stop_after_idle"});
    DischargeDef& d = c_.discharge;
    d.max_time = s.get("max_time", Dim::time, d.max_time, Check::positive);
    d.stop_after_idle = s.get("stop_after_idle", Dim::time, d.stop_after_idle, Check::positive);
  }

  void integration(const json& v) {
    const Obj in(v, "integration",
                 {"gravity", "damping_mode", "damp_gravity", "time_step", "safety_factor", "skin",
                  "sort_interval", "adaptive_skin_steps", "force_strategy", "multi_rate",
                  "substeps", "inner_substeps", "fast_safety_factor"});
    WorldDef& w = c_.world;
    w.gravity = in.opt_vec("gravity", Dim::acceleration).value_or(w.gravity);
    w.damping_mode =
        in.choice("damping_mode",
                  {{"per_component", DampingMode::per_component}, {"vector", DampingMode::vector}},
                  w.damping_mode);
    w.damp_gravity = in.opt_bool("damp_gravity").value_or(w.damp_gravity);
    w.time_step = in.opt("time_step", Dim::time, Check::positive);
    w.safety_factor = in.get("safety_factor", Dim::none, w.safety_factor, Check::positive);
    if (w.safety_factor > 1.0) {
      fail(in.at("safety_factor"),
           "must be in (0, 1] (got " + shown(*in.find("safety_factor")) + ")");
    }
    w.skin = in.get("skin", Dim::length, w.skin, Check::non_negative);
    w.sort_interval = static_cast<int>(std::min<std::int64_t>(
        in.opt_int("sort_interval", 0).value_or(w.sort_interval), 1000000000));
    w.adaptive_skin_steps = static_cast<int>(std::min<std::int64_t>(
        in.opt_int("adaptive_skin_steps", 0).value_or(w.adaptive_skin_steps), 1000000));
    w.force_strategy = in.choice(
        "force_strategy", {{"colored", ForceStrategy::colored}, {"gather", ForceStrategy::gather}},
        w.force_strategy);
    w.multi_rate = in.opt_bool("multi_rate").value_or(w.multi_rate);
    w.fast_safety_factor =
        in.get("fast_safety_factor", Dim::none, w.fast_safety_factor, Check::positive);
    if (w.fast_safety_factor > 1.0)
      fail(in.at("fast_safety_factor"),
           "must be in (0, 1] (got " + shown(*in.find("fast_safety_factor")) + ")");
    w.substeps = static_cast<int>(
        std::min<std::int64_t>(in.opt_int("substeps", 1).value_or(w.substeps), 100000));
    w.inner_substeps = static_cast<int>(
        std::min<std::int64_t>(in.opt_int("inner_substeps", 0).value_or(w.inner_substeps), 100000));
  }

  void domain(const Obj& root) {
    WorldDef& w = c_.world;
    if (const json* v = root.find("domain")) {
      const Obj d(*v, "domain", {"min", "max"});
      w.domain_min = d.req_vec("min", Dim::length);
      w.domain_max = d.req_vec("max", Dim::length);
      if (!(w.domain_min[0] < w.domain_max[0] && w.domain_min[1] < w.domain_max[1])) {
        fail("domain", "min must be below max in both x and y (got min [" +
                           number_text(w.domain_min[0]) + ", " + number_text(w.domain_min[1]) +
                           "], max [" + number_text(w.domain_max[0]) + ", " +
                           number_text(w.domain_max[1]) + "])");
      }
      return;
    }
    if (!c_.silo) fail("domain", "required key is missing (a case without a silo needs a domain)");
    // Derived from the silo: the hopper runs from the cylinder (y = 0) down to the outlet.
    const SiloDef& s = *c_.silo;
    const double angle = s.hopper_half_angle_deg * kPi / 180.0;
    const double hopper_depth =
        (s.half_width - 0.5 * s.outlet_width) * std::cos(angle) / std::sin(angle);
    w.domain_min = {-s.half_width - 0.05, -hopper_depth - s.delete_below - 0.05};
    // With a lid the silo is closed; without one, room above the walls for bodies thrown up
    // during the fill (dust can be, at a few m/s).
    w.domain_max = {s.half_width + 0.05,
                    s.cylinder_height + s.extra_wall_height + (s.lid ? 0.05 : 1.0)};
  }

  void output(const json& v) {
    const Obj o(v, "output",
                {"pressure_interval", "discharge_interval", "snapshot_interval", "vtk_binary",
                 "force_chain_time", "checkpoint_interval", "circles", "relative_compaction"});
    OutputDef& d = c_.output;
    d.pressure_interval =
        o.get("pressure_interval", Dim::time, d.pressure_interval, Check::positive);
    d.discharge_interval =
        o.get("discharge_interval", Dim::time, d.discharge_interval, Check::positive);
    d.snapshot_interval =
        o.get("snapshot_interval", Dim::time, d.snapshot_interval, Check::non_negative);
    d.vtk_binary = o.opt_bool("vtk_binary").value_or(d.vtk_binary);
    d.force_chain_time =
        o.get("force_chain_time", Dim::time, d.force_chain_time, Check::non_negative);
    d.checkpoint_interval =
        o.get("checkpoint_interval", Dim::time, d.checkpoint_interval, Check::non_negative);
    if (const json* circles = o.find("circles")) {
      const json& list = array_at(*circles, o.at("circles"));
      for (std::size_t i = 0; i < list.size(); ++i) {
        const Obj co(list[i], join_index(o.at("circles"), i), {"centre", "radius"});
        MeasureCircleDef circle;
        circle.centre = co.req_vec("centre", Dim::length);
        circle.radius = co.req("radius", Dim::length, Check::positive);
        d.circles.push_back(circle);
      }
    }
    d.relative_compaction =
        o.get("relative_compaction", Dim::none, d.relative_compaction, Check::fraction);
  }

  static std::vector<std::pair<int, double>> peaks(const json& v, const std::string& path) {
    if (!v.is_object()) {
      fail(path,
           "must be an object monitor point -> pressure, e.g. {\"1\": 3455.14}" + got_kind(v));
    }
    std::vector<std::pair<int, double>> out;
    for (const auto& item : v.items()) {
      const std::string p = join_key(path, item.key());
      int point = 0;
      const std::string& key = item.key();
      const auto [end, ec] = std::from_chars(key.data(), key.data() + key.size(), point);
      if (ec != std::errc() || end != key.data() + key.size() || point < 1 ||
          std::to_string(point) != key) {
        fail(p, "monitor point must be a positive integer such as \"1\"");
      }
      const double pressure = quantity(item.value(), p, Dim::pressure);
      apply(Check::non_negative, pressure, item.value(), p);
      out.emplace_back(point, pressure);
    }
    std::sort(out.begin(), out.end());
    return out;
  }

  void paper(const json& v) {
    const Obj p(v, "paper",
                {"storage_height", "discharge_time", "porosity_3d", "coordination_number",
                 "contacts_at_force_chain_time", "peak_pressure", "peak_pressure_test"});
    PaperValues& d = c_.paper;
    d.storage_height = p.opt("storage_height", Dim::length, Check::positive);
    d.discharge_time = p.opt("discharge_time", Dim::time, Check::positive);
    d.porosity_3d = p.opt("porosity_3d", Dim::none, Check::damping);
    d.coordination_number = p.opt("coordination_number", Dim::none, Check::non_negative);
    d.contacts_at_force_chain_time =
        p.opt("contacts_at_force_chain_time", Dim::none, Check::non_negative);
    if (const json* peak = p.find("peak_pressure"))
      d.peak_pressure = peaks(*peak, p.at("peak_pressure"));
    if (const json* peak = p.find("peak_pressure_test")) {
      d.peak_pressure_test = peaks(*peak, p.at("peak_pressure_test"));
    }
  }

  // Explicit bodies: inside the domain, and not overlapping each other.
  void check_bodies() const {
    const WorldDef& w = c_.world;
    struct Placed {
      std::vector<double> x, y, r;
      double cx = 0.0, cy = 0.0, bound = 0.0;
    };
    std::vector<Placed> placed;
    std::map<std::string, Vec2> centroids;
    for (std::size_t i = 0; i < c_.bodies.size(); ++i) {
      const BodyDef& b = c_.bodies[i];
      const std::string path = join_index("bodies", i);
      for (int k = 0; k < 2; ++k) {
        if (b.position[k] < w.domain_min[k] || b.position[k] > w.domain_max[k]) {
          fail(join_key(path, "position"),
               "[" + number_text(b.position[0]) + ", " + number_text(b.position[1]) +
                   "] is outside the domain [" + number_text(w.domain_min[0]) + ", " +
                   number_text(w.domain_max[0]) + "] x [" + number_text(w.domain_min[1]) + ", " +
                   number_text(w.domain_max[1]) + "]");
        }
      }
      const TemplateDef& t = w.templates[template_index_.at(b.template_name)];
      auto it = centroids.find(t.name);
      if (it == centroids.end()) it = centroids.emplace(t.name, union_centroid(t.pebbles)).first;
      const Vec2 centroid = it->second;
      Placed p;
      p.cx = b.position[0];
      p.cy = b.position[1];
      const double c = std::cos(b.angle), s = std::sin(b.angle);
      for (const PebbleDef& pebble : t.pebbles) {
        const double ox = pebble.x - centroid[0], oy = pebble.y - centroid[1];
        p.x.push_back(p.cx + c * ox - s * oy);
        p.y.push_back(p.cy + s * ox + c * oy);
        p.r.push_back(pebble.radius);
        p.bound = std::max(p.bound, std::hypot(ox, oy) + pebble.radius);
      }
      placed.push_back(std::move(p));
    }
    if (c_.allow_initial_overlap) return;
    // Touching is allowed: an overlap must exceed 1e-9 of the radii sum (round-off in lattices).
    constexpr double kSlack = 1.0 - 1e-9;
    for (std::size_t i = 0; i < placed.size(); ++i) {
      const Placed& a = placed[i];
      for (std::size_t j = 0; j < i; ++j) {
        const Placed& b = placed[j];
        if (std::hypot(a.cx - b.cx, a.cy - b.cy) >= a.bound + b.bound) continue;
        for (std::size_t pa = 0; pa < a.r.size(); ++pa) {
          for (std::size_t pb = 0; pb < b.r.size(); ++pb) {
            const double d = std::hypot(a.x[pa] - b.x[pb], a.y[pa] - b.y[pb]);
            const double reach = (a.r[pa] + b.r[pb]) * kSlack;
            if (d < reach) {
              fail(join_index("bodies", i),
                   "overlaps bodies[" + std::to_string(j) + "] (pebble " + std::to_string(pa) +
                       " and pebble " + std::to_string(pb) + ": centre distance " + number_text(d) +
                       " m < radii sum " + number_text(a.r[pa] + b.r[pb]) +
                       " m); set \"allow_initial_overlap\": true to allow it");
            }
          }
        }
      }
    }
  }
};

// ----- JSON text ------------------------------------------------------------------------------

// 1-based line and column (in characters, not bytes) of the 1-based byte index nlohmann reports.
std::pair<std::size_t, std::size_t> line_column(const std::string& text, std::size_t byte) {
  const std::size_t pos = std::min(byte == 0 ? 0 : byte - 1, text.size());
  std::size_t line = 1, column = 1;
  for (std::size_t i = 0; i < pos; ++i) {
    const auto ch = static_cast<unsigned char>(text[i]);
    if (ch == '\n') {
      ++line;
      column = 1;
    } else if ((ch & 0xC0) != 0x80) {  // not a UTF-8 continuation byte
      ++column;
    }
  }
  return {line, column};
}

// nlohmann's message without its "[json.exception...] parse error at line L, column C: " prefix.
std::string parse_error_detail(const std::string& what) {
  const std::size_t column = what.find("column ");
  if (column != std::string::npos) {
    const std::size_t colon = what.find(": ", column);
    if (colon != std::string::npos) return what.substr(colon + 2);
  }
  const std::size_t bracket = what.find("] ");
  return bracket == std::string::npos ? what : what.substr(bracket + 2);
}

// Parses JSON text, rejecting duplicate keys (nlohmann would keep the last one silently).
json parse_json_text(const std::string& text) {
  struct Frame {
    bool array = false;
    std::string key;
    std::size_t index = 0;
    std::set<std::string> keys;
  };
  std::vector<Frame> stack;
  const auto path_of_stack = [&stack]() {
    std::string path;
    for (const Frame& f : stack) {
      path = f.array ? join_index(path, f.index) : join_key(path, f.key);
    }
    return path;
  };
  const auto element_done = [&stack]() {
    if (!stack.empty() && stack.back().array) ++stack.back().index;
  };
  json::parser_callback_t callback = [&](int, json::parse_event_t event, json& parsed) {
    switch (event) {
      case json::parse_event_t::object_start:
        stack.push_back(Frame{});
        break;
      case json::parse_event_t::array_start:
        stack.push_back(Frame{true, {}, 0, {}});
        break;
      case json::parse_event_t::key: {
        Frame& top = stack.back();
        top.key = parsed.get<std::string>();
        if (!top.keys.insert(top.key).second) {
          fail(path_of_stack(), "duplicate key (given twice in the same object)");
        }
        break;
      }
      case json::parse_event_t::object_end:
      case json::parse_event_t::array_end:
        stack.pop_back();
        element_done();
        break;
      case json::parse_event_t::value:
        element_done();
        break;
    }
    return true;
  };
  try {
    return json::parse(text, callback);
  } catch (const json::parse_error& e) {
    const auto [line, column] = line_column(text, e.byte);
    fail(std::to_string(line) + ":" + std::to_string(column),
         "JSON " + parse_error_detail(e.what()));
  }
}

}  // namespace

CaseDef parse_case(const json& j, const std::string& source_name) {
  return CaseParser(source_name).parse(j);
}

CaseDef parse_case_text(const std::string& text, const std::string& source_name) {
  return parse_case(parse_json_text(text), source_name);
}

CaseDef load_case(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error(path + ": cannot open the case file");
  std::ostringstream buffer;
  buffer << in.rdbuf();
  if (in.bad()) throw std::runtime_error(path + ": cannot read the case file");
  return parse_case_text(buffer.str(), path);
}

}  // namespace gf
