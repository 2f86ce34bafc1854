#include "core/analysis/bed_surface.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <string>
#include <vector>

namespace ustir::core::analysis {

Result<BedSurface> bedSurface(std::span<const Eigen::Vector3d> positions_m, double grain_radius_m,
                              double x_min_m, double x_max_m, int columns, double floor_y_m) {
  if (columns < 2) return invalidArgument("bedSurface: columns must be >= 2");
  if (!(x_max_m > x_min_m)) return invalidArgument("bedSurface: x_max_m must exceed x_min_m");
  if (!(grain_radius_m >= 0.0)) return invalidArgument("bedSurface: grain_radius_m must be >= 0");
  constexpr double kLow = -std::numeric_limits<double>::infinity();
  // The kSurfaceRank highest centres of each column, highest first.
  std::vector<std::array<double, kSurfaceRank>> top(static_cast<std::size_t>(columns));
  for (auto& t : top) t.fill(kLow);
  const double width = (x_max_m - x_min_m) / columns;
  for (const Eigen::Vector3d& p : positions_m) {
    if (!(p.x() >= x_min_m && p.x() < x_max_m) || !std::isfinite(p.y())) continue;
    const int c = std::min(columns - 1, static_cast<int>((p.x() - x_min_m) / width));
    auto& t = top[static_cast<std::size_t>(c)];
    double y = p.y();
    for (double& slot : t)
      if (y > slot) std::swap(y, slot);
  }
  // Least squares surface = h0 + s x over the columns that have k grains.
  double n = 0, sx = 0, sy = 0, sxx = 0, sxy = 0;
  for (int c = 0; c < columns; ++c) {
    const double y_top = top[static_cast<std::size_t>(c)].back();
    if (y_top == kLow) continue;
    const double x = x_min_m + (c + 0.5) * width;
    const double h = y_top + grain_radius_m - floor_y_m;
    n += 1;
    sx += x;
    sy += h;
    sxx += x * x;
    sxy += x * h;
  }
  if (n < 2)
    return invalidArgument("bedSurface: fewer than two columns hold " +
                           std::to_string(kSurfaceRank) + " grains");
  BedSurface out;
  out.columns_used = static_cast<int>(n);
  out.height_m = sy / n;
  const double var = sxx - sx * sx / n;
  const double slope = var > 0 ? (sxy - sx * sy / n) / var : 0.0;
  out.angle_deg = std::atan(slope) * 180.0 / 3.14159265358979323846;
  return out;
}

}  // namespace ustir::core::analysis
