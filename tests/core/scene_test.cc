// Scene validation (tier 1 errors name the field), the time-step limit,
// the run-time health checks (tier 3), and "model only what a scene needs".
#include <gtest/gtest.h>

#include <cmath>

#include "core/dem/world.h"

namespace ustir::core {
namespace {

SceneDef oneGrain() {
  SceneDef s;
  s.gravity.setZero();
  ParticleState p;
  s.particles = {p};
  return s;
}

void expectRejected(const SceneDef& s, const std::string& field) {
  const Status st = validate(s);
  ASSERT_FALSE(st.ok()) << "accepted a bad " << field;
  EXPECT_EQ(st.error().kind, Error::Kind::kInvalidArgument);
  EXPECT_NE(st.error().message.find(field), std::string::npos) << st.error().message;
}

TEST(SceneValidation, EachBadFieldIsNamed) {
  EXPECT_TRUE(validate(oneGrain()).ok());
  SceneDef s = oneGrain();
  s.particle_particle.restitution = 1.3;
  expectRejected(s, "particle_particle.restitution");
  s = oneGrain();
  s.particle_wall.static_friction = -0.1;
  expectRejected(s, "particle_wall.static_friction");
  s = oneGrain();
  s.particle_material.poisson = 0.7;
  expectRejected(s, "particle_material.poisson");
  s = oneGrain();
  s.wall_material.shear_modulus_pa = 0;
  expectRejected(s, "wall_material.shear_modulus_pa");
  s = oneGrain();
  s.semi_axes = Vec3(0.003, -0.001, 0.001);
  expectRejected(s, "semi_axes");
  s = oneGrain();
  s.shape = ShapeModel{ShapeKind::kMultisphere, 5};
  s.semi_axes = Vec3(0.001, 0.003, 0.001);
  expectRejected(s, "semi_axes.x");
  s = oneGrain();
  s.particles[0].position = Vec3(1, 0, 0);
  expectRejected(s, "particles[0].position");
  s = oneGrain();
  s.particles[0].orientation = Quat(2, 0, 0, 0);
  expectRejected(s, "particles[0].orientation");
  s = oneGrain();
  s.rayleigh_fraction = 0;
  expectRejected(s, "rayleigh_fraction");
  s = oneGrain();
  s.health.max_overlap_fraction = 1.5;
  expectRejected(s, "health.max_overlap_fraction");
  s = oneGrain();
  WallDef w;
  w.name = "floor";
  w.shape = PlaneWall{};
  w.motion.omega_rad_s = 1.0;
  s.walls.push_back(w);
  expectRejected(s, "walls[0] (floor)");
}

// The stable step: velocity Verlet needs omega dt < 2 on the stiffest
// contact; beyond min(T_R, 2/omega_max) a scene is refused with a message
// saying which fraction would do.
TEST(SceneValidation, TimeStepBeyondStabilityLimitIsRefused) {
  SceneDef s = oneGrain();
  const double limit = stableTimeStep(s);
  EXPECT_GT(limit, 0.0);
  EXPECT_LE(limit, rayleighTime(s));
  // The reference grain: T_R = pi 1.4e-3 sqrt(1538 / 1.1e7) / (0.1631 0.4 + 0.8766)
  // = 5.52e-5 s, so the paper's 6.3e-6 s is 0.114 T_R (docs/design.md, Grains and materials).
  EXPECT_NEAR(rayleighTime(s), 5.52e-5, 0.01e-5);
  s.time_step_s = 6.3e-6;
  EXPECT_TRUE(validate(s).ok());
  s.time_step_s = 1.01 * limit;
  const Status st = validate(s);
  ASSERT_FALSE(st.ok());
  EXPECT_NE(st.error().message.find("stability limit"), std::string::npos) << st.error().message;
  EXPECT_NE(st.error().message.find("rayleigh_fraction <="), std::string::npos);
  EXPECT_FALSE(World::create(s).ok());
}

TEST(Health, RunawaySpeedStopsTheRunNamingParticleAndStep) {
  SceneDef s = oneGrain();
  s.particles[0].velocity = Vec3(60, 0, 0);  // beyond max_speed_m_s = 50
  s.domain_min = Vec3::Constant(-10);
  s.domain_max = Vec3::Constant(10);
  auto w = World::create(s);
  ASSERT_TRUE(w.ok());
  SerialExecutor ex;
  const Status st = w->step(ex, 10);
  ASSERT_FALSE(st.ok());
  EXPECT_EQ(st.error().kind, Error::Kind::kPhysics);
  EXPECT_NE(st.error().message.find("particle 0"), std::string::npos) << st.error().message;
  EXPECT_NE(st.error().message.find("step "), std::string::npos) << st.error().message;
  EXPECT_NE(st.error().message.find("max_speed_m_s"), std::string::npos);
}

TEST(Health, ExcessiveOverlapStopsTheRun) {
  SceneDef s = oneGrain();
  ParticleState q;
  q.position = Vec3(0, 0.0015, 0);  // 1.3 mm into its neighbour: 0.93 x the minor semi-axis
  s.particles.push_back(q);
  auto w = World::create(s);
  ASSERT_TRUE(w.ok());
  SerialExecutor ex;
  const Status st = w->step(ex, 1);
  ASSERT_FALSE(st.ok());
  EXPECT_EQ(st.error().kind, Error::Kind::kPhysics);
  EXPECT_NE(st.error().message.find("max_overlap_fraction"), std::string::npos)
      << st.error().message;
  EXPECT_NE(st.error().message.find("particle 0"), std::string::npos);
}

TEST(Health, GrainLeavingTheDomainIsParkedAndCounted) {
  SceneDef s = oneGrain();
  s.particles[0].velocity = Vec3(0, 5, 0);
  s.domain_max = Vec3(0.1, 0.01, 0.1);
  auto w = World::create(s);
  ASSERT_TRUE(w.ok());
  SerialExecutor ex;
  ASSERT_TRUE(w->step(ex, 2000).ok());  // 5 m/s x 2000 x 1.1e-5 s = 0.11 m
  EXPECT_EQ(w->lostCount(), 1);
  EXPECT_TRUE(w->lost(0));
  EXPECT_EQ(w->size(), 1);  // still there, announced, not deleted
  EXPECT_EQ(w->kineticEnergy(), 0.0);
}

// docs/design.md, Model only what a scene needs: the compiled combination
// follows the scene, so mu_r = 0 runs no rolling term and a frictionless
// scene keeps no tangential history.
TEST(ModelSelection, OnlyTheNeededTermsAreCompiledIn) {
  SceneDef s = oneGrain();
  EXPECT_EQ(World::create(s)->modelDescription(), "ellipsoid + hertz + mindlin + rolling");
  s.particle_particle.rolling_friction = 0;
  s.particle_wall.rolling_friction = 0;
  EXPECT_EQ(World::create(s)->modelDescription(), "ellipsoid + hertz + mindlin");
  s.particle_particle.static_friction = 0;
  s.particle_wall.static_friction = 0;
  s.shape.kind = ShapeKind::kSphere;
  EXPECT_EQ(World::create(s)->modelDescription(), "sphere + hertz");
  s.shape = ShapeModel{ShapeKind::kMultisphere, 3};
  EXPECT_EQ(World::create(s)->modelDescription(), "multisphere + hertz");
}

}  // namespace
}  // namespace ustir::core
