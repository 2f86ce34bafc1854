// The mixing curve S(N) with the fit of eq. (10), as Fig. 9 and Table 2 of
// Liu et al., Acta Phys. Sin. 64, 114501 (2015).
#include <algorithm>
#include <cmath>
#include <numbers>
#include <string>
#include <vector>

#include "plot/canvas.h"
#include "plot/plot.h"

namespace ustir::plot {

namespace {

// Eq. (10): S = s0 + a exp(-b N), the exponent clamped so that a curve with
// b < 0 far out cannot overflow.
double fitValue(const core::analysis::ExponentialFit& fit, double N) {
  return fit.s0 + fit.a * std::exp(std::min(-fit.b * N, 700.0));
}

constexpr double kDash[2] = {6.0, 4.0};  // on, off [px]

std::string fitText(const core::analysis::ExponentialFit& fit) {
  return "s0=" + detail::formatNumber(fit.s0) + " a=" + detail::formatNumber(fit.a) +
         " b=" + detail::formatNumber(fit.b) + " R^2=" + detail::formatNumber(fit.r_squared);
}

void dot(cairo_t* cr, double x, double y, double r, const Rgb& c) {
  detail::setColor(cr, c);
  cairo_new_path(cr);
  cairo_arc(cr, x, y, r, 0.0, 2.0 * std::numbers::pi);
  cairo_fill(cr);
}

}  // namespace

core::Result<PlotInfo> plotSeparationCurve(const std::string& path,
                                           std::span<const SeparationSeries> series,
                                           const FigureOptions& options) {
  for (std::size_t s = 0; s < series.size(); ++s) {
    if (series[s].revolutions.size() != series[s].separation_index.size()) {
      return core::invalidArgument(
          "series[" + std::to_string(s) + "] has " + std::to_string(series[s].revolutions.size()) +
          " revolutions but " + std::to_string(series[s].separation_index.size()) + " S values");
    }
  }
  auto canvas = detail::Canvas::open(path, options);
  if (!canvas.ok()) return canvas.error();
  detail::Canvas& c = **canvas;
  cairo_t* cr = c.cr();

  // Data range: N from min(0, N_min) to N_max; S from 0 to 1.1 max(S).
  double n_max = 1.0, n_min = 0.0, s_max = 0.0, s_min = 0.0;
  for (const SeparationSeries& s : series) {
    for (std::size_t j = 0; j < s.revolutions.size(); ++j) {
      const double N = s.revolutions[j], S = s.separation_index[j];
      if (!std::isfinite(N) || !std::isfinite(S)) continue;
      n_max = std::max(n_max, N);
      n_min = std::min(n_min, N);
      s_max = std::max(s_max, S);
      s_min = std::min(s_min, S);
    }
  }
  if (s_max <= s_min) s_max = s_min + 0.5;
  const double n_pad = 0.02 * (n_max - n_min);  // keeps the end markers inside the axes
  const detail::Frame f = detail::makeFrame(c, detail::Margins{}, n_min - n_pad, n_max + n_pad,
                                            s_min, s_min + 1.15 * (s_max - s_min), false);

  PlotInfo info;
  cairo_save(cr);
  cairo_rectangle(cr, f.left, f.top, f.right - f.left, f.bottom - f.top);
  cairo_clip(cr);
  for (std::size_t k = 0; k < series.size(); ++k) {
    const SeparationSeries& s = series[k];
    const Rgb& color = kSeriesColors[k % std::size(kSeriesColors)];
    for (const auto* curve : {&s.fit, &s.reference}) {
      if (!*curve) continue;
      detail::setColor(cr, color);
      cairo_set_line_width(cr, 1.5);
      if (curve == &s.reference) cairo_set_dash(cr, kDash, 2, 0.0);
      constexpr int kSteps = 200;
      for (int i = 0; i <= kSteps; ++i) {
        const double N = f.x0 + (f.x1 - f.x0) * i / kSteps;
        const double y = std::clamp(f.py(fitValue(**curve, N)), -1e4, 1e4);
        if (i == 0) {
          cairo_move_to(cr, f.px(N), y);
        } else {
          cairo_line_to(cr, f.px(N), y);
        }
      }
      cairo_stroke(cr);
      cairo_set_dash(cr, nullptr, 0, 0.0);
    }
    for (std::size_t j = 0; j < s.revolutions.size(); ++j) {
      const double N = s.revolutions[j], S = s.separation_index[j];
      if (!std::isfinite(N) || !std::isfinite(S)) continue;
      dot(cr, f.px(N), f.py(S), 3.5, color);
      ++info.data_marks;
    }
  }
  cairo_restore(cr);

  detail::drawAxes(cr, f, "shaft revolutions N [-]", "separation index S [-]");
  detail::drawTitle(
      c, options.title.empty() ? "Separation index, eqs. (7)-(9), fit eq. (10)" : options.title);

  // Legend, top right inside the axes: marker, label, and the fit of eq. (10).
  std::vector<std::string> labels, fit_texts, reference_texts;
  double width = 0.0;  // [px]
  for (std::size_t k = 0; k < series.size(); ++k) {
    const SeparationSeries& s = series[k];
    labels.push_back(s.label.empty() ? "run " + std::to_string(k + 1) : s.label);
    width = std::max(width, detail::textWidth(cr, labels.back(), 12.0));
    fit_texts.emplace_back();
    reference_texts.emplace_back();
    if (s.fit) {
      fit_texts.back() = "fit S = s0 + a exp(-b N): " + fitText(*s.fit);
      width = std::max(width, detail::textWidth(cr, fit_texts.back(), 11.0));
    }
    if (s.reference) {
      reference_texts.back() =
          (s.reference_label.empty() ? std::string("reference") : s.reference_label) + ": " +
          fitText(*s.reference);
      width = std::max(width, detail::textWidth(cr, reference_texts.back(), 11.0));
    }
  }
  const double x = f.right - width - 22.0;
  double y = f.top + 16.0;
  for (std::size_t k = 0; k < series.size(); ++k) {
    const Rgb& color = kSeriesColors[k % std::size(kSeriesColors)];
    dot(cr, x, y, 3.5, color);
    detail::drawText(cr, x + 10.0, y, labels[k], 0.0, 0.5, 12.0);
    y += 17.0;
    if (!fit_texts[k].empty()) {
      detail::setColor(cr, color);
      cairo_set_line_width(cr, 1.5);
      cairo_move_to(cr, x - 6.0, y);
      cairo_line_to(cr, x + 6.0, y);
      cairo_stroke(cr);
      detail::drawText(cr, x + 10.0, y, fit_texts[k], 0.0, 0.5, 11.0);
      y += 17.0;
    }
    if (!reference_texts[k].empty()) {
      detail::setColor(cr, color);
      cairo_set_line_width(cr, 1.5);
      cairo_set_dash(cr, kDash, 2, 0.0);
      cairo_move_to(cr, x - 6.0, y);
      cairo_line_to(cr, x + 6.0, y);
      cairo_stroke(cr);
      cairo_set_dash(cr, nullptr, 0, 0.0);
      detail::drawText(cr, x + 10.0, y, reference_texts[k], 0.0, 0.5, 11.0);
      y += 17.0;
    }
  }

  if (core::Status st = c.finish(); !st.ok()) return st.error();
  return info;
}

}  // namespace ustir::plot
