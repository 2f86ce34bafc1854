// The pour lattice (fill.h): grains poured without overlaps at random
// orientations, inside the tank cross-section, above the given base. The
// guarantee is geometric: centres more than 2 b apart (b the bounding
// radius, the long semi-axis of the spheroid) cannot overlap in any
// orientation.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>

#include "core/study/fill.h"
#include "core/study/tank.h"

namespace ustir::core {
namespace {

TEST(Pour, ColumnSitesNeverOverlapInAnyOrientation) {
  MixingSpec spec;  // ellipsoids, bounding radius 3.5 mm
  std::mt19937_64 rng(3);
  const double y0 = 0.035;
  const std::vector<ParticleState> ps = pourColumn(spec, 500, 1, y0, rng);
  ASSERT_EQ(ps.size(), 500u);
  const double b = grainBoundRadius(spec);
  double min_d = kInf;
  for (std::size_t i = 0; i < ps.size(); ++i) {
    EXPECT_EQ(ps[i].tag, 1);
    EXPECT_NEAR(ps[i].orientation.norm(), 1.0, 1e-12);
    const Vec3& p = ps[i].position;
    EXPECT_GT(p.y() - b, y0);
    EXPECT_LT(std::abs(p.x()) + b, spec.tank.tank_radius_m);
    EXPECT_GT(p.z() - b, 0.0);
    EXPECT_LT(p.z() + b, spec.tank.tank_length_m);
    for (std::size_t j = 0; j < i; ++j)
      min_d = std::min(min_d, (ps[i].position - ps[j].position).norm());
  }
  // Bounding spheres apart: centres more than 2 b apart.
  EXPECT_GT(min_d, 2.0 * b);
  EXPECT_LE(columnHeight(spec, 500), 0.1);
}

TEST(Pour, FillSceneRaisesTheSideWallsAboveTheColumn) {
  const MixingSpec spec;
  const SceneDef s = fillScene(spec);
  const TankWallIndex ix = tankWallIndex(spec.tank);
  const auto& side = std::get<PlaneWall>(s.walls[static_cast<std::size_t>(ix.side_pos_x)].shape);
  // The whole bed poured at once above the blade tips fits below the wall top.
  const double column_top = spec.tank.blade_reach_m + columnHeight(spec, spec.particle_count);
  EXPECT_GT(side.u_max, column_top);
  EXPECT_GT(s.domain_max.y(), side.u_max);
  for (int w : ix.turning())
    EXPECT_EQ(s.walls[static_cast<std::size_t>(w)].motion.omega_rad_s, 0.0);
  EXPECT_TRUE(validate(s).ok());
}

}  // namespace
}  // namespace ustir::core
