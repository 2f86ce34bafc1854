#include "core/dem/geometry/ellipsoid.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <array>
#include <cmath>

#include "core/dem/geometry/ellipsoid_newton.h"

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
  const Vec3 c = n.cross(helper);
  e1 = c * (1.0 / std::sqrt(c.squaredNorm()));
  e2 = n.cross(e1);
}

newton::BodyOf<double> bodyOf(const Vec3& center, const Mat3& M) {
  newton::BodyOf<double> b;
  b.c = toV3T(center);
  for (int k = 0; k < 9; ++k) b.m[k] = M.data()[k];
  return b;
}

double sizeOf(const EllipsoidShape& A, const EllipsoidShape& B) {
  return std::sqrt(A.M.trace()) + std::sqrt(B.M.trace());
}

// The scalar loop from iteration `it` (counted from 0) on, at (n, e):
// Newton steps with a backtracking line search until the tangential
// gradient is below tol (m) or no step is left. `first`, when given, is
// iteration it's step and its trial at alpha = 1, taken already.
EllipsoidSolve continueSolve(const newton::BodyOf<double>& A, const newton::BodyOf<double>& B,
                             double abc_A, double abc_B, const lanes::V3T<double>& r,
                             lanes::V3T<double> n, newton::EvalOf<double> e, int it,
                             int max_iterations, double size, const newton::StepOf<double>* first,
                             const newton::TrialOf<double>* first_trial) {
  const double tol = 1e-9 * size;
  EllipsoidSolve out;
  for (; it < max_iterations; ++it) {
    out.iterations = it + 1;
    newton::StepOf<double> s;
    newton::TrialOf<double> t;
    if (first != nullptr) {
      s = *first;
      t = *first_trial;
      first = nullptr;
    } else {
      const double gt2 = newton::tangentialGradient2(n, e);
      if (gt2 <= tol * tol) {
        out.converged = true;
        break;
      }
      s = newton::newtonStep(A, B, n, e, gt2, size);
      t = newton::trial(A, B, r, n, e.f, s, 1.0);
    }
    double alpha = 1.0;
    for (int ls = 1; ls < 30 && !t.better; ++ls) {
      alpha *= 0.5;
      t = newton::trial(A, B, r, n, e.f, s, alpha);
    }
    if (t.better) {
      n = t.n;
      e = t.e;
    }
    // No decrease left, or a step below 1e-13 rad: at the minimum to round-off.
    if (!t.better || alpha * alpha * s.tn2 < 1e-26) {
      out.converged = true;
      break;
    }
  }
  out.geometry = toContactGeometry(newton::finish(A, B, abc_A, abc_B, n, e));
  return out;
}

}  // namespace

EllipsoidSolve solveEllipsoidPair(const EllipsoidShape& A, const EllipsoidShape& B,
                                  const Vec3& n_guess, int max_iterations) {
  const newton::BodyOf<double> a = bodyOf(A.center, A.M), b = bodyOf(B.center, B.M);
  const lanes::V3T<double> r = a.c - b.c;
  const lanes::V3T<double> n = newton::unitGuess(toV3T(n_guess));
  return continueSolve(a, b, A.abc, B.abc, r, n, newton::eval(a, b, r, n), 0, max_iterations,
                       sizeOf(A, B), nullptr, nullptr);
}

#if USTIR_HAVE_LANES
// 32-byte vectors by value, in functions compiled for AVX2 only (GCC
// reports it at the end of the file, so it is off for the whole file).
#pragma GCC diagnostic ignored "-Wpsabi"

namespace {
// Lane l holds *p[l].
[[gnu::target("avx2"), gnu::always_inline]] inline lanes::V3T<lanes::V> gatherOf(
    const Vec3* const p[lanes::kWidth]) {
  return {lanes::gather([&](int l) { return (*p[l])[0]; }),
          lanes::gather([&](int l) { return (*p[l])[1]; }),
          lanes::gather([&](int l) { return (*p[l])[2]; })};
}
}  // namespace

