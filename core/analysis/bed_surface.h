// The free surface of a settled bed seen along the tank axis: its mean
// height above the trough bottom and its inclination, for the speed-against-
// error report (docs/speed-vs-error.md).
//
// The bed is cut into `columns` vertical columns of equal width across
// x in [x_min_m, x_max_m] (all z). A column's surface is the top of its
// k-th highest grain (centre y plus grain_radius_m; k = 3, so one or two
// grains resting on top or bouncing do not set it). The height is the mean
// of the column surfaces minus floor_y_m; the angle is the arctangent of the
// least-squares slope of surface against column centre, in degrees,
// positive when the surface rises towards +x. Frames: x across the tank,
// y up, metres.
#pragma once

#include <Eigen/Core>
#include <span>

#include "core/common/result.h"

namespace ustir::core::analysis {

struct BedSurface {
  double height_m = 0.0;   // mean surface height above floor_y_m [m]
  double angle_deg = 0.0;  // inclination of the fitted surface line [deg]
  int columns_used = 0;    // columns holding at least k grains
};

inline constexpr int kSurfaceRank = 3;  // the k above

// Errors: columns < 2, x_max_m <= x_min_m, grain_radius_m < 0, or fewer than
// two columns holding kSurfaceRank grains.
Result<BedSurface> bedSurface(std::span<const Eigen::Vector3d> positions_m, double grain_radius_m,
                              double x_min_m, double x_max_m, int columns, double floor_y_m);

}  // namespace ustir::core::analysis
