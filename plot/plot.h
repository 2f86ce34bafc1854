// ustir::plot — the pictures of the mixing study of Liu et al., Acta Phys.
// Sin. 64, 114501 (2015), section 3, drawn with Cairo to SVG or PNG:
//   plotSeparationCurve  S(N) with the fit of eq. (10)       (Fig. 9, Table 2)
//   plotTrajectories     XY paths of single particles         (Fig. 4)
//   plotVelocityField    quiver plot of the mean XY velocity   (Figs. 5-7)
//   plotCrossSection     the bed seen along the axis, by layer (Fig. 3)
//   plotCostError        error against cost of the fidelity settings, with
//                        their Pareto front (bench/speed_vs_error.cc)
//   plotSpread           values per row with their mean and spread (the b of
//                        a sensitivity study's points, seed by seed)
// Inputs are plain data (vectors of numbers, small structs) in SI units;
// the axes are labelled in mm (lengths) and mm/s (speeds), plotCostError's
// by the caller. The file format follows the path's extension: ".svg" or
// ".png".
#pragma once

#include <optional>
#include <span>
#include <string>
#include <vector>

#include "core/analysis/cross_section.h"
#include "core/analysis/exponential_fit.h"
#include "core/analysis/velocity_field.h"
#include "core/common/result.h"

