#include "io/vtk.h"

#include <fmt/format.h>
#include <bit>
#include <cerrno>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <type_traits>

namespace gf {

static_assert(std::endian::native == std::endian::little,
              "the appended VTK data is written as the host's bytes, declared LittleEndian");

namespace {

// Writes `text` to path atomically: path + ".tmp", then rename over path.
void write_file_atomically(const std::string& path, const std::string& text) {
  const std::string tmp = path + ".tmp";
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out)
      throw std::runtime_error(
          fmt::format("cannot open {} for writing: {}", tmp, std::strerror(errno)));
    out.write(text.data(), static_cast<std::streamsize>(text.size()));
    out.close();
    if (!out) {
      std::error_code ignored;
      std::filesystem::remove(tmp, ignored);
      throw std::runtime_error(fmt::format("cannot write {}", tmp));
    }
  }
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) {
    std::error_code ignored;
    std::filesystem::remove(tmp, ignored);
    throw std::runtime_error(fmt::format("cannot rename {} to {}: {}", tmp, path, ec.message()));
  }
}

std::string xml_escape(const std::string& s) {
  std::string out;
  out.reserve(s.size());
  for (char c : s) {
    switch (c) {
      case '&':
        out += "&amp;";
        break;
      case '<':
        out += "&lt;";
        break;
      case '>':
        out += "&gt;";
        break;
      case '"':
        out += "&quot;";
        break;
      case '\'':
        out += "&apos;";
        break;
      default:
        out += c;
    }
  }
  return out;
}

template <class T>
constexpr const char* vtk_type_name() {
  if constexpr (std::is_same_v<T, double>)
    return "Float64";
  else if constexpr (std::is_same_v<T, float>)
    return "Float32";
  else if constexpr (std::is_same_v<T, std::int64_t>)
    return "Int64";
  else if constexpr (std::is_same_v<T, std::int32_t>)
    return "Int32";
  else if constexpr (std::is_same_v<T, std::uint8_t>)
    return "UInt8";
  else
    static_assert(sizeof(T) == 0, "unsupported VTK array type");
}

// One PolyData piece: the XML goes to `xml_`, the raw blocks (binary) to `appended_`.
class VtpWriter {
 public:
  explicit VtpWriter(bool binary) : binary_(binary) {
    xml_ =
        "<?xml version=\"1.0\"?>\n"
        "<VTKFile type=\"PolyData\" version=\"1.0\" byte_order=\"LittleEndian\" "
        "header_type=\"UInt64\">\n"
        "  <PolyData>\n";
  }

  void open(const std::string& tag) {
    xml_ += fmt::format("{}<{}>\n", indent(), tag);
    ++depth_;
  }
  void open(const std::string& tag, const std::string& attributes) {
    xml_ += fmt::format("{}<{} {}>\n", indent(), tag, attributes);
    ++depth_;
  }
  void close(const std::string& tag) {
    --depth_;
    xml_ += fmt::format("{}</{}>\n", indent(), tag);
  }

  // One DataArray of values.size() / components tuples. `name` may be empty (Points).
  template <class T>
  void array(const std::string& name, int components, const std::vector<T>& values,
             const std::string& extra_attributes = {}) {
    std::string head = fmt::format("{}<DataArray type=\"{}\"", indent(), vtk_type_name<T>());
    if (!name.empty()) head += fmt::format(" Name=\"{}\"", xml_escape(name));
    head += fmt::format(" NumberOfComponents=\"{}\"", components);
    if (!extra_attributes.empty()) head += " " + extra_attributes;
    if (binary_) {
      xml_ += head + fmt::format(" format=\"appended\" offset=\"{}\"/>\n", appended_.size());
      const std::uint64_t nbytes = values.size() * sizeof(T);
      append_bytes(&nbytes, sizeof nbytes);
      if (nbytes > 0) append_bytes(values.data(), nbytes);
      return;
    }
    xml_ += head + " format=\"ascii\">\n";
    constexpr std::size_t per_line = 9;
    for (std::size_t k = 0; k < values.size(); ++k) {
      if (k % per_line == 0) xml_ += indent() + "  ";
      if constexpr (std::is_floating_point_v<T>)
        xml_ += fmt::format("{}", values[k]);  // shortest representation that round-trips
      else
        xml_ += fmt::format("{}", static_cast<std::int64_t>(values[k]));
      xml_ += (k % per_line == per_line - 1 || k + 1 == values.size()) ? '\n' : ' ';
    }
    xml_ += indent() + "</DataArray>\n";
  }

