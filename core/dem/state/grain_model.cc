#include "core/dem/state/grain_model.h"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace ustir::core {

GrainModel makeGrainModel(const SceneDef& s) {
  GrainModel g;
  const Vec3 ax = s.semi_axes;
  const double a = ax.x(), b = ax.y(), c = ax.z();
  const double volume = 4.0 / 3.0 * std::numbers::pi * a * b * c;
  g.mass = s.particle_material.density_kg_m3 * volume;
  g.minor_semi_axis = ax.minCoeff();
  switch (s.shape.kind) {
    case ShapeKind::kSphere: {
      const double r = std::cbrt(a * b * c);  // equal volume
      g.inertia = Vec3::Constant(0.4 * g.mass * r * r);
      g.sub_offset = {Vec3::Zero()};
      g.sub_radius = {r};
      g.bound_radius = r;
      g.n_sub = 1;
      break;
    }
    case ShapeKind::kMultisphere:
    case ShapeKind::kEllipsoid: {
      g.inertia = Vec3(g.mass * (b * b + c * c) / 5.0, g.mass * (a * a + c * c) / 5.0,
                       g.mass * (a * a + b * b) / 5.0);
      if (s.shape.kind == ShapeKind::kEllipsoid) {
        g.sub_offset = {Vec3::Zero()};
        g.bound_radius = ax.maxCoeff();
        g.sub_radius = {g.bound_radius};
        g.n_sub = 1;
      } else {
        // N spheres along the long (x) axis, centres evenly spaced over
        // [-(a - c_min), a - c_min], each the largest sphere inscribed in the
        // ellipsoid at its centre: r(x) = c_min sqrt(1 - x^2 / (a^2 - c_min^2)).
        const int N = s.shape.spheres;
        const double cm = std::min(b, c);
        const double span = a - cm;
        g.n_sub = N;
        for (int k = 0; k < N; ++k) {
          const double xk = -span + 2.0 * span * k / (N - 1);
          const double r =
              a > cm ? cm * std::sqrt(std::max(0.0, 1.0 - xk * xk / (a * a - cm * cm))) : cm;
          g.sub_offset.emplace_back(xk, 0.0, 0.0);
          g.sub_radius.push_back(r);
        }
        g.bound_radius = a;
      }
      break;
    }
  }
  // Exact equality: the spheroid's and the clump's I_y and I_z are the
  // same expression of b = c.
  g.symmetric_top = g.inertia.y() == g.inertia.z();
  return g;
}

}  // namespace ustir::core
