#include "core/analysis/cross_section.h"

#include <Eigen/Eigenvalues>
#include <cmath>
#include <string>

namespace ustir::core::analysis {

ProjectedEllipse projectEllipsoidXY(const Eigen::Vector3d& center_m,
                                    const Eigen::Quaterniond& orientation,
                                    const Eigen::Vector3d& semi_axes_m) {
  const Eigen::Matrix3d R = orientation.normalized().toRotationMatrix();
  const Eigen::Matrix3d Sigma =
      R * semi_axes_m.cwiseProduct(semi_axes_m).asDiagonal() * R.transpose();  // [m^2]
  const Eigen::Matrix2d P = Sigma.topLeftCorner<2, 2>();
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig(P);  // eigenvalues ascending
  ProjectedEllipse e;
  e.cx_m = center_m.x();
  e.cy_m = center_m.y();
  e.semi_minor_m = std::sqrt(std::max(eig.eigenvalues()[0], 0.0));
  e.semi_major_m = std::sqrt(std::max(eig.eigenvalues()[1], 0.0));
  const Eigen::Vector2d major = eig.eigenvectors().col(1);
  e.angle_rad = std::atan2(major.y(), major.x());
  return e;
}

Result<std::vector<ProjectedEllipse>> crossSectionXY(
    std::span<const Eigen::Vector3d> positions_m, std::span<const Eigen::Quaterniond> orientations,
    std::span<const int> layers, const Eigen::Vector3d& semi_axes_m, double z_center_m,
    double thickness_m) {
  if (layers.size() != positions_m.size() ||
      (!orientations.empty() && orientations.size() != positions_m.size())) {
    return invalidArgument("crossSectionXY: " + std::to_string(positions_m.size()) +
                           " positions, " + std::to_string(orientations.size()) +
                           " orientations and " + std::to_string(layers.size()) +
                           " layers; give one of each per particle (orientations may be empty)");
  }
  if (!semi_axes_m.allFinite() || semi_axes_m.minCoeff() <= 0.0) {
    return invalidArgument("semi_axes_m must be finite and > 0");
  }
  if (!std::isfinite(thickness_m) || thickness_m <= 0.0 || !std::isfinite(z_center_m)) {
    return invalidArgument("the slab needs a finite z_center_m and thickness_m > 0");
  }
  std::vector<ProjectedEllipse> out;
  const double half = 0.5 * thickness_m;
  for (std::size_t p = 0; p < positions_m.size(); ++p) {
    const Eigen::Vector3d& x = positions_m[p];
    if (!x.allFinite()) continue;
    if (x.z() < z_center_m - half || x.z() >= z_center_m + half) continue;
    ProjectedEllipse e;
    if (orientations.empty()) {
      e.cx_m = x.x();
      e.cy_m = x.y();
      e.semi_major_m = e.semi_minor_m = semi_axes_m.minCoeff();
    } else {
      e = projectEllipsoidXY(x, orientations[p], semi_axes_m);
    }
    e.layer = layers[p];
    out.push_back(e);
  }
  return out;
}

}  // namespace ustir::core::analysis
