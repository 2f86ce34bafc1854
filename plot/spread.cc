// Values per row with their mean and spread: the b of each point of a
// sensitivity study, one dot per seed, against a reference band and a
// reference line (e.g. the study's reference point and the paper's b).
#include <algorithm>
#include <cmath>
#include <numbers>
#include <string>
#include <vector>

#include "plot/canvas.h"
#include "plot/plot.h"

namespace ustir::plot {

namespace {

constexpr double kDash[2] = {6.0, 4.0};  // on, off [px]
constexpr Rgb kBandColor = {0.80, 0.80, 0.80};

const Rgb& rowColor(int group) {
  constexpr int n = static_cast<int>(std::size(kSeriesColors));
  return kSeriesColors[((group % n) + n) % n];
}

struct RowStats {
  int n = 0;
  double mean = 0.0, sd = 0.0;
};

RowStats statsOf(const std::vector<double>& values) {
  RowStats s;
  for (double v : values) {
    if (!std::isfinite(v)) continue;
    s.mean += v;
    ++s.n;
  }
  if (s.n == 0) return s;
  s.mean /= s.n;
  if (s.n >= 2) {
    double ss = 0.0;
    for (double v : values)
      if (std::isfinite(v)) ss += (v - s.mean) * (v - s.mean);
    s.sd = std::sqrt(ss / (s.n - 1));
  }
  return s;
}

}  // namespace

core::Result<PlotInfo> plotSpread(const std::string& path, std::span<const SpreadRow> rows,
                                  const std::string& x_label, const std::optional<SpreadBand>& band,
                                  const std::optional<SpreadLine>& line,
                                  const FigureOptions& options) {
  if (band && !(std::isfinite(band->mean) && std::isfinite(band->sd) && band->sd >= 0.0))
    return core::invalidArgument("plotSpread: the band needs a finite mean and sd >= 0");
  if (line && !std::isfinite(line->value))
    return core::invalidArgument("plotSpread: the line needs a finite value");
  // Data range along x: every finite value, the band's edges and the line,
  // padded by 8% of the span (at least 1e-3 wide).
  double lo = 0.0, hi = 0.0;
  bool any = false;
  auto take = [&](double v) {
    lo = any ? std::min(lo, v) : v;
    hi = any ? std::max(hi, v) : v;
    any = true;
  };
  for (const SpreadRow& r : rows)
    for (double v : r.values)
      if (std::isfinite(v)) take(v);
  if (!any) {
    return core::invalidArgument("plotSpread: no finite value in any of the " +
                                 std::to_string(rows.size()) + " rows");
  }
  if (band) {
    take(band->mean - band->sd);
    take(band->mean + band->sd);
  }
  if (line) take(line->value);
  const double pad = std::max(0.08 * (hi - lo), 5e-4);
  lo -= pad;
  hi += pad;

  auto canvas = detail::Canvas::open(path, options);
  if (!canvas.ok()) return canvas.error();
  detail::Canvas& c = **canvas;
  cairo_t* cr = c.cr();
  constexpr double kLabelPx = 12.0;
  double label_w = 0.0;
  for (const SpreadRow& r : rows)
    label_w = std::max(label_w, detail::textWidth(cr, r.label, kLabelPx));
  detail::Margins m;
  m.left = std::min(0.6 * c.width(), label_w + 20.0);
  m.bottom = 60.0 + (band ? 18.0 : 0.0) + (line ? 18.0 : 0.0);
  const double n_rows = static_cast<double>(rows.size());
  // Row k (from the top) at y = n - k, in a range of [0.5, n + 0.5].
  const detail::Frame f = detail::makeFrame(c, m, lo, hi, 0.5, n_rows + 0.5, false);
  auto rowY = [&](std::size_t k) { return f.py(n_rows - static_cast<double>(k)); };

  cairo_save(cr);
  cairo_rectangle(cr, f.left, f.top, f.right - f.left, f.bottom - f.top);
  cairo_clip(cr);
  if (band) {
    detail::setColor(cr, kBandColor);
    const double x0 = f.px(band->mean - band->sd), x1 = f.px(band->mean + band->sd);
    cairo_rectangle(cr, x0, f.top, std::max(x1 - x0, 1.0), f.bottom - f.top);
    cairo_fill(cr);
  }
  if (line) {
    cairo_save(cr);
    cairo_set_source_rgb(cr, 0.0, 0.0, 0.0);
    cairo_set_line_width(cr, 1.2);
    cairo_set_dash(cr, kDash, 2, 0.0);
    cairo_move_to(cr, f.px(line->value), f.top);
    cairo_line_to(cr, f.px(line->value), f.bottom);
    cairo_stroke(cr);
    cairo_restore(cr);
  }
  PlotInfo info;
  constexpr double kDot = 4.5, kTick = 7.0;  // [px]
  for (std::size_t k = 0; k < rows.size(); ++k) {
    const SpreadRow& r = rows[k];
    const double y = rowY(k);
    const RowStats st = statsOf(r.values);
    if (st.n > 0) {
      cairo_set_source_rgb(cr, 0.0, 0.0, 0.0);
      cairo_set_line_width(cr, 1.5);
      if (st.n >= 2) {
        cairo_move_to(cr, f.px(st.mean - st.sd), y);
        cairo_line_to(cr, f.px(st.mean + st.sd), y);
        cairo_stroke(cr);
      }
      cairo_move_to(cr, f.px(st.mean), y - kTick);
      cairo_line_to(cr, f.px(st.mean), y + kTick);
      cairo_stroke(cr);
    }
    for (double v : r.values) {
      if (!std::isfinite(v)) continue;
      detail::setColor(cr, rowColor(r.group), 0.85);
      cairo_new_path(cr);
      cairo_arc(cr, f.px(v), y, kDot, 0.0, 2.0 * std::numbers::pi);
      cairo_fill(cr);
      ++info.data_marks;
    }
  }
  cairo_restore(cr);

  for (std::size_t k = 0; k < rows.size(); ++k)
    detail::drawText(cr, f.left - 8.0, rowY(k), rows[k].label, 1.0, 0.5, kLabelPx);
  std::vector<detail::Tick> x_ticks;
  for (double t : detail::niceTicks(f.x0, f.x1, 6)) x_ticks.push_back({t, detail::formatNumber(t)});
  detail::drawAxesWithTicks(cr, f, x_ticks, {}, x_label, "");

  // Keys below the axes, one per line from the figure's left edge (the
  // row labels can make the axes start far to the right).
  constexpr double kKeyX = 20.0, kKeyW = 30.0;  // [px]
  double key_y = f.bottom + 58.0;
  if (band) {
    detail::setColor(cr, kBandColor);
    cairo_rectangle(cr, kKeyX, key_y - 6.0, kKeyW, 12.0);
    cairo_fill(cr);
    detail::drawText(cr, kKeyX + kKeyW + 8.0, key_y, band->label, 0.0, 0.5, 12.0);
    key_y += 18.0;
  }
  if (line) {
    cairo_save(cr);
    cairo_set_source_rgb(cr, 0.0, 0.0, 0.0);
    cairo_set_line_width(cr, 1.2);
    cairo_set_dash(cr, kDash, 2, 0.0);
    cairo_move_to(cr, kKeyX, key_y);
    cairo_line_to(cr, kKeyX + kKeyW, key_y);
    cairo_stroke(cr);
    cairo_restore(cr);
    detail::drawText(cr, kKeyX + kKeyW + 8.0, key_y, line->label, 0.0, 0.5, 12.0);
  }
  detail::drawTitle(c, options.title);
  if (core::Status st = c.finish(); !st.ok()) return st.error();
  return info;
}

}  // namespace ustir::plot
