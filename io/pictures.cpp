#include "io/pictures.h"

#include <cairo-pdf.h>
#include <cairo-svg.h>
#include <cairo.h>

#include <fmt/format.h>
#include <algorithm>
#include <array>
#include <cmath>
#include <filesystem>
#include <limits>
#include <memory>
#include <numbers>
#include <stdexcept>
#include <string>
#include <vector>

#include "io/vtk.h"

namespace gf {

namespace {

struct Rgb {
  double r, g, b;
};

constexpr Rgb kGrainColor{0.871, 0.722, 0.529};  // burlywood
constexpr Rgb kDiskColor{0.275, 0.510, 0.706};   // steel blue
constexpr Rgb kDustColor{0.545, 0.0, 0.0};       // dark red
constexpr Rgb kWallColor{0.13, 0.13, 0.15};
constexpr Rgb kTextColor{0.1, 0.1, 0.1};
constexpr Rgb kChainColor{0.07, 0.07, 0.16};
constexpr Rgb kFaintPebble{0.86, 0.86, 0.86};

// viridis (matplotlib) at 0, 1/8, ..., 1; linear interpolation in between.
constexpr std::array<Rgb, 9> kViridis{{{0.2670, 0.0049, 0.3294},
                                       {0.2788, 0.1755, 0.4834},
                                       {0.2297, 0.3224, 0.5457},
                                       {0.1727, 0.4488, 0.5579},
                                       {0.1276, 0.5669, 0.5506},
                                       {0.1579, 0.6838, 0.5017},
                                       {0.3692, 0.7889, 0.3829},
                                       {0.6785, 0.8637, 0.1895},
                                       {0.9932, 0.9062, 0.1439}}};

Rgb viridis(double u) {
  if (!(u > 0.0)) return kViridis.front();  // also NaN
  if (u >= 1.0) return kViridis.back();
  const double s = u * (kViridis.size() - 1);
  const auto k = static_cast<std::size_t>(s);
  const double f = s - static_cast<double>(k);
  const Rgb& a = kViridis[k];
  const Rgb& b = kViridis[k + 1];
  return {a.r + f * (b.r - a.r), a.g + f * (b.g - a.g), a.b + f * (b.b - a.b)};
}

Rgb darker(const Rgb& c, double f) {
  return {c.r * f, c.g * f, c.b * f};
}

// Outline of a filled disk: darker for light fills, lighter for dark ones (viridis' low end).
Rgb edge_of(const Rgb& c) {
  const double luminance = 0.2126 * c.r + 0.7152 * c.g + 0.0722 * c.b;
  if (luminance > 0.3) return darker(c, 0.6);
  return {c.r + 0.35 * (1.0 - c.r), c.g + 0.35 * (1.0 - c.g), c.b + 0.35 * (1.0 - c.b)};
}

struct SurfaceDeleter {
  void operator()(cairo_surface_t* s) const { cairo_surface_destroy(s); }
};
struct ContextDeleter {
  void operator()(cairo_t* c) const { cairo_destroy(c); }
};
using SurfacePtr = std::unique_ptr<cairo_surface_t, SurfaceDeleter>;
using ContextPtr = std::unique_ptr<cairo_t, ContextDeleter>;

void check_status(cairo_status_t status, const std::string& path, const char* what) {
  if (status != CAIRO_STATUS_SUCCESS)
    throw std::runtime_error(
        fmt::format("cannot write picture {}: {}: {}", path, what, cairo_status_to_string(status)));
}

// The mapping from world coordinates (m, y up) to picture coordinates (px, y down), and the
// layout of the picture: title band on top, legend band on the right.
struct Layout {
  double width = 0.0, height = 0.0;  // picture size
  double font = 0.0;                 // base font size
  double title_h = 0.0, legend_x = 0.0, margin = 0.0;
  double scale = 0.0;                     // px per m
  double origin_x = 0.0, origin_y = 0.0;  // picture position of the world point (xmin, ymax)
  double xmin = 0.0, ymax = 0.0;
  double plot_top = 0.0, plot_bottom = 0.0;

