// Ellipsoid contact geometry (core/dem/geometry/ellipsoid.h): warm starts,
// structural symmetries and the sphere limit, just inside / just outside
// contact. The 10,000-pair comparison with brute force and Perram-Wertheim
// is in ellipsoid_brute_force_test.cc (label slow: too long under ASan).
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <random>
#include <string>

#include "core/dem/geometry/ellipsoid.h"
#include "core/dem/world.h"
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

#if USTIR_HAVE_LANES
// Solves the four pairs (A[l], B[l]) from guess[l] in lanes and one at a
// time, expects the same bits of every output and returns the scalar
// solves' iteration counts.
std::array<int, 4> expectLanesGiveScalarBits(const EllipsoidShape (&A)[4],
                                             const EllipsoidShape (&B)[4], const Vec3 (&guess)[4],
                                             int group) {
  EllipsoidRef pa[4], pb[4];
  const Vec3* pg[4];
  for (int l = 0; l < 4; ++l) {
    pa[l] = EllipsoidRef{&A[l].center, &A[l].M, A[l].abc};
    pb[l] = EllipsoidRef{&B[l].center, &B[l].M, B[l].abc};
    pg[l] = &guess[l];
  }
  EllipsoidSolve four[4];
  solveEllipsoidPairs4(pa, pb, pg, four);
  std::array<int, 4> iterations{};
  for (int l = 0; l < 4; ++l) {
    const EllipsoidSolve one = solveEllipsoidPair(A[l], B[l], guess[l]);
    const ContactGeometry &g4 = four[l].geometry, &g1 = one.geometry;
    const std::string where = "group " + std::to_string(group) + " lane " + std::to_string(l);
    EXPECT_EQ(four[l].iterations, one.iterations) << where;
    EXPECT_EQ(four[l].converged, one.converged) << where;
    for (int c = 0; c < 3; ++c) {
      EXPECT_EQ(g4.normal[c], g1.normal[c]) << where;
      EXPECT_EQ(g4.point[c], g1.point[c]) << where;
    }
    EXPECT_EQ(g4.overlap, g1.overlap) << where;
    EXPECT_EQ(g4.R_eff, g1.R_eff) << where;
    iterations[static_cast<std::size_t>(l)] = one.iterations;
  }
  return iterations;
}

// Four warm starts in AVX2 lanes (solveEllipsoidPairs4) give each pair the
// scalar solve's result bit for bit (ellipsoid_newton.h: the same IEEE
// operations in the same order), whichever way the pair finishes: at the
// first iteration's test (a converged guess), after one step (a guess a
// few 1e-4 rad off, as a warm start at a step is), after more steps in
// the lanes or in the scalar loop after them (guesses 5-40 degrees off),
// or with a line search (below). Compared by their bits: no tolerance.
TEST(EllipsoidGeometry, FourWarmStartsInLanesGiveTheScalarBits) {
  if (!contactKernelSupported(ContactKernel::kAvx2)) GTEST_SKIP() << "no AVX2 on this processor";
  std::mt19937_64 rng(19);
  const Vec3 grain(3.5e-3, 1.4e-3, 1.4e-3);
  std::uniform_real_distribution<double> dist(0.85, 1.05);
  const double tilts[] = {0.0, 0.02, 0.05, 5.0, 20.0, 40.0};  // degrees
  int finished_in[3] = {0, 0, 0};                             // 1 iteration, 2, more
  for (int group = 0; group < 600; ++group) {
    EllipsoidShape A[4], B[4];
    Vec3 guess[4];
    for (int l = 0; l < 4; ++l) {
      const Quat qA = randomRotation(rng), qB = randomRotation(rng);
      const Vec3 u = (smallTilt(rng, 90.0) * Vec3::UnitX()).normalized();
      A[l] = makeEllipsoid(Vec3(1e-3, -2e-3, 0.5e-3), qA, grain);
      const EllipsoidShape B0 = makeEllipsoid(Vec3::Zero(), qB, grain);
      const double s_touch = 1.0 / std::sqrt(pwMax(A[l].M, B0.M, u));
      B[l] = makeEllipsoid(A[l].center + dist(rng) * s_touch * u, qB, grain);
      const EllipsoidSolve cold =
          solveEllipsoidPairCold(A[l], B[l], qA.toRotationMatrix(), qB.toRotationMatrix());
      const double tilt = tilts[(group + l) % 6];
      guess[l] =
          tilt == 0.0 ? cold.geometry.normal : Vec3(smallTilt(rng, tilt) * cold.geometry.normal);
    }
    for (int it : expectLanesGiveScalarBits(A, B, guess, group)) ++finished_in[std::min(it, 3) - 1];
  }
  // Each way of finishing was taken often enough to be tested.
  for (int k = 0; k < 3; ++k) EXPECT_GT(finished_in[k], 100) << "finished in " << k + 1;
  // Guesses 150 degrees off on deep overlaps (centres 2 mm apart): about
  // 1 in 150 of these has the first step's trial rejected, so its line
  // search goes on in the scalar loop from the lanes' state.
  int long_solves = 0;
  for (int group = 0; group < 3000; ++group) {
    EllipsoidShape A[4], B[4];
    Vec3 guess[4];
    for (int l = 0; l < 4; ++l) {
      const Quat qA = randomRotation(rng), qB = randomRotation(rng);
      const Vec3 u = (smallTilt(rng, 180.0) * Vec3::UnitX()).normalized();
      A[l] = makeEllipsoid(Vec3::Zero(), qA, grain);
      B[l] = makeEllipsoid(2e-3 * u, qB, grain);
      const EllipsoidSolve cold =
          solveEllipsoidPairCold(A[l], B[l], qA.toRotationMatrix(), qB.toRotationMatrix());
      const Vec3 axis = cold.geometry.normal.unitOrthogonal();
      guess[l] = Eigen::AngleAxisd(150.0 * M_PI / 180.0, axis) * cold.geometry.normal;
    }
    for (int it : expectLanesGiveScalarBits(A, B, guess, 600 + group)) long_solves += it > 5;
  }
  EXPECT_GT(long_solves, 100);
}
#endif

}  // namespace
}  // namespace ustir::core