namespace ustir::plot {

struct Rgb {
  double r = 0.0, g = 0.0, b = 0.0;  // each in [0, 1]
};

// Colours of the data marks (tests count the marks by colour).
inline constexpr Rgb kSeriesColors[] = {{0.122, 0.467, 0.706}, {0.839, 0.153, 0.157},
                                        {0.173, 0.627, 0.173}, {0.580, 0.404, 0.741},
                                        {1.000, 0.498, 0.055}, {0.549, 0.337, 0.294}};
inline constexpr Rgb kLayerColors[2] = {{0.62, 0.62, 0.62},   // layer 0, grey (below)
                                        {0.10, 0.30, 0.85}};  // layer 1, blue (above)
inline constexpr Rgb kArrowColor = {0.05, 0.15, 0.55};

enum class ImageFormat { kSvg, kPng };

// ".svg" -> kSvg, ".png" -> kPng (case-insensitive); anything else is an error.
core::Result<ImageFormat> formatFromPath(const std::string& path);

struct FigureOptions {
  int width_px = 800;   // PNG pixels; SVG points (1/72 in)
  int height_px = 600;  // PNG pixels; SVG points
  std::string title;    // drawn above the axes when not empty
};

// What a plot drew, for callers and tests.
struct PlotInfo {
  int data_marks = 0;  // marks drawn for data (legend swatches excluded); see each function
};

// Tank cross-section outline (docs/design.md, Tank and trough): half-circle of radius_m below
// y = 0, centred on the axis, continued by vertical walls at x = +-radius_m
// from y = 0 up to wall_top_y_m.
struct TankOutline {
  double radius_m = 0.033;
  double wall_top_y_m = 0.082;
};

// One run of the mixing curve: S at each revolution count N, and its fit.
struct SeparationSeries {
  std::string label;                                  // legend text, e.g. "30 rpm"
  std::vector<double> revolutions;                    // N [-]
  std::vector<double> separation_index;               // S [-], eqs. (7)-(9)
  std::optional<core::analysis::ExponentialFit> fit;  // eq. (10), drawn as a curve
  // A curve to compare with (e.g. the paper's Table 2 at this rpm), drawn
  // dashed in the series colour, with reference_label in the legend.
  std::optional<core::analysis::ExponentialFit> reference;
  std::string reference_label;
};

// Marks: one filled circle per finite (N, S) point in the series colour,
// plus one in the legend per series. The legend gives s0, a, b and R^2 of
// each fit.
core::Result<PlotInfo> plotSeparationCurve(const std::string& path,
                                           std::span<const SeparationSeries> series,
                                           const FigureOptions& options = {});

struct TrajectoryPath {
  std::string label;             // legend text (none drawn when every label is empty)
  std::vector<double> x_m, y_m;  // XY positions of the centre [m], in time order
};

// Marks: per trajectory with >= 2 points, one stroked polyline in the
// series colour and one filled dot at its start, in the same colour.
core::Result<PlotInfo> plotTrajectories(const std::string& path,
                                        std::span<const TrajectoryPath> paths,
                                        const TankOutline& tank = {},
                                        const FigureOptions& options = {});

// Marks: one arrow (a single stroked path in kArrowColor) per cell with
// count > 0 and a non-zero mean velocity; the longest arrow spans 0.9 of a
// cell. A black reference arrow gives the scale.
core::Result<PlotInfo> plotVelocityField(const std::string& path,
                                         const core::analysis::VelocityField& field,
                                         const TankOutline& tank = {},
                                         const FigureOptions& options = {});

enum class ParticleGlyph {
  kEllipse,  // the projected ellipse of each particle
  kDot,      // a dot of radius semi_minor_m
};

// Marks: one filled shape per particle in kLayerColors[layer] (layer
// clamped to 0/1), plus one legend swatch per layer in the same colours.
core::Result<PlotInfo> plotCrossSection(const std::string& path,
                                        std::span<const core::analysis::ProjectedEllipse> particles,
                                        const TankOutline& tank = {},
                                        ParticleGlyph glyph = ParticleGlyph::kEllipse,
                                        const FigureOptions& options = {});

// One fidelity setting of the speed-against-error report (bench/speed_vs_error.cc).
struct CostErrorPoint {
  std::string label;      // e.g. "ellipsoid 0.2"
  double cost = 0;        // x: cost, > 0 (e.g. wall seconds per revolution); drawn on a log10 axis
  double error = 0;       // y: error, >= 0 (e.g. RMS of S(N) against the reference), linear axis
  bool on_front = false;  // on the Pareto front (no other point is both cheaper and more accurate)
  int group = 0;          // colour index into kSeriesColors (e.g. the shape model), modulo its size
};

// Error against cost: one filled circle per point with finite cost > 0 and finite error >= 0,
// in kSeriesColors[group % 6], labelled with its text beside it; points on the front get a
// black ring and are joined, in increasing cost, by one dashed black polyline (the front).
// The x axis is log10(cost) with tick labels at the decades (and 2x, 5x when the span is under
// two decades) written as plain numbers; x_label and y_label name the axes.
// Marks: one per drawn point (the front line and the rings are not counted).
// Errors (Result error, no file written) on: no drawable point, a bad path extension.
core::Result<PlotInfo> plotCostError(const std::string& path,
                                     std::span<const CostErrorPoint> points,
                                     const std::string& x_label, const std::string& y_label,
                                     const FigureOptions& options = {});

// One row of a spread plot (e.g. one point of a sensitivity study, its
// values the b of each seed).
struct SpreadRow {
  std::string label;           // drawn left of the axes
  std::vector<double> values;  // one dot each
  int group = 0;               // colour index into kSeriesColors, modulo its size
};
// A reference drawn across every row: a shaded band over mean +- sd, or a
// dashed line at a value; each keyed below the axes with its label.
struct SpreadBand {
  double mean = 0, sd = 0;
  std::string label;
};
struct SpreadLine {
  double value = 0;
  std::string label;
};

// Rows top to bottom against a linear x axis (x_label names it): per row,
// a filled circle per finite value in the row's colour, a black tick at
// their mean and, with two or more, a black bar over mean +- sd (sample
// sd). Marks: one per dot. Errors (no file written) on: no finite value
// in any row, a non-finite band or line, a bad path extension.
core::Result<PlotInfo> plotSpread(const std::string& path, std::span<const SpreadRow> rows,
                                  const std::string& x_label, const std::optional<SpreadBand>& band,
                                  const std::optional<SpreadLine>& line,
                                  const FigureOptions& options = {});

// Frees the process-wide caches of Cairo and fontconfig (font faces, the
// font configuration), so that a leak checker (LeakSanitizer in the CI
// sanitizer build) sees a clean exit. Call once at the end of a program or
// test binary, when no plot is being drawn on any thread.
void releaseProcessCaches();

}  // namespace ustir::plot
