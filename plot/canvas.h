// Internal drawing helpers shared by the plots: a Cairo surface that
// becomes an SVG or PNG file, a data-to-device mapping with nice ticks,
// labelled axes and the tank outline. Not part of the public API.
#pragma once

#include <cairo.h>

#include <memory>
#include <string>
#include <vector>

#include "core/common/result.h"
#include "plot/plot.h"

namespace ustir::plot::detail {

// Owns the Cairo surface and context; finish() writes the file.
class Canvas {
 public:
  static core::Result<std::unique_ptr<Canvas>> open(const std::string& path,
                                                    const FigureOptions& options);
  ~Canvas();
  Canvas(const Canvas&) = delete;
  Canvas& operator=(const Canvas&) = delete;

  cairo_t* cr() const { return cr_; }
  int width() const { return width_; }
  int height() const { return height_; }
  core::Status finish();

 private:
  Canvas() = default;
  std::string path_;
  ImageFormat format_ = ImageFormat::kSvg;
  int width_ = 0, height_ = 0;
  cairo_surface_t* surface_ = nullptr;
  cairo_t* cr_ = nullptr;
};

// Affine map from data coordinates to device coordinates (y up in data,
// down in device) over the plot rectangle.
struct Frame {
  double left = 0, top = 0, right = 0, bottom = 0;  // device rectangle [px]
  double x0 = 0, x1 = 1, y0 = 0, y1 = 1;            // data range
  double px(double x) const { return left + (x - x0) / (x1 - x0) * (right - left); }
  double py(double y) const { return bottom - (y - y0) / (y1 - y0) * (bottom - top); }
  double scaleX() const { return (right - left) / (x1 - x0); }  // px per data unit
  double scaleY() const { return (bottom - top) / (y1 - y0); }
};

struct Margins {
  double left = 80, top = 40, right = 30, bottom = 60;  // [px]
};

// The plot rectangle inside the margins; with equal_aspect the data range
// is widened along one axis so that one data unit is as long in x as in y.
Frame makeFrame(const Canvas& canvas, const Margins& margins, double x0, double x1, double y0,
                double y1, bool equal_aspect);

// Ticks at 1, 2 or 5 x 10^k, about `target` of them, covering [lo, hi].
std::vector<double> niceTicks(double lo, double hi, int target = 6);

void setColor(cairo_t* cr, const Rgb& c, double alpha = 1.0);

// Text anchored at (x, y) [px]: ha 0 left, 0.5 centre, 1 right; va 0 top,
// 0.5 middle, 1 baseline-ish bottom.
// Advance width of text at size_px [px].
double textWidth(cairo_t* cr, const std::string& text, double size_px);

void drawText(cairo_t* cr, double x, double y, const std::string& text, double ha, double va,
              double size_px = 13.0, double angle_rad = 0.0);

// A tick at a data coordinate with its label.
struct Tick {
  double value;
  std::string label;
};

// Frame box, the given ticks and tick labels along x and y, and the axis
// labels (the common layout of every plot's axes).
void drawAxesWithTicks(cairo_t* cr, const Frame& f, const std::vector<Tick>& x_ticks,
                       const std::vector<Tick>& y_ticks, const std::string& x_label,
                       const std::string& y_label);

// Frame box, ticks and tick labels (value * label_scale, e.g. 1000 for mm)
// and the axis labels.
void drawAxes(cairo_t* cr, const Frame& f, const std::string& x_label, const std::string& y_label,
              double label_scale_x = 1.0, double label_scale_y = 1.0, int tick_target = 6);

void drawTitle(const Canvas& canvas, const std::string& title);

// The U-tank outline of plot.h's TankOutline, in black.
void drawTankOutline(cairo_t* cr, const Frame& f, const TankOutline& tank);

std::string formatNumber(double value, int significant = 4);

}  // namespace ustir::plot::detail
