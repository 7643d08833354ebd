// ParaView output without the VTK library: VTK XML PolyData (.vtp) files and the .pvd collection
// that strings them into a time series.
//
// Three files per snapshot:
//   particles  one vertex cell per pebble, at (x, y, 0); PointData radius, velocity (the pebble's
//              point velocity v + omega x r), angular_velocity, body_id (stable Bodies::id), kind
//              (0 grain, 1 disk, 2 dust, from the template label) and contact_count (touching
//              pebble and wall contacts of the pebble).
//   contacts   one line cell per touching contact (normal force > 0): pebble centre to pebble
//              centre, or pebble centre to the contact point on a wall; CellData normal_force,
//              shear_force (N/m), sliding (UInt8), is_wall (Int32).
//   walls      one line cell per active wall; CellData normal_pressure (Pa, from the caller),
//              force (N/m, the force the wall receives, 3 components), wall_index (Int32).
//
// Encodings: binary = one <AppendedData encoding="raw"> block after the XML, each array as
// [UInt64 byte count][little-endian values], offsets counted from the byte after the '_'
// (header_type="UInt64"); otherwise ASCII (doubles in shortest round-trip form, so a reader gets
// the exact values back either way; non-finite values are only representable in binary).
//
// Velocities are the World's stored ones, i.e. at the leapfrog half step t - dt/2.
//
// Every file is written to path + ".tmp" and renamed over path, so a reader (ParaView polling a
// running simulation) never sees half a file. A file that cannot be written throws
// std::runtime_error naming the path.
//
// Contact data is read from World::pairs as the last force evaluation left it. Between a
// structural change (remove_bodies, reorder_bodies) and the next step the list holds no forces,
// and the files then show no contacts.
#pragma once

#include <span>
#include <string>
#include <vector>

#include "core/world.h"

namespace gf {

// Kind code written for a template label: "grain" -> 0, "dust" -> 2, anything else -> 1.
int vtk_kind_code(const std::string& label);

void write_particles_vtp(const World& world, const std::string& path, bool binary);

void write_contacts_vtp(const World& world, const std::string& path, bool binary);

// wall_pressure[w] is the normal pressure (Pa) of wall w (indexed like World::walls, inactive
// walls included); an empty span writes zeros. Throws std::invalid_argument for a non-empty span
// whose size is not walls.size().
void write_walls_vtp(const World& world, const std::string& path, bool binary,
                     std::span<const double> wall_pressure);

// A .pvd collection: a list of (time, part, file) entries; ParaView opens it as a time series.
// File names are stored as given (relative to the .pvd's directory).
class PvdCollection {
 public:
  explicit PvdCollection(std::string path);

  void add(double time, const std::string& relative_file, int part = 0);

  // Rewrites the whole collection (atomically: path + ".tmp", then rename). Call it after each
  // add() so the series is usable while the simulation runs.
  void write() const;

  const std::string& path() const { return path_; }
  std::size_t size() const { return entries_.size(); }

 private:
  struct Entry {
    double time;
    int part;
    std::string file;
  };
  std::string path_;
  std::vector<Entry> entries_;
};

}  // namespace gf
