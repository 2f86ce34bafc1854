// Normal impacts as bench/restitution sets them up, for the restitution
// test (window_impulse_test.cc).
#pragma once

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "tests/physics/scene_helpers.h"

namespace ustir::core::testing {

struct Model {
  const char* name;
  ShapeKind kind;
  int spheres;
  bool pair;  // two grains head-on, else a grain onto a floor
};

inline constexpr Model kModels[] = {{"sphere", ShapeKind::kSphere, 1, false},
                                    {"sphere-sphere", ShapeKind::kSphere, 1, true},
                                    {"multisphere:5", ShapeKind::kMultisphere, 5, false},
                                    {"ellipsoid", ShapeKind::kEllipsoid, 1, false}};

// The measured restitution of one normal impact at speed v (m/s), as
// bench/restitution sets it up: no gravity, no friction, the grain's long
// axis along the normal (a clump or an ellipsoid lands on its tip), the
// contact's first step at `phase` (0..1) of a step. NaN if the run failed.
inline double measureRestitution(const Model& m, double e, double v, double fraction,
                                 double phase) {
  SceneDef s = emptyScene(Vec3(0.0035, 0.0014, 0.0014), m.kind);
  s.shape.spheres = m.spheres;
  s.particle_particle = frictionless(e);
  s.particle_wall = frictionless(e);
  s.rayleigh_fraction = fraction;
  const double dt = effectiveTimeStep(s);
  const double half =
      m.kind == ShapeKind::kSphere ? std::cbrt(s.semi_axes.prod()) : s.semi_axes.x();
  const Quat up = Quat::FromTwoVectors(Vec3::UnitX(), Vec3::UnitY());
  const double gap = (3.0 + phase) * v * dt;
  if (m.pair) {
    ParticleState a, b;
    a.position = Vec3(0, -half - 0.5 * gap, 0);
    a.velocity = Vec3(0, 0.5 * v, 0);
    b.position = Vec3(0, half + 0.5 * gap, 0);
    b.velocity = Vec3(0, -0.5 * v, 0);
    a.orientation = b.orientation = up;
    s.particles = {a, b};
  } else {
    s.walls.push_back(floorAt(0.0));
    ParticleState p;
    p.position = Vec3(0, half + gap, 0);
    p.velocity = Vec3(0, -v, 0);
    p.orientation = up;
    s.particles = {p};
  }
  auto world = World::create(s);
  if (!world.ok()) return std::nan("");
  SerialExecutor ex;
  bool touched = false;
  for (long n = 0; n < 1'000'000; ++n) {
    if (!world->step(ex).ok()) return std::nan("");
    const bool contact = world->stats().contacts + world->stats().wall_contacts > 0;
    touched |= contact;
    if (touched && !contact) {
      const double v_after =
          m.pair ? world->velocity(1).y() - world->velocity(0).y() : world->velocity(0).y();
      return v_after / v;
    }
  }
  return std::nan("");
}

// The largest |e_measured / e - 1| over the grid, and where.
struct Worst {
  double err = 0;
  std::string where;
};
inline Worst restitutionGrid(const std::vector<double>& es, const std::vector<double>& fractions,
                             const std::vector<double>& speeds, int phases) {
  Worst w;
  for (const Model& m : kModels)
    for (const double f : fractions)
      for (const double e : es)
        for (const double v : speeds)
          for (int ph = 0; ph < phases; ++ph) {
            const double got = measureRestitution(m, e, v, f, static_cast<double>(ph) / phases);
            const double err = std::isfinite(got) ? std::abs(got / e - 1.0) : 1e9;
            if (err > w.err) {
              w.err = err;
              w.where = std::string(m.name) + " dt/T_R=" + std::to_string(f) +
                        " e=" + std::to_string(e) + " v=" + std::to_string(v) +
                        " phase=" + std::to_string(ph);
            }
          }
  return w;
}

}  // namespace ustir::core::testing
