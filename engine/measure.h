// Measurements on a world: energies, wall pressures, porosity and coordination in measurement
// circles, contact counts, the storage height, Janssen's curve. Read-only; nothing here changes
// the state, and sums run in a fixed order so that results do not depend on the thread count.
#pragma once

#include <array>
#include <cstdint>
#include <span>
#include <vector>

#include "core/world.h"

namespace gf {

struct Energies {
  double translational = 0.0, rotational = 0.0;  // J per m thickness
  double total() const { return translational + rotational; }
};
// Multi-rate: the dust's partners count with their mean velocity over the last step.
Energies kinetic_energy(const World& world);

// Normal force a wall carries (|F . n_wall|, N/m) divided by its length: pressure in Pa.
double wall_normal_pressure(const World& world, std::size_t wall);

// What the silo's walls carry of the pack, right now. The walls' forces are those of the last
// step (Walls::force_x, force_y: the force each wall receives); the contact sums are over the
// touching wall contacts of the pair list.
struct WallLoad {
  double weight = 0.0;             // N/m: weight of the bodies in the silo
  double cylinder_vertical = 0.0;  // N/m: downward force on the cylinder walls (their friction)
  double cylinder_normal = 0.0;    // N/m: sum of the cylinder walls' normal forces (|F . n_wall|)
  double hopper_vertical = 0.0;    // N/m: downward force on the hopper walls
  double outlet_vertical = 0.0;    // N/m: downward force on the outlet plate (0 once open)
  // Over the cylinder walls' touching contacts: sum of |F_t| and of F_n (N/m), their count and
  // how many slide (|F_t| at the Coulomb limit).
  double contact_shear = 0.0, contact_normal = 0.0;
  std::uint64_t contacts = 0, sliding = 0;

  // Shares of the weight (dimensionless).
  double cylinder_share() const { return weight > 0.0 ? cylinder_vertical / weight : 0.0; }
  double hopper_share() const { return weight > 0.0 ? hopper_vertical / weight : 0.0; }
  double outlet_share() const { return weight > 0.0 ? outlet_vertical / weight : 0.0; }
  // The mobilised wall friction: sum |F_t| / sum F_n over the cylinder walls' contacts.
  double mobilised_friction() const {
    return contact_normal > 0.0 ? contact_shear / contact_normal : 0.0;
  }
  // Janssen's tau_w / p_w on the cylinder walls: their net downward force over their net normal
  // force (the part of the contacts' friction that holds the pack up).
  double shear_to_normal() const {
    return cylinder_normal > 0.0 ? cylinder_vertical / cylinder_normal : 0.0;
  }
  double sliding_share() const {
    return contacts ? static_cast<double>(sliding) / static_cast<double>(contacts) : 0.0;
  }
};
// `cylinder` and `hopper` are wall indices; `outlet` the outlet plate's (or none past the end);
// `weight` the weight of the bodies in the silo (N/m).
WallLoad measure_wall_load(const World& world, std::span<const std::size_t> cylinder,
                           std::span<const std::size_t> hopper, std::size_t outlet, double weight);

// Touching contacts right now (normal force > 0).
struct ContactCounts {
  std::uint64_t particle_particle = 0;  // pebble-pebble contacts
  std::uint64_t particle_wall = 0;
  std::uint64_t body_pairs = 0;  // distinct pairs of bodies in contact
  std::uint64_t total() const { return particle_particle + particle_wall; }
};
ContactCounts count_contacts(const World& world);

// Number of distinct bodies touching each body (walls excluded).
std::vector<std::uint32_t> body_contact_numbers(const World& world);

struct CircleMeasurement {
  double centre_x = 0.0, centre_y = 0.0, radius = 0.0;
  double solid_area = 0.0;                     // m^2 of pebble area inside the circle (exact)
  double porosity_2d = 0.0;                    // 1 - solid_area / circle area
  std::uint32_t bodies = 0;                    // bodies whose centroid lies inside
  double coordination = 0.0;                   // mean distinct contacting bodies, walls excluded
  double coordination_without_rattlers = 0.0;  // bodies with fewer than 2 contacts left out
  std::uint32_t rattlers = 0;
};
CircleMeasurement measure_circle(const World& world, double centre_x, double centre_y,
                                 double radius, std::span<const std::uint32_t> contact_numbers);

// Exact area of the part of the union of disks that lies inside the circle (m^2).
double union_area_inside_circle(std::span<const Disk> disks, const Disk& circle);

// Eq. 36-37: 3D porosity from the 2D one with relative compaction D_r.
double porosity_3d_from_2d(double porosity_2d, double relative_compaction);

// Whether each body touches another body or a wall (a contact with a positive normal force).
std::vector<std::uint8_t> bodies_touching(const World& world);

// Height of the free surface: the mean over `bins` columns between x_min and x_max of the highest
// pebble top in each column (m), over the bodies that touch something (`touching`, from
// bodies_touching), so that a body in flight above the pack (dust bouncing on the surface) does
// not count. Columns with no such pebble are skipped.
double surface_height(const World& world, std::span<const std::uint8_t> touching, double x_min,
                      double x_max, int bins);

// Janssen's wall pressure for a slot of half-width R (hydraulic radius R per unit thickness):
// p(z) = (gamma R / mu_w) (1 - exp(-mu_w K z / R)), z the depth below the surface.
double janssen_pressure(double depth, double unit_weight, double half_width, double wall_friction,
                        double lateral_ratio);

// Least-squares K (in [0.05, 3]) for measured pressures at the given depths.
double fit_janssen_ratio(std::span<const double> depths, std::span<const double> pressures,
                         double unit_weight, double half_width, double wall_friction);

}  // namespace gf
