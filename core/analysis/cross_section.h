// Cross-section of the bed, as Liu et al., Acta Phys. Sin. 64, 114501
// (2015), Fig. 3 shows it: the particles whose centre lies in a z slab,
// seen along the tank axis, coloured by layer. Each spheroid is drawn as
// its orthographic projection on the XY plane, an ellipse:
//   Sigma = R diag(a1^2, a2^2, a3^2) R^T        [m^2] shape matrix of the body,
//   x^T Sigma^-1 x <= 1 inside; R: body-to-world rotation (orientation q)
//   projection on XY: the ellipse with shape matrix P = Sigma[0:2, 0:2]
// (the shadow of an ellipsoid is the ellipsoid of the projected shape
// matrix), semi-axes sqrt(eigenvalues of P), major axis along the
// eigenvector of the larger eigenvalue.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <span>
#include <vector>

#include "core/analysis/grid.h"
#include "core/common/result.h"

namespace ustir::core::analysis {

struct ProjectedEllipse {
  double cx_m = 0.0, cy_m = 0.0;  // centre [m]
  double semi_major_m = 0.0;      // [m]
  double semi_minor_m = 0.0;      // [m]
  double angle_rad = 0.0;         // major axis from +x, counter-clockwise [rad]
  int layer = 0;                  // 0 grey (below), 1 blue (above)
};

// semi_axes_m: body-frame semi-axes (a1, a2, a3) [m], e.g. rice (3.5, 1.4,
// 1.4) mm; orientation: body-to-world rotation.
ProjectedEllipse projectEllipsoidXY(const Eigen::Vector3d& center_m,
                                    const Eigen::Quaterniond& orientation,
                                    const Eigen::Vector3d& semi_axes_m);

// The particles whose centre lies in the z slab z_center_m +- thickness_m/2,
// projected. orientations may be empty (then every particle is drawn as a
// circle of radius semi_axes_m.minCoeff(), "dots"). Errors on mismatched
// sizes or non-positive semi-axes or thickness.
Result<std::vector<ProjectedEllipse>> crossSectionXY(
    std::span<const Eigen::Vector3d> positions_m, std::span<const Eigen::Quaterniond> orientations,
    std::span<const int> layers, const Eigen::Vector3d& semi_axes_m, double z_center_m,
    double thickness_m);

}  // namespace ustir::core::analysis
