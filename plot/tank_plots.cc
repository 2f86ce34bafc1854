// Pictures of the tank cross-section (XY plane, seen from +z): single
// particle trajectories (Fig. 4), the velocity vector field (Figs. 5-7) and
// the bed coloured by layer (Fig. 3) of Liu et al., Acta Phys. Sin. 64,
// 114501 (2015). Equal aspect, axes in mm.
#include <algorithm>
#include <cmath>
#include <numbers>

#include "plot/canvas.h"
#include "plot/plot.h"

namespace ustir::plot {

namespace {

constexpr double kMmPerM = 1000.0;

detail::Frame tankFrame(const detail::Canvas& c, const TankOutline& tank) {
  const double pad = 0.006;  // [m] around the tank
  return detail::makeFrame(c, detail::Margins{80, 40, 30, 60}, -tank.radius_m - pad,
                           tank.radius_m + pad, -tank.radius_m - pad, tank.wall_top_y_m + pad,
                           true);
}

core::Status checkTank(const TankOutline& tank) {
  if (!(std::isfinite(tank.radius_m) && tank.radius_m > 0.0 && std::isfinite(tank.wall_top_y_m) &&
        tank.wall_top_y_m >= 0.0)) {
    return core::invalidArgument("tank.radius_m must be > 0 and tank.wall_top_y_m >= 0");
  }
  return core::okStatus();
}

void clipToFrame(cairo_t* cr, const detail::Frame& f) {
  cairo_rectangle(cr, f.left, f.top, f.right - f.left, f.bottom - f.top);
  cairo_clip(cr);
}

void finishTankAxes(const detail::Canvas& c, const detail::Frame& f, const TankOutline& tank,
                    const std::string& title) {
  detail::drawTankOutline(c.cr(), f, tank);
  detail::drawAxes(c.cr(), f, "x [mm]", "y [mm]", kMmPerM, kMmPerM, 10);
  detail::drawTitle(c, title);
}

}  // namespace

core::Result<PlotInfo> plotTrajectories(const std::string& path,
                                        std::span<const TrajectoryPath> paths,
                                        const TankOutline& tank, const FigureOptions& options) {
  if (core::Status s = checkTank(tank); !s.ok()) return s.error();
  for (std::size_t k = 0; k < paths.size(); ++k) {
    if (paths[k].x_m.size() != paths[k].y_m.size()) {
      return core::invalidArgument("paths[" + std::to_string(k) + "] has " +
                                   std::to_string(paths[k].x_m.size()) + " x but " +
                                   std::to_string(paths[k].y_m.size()) + " y values");
    }
  }
  auto canvas = detail::Canvas::open(path, options);
  if (!canvas.ok()) return canvas.error();
  detail::Canvas& c = **canvas;
  cairo_t* cr = c.cr();
  const detail::Frame f = tankFrame(c, tank);

  PlotInfo info;
  cairo_save(cr);
  clipToFrame(cr, f);
  for (std::size_t k = 0; k < paths.size(); ++k) {
    const TrajectoryPath& p = paths[k];
    const Rgb& color = kSeriesColors[k % std::size(kSeriesColors)];
    std::vector<std::pair<double, double>> pts;  // finite points, device [px]
    for (std::size_t j = 0; j < p.x_m.size(); ++j) {
      if (std::isfinite(p.x_m[j]) && std::isfinite(p.y_m[j])) {
        pts.emplace_back(f.px(p.x_m[j]), f.py(p.y_m[j]));
      }
    }
    if (pts.size() < 2) continue;
    detail::setColor(cr, color);
    cairo_set_line_width(cr, 1.2);
    cairo_set_line_join(cr, CAIRO_LINE_JOIN_ROUND);
    cairo_move_to(cr, pts[0].first, pts[0].second);
    for (std::size_t j = 1; j < pts.size(); ++j) cairo_line_to(cr, pts[j].first, pts[j].second);
    cairo_stroke(cr);
    cairo_arc(cr, pts[0].first, pts[0].second, 4.0, 0.0, 2.0 * std::numbers::pi);  // start
    cairo_fill(cr);
    info.data_marks += 2;
  }
  cairo_restore(cr);

  // Legend (only when some path is labelled): line swatch + label.
  double y = f.top + 16.0;
  for (std::size_t k = 0; k < paths.size(); ++k) {
    if (paths[k].label.empty()) continue;
    detail::setColor(cr, kSeriesColors[k % std::size(kSeriesColors)]);
    cairo_set_line_width(cr, 1.5);
    cairo_move_to(cr, f.left + 10.0, y);
    cairo_line_to(cr, f.left + 30.0, y);
    cairo_stroke(cr);
    detail::drawText(cr, f.left + 36.0, y, paths[k].label, 0.0, 0.5, 12.0);
    y += 17.0;
  }
  finishTankAxes(c, f, tank,
                 options.title.empty() ? "Particle trajectories in the XY plane" : options.title);
  if (core::Status st = c.finish(); !st.ok()) return st.error();
  return info;
}

namespace {

// One arrow from (x0, y0) to (x1, y1) [px] as a single stroked path: shaft
// and two head strokes.
void arrow(cairo_t* cr, double x0, double y0, double x1, double y1) {
  const double dx = x1 - x0, dy = y1 - y0;
  const double len = std::hypot(dx, dy);  // [px]
  const double head = std::clamp(0.3 * len, 2.0, 8.0);
  const double ux = dx / len, uy = dy / len;
  const double c = std::cos(0.45), s = std::sin(0.45);  // half-angle of the head [rad]
  cairo_move_to(cr, x0, y0);
  cairo_line_to(cr, x1, y1);
  cairo_move_to(cr, x1 - head * (c * ux - s * uy), y1 - head * (s * ux + c * uy));
  cairo_line_to(cr, x1, y1);
  cairo_line_to(cr, x1 - head * (c * ux + s * uy), y1 - head * (-s * ux + c * uy));
  cairo_stroke(cr);
}

}  // namespace

core::Result<PlotInfo> plotVelocityField(const std::string& path,
                                         const core::analysis::VelocityField& field,
                                         const TankOutline& tank, const FigureOptions& options) {
  if (core::Status s = checkTank(tank); !s.ok()) return s.error();
  const auto n_cells = static_cast<std::size_t>(std::max(field.nx, 0) * std::max(field.ny, 0));
  if (field.nx < 1 || field.ny < 1 || field.vx_m_s.size() != n_cells ||
      field.vy_m_s.size() != n_cells || field.count.size() != n_cells || !(field.dx_m > 0.0) ||
      !(field.dy_m > 0.0)) {
    return core::invalidArgument(
        "velocity field needs nx, ny >= 1, dx_m, dy_m > 0 and nx * ny values of vx_m_s, vy_m_s "
        "and count");
  }
  auto canvas = detail::Canvas::open(path, options);
  if (!canvas.ok()) return canvas.error();
  detail::Canvas& c = **canvas;
  cairo_t* cr = c.cr();
  const detail::Frame f = tankFrame(c, tank);

  double v_max = 0.0;  // [m/s]
  for (std::size_t i = 0; i < n_cells; ++i) {
    if (field.count[i] > 0 && std::isfinite(field.vx_m_s[i]) && std::isfinite(field.vy_m_s[i])) {
      v_max = std::max(v_max, std::hypot(field.vx_m_s[i], field.vy_m_s[i]));
    }
  }
  // Arrow length [m] = |v| * scale, the longest 0.9 of the smaller cell side.
  const double scale_s = v_max > 0.0 ? 0.9 * std::min(field.dx_m, field.dy_m) / v_max : 0.0;

  PlotInfo info;
  cairo_save(cr);
  clipToFrame(cr, f);
  detail::setColor(cr, kArrowColor);
  cairo_set_line_width(cr, 1.3);
  for (int iy = 0; iy < field.ny; ++iy) {
    for (int ix = 0; ix < field.nx; ++ix) {
      const auto i = static_cast<std::size_t>(iy * field.nx + ix);
      const double vx = field.vx_m_s[i], vy = field.vy_m_s[i];
      if (field.count[i] == 0 || !std::isfinite(vx) || !std::isfinite(vy)) continue;
      if (std::hypot(vx, vy) <= 0.0) continue;
      // Centred on the cell centre.
      const double cx = field.cellCenterX(ix), cy = field.cellCenterY(iy);
      const double hx = 0.5 * vx * scale_s, hy = 0.5 * vy * scale_s;  // [m]
      arrow(cr, f.px(cx - hx), f.py(cy - hy), f.px(cx + hx), f.py(cy + hy));
      ++info.data_marks;
    }
  }
  cairo_restore(cr);

  // Reference arrow: v_max, below the axes on the right.
  if (v_max > 0.0) {
    const double len_px = v_max * scale_s * f.scaleX();
    cairo_set_source_rgb(cr, 0.0, 0.0, 0.0);
    cairo_set_line_width(cr, 1.3);
    const double y = f.bottom + 40.0;
    arrow(cr, f.right - len_px, y, f.right, y);
    detail::drawText(cr, f.right - len_px - 8.0, y,
                     detail::formatNumber(v_max * kMmPerM, 3) + " mm/s", 1.0, 0.5, 12.0);
  }
  finishTankAxes(c, f, tank,
                 options.title.empty() ? "Mean particle velocity in the XY plane" : options.title);
  if (core::Status st = c.finish(); !st.ok()) return st.error();
  return info;
}

core::Result<PlotInfo> plotCrossSection(const std::string& path,
                                        std::span<const core::analysis::ProjectedEllipse> particles,
                                        const TankOutline& tank, ParticleGlyph glyph,
                                        const FigureOptions& options) {
  if (core::Status s = checkTank(tank); !s.ok()) return s.error();
  auto canvas = detail::Canvas::open(path, options);
  if (!canvas.ok()) return canvas.error();
  detail::Canvas& c = **canvas;
  cairo_t* cr = c.cr();
  const detail::Frame f = tankFrame(c, tank);
  const double px_per_m = f.scaleX();  // equal aspect: same along y

  PlotInfo info;
  cairo_save(cr);
  clipToFrame(cr, f);
  for (const core::analysis::ProjectedEllipse& e : particles) {
    if (!std::isfinite(e.cx_m) || !std::isfinite(e.cy_m) || !std::isfinite(e.angle_rad) ||
        !(e.semi_minor_m > 0.0) || !std::isfinite(e.semi_major_m)) {
      continue;
    }
    const double a = glyph == ParticleGlyph::kEllipse ? e.semi_major_m : e.semi_minor_m;  // [m]
    const double b = e.semi_minor_m;                                                      // [m]
    const Rgb& color = kLayerColors[e.layer == 1 ? 1 : 0];
    detail::setColor(cr, color);
    cairo_save(cr);
    cairo_translate(cr, f.px(e.cx_m), f.py(e.cy_m));
    cairo_rotate(cr, -e.angle_rad);  // device y points down
    cairo_scale(cr, a * px_per_m, b * px_per_m);
    cairo_new_path(cr);
    cairo_arc(cr, 0.0, 0.0, 1.0, 0.0, 2.0 * std::numbers::pi);
    cairo_restore(cr);
    cairo_fill_preserve(cr);
    // Thin darker rim so that touching grains stay apart (a stroke, not a mark).
    detail::setColor(cr, Rgb{0.55 * color.r, 0.55 * color.g, 0.55 * color.b});
    cairo_set_line_width(cr, 0.4);
    cairo_stroke(cr);
    ++info.data_marks;
  }
  cairo_restore(cr);

  // Legend: one swatch per layer, top left inside the axes.
  const char* labels[2] = {"layer 0 (grey, poured first)", "layer 1 (blue, on top)"};
  for (int layer = 0; layer < 2; ++layer) {
    const double y = f.top + 14.0 + 18.0 * layer;
    detail::setColor(cr, kLayerColors[layer]);
    cairo_rectangle(cr, f.left + 10.0, y - 5.0, 14.0, 10.0);
    cairo_fill(cr);
    detail::drawText(cr, f.left + 30.0, y, labels[layer], 0.0, 0.5, 12.0);
  }
  finishTankAxes(c, f, tank,
                 options.title.empty() ? "Cross-section of the bed by layer" : options.title);
  if (core::Status st = c.finish(); !st.ok()) return st.error();
  return info;
}

}  // namespace ustir::plot
