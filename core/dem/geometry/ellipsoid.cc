#include "core/dem/geometry/ellipsoid.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <array>
#include <cmath>

namespace ustir::core {

EllipsoidShape makeEllipsoid(const Vec3& center, const Quat& q, const Vec3& semi_axes) {
  const Mat3 R = q.toRotationMatrix();
  EllipsoidShape e;
  e.center = center;
  e.M = R * semi_axes.cwiseAbs2().asDiagonal() * R.transpose();
  e.abc = semi_axes.prod();
  return e;
}

namespace {

// Any orthonormal pair (e1, e2) perpendicular to the unit n.
inline void tangentBasis(const Vec3& n, Vec3& e1, Vec3& e2) {
  const Vec3 helper = std::abs(n.x()) < 0.6 ? Vec3::UnitX() : Vec3::UnitY();
  e1 = n.cross(helper).normalized();
  e2 = n.cross(e1);
}

struct PairEval {
  double f;
  Vec3 g;       // gradient of the degree-1 homogeneous extension of f
  Vec3 An, Bn;  // M_A n, M_B n
  double sA, sB;
};

inline PairEval evalPair(const EllipsoidShape& A, const EllipsoidShape& B, const Vec3& r,
                         const Vec3& n) {
  PairEval e;
  e.An = A.M * n;
  e.Bn = B.M * n;
  e.sA = std::sqrt(n.dot(e.An));
  e.sB = std::sqrt(n.dot(e.Bn));
  e.f = n.dot(r) + e.sA + e.sB;
  e.g = r + e.An / e.sA + e.Bn / e.sB;
  return e;
}

ContactGeometry finishPair(const EllipsoidShape& A, const EllipsoidShape& B, const Vec3& n,
                           const PairEval& e) {
  ContactGeometry c;
  c.normal = n;
  c.overlap = e.f;
  const Vec3 pA = A.center + e.An / e.sA;  // A's surface point deepest towards B
  const Vec3 pB = B.center - e.Bn / e.sB;  // B's surface point deepest towards A
  c.point = 0.5 * (pA + pB);
  const double RA = A.abc / (e.sA * e.sA);
  const double RB = B.abc / (e.sB * e.sB);
  c.R_eff = RA * RB / (RA + RB);
  return c;
}

}  // namespace

EllipsoidSolve solveEllipsoidPair(const EllipsoidShape& A, const EllipsoidShape& B,
                                  const Vec3& n_guess, int max_iterations) {
  const Vec3 r = A.center - B.center;
  const double size = std::sqrt(A.M.trace()) + std::sqrt(B.M.trace());
  const double tol = 1e-9 * size;
  Vec3 n = n_guess.normalized();
  PairEval e = evalPair(A, B, r, n);
  EllipsoidSolve out;
  for (int it = 0; it < max_iterations; ++it) {
    out.iterations = it + 1;
    Vec3 e1, e2;
    tangentBasis(n, e1, e2);
    const Eigen::Vector2d gt(e1.dot(e.g), e2.dot(e.g));
    if (gt.norm() <= tol) {
      out.converged = true;
      break;
    }
    // Reduced Hessian on the sphere: E^T (H - f I) E, H the Hessian of the
    // homogeneous extension: M/s - (M n)(M n)^T / s^3 for each body.
    const Mat3 H = A.M / e.sA - e.An * e.An.transpose() / (e.sA * e.sA * e.sA) + B.M / e.sB -
                   e.Bn * e.Bn.transpose() / (e.sB * e.sB * e.sB);
    Eigen::Matrix2d Hr;
    Hr(0, 0) = e1.dot(H * e1) - e.f;
    Hr(1, 1) = e2.dot(H * e2) - e.f;
    Hr(0, 1) = Hr(1, 0) = e1.dot(H * e2);
    // Levenberg shift keeps the step a descent direction where Hr is not
    // positive definite (far from the minimum, or on a saddle).
    const double tr = Hr.trace(), det = Hr.determinant();
    const double lambda_min = 0.5 * tr - std::sqrt(std::max(0.25 * tr * tr - det, 0.0));
    const double floor = 1e-3 * size;
    if (lambda_min < floor) Hr.diagonal().array() += floor - lambda_min;
    const double det_s = Hr(0, 0) * Hr(1, 1) - Hr(0, 1) * Hr(1, 0);  // > 0 after the shift
    Eigen::Vector2d t(-(Hr(1, 1) * gt.x() - Hr(0, 1) * gt.y()) / det_s,
                      -(Hr(0, 0) * gt.y() - Hr(1, 0) * gt.x()) / det_s);
    const double tn = t.norm();
    if (tn > 0.5) t *= 0.5 / tn;  // a trust region of about 30 degrees
    double alpha = 1.0;
    bool accepted = false;
    for (int ls = 0; ls < 30; ++ls) {
      const Vec3 n_new = (n + alpha * (t.x() * e1 + t.y() * e2)).normalized();
      const PairEval e_new = evalPair(A, B, r, n_new);
      // Accept a decrease of f or, where f is flat to round-off (within
      // ~sqrt(eps) of the minimum), a halving of the tangential gradient.
      const double gt_new = (e_new.g - e_new.g.dot(n_new) * n_new).norm();
      if (e_new.f < e.f || gt_new < 0.5 * gt.norm()) {
        n = n_new;
        e = e_new;
        accepted = true;
        break;
      }
      alpha *= 0.5;
    }
    // No decrease left, or a step below 1e-13 rad: at the minimum to round-off.
    if (!accepted || alpha * t.norm() < 1e-13) {
      out.converged = true;
      break;
    }
  }
  out.geometry = finishPair(A, B, n, e);
  return out;
}

EllipsoidSolve solveEllipsoidPairCold(const EllipsoidShape& A, const EllipsoidShape& B,
                                      const Mat3& axes_A, const Mat3& axes_B) {
  Vec3 u = B.center - A.center;
  u = u.norm() > 0.0 ? Vec3(u.normalized()) : Vec3(axes_A.col(0));
  std::array<Vec3, 7> candidates;
  candidates[0] = u;
  for (int k = 0; k < 3; ++k) {
    const Vec3 a = axes_A.col(k), b = axes_B.col(k);
    candidates[1 + k] = a.dot(u) >= 0 ? a : Vec3(-a);
    candidates[4 + k] = b.dot(u) >= 0 ? b : Vec3(-b);
  }
  std::array<std::pair<double, int>, 7> ranked;
  for (int k = 0; k < 7; ++k) ranked[k] = {supportOverlapBound(A, B, candidates[k]), k};
  std::sort(ranked.begin(), ranked.end());
  EllipsoidSolve best;
  bool have = false;
  int total_iterations = 0;
  for (int k = 0; k < 3; ++k) {
    EllipsoidSolve s = solveEllipsoidPair(A, B, candidates[ranked[k].second]);
    total_iterations += s.iterations;
    if (!have || s.geometry.overlap < best.geometry.overlap) {
      best = s;
      have = true;
    }
  }
  best.iterations = total_iterations;
  return best;
}

ContactGeometry ellipsoidPlane(const EllipsoidShape& E, const Vec3& point,
                               const Vec3& into_domain) {
  const Vec3& m = into_domain;
  const Vec3 Mm = E.M * m;
  const double s = std::sqrt(m.dot(Mm));
  ContactGeometry c;
  c.overlap = s - m.dot(E.center - point);
  c.normal = -m;
  const Vec3 deepest = E.center - Mm / s;
  c.point = deepest + 0.5 * c.overlap * m;
  c.R_eff = E.abc / (s * s);
  return c;
}

ContactGeometry ellipsoidCylinder(const EllipsoidShape& E, const Vec3& axis_point, const Vec3& axis,
                                  double Rc, bool concave) {
  Vec3 e1, e2;
  tangentBasis(axis, e1, e2);
  const Vec3 d = E.center - axis_point;
  const Eigen::Vector2d cp(e1.dot(d), e2.dot(d));
  const Vec3 Me1 = E.M * e1, Me2 = E.M * e2;
  Eigen::Matrix2d Mp;
  Mp << e1.dot(Me1), e1.dot(Me2), e2.dot(Me1), e2.dot(Me2);
  const double sign = concave ? 1.0 : -1.0;  // g = u.c' + sign * sqrt(u^T M' u)

  // Newton on the direction u in the plane, stepped along its normal u_perp
  // and renormalised (no trigonometry): g(u) = u.c' + sign sqrt(u^T M' u),
  // g1, g2 its first and second derivatives in the angle.
  Eigen::Vector2d u;
  if (cp.norm() > 1e-9 * std::sqrt(Mp.trace())) {
    u = cp.normalized();
  } else {  // centred on the axis: start along the projected major axis
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> es(Mp);
    u = es.eigenvectors().col(1);
  }
  auto g_of = [&](const Eigen::Vector2d& uu, double* g1, double* g2) {
    const Eigen::Vector2d up(-uu.y(), uu.x());
    const Eigen::Vector2d Mu = Mp * uu;
    const double uMu = uu.dot(Mu), upMu = up.dot(Mu), upMup = up.dot(Mp * up);
    const double s = std::sqrt(uMu);
    const double s1 = upMu / s;
    const double s2 = (upMup - uMu) / s - upMu * upMu / (s * s * s);
    *g1 = up.dot(cp) + sign * s1;
    *g2 = -uu.dot(cp) + sign * s2;
    return uu.dot(cp) + sign * s;
  };
  double g1 = 0, g2 = 0;
  double g = g_of(u, &g1, &g2);
  // Converged when dg/dangle is below 1e-9 x the particle size (m/rad): the
  // angle is then within ~1e-9 x size / |g2| and g, stationary there,
  // within ~1e-20 m of its extremum.
  const double g1_tol = 1e-9 * std::sqrt(Mp.trace());
  for (int it = 0; it < 40; ++it) {
    if (std::abs(g1) <= g1_tol) break;
    double step = g2 < 0 ? -g1 / g2 : (g1 > 0 ? 0.1 : -0.1);
    step = std::clamp(step, -0.5, 0.5);
    double alpha = 1.0;
    bool accepted = false;
    for (int ls = 0; ls < 30; ++ls) {
      const Eigen::Vector2d un = (u + alpha * step * Eigen::Vector2d(-u.y(), u.x())).normalized();
      double h1, h2;
      const double gn = g_of(un, &h1, &h2);
      if (gn > g || (gn == g && std::abs(h1) < std::abs(g1))) {
        u = un;
        g = gn;
        g1 = h1;
        g2 = h2;
        accepted = true;
        break;
      }
      alpha *= 0.5;
    }
    if (!accepted || std::abs(alpha * step) < 1e-14) break;
  }
  const Vec3 n3 = u.x() * e1 + u.y() * e2;  // radial, outward
  const Vec3 Mu = E.M * n3;
  const double s = std::sqrt(n3.dot(Mu));
  const double Rg = E.abc / (s * s);
  ContactGeometry c;
  if (concave) {
    c.overlap = g - Rc;
    c.normal = n3;
    const Vec3 deepest = E.center + Mu / s;
    c.point = deepest - 0.5 * c.overlap * n3;
    // Conforming contact: relative curvature 1/Rg - 1/Rc around the axis,
    // kept at least 0.1/Rg for a particle flatter than the wall.
    const double k1 = std::max(1.0 / Rg - 1.0 / Rc, 0.1 / Rg);
    c.R_eff = 1.0 / std::sqrt(k1 / Rg);
  } else {
    c.overlap = Rc - g;
    c.normal = -n3;
    const Vec3 nearest = E.center - Mu / s;
    c.point = nearest + 0.5 * c.overlap * n3;
    const double k1 = 1.0 / Rg + 1.0 / Rc;
    c.R_eff = 1.0 / std::sqrt(k1 / Rg);
  }
  return c;
}

}  // namespace ustir::core
