// Rolling friction, the constant directional torque of eq. (6),
// T_r = -mu_r F_n |r_c| omega_hat, capped so that it can only take
// rotation away: on each body it is -min(M, M_stop) omega_hat, with M the
// sum of mu_r F_n |r_c| over the body's contacts and M_stop =
// |omega| / (dt omega_hat . I^-1 omega_hat) the torque that brings the
// body's spin to rest within one step (contact/contact_law.h). It never
// reverses the spin within a step, and it vanishes with the spin, so a
// round-off spin gets a round-off torque.
#include <gtest/gtest.h>

#include <cmath>

#include "core/dem/state/pair_params.h"
#include "tests/physics/scene_helpers.h"

namespace ustir::core {
namespace {

using testing::emptyScene;
using testing::floorAt;

ContactParams withRolling(double e, double mu_s, double mu_r) {
  return ContactParams{e, mu_s, mu_r};
}

// Two equal grains moving head-on at +-v/2 along a skew line d through a
// point c, their long axes on it: a perfectly symmetric collision. By
// symmetry no torque acts on either, so both must come out without spin,
// and the angular momentum about the origin stays what it was. Without the
// cap the rolling torque acts at full size on the round-off spin that the
// contact's r x F leaves (off the coordinate axes it is not exactly zero),
// and spins both grains up to a fraction of a rad/s.
void headOn(ShapeKind kind) {
  const Vec3 axes(0.0035, 0.0014, 0.0014);
  SceneDef s = emptyScene(axes, kind);
  if (kind == ShapeKind::kMultisphere) s.shape.spheres = 5;
  s.particle_particle = withRolling(0.6, 0.5, 0.3);
  const double v = 2.0;  // m/s
  const double gap = 1e-4;
  const Vec3 d = Vec3(1.0, 0.37, -0.52).normalized();
  const Vec3 c(0.011, -0.023, 0.031);
  const Quat along = Quat::FromTwoVectors(Vec3::UnitX(), d);
  ParticleState a, b;
  const double half = kind == ShapeKind::kSphere ? std::cbrt(axes.prod()) : axes.x();
  a.position = c - (half + 0.5 * gap) * d;
  a.velocity = 0.5 * v * d;
  a.orientation = along;
  b.position = c + (half + 0.5 * gap) * d;
  b.velocity = -0.5 * v * d;
  b.orientation = along;
  s.particles = {a, b};
  auto world = World::create(s);
  ASSERT_TRUE(world.ok()) << world.error().message;
  const Vec3 L0 = world->angularMomentum();
  SerialExecutor ex;
  // Long enough for the contact to begin and end (about 20 T_R).
  ASSERT_TRUE(world->step(ex, 4000).ok());
  ASSERT_LT(world->velocity(0).dot(d), 0.0) << "the grains did not collide";
  const double scale = world->particleMass() * v * c.norm();  // kg m^2/s
  for (int i = 0; i < 2; ++i)
    EXPECT_LT(world->angularVelocity(i).norm(), 1e-9)
        << "grain " << i << ", kind " << static_cast<int>(kind);
  // Round-off of the r x F torques only, which cancel pair by pair.
  EXPECT_LT((world->angularMomentum() - L0).norm(), 1e-12 * scale);
}

TEST(RollingFriction, SymmetricHeadOnCollisionLeavesNoSpin) {
  headOn(ShapeKind::kSphere);
  headOn(ShapeKind::kMultisphere);
  headOn(ShapeKind::kEllipsoid);
}

// A sphere of radius r rolling on a floor without slipping, under gravity
// g. With the friction force F_f at the contact and the rolling torque
// mu_r N r (N = m g), m dv/dt = F_f and I domega/dt = r F_f - mu_r N r with
// v = omega r, so dv/dt = -mu_r m g r^2 / (I + m r^2) = -(5/7) mu_r g for
// I = 2/5 m r^2: it decelerates uniformly and stops at t_s = v0 / (5/7
// mu_r g). Then it must stay at rest: the torque vanishes with the spin
// (without the cap it flips sign every step, a jitter of mu_r N r dt / I in
// the spin).
TEST(RollingFriction, SphereRollingOnAPlaneStopsAtTheAnalyticTimeAndStaysStill) {
  const double r = 0.0014, mu_r = 0.05, v0 = 0.05, g = 9.81;
  SceneDef s = emptyScene(Vec3::Constant(r), ShapeKind::kSphere);
  s.gravity = Vec3(0, -g, 0);
  s.particle_wall = withRolling(0.6, 0.8, mu_r);
  s.walls.push_back(floorAt(0.0));
  // Resting overlap from m g = 4/3 E* sqrt(r) delta^(3/2), so that it does
  // not bounce.
  const double m = s.particle_material.density_kg_m3 * 4.0 / 3.0 * std::numbers::pi * r * r * r;
  const PairParams pw = makePairParams(s.particle_material, s.wall_material, s.particle_wall);
  const double delta = std::pow(3.0 * m * g / (4.0 * pw.E_star * std::sqrt(r)), 2.0 / 3.0);
  ParticleState p;
  p.position = Vec3(0, r - delta, 0);
  p.velocity = Vec3(v0, 0, 0);
  p.angular_velocity = Vec3(0, 0, -v0 / r);  // rolling: v = -omega_z r
  s.particles = {p};
  auto world = World::create(s);
  ASSERT_TRUE(world.ok()) << world.error().message;
  SerialExecutor ex;
  const double dt = world->timeStep();
  const double a = 5.0 / 7.0 * mu_r * g;
  const double t_stop = v0 / a;
  // The deceleration, from the speed at a quarter and at three quarters of
  // the stop time: within 1% of (5/7) mu_r g (the lever is r less half the
  // overlap, 1e-4 of r, and N = m g to the same order).
  double t_stop_seen = -1.0, v_quarter = 0.0, v_three = 0.0;
  const long n_stop = static_cast<long>(std::ceil(t_stop / dt));
  const long n_end = n_stop + static_cast<long>(1.0 / dt);
  double max_spin_after = 0.0, max_speed_after = 0.0;
  const Vec3 x_stop_guess = Vec3::Zero();
  Vec3 x_at_stop = x_stop_guess;
  for (long n = 1; n <= n_end; ++n) {
    ASSERT_TRUE(world->step(ex).ok());
    const double t = n * dt;
    if (n == n_stop / 4) v_quarter = world->velocity(0).x();
    if (n == 3 * n_stop / 4) v_three = world->velocity(0).x();
    // Stopped: the centre's speed reaches zero. (The spin lags it by the
    // tangential spring's stretch, which then relaxes in a damped
    // oscillation of a fraction of a millisecond.)
    if (t_stop_seen < 0.0 && !(world->velocity(0).x() > 0.0)) {
      t_stop_seen = t;
      x_at_stop = world->position(0);
    }
    if (t_stop_seen > 0.0 && t > t_stop_seen + 0.05) {
      max_spin_after = std::max(max_spin_after, world->angularVelocity(0).norm());
      max_speed_after = std::max(max_speed_after, world->velocity(0).norm());
    }
  }
  const double a_seen = (v_quarter - v_three) / ((3 * n_stop / 4 - n_stop / 4) * dt);
  EXPECT_NEAR(a_seen, a, 0.01 * a);
  ASSERT_GT(t_stop_seen, 0.0) << "it never stopped";
  EXPECT_LE(std::abs(t_stop_seen - t_stop), dt) << "stopped at " << t_stop_seen << " s";
  // Still: the uncapped torque's jitter is mu_r N r dt / I = 2.5 mu_r g dt / r
  // in the spin; at rest the spin stays far below it, and the sphere does
  // not creep.
  const double jitter = 2.5 * mu_r * g * dt / r;
  EXPECT_LT(max_spin_after, 1e-3 * jitter);
  EXPECT_LT(max_speed_after, 1e-3 * jitter * r);
  EXPECT_LT((world->position(0) - x_at_stop).norm(), 1e-3 * r);
}

}  // namespace
}  // namespace ustir::core
