// Hard cases: tip-to-tip grain impacts, first contact at high speed, the
// ellipsoid model with equal axes against the sphere model, and a grain
// pinched between a blade tip and the trough wall (docs/design.md, Hard
// cases).
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "tests/physics/scene_helpers.h"

namespace ustir::core {
namespace {

using testing::boxWalls;
using testing::emptyScene;
using testing::randomQuat;

const Vec3 kGrain(0.0035, 0.0014, 0.0014);

struct PairRun {
  double ke_before = 0, ke_after = 0, peak_ratio = 0;  // peak overlap / tip radius
  bool ok = true;
  std::string error;
};

// Two grains end to end (long axes along x, slightly tilted by `tilt`)
// approaching at relative speed v.
PairRun tipToTip(double v, double e, double mu, double tilt, double rayleigh_fraction) {
  SceneDef s = emptyScene(kGrain, ShapeKind::kEllipsoid);
  s.particle_particle = ContactParams{e, mu, mu > 0 ? 0.01 : 0.0};
  s.rayleigh_fraction = rayleigh_fraction;
  ParticleState a, b;
  a.position = Vec3(-3.52e-3, 0, 0);
  b.position = Vec3(3.52e-3, 0.1e-3, 0);
  a.orientation = Quat(Eigen::AngleAxisd(tilt, Vec3::UnitZ()));
  b.orientation = Quat(Eigen::AngleAxisd(-tilt, Vec3::UnitY()));
  a.velocity = Vec3(0.5 * v, 0, 0);
  b.velocity = Vec3(-0.5 * v, 0, 0);
  s.particles = {a, b};
  auto world = World::create(s);
  EXPECT_TRUE(world.ok());
  PairRun out;
  out.ke_before = world->kineticEnergy();
  SerialExecutor ex;
  const double tip_radius = kGrain.y() * kGrain.z() / kGrain.x();  // b^2 / a = 0.56 mm
  bool touched = false;
  for (int n = 0; n < 200000; ++n) {
    Status st = world->step(ex);
    if (!st.ok()) {
      out.ok = false;
      out.error = st.error().message;
      break;
    }
    const WorldStats stats = world->stats();
    out.peak_ratio =
        std::max(out.peak_ratio, stats.max_overlap_ratio * kGrain.minCoeff() / tip_radius);
    if (stats.contacts > 0) touched = true;
    if (touched && stats.contacts == 0 && n > 10) break;
  }
  EXPECT_TRUE(touched);
  out.ke_after = world->kineticEnergy();
  return out;
}

// 3 m/s tip to tip: the peak overlap is a large fraction of the 0.56 mm tip
// radius of curvature; the solve must hold, a frictionless elastic impact
// (e = 1) must give back the energy to 1% and never more, and with the
// paper's e = 0.6 and friction the grains must lose energy yet rebound.
TEST(HardCases, TipToTipImpactAtThreeMetresPerSecond) {
  for (double tilt : {0.0, 0.05, 0.3}) {
    const PairRun elastic = tipToTip(3.0, 1.0, 0.0, tilt, 0.1);
    ASSERT_TRUE(elastic.ok) << elastic.error;
    EXPECT_GT(elastic.peak_ratio, 0.1) << "tilt " << tilt;  // a deep tip contact
    EXPECT_LE(elastic.ke_after, elastic.ke_before * (1.0 + 1e-3)) << "tilt " << tilt;
    EXPECT_GE(elastic.ke_after, 0.99 * elastic.ke_before) << "tilt " << tilt;
    const PairRun damped = tipToTip(3.0, 0.6, 0.43, tilt, 0.1);
    ASSERT_TRUE(damped.ok) << damped.error;
    EXPECT_LT(damped.ke_after, damped.ke_before) << "tilt " << tilt;
    EXPECT_GT(damped.ke_after, 0.1 * damped.ke_before) << "tilt " << tilt;  // a real rebound
    RecordProperty("peak_over_tip_radius_tilt" + ::testing::PrintToString(tilt),
                   ::testing::PrintToString(elastic.peak_ratio));
  }
}

// First contact found already deep: 6 m/s (the pinch launch speed) at the
// coarsest step we allow for studies, 0.4 T_R, so the first overlap seen is
// a sizeable fraction of the approach per step. The cold solve must hold
// and the rebound must not gain energy.
TEST(HardCases, FirstContactAtHighSpeedFromColdStart) {
  std::uint64_t seed = 99;
  for (int k = 0; k < 20; ++k) {
    SceneDef s = emptyScene(kGrain, ShapeKind::kEllipsoid);
    s.rayleigh_fraction = 0.4;
    ParticleState a, b;
    a.orientation = randomQuat(seed);
    b.orientation = randomQuat(seed);
    a.position = Vec3(-4.0e-3, 0, 0);
    b.position = Vec3(4.0e-3, 0.5e-3, 0);
    a.velocity = Vec3(3.0, 0, 0);
    b.velocity = Vec3(-3.0, 0, 0);
    s.particles = {a, b};
    auto world = World::create(s);
    ASSERT_TRUE(world.ok());
    const double ke0 = world->kineticEnergy();
    SerialExecutor ex;
    double first_overlap = 0.0;  // of the minor semi-axis, the step contact is first seen
    for (int n = 0; n < 2000; ++n) {
      const Status st = world->step(ex);
      ASSERT_TRUE(st.ok()) << st.error().message;
      if (first_overlap == 0.0) first_overlap = world->stats().max_overlap_ratio;
    }
    // 6 m/s x 0.4 T_R = 0.13 mm per step: first seen already deep.
    EXPECT_GT(first_overlap, 0.0) << "orientation " << k << ": they never touched";
    EXPECT_LE(world->kineticEnergy(), ke0 * (1 + 1e-9)) << "orientation " << k;
  }
}

// A structural test (docs/design.md, Verification): the ellipsoid model
// with equal semi-axes is a sphere, so a small scene (walls, friction,
// rolling friction) must follow the sphere model's trajectory; the solves
// converge to 1e-12 of the size, so positions agree to 1e-9 m after 3000
// steps.
TEST(HardCases, EllipsoidWithEqualAxesReproducesSphereModel) {
  auto build = [](ShapeKind kind) {
    SceneDef s = emptyScene(Vec3::Constant(0.002), kind);
    s.gravity = Vec3(0, -9.81, 0);
    s.walls = boxWalls(Vec3(-0.01, 0, -0.01), Vec3(0.01, 0.05, 0.01));
    for (int i = 0; i < 12; ++i) {
      ParticleState p;
      p.position = Vec3(-0.006 + 0.0045 * (i % 3), 0.003 + 0.0045 * (i / 6),
                        -0.004 + 0.0045 * ((i / 3) % 2));
      p.velocity = Vec3(0.2 * std::sin(i), -0.1, 0.2 * std::cos(i));
      p.angular_velocity = Vec3(5.0 * i, -3.0, 1.0);
      s.particles.push_back(p);
    }
    return s;
  };
  auto sph = World::create(build(ShapeKind::kSphere));
  auto ell = World::create(build(ShapeKind::kEllipsoid));
  ASSERT_TRUE(sph.ok() && ell.ok());
  SerialExecutor ex;
  ASSERT_TRUE(sph->step(ex, 3000).ok());
  ASSERT_TRUE(ell->step(ex, 3000).ok());
  EXPECT_GT(sph->stats().contacts + sph->stats().wall_contacts, 0u);
  for (int i = 0; i < 12; ++i) {
    EXPECT_LT((sph->position(i) - ell->position(i)).norm(), 1e-9) << "particle " << i;
    EXPECT_LT((sph->angularVelocity(i) - ell->angularVelocity(i)).norm(), 1e-6) << "particle " << i;
  }
}

// A grain in the gap between a blade tip and the trough wall (R = 33 mm),
// the blade at 30 rpm. The blade's core arc reaches 30 mm, so its rounded
// tip (radius 0.75 mm) ends at 30.75 mm: a 2.25 mm gap, narrower than the
// reference tank's 3 mm (docs/design.md, Shaft and blades) and than the
// grain's 2.8 mm diameter. Whatever the grain's orientation, the run either
// carries it through with a physical state (finite, slower than the 6 m/s
// of the launches in docs/design.md, Hard cases, still inside the trough)
// or stops with the health error naming the particle; it never explodes.
TEST(HardCases, GrainPinchedBetweenBladeTipAndTroughWall) {
  const double omega = 30.0 * 2 * std::numbers::pi / 60.0;
  for (int orient = 0; orient < 3; ++orient) {
    SceneDef s;
    s.shape.kind = ShapeKind::kEllipsoid;
    s.rayleigh_fraction = 0.2;
    s.domain_min = Vec3(-0.05, -0.05, -0.02);
    s.domain_max = Vec3(0.05, 0.05, 0.02);
    WallDef trough;
    trough.name = "trough";
    CylinderWall cyl;
    cyl.radius = 0.033;
    cyl.concave = true;
    trough.shape = cyl;
    s.walls.push_back(trough);
    WallDef shaft;
    shaft.name = "shaft";
    CylinderWall sh;
    sh.radius = 0.005;
    sh.concave = false;
    shaft.shape = sh;
    shaft.motion.omega_rad_s = omega;
    s.walls.push_back(shaft);
    WallDef blade;
    blade.name = "blade";
    BladeWall b;
    b.angle0_rad = -std::numbers::pi / 2;  // pointing down, sweeping towards +x
    b.z_center = 0.0;
    blade.shape = b;
    blade.motion.omega_rad_s = omega;
    s.walls.push_back(blade);
    s.walls.push_back(testing::planeWall("end-lo", Vec3(0, 0, -0.006), Vec3::UnitZ()));
    s.walls.push_back(testing::planeWall("end-hi", Vec3(0, 0, 0.006), -Vec3::UnitZ()));
    ParticleState p;
    // Ahead of the tip (counter-clockwise), its outer side 0.1 mm off the
    // wall, so its inner side sits in the tip's path (r > 30 mm).
    const double ang = -std::numbers::pi / 2 + 0.12;
    const Vec3 radial(std::cos(ang), std::sin(ang), 0.0);
    if (orient == 0)
      p.orientation = Quat(Eigen::AngleAxisd(std::numbers::pi / 2, Vec3::UnitY()));  // along z
    if (orient == 1)
      p.orientation =
          Quat(Eigen::AngleAxisd(ang + std::numbers::pi / 2, Vec3::UnitZ()));  // tangential
    if (orient == 2)
      p.orientation = Quat(
          Eigen::AngleAxisd(ang + std::numbers::pi / 2 - 0.5, Vec3::UnitZ()));  // tilted 29 deg
    const Mat3 Rm = p.orientation.toRotationMatrix();
    const double reach =
        std::sqrt(radial.dot(Rm * kGrain.cwiseAbs2().asDiagonal() * Rm.transpose() * radial));
    p.position = (0.0329 - reach) * radial;
    s.particles = {p};
    auto world = World::create(s);
    ASSERT_TRUE(world.ok()) << world.error().message;
    SerialExecutor ex;
    const auto steps = static_cast<std::int64_t>(0.4 / world->timeStep());  // 0.2 rev
    Status st = okStatus();
    std::size_t most_walls = 0;
    for (std::int64_t done = 0; done < steps && st.ok(); ++done) {
      st = world->step(ex, 1);
      most_walls = std::max(most_walls, world->stats().wall_contacts);
    }
    if (st.ok()) {
      const Vec3 x = world->position(0);
      EXPECT_TRUE(x.allFinite());
      EXPECT_LT(world->velocity(0).norm(), 6.0) << "orientation " << orient;
      EXPECT_LT(std::hypot(x.x(), x.y()), 0.033) << "orientation " << orient;
      EXPECT_EQ(world->lostCount(), 0);
      EXPECT_GE(most_walls, 2u) << "orientation " << orient << " at " << x.transpose() * 1e3
                                << ": the blade never reached the grain, the test proves nothing";
    } else {
      EXPECT_EQ(st.error().kind, Error::Kind::kPhysics);
      EXPECT_NE(st.error().message.find("particle 0"), std::string::npos) << st.error().message;
      EXPECT_NE(st.error().message.find("step "), std::string::npos) << st.error().message;
    }
    RecordProperty("pinch_orientation" + std::to_string(orient),
                   st.ok() ? "passed through" : st.error().message);
  }
}

}  // namespace
}  // namespace ustir::core
