// The reference U-tank of Liu et al., Acta Phys. Sin. 64, 114501 (2015)
// (docs/design.md, Tank and trough) as analytic walls, and the two
// SceneDefs a mixing run uses: the stirring scene (real tank, shaft turning)
// and the base it shares with the pour (fill.h). Frames as in mixing_spec.h:
// tank axis along +z through the origin, gravity -y, half-cylinder bottom at
// y < 0, flat walls from y = 0 to y = H - R. SI units throughout.
#pragma once

#include <vector>

#include "core/dem/scene.h"
#include "core/study/mixing_spec.h"

namespace ustir::core {

// Packing fraction (solid volume / bulk volume, [-]) assumed when checking
// that a bed fits the tank; random loose packings of spheroids with aspect
// ratio 2.5 lie near 0.6 (Donev et al., Science 303, 990, 2004, for
// ellipsoids; hulled rice in bulk ~0.55-0.6).
inline constexpr double kBedPackingFraction = 0.6;

// Margin (m) of the domain box around the tank walls for stirring: a grain
// whose centre goes beyond it (one launched over the open top and landing
// outside the tank) is parked and counted lost by the World.
inline constexpr double kDomainMarginM = 0.01;
// Head room (m) of the domain above the top of the flat walls while stirring.
inline constexpr double kDomainHeadroomM = 0.1;

// Wall indices in the list buildTankWalls returns.
struct TankWallIndex {
  int trough = 0;       // concave half-cylinder, lower half
  int side_neg_x = 1;   // flat wall at x = -R, normal +x
  int side_pos_x = 2;   // flat wall at x = +R, normal -x
  int end_z0 = 3;       // end plate z = 0, normal +z
  int end_zb = 4;       // end plate z = B, normal -z
  int lid = -1;         // flat lid at the top of the flat walls; -1 without one
  int shaft = 5;        // convex cylinder on the axis
  int first_blade = 6;  // blades first_blade ... first_blade + blade_count - 1
  int blade_count = 8;
  int wall_count = 14;

  // The walls that turn with the shaft: the shaft and every blade.
  std::vector<int> turning() const;
};
TankWallIndex tankWallIndex(const TankGeometry& tank);

// Shaft angular speed omega = rpm 2 pi / 60 (rad/s), counter-clockwise seen from +z.
double shaftOmegaRadS(double rpm);

// The tank walls. side_wall_top_y_m is the top of the flat walls (H - R for
// the real tank, higher while pouring); the lid, if tank.lid, sits there.
// The shaft and blades turn about z through the origin at omega_rad_s
// (0 = parked at their rest angles). Blade k is centred at
// z = blade_first_z_m + k blade_pitch_m and points at rest along the angle
// bladeRestAngleRad(tank, k): with the reference stagger of 180 deg along
// +y for even k, -y for odd k ("staggered up and down").
std::vector<WallDef> buildTankWalls(const TankGeometry& tank, double omega_rad_s,
                                    double side_wall_top_y_m);

// The angle (rad, counter-clockwise from +x seen from +z) blade k points
// along at rest: pi/2 (+y) for blade 0, turned by blade_stagger_deg per
// blade.
double bladeRestAngleRad(const TankGeometry& tank, int k);

// Inner volume of the tank below its top (m^3): half-cylinder plus the
// rectangular part, B (pi R^2 / 2 + 2 R (H - R)); shaft and blades ignored.
double tankVolume(const TankGeometry& tank);
// Solid volume of one grain (m^3), 4/3 pi a b b.
double grainVolume(const MixingSpec& spec);
// Radius (m) of the sphere that bounds a grain in every orientation: the
// long semi-axis, or the equal-volume radius for the sphere shape model.
double grainBoundRadius(const MixingSpec& spec);

// Materials, contact parameters, shape and time step of the spec, no walls,
// no particles, the stirring domain box.
SceneDef baseScene(const MixingSpec& spec);
// The stirring scene: the real tank (flat walls up to H - R, lid if asked),
// shaft and blades turning at rpm, the stirring domain box:
// x in [-R - 0.01, R + 0.01], y in [-R - 0.01, H - R + 0.1], z in [-0.01, B + 0.01] m.
SceneDef stirScene(const MixingSpec& spec);

}  // namespace ustir::core
