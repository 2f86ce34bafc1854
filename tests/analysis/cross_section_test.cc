// Projected ellipses of the cross-section picture (Fig. 3 of Liu et al.,
// Acta Phys. Sin. 64, 114501 (2015)): the XY shadow of a spheroid with
// semi-axes (a, b, b) has shape matrix P = Sigma[0:2,0:2], Sigma =
// R diag(a^2, b^2, b^2) R^T. Rice grain: a = 3.5 mm, b = 1.4 mm.
#include "core/analysis/cross_section.h"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <vector>

namespace ustir::core::analysis {
namespace {

const Eigen::Vector3d kRice(0.0035, 0.0014, 0.0014);  // [m]
constexpr double kTol = 1e-15;                        // [m], round-off of the 2x2 eigen-solve

TEST(CrossSection, AxisAlignedGrainProjectsToItsAxes) {
  const ProjectedEllipse e =
      projectEllipsoidXY({0.01, 0.02, 0.04}, Eigen::Quaterniond::Identity(), kRice);
  EXPECT_EQ(e.cx_m, 0.01);
  EXPECT_EQ(e.cy_m, 0.02);
  EXPECT_NEAR(e.semi_major_m, 0.0035, kTol);
  EXPECT_NEAR(e.semi_minor_m, 0.0014, kTol);
  EXPECT_NEAR(std::abs(std::sin(e.angle_rad)), 0.0, 1e-12);  // major along +-x
}

// Rotation by 30 deg about z: the major axis turns by 30 deg (mod pi).
TEST(CrossSection, InPlaneRotationTurnsTheMajorAxis) {
  const double phi = std::numbers::pi / 6.0;
  const Eigen::Quaterniond q(Eigen::AngleAxisd(phi, Eigen::Vector3d::UnitZ()));
  const ProjectedEllipse e = projectEllipsoidXY(Eigen::Vector3d::Zero(), q, kRice);
  EXPECT_NEAR(e.semi_major_m, 0.0035, kTol);
  EXPECT_NEAR(std::sin(2.0 * (e.angle_rad - phi)), 0.0, 1e-12);
}

// Long axis tilted by theta out of the XY plane (about y): the shadow's
// major semi-axis is sqrt(a^2 cos^2 theta + b^2 sin^2 theta); at 90 deg the
// grain points along z and its shadow is a circle of radius b.
TEST(CrossSection, TiltOutOfPlaneShortensTheShadow) {
  for (double theta : {0.3, 1.0, std::numbers::pi / 2.0}) {
    const Eigen::Quaterniond q(Eigen::AngleAxisd(theta, Eigen::Vector3d::UnitY()));
    const ProjectedEllipse e = projectEllipsoidXY(Eigen::Vector3d::Zero(), q, kRice);
    const double c = std::cos(theta), s = std::sin(theta);
    EXPECT_NEAR(e.semi_major_m,
                std::sqrt(kRice[0] * kRice[0] * c * c + kRice[1] * kRice[1] * s * s), 1e-14);
    EXPECT_NEAR(e.semi_minor_m, 0.0014, 1e-14);
  }
}

TEST(CrossSection, SelectsTheSlabAndKeepsLayers) {
  const std::vector<Eigen::Vector3d> x = {{0, 0, 0.041}, {0, 0, 0.030}, {0.01, 0, 0.047}};
  const std::vector<Eigen::Quaterniond> q(3, Eigen::Quaterniond::Identity());
  const std::vector<int> layers = {0, 1, 1};
  auto slab = crossSectionXY(x, q, layers, kRice, 0.041, 0.014);
  ASSERT_TRUE(slab.ok()) << slab.error().message;
  ASSERT_EQ(slab->size(), 2u);
  EXPECT_EQ((*slab)[0].layer, 0);
  EXPECT_EQ((*slab)[1].layer, 1);
  EXPECT_EQ((*slab)[1].cx_m, 0.01);
  // Without orientations: dots of radius b.
  auto dots = crossSectionXY(x, {}, layers, kRice, 0.041, 0.014);
  ASSERT_TRUE(dots.ok());
  EXPECT_EQ((*dots)[0].semi_major_m, 0.0014);
  EXPECT_FALSE(crossSectionXY(x, q, std::vector<int>{0}, kRice, 0.041, 0.014).ok());
}

}  // namespace
}  // namespace ustir::core::analysis
