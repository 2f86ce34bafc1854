// Bodies coming to rest: an ellipsoid dropped on a plane lies flat, and a
// settled pile stays at rest (no creep, no energy gain).
#include <gtest/gtest.h>

#include <cmath>

#include "tests/physics/scene_helpers.h"

namespace ustir::core {
namespace {

using testing::boxWalls;
using testing::floorAt;
using testing::randomQuat;

SceneDef grainScene() {
  SceneDef s;  // the reference grain and Table 1 materials, gravity -y
  s.shape.kind = ShapeKind::kEllipsoid;
  s.rayleigh_fraction = 0.2;
  s.domain_min = Vec3::Constant(-0.2);
  s.domain_max = Vec3::Constant(0.2);
  return s;
}

// A spheroid's only stable rest on a plane is on its side: centre height
// equal to the smallest semi-axis (the potential energy minimum). 20 random
// orientations, dropped from 0.5 mm above touching. Tolerance 1% of the
// semi-axis (the Hertz static overlap under the weight is 0.0003 mm).
TEST(EllipsoidRest, DroppedGrainComesToLieFlat) {
  std::uint64_t seed = 42;
  SerialExecutor ex;
  double worst = 0;
  for (int k = 0; k < 20; ++k) {
    SceneDef s = grainScene();
    s.walls.push_back(floorAt(0.0));
    ParticleState p;
    p.orientation = randomQuat(seed);
    const Mat3 R = p.orientation.toRotationMatrix();
    const Vec3 a2 = s.semi_axes.cwiseAbs2();
    // Height of the lowest point: sqrt(e_y^T M e_y), M = R diag(a^2) R^T.
    const double reach = std::sqrt((R * a2.asDiagonal() * R.transpose())(1, 1));
    p.position = Vec3(0, reach + 0.5e-3, 0);
    s.particles = {p};
    auto world = World::create(s);
    ASSERT_TRUE(world.ok()) << world.error().message;
    const auto steps = static_cast<std::int64_t>(1.5 / world->timeStep());  // 1.5 s
    ASSERT_TRUE(world->step(ex, steps).ok());
    EXPECT_NEAR(world->position(0).y(), 1.4e-3, 0.01 * 1.4e-3) << "orientation " << k;
    worst = std::max(worst, std::abs(world->position(0).y() / 1.4e-3 - 1));
    // At rest: kinetic energy below 1e-6 of m g c (lifting by a semi-axis).
    const double mgc = world->particleMass() * 9.81 * 1.4e-3;
    EXPECT_LT(world->kineticEnergy(), 1e-6 * mgc) << "orientation " << k;
  }
  RecordProperty("worst_height_rel_err", ::testing::PrintToString(worst));
}

// 200 grains poured into a 40 x 40 mm box and settled, then 1e5 more steps.
// Bounds: the kinetic energy per grain stays below 1e-3 of m g c (c the
// minor semi-axis: the energy to lift a grain by its own half-thickness),
// never rises above its value at the start of the window by more than that,
// and no grain creeps by more than 1% of c.
TEST(EllipsoidRest, SettledPileStaysAtRestFor1e5Steps) {
  SceneDef s = grainScene();
  const double half = 0.02;
  s.walls = boxWalls(Vec3(-half, 0, -half), Vec3(half, 0.2, half));
  std::uint64_t seed = 7;
  const double pitch = 7.4e-3;
  for (int i = 0; s.particles.size() < 200; ++i) {
    const int ix = i % 5, iz = (i / 5) % 5, iy = i / 25;
    ParticleState p;
    p.position = Vec3(-half + pitch * (ix + 0.6), 0.004 + pitch * iy, -half + pitch * (iz + 0.6));
    p.orientation = randomQuat(seed);
    s.particles.push_back(p);
  }
  auto world = World::create(s);
  ASSERT_TRUE(world.ok()) << world.error().message;
  ThreadPoolExecutor ex(2);
  const double mgc = world->particleMass() * 9.81 * 1.4e-3;
  const double bound = 1e-3 * mgc * 200;
  // Settled: kinetic energy below bound / 10 and no grain moved more than
  // half the creep bound over the last 0.11 s (a late slip of the pile is
  // still settling, not creep). Up to 4 s of simulated time.
  const double creep_bound = 0.01 * 1.4e-3;
  std::vector<Vec3> mark(200);
  bool settled = false;
  for (int k = 0; k < 36 && !settled; ++k) {
    for (int i = 0; i < 200; ++i) mark[static_cast<std::size_t>(i)] = world->position(i);
    ASSERT_TRUE(world->step(ex, 10000).ok());
    double moved = 0.0;
    for (int i = 0; i < 200; ++i)
      moved = std::max(moved, (world->position(i) - mark[static_cast<std::size_t>(i)]).norm());
    settled = k >= 4 && world->kineticEnergy() < 0.1 * bound && moved < 0.5 * creep_bound;
  }
  ASSERT_TRUE(settled) << "the pile did not settle";
  std::vector<Vec3> start(200);
  for (int i = 0; i < 200; ++i) start[static_cast<std::size_t>(i)] = world->position(i);
  const double ke0 = world->kineticEnergy();
  double ke_max = 0.0;
  for (int k = 0; k < 100; ++k) {
    ASSERT_TRUE(world->step(ex, 1000).ok());
    ke_max = std::max(ke_max, world->kineticEnergy());
  }
  double creep = 0.0;
  for (int i = 0; i < 200; ++i)
    creep = std::max(creep, (world->position(i) - start[static_cast<std::size_t>(i)]).norm());
  EXPECT_LT(ke_max, bound);
  EXPECT_LT(ke_max - ke0, bound);
  EXPECT_LT(creep, creep_bound);
  EXPECT_EQ(world->lostCount(), 0);
  RecordProperty("ke_max_over_mgc_per_grain", ::testing::PrintToString(ke_max / mgc / 200));
  RecordProperty("creep_m", ::testing::PrintToString(creep));
}

}  // namespace
}  // namespace ustir::core