  double px(double x) const { return origin_x + (x - xmin) * scale; }
  double py(double y) const { return origin_y + (ymax - y) * scale; }
};

Layout make_layout(const World& world, const PictureOptions& options) {
  if (options.width_px < 16 || options.width_px > 20000)
    throw std::invalid_argument(
        fmt::format("picture width {} px is outside [16, 20000]", options.width_px));
  double xmin = std::numeric_limits<double>::infinity(), ymin = xmin;
  double xmax = -xmin, ymax = -xmin;
  auto include = [&](double x, double y, double r) {
    if (!std::isfinite(x) || !std::isfinite(y)) return;
    xmin = std::min(xmin, x - r);
    xmax = std::max(xmax, x + r);
    ymin = std::min(ymin, y - r);
    ymax = std::max(ymax, y + r);
  };
  // Pebbles outside the domain box have escaped (the engine counts them); they would only
  // shrink the picture of the rest.
  const Pebbles& p = world.pebbles;
  const Vec2 lo = world.settings.domain_min, hi = world.settings.domain_max;
  for (std::size_t k = 0; k < p.size(); ++k)
    if (p.x[k] >= lo.x() && p.x[k] <= hi.x() && p.y[k] >= lo.y() && p.y[k] <= hi.y())
      include(p.x[k], p.y[k], p.radius[k]);
  // Cropped to the pack: the walls count up to a little above its top.
  const double wall_top = options.crop_to_pack && ymax > ymin
                              ? ymax + 0.05 * (ymax - ymin)
                              : std::numeric_limits<double>::infinity();
  const Walls& walls = world.walls;
  for (std::size_t w = 0; w < walls.size(); ++w) {
    if (!walls.active[w]) continue;
    for (const auto& [x, y] : {std::pair{walls.x0[w], walls.y0[w]}, {walls.x1[w], walls.y1[w]}})
      include(x, std::min(y, wall_top), 0.0);
  }
  if (!(xmax >= xmin)) xmin = -0.5, xmax = 0.5, ymin = -0.5, ymax = 0.5;  // nothing to draw
  double extent = std::max(xmax - xmin, ymax - ymin);
  if (!(extent > 0.0)) extent = 1.0;
  const double pad = 0.04 * extent;
  xmin -= pad;
  xmax += pad;
  ymin -= pad;
  ymax += pad;
  const double bw = std::max(xmax - xmin, 1e-3 * extent), bh = std::max(ymax - ymin, 1e-3 * extent);

  Layout L;
  L.width = options.width_px;
  L.font = std::max(8.0, 0.016 * L.width);
  L.margin = 0.6 * L.font;
  L.title_h = options.title.empty() ? L.margin : 2.2 * L.font;
  const double legend_w = std::max(11.0 * L.font, 0.2 * L.width);
  L.legend_x = L.width - legend_w;
  const double plot_w = L.legend_x - L.margin;
  L.scale = plot_w / bw;
  double plot_h = bh * L.scale;
  // Keep the picture between a legend's height and six widths; the world is fitted inside.
  const double min_plot_h = 18.0 * L.font;
  const double max_plot_h = 6.0 * L.width - L.title_h - L.margin;
  const double plot_h_used = std::clamp(plot_h, min_plot_h, max_plot_h);
  if (plot_h > plot_h_used) {
    L.scale = plot_h_used / bh;
    plot_h = plot_h_used;
  }
  L.height = std::ceil(L.title_h + plot_h_used + L.margin);
  L.plot_top = L.title_h;
  L.plot_bottom = L.title_h + plot_h_used;
  L.xmin = xmin;
  L.ymax = ymax;
  L.origin_x = L.margin + 0.5 * (plot_w - bw * L.scale);
  L.origin_y = L.title_h + 0.5 * (plot_h_used - plot_h);
  return L;
}

// A picture being drawn: the surface (an image for png, a file for svg/pdf written to a
// temporary path) and its context. finish() writes the file and renames it into place.
class Canvas {
 public:
  Canvas(const std::string& path, const std::string& format, double width, double height)
      : path_(path), tmp_(path + ".tmp"), format_(format) {
    const int w = static_cast<int>(width), h = static_cast<int>(height);
    if (format == "png")
      surface_.reset(cairo_image_surface_create(CAIRO_FORMAT_RGB24, w, h));
    else if (format == "svg")
      surface_.reset(cairo_svg_surface_create(tmp_.c_str(), w, h));
    else if (format == "pdf")
      surface_.reset(cairo_pdf_surface_create(tmp_.c_str(), w, h));
    else
      throw std::runtime_error(fmt::format(
          "cannot write picture {}: unknown format \"{}\" (png, svg or pdf)", path, format));
    check_status(cairo_surface_status(surface_.get()), path_, "creating the surface");
    context_.reset(cairo_create(surface_.get()));
    check_status(cairo_status(context_.get()), path_, "creating the context");
    cairo_t* cr = context_.get();
    cairo_set_source_rgb(cr, 1, 1, 1);
    cairo_paint(cr);
    cairo_select_font_face(cr, "DejaVu Sans", CAIRO_FONT_SLANT_NORMAL, CAIRO_FONT_WEIGHT_NORMAL);
  }
  Canvas(const Canvas&) = delete;
  Canvas& operator=(const Canvas&) = delete;
  ~Canvas() {
    if (!finished_) {
      context_.reset();
      surface_.reset();
      std::error_code ignored;
      std::filesystem::remove(tmp_, ignored);
    }
  }

