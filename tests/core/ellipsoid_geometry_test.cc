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
// Tolerances (issue 2): overlap error under 1% of the overlap, normal error
// under 1 degree.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <random>

#include "core/dem/geometry/ellipsoid.h"

namespace ustir::core {
namespace {

constexpr double kPi = 3.14159265358979323846;

double pwMax(const Mat3& A, const Mat3& B, const Vec3& r) {
  auto F = [&](double l) {
    const Mat3 C = (1 - l) * A + l * B;
    return l * (1 - l) * r.dot(C.ldlt().solve(r));
  };
  double lo = 0.0, hi = 1.0;  // F is concave in lambda: golden section
  const double g = 0.5 * (std::sqrt(5.0) - 1.0);
  double x1 = hi - g * (hi - lo), x2 = lo + g * (hi - lo), f1 = F(x1), f2 = F(x2);
  for (int i = 0; i < 80; ++i) {
    if (f1 < f2) {
      lo = x1;
      x1 = x2;
      f1 = f2;
      x2 = lo + g * (hi - lo);
      f2 = F(x2);
    } else {
      hi = x2;
      x2 = x1;
      f2 = f1;
      x1 = hi - g * (hi - lo);
      f1 = F(x1);
    }
  }
  return std::max(f1, f2);
}

// Distance (m) to move B along u, from centre offset r = c_B - c_A, until the
// pair just touches, by bisection on the Perram-Wertheim function.
double pwTouchShift(const Mat3& A, const Mat3& B, const Vec3& r, const Vec3& u, double hi) {
  double lo = 0.0;
  for (int i = 0; i < 100; ++i) {
    const double mid = 0.5 * (lo + hi);
    (pwMax(A, B, r + mid * u) < 1.0 ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

struct BruteForce {
  double depth;
  Vec3 normal;
};

BruteForce bruteForce(const EllipsoidShape& A, const EllipsoidShape& B) {
  auto f = [&](const Vec3& n) { return supportOverlapBound(A, B, n); };
  const int N = 3000;
  std::vector<std::pair<double, Vec3>> best;
  for (int i = 0; i < N; ++i) {  // Fibonacci sphere
    const double z = 1.0 - (2.0 * i + 1.0) / N, rho = std::sqrt(1 - z * z);
    const double phi = i * kPi * (3.0 - std::sqrt(5.0));
    const Vec3 n(rho * std::cos(phi), rho * std::sin(phi), z);
    best.emplace_back(f(n), n);
  }
  std::partial_sort(best.begin(), best.begin() + 6, best.end(),
                    [](const auto& a, const auto& b) { return a.first < b.first; });
  BruteForce out{1e300, Vec3::UnitX()};
  for (int k = 0; k < 6; ++k) {
    Vec3 n = best[k].second;
    double fn = best[k].first, step = 0.05;
    while (step > 1e-11) {  // pattern search in the tangent plane
      const Vec3 e1 = n.unitOrthogonal(), e2 = n.cross(e1);
      bool moved = false;
      for (const Vec3& d : {e1, Vec3(-e1), e2, Vec3(-e2)}) {
        const Vec3 m = (n + step * d).normalized();
        const double fm = f(m);
        if (fm < fn) {
          n = m;
          fn = fm;
          moved = true;
          break;
        }
      }
      if (!moved) step *= 0.5;
    }
    if (fn < out.depth) out = {fn, n};
  }
  return out;
}

double angleDeg(const Vec3& a, const Vec3& b) {
  return std::atan2(a.cross(b).norm(), a.dot(b)) * 180.0 / kPi;
}

Quat randomRotation(std::mt19937_64& rng) {
  std::normal_distribution<double> g;
  return Quat(g(rng), g(rng), g(rng), g(rng)).normalized();
}

Quat smallTilt(std::mt19937_64& rng, double max_deg) {
  std::uniform_real_distribution<double> u(-1, 1);
  Vec3 axis(u(rng), u(rng), u(rng));
  return Quat(Eigen::AngleAxisd(u(rng) * max_deg * kPi / 180.0, axis.normalized()));
}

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
        qB = qA * Quat(Eigen::AngleAxisd(kPi / 2, Vec3::UnitZ())) * smallTilt(rng, 5.0);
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
