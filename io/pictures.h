// Pictures of a pack, drawn with cairo and written with no window: PNG, SVG or PDF.
//
// The view fits the bounding box of the active walls and of all pebbles (with a margin), in
// world units with y up; the picture's height follows the box's aspect ratio.
//
//   draw_pack          pebbles filled, coloured by kind (grain tan, disk steel blue, dust dark
//                      red), by speed (viridis, with a colour bar in m/s) or by the body's
//                      contact count (distinct bodies touching it, walls excluded: 0 for a
//                      rattler, up to 6 and more in a crystal); walls as dark lines.
//   draw_force_chains  as Feng & Yuan (2019), Fig. 14: pebbles faint grey, each touching contact
//                      a dark line between the centres (to the contact point for a wall) whose
//                      width is proportional to its normal force, 0.8 x the smallest pebble
//                      diameter at the largest force; forces below 1% of the largest are skipped.
//
// Every picture has a scale bar. With crop_to_pack the view fits the pebbles (and the walls up to
// their top) instead of the whole silo: a settled pack fills the picture, not the empty walls
// above it. Files are written to path + ".tmp" and renamed. Any cairo failure or unknown format
// throws std::runtime_error naming the path.
#pragma once

#include <string>

#include "core/world.h"

namespace gf {

struct PictureOptions {
  int width_px = 1200;         // picture width (px for png; pt for svg/pdf)
  std::string format = "png";  // png | svg | pdf
  std::string title;           // drawn at the top left; empty: none
  bool crop_to_pack = false;   // fit the pebbles, not the walls above them
};

enum class ColorBy { kind, speed, contacts };

void draw_pack(const World& world, const std::string& path, const PictureOptions& options,
               ColorBy by);

void draw_force_chains(const World& world, const std::string& path, const PictureOptions& options);

}  // namespace gf
