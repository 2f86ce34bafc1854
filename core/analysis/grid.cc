#include "core/analysis/grid.h"

#include <cmath>
#include <sstream>

namespace ustir::core::analysis {

namespace {

Status positiveFinite(const char* field, double value) {
  if (std::isfinite(value) && value > 0.0) return okStatus();
  std::ostringstream msg;
  msg << "grid." << field << " must be finite and > 0, got " << value;
  return invalidArgument(msg.str());
}

}  // namespace

Status validateGrid(const GridSpec& grid) {
  if (grid.nx < 1 || grid.ny < 1) {
    return invalidArgument("grid.nx and grid.ny must be >= 1, got " + std::to_string(grid.nx) +
                           " x " + std::to_string(grid.ny));
  }
  if (!std::isfinite(grid.x_min_m) || !std::isfinite(grid.y_min_m) ||
      !std::isfinite(grid.z_center_m)) {
    return invalidArgument("grid.x_min_m, grid.y_min_m and grid.z_center_m must be finite");
  }
  for (auto [field, value] : {std::pair<const char*, double>{"dx_m", grid.dx_m},
                              {"dy_m", grid.dy_m},
                              {"dz_m", grid.dz_m}}) {
    if (Status s = positiveFinite(field, value); !s.ok()) return s;
  }
  return okStatus();
}

std::optional<int> cellIndex(const GridSpec& grid, double x_m, double y_m) {
  if (!std::isfinite(x_m) || !std::isfinite(y_m)) return std::nullopt;
  const double u = (x_m - grid.x_min_m) / grid.dx_m;  // cell coordinates, dimensionless
  const double v = (y_m - grid.y_min_m) / grid.dy_m;
  if (u < 0.0 || v < 0.0 || u >= grid.nx || v >= grid.ny) return std::nullopt;
  const int ix = static_cast<int>(u);
  const int iy = static_cast<int>(v);
  return iy * grid.nx + ix;
}

bool inSlab(const GridSpec& grid, double z_m) {
  const double half = 0.5 * grid.dz_m;
  return z_m >= grid.z_center_m - half && z_m < grid.z_center_m + half;
}

}  // namespace ustir::core::analysis
