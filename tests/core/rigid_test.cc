// The rigid-body formulas of core/dem/integrate/rigid.h: the same bits as the Eigen
// expressions they stand for, and the same bits from four AVX2 lanes as
// from the scalar code, on random bodies (tolerance: none, the doubles are
// compared exactly; the engine's state hashes depend on it).
#include "core/dem/integrate/rigid.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <random>

#include "core/dem/world.h"

#pragma GCC diagnostic ignored "-Wpsabi"

namespace ustir::core {
namespace {

using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;
using Quat = Eigen::Quaterniond;

Quat randomUnitQuat(std::mt19937_64& rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  return Quat(n(rng), n(rng), n(rng), n(rng)).normalized();
}

// Eigen 3.4, x86-64: its SSE2 quaternion product (Geometry_SIMD.h),
// toRotationMatrix (Quaternion.h) and 3x3 matrix-vector products.
TEST(Rigid, FormulasGiveEigensResultsBitForBit) {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int n = 0; n < 100000; ++n) {
    const Quat a = randomUnitQuat(rng), b = randomUnitQuat(rng);
    const Quat ab = a * b;
    double out[4];
    rigid::quatProduct(a.coeffs().data(), b.coeffs().data(), out);
    for (int c = 0; c < 4; ++c) ASSERT_EQ(out[c], ab.coeffs()[c]) << "q p, coefficient " << c;

    const Mat3 R_eigen = a.toRotationMatrix();
    Mat3 R;
    rigid::rotationMatrix(a.coeffs().data(), R.data());
    for (int c = 0; c < 9; ++c) ASSERT_EQ(R.data()[c], R_eigen.data()[c]) << "R, entry " << c;

    const Mat3 M = Mat3::NullaryExpr([&](Eigen::Index, Eigen::Index) { return u(rng); });
    const Vec3 v(u(rng), u(rng), u(rng));
    const Vec3 Mtv = M.transpose() * v, Mv = M * v;
    double t[3], m[3];
    rigid::transposedTimes(M.data(), v.data(), t);
    rigid::times(M.data(), v.data(), m);
    for (int c = 0; c < 3; ++c) {
      ASSERT_EQ(t[c], Mtv[c]) << "M^T v, row " << c;
      ASSERT_EQ(m[c], Mv[c]) << "M v, row " << c;
    }
  }
}

#if USTIR_HAVE_LANES
struct Body {
  double F[3], T[3], x[3], v[3], L[3], q[4], R[9], omega[3];
};

// Four bodies at once (compiled for AVX2, as the engine's lanes are).
[[gnu::target("avx2")]] void kickDriftFour(const rigid::TopStep& k, Body* b) {
  using lanes::V;
  auto load = [&](auto field, int n, V* out) {
    for (int c = 0; c < n; ++c)
      out[c] = V{(b[0].*field)[c], (b[1].*field)[c], (b[2].*field)[c], (b[3].*field)[c]};
  };
  auto store = [&](auto field, int n, const V* in) {
    for (int l = 0; l < 4; ++l)
      for (int c = 0; c < n; ++c) (b[l].*field)[c] = in[c][l];
  };
  V F[3], T[3], x[3], v[3], L[3], q[4], R[9], omega[3];
  load(&Body::F, 3, F);
  load(&Body::T, 3, T);
  load(&Body::x, 3, x);
  load(&Body::v, 3, v);
  load(&Body::L, 3, L);
  load(&Body::q, 4, q);
  load(&Body::R, 9, R);
  rigid::kickDriftTop(k, F, T, x, v, L, q, R, omega);
  store(&Body::x, 3, x);
  store(&Body::v, 3, v);
  store(&Body::L, 3, L);
  store(&Body::q, 4, q);
  store(&Body::R, 9, R);
  store(&Body::omega, 3, omega);
}

// The lanes take the small-angle series where the scalar code does and the
// scalar sin and cos elsewhere: spins from 1e-3 to 1e3 times the usual
// rate, so both happen, mixed within one set of four.
TEST(Rigid, LanesGiveTheScalarStepBitForBit) {
  if (!contactKernelSupported(ContactKernel::kAvx2)) GTEST_SKIP() << "no AVX2 on this processor";
  // A prolate grain (I_y = I_z) of about the reference scene's rice grain
  // size: kg, kg m^2, s.
  rigid::TopStep k;
  k.dt = 1.1e-5;
  k.h = 0.5 * k.dt;
  const double mass = 2.3e-5;
  k.inv_m = 1.0 / mass;
  const double I[3] = {4.1e-12, 1.9e-11, 1.9e-11};
  for (int c = 0; c < 3; ++c) {
    k.I[c] = I[c];
    k.inv_I[c] = 1.0 / I[c];
  }
  k.g[2] = -9.81;
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> u(-1.0, 1.0), decades(-3.0, 3.0);
  int large_angles = 0;
  for (int n = 0; n < 20000; ++n) {
    Body four[4], one[4];
    for (Body& b : four) {
      const Quat q = randomUnitQuat(rng);
      for (int c = 0; c < 4; ++c) b.q[c] = q.coeffs()[c];
      rigid::rotationMatrix(b.q, b.R);
      // |omega| about 100 rad/s (a stirred grain) times 10^[-3, 3].
      const double spin = 100.0 * std::pow(10.0, decades(rng));
      for (int c = 0; c < 3; ++c) {
        b.F[c] = 1e-3 * u(rng);
        b.T[c] = 1e-7 * u(rng);
        b.x[c] = 0.1 * u(rng);
        b.v[c] = u(rng);
        b.L[c] = spin * I[c] * u(rng);
      }
      // freeRotationSymmetric's angle h |L| beyond the series' 1e-2.
      const double h = 0.5 * k.inv_I[1] * k.dt;
      large_angles += h * h * (b.L[0] * b.L[0] + b.L[1] * b.L[1] + b.L[2] * b.L[2]) >= 1e-4;
    }
    for (int l = 0; l < 4; ++l) one[l] = four[l];
    kickDriftFour(k, four);
    for (Body& b : one) rigid::kickDriftTop(k, b.F, b.T, b.x, b.v, b.L, b.q, b.R, b.omega);
    for (int l = 0; l < 4; ++l) {
      for (int c = 0; c < 3; ++c) {
        ASSERT_EQ(four[l].x[c], one[l].x[c]);
        ASSERT_EQ(four[l].v[c], one[l].v[c]);
        ASSERT_EQ(four[l].L[c], one[l].L[c]);
        ASSERT_EQ(four[l].omega[c], one[l].omega[c]);
      }
      for (int c = 0; c < 4; ++c) ASSERT_EQ(four[l].q[c], one[l].q[c]) << "body " << n << l;
      for (int c = 0; c < 9; ++c) ASSERT_EQ(four[l].R[c], one[l].R[c]);
    }
  }
  // Both branches were taken (the series below |x| = 1e-2, sin and cos above).
  EXPECT_GT(large_angles, 1000);
  EXPECT_LT(large_angles, 79000);
}
#endif

}  // namespace
}  // namespace ustir::core
