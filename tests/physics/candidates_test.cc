// The wall candidate search at a neighbour rebuild (core/dem/walls/wall_candidates.h) skips walls
// by their z range (walls.h, wallZRange) so a long tank's far blades cost
// nothing. That must not change what it finds: the candidate list has to
// hold every (particle, wall) pair whose wallDistanceBound is below the
// particle's bounding radius + skin + the contact law's gate margin (the
// lists' reach, core/dem/state/world_state.h), exactly as testing every
// wall would.
// Here 40 blades along a 0.4 m shaft, z-facing end plates, a side plate and
// a trough, with about 4000 grains on a jittered lattice, counted against
// brute force. Exact: counts of pairs.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <random>

#include "core/dem/geometry/walls.h"
#include "core/dem/state/world_state.h"
#include "tests/physics/scene_helpers.h"

namespace ustir::core {
namespace {

using testing::emptyScene;
using testing::planeWall;

// The contact law's gate margin at step dt (s): a new contact acts from a
// gap below it on (m).
double gateMargin(double dt) {
  return 0.5 * WorldState::kGateSpeed * dt;
}
// Whether a new contact of signed overlap delta (m) and approach speed w
// (m/s) acts at step dt: its window [delta - w dt/2, delta + w dt/2]
// reaches into overlap (contact/contact_law.h, HertzNormal).
bool windowReaches(double delta, double w, double dt) {
  return delta + 0.5 * dt * std::abs(w) > 0.0;
}

TEST(Candidates, ZBinnedWallSearchFindsWhatTestingEveryWallFinds) {
  for (const ShapeKind kind : {ShapeKind::kSphere, ShapeKind::kEllipsoid}) {
    SceneDef s = emptyScene(Vec3(0.0035, 0.0014, 0.0014), kind);
    s.skin_m = 0.4e-3;
    s.walls.push_back(planeWall("end_lo", Vec3(0, 0, 0), Vec3::UnitZ()));
    s.walls.push_back(planeWall("end_hi", Vec3(0, 0, 0.4), -Vec3::UnitZ()));
    s.walls.push_back(planeWall("side", Vec3(-0.033, 0, 0), Vec3::UnitX()));
    WallDef trough;
    trough.name = "trough";
    CylinderWall cy;
    cy.radius = 0.033;
    trough.shape = cy;
    s.walls.push_back(trough);
    for (int k = 0; k < 40; ++k) {
      WallDef w;
      w.name = "blade_" + std::to_string(k);
      BladeWall b;
      b.angle0_rad = 0.7 * k;
      b.z_center = 0.005 + 0.01 * k;
      w.shape = b;
      w.motion.omega_rad_s = 3.14;
      s.walls.push_back(w);
    }
    // A jittered 8 mm lattice (no two grains touch), less the grains that
    // would start deeper than 0.2 minor semi-axes in a wall.
    const double radius =
        kind == ShapeKind::kSphere ? std::cbrt(s.semi_axes.prod()) : s.semi_axes.maxCoeff();
    std::mt19937_64 rng(11);
    std::uniform_real_distribution<double> jitter(-0.4e-3, 0.4e-3);
    for (double x = -0.04; x <= 0.04; x += 0.008)
      for (double y = -0.04; y <= 0.04; y += 0.008)
        for (double z = -0.01; z <= 0.41; z += 0.008) {
          ParticleState p;
          p.position = Vec3(x + jitter(rng), y + jitter(rng), z + jitter(rng));
          double deepest = 0.0;
          for (const WallDef& w : s.walls) {
            const WallFrame f = wallFrame(w, 0.0);
            const WallContact c =
                kind == ShapeKind::kSphere
                    ? sphereWallContact(w, f, p.position, radius)
                    : ellipsoidWallContact(
                          w, f, makeEllipsoid(p.position, Quat::Identity(), s.semi_axes), radius);
            if (c.valid) deepest = std::max(deepest, c.geometry.overlap);
          }
          if (deepest < 0.2 * s.semi_axes.minCoeff()) s.particles.push_back(p);
        }
    auto world = World::create(s);
    ASSERT_TRUE(world.ok()) << world.error().message;
    const double reach = radius + (s.skin_m + gateMargin(world->timeStep()));
    std::size_t brute = 0;
    for (const ParticleState& p : s.particles)
      for (const WallDef& w : s.walls)
        if (wallDistanceBound(w, p.position) < reach) ++brute;
    ThreadPoolExecutor ex(1);
    ASSERT_TRUE(world->step(ex, 0).ok());  // primes: builds the lists, moves nothing
    EXPECT_GT(s.particles.size(), 2000u);
    EXPECT_GT(brute, s.particles.size());  // the scene has candidates to find
    EXPECT_EQ(world->stats().wall_candidates, brute)
        << (kind == ShapeKind::kSphere ? "sphere" : "ellipsoid");
  }
}

// The engine does not test a blade candidate again while the blade cannot
// yet have reached it (core/dem/walls/wall_forces.h, bladeMayTouch: the grain's clearance from
// the blade's box against how far the blade turns and the grain may move).
// That must be exact: a grain the blade sweeps into is touched at the very
// step at which testing the blade at every step first finds the contact.
// Here one blade at 5 rad/s and one grain 60 degrees ahead of it, at rest
// or flying towards it at 0.3 m/s (3 times the blade's speed there, with
// lists rebuilt on the way),
// against the first step at which sphereWallContact / ellipsoidWallContact
// of the same wall pose and grain position reports a contact whose window
// reaches into overlap (the contact law's gate). A skip that
// ignored the blade's turning (the grain alone cannot come nearer) would
// miss the contact entirely; one that ignored the grain's motion would find
// it late. Exact: the step number.
TEST(Candidates, BladeSkipTouchesAtTheStepTestingEveryStepFinds) {
  for (const ShapeKind kind : {ShapeKind::kSphere, ShapeKind::kEllipsoid}) {
    for (const double speed : {0.0, 0.3}) {
      SceneDef s = emptyScene(Vec3(0.0035, 0.0014, 0.0014), kind);
      s.time_step_s = 1e-5;
      // At 0.3 m/s the grain passes the skin every 333 steps, and the lists
      // are rebuilt when it has moved 4 skins (core/dem/neighbor/staleness.h): long
      // skips within the skin, none beyond it.
      s.skin_m = 1e-3;
      WallDef w;
      w.name = "blade";
      w.shape = BladeWall{};  // reach 30 mm, 10 mm wide, about z = 0
      w.motion.omega_rad_s = 5.0;
      s.walls.push_back(w);
      const double theta = std::numbers::pi / 3.0, rho = 0.02;
      ParticleState p;
      p.position = Vec3(rho * std::cos(theta), rho * std::sin(theta), 0.0);
      p.velocity = speed * Vec3(std::sin(theta), -std::cos(theta), 0.0);  // clockwise
      s.particles = {p};
      auto world = World::create(s);
      ASSERT_TRUE(world.ok()) << world.error().message;
      const double dt = world->timeStep();
      const double radius = std::cbrt(s.semi_axes.prod());
      const double margin = gateMargin(dt);
      // Testing at every step, on the same arithmetic as the engine's.
      long expected = -1;
      Vec3 x = p.position;
      double phi = 0.0;
      for (long n = 1; n <= 400000 && expected < 0; ++n) {
        x += p.velocity * dt;
        phi += w.motion.omega_rad_s * dt;
        const WallFrame f = wallFrame(w, phi);
        const WallContact c =
            kind == ShapeKind::kSphere
                ? sphereWallContact(w, f, x, radius, margin)
                : ellipsoidWallContact(w, f, makeEllipsoid(x, Quat::Identity(), s.semi_axes),
                                       s.semi_axes.maxCoeff(), margin);
        if (!c.valid || !(c.geometry.overlap > -margin)) continue;
        const ContactGeometry& g = c.geometry;
        const Vec3 v_wall =
            (w.motion.omega_rad_s * w.motion.axis).cross(g.point - w.motion.axis_point);
        if (windowReaches(g.overlap, (p.velocity - v_wall).dot(g.normal), dt)) expected = n;
      }
      ASSERT_GT(expected, 1000) << "the blade must reach the grain, and not at once";
      SerialExecutor ex;
      long found = -1;
      for (long n = 1; n <= expected + 10 && found < 0; ++n) {
        ASSERT_TRUE(world->step(ex, 1).ok());
        if (world->stats().wall_contacts > 0) found = n;
      }
      EXPECT_EQ(found, expected) << (kind == ShapeKind::kSphere ? "sphere" : "ellipsoid") << " at "
                                 << speed << " m/s";
      if (speed > 0.0) {
        EXPECT_GT(world->stats().rebuilds, 2u);
      }
    }
  }
}

// The lists are kept past the point where the two largest displacements
// sum to the skin while no unlisted pair touches (core/dem/neighbor/staleness.h):
// the spheres that moved more than half the skin are searched for a pair
// the rebuild did not list that touches now. Two grains flying at each
// other at 0.5 m/s, 4.6 mm apart, with a 3 mm skin: they touch when each
// has moved 2.3 mm, within the skin but past half of it. The rebuild must
// come at the very step testing every step finds the overlap (else a
// step's contact force is lost), and be the only one after the first
// (the sum of the two displacements passed the skin 160 steps before: the
// old test rebuilt there). "Touch" is the contact law's: within the gate's
// margin for the lists, the window reaching into overlap for the contact.
// Exact: the step number and the rebuild count.
TEST(Candidates, PairsUnlistedTillTheyTouchAreFoundAtTheStep) {
  SceneDef s = emptyScene(Vec3(0.0035, 0.0014, 0.0014), ShapeKind::kSphere);
  s.time_step_s = 1e-5;
  s.skin_m = 3e-3;
  const double radius = std::cbrt(s.semi_axes.prod());
  const double gap = 4.6e-3, speed = 0.5;
  ParticleState p;
  p.position = Vec3(-(radius + 0.5 * gap), 0.001, 0.002);
  p.velocity = Vec3(speed, 0.0, 0.0);
  ParticleState q = p;
  q.position = Vec3(radius + 0.5 * gap, 0.001, 0.002);
  q.velocity = Vec3(-speed, 0.0, 0.0);
  // Two more at rest far out on x, so the rebuild's grid has many cells
  // along x and the two flyers lie in different ones: the search has to
  // reach as far as the two displacements allow.
  ParticleState far_lo, far_hi;
  far_lo.position = Vec3(-0.05, 0.001, 0.002);
  far_hi.position = Vec3(0.05, 0.001, 0.002);
  s.particles = {p, q, far_lo, far_hi};
  auto world = World::create(s);
  ASSERT_TRUE(world.ok()) << world.error().message;
  const double dt = world->timeStep();
  // Testing at every step, on the engine's arithmetic (no force acts
  // before the contact: the drift x += v dt).
  long expected = -1, sum_past_skin = -1;
  Vec3 a = p.position, b = q.position;
  for (long n = 1; n <= 100000 && expected < 0; ++n) {
    a += p.velocity * dt;
    b += q.velocity * dt;
    if (sum_past_skin < 0 && (a - p.position).norm() + (b - q.position).norm() > s.skin_m)
      sum_past_skin = n;
    if (windowReaches(2.0 * radius - (b - a).norm(), 2.0 * speed, dt)) expected = n;
  }
  ASSERT_GT(sum_past_skin, 0);
  ASSERT_GT(expected, sum_past_skin + 10) << "the contact must come well after the old rebuild";
  SerialExecutor ex;
  long found = -1;
  for (long n = 1; n <= expected + 10 && found < 0; ++n) {
    ASSERT_TRUE(world->step(ex, 1).ok());
    if (world->stats().contacts > 0) found = n;
  }
  EXPECT_EQ(found, expected);
  EXPECT_EQ(world->stats().rebuilds, 2u);  // the first, and the one at the contact
}

// The same for a pair: a grain flying at 0.5 m/s at one at rest, 2.5 skins
// apart, touches it having moved 2.5 skins with no rebuild on the way (the
// search around the spheres that moved more than half the skin finds it):
// the rebuild at the step the pair comes within the gate's margin, the
// contact at the step its window reaches into overlap. Exact: the step
// numbers and the rebuilds (the old rule rebuilt when the grain passed the
// skin, 300 steps before the contact).
TEST(Candidates, PairsBeyondTheSkinAreFoundAtTheStep) {
  SceneDef s = emptyScene(Vec3(0.0035, 0.0014, 0.0014), ShapeKind::kSphere);
  s.time_step_s = 1e-5;
  s.skin_m = 1e-3;
  const double radius = std::cbrt(s.semi_axes.prod());
  const double gap = 2.5 * s.skin_m, speed = 0.5;
  ParticleState p;
  p.position = Vec3(-(2.0 * radius + gap), 0.001, 0.002);
  p.velocity = Vec3(speed, 0.0, 0.0);
  ParticleState q;
  q.position = Vec3(0.0, 0.001, 0.002);
  s.particles = {p, q};
  auto world = World::create(s);
  ASSERT_TRUE(world.ok()) << world.error().message;
  const double dt = world->timeStep();
  const double margin = gateMargin(dt);
  long expected = -1, past_skin = -1, within = -1;
  Vec3 a = p.position;
  for (long n = 1; n <= 100000 && expected < 0; ++n) {
    a += p.velocity * dt;
    if (past_skin < 0 && (a - p.position).norm() > s.skin_m) past_skin = n;
    const double delta = 2.0 * radius - (q.position - a).norm();
    if (within < 0 && delta > -margin) within = n;
    if (windowReaches(delta, speed, dt)) expected = n;
  }
  ASSERT_GT(past_skin, 0);
  ASSERT_GT(within, past_skin + 100) << "the contact must come well after the old rebuild";
  ASSERT_GT(expected, within);
  SerialExecutor ex;
  ASSERT_TRUE(world->step(ex, within - 1).ok());
  EXPECT_EQ(world->stats().rebuilds, 1u);  // the first only
  ASSERT_TRUE(world->step(ex, expected - within).ok());
  EXPECT_EQ(world->stats().contacts, 0u) << "touched early";
  EXPECT_EQ(world->stats().rebuilds, 2u);  // and the one within the margin
  ASSERT_TRUE(world->step(ex, 1).ok());
  EXPECT_EQ(world->stats().contacts, 1u) << "the contact was missed";
  EXPECT_EQ(world->stats().rebuilds, 2u);
}

// A grain may move past the skin without a rebuild (core/dem/neighbor/staleness.h),
// and so come near a wall that is not among its candidates: each step the
// spheres that moved past the skin are tested against the walls they do not
// list, and the first that may touch forces the rebuild. Here a grain falls
// at 0.5 m/s on a floor 2.5 skins below it (not a candidate at the first
// rebuild), upright (long axis along the fall) for the ellipsoid, whose
// candidates go by its bounding sphere. The contact must be found at the
// very step at which testing the floor at every step finds the window
// reaching into overlap, and the lists kept until the grain comes within
// the gate's margin (the old rule rebuilt when the grain passed the skin,
// 300 steps earlier). Exact: the step numbers and the rebuilds.
TEST(Candidates, WallsUnlistedTillTheyTouchAreFoundAtTheStep) {
  for (const ShapeKind kind : {ShapeKind::kSphere, ShapeKind::kEllipsoid}) {
    SceneDef s = emptyScene(Vec3(0.0035, 0.0014, 0.0014), kind);
    s.time_step_s = 1e-5;
    s.skin_m = 1e-3;
    s.walls.push_back(testing::floorAt(0.0));
    const bool ellipsoid = kind == ShapeKind::kEllipsoid;
    const double reach = ellipsoid ? s.semi_axes.maxCoeff() : std::cbrt(s.semi_axes.prod());
    const double gap = 2.5 * s.skin_m, speed = 0.5;
    ParticleState p;
    p.position = Vec3(0.001, reach + gap, 0.002);
    p.velocity = Vec3(0.0, -speed, 0.0);
    p.orientation = Quat(Eigen::AngleAxisd(0.5 * std::numbers::pi, Vec3::UnitZ()));
    s.particles = {p};
    auto world = World::create(s);
    ASSERT_TRUE(world.ok()) << world.error().message;
    const double dt = world->timeStep();
    // Testing at every step, on the engine's arithmetic (no force acts
    // before the contact: the drift x += v dt).
    const double margin = gateMargin(dt);
    long expected = -1, past_skin = -1, within = -1;
    Vec3 x = p.position;
    const WallFrame f = wallFrame(s.walls[0], 0.0);
    for (long n = 1; n <= 100000 && expected < 0; ++n) {
      x += p.velocity * dt;
      if (past_skin < 0 && (x - p.position).norm() > s.skin_m) past_skin = n;
      const WallContact c =
          ellipsoid
              ? ellipsoidWallContact(s.walls[0], f, makeEllipsoid(x, p.orientation, s.semi_axes),
                                     reach, margin)
              : sphereWallContact(s.walls[0], f, x, reach, margin);
      if (!c.valid) continue;
      if (within < 0 && c.geometry.overlap > -margin) within = n;
      if (windowReaches(c.geometry.overlap, speed, dt)) expected = n;
    }
    ASSERT_GT(past_skin, 0);
    ASSERT_GT(within, past_skin + 100) << "the contact must come well after the old rebuild";
    ASSERT_GT(expected, within);
    SerialExecutor ex;
    const std::string what = ellipsoid ? "ellipsoid" : "sphere";
    ASSERT_TRUE(world->step(ex, within - 1).ok());
    EXPECT_EQ(world->stats().rebuilds, 1u) << what;  // the first only
    ASSERT_TRUE(world->step(ex, expected - within).ok());
    EXPECT_EQ(world->stats().wall_contacts, 0u) << what << ": touched early";
    EXPECT_EQ(world->stats().rebuilds, 2u) << what;  // and the one within the margin
    ASSERT_TRUE(world->step(ex, 1).ok());
    EXPECT_EQ(world->stats().wall_contacts, 1u) << what << ": the contact was missed";
    EXPECT_EQ(world->stats().rebuilds, 2u) << what;
  }
}

}  // namespace
}  // namespace ustir::core
