#include "plot/canvas.h"

#include <cairo-svg.h>
#include <fontconfig/fontconfig.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <numbers>
#include <sstream>

namespace ustir::plot {

core::Result<ImageFormat> formatFromPath(const std::string& path) {
  const auto dot = path.find_last_of('.');
  std::string ext = dot == std::string::npos ? std::string() : path.substr(dot + 1);
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  if (ext == "svg") return ImageFormat::kSvg;
  if (ext == "png") return ImageFormat::kPng;
  return core::invalidArgument("plot path '" + path + "' must end in .svg or .png");
}

void releaseProcessCaches() {
  cairo_debug_reset_static_data();  // drops Cairo's references to fontconfig patterns first
  FcFini();
}

}  // namespace ustir::plot

namespace ustir::plot::detail {

core::Result<std::unique_ptr<Canvas>> Canvas::open(const std::string& path,
                                                   const FigureOptions& options) {
  core::Result<ImageFormat> format = formatFromPath(path);
  if (!format.ok()) return format.error();
  if (options.width_px < 100 || options.height_px < 100 || options.width_px > 20000 ||
      options.height_px > 20000) {
    return core::invalidArgument("figure size must be 100..20000 px each way, got " +
                                 std::to_string(options.width_px) + " x " +
                                 std::to_string(options.height_px));
  }
  std::unique_ptr<Canvas> c(new Canvas());
  c->path_ = path;
  c->format_ = *format;
  c->width_ = options.width_px;
  c->height_ = options.height_px;
  c->surface_ = c->format_ == ImageFormat::kSvg
                    ? cairo_svg_surface_create(path.c_str(), c->width_, c->height_)
                    : cairo_image_surface_create(CAIRO_FORMAT_ARGB32, c->width_, c->height_);
  if (cairo_surface_status(c->surface_) != CAIRO_STATUS_SUCCESS) {
    return core::invalidArgument("cannot create '" + path +
                                 "': " + cairo_status_to_string(cairo_surface_status(c->surface_)));
  }
  c->cr_ = cairo_create(c->surface_);
  cairo_set_source_rgb(c->cr_, 1.0, 1.0, 1.0);  // white background
  cairo_paint(c->cr_);
  return c;
}

Canvas::~Canvas() {
  if (cr_ != nullptr) cairo_destroy(cr_);
  if (surface_ != nullptr) cairo_surface_destroy(surface_);
}

core::Status Canvas::finish() {
  cairo_status_t status = cairo_status(cr_);
  if (status == CAIRO_STATUS_SUCCESS && format_ == ImageFormat::kPng) {
    cairo_surface_flush(surface_);
    status = cairo_surface_write_to_png(surface_, path_.c_str());
  }
  cairo_destroy(cr_);
  cr_ = nullptr;
  cairo_surface_finish(surface_);  // the SVG is written here
  if (status == CAIRO_STATUS_SUCCESS) status = cairo_surface_status(surface_);
  cairo_surface_destroy(surface_);
  surface_ = nullptr;
  if (status != CAIRO_STATUS_SUCCESS) {
    return core::invalidArgument("writing '" + path_ +
                                 "' failed: " + cairo_status_to_string(status));
  }
  return core::okStatus();
}

Frame makeFrame(const Canvas& canvas, const Margins& m, double x0, double x1, double y0, double y1,
                bool equal_aspect) {
  Frame f;
  f.left = m.left;
  f.top = m.top;
  f.right = canvas.width() - m.right;
  f.bottom = canvas.height() - m.bottom;
  if (!(x1 > x0)) x1 = x0 + 1.0;
  if (!(y1 > y0)) y1 = y0 + 1.0;
  if (equal_aspect) {
    const double w = f.right - f.left, h = f.bottom - f.top;  // [px]
    const double sx = w / (x1 - x0), sy = h / (y1 - y0);      // [px / unit]
    if (sx > sy) {
      const double extra = (w / sy - (x1 - x0)) / 2.0;
      x0 -= extra;
      x1 += extra;
    } else {
      const double extra = (h / sx - (y1 - y0)) / 2.0;
      y0 -= extra;
      y1 += extra;
    }
  }
  f.x0 = x0;
  f.x1 = x1;
  f.y0 = y0;
  f.y1 = y1;
  return f;
}

std::vector<double> niceTicks(double lo, double hi, int target) {
  std::vector<double> ticks;
  if (!(hi > lo) || !std::isfinite(lo) || !std::isfinite(hi)) return ticks;
  const double raw = (hi - lo) / std::max(target, 1);
  const double mag = std::pow(10.0, std::floor(std::log10(raw)));
  double step = mag;
  for (double m : {1.0, 2.0, 5.0, 10.0}) {
    step = m * mag;
    if (step >= raw) break;
  }
  const double first = std::ceil(lo / step - 1e-9) * step;
  for (int i = 0; i < 1000; ++i) {
    const double t = first + i * step;
    if (t > hi + 1e-9 * step) break;
    ticks.push_back(std::abs(t) < 1e-12 * step ? 0.0 : t);
  }
  return ticks;
}

void setColor(cairo_t* cr, const Rgb& c, double alpha) {
  if (alpha >= 1.0) {
    cairo_set_source_rgb(cr, c.r, c.g, c.b);
  } else {
    cairo_set_source_rgba(cr, c.r, c.g, c.b, alpha);
  }
}

double textWidth(cairo_t* cr, const std::string& text, double size_px) {
  cairo_save(cr);
  cairo_select_font_face(cr, "sans-serif", CAIRO_FONT_SLANT_NORMAL, CAIRO_FONT_WEIGHT_NORMAL);
  cairo_set_font_size(cr, size_px);
  cairo_text_extents_t ext;
  cairo_text_extents(cr, text.c_str(), &ext);
  cairo_restore(cr);
  return ext.x_advance;
}

void drawText(cairo_t* cr, double x, double y, const std::string& text, double ha, double va,
              double size_px, double angle_rad) {
  cairo_save(cr);
  cairo_select_font_face(cr, "sans-serif", CAIRO_FONT_SLANT_NORMAL, CAIRO_FONT_WEIGHT_NORMAL);
  cairo_set_font_size(cr, size_px);
  cairo_text_extents_t ext;
  cairo_text_extents(cr, text.c_str(), &ext);
  cairo_translate(cr, x, y);
  cairo_rotate(cr, angle_rad);
  // va: 0 top of the cap height, 1 baseline; cap height ~ 0.72 of the size.
  const double cap = 0.72 * size_px;
  cairo_move_to(cr, -ha * ext.x_advance, cap * (1.0 - va));
  cairo_set_source_rgb(cr, 0.0, 0.0, 0.0);
  cairo_show_text(cr, text.c_str());
  cairo_restore(cr);
}

std::string formatNumber(double value, int significant) {
  std::ostringstream s;
  s.precision(significant);
  s << value;
  return s.str();
}

void drawAxesWithTicks(cairo_t* cr, const Frame& f, const std::vector<Tick>& x_ticks,
                       const std::vector<Tick>& y_ticks, const std::string& x_label,
                       const std::string& y_label) {
  cairo_save(cr);
  cairo_set_source_rgb(cr, 0.0, 0.0, 0.0);
  cairo_set_line_width(cr, 1.0);
  cairo_rectangle(cr, f.left, f.top, f.right - f.left, f.bottom - f.top);
  cairo_stroke(cr);
  constexpr double kTick = 5.0;  // [px]
  for (const Tick& t : x_ticks) {
    const double x = f.px(t.value);
    cairo_move_to(cr, x, f.bottom);
    cairo_line_to(cr, x, f.bottom - kTick);
    cairo_stroke(cr);
    drawText(cr, x, f.bottom + 6.0, t.label, 0.5, 0.0, 12.0);
  }
  for (const Tick& t : y_ticks) {
    const double y = f.py(t.value);
    cairo_move_to(cr, f.left, y);
    cairo_line_to(cr, f.left + kTick, y);
    cairo_stroke(cr);
    drawText(cr, f.left - 6.0, y, t.label, 1.0, 0.5, 12.0);
  }
  drawText(cr, 0.5 * (f.left + f.right), f.bottom + 30.0, x_label, 0.5, 0.0, 14.0);
  drawText(cr, f.left - 55.0, 0.5 * (f.top + f.bottom), y_label, 0.5, 0.0, 14.0,
           -0.5 * std::numbers::pi);
  cairo_restore(cr);
}

void drawAxes(cairo_t* cr, const Frame& f, const std::string& x_label, const std::string& y_label,
              double label_scale_x, double label_scale_y, int tick_target) {
  auto ticks = [&](double lo, double hi, double scale) {
    std::vector<Tick> out;
    for (double t : niceTicks(lo, hi, tick_target)) out.push_back({t, formatNumber(t * scale)});
    return out;
  };
  drawAxesWithTicks(cr, f, ticks(f.x0, f.x1, label_scale_x), ticks(f.y0, f.y1, label_scale_y),
                    x_label, y_label);
}

void drawTitle(const Canvas& canvas, const std::string& title) {
  if (title.empty()) return;
  drawText(canvas.cr(), 0.5 * canvas.width(), 12.0, title, 0.5, 0.0, 15.0);
}

void drawTankOutline(cairo_t* cr, const Frame& f, const TankOutline& tank) {
  const double R = tank.radius_m, top = tank.wall_top_y_m;  // [m]
  cairo_save(cr);
  cairo_set_source_rgb(cr, 0.0, 0.0, 0.0);
  cairo_set_line_width(cr, 2.0);
  cairo_move_to(cr, f.px(-R), f.py(top));
  cairo_line_to(cr, f.px(-R), f.py(0.0));
  // Lower half-circle from (-R, 0) through (0, -R) to (R, 0); device y is
  // flipped, so it runs with increasing device angle from pi to 0 = 2 pi.
  constexpr int kSegments = 64;
  for (int i = 1; i <= kSegments; ++i) {
    const double phi = std::numbers::pi * (1.0 + static_cast<double>(i) / kSegments);  // [rad]
    cairo_line_to(cr, f.px(R * std::cos(phi)), f.py(R * std::sin(phi)));
  }
  cairo_line_to(cr, f.px(R), f.py(top));
  cairo_stroke(cr);
  cairo_restore(cr);
}

}  // namespace ustir::plot::detail
