// bedSurface: the surface height and angle of grains laid on known planes
// (exact geometry: a lattice whose top layer lies on y = h0 + x tan(theta)).
#include "core/analysis/bed_surface.h"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <vector>

namespace ustir::core::analysis {
namespace {

// Grains at x = -25 .. 25 mm (1 mm apart), 5 layers deep (1 mm apart)
// below the surface line y_top(x) = h0 + x tan(theta), plus 2 stray grains
// high above column 0 (fewer than kSurfaceRank: they must not count).
std::vector<Eigen::Vector3d> inclinedBed(double h0, double theta_deg) {
  std::vector<Eigen::Vector3d> p;
  const double t = std::tan(theta_deg * std::numbers::pi / 180.0);
  for (int i = -25; i <= 25; ++i) {
    const double x = i * 1e-3;
    for (int z = 0; z < 3; ++z)  // three grains per column at the surface, along z
      for (int layer = 0; layer < 5; ++layer)
        p.emplace_back(x, h0 + x * t - layer * 1e-3, z * 1e-3);
  }
  p.emplace_back(-0.0245, 0.05, 0.0);
  p.emplace_back(-0.0245, 0.06, 0.0);
  return p;
}

TEST(BedSurface, FlatBedHasItsHeightAndNoAngle) {
  const auto p = inclinedBed(-0.01, 0.0);
  // Floor at y = -0.033 (the trough bottom), grain radius 1.9 mm:
  // height = -0.01 + 0.0019 + 0.033 exactly (round-off tolerance).
  Result<BedSurface> s = bedSurface(p, 0.0019, -0.025, 0.025, 10, -0.033);
  ASSERT_TRUE(s.ok()) << s.error().message;
  EXPECT_NEAR(s->height_m, 0.0249, 1e-12);
  EXPECT_NEAR(s->angle_deg, 0.0, 1e-9);
  EXPECT_EQ(s->columns_used, 10);
}

TEST(BedSurface, InclinedBedGivesItsAngle) {
  for (double theta : {-30.0, 12.0, 25.0}) {
    const auto p = inclinedBed(0.0, theta);
    Result<BedSurface> s = bedSurface(p, 0.0, -0.025, 0.025, 10, 0.0);
    ASSERT_TRUE(s.ok()) << s.error().message;
    // Columns of 5 mm hold grains at x = c0 .. c0 + 4 mm (centre c0 + 2.5).
    // A column's third-highest centre is one of the three grains (along z)
    // at its uphill end, 1.5 mm (rising to +x) or 2.5 mm (falling) from its
    // centre in every column: the surface points are the line shifted by a
    // constant, so the fitted slope is the line's to round-off, and the mean
    // height is that shift times |tan theta| (the column centres average 0).
    EXPECT_NEAR(s->angle_deg, theta, 1e-9) << theta;
    const double shift = theta > 0 ? 0.0015 : 0.0025;
    EXPECT_NEAR(s->height_m, shift * std::abs(std::tan(theta * std::numbers::pi / 180.0)), 1e-12)
        << theta;
  }
}

TEST(BedSurface, RejectsBadInput) {
  const auto p = inclinedBed(0.0, 0.0);
  EXPECT_FALSE(bedSurface(p, 0.001, -0.025, 0.025, 1, 0.0).ok());
  EXPECT_FALSE(bedSurface(p, 0.001, 0.025, -0.025, 10, 0.0).ok());
  EXPECT_FALSE(bedSurface(p, -1.0, -0.025, 0.025, 10, 0.0).ok());
  const std::vector<Eigen::Vector3d> two = {{0.0, 0.0, 0.0}, {0.001, 0.0, 0.0}};
  Result<BedSurface> s = bedSurface(two, 0.001, -0.025, 0.025, 10, 0.0);
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.error().message.find("fewer than two columns"), std::string::npos);
}

}  // namespace
}  // namespace ustir::core::analysis