  // Verts or Lines: cells of `cell_size` consecutive points each, n_cells of them.
  void consecutive_cells(const std::string& tag, std::size_t n_cells, int cell_size) {
    std::vector<std::int64_t> connectivity(n_cells * cell_size), offsets(n_cells);
    for (std::size_t k = 0; k < connectivity.size(); ++k)
      connectivity[k] = static_cast<std::int64_t>(k);
    for (std::size_t k = 0; k < n_cells; ++k)
      offsets[k] = static_cast<std::int64_t>((k + 1) * cell_size);
    open(tag);
    array("connectivity", 1, connectivity);
    array("offsets", 1, offsets);
    close(tag);
  }

  void field_time(double time) {
    open("FieldData");
    array("TimeValue", 1, std::vector<double>{time}, "NumberOfTuples=\"1\"");
    close("FieldData");
  }

  void write(const std::string& path) {
    std::string text = std::move(xml_);
    text += "  </PolyData>\n";
    if (binary_) {
      text += "  <AppendedData encoding=\"raw\">\n   _";
      text += appended_;
      text += "\n  </AppendedData>\n";
    }
    text += "</VTKFile>\n";
    write_file_atomically(path, text);
  }

 private:
  std::string indent() const { return std::string(2 * static_cast<std::size_t>(depth_), ' '); }
  void append_bytes(const void* data, std::size_t n) {
    appended_.append(static_cast<const char*>(data), n);
  }

  bool binary_;
  int depth_ = 2;
  std::string xml_, appended_;
};

std::string piece_attributes(std::size_t points, std::size_t verts, std::size_t lines) {
  return fmt::format(
      "NumberOfPoints=\"{}\" NumberOfVerts=\"{}\" NumberOfLines=\"{}\" NumberOfStrips=\"0\" "
      "NumberOfPolys=\"0\"",
      points, verts, lines);
}

// The pair list's force columns are valid only if they match the candidate columns (they are
// cleared by a structural change until the next rebuild).
std::size_t pebble_pairs_with_forces(const PairList& pl) {
  return pl.normal_force.size() == pl.pair_count() && pl.shear.size() == pl.pair_count() &&
                 pl.sliding.size() == pl.pair_count()
             ? pl.pair_count()
             : 0;
}
std::size_t wall_pairs_with_forces(const PairList& pl) {
  const std::size_t n = pl.wall_pair_count();
  return pl.wall_normal_force.size() == n && pl.wall_shear.size() == n &&
                 pl.wall_sliding.size() == n && pl.wall_point_x.size() == n &&
                 pl.wall_point_y.size() == n
             ? n
             : 0;
}

// The end of a piece: its points, `cells` cells of `cell_size` consecutive points each ("Verts"
// of one for particles, "Lines" of two for contacts and walls), the file.
void finish_piece(VtpWriter& w, const std::vector<double>& points, const std::string& cell_tag,
                  std::size_t cells, int cell_size, const std::string& path) {
  w.open("Points");
  w.array("Points", 3, points);
  w.close("Points");
  w.consecutive_cells(cell_tag, cells, cell_size);
  w.close("Piece");
  w.write(path);
}

}  // namespace

int vtk_kind_code(const std::string& label) {
  if (label == "grain") return 0;
  if (label == "dust") return 2;
  return 1;
}

void write_particles_vtp(const World& world, const std::string& path, bool binary) {
  const Bodies& b = world.bodies;
  const Pebbles& p = world.pebbles;
  const PairList& pl = world.pairs;
  const std::size_t n = p.size();

  std::vector<std::int32_t> kind_of_template(world.templates.size());
  for (std::size_t t = 0; t < world.templates.size(); ++t)
    kind_of_template[t] = vtk_kind_code(world.templates[t].label);

  std::vector<double> points(3 * n), velocity(3 * n), omega(n);
  std::vector<std::int64_t> body_id(n);
  std::vector<std::int32_t> kind(n), contact_count(n, 0);
  for (std::size_t k = 0; k < n; ++k) {
    const std::uint32_t owner = p.body[k];
    points[3 * k] = p.x[k];
    points[3 * k + 1] = p.y[k];
    points[3 * k + 2] = 0.0;
    const double rx = p.x[k] - b.x[owner], ry = p.y[k] - b.y[owner];
    velocity[3 * k] = b.vx[owner] - b.omega[owner] * ry;
    velocity[3 * k + 1] = b.vy[owner] + b.omega[owner] * rx;
    velocity[3 * k + 2] = 0.0;
    omega[k] = b.omega[owner];
    body_id[k] = b.id[owner];
    kind[k] = kind_of_template[b.template_id[owner]];
  }
  for (std::size_t k = 0, m = pebble_pairs_with_forces(pl); k < m; ++k) {
    if (!(pl.normal_force[k] > 0.0)) continue;
    ++contact_count[pl.pebble_a[k]];
    ++contact_count[pl.pebble_b[k]];
  }
  for (std::size_t k = 0, m = wall_pairs_with_forces(pl); k < m; ++k)
    if (pl.wall_normal_force[k] > 0.0) ++contact_count[pl.wall_pebble[k]];

  VtpWriter w(binary);
  w.field_time(world.progress.time);
  w.open("Piece", piece_attributes(n, n, 0));
  w.open("PointData", "Scalars=\"radius\" Vectors=\"velocity\"");
  w.array("radius", 1, p.radius);
  w.array("velocity", 3, velocity);
  w.array("angular_velocity", 1, omega);
  w.array("body_id", 1, body_id);
  w.array("kind", 1, kind);
  w.array("contact_count", 1, contact_count);
  w.close("PointData");
  finish_piece(w, points, "Verts", n, 1, path);
}

