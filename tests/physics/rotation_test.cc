// Torque-free rotation of rigid bodies: the integrators of core/dem/integrate/kick_drift.h (the
// closed form for a symmetric top; the symmetric splitting of Dullweber,
// Leimkuhler & McLachlan 1997 for other bodies).
#include <gtest/gtest.h>

#include <cmath>

#include "tests/physics/scene_helpers.h"

namespace ustir::core {
namespace {

using testing::emptyScene;

// A free symmetric top (spheroid, symmetry axis body x, I1 about it, I2 = I3
// across): the body-frame angular velocity turns about the symmetry axis at
// Omega = (I1 - I2) / I2 omega_x (Goldstein, Classical Mechanics, sec. 5.6):
//   omega_y(t) = A cos(Omega t),  omega_z(t) = A sin(Omega t).
TEST(FreeRotation, SpheroidPrecessesAtAnalyticRate) {
  SceneDef s = emptyScene(Vec3(0.0035, 0.0014, 0.0014), ShapeKind::kEllipsoid);
  s.time_step_s = 1e-5;
  const double wx = 10.0, A = 3.0;
  ParticleState p;
  p.angular_velocity = Vec3(wx, A, 0.0);  // body = world at t = 0
  s.particles = {p};
  auto world = World::create(s);
  ASSERT_TRUE(world.ok()) << world.error().message;
  const Vec3 I = world->principalInertia();
  const double Omega = (I.x() - I.y()) / I.y() * wx;
  SerialExecutor ex;
  for (int k = 1; k <= 10; ++k) {
    ASSERT_TRUE(world->step(ex, 10000).ok());  // 0.1 s
    const double t = world->time();
    const Vec3 wb = world->orientation(0).conjugate() * world->angularVelocity(0);
    // Tolerance 1e-4 rad/s (3e-5 of |omega|): the splitting's phase error is
    // O((omega dt)^2) per unit time, about 1e-7 here.
    EXPECT_NEAR(wb.x(), wx, 1e-4);
    EXPECT_NEAR(wb.y(), A * std::cos(Omega * t), 1e-4) << "t = " << t;
    EXPECT_NEAR(wb.z(), A * std::sin(Omega * t), 1e-4) << "t = " << t;
  }
}

// The whole orientation of a free symmetric top against the closed form
// (Landau & Lifshitz, Mechanics, sec. 33): R(t) = rot(L, |L| t / I_t) R(0)
// rot(e_x, Omega t), Omega = L_b,x (1/I_x - 1/I_t), L fixed in space. At
// omega dt = 1e-3 the splitting is off by 2e-9 to 1e-8 rad over this 1 s
// (measured; its error is O((omega dt)^2) and bounded); the closed form must
// hold to round-off: 1e-10 rad over 25,000 steps. Spheroids and clumps of spheres along x are both
// symmetric tops.
TEST(FreeRotation, SymmetricTopFollowsTheClosedFormToRoundOff) {
  for (const ShapeKind kind : {ShapeKind::kEllipsoid, ShapeKind::kMultisphere}) {
    SceneDef s = emptyScene(Vec3(0.0035, 0.0014, 0.0014), kind);
    s.shape.spheres = 5;
    s.time_step_s = 4e-5;
    const Vec3 w0(25.0, 7.5, -3.75);  // rad/s; body = world at t = 0
    ParticleState p;
    p.angular_velocity = w0;
    s.particles = {p};
    auto world = World::create(s);
    ASSERT_TRUE(world.ok()) << world.error().message;
    const Vec3 I = world->principalInertia();
    ASSERT_EQ(I.y(), I.z());
    const Vec3 L = I.cwiseProduct(w0);
    const double Omega = L.x() * (1.0 / I.x() - 1.0 / I.y());
    SerialExecutor ex;
    for (int k = 1; k <= 10; ++k) {
      ASSERT_TRUE(world->step(ex, 2500).ok());
      const double t = world->time();
      const Quat exact = Quat(Eigen::AngleAxisd(L.norm() * t / I.y(), L.normalized())) *
                         Quat(Eigen::AngleAxisd(Omega * t, Vec3::UnitX()));
      EXPECT_LT(world->orientation(0).angularDistance(exact), 1e-10) << "t = " << t;
      // And a unit quaternion to round-off (the renormalisation is one Newton
      // step, not a division by the norm).
      EXPECT_NEAR(world->orientation(0).norm(), 1.0, 1e-14) << "t = " << t;
    }
  }
}

// Dzhanibekov (tennis-racket) effect: spin about the intermediate axis is
// unstable and the body flips over and back, while energy and |L| stay
// constant (Euler's equations). Over 1e6 steps the splitting keeps |L| to
// round-off and the energy error bounded: both within 1e-6 relative
// (docs/design.md, Tolerances).
TEST(FreeRotation, IntermediateAxisFlipsWithEnergyAndMomentumConserved) {
  SceneDef s = emptyScene(Vec3(0.0035, 0.0020, 0.0010), ShapeKind::kEllipsoid);
  s.time_step_s = 1e-5;
  ParticleState p;
  p.angular_velocity = Vec3(0.01, 20.0, 0.01);  // near body y, the intermediate axis
  s.particles = {p};
  auto world = World::create(s);
  ASSERT_TRUE(world.ok()) << world.error().message;
  const double E0 = world->kineticEnergy();
  const Vec3 L0 = world->angularMomentum();
  SerialExecutor ex;
  double wy_min = 1e9, wy_max = -1e9, dE = 0, dL = 0;
  for (int k = 0; k < 1000; ++k) {
    ASSERT_TRUE(world->step(ex, 1000).ok());
    const Vec3 wb = world->orientation(0).conjugate() * world->angularVelocity(0);
    wy_min = std::min(wy_min, wb.y());
    wy_max = std::max(wy_max, wb.y());
    dE = std::max(dE, std::abs(world->kineticEnergy() - E0) / E0);
    dL = std::max(dL, std::abs(world->angularMomentum().norm() - L0.norm()) / L0.norm());
  }
  EXPECT_EQ(world->stepCount(), 1'000'000);
  EXPECT_LT(wy_min, -0.9 * 20.0);  // it flipped
  EXPECT_GT(wy_max, 0.9 * 20.0);
  EXPECT_LT(dE, 1e-6);
  EXPECT_LT(dL, 1e-6);
  RecordProperty("max_rel_energy_error", ::testing::PrintToString(dE));
  RecordProperty("max_rel_L_error", ::testing::PrintToString(dL));
}

}  // namespace
}  // namespace ustir::core
