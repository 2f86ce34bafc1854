// ContactGeometry: what a shape-pair kernel hands the force law (docs/design.md, Engine structure:
// geometry and force are separate, pure layers). Force laws read only this,
// relative velocities and parameters.
#pragma once

#include "core/dem/lanes.h"
#include "core/dem/types.h"

namespace ustir::core {

struct ContactGeometry {
  Vec3 normal = Vec3::UnitX();  // unit, from body i towards body j (or the wall); dimensionless
  double overlap = 0.0;         // delta_n (m): > 0 in contact, < 0 is the gap
  Vec3 point = Vec3::Zero();    // contact point (m), world frame, midway between surfaces
  double R_eff = 0.0;           // R* (m): effective radius of curvature at the contact
};

// The same for a scalar type T (double, or lanes::V: four contacts), for
// the formulas written once for both (contact_law.h, sphere_pair.h).
template <typename T>
struct ContactGeometryOf {
  lanes::V3T<T> normal;
  T overlap;
  lanes::V3T<T> point;
  T R_eff;
};

// Between Eigen's vectors and lanes::V3T<double>: component for component.
inline lanes::V3T<double> toV3T(const Vec3& a) {
  return {a.x(), a.y(), a.z()};
}
inline Vec3 toVec3(const lanes::V3T<double>& a) {
  return Vec3(a.x, a.y, a.z);
}
inline ContactGeometryOf<double> geometryOf(const ContactGeometry& g) {
  return {toV3T(g.normal), g.overlap, toV3T(g.point), g.R_eff};
}
inline ContactGeometry toContactGeometry(const ContactGeometryOf<double>& g) {
  ContactGeometry out;
  out.normal = toVec3(g.normal);
  out.overlap = g.overlap;
  out.point = toVec3(g.point);
  out.R_eff = g.R_eff;
  return out;
}

}  // namespace ustir::core
