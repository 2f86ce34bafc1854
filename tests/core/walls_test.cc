// Wall contact kernels (core/dem/geometry/walls.h) against closed forms for spheres
// and against dense surface sampling for ellipsoids: the penetration of a
// convex particle into a wall whose core surface it does not cross is
// max over surface points p of (t/2 - dist(p, core)) (t/2 = 0 for a bare
// surface). Tolerance: 1% of the overlap (docs/design.md, Tolerances).
#include "core/dem/geometry/walls.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <random>

namespace ustir::core {
namespace {

const Vec3 kGrain(3.5e-3, 1.4e-3, 1.4e-3);

WallDef wallOf(std::variant<PlaneWall, CylinderWall, BladeWall> shape, double omega = 0) {
  WallDef w;
  w.name = "w";
  w.shape = shape;
  w.motion.omega_rad_s = omega;
  return w;
}

// Surface points of an ellipsoid, dense in its parametric angles.
std::vector<Vec3> surface(const Vec3& c, const Quat& q, const Vec3& ax, int n = 400) {
  std::vector<Vec3> pts;
  const Mat3 R = q.toRotationMatrix();
  for (int i = 0; i <= n; ++i) {
    const double th = std::numbers::pi * i / n;
    for (int j = 0; j < 2 * n; ++j) {
      const double ph = std::numbers::pi * j / n;
      pts.push_back(c + R * Vec3(ax.x() * std::sin(th) * std::cos(ph),
                                 ax.y() * std::sin(th) * std::sin(ph), ax.z() * std::cos(th)));
    }
  }
  return pts;
}

TEST(Walls, SpherePlaneAndCylindersClosedForm) {
  const WallFrame still;
  PlaneWall floor;
  const WallContact a = sphereWallContact(wallOf(floor), still, Vec3(0.1, 0.9e-3, 0), 1e-3);
  ASSERT_TRUE(a.valid);
  EXPECT_NEAR(a.geometry.overlap, 0.1e-3, 1e-15);
  EXPECT_LT((a.geometry.normal - Vec3(0, -1, 0)).norm(), 1e-15);
  EXPECT_NEAR(a.geometry.point.y(), -0.05e-3, 1e-15);  // midway between the surfaces
  // One-sided: a grain whose centre is behind the plate does not touch it
  // (it is outside the tank; it falls on and is counted lost).
  const WallContact behind = sphereWallContact(wallOf(floor), still, Vec3(0, -0.5e-3, 0), 1e-3);
  EXPECT_FALSE(behind.valid && behind.geometry.overlap > 0);
  const EllipsoidShape Eb = makeEllipsoid(Vec3(0, -0.5e-3, 0), Quat::Identity(), kGrain);
  const WallContact eb = ellipsoidWallContact(wallOf(floor), still, Eb, kGrain.x());
  EXPECT_FALSE(eb.valid && eb.geometry.overlap > 0);

  CylinderWall trough;
  trough.radius = 0.033;
  trough.keep_dir = Vec3(0, -1, 0);
  const Vec3 c(0.0, -0.0325, 0.01);
  const WallContact b = sphereWallContact(wallOf(trough), still, c, 1e-3);
  ASSERT_TRUE(b.valid);
  EXPECT_NEAR(b.geometry.overlap, 0.0325 + 1e-3 - 0.033, 1e-15);
  // Upper half is not the trough: the same sphere mirrored is not in contact.
  EXPECT_FALSE(sphereWallContact(wallOf(trough), still, Vec3(0, 0.0325, 0.01), 1e-3).valid);
  // R* of a sphere (r) in a concave cylinder (Rc): 1/sqrt((1/r - 1/Rc)(1/r)).
  EXPECT_NEAR(b.geometry.R_eff, 1.0 / std::sqrt((1e3 - 1 / 0.033) * 1e3), 1e-12);

  CylinderWall shaft;
  shaft.radius = 0.005;
  shaft.concave = false;
  const WallContact s = sphereWallContact(wallOf(shaft), still, Vec3(0.0055, 0, 0), 1e-3);
  ASSERT_TRUE(s.valid);
  EXPECT_NEAR(s.geometry.overlap, 0.005 + 1e-3 - 0.0055, 1e-15);
  EXPECT_LT((s.geometry.normal - Vec3(-1, 0, 0)).norm(), 1e-15);
}

TEST(Walls, EllipsoidAgainstPlaneAndCylindersMatchesSurfaceSampling) {
  std::mt19937_64 rng(1);
  std::normal_distribution<double> g;
  const WallFrame still;
  for (int k = 0; k < 12; ++k) {
    const Quat q = Quat(g(rng), g(rng), g(rng), g(rng)).normalized();
    const Mat3 R = q.toRotationMatrix();
    const Mat3 M = R * kGrain.cwiseAbs2().asDiagonal() * R.transpose();
    const EllipsoidShape E0 = makeEllipsoid(Vec3::Zero(), q, kGrain);
    // Plane y = 0: centre at reach - 0.2 mm.
    {
      const double reach = std::sqrt(M(1, 1));
      const Vec3 c(0, reach - 0.2e-3, 0);
      const EllipsoidShape E = makeEllipsoid(c, q, kGrain);
      const WallContact wc = ellipsoidWallContact(wallOf(PlaneWall{}), still, E, kGrain.x());
      double ref = -1;
      for (const Vec3& p : surface(c, q, kGrain)) ref = std::max(ref, -p.y());
      EXPECT_NEAR(wc.geometry.overlap, ref, 0.01 * ref);
      EXPECT_NEAR(wc.geometry.overlap, 0.2e-3, 1e-15);  // closed form
    }
    // Concave trough R = 33 mm and convex shaft r = 5 mm.
    for (bool concave : {true, false}) {
      CylinderWall cyl;
      cyl.radius = concave ? 0.033 : 0.005;
      cyl.concave = concave;
      const double ang = 2 * std::numbers::pi * k / 12.0;
      const Vec3 u(std::cos(ang), std::sin(ang), 0);
      auto sampled = [&](const Vec3& c, int n) {
        double d = -1;
        for (const Vec3& p : surface(c, q, kGrain, n)) {
          const double r = std::hypot(p.x(), p.y());
          d = std::max(d, concave ? r - cyl.radius : cyl.radius - r);
        }
        return d;
      };
      // Place the centre along u so the sampled surface crosses the wall by
      // 0.15 mm (bisection on the centre's radius).
      const double h = std::sqrt(u.dot(M * u));
      double lo = concave ? cyl.radius - h - 1e-3 : cyl.radius + h + 1e-3;
      double hi = concave ? cyl.radius - h + 1e-3 : cyl.radius - 0.5 * h;
      for (int it = 0; it < 40; ++it) {
        const double mid = 0.5 * (lo + hi);
        (sampled(mid * u, 60) < 0.15e-3 ? lo : hi) = mid;
      }
      const Vec3 c = 0.5 * (lo + hi) * u;
      const double ref = sampled(c, 400);
      const EllipsoidShape E{c, E0.M, E0.abc};
      const WallContact wc = ellipsoidWallContact(wallOf(cyl), still, E, kGrain.x());
      ASSERT_TRUE(wc.valid);
      EXPECT_NEAR(wc.geometry.overlap, ref, 0.01 * ref) << (concave ? "trough" : "shaft") << k;
    }
  }
}

// The point of the blade's core patch (arc swept over the width) nearest
// to p, both blade-local (m).
Vec3 bladeCorePoint(const BladeWall& b, const Vec3& p) {
  const double h = std::sqrt(b.arc_radius * b.arc_radius - 0.25 * b.reach * b.reach);
  const double phi_root = std::atan2(-h, -0.5 * b.reach), phi_tip = std::atan2(-h, 0.5 * b.reach);
  double phi = std::atan2(p.y() - h, p.x() - 0.5 * b.reach);
  phi = std::clamp(phi, phi_root, phi_tip);
  const Vec3 q(0.5 * b.reach + b.arc_radius * std::cos(phi), h + b.arc_radius * std::sin(phi),
               std::clamp(p.z(), b.z_center - 0.5 * b.width, b.z_center + 0.5 * b.width));
  return q;
}

// Distance (m) from point p (blade-local) to the blade's core patch.
double bladeCoreDistance(const BladeWall& b, const Vec3& p) {
  return (p - bladeCorePoint(b, p)).norm();
}

// The blade: its face on both sides, its tip edge and its z edges, for a
// sphere (closed form) and the grain (surface sampling), turned to a shaft
// angle. The blade at rest points along +x; turned by phi it points at phi.
TEST(Walls, BladeFaceTipAndEdgesMatchSampling) {
  // docs/design.md, Shaft and blades: reach 30, arc radius 62, width 10,
  // thickness 1.5 mm.
  BladeWall b;
  b.z_center = 0.02;
  const double phi = 0.7;
  const WallDef wall = wallOf(b, 1.0);
  const WallFrame frame = wallFrame(wall, phi);
  const Mat3 Rz = Eigen::AngleAxisd(phi, Vec3::UnitZ()).toRotationMatrix();
  std::mt19937_64 rng(2);
  std::normal_distribution<double> g;
  // Blade-local probe centres: leading face (+y), trailing face (-y), past
  // the tip, beyond a z edge.
  const std::vector<Vec3> probes = {{0.015, 0.0028, 0.02},
                                    {0.02, -0.0036, 0.018},
                                    {0.0325, 0.0005, 0.021},
                                    {0.012, -0.0018, 0.0268}};
  for (std::size_t k = 0; k < probes.size(); ++k) {
    for (int trial = 0; trial < 10; ++trial) {
      const Quat q = Quat(g(rng), g(rng), g(rng), g(rng)).normalized();
      const Mat3 R = q.toRotationMatrix();
      // Slide the grain along the probe's outward direction until it crosses
      // the blade surface by ~0.1 mm (bisection on the sampled depth).
      Vec3 dir = probes[k] - Vec3(probes[k].x(), 0, b.z_center);
      if (k == 2) dir = Vec3(1, 0, 0);
      if (k == 3) dir = Vec3(0, 0, 1);
      dir.normalize();
      auto sampledDepth = [&](const Vec3& c_local) {
        double d = -1;
        for (const Vec3& p : surface(c_local, q, kGrain, 120))
          d = std::max(d, 0.5 * b.thickness - bladeCoreDistance(b, p));
        return d;
      };
      double lo = 0, hi = 0.006;
      const Vec3 base = probes[k] - 0.003 * dir;
      for (int it = 0; it < 40; ++it) {
        const double mid = 0.5 * (lo + hi);
        (sampledDepth(base + mid * dir) > 0.1e-3 ? lo : hi) = mid;
      }
      const Vec3 c_local = base + lo * dir;
      const double ref = sampledDepth(c_local);
      const Vec3 c_world = Rz * c_local;  // the blade turned by phi
      const EllipsoidShape E = makeEllipsoid(c_world, Quat(Rz) * q, kGrain);
      const WallContact wc = ellipsoidWallContact(wall, frame, E, kGrain.x());
      ASSERT_TRUE(wc.valid) << "probe " << k;
      // Sampling at 120 x 240 points resolves the depth to ~0.5 um here.
      EXPECT_NEAR(wc.geometry.overlap, ref, 0.01 * ref + 0.5e-6)
          << "probe " << k << " trial " << trial;
      (void)R;
    }
    // A sphere at the probe: closed form r + t/2 - distance to the core
    // where it touches; where that is negative the kernel may stop at its
    // bounding-box test and must then report no contact (walls.h contract:
    // overlap <= 0 or !valid).
    const double r = 1.4e-3;
    const WallContact sc = sphereWallContact(wall, frame, Rz * probes[k], r);
    const double expected = r + 0.5 * b.thickness - bladeCoreDistance(b, probes[k]);
    if (expected > 0.0) {
      ASSERT_TRUE(sc.valid) << "probe " << k;
      EXPECT_NEAR(sc.geometry.overlap, expected, 1e-12) << "probe " << k;
    } else {
      EXPECT_TRUE(!sc.valid || sc.geometry.overlap <= 0.0) << "probe " << k;
    }
    // The same sphere moved to touch the blade by 0.1 mm along the line to
    // the core: the closed form holds to round-off.
    {
      const Vec3 core = bladeCorePoint(b, probes[k]);
      const Vec3 towards = (probes[k] - core).normalized();
      const Vec3 c_touch = core + (r + 0.5 * b.thickness - 0.1e-3) * towards;
      const WallContact st = sphereWallContact(wall, frame, Rz * c_touch, r);
      ASSERT_TRUE(st.valid) << "probe " << k;
      EXPECT_NEAR(st.geometry.overlap, r + 0.5 * b.thickness - bladeCoreDistance(b, c_touch), 1e-12)
          << "probe " << k;
      EXPECT_NEAR(st.geometry.overlap, 0.1e-3, 1e-9) << "probe " << k;
    }
  }
}
}  // namespace
}  // namespace ustir::core

