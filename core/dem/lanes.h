// Four doubles side by side, for evaluating four sphere contacts at once
// (contact/pair_pass.h and integrate/kick_drift.h): GCC's vector extensions, one AVX instruction
// per operation. Only for code inlined in functions compiled for AVX2
// (gnu::target("avx2")), run where the processor has it.
//
// Every operation here is one IEEE operation per lane (add, subtract,
// multiply, divide, square root: each correctly rounded), and the sums are
// taken in the order Eigen takes them for a 3-vector ((x + y) + z), so four
// lanes give bit for bit what the scalar code gives for each contact. No
// fused multiply-add: the functions using these are compiled for AVX2,
// which does not include FMA, so the compiler cannot contract a * b + c.
//
// The 3-vector V3T<T> and the lane-wise helpers (sqrt, select, splat) are
// written for a scalar type T that is double (one contact; a comparison
// gives a bool) or V (four; a comparison gives a Mask), so a formula written
// once on them (contact_law.h, geometry/sphere_pair.h) is the same
// operations for both, and gives the same bits.
#pragma once

#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>

#if defined(__x86_64__)
#include <immintrin.h>  // declares the __builtin_ia32_*pd256 used below
#define USTIR_HAVE_LANES 1
#else
#define USTIR_HAVE_LANES 0
#endif

// A 32-byte vector passed by value in a function not compiled for AVX
// "changes the ABI" (-Wpsabi): these functions are always inlined and
// never cross a call boundary.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wpsabi"

namespace ustir::core::lanes {

// A 3-vector of T (x, y, z).
template <typename T>
struct V3T {
  T x, y, z;
};

template <typename T>
[[gnu::always_inline]] inline V3T<T> operator+(const V3T<T>& a, const V3T<T>& b) {
  return {a.x + b.x, a.y + b.y, a.z + b.z};
}
template <typename T>
[[gnu::always_inline]] inline V3T<T> operator-(const V3T<T>& a, const V3T<T>& b) {
  return {a.x - b.x, a.y - b.y, a.z - b.z};
}
template <typename T>
[[gnu::always_inline]] inline V3T<T> operator-(const V3T<T>& a) {
  return {-a.x, -a.y, -a.z};
}
template <typename T>
[[gnu::always_inline]] inline V3T<T> operator*(const T& s, const V3T<T>& a) {
  return {s * a.x, s * a.y, s * a.z};
}
template <typename T>
[[gnu::always_inline]] inline V3T<T> operator*(const V3T<T>& a, const T& s) {
  return {a.x * s, a.y * s, a.z * s};
}
template <typename T>
[[gnu::always_inline]] inline V3T<T> operator/(const V3T<T>& a, const T& s) {
  return {a.x / s, a.y / s, a.z / s};
}
// Eigen's order: (x + y) + z.
template <typename T>
[[gnu::always_inline]] inline T dot(const V3T<T>& a, const V3T<T>& b) {
  return a.x * b.x + a.y * b.y + a.z * b.z;
}
template <typename T>
[[gnu::always_inline]] inline T squaredNorm(const V3T<T>& a) {
  return dot(a, a);
}
// Eigen's cross product, term for term.
template <typename T>
[[gnu::always_inline]] inline V3T<T> cross(const V3T<T>& a, const V3T<T>& b) {
  return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}

// Lane-wise c ? a : b, c a comparison's result (bool, or a Mask). Both a
// and b are computed: where one of them would raise a floating-point
// exception that a branch avoids, its operands are selected first.
template <typename M, typename T>
[[gnu::always_inline]] inline T select(const M& c, const T& a, const T& b) {
  return c ? a : b;
}
template <typename M, typename T>
[[gnu::always_inline]] inline V3T<T> select(const M& c, const V3T<T>& a, const V3T<T>& b) {
  return {c ? a.x : b.x, c ? a.y : b.y, c ? a.z : b.z};
}

// v in every lane (0 + v is v exactly for v other than -0).
template <typename T>
[[gnu::always_inline]] inline T splat(double v) {
  return T{} + v;
}

[[gnu::always_inline]] inline double sqrt(double a) {
  return std::sqrt(a);
}

#if USTIR_HAVE_LANES

constexpr int kWidth = 4;
using V = double __attribute__((vector_size(32)));

// Lane-wise square root (vsqrtpd).
[[gnu::always_inline]] inline V sqrt(const V& a) {
  return __builtin_ia32_sqrtpd256(a);
}

// Lane l is f(l).
template <typename F>
[[gnu::always_inline]] inline V gather(F&& f) {
  return V{f(0), f(1), f(2), f(3)};
}

// A 3-vector per lane.
using V3 = V3T<V>;

// Lane l holds component 0, 1, 2 of a[index(l)], a an array of 3-vectors
// (Eigen's Vector3d: three contiguous doubles).
template <typename Vec, typename I>
[[gnu::always_inline]] inline V3 gather3(const Vec* a, I&& index) {
  return V3{gather([&](int l) { return a[index(l)][0]; }),
            gather([&](int l) { return a[index(l)][1]; }),
            gather([&](int l) { return a[index(l)][2]; })};
}

// Four records of doubles, record l at p + l * stride: out[c] holds
// field c (< n) of each, lane l record l.
template <int n>
[[gnu::always_inline]] inline void loadRecords(const double* p, std::size_t stride, V* out) {
  for (int c = 0; c < n; ++c)
    out[c] = gather([&](int l) { return p[static_cast<std::size_t>(l) * stride + c]; });
}
// The inverse: field c of record l from lane l of in[c].
template <int n>
[[gnu::always_inline]] inline void storeRecords(const V* in, double* p, std::size_t stride) {
  for (int l = 0; l < kWidth; ++l)
    for (int c = 0; c < n; ++c) p[static_cast<std::size_t>(l) * stride + c] = in[c][l];
}

// A lane-wise comparison's result: all bits set where true.
using Mask = decltype(V{} < V{});

// Bit l set where lane l of the comparison result c is true (vmovmskpd).
[[gnu::always_inline]] inline int signMask(const Mask& c) {
  return __builtin_ia32_movmskpd256(reinterpret_cast<V>(c));
}

// Whether any lane of c is true (for a branch that skips work no lane
// needs).
[[gnu::always_inline]] inline bool any(const Mask& c) {
  return signMask(c) != 0;
}

// Whether every lane of c is true.
[[gnu::always_inline]] inline bool all(const Mask& c) {
  return signMask(c) == (1 << kWidth) - 1;
}

#endif  // USTIR_HAVE_LANES

[[gnu::always_inline]] inline bool any(bool c) {
  return c;
}
[[gnu::always_inline]] inline bool all(bool c) {
  return c;
}

}  // namespace ustir::core::lanes

#pragma GCC diagnostic pop