void write_contacts_vtp(const World& world, const std::string& path, bool binary) {
  const Pebbles& p = world.pebbles;
  const PairList& pl = world.pairs;
  std::vector<double> points, normal_force, shear_force;
  std::vector<std::uint8_t> sliding;
  std::vector<std::int32_t> is_wall;
  auto add_line = [&](double xa, double ya, double xb, double yb, double fn, double fs,
                      std::uint8_t slide, std::int32_t wall) {
    points.insert(points.end(), {xa, ya, 0.0, xb, yb, 0.0});
    normal_force.push_back(fn);
    shear_force.push_back(fs);
    sliding.push_back(slide);
    is_wall.push_back(wall);
  };
  for (std::size_t k = 0, m = pebble_pairs_with_forces(pl); k < m; ++k) {
    if (!(pl.normal_force[k] > 0.0)) continue;
    const std::uint32_t a = pl.pebble_a[k], c = pl.pebble_b[k];
    add_line(p.x[a], p.y[a], p.x[c], p.y[c], pl.normal_force[k], pl.shear[k], pl.sliding[k] ? 1 : 0,
             0);
  }
  for (std::size_t k = 0, m = wall_pairs_with_forces(pl); k < m; ++k) {
    if (!(pl.wall_normal_force[k] > 0.0)) continue;
    const std::uint32_t a = pl.wall_pebble[k];
    add_line(p.x[a], p.y[a], pl.wall_point_x[k], pl.wall_point_y[k], pl.wall_normal_force[k],
             pl.wall_shear[k], pl.wall_sliding[k] ? 1 : 0, 1);
  }
  const std::size_t lines = normal_force.size();

  VtpWriter w(binary);
  w.field_time(world.progress.time);
  w.open("Piece", piece_attributes(2 * lines, 0, lines));
  w.open("CellData", "Scalars=\"normal_force\"");
  w.array("normal_force", 1, normal_force);
  w.array("shear_force", 1, shear_force);
  w.array("sliding", 1, sliding);
  w.array("is_wall", 1, is_wall);
  w.close("CellData");
  finish_piece(w, points, "Lines", lines, 2, path);
}

void write_walls_vtp(const World& world, const std::string& path, bool binary,
                     std::span<const double> wall_pressure) {
  const Walls& walls = world.walls;
  if (!wall_pressure.empty() && wall_pressure.size() != walls.size())
    throw std::invalid_argument(
        fmt::format("write_walls_vtp({}): {} wall pressures given for {} walls", path,
                    wall_pressure.size(), walls.size()));
  std::vector<double> points, pressure, force;
  std::vector<std::int32_t> index;
  for (std::size_t k = 0; k < walls.size(); ++k) {
    if (!walls.active[k]) continue;
    points.insert(points.end(), {walls.x0[k], walls.y0[k], 0.0, walls.x1[k], walls.y1[k], 0.0});
    pressure.push_back(wall_pressure.empty() ? 0.0 : wall_pressure[k]);
    force.insert(force.end(), {walls.force_x[k], walls.force_y[k], 0.0});
    index.push_back(static_cast<std::int32_t>(k));
  }
  const std::size_t lines = pressure.size();

  VtpWriter w(binary);
  w.field_time(world.progress.time);
  w.open("Piece", piece_attributes(2 * lines, 0, lines));
  w.open("CellData", "Scalars=\"normal_pressure\" Vectors=\"force\"");
  w.array("normal_pressure", 1, pressure);
  w.array("force", 3, force);
  w.array("wall_index", 1, index);
  w.close("CellData");
  finish_piece(w, points, "Lines", lines, 2, path);
}

PvdCollection::PvdCollection(std::string path) : path_(std::move(path)) {}

void PvdCollection::add(double time, const std::string& relative_file, int part) {
  entries_.push_back({time, part, relative_file});
}

void PvdCollection::write() const {
  std::string text =
      "<?xml version=\"1.0\"?>\n"
      "<VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">\n"
      "  <Collection>\n";
  for (const Entry& e : entries_)
    text += fmt::format("    <DataSet timestep=\"{}\" group=\"\" part=\"{}\" file=\"{}\"/>\n",
                        e.time, e.part, xml_escape(e.file));
  text += "  </Collection>\n</VTKFile>\n";
  write_file_atomically(path_, text);
}

}  // namespace gf