// Four warm starts at once: the scalar loop's iterations in lanes (most
// warm starts have converged by the second's test), any pair that needs a
// line search or more iterations by the scalar loop from where it stands.
// The same operations per pair as solveEllipsoidPair, so the same bits.
[[gnu::target("avx2")]] void solveEllipsoidPairs4(const EllipsoidRef A[4], const EllipsoidRef B[4],
                                                  const Vec3* const n_guess[4],
                                                  EllipsoidSolve out[4]) {
  using lanes::V;
  using V3 = lanes::V3T<V>;
  constexpr int W = lanes::kWidth;
  newton::BodyOf<V> a, b;
  const Vec3* cA[W];
  const Vec3* cB[W];
  for (int l = 0; l < W; ++l) {
    cA[l] = A[l].center;
    cB[l] = B[l].center;
  }
  a.c = gatherOf(cA);
  b.c = gatherOf(cB);
  for (int k = 0; k < 9; ++k) {
    a.m[k] = lanes::gather([&](int l) { return A[l].M->data()[k]; });
    b.m[k] = lanes::gather([&](int l) { return B[l].M->data()[k]; });
  }
  double size_l[W];
  for (int l = 0; l < W; ++l) size_l[l] = std::sqrt(A[l].M->trace()) + std::sqrt(B[l].M->trace());
  const V size = lanes::gather([&](int l) { return size_l[l]; });
  const V tol = 1e-9 * size;
  const V3 r = a.c - b.c;
  V3 n = newton::unitGuess(gatherOf(n_guess));
  newton::EvalOf<V> e = newton::eval(a, b, r, n);
  const auto at3 = [](const V3& u, int l) { return lanes::V3T<double>{u.x[l], u.y[l], u.z[l]}; };
  const auto evalAt = [&](const newton::EvalOf<V>& ev, int l) {
    newton::EvalOf<double> d;
    d.f = ev.f[l];
    d.g = at3(ev.g, l);
    d.An = at3(ev.An, l);
    d.Bn = at3(ev.Bn, l);
    d.sA = ev.sA[l];
    d.sB = ev.sB[l];
    d.iA = ev.iA[l];
    d.iB = ev.iB[l];
    return d;
  };
  const auto scalarOf = [&](int l, newton::BodyOf<double>& al, newton::BodyOf<double>& bl) {
    al = bodyOf(*A[l].center, *A[l].M);
    bl = bodyOf(*B[l].center, *B[l].M);
  };
  // The scalar loop's iterations, in lanes while every lane still active
  // takes the full step: a lane converged at an iteration's test, or after
  // a step below the round-off bound, is finished there (its n and e kept
  // from then on); a lane whose trial at alpha = 1 is rejected goes on in
  // the scalar loop with that step's line search; a lane still active
  // after kLaneIterations goes on in the scalar loop from there.
  constexpr int kLaneIterations = 4;
  int finished = 0;  // lanes finished in lanes (bit l)
  int handed = 0;    // lanes handed to the scalar loop
  int iterations[W] = {0, 0, 0, 0};
  for (int it = 0; it < kLaneIterations; ++it) {
    const V gt2 = newton::tangentialGradient2(n, e);
    const int conv = lanes::signMask(gt2 <= tol * tol) & ~(finished | handed);
    for (int l = 0; l < W; ++l)
      if (conv & (1 << l)) iterations[l] = it + 1;
    finished |= conv;
    if ((finished | handed) == (1 << W) - 1) break;
    const newton::StepOf<V> st = newton::newtonStep(a, b, n, e, gt2, size);
    const newton::TrialOf<V> t = newton::trial(a, b, r, n, e.f, st, lanes::splat<V>(1.0));
    const int active = ~(finished | handed) & ((1 << W) - 1);
    const int better = lanes::signMask(t.better);
    const int rejected = active & ~better;
    for (int l = 0; l < W; ++l) {
      if (!(rejected & (1 << l))) continue;
      newton::StepOf<double> sl;
      sl.step = at3(st.step, l);
      sl.tn2 = st.tn2[l];
      sl.gt2 = st.gt2[l];
      newton::TrialOf<double> tl;
      tl.n = at3(t.n, l);
      tl.e = evalAt(t.e, l);
      tl.better = false;
      newton::BodyOf<double> al, bl;
      scalarOf(l, al, bl);
      out[l] = continueSolve(al, bl, A[l].abc, B[l].abc, al.c - bl.c, at3(n, l), evalAt(e, l), it,
                             50, size_l[l], &sl, &tl);
    }
    handed |= rejected;
    const int moved = active & better;
    const lanes::Mask move =
        lanes::gather([&](int l) { return (moved >> l) & 1 ? 1.0 : 0.0; }) > 0.0;
    n = lanes::select(move, t.n, n);
    e = newton::select(move, t.e, e);
    const int tiny = moved & lanes::signMask(st.tn2 < 1e-26);
    for (int l = 0; l < W; ++l)
      if (tiny & (1 << l)) iterations[l] = it + 1;
    finished |= tiny;
  }
  const ContactGeometryOf<V> g =
      newton::finish(a, b, lanes::gather([&](int l) { return A[l].abc; }),
                     lanes::gather([&](int l) { return B[l].abc; }), n, e);
  for (int l = 0; l < W; ++l) {
    const int bit = 1 << l;
    if (handed & bit) continue;
    if (finished & bit) {
      out[l].iterations = iterations[l];
      out[l].converged = true;
      out[l].geometry.normal = Vec3(g.normal.x[l], g.normal.y[l], g.normal.z[l]);
      out[l].geometry.overlap = g.overlap[l];
      out[l].geometry.point = Vec3(g.point.x[l], g.point.y[l], g.point.z[l]);
      out[l].geometry.R_eff = g.R_eff[l];
      continue;
    }
    newton::BodyOf<double> al, bl;
    scalarOf(l, al, bl);
    out[l] = continueSolve(al, bl, A[l].abc, B[l].abc, al.c - bl.c, at3(n, l), evalAt(e, l),
                           kLaneIterations, 50, size_l[l], nullptr, nullptr);
  }
}
#endif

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
                                  double Rc, bool concave, const Vec3* start) {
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
  // The start. Concave (the farthest point): the direction of c' + p, p
  // the projected ellipse's support point along c' (the first step of
  // the fixed-point iteration u <- c' + p(u), exact for a circle). Convex (the nearest point, where
  // the particle may be large against the wall, as on a blade's edge): the normal M'^-1 c' at the
  // axis of the ellipse's level set through it, which the nearest point's normal approaches as the
  // particle nears the axis (exact for a circle).
  Eigen::Vector2d u;
  const double tiny = 1e-9 * std::sqrt(Mp.trace());
  const Eigen::Vector2d from =
      start ? Eigen::Vector2d(e1.dot(*start), e2.dot(*start)) : Eigen::Vector2d::Zero();
  if (start && from.norm() > 0.5 * start->norm()) {
    u = from.normalized();
  } else if (cp.norm() > tiny) {
    u = cp.normalized();
    if (concave) {
      const Eigen::Vector2d Mc = Mp * u;
      const Eigen::Vector2d x0 = cp + (1.0 / std::sqrt(u.dot(Mc))) * Mc;
      u = x0.normalized();  // |x0| > |c'|: Mc.u > 0
    } else {
      const Eigen::Vector2d m(Mp(1, 1) * cp.x() - Mp(0, 1) * cp.y(),
                              Mp(0, 0) * cp.y() - Mp(1, 0) * cp.x());
      if (m.dot(cp) > 0.0) u = m.normalized();
    }
  } else {  // centred on the axis: start along the projected major axis
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> es(Mp);
    u = es.eigenvectors().col(1);
  }
  auto g_of = [&](const Eigen::Vector2d& uu, double* g1, double* g2) {
    const Eigen::Vector2d up(-uu.y(), uu.x());
    const Eigen::Vector2d Mu = Mp * uu;
    const double uMu = uu.dot(Mu), upMu = up.dot(Mu), upMup = up.dot(Mp * up);
    const double s = std::sqrt(uMu), is = 1.0 / s;
    const double s1 = upMu * is;
    const double s2 = (upMup - uMu) * is - upMu * upMu * (is * is * is);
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
  const double flat = 1e-14 * (std::abs(g) + std::sqrt(Mp.trace()));
  for (int it = 0; it < 40; ++it) {
    if (std::abs(g1) <= g1_tol) break;
    double step = g2 < 0 ? -g1 / g2 : (g1 > 0 ? 0.1 : -0.1);
    step = std::clamp(step, -0.5, 0.5);
    double alpha = 1.0;
    bool accepted = false;
    for (int ls = 0; ls < 30; ++ls) {
      Eigen::Vector2d un = u + alpha * step * Eigen::Vector2d(-u.y(), u.x());
      un *= 1.0 / std::sqrt(un.squaredNorm());
      double h1, h2;
      const double gn = g_of(un, &h1, &h2);
      // Accept a rise of g or, where g is flat to round-off (within a few
      // ulps: near the extremum the rise g1^2/|g2| is far below them), a
      // halving of its slope.
      if (gn > g || (gn >= g - flat && std::abs(h1) < 0.5 * std::abs(g1))) {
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
