// The shape models, as compile-time policies of the step, and the indexing
// of a body's spheres. A body is "spheres": one for a sphere (its own) and
// an ellipsoid (its bounding sphere), n_sub for a multisphere clump; body
// i's are [i * per, (i + 1) * per), so a clump's spheres are consecutive.
#pragma once

#include <cstddef>

namespace ustir::core {

struct SpherePolicy {
  static constexpr bool kRotates = false;  // isotropic: no orientation needed
  static constexpr bool kEllipsoid = false;
  static constexpr const char* kName = "sphere";
};
struct ClumpPolicy {
  static constexpr bool kRotates = true;
  static constexpr bool kEllipsoid = false;
  static constexpr const char* kName = "multisphere";
};
struct EllipsoidPolicy {
  static constexpr bool kRotates = true;
  static constexpr bool kEllipsoid = true;
  static constexpr const char* kName = "ellipsoid";
};

// A clump: several spheres per body, each with its own radius.
template <typename Shape>
inline constexpr bool kIsClump = Shape::kRotates && !Shape::kEllipsoid;

}  // namespace ustir::core
