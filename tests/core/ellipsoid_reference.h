// Independent references for ellipsoid contact geometry, shared by the
// geometry tests: the Perram-Wertheim contact function (Perram & Wertheim
// 1985, J. Comput. Phys. 58, 409) and a brute-force minimisation of the
// support function over densely sampled directions.
#pragma once

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <numbers>
#include <random>
#include <vector>

#include "core/dem/geometry/ellipsoid.h"

namespace ustir::core::testing {

inline double pwMax(const Mat3& A, const Mat3& B, const Vec3& r) {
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
inline double pwTouchShift(const Mat3& A, const Mat3& B, const Vec3& r, const Vec3& u, double hi) {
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

inline BruteForce bruteForce(const EllipsoidShape& A, const EllipsoidShape& B) {
  auto f = [&](const Vec3& n) { return supportOverlapBound(A, B, n); };
  const int N = 3000;
  std::vector<std::pair<double, Vec3>> best;
  for (int i = 0; i < N; ++i) {  // Fibonacci sphere
    const double z = 1.0 - (2.0 * i + 1.0) / N, rho = std::sqrt(1 - z * z);
    const double phi = i * std::numbers::pi * (3.0 - std::sqrt(5.0));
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

inline double angleDeg(const Vec3& a, const Vec3& b) {
  return std::atan2(a.cross(b).norm(), a.dot(b)) * 180.0 / std::numbers::pi;
}

inline Quat randomRotation(std::mt19937_64& rng) {
  std::normal_distribution<double> g;
  return Quat(g(rng), g(rng), g(rng), g(rng)).normalized();
}

inline Quat smallTilt(std::mt19937_64& rng, double max_deg) {
  std::uniform_real_distribution<double> u(-1, 1);
  Vec3 axis(u(rng), u(rng), u(rng));
  return Quat(Eigen::AngleAxisd(u(rng) * max_deg * std::numbers::pi / 180.0, axis.normalized()));
}

}  // namespace ustir::core::testing
