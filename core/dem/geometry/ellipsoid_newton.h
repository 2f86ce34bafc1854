// The Newton iteration of the ellipsoid pair solve (ellipsoid.h), written
// once for a scalar type T that is double (one pair) or lanes::V (four
// pairs side by side), in the operations and order of lanes.h: four lanes
// give the bits one pair gives. solveEllipsoidPair runs it on double;
// solveEllipsoidPairs4 runs the first iterations of four warm starts in
// lanes and hands any pair that needs a line search or more iterations to
// the scalar loop, from the state it has reached, so each pair's result
// is the scalar solve's.
//
// Symbols as in ellipsoid.h: f(n) = n.r + sqrt(n^T M_A n) + sqrt(n^T M_B n)
// on the unit sphere, r = c_A - c_B (m); s = sqrt(n^T M n) (m) and its
// reciprocal i = 1/s per body; g = r + M_A n i_A + M_B n i_B, the gradient
// of f's degree-1 homogeneous extension (dimensionless); its tangential
// part g - (g.n) n vanishes at the minimum.
#pragma once

#include "core/dem/geometry/contact_geometry.h"

// 32-byte vectors by value: these functions are always inlined (lanes.h).
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wpsabi"

namespace ustir::core::newton {

using lanes::V3T;

// A body's centre (m) and shape matrix M (m^2), column-major as Eigen
// stores it (m[3 j + i] = M(i, j)).
template <typename T>
struct BodyOf {
  V3T<T> c;
  T m[9];
};

// M x, in the order (M(i,0) x + M(i,1) y) + M(i,2) z.
template <typename T>
[[gnu::always_inline]] inline V3T<T> apply(const T* m, const V3T<T>& x) {
  return {m[0] * x.x + m[3] * x.y + m[6] * x.z, m[1] * x.x + m[4] * x.y + m[7] * x.z,
          m[2] * x.x + m[5] * x.y + m[8] * x.z};
}

template <typename T>
[[gnu::always_inline]] inline V3T<T> unit(const V3T<T>& x) {
  return x * (1.0 / lanes::sqrt(lanes::squaredNorm(x)));
}

// The guess made a unit vector; one within 1e-15 of unit length already
// (a warm start: the last solve's normal) is taken as it is, the round-off
// a normalisation would change.
template <typename T>
[[gnu::always_inline]] inline V3T<T> unitGuess(const V3T<T>& x) {
  const T n2 = lanes::squaredNorm(x);
  const T off = n2 - 1.0;
  const auto is_unit = lanes::select(off < 0.0, -off, off) < 1e-15;
  if (lanes::all(is_unit)) return x;
  return lanes::select(is_unit, x, unit(x));
}

// f and its gradient at the unit n, with what the Hessian and the
// geometry reuse: each body's s once and its reciprocal once.
template <typename T>
struct EvalOf {
  T f;
  V3T<T> g;
  V3T<T> An, Bn;  // M_A n, M_B n (m^2)
  T sA, sB;       // (m)
  T iA, iB;       // 1/sA, 1/sB (1/m)
};

template <typename T>
[[gnu::always_inline]] inline EvalOf<T> eval(const BodyOf<T>& A, const BodyOf<T>& B,
                                             const V3T<T>& r, const V3T<T>& n) {
  EvalOf<T> e;
  e.An = apply(A.m, n);
  e.Bn = apply(B.m, n);
  e.sA = lanes::sqrt(lanes::dot(n, e.An));
  e.sB = lanes::sqrt(lanes::dot(n, e.Bn));
  e.iA = 1.0 / e.sA;
  e.iB = 1.0 / e.sB;
  e.f = lanes::dot(n, r) + e.sA + e.sB;
  e.g = (r + e.An * e.iA) + e.Bn * e.iB;
  return e;
}

template <typename T>
[[gnu::always_inline]] inline EvalOf<T> select(const decltype(T{} < T{}) & c, const EvalOf<T>& a,
                                               const EvalOf<T>& b) {
  EvalOf<T> e;
  e.f = lanes::select(c, a.f, b.f);
  e.g = lanes::select(c, a.g, b.g);
  e.An = lanes::select(c, a.An, b.An);
  e.Bn = lanes::select(c, a.Bn, b.Bn);
  e.sA = lanes::select(c, a.sA, b.sA);
  e.sB = lanes::select(c, a.sB, b.sB);
  e.iA = lanes::select(c, a.iA, b.iA);
  e.iB = lanes::select(c, a.iB, b.iB);
  return e;
}

// The squared tangential gradient |g - (g.n) n|^2 at (n, e).
template <typename T>
[[gnu::always_inline]] inline T tangentialGradient2(const V3T<T>& n, const EvalOf<T>& e) {
  return lanes::squaredNorm(e.g - lanes::dot(e.g, n) * n);
}

// One iteration's Newton step from (n, e), not yet converged: the step in
// the tangent plane (unit-free, radians to first order), its squared
// length tn2 and the squared tangential gradient gt2 it starts from.
template <typename T>
struct StepOf {
  V3T<T> step;
  T tn2, gt2;
};

// The reduced Hessian on the sphere, E^T (H - f I) E, H the Hessian of the
// homogeneous extension (M/s - (M n)(M n)^T / s^3 for each body), on a
// tangent basis (e1, e2): e_i^T H e_j = (e_i.M e_j) i - (e_i.M n)(e_j.M n) i^3.
// A Levenberg shift where it is not positive definite (far from the
// minimum, or on a saddle) keeps the step a descent direction; a trust
// region of about 30 degrees bounds it. size: the two bodies' sqrt(tr M)
// (m), for the shift's floor.
template <typename T>
[[gnu::always_inline]] inline StepOf<T> newtonStep(const BodyOf<T>& A, const BodyOf<T>& B,
                                                   const V3T<T>& n, const EvalOf<T>& e,
                                                   const T& gt2, const T& size) {
  // Any orthonormal pair perpendicular to n: n x (x or y), whichever is
  // farther from n.
  const auto use_x = lanes::select(n.x < 0.0, -n.x, n.x) < 0.6;
  const T one = lanes::splat<T>(1.0), zero = lanes::splat<T>(0.0);
  const V3T<T> helper{lanes::select(use_x, one, zero), lanes::select(use_x, zero, one), zero};
  const V3T<T> e1 = unit(lanes::cross(n, helper));
  const V3T<T> e2 = lanes::cross(n, e1);
  const T g1 = lanes::dot(e1, e.g), g2 = lanes::dot(e2, e.g);
  const V3T<T> Ae1 = apply(A.m, e1), Ae2 = apply(A.m, e2);
  const V3T<T> Be1 = apply(B.m, e1), Be2 = apply(B.m, e2);
  const T a1 = lanes::dot(e1, e.An), a2 = lanes::dot(e2, e.An);
  const T b1 = lanes::dot(e1, e.Bn), b2 = lanes::dot(e2, e.Bn);
  const T iA3 = e.iA * e.iA * e.iA, iB3 = e.iB * e.iB * e.iB;
  T h11 = (((lanes::dot(e1, Ae1) * e.iA - a1 * a1 * iA3) + lanes::dot(e1, Be1) * e.iB) -
           b1 * b1 * iB3) -
          e.f;
  T h22 = (((lanes::dot(e2, Ae2) * e.iA - a2 * a2 * iA3) + lanes::dot(e2, Be2) * e.iB) -
           b2 * b2 * iB3) -
          e.f;
  const T h12 =
      ((lanes::dot(e1, Ae2) * e.iA - a1 * a2 * iA3) + lanes::dot(e1, Be2) * e.iB) - b1 * b2 * iB3;
  const T tr = h11 + h22, det = h11 * h22 - h12 * h12;
  const T disc = 0.25 * tr * tr - det;
  const T lambda_min = 0.5 * tr - lanes::sqrt(lanes::select(disc > 0.0, disc, zero));
  const T floor = 1e-3 * size;
  const T shift = lanes::select(lambda_min < floor, floor - lambda_min, zero);
  h11 = h11 + shift;
  h22 = h22 + shift;
  const T inv_det = 1.0 / (h11 * h22 - h12 * h12);  // > 0 after the shift
  T t1 = -(h22 * g1 - h12 * g2) * inv_det;
  T t2 = -(h11 * g2 - h12 * g1) * inv_det;
  const T tn2_full = t1 * t1 + t2 * t2;
  const auto clip = tn2_full > 0.25;
  if (lanes::any(clip)) {  // (x 1 is exact: the other lanes keep their bits)
    const T shrink =
        lanes::select(clip, 0.5 / lanes::sqrt(lanes::select(clip, tn2_full, one)), one);
    t1 = t1 * shrink;
    t2 = t2 * shrink;
  }
  StepOf<T> s;
  s.step = t1 * e1 + t2 * e2;
  s.tn2 = lanes::select(clip, lanes::splat<T>(0.25), tn2_full);
  s.gt2 = gt2;
  return s;
}

// The line search's test of the point n + alpha step: accepted on a
// decrease of f or, where f is flat to round-off (within ~sqrt(eps) of the
// minimum), a halving of the tangential gradient.
template <typename T>
struct TrialOf {
  V3T<T> n;
  EvalOf<T> e;
  decltype(T{} < T{}) better;
};

template <typename T>
[[gnu::always_inline]] inline TrialOf<T> trial(const BodyOf<T>& A, const BodyOf<T>& B,
                                               const V3T<T>& r, const V3T<T>& n, const T& f,
                                               const StepOf<T>& s, const T& alpha) {
  TrialOf<T> t;
  t.n = unit(n + alpha * s.step);
  t.e = eval(A, B, r, t.n);
  t.better = (t.e.f < f) | (tangentialGradient2(t.n, t.e) < 0.25 * s.gt2);
  return t;
}

// The converged pair's contact geometry: the normal n from A to B, the
// overlap f (m), the point midway between the two support points (m) and
// R* from each body's Gaussian radius abc / s^2 (m), abc_A and abc_B the
// products of their semi-axes (m^3).
template <typename T>
[[gnu::always_inline]] inline ContactGeometryOf<T> finish(const BodyOf<T>& A, const BodyOf<T>& B,
                                                          const T& abc_A, const T& abc_B,
                                                          const V3T<T>& n, const EvalOf<T>& e) {
  ContactGeometryOf<T> c;
  c.normal = n;
  c.overlap = e.f;
  const V3T<T> pA = A.c + e.An * e.iA;  // A's surface point deepest towards B
  const V3T<T> pB = B.c - e.Bn * e.iB;  // B's surface point deepest towards A
  c.point = lanes::splat<T>(0.5) * (pA + pB);
  const T RA = abc_A * (e.iA * e.iA);
  const T RB = abc_B * (e.iB * e.iB);
  c.R_eff = RA * RB / (RA + RB);
  return c;
}

}  // namespace ustir::core::newton

#pragma GCC diagnostic pop
