// Ellipsoid contact geometry (core/dem/geometry/ellipsoid.h) against two
// independent references on 10,000 random pairs:
//  1. brute force: f(n) = n.(c_A - c_B) + sqrt(n^T M_A n) + sqrt(n^T M_B n)
//     minimised by dense sampling of the sphere (Fibonacci points) and a
//     derivative-free pattern search, instead of the solver's Newton steps;
//  2. the Perram-Wertheim contact function (Perram & Wertheim 1985,
//     J. Comput. Phys. 58, 409): F(lambda) = lambda (1 - lambda) r^T
//     [(1 - lambda) M_A + lambda M_B]^-1 r, max over lambda in (0, 1) < 1
//     exactly when the ellipsoids overlap. Moving B by the reported depth
//     along the reported normal must bring them exactly to touching.
// Tolerances (docs/design.md, Tolerances): overlap error under 1% of the overlap, normal error
// under 1 degree.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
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

enum class Kind { kRandom, kParallelSideBySide, kEndToEnd, kCrossed };

TEST(EllipsoidGeometry, MatchesBruteForceAndPerramWertheimOn10000Pairs) {
  std::mt19937_64 rng(20150611);
  std::uniform_real_distribution<double> U(0, 1);
  int failures = 0, checked = 0;
  double worst_depth_rel = 0, worst_normal_deg = 0, worst_pw_rel = 0;
  for (int i = 0; i < 10000; ++i) {
    const Kind kind = static_cast<Kind>(i % 4);
    Vec3 axA, axB;
    Quat qA, qB;
    Vec3 u;
    const Vec3 grain(3.5e-3, 1.4e-3, 1.4e-3);
    switch (kind) {
      case Kind::kRandom:
        axA = Vec3(0.5 + 3 * U(rng), 0.5 + 3 * U(rng), 0.5 + 3 * U(rng)) * 1e-3;
        axB = Vec3(0.5 + 3 * U(rng), 0.5 + 3 * U(rng), 0.5 + 3 * U(rng)) * 1e-3;
        qA = randomRotation(rng);
        qB = randomRotation(rng);
        u = Vec3(U(rng) - 0.5, U(rng) - 0.5, U(rng) - 0.5).normalized();
        break;
      case Kind::kParallelSideBySide:  // near-parallel elongated grains
        axA = axB = grain;
        qA = randomRotation(rng);
        qB = qA * smallTilt(rng, 2.0);
        u = (qA * (smallTilt(rng, 10.0) * Vec3::UnitY())).normalized();
        break;
      case Kind::kEndToEnd:
        axA = axB = grain;
        qA = randomRotation(rng);
        qB = qA * smallTilt(rng, 5.0);
        u = (qA * (smallTilt(rng, 5.0) * Vec3::UnitX())).normalized();
        break;
      case Kind::kCrossed:
        axA = axB = grain;
        qA = randomRotation(rng);
        qB =
            qA * Quat(Eigen::AngleAxisd(std::numbers::pi / 2, Vec3::UnitZ())) * smallTilt(rng, 5.0);
        u = Vec3(U(rng) - 0.5, U(rng) - 0.5, U(rng) - 0.5).normalized();
        break;
    }
    EllipsoidShape A = makeEllipsoid(Vec3::Zero(), qA, axA);
    EllipsoidShape B0 = makeEllipsoid(Vec3::Zero(), qB, axB);
    // Centre distance: from just touching (1e-3) to a deep overlap at
    // 40% of the touching distance along u.
    const double s_touch = 1.0 / std::sqrt(pwMax(A.M, B0.M, u));
    const double eps = i % 5 == 0 ? 0.4 * U(rng) : 1e-3 + 0.1 * U(rng);
    EllipsoidShape B = makeEllipsoid(s_touch * (1 - eps) * u, qB, axB);

    const EllipsoidSolve got =
        solveEllipsoidPairCold(A, B, qA.toRotationMatrix(), qB.toRotationMatrix());
    const BruteForce ref = bruteForce(A, B);
    ++checked;
    const double depth_err = std::abs(got.geometry.overlap - ref.depth) / ref.depth;
    const double normal_err = angleDeg(got.geometry.normal, ref.normal);
    // Moving B by the depth along the normal just separates them.
    const double shift = pwTouchShift(A.M, B.M, B.center - A.center, got.geometry.normal,
                                      4.0 * (axA.maxCoeff() + axB.maxCoeff()));
    const double pw_err = std::abs(shift - got.geometry.overlap) / got.geometry.overlap;
    worst_depth_rel = std::max(worst_depth_rel, depth_err);
    worst_normal_deg = std::max(worst_normal_deg, normal_err);
    worst_pw_rel = std::max(worst_pw_rel, pw_err);
    if (!(ref.depth > 0) || depth_err > 0.01 || normal_err > 1.0 || pw_err > 0.01) {
      if (++failures <= 5)
        ADD_FAILURE() << "pair " << i << " kind " << static_cast<int>(kind) << ": depth "
                      << got.geometry.overlap << " vs " << ref.depth << " (PW shift " << shift
                      << "), normal off by " << normal_err << " deg";
    }
  }
  EXPECT_EQ(failures, 0) << "of " << checked;
  RecordProperty("worst_depth_rel", ::testing::PrintToString(worst_depth_rel));
  RecordProperty("worst_normal_deg", ::testing::PrintToString(worst_normal_deg));
  RecordProperty("worst_pw_rel", ::testing::PrintToString(worst_pw_rel));
}

}  // namespace
}  // namespace ustir::core