  cairo_t* cr() const { return context_.get(); }

  void finish() {
    check_status(cairo_status(cr()), path_, "drawing");
    context_.reset();
    if (format_ == "png") {
      check_status(cairo_surface_write_to_png(surface_.get(), tmp_.c_str()), path_,
                   ("writing " + tmp_).c_str());
    } else {
      cairo_surface_finish(surface_.get());
      check_status(cairo_surface_status(surface_.get()), path_, ("writing " + tmp_).c_str());
    }
    surface_.reset();
    std::error_code ec;
    std::filesystem::rename(tmp_, path_, ec);
    if (ec) {
      std::filesystem::remove(tmp_, ec);
      throw std::runtime_error(fmt::format("cannot rename {} to {}", tmp_, path_));
    }
    finished_ = true;
  }

 private:
  std::string path_, tmp_, format_;
  SurfacePtr surface_;
  ContextPtr context_;
  bool finished_ = false;
};

void set_color(cairo_t* cr, const Rgb& c) {
  cairo_set_source_rgb(cr, c.r, c.g, c.b);
}

void text(cairo_t* cr, double x, double y, double size, const std::string& s, double align = 0.0,
          bool bold = false) {
  cairo_select_font_face(cr, "DejaVu Sans", CAIRO_FONT_SLANT_NORMAL,
                         bold ? CAIRO_FONT_WEIGHT_BOLD : CAIRO_FONT_WEIGHT_NORMAL);
  cairo_set_font_size(cr, size);
  cairo_text_extents_t e;
  cairo_text_extents(cr, s.c_str(), &e);
  cairo_move_to(cr, x - align * e.x_advance, y);
  cairo_show_text(cr, s.c_str());
}

void draw_title(cairo_t* cr, const Layout& L, const std::string& title) {
  if (title.empty()) return;
  set_color(cr, kTextColor);
  text(cr, L.margin, 1.45 * L.font, 1.1 * L.font, title, 0.0, true);
}

void draw_walls(cairo_t* cr, const World& world, const Layout& L) {
  const Walls& walls = world.walls;
  set_color(cr, kWallColor);
  cairo_set_line_width(cr, std::max(1.5, 0.0035 * L.width));
  cairo_set_line_cap(cr, CAIRO_LINE_CAP_ROUND);
  for (std::size_t w = 0; w < walls.size(); ++w) {
    if (!walls.active[w]) continue;
    cairo_move_to(cr, L.px(walls.x0[w]), L.py(walls.y0[w]));
    cairo_line_to(cr, L.px(walls.x1[w]), L.py(walls.y1[w]));
    cairo_stroke(cr);
  }
}

void circle(cairo_t* cr, double x, double y, double r) {
  cairo_new_sub_path(cr);
  cairo_arc(cr, x, y, r, 0.0, 2.0 * std::numbers::pi);
}

// A number for a legend: 3 significant digits, no exponent for moderate magnitudes.
std::string legend_number(double v) {
  const double a = std::abs(v);
  if (a == 0.0) return "0";
  if (a >= 1e-3 && a < 1e5) return fmt::format("{:.3g}", v);
  return fmt::format("{:.2e}", v);
}

// Clips the drawing to the plot area (walls that run above a cropped view stay out of the
// title band).
void clip_to_plot(cairo_t* cr, const Layout& L) {
  cairo_rectangle(cr, 0.0, L.plot_top, L.legend_x, L.plot_bottom - L.plot_top);
  cairo_clip(cr);
}

// A scale bar of a round length (1, 2 or 5 x 10^n m) about a quarter of the legend's width,
// drawn in the legend band at height y; returns the height it used.
double draw_scale_bar(cairo_t* cr, const Layout& L, double y) {
  const double x0 = L.legend_x + 0.8 * L.font;
  const double target = 0.5 * (L.width - x0) / L.scale;  // m
  const double decade = std::pow(10.0, std::floor(std::log10(target)));
  double length = decade;
  for (const double f : {2.0, 5.0})
    if (f * decade <= target) length = f * decade;
  const double bar = length * L.scale;
  set_color(cr, kTextColor);
  text(cr, x0, y, 0.9 * L.font, "scale", 0.0, true);
  const double by = y + 1.0 * L.font;
  cairo_set_line_width(cr, std::max(1.5, 0.25 * L.font));
  cairo_set_line_cap(cr, CAIRO_LINE_CAP_BUTT);
  cairo_move_to(cr, x0, by);
  cairo_line_to(cr, x0 + bar, by);
  for (const double x : {x0, x0 + bar}) {
    cairo_move_to(cr, x, by - 0.35 * L.font);
    cairo_line_to(cr, x, by + 0.35 * L.font);
  }
  cairo_stroke(cr);
  const std::string label = length >= 1.0    ? fmt::format("{:g} m", length)
                            : length >= 1e-3 ? fmt::format("{:g} mm", length * 1e3)
                                             : fmt::format("{:g} um", length * 1e6);
  text(cr, x0, by + 1.5 * L.font, 0.8 * L.font, label);
  return 4.4 * L.font;
}

// Distinct bodies touching each body (walls excluded), from the pair list's touching pebble
// pairs.
std::vector<std::uint32_t> contact_counts(const World& world) {
  const PairList& pl = world.pairs;
  std::vector<std::uint64_t> keys;
  const bool forces = pl.normal_force.size() == pl.pair_count();
  for (std::size_t k = 0; forces && k < pl.pair_count(); ++k) {
    if (!(pl.normal_force[k] > 0.0)) continue;
    const std::uint64_t a = pl.body_a[k], b = pl.body_b[k];
    keys.push_back(std::min(a, b) << 32 | std::max(a, b));
  }
  std::sort(keys.begin(), keys.end());
  keys.erase(std::unique(keys.begin(), keys.end()), keys.end());
  std::vector<std::uint32_t> count(world.bodies.size(), 0);
  for (const std::uint64_t key : keys) {
    ++count[key >> 32];
    ++count[key & 0xffffffffu];
  }
  return count;
}

// Colours of the contact counts 0 .. kMaxCountColour (the last for that many and more).
constexpr int kMaxCountColour = 7;
Rgb count_color(std::uint32_t n) {
  if (n == 0) return {0.85, 0.85, 0.85};  // rattlers: light grey
  const double u = (std::min<double>(n, kMaxCountColour) - 1.0) / (kMaxCountColour - 1.0);
  return viridis(u);
}

void draw_info(cairo_t* cr, const World& world, const Layout& L, double y) {
  set_color(cr, darker(kTextColor, 1.0));
  const double x = L.legend_x + 0.8 * L.font;
  const double size = 0.8 * L.font;
  text(cr, x, y, size, fmt::format("t = {:.4g} s", world.progress.time));
  text(cr, x, y + 1.3 * size, size, fmt::format("{} bodies", world.bodies.size()));
  text(cr, x, y + 2.6 * size, size, fmt::format("{} pebbles", world.pebbles.size()));
}

}  // namespace

void draw_pack(const World& world, const std::string& path, const PictureOptions& options,
               ColorBy by) {
  const Layout L = make_layout(world, options);
  Canvas canvas(path, options.format, L.width, L.height);
  cairo_t* cr = canvas.cr();
  const Bodies& b = world.bodies;
  const Pebbles& p = world.pebbles;

  std::vector<int> template_kind(world.templates.size());
  for (std::size_t t = 0; t < world.templates.size(); ++t)
    template_kind[t] = vtk_kind_code(world.templates[t].label);
  const std::array<Rgb, 3> kind_color{kGrainColor, kDiskColor, kDustColor};

  // The colour scale spans the bodies inside the domain box (escaped ones fall without end).
  std::vector<double> speed(b.size());
  double max_speed = 0.0;
  const Vec2 lo = world.settings.domain_min, hi = world.settings.domain_max;
  for (std::size_t k = 0; k < b.size(); ++k) {
    speed[k] = std::hypot(b.vx[k], b.vy[k]);
    const bool inside =
        b.x[k] >= lo.x() && b.x[k] <= hi.x() && b.y[k] >= lo.y() && b.y[k] <= hi.y();
    if (inside && std::isfinite(speed[k])) max_speed = std::max(max_speed, speed[k]);
  }
  // A log scale over three decades below the fastest body: in a discharging silo the jet moves
  // at m/s and the stagnant zones at mm/s, and a linear scale shows only the jet.
  const double speed_high = max_speed > 0.0 ? max_speed : 1.0;
  const double speed_low = 1e-3 * speed_high;
  const double log_span = std::log(speed_high / speed_low);
  auto speed_fraction = [&](double v) {
    return v > speed_low ? std::min(std::log(v / speed_low) / log_span, 1.0) : 0.0;
  };

  const std::vector<std::uint32_t> contacts =
      by == ColorBy::contacts ? contact_counts(world) : std::vector<std::uint32_t>();
  auto fill_of = [&](std::uint32_t body) {
    if (by == ColorBy::speed) return viridis(speed_fraction(speed[body]));
    if (by == ColorBy::contacts) return count_color(contacts[body]);
    return kind_color[template_kind[b.template_id[body]]];
  };
  cairo_save(cr);
  clip_to_plot(cr, L);

  // Pass 1: every pebble slightly enlarged in a darker shade; pass 2: the fills. A clump then
  // shows the outline of its union only, not the arcs inside it.
  const double edge = std::clamp(0.06 * world.scene.min_pebble_radius * L.scale, 0.0, 1.2);
  if (edge > 0.15) {
    for (std::size_t k = 0; k < p.size(); ++k) {
      set_color(cr, edge_of(fill_of(p.body[k])));
      circle(cr, L.px(p.x[k]), L.py(p.y[k]), p.radius[k] * L.scale + edge);
      cairo_fill(cr);
    }
  }
  for (std::size_t k = 0; k < p.size(); ++k) {
    set_color(cr, fill_of(p.body[k]));
    circle(cr, L.px(p.x[k]), L.py(p.y[k]), p.radius[k] * L.scale);
    cairo_fill(cr);
  }
  draw_walls(cr, world, L);
  cairo_restore(cr);
  draw_title(cr, L, options.title);

  const double x0 = L.legend_x + 0.8 * L.font;
  double y = L.plot_top + 1.2 * L.font;
  if (by == ColorBy::contacts) {
    std::array<std::size_t, kMaxCountColour + 1> count{};
    for (const std::uint32_t n : contacts)
      ++count[std::min<std::uint32_t>(n, kMaxCountColour)];
    set_color(cr, kTextColor);
    text(cr, x0, y, 0.9 * L.font, "contacts", 0.0, true);
    y += 1.5 * L.font;
    for (int n = 0; n <= kMaxCountColour; ++n) {
      if (count[static_cast<std::size_t>(n)] == 0) continue;
      const Rgb c = count_color(static_cast<std::uint32_t>(n));
      set_color(cr, edge_of(c));
      circle(cr, x0 + 0.5 * L.font, y - 0.3 * L.font, 0.5 * L.font + 1.0);
      cairo_fill(cr);
      set_color(cr, c);
      circle(cr, x0 + 0.5 * L.font, y - 0.3 * L.font, 0.5 * L.font);
      cairo_fill(cr);
      set_color(cr, kTextColor);
      text(cr, x0 + 1.5 * L.font, y, 0.8 * L.font,
           fmt::format("{}{} ({})", n, n == kMaxCountColour ? "+" : "",
                       count[static_cast<std::size_t>(n)]));
      y += 1.4 * L.font;
    }
    text(cr, x0, y, 0.7 * L.font, "bodies touching each body");
    y += 2.0 * L.font;
  } else if (by == ColorBy::speed) {
    set_color(cr, kTextColor);
    text(cr, x0, y, 0.9 * L.font, "speed (m/s)", 0.0, true);
    y += 1.1 * L.font;
    text(cr, x0, y, 0.7 * L.font, "log scale");
    const double bar_top = y + 1.0 * L.font;
    const double bar_h = std::clamp(0.6 * (L.plot_bottom - bar_top), 6.0 * L.font, 0.5 * L.width);
    const double bar_w = 1.3 * L.font;
    const int steps = 128;
    for (int s = 0; s < steps; ++s) {
      const double u0 = static_cast<double>(s) / steps;
      set_color(cr, viridis(u0 + 0.5 / steps));
      // bottom = 0, top = max
      cairo_rectangle(cr, x0, bar_top + bar_h * (1.0 - u0 - 1.0 / steps), bar_w,
                      bar_h / steps + 0.5);
      cairo_fill(cr);
    }
    set_color(cr, kTextColor);
    cairo_set_line_width(cr, 1.0);
    cairo_rectangle(cr, x0, bar_top, bar_w, bar_h);
    cairo_stroke(cr);
    for (int decade = 0; decade <= 3; ++decade) {  // ticks at speed_low x 1, 10, 100, 1000
      const double u = decade / 3.0;
      const double ty = bar_top + bar_h * (1.0 - u);
      cairo_move_to(cr, x0 + bar_w, ty);
      cairo_line_to(cr, x0 + bar_w + 0.35 * L.font, ty);
      cairo_stroke(cr);
      const std::string label = legend_number(speed_low * std::pow(10.0, decade));
      text(cr, x0 + bar_w + 0.55 * L.font, ty + 0.3 * L.font, 0.8 * L.font,
           decade == 0 ? "<= " + label : label);
    }
    y = bar_top + bar_h + 2.0 * L.font;
  } else {
    std::array<std::size_t, 3> count{};
    for (std::size_t k = 0; k < b.size(); ++k)
      ++count[template_kind[b.template_id[k]]];
    const std::array<const char*, 3> names{"grain", "disk", "dust"};
    set_color(cr, kTextColor);
    text(cr, x0, y, 0.9 * L.font, "kind", 0.0, true);
    y += 1.5 * L.font;
    for (int k = 0; k < 3; ++k) {
      if (count[k] == 0) continue;
      set_color(cr, edge_of(kind_color[k]));
      circle(cr, x0 + 0.5 * L.font, y - 0.3 * L.font, 0.5 * L.font + 1.0);
      cairo_fill(cr);
      set_color(cr, kind_color[k]);
      circle(cr, x0 + 0.5 * L.font, y - 0.3 * L.font, 0.5 * L.font);
      cairo_fill(cr);
      set_color(cr, kTextColor);
      text(cr, x0 + 1.5 * L.font, y, 0.8 * L.font, fmt::format("{} ({})", names[k], count[k]));
      y += 1.5 * L.font;
    }
    y += 1.0 * L.font;
  }
  y += draw_scale_bar(cr, L, y);
  draw_info(cr, world, L, y);
  canvas.finish();
}

void draw_force_chains(const World& world, const std::string& path, const PictureOptions& options) {
  const Pebbles& p = world.pebbles;
  const PairList& pl = world.pairs;

  // Touching contacts: picture end points and force.
  struct Line {
    double xa, ya, xb, yb, force;
  };
  std::vector<Line> lines;
  const bool pair_forces = pl.normal_force.size() == pl.pair_count();
  const bool wall_forces = pl.wall_normal_force.size() == pl.wall_pair_count() &&
                           pl.wall_point_x.size() == pl.wall_pair_count() &&
                           pl.wall_point_y.size() == pl.wall_pair_count();
  for (std::size_t k = 0; pair_forces && k < pl.pair_count(); ++k) {
    if (!(pl.normal_force[k] > 0.0)) continue;
    const std::uint32_t a = pl.pebble_a[k], c = pl.pebble_b[k];
    lines.push_back({p.x[a], p.y[a], p.x[c], p.y[c], pl.normal_force[k]});
  }
  for (std::size_t k = 0; wall_forces && k < pl.wall_pair_count(); ++k) {
    if (!(pl.wall_normal_force[k] > 0.0)) continue;
    const std::uint32_t a = pl.wall_pebble[k];
    lines.push_back(
        {p.x[a], p.y[a], pl.wall_point_x[k], pl.wall_point_y[k], pl.wall_normal_force[k]});
  }
  double max_force = 0.0;
  for (const Line& l : lines)
    if (std::isfinite(l.force)) max_force = std::max(max_force, l.force);
  double min_radius = std::numeric_limits<double>::infinity();
  for (double r : p.radius)
    min_radius = std::min(min_radius, r);
  if (!std::isfinite(min_radius)) min_radius = world.scene.min_pebble_radius;

  PictureOptions titled = options;
  titled.title = options.title.empty()
                     ? fmt::format("{} contacts", lines.size())
                     : fmt::format("{}  ({} contacts)", options.title, lines.size());
  const Layout L = make_layout(world, titled);
  Canvas canvas(path, options.format, L.width, L.height);
  cairo_t* cr = canvas.cr();

  cairo_save(cr);
  clip_to_plot(cr, L);
  set_color(cr, kFaintPebble);
  for (std::size_t k = 0; k < p.size(); ++k) {
    circle(cr, L.px(p.x[k]), L.py(p.y[k]), p.radius[k] * L.scale);
    cairo_fill(cr);
  }
  draw_walls(cr, world, L);

  const double max_width = 0.8 * 2.0 * min_radius * L.scale;  // px at the largest force
  const double threshold = 0.01 * max_force;
  std::sort(lines.begin(), lines.end(),
            [](const Line& a, const Line& b) { return a.force < b.force; });
  set_color(cr, kChainColor);
  cairo_set_line_cap(cr, CAIRO_LINE_CAP_ROUND);
  std::size_t drawn = 0;
  for (const Line& l : lines) {
    if (!(l.force >= threshold) || max_force <= 0.0) continue;
    cairo_set_line_width(cr, std::max(0.25, max_width * l.force / max_force));
    cairo_move_to(cr, L.px(l.xa), L.py(l.ya));
    cairo_line_to(cr, L.px(l.xb), L.py(l.yb));
    cairo_stroke(cr);
    ++drawn;
  }
  cairo_restore(cr);
  draw_title(cr, L, titled.title);

  // Legend: sample lines at 100%, 50% and 10% of the largest force.
  const double x0 = L.legend_x + 0.8 * L.font;
  double y = L.plot_top + 1.2 * L.font;
  set_color(cr, kTextColor);
  text(cr, x0, y, 0.9 * L.font, "normal force", 0.0, true);
  y += 1.6 * L.font;
  const double sample_len =
      std::min(std::max(3.0 * L.font, 1.5 * max_width), 0.45 * (L.width - L.legend_x));
  if (max_force > 0.0) {
    for (double fraction : {1.0, 0.5, 0.1}) {
      const double lw = std::max(0.25, max_width * fraction);
      set_color(cr, kChainColor);
      cairo_set_line_width(cr, lw);
      cairo_move_to(cr, x0 + 0.5 * lw, y - 0.3 * L.font);
      cairo_line_to(cr, x0 + std::max(0.5 * lw, sample_len - 0.5 * lw), y - 0.3 * L.font);
      cairo_stroke(cr);
      set_color(cr, kTextColor);
      text(cr, x0 + sample_len + 0.6 * L.font, y, 0.8 * L.font,
           legend_number(fraction * max_force) + " N/m");
      y += std::max(1.5 * L.font, lw + 0.6 * L.font);
    }
    text(cr, x0, y, 0.7 * L.font, fmt::format("max {} N/m", legend_number(max_force)));
    y += 1.2 * L.font;
    text(cr, x0, y, 0.7 * L.font,
         fmt::format("{} below 1% of max not drawn", lines.size() - drawn));
  } else {
    text(cr, x0, y, 0.8 * L.font, "no touching contacts");
  }
  y += 2.0 * L.font;
  y += draw_scale_bar(cr, L, y);
  draw_info(cr, world, L, y);
  canvas.finish();
}

}  // namespace gf
