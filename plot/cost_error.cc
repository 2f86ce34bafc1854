// Error against cost of the fidelity settings of the speed-against-error
// report (bench/speed_vs_error.cc), with their Pareto front: x is log10 of
// the cost (costs span decades), y the error on a linear axis from 0.
#include <algorithm>
#include <cmath>
#include <numbers>
#include <sstream>
#include <string>
#include <vector>

#include "plot/canvas.h"
#include "plot/plot.h"

namespace ustir::plot {

namespace {

bool drawable(const CostErrorPoint& p) {
  return std::isfinite(p.cost) && p.cost > 0.0 && std::isfinite(p.error) && p.error >= 0.0;
}

const Rgb& groupColor(int group) {
  constexpr int n = static_cast<int>(std::size(kSeriesColors));
  return kSeriesColors[((group % n) + n) % n];  // a negative group wraps too
}

// m x 10^k as a plain decimal ("0.002", "50", "10000"), never "1e+04".
std::string plainNumber(double m, int k) {
  std::ostringstream s;
  s.setf(std::ios::fixed);
  s.precision(std::max(0, -k));
  s << m * std::pow(10.0, k);
  return s.str();
}

// Ticks of a log10 axis over [lg0, lg1] (in log10 units): the decades, and
// 2x, 5x when the span is under two decades; with many decades only every
// few-th decade is labelled, so that the labels do not overlap.
struct LogTick {
  double lg;  // log10 of the value
  std::string text;
};
std::vector<LogTick> logTicks(double lg0, double lg1) {
  std::vector<LogTick> ticks;
  const double span = lg1 - lg0;
  const bool minor = span < 2.0;
  const int k_lo = static_cast<int>(std::floor(lg0)), k_hi = static_cast<int>(std::ceil(lg1));
  const int stride = std::max(1, static_cast<int>(std::ceil(span / 10.0)));
  for (int k = k_lo; k <= k_hi; ++k) {
    for (double m : {1.0, 2.0, 5.0}) {
      if (m != 1.0 && !minor) continue;
      if (m == 1.0 && ((k % stride) + stride) % stride != 0) continue;
      const double lg = k + std::log10(m);
      if (lg < lg0 - 1e-9 || lg > lg1 + 1e-9) continue;
      ticks.push_back({lg, plainNumber(m, k)});
    }
  }
  return ticks;
}

// Log ticks along x, linear ticks along y, in the common axes layout.
void drawCostErrorAxes(cairo_t* cr, const detail::Frame& f, const std::string& x_label,
                       const std::string& y_label) {
  std::vector<detail::Tick> x_ticks, y_ticks;
  for (const LogTick& t : logTicks(f.x0, f.x1)) x_ticks.push_back({t.lg, t.text});
  for (double t : detail::niceTicks(f.y0, f.y1, 6)) y_ticks.push_back({t, detail::formatNumber(t)});
  detail::drawAxesWithTicks(cr, f, x_ticks, y_ticks, x_label, y_label);
}

void setFrontDash(cairo_t* cr) {
  const double dash[2] = {6.0, 4.0};  // [px] on, off
  cairo_set_source_rgb(cr, 0.0, 0.0, 0.0);
  cairo_set_line_width(cr, 1.2);
  cairo_set_dash(cr, dash, 2, 0.0);
}

}  // namespace

core::Result<PlotInfo> plotCostError(const std::string& path,
                                     std::span<const CostErrorPoint> points,
                                     const std::string& x_label, const std::string& y_label,
                                     const FigureOptions& options) {
  // Data range: log10(cost) padded by 5 % (at least one decade wide, so that
  // some 1-2-5 tick falls inside); error from 0 to 1.15 max(error).
  double lg_min = 0.0, lg_max = 0.0, e_max = 0.0;
  int n_drawable = 0;
  for (const CostErrorPoint& p : points) {
    if (!drawable(p)) continue;
    const double lg = std::log10(p.cost);
    lg_min = n_drawable == 0 ? lg : std::min(lg_min, lg);
    lg_max = n_drawable == 0 ? lg : std::max(lg_max, lg);
    e_max = std::max(e_max, p.error);
    ++n_drawable;
  }
  if (n_drawable == 0) {
    return core::invalidArgument("plotCostError: no drawable point among " +
                                 std::to_string(points.size()) +
                                 " (each needs a finite cost > 0 and a finite error >= 0)");
  }
  auto canvas = detail::Canvas::open(path, options);
  if (!canvas.ok()) return canvas.error();
  detail::Canvas& c = **canvas;
  cairo_t* cr = c.cr();

  double lg0 = lg_min, lg1 = lg_max;
  const double pad = 0.05 * (lg1 - lg0);
  lg0 -= pad;
  lg1 += pad;
  if (lg1 - lg0 < 1.0) {
    const double mid = 0.5 * (lg0 + lg1);
    lg0 = mid - 0.5;
    lg1 = mid + 0.5;
  }
  if (!(e_max > 0.0)) e_max = 1.0;
  const detail::Frame f =
      detail::makeFrame(c, detail::Margins{}, lg0, lg1, 0.0, 1.15 * e_max, false);

  // The front first, under the dots: the front points in increasing cost.
  std::vector<const CostErrorPoint*> front;
  for (const CostErrorPoint& p : points) {
    if (p.on_front && drawable(p)) front.push_back(&p);
  }
  std::stable_sort(
      front.begin(), front.end(),
      [](const CostErrorPoint* a, const CostErrorPoint* b) { return a->cost < b->cost; });

  PlotInfo info;
  cairo_save(cr);
  cairo_rectangle(cr, f.left, f.top, f.right - f.left, f.bottom - f.top);
  cairo_clip(cr);
  if (front.size() >= 2) {
    cairo_save(cr);
    setFrontDash(cr);
    cairo_set_line_join(cr, CAIRO_LINE_JOIN_ROUND);
    cairo_move_to(cr, f.px(std::log10(front[0]->cost)), f.py(front[0]->error));
    for (std::size_t j = 1; j < front.size(); ++j) {
      cairo_line_to(cr, f.px(std::log10(front[j]->cost)), f.py(front[j]->error));
    }
    cairo_stroke(cr);
    cairo_restore(cr);
  }
  constexpr double kDot = 4.5, kRing = 7.0;  // radii [px]
  for (const CostErrorPoint& p : points) {
    if (!drawable(p)) continue;
    const double x = f.px(std::log10(p.cost)), y = f.py(p.error);
    detail::setColor(cr, groupColor(p.group));
    cairo_new_path(cr);
    cairo_arc(cr, x, y, kDot, 0.0, 2.0 * std::numbers::pi);
    cairo_fill(cr);
    ++info.data_marks;
    if (p.on_front) {
      cairo_set_source_rgb(cr, 0.0, 0.0, 0.0);
      cairo_set_line_width(cr, 1.2);
      cairo_new_path(cr);
      cairo_arc(cr, x, y, kRing, 0.0, 2.0 * std::numbers::pi);
      cairo_stroke(cr);
    }
  }
  cairo_restore(cr);

  // Labels beside the dots, on the left where the right side would leave the axes.
  for (const CostErrorPoint& p : points) {
    if (!drawable(p) || p.label.empty()) continue;
    const double x = f.px(std::log10(p.cost)), y = f.py(p.error);
    const double gap = kRing + 3.0;  // [px]
    if (x + gap + detail::textWidth(cr, p.label, 11.0) <= f.right) {
      detail::drawText(cr, x + gap, y, p.label, 0.0, 0.5, 11.0);
    } else {
      detail::drawText(cr, x - gap, y, p.label, 1.0, 0.5, 11.0);
    }
  }

  drawCostErrorAxes(cr, f, x_label, y_label);
  // Key to the dashed line, below the axes on the right.
  if (front.size() >= 2) {
    const double y = f.bottom + 40.0, x1 = f.right, x0 = x1 - 30.0;
    cairo_save(cr);
    setFrontDash(cr);
    cairo_move_to(cr, x0, y);
    cairo_line_to(cr, x1, y);
    cairo_stroke(cr);
    cairo_restore(cr);
    detail::drawText(cr, x0 - 8.0, y, "Pareto front", 1.0, 0.5, 12.0);
  }
  detail::drawTitle(c, options.title.empty() ? "Error against cost" : options.title);

  if (core::Status st = c.finish(); !st.ok()) return st.error();
  return info;
}

}  // namespace ustir::plot
