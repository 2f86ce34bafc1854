// Sphere against sphere: the contact geometry from the centres c_a, c_b
// (m) and radii r_a, r_b (m), written once for a scalar type T that is
// double (one pair) or lanes::V (four pairs, the AVX2 pair kernel, contact/pair_pass.h)
// in the same operations and order, so both give the same bits (lanes.h):
//   d = c_b - c_a, |d| = sqrt(d.d), n = d / |d| (from a towards b),
//   delta_n = r_a + r_b - |d|, point = c_a + (r_a - delta_n / 2) n (midway
//   between the surfaces), R* = r_a r_b / (r_a + r_b).
#pragma once

#include "core/dem/geometry/contact_geometry.h"
#include "core/dem/lanes.h"

// With T = lanes::V these pass 32-byte vectors by value (see lanes.h): they
// are always inlined into code compiled for AVX2.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wpsabi"

namespace ustir::core {

// The cheap test: whether the spheres may touch or come within a gap of
// margin (m), |d|^2 < (r_a + r_b + margin)^2 (a bool, or a lanes::Mask).
template <typename T>
[[gnu::always_inline]] inline auto spheresMayTouch(const lanes::V3T<T>& ca, const lanes::V3T<T>& cb,
                                                   const T& ra, const T& rb, double margin) {
  const T rr = ra + rb + margin;
  return lanes::squaredNorm(cb - ca) < rr * rr;
}

// The geometry; coincident centres (|d| = 0) have no normal.
template <typename T>
[[gnu::always_inline]] inline ContactGeometryOf<T> spherePairGeometry(const lanes::V3T<T>& ca,
                                                                      const lanes::V3T<T>& cb,
                                                                      const T& ra, const T& rb) {
  const lanes::V3T<T> d = cb - ca;
  const T dist = lanes::sqrt(lanes::squaredNorm(d));
  ContactGeometryOf<T> g;
  g.normal = d / dist;
  g.overlap = ra + rb - dist;
  g.point = ca + (ra - 0.5 * g.overlap) * g.normal;
  g.R_eff = ra * rb / (ra + rb);
  return g;
}

}  // namespace ustir::core

#pragma GCC diagnostic pop