namespace ustir::core {
namespace {

// A grain below a blade (its centre short of the blade's z range), tilted so
// that its tip pokes up past the z edge inside the chord while its bulk
// bulges out beyond the blade's tip: the deepest point of the face solution
// then lies past the tip, and choosing the edge or corner from it alone
// missed the contact (a fill at 0.3 T_R in the short tank had a grain's tip
// cut by blade_1's sheet, reported 0.044 mm clear, until the overlap limit
// stopped the run). That state is checked first (the sheet crosses the
// grain: at least half a thickness deep); then the same grain moved out
// along the chord and down along z until sampling says it is 0.1 mm into the
// blade, where the kernel must agree with sampling within 1% + 0.5 um, as on
// the other blade parts.
TEST(Walls, BladeZEdgeSeenWhereTheTipPokesPastIt) {
  BladeWall b;
  // Tip at 30 mm (docs/design.md, Shaft and blades), core half a thickness
  // short.
  b.reach = 0.02925;
  b.z_center = 0.016;
  b.angle0_rad = 1.5 * std::numbers::pi;
  const WallDef wall = wallOf(b);
  const WallFrame frame = wallFrame(wall, 0.0);
  const Vec3 axis = Vec3(-0.258, -0.632, -0.731).normalized();
  const Quat q = Quat::FromTwoVectors(Vec3::UnitX(), axis);
  const Mat3 Rb = frame.R_blade;
  auto sampledDepth = [&](const Vec3& c_world) {
    double d = -1;
    for (const Vec3& p : surface(Rb.transpose() * c_world, Quat(Rb.transpose()) * q, kGrain, 120))
      d = std::max(d, 0.5 * b.thickness - bladeCoreDistance(b, p));
    return d;
  };
  // The state itself, one step before the limit tripped: sampling finds
  // surface points on the blade's core sheet (the sheet cuts through the
  // tip), so the contact is at least half a thickness deep; the kernel said
  // the grain was 0.044 mm clear.
  {
    const Vec3 c(-0.2574e-3, -28.1404e-3, 8.9873e-3);
    const Quat q0 = Quat::FromTwoVectors(Vec3::UnitX(), Vec3(-0.253, -0.634, -0.731).normalized());
    double nearest = 1.0;
    for (const Vec3& p : surface(Rb.transpose() * c, Quat(Rb.transpose()) * q0, kGrain, 200))
      nearest = std::min(nearest, bladeCoreDistance(b, p));
    ASSERT_LT(nearest, 0.02e-3);  // a sampled surface point within 20 um of the core
    const WallContact wc =
        ellipsoidWallContact(wall, frame, makeEllipsoid(c, q0, kGrain), kGrain.x());
    ASSERT_TRUE(wc.valid);
    EXPECT_GT(wc.geometry.overlap, 0.5 * b.thickness - 0.02e-3);
  }
  // From that state (0.9 mm into the blade), also moved out along the chord
  // towards and past the tip (-y): the cases where the face solution's
  // deepest point lies past the tip.
  for (const double out_mm : {0.0, 0.5, 1.0, 1.5, 2.0}) {
    const Vec3 start(-0.259e-3, (-28.139 - out_mm) * 1e-3, 8.9885e-3);
    if (sampledDepth(start) <= 0.1e-3) continue;  // not crossing there: nothing to bisect
    double lo = 0, hi = 0.004;                    // shift down along -z (m)
    for (int it = 0; it < 40; ++it) {
      const double mid = 0.5 * (lo + hi);
      (sampledDepth(start - mid * Vec3::UnitZ()) > 0.1e-3 ? lo : hi) = mid;
    }
    const Vec3 c = start - lo * Vec3::UnitZ();
    const double ref = sampledDepth(c);
    ASSERT_GT(ref, 0.05e-3) << out_mm;
    const WallContact wc =
        ellipsoidWallContact(wall, frame, makeEllipsoid(c, q, kGrain), kGrain.x());
    ASSERT_TRUE(wc.valid) << out_mm;
    EXPECT_NEAR(wc.geometry.overlap, ref, 0.01 * ref + 0.5e-6) << "moved out " << out_mm << " mm";
  }
}

// A grain past the blade's tip, tilted over its upper z edge, with the tip
// edge cutting into it mid-width: the face solution lands beyond the z edge,
// and the kernel used to try only that edge, reporting 0.01-0.02 mm while
// the grain was 0.4-0.7 mm into the tip; the grain sank in over 240 steps
// until the overlap limit stopped a 5000-grain run at 30 rpm (step 51638,
// blade_6). Two of that run's states (blade-local: the blade at rest along
// +x, the reference blade with its tip at 30 mm: docs/design.md, Shaft and
// blades), 0.40 and 0.72 mm deep by sampling; the kernel must agree within
// 1% + 0.5 um as elsewhere.
TEST(Walls, BladeTipEdgeSeenWhenTheFaceSolutionLiesPastAZEdge) {
  BladeWall b;
  b.reach = 0.02925;
  b.z_center = 0.066;
  const WallDef wall = wallOf(b, 3.14);
  const WallFrame frame = wallFrame(wall, 0.0);
  struct State {
    Vec3 c;
    Quat q;
  };
  const State states[] = {
      {Vec3(0.030651738926471335, 0.001043328431360081, 0.069251227640625079),
       Quat(0.28715912550617773, 0.77014846410788473, -0.42191653648230615, 0.38261915283159609)},
      {Vec3(0.03048569146866198, 0.00079427694124236531, 0.069054302844137674),
       Quat(0.38578206317819808, 0.75513648405813882, -0.42199227382793031, 0.32072357413170965)}};
  for (const State& st : states) {
    double ref = -1;
    for (const Vec3& p : surface(st.c, st.q.normalized(), kGrain, 200))
      ref = std::max(ref, 0.5 * b.thickness - bladeCoreDistance(b, p));
    ASSERT_GT(ref, 0.3e-3);  // deep in the tip, as in the run
    const WallContact wc = ellipsoidWallContact(
        wall, frame, makeEllipsoid(st.c, st.q.normalized(), kGrain), kGrain.x());
    ASSERT_TRUE(wc.valid);
    EXPECT_NEAR(wc.geometry.overlap, ref, 0.01 * ref + 0.5e-6);
  }
}

// wallZRange's contract (walls.h): wallDistanceBound(w, p) >= the z distance
// from p to the wall's z range, for every wall kind, at random points; and
// for a blade and a z-facing plate the range is tight: at points within the
// blade's radial reach (or anywhere, for the plate) the bound equals that z
// distance, so a rebuild that skips walls by z range skips no more than
// wallDistanceBound would. Tolerance 1e-12 m: round-off on tank-sized values.
TEST(Walls, ZRangeBoundsTheCandidateDistance) {
  BladeWall b;
  b.z_center = 0.05;
  PlaneWall end;  // the far end plate, facing -z
  end.point = Vec3(0, 0, 0.2);
  end.normal = -Vec3::UnitZ();
  end.u_dir = Vec3::UnitX();
  end.v_dir = Vec3::UnitY();
  PlaneWall side;  // facing +x: no z range
  side.point = Vec3(-0.03, 0, 0);
  side.normal = Vec3::UnitX();
  side.u_dir = Vec3::UnitY();
  side.v_dir = Vec3::UnitZ();
  CylinderWall trough;
  trough.radius = 0.033;
  const std::vector<WallDef> walls = {wallOf(b, 3.14), wallOf(end), wallOf(side), wallOf(trough)};
  const ZRange blade_range = wallZRange(walls[0]);
  EXPECT_DOUBLE_EQ(blade_range.lo, b.z_center - 0.5 * (b.width + b.thickness));
  EXPECT_DOUBLE_EQ(blade_range.hi, b.z_center + 0.5 * (b.width + b.thickness));
  EXPECT_DOUBLE_EQ(wallZRange(walls[1]).lo, 0.2);
  EXPECT_DOUBLE_EQ(wallZRange(walls[1]).hi, 0.2);
  EXPECT_TRUE(std::isinf(wallZRange(walls[2]).lo) && std::isinf(wallZRange(walls[2]).hi));
  EXPECT_TRUE(std::isinf(wallZRange(walls[3]).lo) && std::isinf(wallZRange(walls[3]).hi));
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> xy(-0.05, 0.05), z(-0.05, 0.3);
  for (int n = 0; n < 20000; ++n) {
    const Vec3 p(xy(rng), xy(rng), z(rng));
    for (const WallDef& w : walls) {
      const ZRange r = wallZRange(w);
      const double dz = std::max({0.0, r.lo - p.z(), p.z() - r.hi});
      ASSERT_GE(wallDistanceBound(w, p), dz - 1e-12) << w.name << " at z = " << p.z();
    }
    if (std::hypot(p.x() - b.axis_x, p.y() - b.axis_y) <= b.reach + 0.5 * b.thickness) {
      const double dz = std::max({0.0, blade_range.lo - p.z(), p.z() - blade_range.hi});
      EXPECT_NEAR(wallDistanceBound(walls[0], p), dz, 1e-12);
    }
    EXPECT_NEAR(wallDistanceBound(walls[1], p), std::abs(p.z() - 0.2), 1e-12);
  }
}

}  // namespace
}  // namespace ustir::core
