#include "core/study/tank.h"

#include <cmath>
#include <numbers>

namespace ustir::core {

std::vector<int> TankWallIndex::turning() const {
  std::vector<int> out{shaft};
  for (int k = 0; k < blade_count; ++k) out.push_back(first_blade + k);
  return out;
}

TankWallIndex tankWallIndex(const TankGeometry& tank) {
  TankWallIndex ix;
  int next = 5;
  ix.lid = tank.lid ? next++ : -1;
  ix.shaft = next++;
  ix.first_blade = next;
  ix.blade_count = tank.blade_count;
  ix.wall_count = next + tank.blade_count;
  return ix;
}

double shaftOmegaRadS(double rpm) {
  return rpm * 2.0 * std::numbers::pi / 60.0;
}

std::vector<WallDef> buildTankWalls(const TankGeometry& tank, double omega_rad_s,
                                    double side_wall_top_y_m) {
  const double R = tank.tank_radius_m, B = tank.tank_length_m;
  std::vector<WallDef> walls;
  {
    CylinderWall trough;
    trough.radius = R;
    trough.axial_min = 0.0;
    trough.axial_max = B;
    trough.concave = true;
    trough.keep_dir = -Vec3::UnitY();  // the lower half only: y <= 0
    walls.push_back({"trough", trough, {}});
  }
  for (const double sign : {-1.0, 1.0}) {
    PlaneWall side;
    side.point = Vec3(sign * R, 0.0, 0.0);
    side.normal = Vec3(-sign, 0.0, 0.0);
    side.u_dir = Vec3::UnitY();  // bounded to y in [0, top]
    side.u_min = 0.0;
    side.u_max = side_wall_top_y_m;
    side.v_dir = Vec3::UnitZ();
    walls.push_back({sign < 0 ? "side_neg_x" : "side_pos_x", side, {}});
  }
  for (const double z : {0.0, B}) {
    PlaneWall end;
    end.point = Vec3(0.0, 0.0, z);
    end.normal = z == 0.0 ? Vec3::UnitZ() : Vec3(-Vec3::UnitZ());
    end.u_dir = Vec3::UnitX();
    end.v_dir = Vec3::UnitY();
    walls.push_back({z == 0.0 ? "end_z0" : "end_zb", end, {}});
  }
  if (tank.lid) {
    PlaneWall lid;
    lid.point = Vec3(0.0, side_wall_top_y_m, 0.0);
    lid.normal = -Vec3::UnitY();
    lid.u_dir = Vec3::UnitX();
    lid.v_dir = Vec3::UnitZ();
    walls.push_back({"lid", lid, {}});
  }
  WallMotion turn;
  turn.axis_point = Vec3::Zero();
  turn.axis = Vec3::UnitZ();
  turn.omega_rad_s = omega_rad_s;
  {
    CylinderWall shaft;
    shaft.radius = tank.shaft_radius_m;
    shaft.axial_min = tank.shaft_z_min_m;
    shaft.axial_max = tank.shaft_z_max_m;
    shaft.concave = false;
    walls.push_back({"shaft", shaft, turn});
  }
  for (int k = 0; k < tank.blade_count; ++k) {
    BladeWall blade;
    blade.angle0_rad = bladeRestAngleRad(tank, k);
    // blade_reach_m is the tip: the rounded edge (radius thickness / 2)
    // ends there, so the core arc ends half a thickness short of it. The
    // tip-to-wall clearance is then R - blade_reach_m (3 mm: docs/design.md,
    // Shaft and blades).
    blade.reach = tank.blade_reach_m - 0.5 * tank.blade_thickness_m;
    blade.arc_radius = tank.blade_arc_radius_m;
    blade.width = tank.blade_width_m;
    blade.thickness = tank.blade_thickness_m;
    blade.z_center = tank.blade_first_z_m + k * tank.blade_pitch_m;
    walls.push_back({"blade_" + std::to_string(k), blade, turn});
  }
  return walls;
}

double bladeRestAngleRad(const TankGeometry& tank, int k) {
  // k x stagger, reduced to [0, 360) deg; its two reference values (0 and
  // 180: the alternating blades) as exact literals, so that the reference
  // tank's walls do not depend on how the angle was written.
  const double turn_deg = std::fmod(k * tank.blade_stagger_deg, 360.0);
  if (turn_deg == 0.0) return 0.5 * std::numbers::pi;
  if (turn_deg == 180.0) return 1.5 * std::numbers::pi;
  return 0.5 * std::numbers::pi + turn_deg * (std::numbers::pi / 180.0);
}

double tankVolume(const TankGeometry& t) {
  const double R = t.tank_radius_m;
  return t.tank_length_m * (0.5 * std::numbers::pi * R * R + 2.0 * R * (t.tank_height_m - R));
}

double grainVolume(const MixingSpec& s) {
  return 4.0 / 3.0 * std::numbers::pi * s.semi_axis_long_m * s.semi_axis_short_m *
         s.semi_axis_short_m;
}

double grainBoundRadius(const MixingSpec& s) {
  switch (s.shape.kind) {
    case ShapeKind::kSphere:
      return std::cbrt(s.semi_axis_long_m * s.semi_axis_short_m * s.semi_axis_short_m);
    case ShapeKind::kMultisphere:
    case ShapeKind::kEllipsoid:
      return std::max(s.semi_axis_long_m, s.semi_axis_short_m);
  }
  return s.semi_axis_long_m;
}

SceneDef baseScene(const MixingSpec& spec) {
  SceneDef s;
  s.semi_axes = Vec3(spec.semi_axis_long_m, spec.semi_axis_short_m, spec.semi_axis_short_m);
  s.shape = spec.shape;
  s.particle_material = spec.particle_material;
  s.wall_material = spec.wall_material;
  s.particle_particle = spec.particle_particle;
  s.particle_wall = spec.particle_wall;
  s.gravity = Vec3(0.0, -9.81, 0.0);
  s.time_step_s = spec.time_step_s;
  s.rayleigh_fraction = spec.rayleigh_fraction;
  s.health = spec.health;
  const TankGeometry& t = spec.tank;
  const double R = t.tank_radius_m;
  s.domain_min = Vec3(-R - kDomainMarginM, -R - kDomainMarginM, -kDomainMarginM);
  s.domain_max = Vec3(R + kDomainMarginM, t.tank_height_m - R + kDomainHeadroomM,
                      t.tank_length_m + kDomainMarginM);
  return s;
}

SceneDef stirScene(const MixingSpec& spec) {
  SceneDef s = baseScene(spec);
  s.walls = buildTankWalls(spec.tank, shaftOmegaRadS(spec.rpm),
                           spec.tank.tank_height_m - spec.tank.tank_radius_m);
  return s;
}

}  // namespace ustir::core
