// The wall candidate search at a neighbour rebuild (engine.cc) skips walls
// by their z range (walls.h, wallZRange) so a long tank's far blades cost
// nothing. That must not change what it finds: the candidate list has to
// hold every (particle, wall) pair whose wallDistanceBound is below the
// particle's bounding radius + skin, exactly as testing every wall would.
// Here 40 blades along a 0.4 m shaft, z-facing end plates, a side plate and
// a trough, with about 4000 grains on a jittered lattice, counted against
// brute force. Exact: counts of pairs.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>

#include "core/dem/walls.h"
#include "tests/physics/scene_helpers.h"

namespace ustir::core {
namespace {

using testing::emptyScene;
using testing::planeWall;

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
    std::size_t brute = 0;
    for (const ParticleState& p : s.particles)
      for (const WallDef& w : s.walls)
        if (wallDistanceBound(w, p.position) < radius + s.skin_m) ++brute;
    auto world = World::create(s);
    ASSERT_TRUE(world.ok()) << world.error().message;
    ThreadPoolExecutor ex(1);
    ASSERT_TRUE(world->step(ex, 0).ok());  // primes: builds the lists, moves nothing
    EXPECT_GT(s.particles.size(), 2000u);
    EXPECT_GT(brute, s.particles.size());  // the scene has candidates to find
    EXPECT_EQ(world->stats().wall_candidates, brute)
        << (kind == ShapeKind::kSphere ? "sphere" : "ellipsoid");
  }
}

}  // namespace
}  // namespace ustir::core
