// A uniform cell grid over the domain box, filled by counting sort.
//
//   cell (i, j), i = 0 .. nx-1 (x), j = 0 .. ny-1 (y), numbered in vertical strips of
//   kStripColumns columns (the last one narrower), strip after strip and row by row within a
//   strip: index_of(i, j). A grid at most kStripColumns wide (every silo here: 86 to 134 cells)
//   is one strip, numbered by rows, c = j * nx + i.
//   cell_start[c] .. cell_start[c+1]-1 index into cell_pebbles, the pebbles of cell c in
//   increasing pebble order (the sort is stable, so the layout never depends on thread count)
//   wall_start[c] .. wall_start[c+1]-1 index into cell_walls: the walls that pass within
//   reach (largest pebble radius + skin) of cell c
//
// The cell side is at least the largest pebble diameter plus the skin, so every candidate
// partner of a pebble lies in its own cell or one of the 8 around it; the half stencil (own,
// E, NE, N, NW) visits each pair of cells once. Pebbles outside the box are clamped into the
// border cells: clamping never separates two points that are within one cell of each other, so
// the pair search stays exact, and the count of such pebbles is reported.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

namespace gf {

// Why strips: bodies are kept in cell order (sort_bodies_spatially) and the pair list follows
// the cells, so a pair's partner one row up sits a row of cells further on in memory. Numbered by
// rows, a domain 7000 cells wide (the 1M-disk scaling pack) puts that partner 16000 bodies away
// and its columns out of the caches near the core; strips of 512 columns keep it within about
// 1200 (512 lies within the range of widths that run that pack fastest: bench/RESULTS.md,
// section 3).
constexpr int kStripColumns = 512;

// The first column of the strip that holds column i, and the width of the strip that starts at
// column `first` in a grid nx columns wide (the last strip may be narrower).
inline int strip_first_column(int i) {
  return i - i % kStripColumns;
}
inline int strip_width(int first, int nx) {
  return std::min(kStripColumns, nx - first);
}

// The index of cell (i, j) in a grid nx x ny numbered in strips (above).
inline std::size_t strip_cell_index(int i, int j, int nx, int ny) {
  const int first = strip_first_column(i);
  const int width = strip_width(first, nx);
  return static_cast<std::size_t>(first) * static_cast<std::size_t>(ny) +
         static_cast<std::size_t>(j) * static_cast<std::size_t>(width) +
         static_cast<std::size_t>(i - first);
}

struct CellGrid {
  double origin_x = 0.0, origin_y = 0.0;  // m, lower-left corner
  double cell_size = 0.0;                 // m
  int nx = 0, ny = 0;
  std::vector<std::uint32_t> cell_start;    // nx*ny + 1
  std::vector<std::uint32_t> cell_pebbles;  // pebble indices sorted by cell
  std::vector<std::uint32_t> pebble_cell;   // cell of each pebble
  std::vector<std::uint32_t> wall_start;    // nx*ny + 1
  std::vector<std::uint16_t> cell_walls;
  bool walls_valid = false;  // wall lists match the current wall positions

  std::size_t cell_count() const { return static_cast<std::size_t>(nx) * ny; }
  // Column (row) of the cell that holds x (y), clamped to the grid.
  int column_of(double x) const {
    return std::clamp(static_cast<int>(std::floor((x - origin_x) / cell_size)), 0, nx - 1);
  }
  int row_of(double y) const {
    return std::clamp(static_cast<int>(std::floor((y - origin_y) / cell_size)), 0, ny - 1);
  }
  std::size_t index_of(int i, int j) const { return strip_cell_index(i, j, nx, ny); }
  // The first and last column of the strip that holds column i.
  int strip_first(int i) const { return strip_first_column(i); }
  int strip_last(int i) const { return strip_first(i) + strip_width(strip_first(i), nx) - 1; }
  // Column i and row j of cell c (the inverse of index_of).
  void column_row(std::size_t c, int& i, int& j) const {
    const std::size_t strip_cells = static_cast<std::size_t>(kStripColumns) * ny;
    const int first = static_cast<int>(c / strip_cells) * kStripColumns;
    const auto width = static_cast<std::size_t>(strip_width(first, nx));
    const std::size_t in_strip = c - static_cast<std::size_t>(first) * ny;
    j = static_cast<int>(in_strip / width);
    i = first + static_cast<int>(in_strip % width);
  }
};

// Scratch reused across rebuilds so that a rebuild does not allocate once capacities settle.
struct BroadphaseScratch {
  std::vector<std::vector<std::uint32_t>> thread_pairs;       // per thread: (a, b) interleaved
  std::vector<std::vector<std::uint32_t>> thread_wall_pairs;  // per thread: (pebble, wall)
  std::vector<std::uint32_t> history_start;  // CSR over pebbles of the old contacts
  std::vector<std::uint32_t> history_partner;
  std::vector<double> history_shear;
  // Per thread and pebble (or body): items counted, then the next place to fill, for lists
  // built in parallel in the serial order (collect_history, the gather's body lists).
  std::vector<std::uint32_t> thread_fill;
  std::vector<std::uint32_t> wall_history_start, wall_history_partner;
  std::vector<double> wall_history_shear;
  std::vector<std::uint64_t> body_colors;  // colour bitmask per body
  std::vector<std::uint8_t> pair_color, wall_color;
  std::vector<std::uint32_t> color_fill;
  std::vector<std::uint32_t> pair_slot;    // per canonical pair: its place in the list
  std::vector<std::uint32_t> body_slot;    // per body: its slot in a gather list
  std::vector<std::uint32_t> pebble_slot;  // per pebble: its place in a compact copy
  // The fast pairs' rebuild (broadphase/fast_pairs.cpp): the fast pebbles in increasing order,
  // and (cell << 32 | their place there), sorted.
  std::vector<std::uint32_t> fast_pebbles;
  std::vector<std::uint64_t> fast_cells;
  std::vector<double> fast_halo;  // m, by place in fast_pebbles: the halos the rebuild gives them
  double slow_reach = -1.0;       // m, the slow pebbles' largest reach; < 0: not known yet
  std::vector<std::uint8_t> body_flag;
  std::vector<double> body_reach;  // m, multi-rate: how far a body of the fast set moves in a step
  std::vector<double> canonical_shear, canonical_wall_shear;
  std::vector<std::uint32_t> canonical_a, canonical_b, canonical_wall_pebble;
  std::vector<std::uint16_t> canonical_wall;
  // A near refresh (broadphase/near_pairs.h): each pebble's near halo (m), the threads' near
  // pair counts.
  std::vector<double> near_halo;
  std::vector<std::uint32_t> near_counts;
  // Per place in cell order (CellGrid::cell_pebbles): the pebble's position (m), reach (radius +
  // halo, m), body and wide flag (reach above half a cell), copied once per rebuild so that the
  // candidate search reads contiguous memory instead of going through the pebble index for
  // every candidate.
  std::vector<double> placed_x, placed_y, placed_reach;
  std::vector<std::uint32_t> placed_body;
  std::vector<std::uint8_t> placed_wide;
};

}  // namespace gf
