// The reference U-tank as walls (docs/design.md, Tank and trough): a sphere
// of radius r placed a known overlap delta = 1e-4 m into each wall at a
// known spot touches that wall with that overlap (exact geometry: plane,
// circle and blade-tip distances, to 1e-12 m) and not where the wall is
// bounded off.
#include "core/study/tank.h"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "core/dem/geometry/walls.h"

namespace ustir::core {
namespace {

constexpr double kR = 0.033, kH = 0.115, kB = 0.082;
constexpr double kr = 0.0014;       // sphere radius (m)
constexpr double kDelta = 1e-4;     // intended overlap (m)
constexpr double kGeomTol = 1e-12;  // m, round-off of the distance formulas

class TankWalls : public ::testing::Test {
 protected:
  void SetUp() override {
    tank_.lid = true;
    ix_ = tankWallIndex(tank_);
    walls_ = buildTankWalls(tank_, shaftOmegaRadS(30.0), kH - kR);
  }
  WallContact touch(int wall, const Vec3& c, double phi = 0.0) const {
    const WallDef& w = walls_[static_cast<std::size_t>(wall)];
    return sphereWallContact(w, wallFrame(w, phi), c, kr);
  }
  void expectTouch(int wall, const Vec3& c, double phi = 0.0) const {
    const WallContact k = touch(wall, c, phi);
    EXPECT_TRUE(k.valid) << walls_[static_cast<std::size_t>(wall)].name;
    EXPECT_NEAR(k.geometry.overlap, kDelta, kGeomTol)
        << walls_[static_cast<std::size_t>(wall)].name;
  }
  bool touches(int wall, const Vec3& c, double phi = 0.0) const {
    const WallContact k = touch(wall, c, phi);
    return k.valid && k.geometry.overlap > 0.0;
  }
  TankGeometry tank_;
  TankWallIndex ix_;
  std::vector<WallDef> walls_;
};

TEST_F(TankWalls, IndicesAndCount) {
  EXPECT_EQ(static_cast<int>(walls_.size()), ix_.wall_count);
  EXPECT_EQ(walls_[static_cast<std::size_t>(ix_.trough)].name, "trough");
  EXPECT_EQ(walls_[static_cast<std::size_t>(ix_.lid)].name, "lid");
  EXPECT_EQ(walls_[static_cast<std::size_t>(ix_.shaft)].name, "shaft");
  EXPECT_EQ(ix_.blade_count, 8);
  EXPECT_EQ(walls_[static_cast<std::size_t>(ix_.first_blade + 7)].name, "blade_7");
  // omega = rpm 2 pi / 60 on the shaft and every blade, nothing else moves.
  for (int w = 0; w < ix_.wall_count; ++w) {
    const bool turns = w >= ix_.shaft;
    EXPECT_DOUBLE_EQ(walls_[static_cast<std::size_t>(w)].motion.omega_rad_s,
                     turns ? std::numbers::pi : 0.0);
  }
}

TEST_F(TankWalls, TroughBottomOnlyBelowTheAxis) {
  expectTouch(ix_.trough, Vec3(0.0, -kR + kr - kDelta, 0.5 * kB));
  // 45 degrees down-left on the circle.
  const double d = kR - kr + kDelta;
  expectTouch(ix_.trough, Vec3(-d * std::sqrt(0.5), -d * std::sqrt(0.5), 0.01));
  // Upper half (keep_dir = -y): the flat walls take over there.
  EXPECT_FALSE(touches(ix_.trough, Vec3(0.0, kR - kr + kDelta, 0.5 * kB)));
}

TEST_F(TankWalls, FlatSideWallsFromZeroToTheTop) {
  expectTouch(ix_.side_pos_x, Vec3(kR - kr + kDelta, 0.04, 0.02));
  expectTouch(ix_.side_neg_x, Vec3(-kR + kr - kDelta, 0.001, 0.07));
  // Above the top y = H - R = 0.082 m (open tank) the side wall is not there.
  EXPECT_FALSE(touches(ix_.side_pos_x, Vec3(kR - kr + kDelta, kH - kR + 0.005, 0.02)));
  // Nor below y = 0 (the trough is).
  EXPECT_FALSE(touches(ix_.side_neg_x, Vec3(-kR + kr - kDelta, -0.01, 0.02)));
}

TEST_F(TankWalls, EndPlatesAndLid) {
  expectTouch(ix_.end_z0, Vec3(0.01, -0.02, kr - kDelta));
  expectTouch(ix_.end_zb, Vec3(-0.01, 0.03, kB - kr + kDelta));
  expectTouch(ix_.lid, Vec3(0.0, kH - kR - kr + kDelta, 0.03));
  EXPECT_FALSE(touches(ix_.end_zb, Vec3(0.0, 0.0, 0.5 * kB)));
}

TEST_F(TankWalls, ShaftIsAConvexCylinderOnTheAxis) {
  const double rs = tank_.shaft_radius_m;
  expectTouch(ix_.shaft, Vec3(rs + kr - kDelta, 0.0, 0.041));
  expectTouch(ix_.shaft, Vec3(0.0, -(rs + kr - kDelta), 0.011));
  EXPECT_FALSE(touches(ix_.shaft, Vec3(rs + kr + kDelta, 0.0, 0.041)));
}

TEST_F(TankWalls, BladesStaggeredUpAndDown) {
  // The blade tip (the end of its rounded edge) is at blade_reach_m from
  // the axis (docs/design.md, Shaft and blades: 30 mm, 3 mm clearance); a sphere just beyond it
  // touches, one just short of touching it does not.
  const double tip = tank_.blade_reach_m + kr - kDelta;
  for (int k = 0; k < 8; ++k) {
    const int w = ix_.first_blade + k;
    const double z = tank_.blade_first_z_m + k * tank_.blade_pitch_m;
    const double up = (k % 2 == 0) ? 1.0 : -1.0;  // even k point +y, odd k -y at rest
    expectTouch(w, Vec3(0.0, up * tip, z));
    EXPECT_FALSE(touches(w, Vec3(0.0, up * (tip + 2.0 * kDelta), z))) << "blade " << k;
    EXPECT_FALSE(touches(w, Vec3(0.0, -up * tip, z))) << "blade " << k;
    // Outside its 10 mm width along z: no contact.
    EXPECT_FALSE(touches(w, Vec3(0.0, up * tip, z + 0.5 * tank_.blade_width_m + 2.0 * kr)));
  }
}

// The reference stagger (180 deg) places the blades at exactly the rest
// angles pi/2 and 3 pi/2 (the literals the walls were built from before the
// stagger could be set: the reference tank's walls, and so its runs, do not
// depend on it), and any other stagger turns blade k by k x stagger.
TEST(TankBlades, StaggerTurnsEachBladeFromTheLast) {
  TankGeometry t;
  for (int k = 0; k < 8; ++k)
    EXPECT_EQ(bladeRestAngleRad(t, k), k % 2 == 0 ? 0.5 * std::numbers::pi : 1.5 * std::numbers::pi)
        << "blade " << k;
  t.blade_stagger_deg = 90.0;
  // k x 90 deg from +y: +y, -x, -y, +x, +y, ... (to the last bits of the angle).
  for (int k = 0; k < 8; ++k) {
    const double a = bladeRestAngleRad(t, k);
    const double expect = 0.5 * std::numbers::pi + (k % 4) * 0.5 * std::numbers::pi;
    EXPECT_NEAR(a, k % 4 == 0 ? 0.5 * std::numbers::pi : expect, 1e-15) << "blade " << k;
  }
  t.blade_stagger_deg = 45.0;
  EXPECT_NEAR(bladeRestAngleRad(t, 3), 0.5 * std::numbers::pi + 0.75 * std::numbers::pi, 1e-15);
}

// A 90 degree stagger by contact: blade k points along +y, -x, -y, +x for k
// mod 4 = 0, 1, 2, 3, and a sphere beyond its tip there touches it, one
// where the 180 degree tank's blade would point does not.
TEST(TankBlades, NinetyDegreeStaggerBySpheres) {
  TankGeometry t;
  t.blade_stagger_deg = 90.0;
  const TankWallIndex ix = tankWallIndex(t);
  const std::vector<WallDef> walls = buildTankWalls(t, shaftOmegaRadS(30.0), kH - kR);
  const double tip = t.blade_reach_m + kr - kDelta;
  const Vec3 dir[4] = {Vec3(0, 1, 0), Vec3(-1, 0, 0), Vec3(0, -1, 0), Vec3(1, 0, 0)};
  for (int k = 0; k < 8; ++k) {
    const WallDef& w = walls[static_cast<std::size_t>(ix.first_blade + k)];
    const WallFrame frame = wallFrame(w, 0.0);
    const double z = t.blade_first_z_m + k * t.blade_pitch_m;
    const Vec3 at = tip * dir[k % 4] + Vec3(0, 0, z);
    const WallContact hit = sphereWallContact(w, frame, at, kr);
    EXPECT_TRUE(hit.valid && hit.geometry.overlap > 0.0) << "blade " << k;
    EXPECT_NEAR(hit.geometry.overlap, kDelta, kGeomTol) << "blade " << k;
    const Vec3 opposite = -tip * dir[k % 4] + Vec3(0, 0, z);
    const WallContact miss = sphereWallContact(w, frame, opposite, kr);
    EXPECT_FALSE(miss.valid && miss.geometry.overlap > 0.0) << "blade " << k;
  }
}

TEST_F(TankWalls, BladeTurnsCounterClockwise) {
  // After a quarter turn (phi = pi/2, counter-clockwise seen from +z) blade
  // 0, up at rest, points along -x.
  const double tip = tank_.blade_reach_m + kr - kDelta;
  const int w = ix_.first_blade;
  expectTouch(w, Vec3(-tip, 0.0, tank_.blade_first_z_m), 0.5 * std::numbers::pi);
  EXPECT_FALSE(touches(w, Vec3(0.0, tip, tank_.blade_first_z_m), 0.5 * std::numbers::pi));
}

TEST(TankScene, StirDomainAroundTheTank) {
  const MixingSpec spec;
  const SceneDef s = stirScene(spec);
  EXPECT_DOUBLE_EQ(s.domain_min.x(), -kR - 0.01);
  EXPECT_DOUBLE_EQ(s.domain_max.x(), kR + 0.01);
  EXPECT_DOUBLE_EQ(s.domain_min.y(), -kR - 0.01);
  EXPECT_DOUBLE_EQ(s.domain_max.y(), kH - kR + 0.1);
  EXPECT_DOUBLE_EQ(s.domain_min.z(), -0.01);
  EXPECT_DOUBLE_EQ(s.domain_max.z(), kB + 0.01);
  EXPECT_TRUE(validate(s).ok());
  // Tank volume below the top, B (pi R^2 / 2 + 2 R (H - R)).
  EXPECT_NEAR(tankVolume(spec.tank), kB * (0.5 * std::numbers::pi * kR * kR + 2.0 * kR * (kH - kR)),
              1e-15);
}

}  // namespace
}  // namespace ustir::core
