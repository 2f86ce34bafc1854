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

namespace ustir::core {
namespace {

// A prolate grain (semi-axes a > c = c) standing on its tip on a floor,
// its long axis tilted by theta from the vertical. Its lowest point lies
// off the centre's vertical by l = (a^2 - c^2) sin theta cos theta / h,
// h = sqrt(a^2 cos^2 theta + c^2 sin^2 theta) (the support point of the
// ellipsoid), so the contact force m g tips it with the torque m g l about
// its centre, while rolling friction resists with up to mu_r m g |r_c|,
// |r_c| (about h) from the centre to the contact. What the capped model
// predicts:
//  - above the threshold l = mu_r h the grain falls;
//  - below it, the cap takes away each step only the spin the grain has,
//    not the tipping torque's next kick, so the grain creeps at the one
//    step's spin omega* = m g l dt / I_z (I_z = m (a^2 + c^2) / 5, the
//    moment about the centre): an O(dt) slip of about a degree per second
//    at 0.2 T_R, where a torque that held it (a rolling spring) would keep
//    it still.
struct Tip {
  double tilt = 0.0;        // rad, after the run
  double creep_rate = 0.0;  // rad/s, over the run's second half
  double dt = 0.0;          // s
};

double tiltOf(const World& w) {
  const Vec3 axis = w.orientation(0) * Vec3::UnitX();
  return std::acos(std::min(1.0, std::abs(axis.y())));
}

double supportHeight(double a, double c, double theta) {
  return std::sqrt(a * a * std::cos(theta) * std::cos(theta) +
                   c * c * std::sin(theta) * std::sin(theta));
}

double leverOf(double a, double c, double theta) {
  return (a * a - c * c) * std::sin(theta) * std::cos(theta) / supportHeight(a, c, theta);
}

Tip standOnTip(double a, double c, double theta, double mu_r, double t_s) {
  SceneDef s = emptyScene(Vec3(a, c, c), ShapeKind::kEllipsoid);
  s.gravity = Vec3(0, -9.81, 0);
  s.particle_wall = withRolling(0.6, 0.8, mu_r);
  s.walls.push_back(floorAt(0.0));
  ParticleState p;
  p.position = Vec3(0, supportHeight(a, c, theta), 0);  // touching, about to take its weight
  p.orientation = Quat(Eigen::AngleAxisd(0.5 * std::numbers::pi - theta, Vec3::UnitZ()));
  s.particles = {p};
  auto world = World::create(s);
  EXPECT_TRUE(world.ok()) << world.error().message;
  SerialExecutor ex;
  Tip out;
  out.dt = world->timeStep();
  const long half = static_cast<long>(0.5 * t_s / out.dt);
  EXPECT_TRUE(world->step(ex, half).ok());
  const double mid = tiltOf(*world);
  EXPECT_TRUE(world->step(ex, half).ok());
  out.tilt = tiltOf(*world);
  out.creep_rate = (out.tilt - mid) / (half * out.dt);
  return out;
}

TEST(RollingFriction, GrainOnItsTipCreepsBelowTheThresholdTiltAndFallsAboveIt) {
  const double a = 0.0035, c = 0.0014, mu_r = 0.2, g = 9.81;
  // The threshold: l(theta) = mu_r h(theta), by bisection.
  double lo = 0.0, hi = 0.5 * std::numbers::pi;
  for (int k = 0; k < 60; ++k) {
    const double mid = 0.5 * (lo + hi);
    (leverOf(a, c, mid) < mu_r * supportHeight(a, c, mid) ? lo : hi) = mid;
  }
  const double theta_star = lo;
  ASSERT_GT(theta_star, 0.05);
  // Half the threshold: it stands, creeping at omega*, to 15% (l and the
  // lever change a little with the creep and the contact's overlap).
  const double below = 0.5 * theta_star;
  const Tip stood = standOnTip(a, c, below, mu_r, 0.3);
  const double I_z = (a * a + c * c) / 5.0;  // per unit mass
  const double creep = g * leverOf(a, c, below) * stood.dt / I_z;
  EXPECT_NEAR(stood.creep_rate, creep, 0.15 * creep);
  EXPECT_LT(stood.tilt - below, 0.1 * (theta_star - below)) << "it did not stand";
  // Twice the threshold: it falls, past 60 degrees within 0.3 s.
  EXPECT_GT(standOnTip(a, c, 2.0 * theta_star, mu_r, 0.3).tilt, std::numbers::pi / 3);
}

}  // namespace
}  // namespace ustir::core
