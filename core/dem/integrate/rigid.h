// The rigid-body formulas of the step (free rotation, rotation matrix,
// angular velocity), written once for a scalar type T: double, one body, on
// Eigen's storage (a Quat's coeffs x, y, z, w; a Mat3 column by column), or
// lanes::V, four bodies side by side (integrate/kick_drift.h's AVX2 integration). Each is
// written in the operations and the order in which Eigen 3.4 evaluates the
// same formula on x86-64 (its SSE2 quaternion product, Geometry_SIMD.h; its
// 3x3 matrix-vector products: rows 0 and 1 (a + b) + c, row 2 a + (b + c)),
// so the engine's state is the same bit for bit as it was with the Eigen
// expressions, and the same with either T. No fused multiply-add (see
// lanes.h).
#pragma once

#include <cmath>

#include "core/dem/lanes.h"

// With T = lanes::V these pass 32-byte vectors by value (see lanes.h): they
// are always inlined into code compiled for AVX2.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wpsabi"

namespace ustir::core::rigid {

// sin and cos of a small rotation angle: the Taylor series to x^7 (sin)
// and x^8 (cos) is exact to round-off for |x| < 1e-2 (the usual omega dt;
// the first omitted terms are below 1e-21 relative) and much cheaper. The
// coefficients are folded to constants so the polynomials are multiplies
// only (without -ffast-math the compiler keeps x / 6.0 a division).
// The series as functions of x^2: sin(x) = x + x x^2 sinTail(x^2),
// cos(x) = cosSeries(x^2).
template <typename T>
[[gnu::always_inline]] inline T sinTail(T x2) {
  constexpr double s3 = -1.0 / 6, s5 = 1.0 / 120, s7 = -1.0 / 5040;
  return s3 + x2 * (s5 + x2 * s7);
}
template <typename T>
[[gnu::always_inline]] inline T cosSeries(T x2) {
  constexpr double c2 = -1.0 / 2, c4 = 1.0 / 24, c6 = -1.0 / 720, c8 = 1.0 / 40320;
  return 1.0 + x2 * (c2 + x2 * (c4 + x2 * (c6 + x2 * c8)));
}

// s = sin x, c = cos x.
inline void sinCos(double x, double& s, double& c) {
  if (std::abs(x) < 1e-2) {
    const double x2 = x * x;
    s = x + x * x2 * sinTail(x2);
    c = cosSeries(x2);
  } else {
    s = std::sin(x);
    c = std::cos(x);
  }
}

// sinc = sin(x) / x, c = cos x, from x2 = x^2: series in x^2, so the usual
// small angle takes no square root and no division.
inline void sincCos(double x2, double& sinc, double& c) {
  if (x2 < 1e-4) {  // |x| < 1e-2: exact to round-off, as sinCos
    sinc = 1.0 + x2 * sinTail(x2);
    c = cosSeries(x2);
  } else {
    const double x = std::sqrt(x2);
    sinc = std::sin(x) / x;
    c = std::cos(x);
  }
}

#if USTIR_HAVE_LANES
// For the lanes where `done` is false: (a, b)[l] = f(x[l]), f the scalar
// function.
template <typename F>
[[gnu::always_inline]] inline void scalarWhereNot(const lanes::Mask& done, const lanes::V& x,
                                                  lanes::V& a, lanes::V& b, F&& f) {
  if (const int m = lanes::signMask(done); m != 0xf) [[unlikely]]
    for (int l = 0; l < lanes::kWidth; ++l)
      if (!((m >> l) & 1)) {
        double al, bl;
        f(x[l], al, bl);
        a[l] = al;
        b[l] = bl;
      }
}

// The same, lane by lane: the series where the scalar code takes it, on a
// zero operand elsewhere (no floating-point exception the scalar code would
// not raise), and those lanes then from the scalar function.
[[gnu::always_inline]] inline void sinCos(lanes::V x, lanes::V& s, lanes::V& c) {
  const lanes::Mask small = (x < 1e-2) & (x > -1e-2);
  const lanes::V xs = small ? x : lanes::V{};
  const lanes::V x2 = xs * xs;
  s = xs + xs * x2 * sinTail(x2);
  c = cosSeries(x2);
  scalarWhereNot(small, x, s, c, [](double v, double& sv, double& cv) { sinCos(v, sv, cv); });
}
[[gnu::always_inline]] inline void sincCos(lanes::V x2, lanes::V& sinc, lanes::V& c) {
  const lanes::Mask small = x2 < 1e-4;
  const lanes::V xs = small ? x2 : lanes::V{};
  sinc = 1.0 + xs * sinTail(xs);
  c = cosSeries(xs);
  scalarWhereNot(small, x2, sinc, c, [](double v, double& sv, double& cv) { sincCos(v, sv, cv); });
}
#endif

// out = a b for quaternions stored x, y, z, w: Eigen's SSE2 product
// (Geometry_SIMD.h), term for term.
template <typename T>
[[gnu::always_inline]] inline void quatProduct(const T* a, const T* b, T* out) {
  const T ax = a[0], ay = a[1], az = a[2], aw = a[3];
  const T bx = b[0], by = b[1], bz = b[2], bw = b[3];
  out[0] = (aw * bx + ay * bz) - (az * by - ax * bw);
  out[1] = (aw * by + ay * bw) + (az * bx - ax * bz);
  out[2] = (aw * bz - ay * bx) + (az * bw + ax * by);
  out[3] = (aw * bw - ay * by) - (az * bz + ax * bx);
}

// One factor of the splitting: an exact rotation by theta = tau L_b,k / I_k
// about body axis k (inv_Ik = 1 / I_k), applied to q (q <- q dq, dq having
// only the scalar and the k-th vector part) and to L_b (the other two
// components turn by -theta). Axis k is a template argument so the
// quaternion product has its 8 non-zero terms written out.
template <int k, typename T>
[[gnu::always_inline]] inline void turnAbout(T* q, T* Lb, double inv_Ik, double tau) {
  constexpr int i = (k + 1) % 3, j = (k + 2) % 3;
  const T theta = tau * Lb[k] * inv_Ik;
  T s, c;
  sinCos(0.5 * theta, s, c);
  // q dq with dq = (c, s e_k): w' = c w - s v_k; v' = c v + s (w e_k + v x e_k).
  const T w = q[3], vk = q[k], vi = q[i], vj = q[j];
  q[3] = c * w - s * vk;
  q[k] = c * vk + s * w;
  q[i] = c * vi + s * vj;                            // (v x e_k)_i = v_j
  q[j] = c * vj - s * vi;                            // (v x e_k)_j = -v_i
  const T two_sc = 2.0 * s * c, cc = c * c - s * s;  // sin, cos of theta
  const T Li = Lb[i], Lj = Lb[j];
  Lb[i] = cc * Li + two_sc * Lj;
  Lb[j] = -two_sc * Li + cc * Lj;
}

// Free rotation over dt of a symmetric top, I_y = I_z = I_t across its
// symmetry axis body x, in closed form (Landau & Lifshitz, Mechanics, sec.
// 33): the body turns about the fixed space vector L at |L| / I_t while
// turning about its own axis at Omega = L_b,x (1/I_x - 1/I_t), so
//   R(t + dt) = rot(L, |L| dt / I_t) R(t) rot(e_x, Omega dt),
// i.e. q <- q rot(L_b, |L| dt / I_t) rot(e_x, Omega dt), and L_b turns
// about body x by -Omega dt. Exact for any dt (no splitting error), and two
// rotations where the splitting takes five. The grains of the reference
// scene (prolate spheroids, clumps of spheres along x) are symmetric tops.
// inv_I: the inverse principal moments (1/(kg m^2)).
template <typename T>
[[gnu::always_inline]] inline void freeRotationSymmetric(T* q, T* Lb, const double* inv_I,
                                                         double dt) {
  // rot(L_b, |L| dt / I_t) = (cos x, sin(x) / |L| L_b), x = h |L|.
  const double h = 0.5 * inv_I[1] * dt;
  const T x2 = h * h * ((Lb[0] * Lb[0] + Lb[1] * Lb[1]) + Lb[2] * Lb[2]);
  T sinc, c;
  sincCos(x2, sinc, c);
  const T k = h * sinc;
  const T turn[4] = {k * Lb[0], k * Lb[1], k * Lb[2], c};
  T turned[4];
  quatProduct(q, turn, turned);
  // The spin about x: turnAbout's theta = tau L_b,x (1/I_x - 1/I_t).
  turnAbout<0>(turned, Lb, inv_I[0] - inv_I[1], dt);
  // Back to unit length by one Newton step for 1/sqrt(|q|^2) about 1: the
  // products of unit quaternions drift by round-off only (|q|^2 - 1 ~ 1e-16),
  // which this removes to O(1e-32), without a square root or a division.
  const T n2 = (turned[0] * turned[0] + turned[2] * turned[2]) +
               (turned[1] * turned[1] + turned[3] * turned[3]);
  const T f = 0.5 * (3.0 - n2);
  for (int m = 0; m < 4; ++m) q[m] = turned[m] * f;
}

// R (column by column) of the unit quaternion q: Eigen's toRotationMatrix.
template <typename T>
[[gnu::always_inline]] inline void rotationMatrix(const T* q, T* R) {
  const T tx = 2.0 * q[0], ty = 2.0 * q[1], tz = 2.0 * q[2];
  const T twx = tx * q[3], twy = ty * q[3], twz = tz * q[3];
  const T txx = tx * q[0], txy = ty * q[0], txz = tz * q[0];
  const T tyy = ty * q[1], tyz = tz * q[1], tzz = tz * q[2];
  R[0] = 1.0 - (tyy + tzz);
  R[1] = txy + twz;
  R[2] = txz - twy;
  R[3] = txy - twz;
  R[4] = 1.0 - (txx + tzz);
  R[5] = tyz + twx;
  R[6] = txz + twy;
  R[7] = tyz - twx;
  R[8] = 1.0 - (txx + tyy);
}

// out = R^T a.
template <typename T>
[[gnu::always_inline]] inline void transposedTimes(const T* R, const T* a, T* out) {
  for (int j = 0; j < 3; ++j)
    out[j] = (R[3 * j] * a[0] + R[3 * j + 1] * a[1]) + R[3 * j + 2] * a[2];
}

// out = R a, in Eigen's order (rows 0 and 1 are one packet of two).
template <typename T>
[[gnu::always_inline]] inline void times(const T* R, const T* a, T* out) {
  out[0] = (R[0] * a[0] + R[3] * a[1]) + R[6] * a[2];
  out[1] = (R[1] * a[0] + R[4] * a[1]) + R[7] * a[2];
  out[2] = R[2] * a[0] + (R[5] * a[1] + R[8] * a[2]);
}

// From the orientation q and the angular momentum L (kg m^2/s), R and the
// angular velocity omega = R diag(1/I) R^T L (rad/s); I the principal
// moments (kg m^2).
template <typename T>
[[gnu::always_inline]] inline void rotationAndSpin(const T* q, const T* L, const double* I, T* R,
                                                   T* omega) {
  rotationMatrix(q, R);
  T Lb[3];
  transposedTimes(R, L, Lb);
  const T w[3] = {Lb[0] / I[0], Lb[1] / I[1], Lb[2] / I[2]};
  times(R, w, omega);
}

// What stage 1 of a symmetric top's step needs: dt and its half (s), the
// inverse mass (1/kg), gravity (m/s^2), the principal moments and their
// inverses.
struct TopStep {
  double dt = 0.0, h = 0.0, inv_m = 0.0;
  double g[3] = {0.0, 0.0, 0.0};
  double I[3] = {0.0, 0.0, 0.0}, inv_I[3] = {0.0, 0.0, 0.0};
};

// Stage 1 of the step for a symmetric top: the first half kick of v and L
// by the force F (N) and torque Tq (N m), the drift of x, the free rotation
// of q over dt, and R and omega of the new orientation (R on entry: the
// old orientation's).
template <typename T>
[[gnu::always_inline]] inline void kickDriftTop(const TopStep& k, const T* F, const T* Tq, T* x,
                                                T* v, T* L, T* q, T* R, T* omega) {
  for (int c = 0; c < 3; ++c) v[c] = v[c] + (F[c] * k.inv_m + k.g[c]) * k.h;
  for (int c = 0; c < 3; ++c) L[c] = L[c] + Tq[c] * k.h;
  for (int c = 0; c < 3; ++c) x[c] = x[c] + v[c] * k.dt;
  T Lb[3];
  transposedTimes(R, L, Lb);
  freeRotationSymmetric(q, Lb, k.inv_I, k.dt);
  rotationAndSpin(q, L, k.I, R, omega);
}

}  // namespace ustir::core::rigid

#pragma GCC diagnostic pop
