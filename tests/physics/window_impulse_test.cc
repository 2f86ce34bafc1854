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
#include <numbers>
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

// Restitution within 1% of e for e = 0.1, 0.2, ..., 0.9, steps of 0.1, 0.2,
// 0.3 and 0.4 T_R, speeds 0.1, 1 and 5 m/s and four onset phases, for a
// sphere onto a floor, two spheres head-on, a 5-sphere clump and an
// ellipsoid onto a floor on their tips (docs/design.md, Tolerances):
// bench/restitution's grid (docs/restitution.md).
TEST(WindowImpulse, RestitutionWithinOnePercentUpToFourTenthsOfTheRayleighTime) {
  const Worst w = restitutionGrid({0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9},
                                  {0.1, 0.2, 0.3, 0.4}, {0.1, 1.0, 5.0}, 4);
  RecordProperty("worst", std::to_string(w.err));
  EXPECT_LT(w.err, 0.01) << w.where;
}

// The kinetic energy (translational and rotational) after elastic,
// frictionless impacts at 5 m/s, against before: the largest gain and the
// largest loss (relative) over `count` impacts, with steps of 0.1 T_R to
// `fraction` T_R drawn at random, and the count of those that touched.
struct EnergyRange {
  double gain = -1.0, loss = 0.0;
  int impacts = 0;
};
// Two grains of `kind` (`spheres` per clump) in random orientations, their
// paths offset at random (oblique, off-centre: the contact turns them); or,
// with a floor, one grain onto it, in a random orientation, along a random
// direction within 60 degrees of the normal.
EnergyRange elasticImpacts(ShapeKind kind, int spheres, bool floor, double fraction, int count,
                           std::uint64_t rng) {
  const auto uniform = [&]() {
    rng = rng * 6364136223846793005ull + 1442695040888963407ull;
    return static_cast<double>(rng >> 11) * (1.0 / 9007199254740992.0);
  };
  const Vec3 axes = kind == ShapeKind::kSphere ? Vec3::Constant(std::cbrt(0.0035 * 0.0014 * 0.0014))
                                               : Vec3(0.0035, 0.0014, 0.0014);
  const double v = 5.0, reach = axes.maxCoeff();
  EnergyRange out;
  for (int k = 0; k < count; ++k) {
    SceneDef s = emptyScene(axes, kind);
    s.shape.spheres = spheres;
    s.particle_particle = frictionless(1.0);
    s.particle_wall = frictionless(1.0);
    s.rayleigh_fraction = 0.1 + (fraction - 0.1) * uniform();
    if (floor) {
      s.walls.push_back(floorAt(0.0));
      const double tilt = std::acos(1.0 - 0.5 * uniform()),
                   turn = 2.0 * std::numbers::pi * uniform();
      ParticleState a;
      a.position = Vec3(0, reach + 1e-4, 0);
      a.velocity = -v * Vec3(std::sin(tilt) * std::cos(turn), std::cos(tilt),
                             std::sin(tilt) * std::sin(turn));
      a.orientation = randomQuat(rng);
      s.particles = {a};
    } else {
      ParticleState a, b;
      const double off_y = (2.0 * uniform() - 1.0) * 2.0 * axes.y();
      const double off_z = (2.0 * uniform() - 1.0) * 2.0 * axes.z();
      a.position = Vec3(-reach - 1e-4, 0, 0);
      b.position = Vec3(reach + 1e-4, off_y, off_z);
      a.velocity = Vec3(0.5 * v, 0, 0);
      b.velocity = Vec3(-0.5 * v, 0, 0);
      a.orientation = randomQuat(rng);
      b.orientation = randomQuat(rng);
      s.particles = {a, b};
    }
    auto world = World::create(s);
    EXPECT_TRUE(world.ok()) << world.error().message;
    if (!world.ok()) return out;
    SerialExecutor ex;
    const double before = world->kineticEnergy();
    bool touched = false;
    for (long n = 0; n < 100'000; ++n) {
      if (!world->step(ex).ok()) {
        ADD_FAILURE() << "impact " << k << " failed";
        return out;
      }
      const std::size_t contacts = world->stats().contacts + world->stats().wall_contacts;
      touched |= contacts > 0;
      // Apart, receding and out of reach: no more contact.
      bool over;
      if (floor) {
        over = world->velocity(0).y() > 0.0 && world->position(0).y() > reach + 1e-4;
      } else {
        const Vec3 d = world->position(1) - world->position(0);
        over =
            d.dot(world->velocity(1) - world->velocity(0)) > 0.0 && d.norm() > 2.0 * reach + 2e-4;
      }
      if (contacts == 0 && over) break;
    }
    if (!touched) continue;
    ++out.impacts;
    const double change = world->kineticEnergy() / before - 1.0;
    out.gain = std::max(out.gain, change);
    out.loss = std::min(out.loss, change);
  }
  return out;
}

// Elastic impacts never gain more than 1e-4 of the kinetic energy
// (docs/design.md, Tolerances): the window impulse keeps the energy of an
// impact exactly along straight paths, and to round-off in the two Newton
// steps (1e-9); what is left is the turning of the contact within a step,
// which the window follows to second order (its start at the midpoint of
// the last two overlaps), and the turning of the grains, which the
// contact's m* leaves out and its X terms take as dissipation
// (contact/contact_law.h): both take energy rather than give it. Over
// 1000 random oblique ellipsoid pairs no impact gains (3e-6 lost at
// least), and the largest loss is 3% (at 0.4 T_R).
TEST(WindowImpulse, ElasticObliqueEllipsoidImpactsGainNoEnergy) {
  const EnergyRange r = elasticImpacts(ShapeKind::kEllipsoid, 1, false, 0.4, 1000, 20261220);
  RecordProperty("worst_gain", std::to_string(r.gain));
  RecordProperty("worst_loss", std::to_string(r.loss));
  EXPECT_GE(r.impacts, 500) << "most paths must meet";
  EXPECT_LE(r.gain, 1e-4);
}

// The same onto a floor, and for oblique sphere pairs and clumps.
TEST(WindowImpulse, ElasticObliqueImpactsOfEveryModelGainNoEnergy) {
  struct Case {
    const char* name;
    ShapeKind kind;
    int spheres;
    bool floor;
    double fraction;
  };
  for (const Case& c :
       {Case{"ellipsoid onto a floor", ShapeKind::kEllipsoid, 1, true, 0.4},
        Case{"sphere pair", ShapeKind::kSphere, 1, false, 0.4},
        Case{"sphere onto a floor", ShapeKind::kSphere, 1, true, 0.4},
        Case{"multisphere:5 pair", ShapeKind::kMultisphere, 5, false, 0.4},
        Case{"multisphere:5 onto a floor", ShapeKind::kMultisphere, 5, true, 0.4}}) {
    const EnergyRange r = elasticImpacts(c.kind, c.spheres, c.floor, c.fraction, 300, 7);
    RecordProperty(std::string(c.name) + " worst_gain", std::to_string(r.gain));
    RecordProperty(std::string(c.name) + " worst_loss", std::to_string(r.loss));
    EXPECT_GE(r.impacts, 150) << c.name << ": most paths must meet";
    EXPECT_LE(r.gain, 1e-4) << c.name;
  }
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
