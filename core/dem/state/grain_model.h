// What every grain of a scene shares: its mass, principal moments and the
// spheres a shape model places in it (state/shape.h). Computed once per
// scene from the grain's semi-axes and density.
#pragma once

#include <vector>

#include "core/dem/scene.h"

namespace ustir::core {

struct GrainModel {
  double mass = 0;              // kg
  Vec3 inertia = Vec3::Zero();  // principal, body frame (kg m^2)
  double minor_semi_axis = 0;   // m
  double bound_radius = 0;      // m, largest semi-axis (ellipsoid) or sphere radius
  // Body-frame offsets of the spheres (one for a sphere or an ellipsoid;
  // a clump's on its x axis) and their radii (m); an ellipsoid's is its
  // bounding radius.
  std::vector<Vec3> sub_offset;
  std::vector<double> sub_radius;
  int n_sub = 1;
  // I_y = I_z: free rotation in closed form (integrate/kick_drift.h).
  bool symmetric_top = false;
};

GrainModel makeGrainModel(const SceneDef& scene);

}  // namespace ustir::core
