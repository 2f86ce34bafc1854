// Exact contact geometry of ellipsoids, by the support function.
//
// Symbols (SI):
//   c          centre (m); M = R diag(a^2, b^2, c^2) R^T the shape matrix (m^2),
//              R the body->world rotation, (a, b, c) the semi-axes (m)
//   h(n)       = n.c + sqrt(n^T M n): support function of the ellipsoid (m)
//   n          unit direction (the contact normal at the solution)
//   delta_n    penetration depth (m): the minimum translation distance
//
// For convex bodies A and B the Minkowski difference A - B contains the origin
// exactly when they overlap, and the distance from the origin to its boundary
// is the penetration depth (Cameron & Culley 1986; van den Bergen 2003,
// "Collision Detection in Interactive 3D Environments", sec. 4.3.5):
//
//   delta_n = min_{|n| = 1} f(n),   f(n) = h_A(n) + h_B(-n)
//           = n.(c_A - c_B) + sqrt(n^T M_A n) + sqrt(n^T M_B n)
//
// which is positive in overlap and minus the gap when apart. The minimising
// n points from A to B; the support points p_A = c_A + M_A n / sqrt(n^T M_A n)
// and p_B = c_B - M_B n / sqrt(n^T M_B n) are where the two surfaces have
// the common normal n, and p_A - p_B = delta_n n. f is smooth on the sphere,
// so a Newton iteration in the tangent plane converges quadratically from a
// warm start (the previous step's normal). Because f(n) >= delta_n for any
// n, one evaluation of f at the warm-start normal that comes out negative
// proves the pair apart: the cheap rejection.
//
// Curvature: the Gaussian curvature of an ellipsoid at the point with outward
// normal n (body frame) is K = h(n)^4 / (a b c)^2, so the geometric-mean
// radius of curvature is R_g = 1/sqrt(K) = a b c / (n^T M n). It is bounded
// by construction: on a spheroid (a, b, b) it runs from b^2/a at the tip
// (0.56 mm for 3.5 x 1.4 mm) to a on the side (3.5 mm). Two bodies combine
// as R* = R_gA R_gB / (R_gA + R_gB) (Hertz, each surface taken locally
// spherical with its Gaussian radius).
#pragma once

#include "core/dem/geometry/contact_geometry.h"

namespace ustir::core {

struct EllipsoidShape {
  Vec3 center;
  Mat3 M;            // R diag(a^2, b^2, c^2) R^T (m^2)
  double abc = 0.0;  // product of the semi-axes (m^3), for the curvature radius
};

EllipsoidShape makeEllipsoid(const Vec3& center, const Quat& q, const Vec3& semi_axes);

// Gaussian radius of curvature (m) at the surface point with outward normal n.
inline double gaussianRadius(const EllipsoidShape& e, const Vec3& n) {
  return e.abc / n.dot(e.M * n);
}

// f(n) above, for the cheap rejection test: delta_n <= f(n) for any unit n.
inline double supportOverlapBound(const EllipsoidShape& A, const EllipsoidShape& B, const Vec3& n) {
  return n.dot(A.center - B.center) + std::sqrt(n.dot(A.M * n)) + std::sqrt(n.dot(B.M * n));
}

struct EllipsoidSolve {
  ContactGeometry geometry;
  int iterations = 0;
  bool converged = false;
};

// Minimises f from the unit normal `n_guess` (warm start). Newton in the
// tangent plane with a Levenberg shift where the reduced Hessian is not
// positive definite, and a backtracking line search; tolerance on the
// tangential gradient is 1e-12 of the shapes' size.
EllipsoidSolve solveEllipsoidPair(const EllipsoidShape& A, const EllipsoidShape& B,
                                  const Vec3& n_guess, int max_iterations = 50);

#if USTIR_HAVE_LANES
// An ellipsoid where it is stored (its centre and shape matrix are not
// copied).
struct EllipsoidRef {
  const Vec3* center;  // (m)
  const Mat3* M;       // (m^2)
  double abc;          // (m^3)
};

// Four warm starts at once (default max_iterations), out[l] the result of
// solveEllipsoidPair(A[l], B[l], *n_guess[l]) bit for bit: the first
// iterations in AVX2 lanes, a line search or a long solve (few pairs) one
// at a time. Only where the processor has AVX2.
void solveEllipsoidPairs4(const EllipsoidRef A[4], const EllipsoidRef B[4],
                          const Vec3* const n_guess[4], EllipsoidSolve out[4]);
#endif

// Cold start: tries the centre line and the principal axes of both bodies
// (oriented towards B), refines the best few and returns the smallest f.
EllipsoidSolve solveEllipsoidPairCold(const EllipsoidShape& A, const EllipsoidShape& B,
                                      const Mat3& axes_A, const Mat3& axes_B);

// Ellipsoid against an infinite plane through `point` with unit normal
// `into_domain` (the side the particle lives on). Closed form:
//   delta_n = sqrt(m^T M m) - m.(c - q),  m = into_domain.
ContactGeometry ellipsoidPlane(const EllipsoidShape& E, const Vec3& point, const Vec3& into_domain);

// Ellipsoid against a circular cylinder of radius Rc about the line through
// `axis_point` along the unit `axis`, both infinite. `concave` = the
// particle is inside (trough wall), else outside (shaft). In the plane normal
// to the axis, with the projected centre c' and unit u(theta):
//   concave: delta_n = max_u [u.c' + sqrt(u^T M u)] - Rc   (farthest reach)
//   convex:  delta_n = Rc - max_u [u.c' - sqrt(u^T M u)]   (nearest approach)
// solved by Newton in theta. The normal points from the particle to the wall.
// R*: relative principal curvatures 1/R_g -+ 1/Rc (around) and 1/R_g (along).
// `start`, if given, is a direction from the axis towards the particle
// (world frame) to start the Newton iteration from, such as the last
// solution's for a nearby axis.
ContactGeometry ellipsoidCylinder(const EllipsoidShape& E, const Vec3& axis_point, const Vec3& axis,
                                  double Rc, bool concave, const Vec3* start = nullptr);

}  // namespace ustir::core
