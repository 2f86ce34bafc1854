// Ellipsoid contact geometry (core/dem/geometry/ellipsoid.h): warm starts,
// structural symmetries and the sphere limit, just inside / just outside
// contact. The 10,000-pair comparison with brute force and Perram-Wertheim
// is in ellipsoid_brute_force_test.cc (label slow: too long under ASan).
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "core/dem/geometry/ellipsoid.h"
#include "tests/core/ellipsoid_reference.h"

namespace ustir::core {
namespace {

using testing::angleDeg;
using testing::bruteForce;
using testing::BruteForce;
using testing::pwMax;
using testing::pwTouchShift;
using testing::randomRotation;
using testing::smallTilt;

// Warm starts from a normal up to 30 degrees off converge to the same answer.
TEST(EllipsoidGeometry, WarmStartConvergesFromNearbyNormals) {
  std::mt19937_64 rng(7);
  const Vec3 grain(3.5e-3, 1.4e-3, 1.4e-3);
  for (int i = 0; i < 500; ++i) {
    const Quat qA = randomRotation(rng), qB = randomRotation(rng);
    EllipsoidShape A = makeEllipsoid(Vec3::Zero(), qA, grain);
    const Vec3 u = Vec3::UnitX();
    EllipsoidShape B0 = makeEllipsoid(Vec3::Zero(), qB, grain);
    const double s_touch = 1.0 / std::sqrt(pwMax(A.M, B0.M, u));
    EllipsoidShape B = makeEllipsoid(0.97 * s_touch * u, qB, grain);
    const EllipsoidSolve cold =
        solveEllipsoidPairCold(A, B, qA.toRotationMatrix(), qB.toRotationMatrix());
    const Vec3 guess = (smallTilt(rng, 30.0) * cold.geometry.normal).normalized();
    const EllipsoidSolve warm = solveEllipsoidPair(A, B, guess);
    EXPECT_TRUE(warm.converged);
    EXPECT_NEAR(warm.geometry.overlap, cold.geometry.overlap, 1e-9 * cold.geometry.overlap);
    EXPECT_LT(angleDeg(warm.geometry.normal, cold.geometry.normal), 1e-4);
  }
}

// Structural: swapping A and B reverses the normal and keeps the depth and
// the contact point; equal semi-axes reproduce spheres (depth r_A + r_B - d,
// normal along the centre line, R* = r_A r_B / (r_A + r_B)).
TEST(EllipsoidGeometry, SwapSymmetryAndSphereLimit) {
  std::mt19937_64 rng(11);
  const Vec3 grain(3.5e-3, 1.4e-3, 1.4e-3);
  for (int i = 0; i < 200; ++i) {
    const Quat qA = randomRotation(rng), qB = randomRotation(rng);
    EllipsoidShape A = makeEllipsoid(Vec3::Zero(), qA, grain);
    EllipsoidShape B = makeEllipsoid(Vec3(2.5e-3, 1e-3, 0.5e-3), qB, grain);
    const auto ab = solveEllipsoidPairCold(A, B, qA.toRotationMatrix(), qB.toRotationMatrix());
    const auto ba = solveEllipsoidPairCold(B, A, qB.toRotationMatrix(), qA.toRotationMatrix());
    EXPECT_NEAR(ab.geometry.overlap, ba.geometry.overlap, 1e-12);
    EXPECT_LT((ab.geometry.normal + ba.geometry.normal).norm(), 1e-8);
    // The normals agree to 1e-8 rad, so the points to 1e-8 x the grain's
    // 3.5 mm: 1e-10 m.
    EXPECT_LT((ab.geometry.point - ba.geometry.point).norm(), 1e-10);
  }
  const double rA = 1.0e-3, rB = 2.0e-3;
  const Vec3 c(1.5e-3, 2.0e-3, -0.5e-3);  // |c| = 2.55e-3 < rA + rB
  EllipsoidShape A = makeEllipsoid(Vec3::Zero(), randomRotation(rng), Vec3::Constant(rA));
  EllipsoidShape B = makeEllipsoid(c, randomRotation(rng), Vec3::Constant(rB));
  const auto s = solveEllipsoidPairCold(A, B, Mat3::Identity(), Mat3::Identity());
  EXPECT_NEAR(s.geometry.overlap, rA + rB - c.norm(), 1e-15);
  EXPECT_LT(angleDeg(s.geometry.normal, c.normalized()), 1e-7);
  EXPECT_NEAR(s.geometry.R_eff, rA * rB / (rA + rB), 1e-15);
}

// Just inside and just outside contact: the sign of the depth, and the
// cheap rejection never rejects a touching pair.
TEST(EllipsoidGeometry, JustInsideAndJustOutside) {
  std::mt19937_64 rng(3);
  const Vec3 grain(3.5e-3, 1.4e-3, 1.4e-3);
  for (int i = 0; i < 300; ++i) {
    const Quat qA = randomRotation(rng), qB = randomRotation(rng);
    EllipsoidShape A = makeEllipsoid(Vec3::Zero(), qA, grain);
    const Vec3 u = Vec3(0.3, -0.8, 0.5).normalized();
    EllipsoidShape B0 = makeEllipsoid(Vec3::Zero(), qB, grain);
    const double s_touch = 1.0 / std::sqrt(pwMax(A.M, B0.M, u));
    for (double rel : {1.0 - 1e-6, 1.0 + 1e-6}) {
      EllipsoidShape B = makeEllipsoid(rel * s_touch * u, qB, grain);
      const auto s = solveEllipsoidPairCold(A, B, qA.toRotationMatrix(), qB.toRotationMatrix());
      if (rel < 1.0) {
        EXPECT_GT(s.geometry.overlap, 0.0);
        EXPECT_GE(supportOverlapBound(A, B, s.geometry.normal), 0.0);
      } else {
        EXPECT_LT(s.geometry.overlap, 0.0);
      }
    }
  }
}

}  // namespace
}  // namespace ustir::core
