// Per-sphere state: a body's spheres (state/shape.h), their centres now
// and at the last rebuild of the lists, and for a clump, the body and
// radius of each.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "core/dem/state/shape.h"
#include "core/dem/types.h"

namespace ustir::core {

struct Spheres {
  std::vector<Vec3> sx;                   // centres (m)
  std::vector<Vec3> sx_built;             // centres at the last rebuild (m)
  std::vector<std::int32_t> sphere_body;  // clumps: the body of each sphere (s / n_sub)
  std::vector<double> sphere_radius;      // clumps: its radius (m)
  double radius = 0.0;                    // sphere, ellipsoid: the one sphere's radius (m)
  int per_body = 1;                       // spheres per body
  double inv_per_body = 1.0;              // clumps: 1 / per_body
};

// Sphere s's body.
template <typename Shape>
inline std::size_t bodyOf(const Spheres& sp, std::size_t s) {
  if constexpr (kIsClump<Shape>) {
    return static_cast<std::size_t>(sp.sphere_body[s]);
  } else {
    return s;
  }
}
// Spheres per body: body i's are [i * per, (i + 1) * per).
template <typename Shape>
inline std::size_t spheresPerBody(const Spheres& sp) {
  return static_cast<std::size_t>(kIsClump<Shape> ? sp.per_body : 1);
}
template <typename Shape>
inline double radiusOf(const Spheres& sp, std::size_t s) {
  if constexpr (kIsClump<Shape>) {
    return sp.sphere_radius[s];
  } else {
    return sp.radius;
  }
}

}  // namespace ustir::core
