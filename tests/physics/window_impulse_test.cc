// The normal contact's window impulse (contact/contact_law.h, HertzNormal)
// against what it is built to hold: the input restitution for normal
// impacts of every shape model at steps up to 0.4 T_R, no kinetic energy
// gained in elastic impacts (oblique ellipsoids included), and Hertz's
// static overlap for a grain at rest. Tolerances: docs/design.md,
// Tolerances.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include "core/dem/state/pair_params.h"
#include "tests/physics/restitution_grid.h"
#include "tests/physics/scene_helpers.h"

namespace ustir::core {
namespace {

using testing::emptyScene;
using testing::floorAt;
using testing::frictionless;
using testing::randomQuat;
using testing::restitutionGrid;
using testing::Worst;

// Restitution within 1% of e for e in [0.1, 0.9] at steps up to 0.4 T_R
// and speeds 0.1-5 m/s (docs/design.md, Tolerances), on a reduced grid:
// the corners of e, the steps and the speeds, two onset phases. The full
// grid is WindowImpulseSlow.RestitutionFullGrid.
TEST(WindowImpulse, RestitutionWithinOnePercentReducedGrid) {
  const Worst w = restitutionGrid({0.1, 0.5, 0.9}, {0.2, 0.4}, {0.1, 5.0}, 2);
  RecordProperty("worst", std::to_string(w.err));
  EXPECT_LT(w.err, 0.01) << w.where;
}

// Kinetic energy (translational and rotational) after an elastic,
// frictionless impact of two ellipsoids in random orientations, with a
// random offset of their paths (oblique, off-centre: the contact turns the
// grains), at 5 m/s and steps of 0.1-0.4 T_R: never more than before by
// more than 1e-4 of it (docs/design.md, Tolerances: the window impulse
// keeps the energy exactly along straight paths; the turning of a contact
// within a step, which the window does not follow, is what is left).
TEST(WindowImpulse, ElasticObliqueEllipsoidImpactsGainNoEnergy) {
  std::uint64_t rng = 20261220;
  const auto uniform = [&]() {
    rng = rng * 6364136223846793005ull + 1442695040888963407ull;
    return static_cast<double>(rng >> 11) * (1.0 / 9007199254740992.0);
  };
  const Vec3 axes(0.0035, 0.0014, 0.0014);
  const double v = 5.0;
  double worst_gain = -1.0, worst_loss = 0.0;
  int impacts = 0;
  constexpr int kImpacts = 1000;
  for (int k = 0; k < kImpacts; ++k) {
    SceneDef s = emptyScene(axes, ShapeKind::kEllipsoid);
    s.particle_particle = frictionless(1.0);
    s.rayleigh_fraction = 0.1 + 0.3 * uniform();
    ParticleState a, b;
    const double offset_y = (2.0 * uniform() - 1.0) * 2.0 * axes.y();
    const double offset_z = (2.0 * uniform() - 1.0) * 2.0 * axes.z();
    a.position = Vec3(-axes.x() - 1e-4, 0, 0);
    b.position = Vec3(axes.x() + 1e-4, offset_y, offset_z);
    a.velocity = Vec3(0.5 * v, 0, 0);
    b.velocity = Vec3(-0.5 * v, 0, 0);
    a.orientation = randomQuat(rng);
    b.orientation = randomQuat(rng);
    s.particles = {a, b};
    auto world = World::create(s);
    ASSERT_TRUE(world.ok()) << world.error().message;
    SerialExecutor ex;
    const double before = world->kineticEnergy();
    bool touched = false;
    const double far = 2.0 * axes.x() + 2e-4;
    for (long n = 0; n < 100'000; ++n) {
      ASSERT_TRUE(world->step(ex).ok());
      touched |= world->stats().contacts > 0;
      const Vec3 d = world->position(1) - world->position(0);
      const bool receding = d.dot(world->velocity(1) - world->velocity(0)) > 0.0;
      // Apart, receding and the bounding spheres apart: no more contact.
      if (world->stats().contacts == 0 && receding && d.norm() > far) break;
    }
    if (!touched) continue;
    ++impacts;
    const double change = world->kineticEnergy() / before - 1.0;
    worst_gain = std::max(worst_gain, change);
    worst_loss = std::min(worst_loss, change);
  }
  RecordProperty("worst_gain", std::to_string(worst_gain));
  RecordProperty("worst_loss", std::to_string(worst_loss));
  RecordProperty("impacts", std::to_string(impacts));
  EXPECT_GE(impacts, kImpacts / 2) << "most paths must meet";
  EXPECT_LE(worst_gain, 1e-4);
}

// A sphere placed touching the floor at rest under gravity settles at
// Hertz's static overlap (m g / k)^(2/3), k = (4/3) E* sqrt(R*): the
// stiffened potential of the window makes the window's fixed point exact
// to O(dt^4); 1e-4 of the overlap at 0.4 T_R (docs/design.md, Tolerances;
// the scheme's own residual is 2e-5 there).
TEST(WindowImpulse, RestingSphereSettlesAtTheStaticOverlap) {
  for (const double e : {0.1, 0.5, 0.9}) {
    const double r = std::cbrt(0.0035 * 0.0014 * 0.0014);
    SceneDef s = emptyScene(Vec3::Constant(r), ShapeKind::kSphere);
    s.gravity = Vec3(0, -9.81, 0);
    s.particle_wall = frictionless(e);
    s.rayleigh_fraction = 0.4;
    s.walls.push_back(floorAt(0.0));
    ParticleState p;
    p.position = Vec3(0, r, 0);
    s.particles = {p};
    auto world = World::create(s);
    ASSERT_TRUE(world.ok()) << world.error().message;
    SerialExecutor ex;
    // 0.1 s: the e = 0.9 grain's ringing has decayed below 1e-6 of the overlap.
    const auto steps = static_cast<std::int64_t>(0.1 / world->timeStep());
    ASSERT_TRUE(world->step(ex, steps).ok());
    const PairParams pw = makePairParams(s.particle_material, s.wall_material, frictionless(e));
    const double k = 4.0 / 3.0 * pw.E_star * std::sqrt(r);
    const double overlap_static = std::pow(world->particleMass() * 9.81 / k, 2.0 / 3.0);
    const double overlap = r - world->position(0).y();
    RecordProperty("rel_err_e" + std::to_string(e), std::to_string(overlap / overlap_static - 1));
    EXPECT_NEAR(overlap, overlap_static, 1e-4 * overlap_static) << "e=" << e;
    EXPECT_LT(world->velocity(0).norm(), 1e-6) << "e=" << e;
  }
}

}  // namespace
}  // namespace ustir::core
