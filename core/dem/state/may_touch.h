// The pair pass's first test, shared with the staleness test: false when
// spheres sa < sb (or, for ellipsoids, the two bodies' bounding spheres of
// radius bound_radius, m) are apart now by more than margin (m; the
// contact law's gate, WorldState::gate_margin).
#pragma once

#include <cstddef>

#include "core/dem/geometry/sphere_pair.h"
#include "core/dem/state/bodies.h"
#include "core/dem/state/spheres.h"

namespace ustir::core {

template <typename Shape>
inline bool mayTouch(const Bodies& b, const Spheres& sp, double bound_radius, std::size_t sa,
                     std::size_t sb, double margin) {
  if constexpr (Shape::kEllipsoid) {
    const double reach = 2.0 * bound_radius + margin;
    return (b.x[sb] - b.x[sa]).squaredNorm() < reach * reach;
  } else {
    return spheresMayTouch(toV3T(sp.sx[sa]), toV3T(sp.sx[sb]), radiusOf<Shape>(sp, sa),
                           radiusOf<Shape>(sp, sb), margin);
  }
}

}  // namespace ustir::core
