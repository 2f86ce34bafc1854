// Small scene builders shared by the physics tests.
#pragma once

#include <cmath>
#include <numbers>
#include <vector>

#include "core/dem/world.h"

namespace ustir::core::testing {

// Open space, no gravity, no walls; a 1 m box.
inline SceneDef emptyScene(const Vec3& semi_axes, ShapeKind kind) {
  SceneDef s;
  s.semi_axes = semi_axes;
  s.shape.kind = kind;
  s.gravity.setZero();
  s.domain_min = Vec3::Constant(-0.5);
  s.domain_max = Vec3::Constant(0.5);
  return s;
}

inline ContactParams frictionless(double e) {
  return ContactParams{e, 0.0, 0.0};
}

inline WallDef floorAt(double y) {
  WallDef w;
  w.name = "floor";
  PlaneWall p;
  p.point = Vec3(0, y, 0);
  p.normal = Vec3::UnitY();
  p.u_dir = Vec3::UnitX();
  p.v_dir = Vec3::UnitZ();
  w.shape = p;
  return w;
}

inline WallDef planeWall(const std::string& name, const Vec3& point, const Vec3& normal) {
  WallDef w;
  w.name = name;
  PlaneWall p;
  p.point = point;
  p.normal = normal.normalized();
  p.u_dir = p.normal.unitOrthogonal();
  p.v_dir = p.normal.cross(p.u_dir);
  w.shape = p;
  return w;
}

// A closed box [lo, hi] of six planes.
inline std::vector<WallDef> boxWalls(const Vec3& lo, const Vec3& hi) {
  std::vector<WallDef> w;
  for (int k = 0; k < 3; ++k) {
    Vec3 n = Vec3::Zero();
    n[k] = 1.0;
    w.push_back(planeWall("box-lo", lo, n));
    w.push_back(planeWall("box-hi", hi, -n));
  }
  return w;
}

inline Quat randomQuat(std::uint64_t& state) {
  auto uniform = [&]() {
    state = state * 6364136223846793005ull + 1442695040888963407ull;
    return static_cast<double>(state >> 11) * (1.0 / 9007199254740992.0);
  };
  // Shoemake's uniform random rotation.
  const double u1 = uniform(), u2 = uniform(), u3 = uniform();
  return Quat(std::sqrt(1 - u1) * std::sin(2 * std::numbers::pi * u2),
              std::sqrt(1 - u1) * std::cos(2 * std::numbers::pi * u2),
              std::sqrt(u1) * std::sin(2 * std::numbers::pi * u3),
              std::sqrt(u1) * std::cos(2 * std::numbers::pi * u3));
}

}  // namespace ustir::core::testing
