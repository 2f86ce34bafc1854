// Tangential contact: oblique impact in gross sliding, and the slip-to-roll
// transition of a sphere launched sliding on a plane.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "core/dem/contact/contact_law.h"
#include "tests/physics/scene_helpers.h"

namespace ustir::core {
namespace {

using testing::emptyScene;
using testing::floorAt;

constexpr double kR = 1.4e-3;  // m

// Oblique impact of a sphere on a wall with e = 1 (no damping) and Coulomb
// friction mu. When the ratio of tangential to normal incident speed exceeds
// (7/2) mu (1 + e) the sphere slides throughout the contact (Maw, Barber &
// Fawcett 1976; Wu, Thornton & Li 2009, Powder Technol. 189), so the
// tangential impulse is mu times the normal one, 2 m v_n:
//   v_t' = v_t - 2 mu v_n,   omega' = -(5/2) (2 mu v_n) / r  (solid sphere).
TEST(ObliqueImpact, GrossSlidingReboundMatchesCoulombImpulse) {
  const double mu = 0.3, v_n = 0.5, v_t = 2.0;  // v_t / v_n = 4 > 3.5 mu (1 + e) = 2.1
  SceneDef s = emptyScene(Vec3::Constant(kR), ShapeKind::kSphere);
  s.particle_wall = ContactParams{1.0, mu, 0.0};
  s.walls.push_back(floorAt(0.0));
  s.rayleigh_fraction = 0.02;
  ParticleState p;
  p.position = Vec3(0, kR + 1e-5, 0);
  p.velocity = Vec3(v_t, -v_n, 0);
  s.particles = {p};
  auto world = World::create(s);
  ASSERT_TRUE(world.ok()) << world.error().message;
  SerialExecutor ex;
  bool touched = false;
  for (int n = 0; n < 1'000'000; ++n) {
    ASSERT_TRUE(world->step(ex).ok());
    const bool contact = world->stats().wall_contacts > 0;
    if (contact) touched = true;
    if (touched && !contact) break;
  }
  ASSERT_TRUE(touched);
  const double vt_expect = v_t - 2.0 * mu * v_n;
  const double w_expect = -5.0 * mu * v_n / kR;
  RecordProperty("vt_rel_err", ::testing::PrintToString(world->velocity(0).x() / vt_expect - 1));
  RecordProperty("w_rel_err",
                 ::testing::PrintToString(world->angularVelocity(0).z() / w_expect - 1));
  // Tolerance 1%: the short micro-slip phase of the Mindlin spring at first
  // touch is the only departure from pure sliding.
  EXPECT_NEAR(world->velocity(0).x(), vt_expect, 0.01 * vt_expect);
  EXPECT_NEAR(world->angularVelocity(0).z(), w_expect, 0.01 * std::abs(w_expect));
  EXPECT_NEAR(world->velocity(0).y(), v_n, 0.01 * v_n);  // elastic normal rebound
}

// A solid sphere set sliding at v0 without spin on a plane: friction brakes
// the slide and spins it up until it rolls, at v = 5/7 v0 (angular momentum
// about the contact point is conserved; e.g. Marion & Thornton, Classical
// Dynamics, rolling ball).
TEST(SlipToRoll, SlidingSphereEndsRollingAtFiveSevenths) {
  const double mu = 0.3, v0 = 0.1;
  SceneDef s = emptyScene(Vec3::Constant(kR), ShapeKind::kSphere);
  s.gravity = Vec3(0, -9.81, 0);
  s.particle_wall = ContactParams{0.6, mu, 0.0};
  s.walls.push_back(floorAt(0.0));
  s.rayleigh_fraction = 0.1;
  // Start at the static Hertz overlap delta = (m g / (4/3 E* sqrt(r)))^(2/3).
  const PairParams pw = makePairParams(s.particle_material, s.wall_material, s.particle_wall);
  const double mass =
      s.particle_material.density_kg_m3 * 4.0 / 3.0 * std::numbers::pi * kR * kR * kR;
  const double delta = std::pow(mass * 9.81 / (4.0 / 3.0 * pw.E_star * std::sqrt(kR)), 2.0 / 3.0);
  ParticleState p;
  p.position = Vec3(0, kR - delta, 0);
  p.velocity = Vec3(v0, 0, 0);
  s.particles = {p};
  auto world = World::create(s);
  ASSERT_TRUE(world.ok()) << world.error().message;
  SerialExecutor ex;
  // Slip ends after 2 v0 / (7 mu g) = 9.7 ms; run 50 ms.
  const auto steps = static_cast<std::int64_t>(0.05 / world->timeStep());
  ASSERT_TRUE(world->step(ex, steps).ok());
  const double v = world->velocity(0).x();
  const double w = world->angularVelocity(0).z();
  RecordProperty("v_rel_err", ::testing::PrintToString(v / (5.0 / 7.0 * v0) - 1));
  // Tolerance 1% on the rolling speed and on the rolling condition v = -omega r.
  EXPECT_NEAR(v, 5.0 / 7.0 * v0, 0.01 * 5.0 / 7.0 * v0);
  EXPECT_NEAR(-w * kR, v, 0.01 * v);
}

// Static friction needs the tangential history to last: a clump lying
// along a slope of tan(theta) = 0.15 < mu = 0.3 (it cannot roll) is held
// by the Mindlin springs of its wall contacts, stretched by m g sin(theta)
// in all (Coulomb: static while |F_t| < mu F_n). The lists are rebuilt
// hundreds of times here, and each rebuild must carry every touching wall
// candidate's history. One dropped lets the springs go slack and the clump
// slips until they are stretched again: with the history dropped at every
// rebuild it slipped 40 um, against 1.5e-14 m with it carried.
TEST(StaticFriction, ClumpOnASlopeHoldsAcrossListRebuilds) {
  SceneDef s = emptyScene(Vec3(0.0035, 0.0014, 0.0014), ShapeKind::kMultisphere);
  s.shape.spheres = 5;
  const double theta = std::atan(0.15);
  s.gravity = 9.81 * Vec3(std::sin(theta), -std::cos(theta), 0.0);  // down the slope: +x
  s.walls.push_back(floorAt(0.0));
  // A second clump falls freely far above: it moves four skins every few
  // hundred steps, and each time the lists are rebuilt.
  s.domain_min = Vec3::Constant(-2.0);
  s.domain_max = Vec3::Constant(2.0);
  ParticleState p, faller;
  p.position = Vec3(0, 0.0015, 0);  // its long axis along x, just above the floor
  faller.position = Vec3(0.5, 1.9, 0);
  s.particles = {p, faller};
  auto world = World::create(s);
  ASSERT_TRUE(world.ok()) << world.error().message;
  SerialExecutor ex;
  ASSERT_TRUE(world->step(ex, 20000).ok());  // landed and settled
  // Its end spheres are the smaller (the clump fills the spheroid), so it
  // rests on the two largest, one each side of its centre: it cannot roll.
  ASSERT_EQ(world->stats().wall_contacts, 2u) << "not lying on its two largest spheres";
  const Vec3 x0 = world->position(0);
  const std::uint64_t rebuilds0 = world->stats().rebuilds;
  ASSERT_TRUE(world->step(ex, 20000).ok());
  EXPECT_GE(world->stats().rebuilds - rebuilds0, 300u) << "the test needs the rebuilds";
  const double slip = world->position(0).x() - x0.x();
  RecordProperty("slip_m", ::testing::PrintToString(slip));
  // 1 nm over 20,000 steps: a history kept holds it to round-off.
  EXPECT_LT(std::abs(slip), 1e-9);
}

}  // namespace
}  // namespace ustir::core
