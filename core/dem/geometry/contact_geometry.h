// ContactGeometry: what a shape-pair kernel hands the force law (STYLE.md:
// geometry and force are separate, pure layers). Force laws read only this,
// relative velocities and parameters.
#pragma once

#include "core/dem/types.h"

namespace ustir::core {

struct ContactGeometry {
  Vec3 normal = Vec3::UnitX();  // unit, from body i towards body j (or the wall); dimensionless
  double overlap = 0.0;         // delta_n (m): > 0 in contact, < 0 is the gap
  Vec3 point = Vec3::Zero();    // contact point (m), world frame, midway between surfaces
  double R_eff = 0.0;           // R* (m): effective radius of curvature at the contact
};

}  // namespace ustir::core
