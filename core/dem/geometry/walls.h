// Analytic walls: a bounded flat plate, a concave or convex cylinder, and a
// curved thin blade, each optionally turning rigidly about an axis. The
// reference U-tank (docs/design.md, Tank and trough; Shaft and blades) is two flat plates, a
// half-cylinder trough, two end plates, the shaft cylinder and eight blades.
//
// A wall is defined at rest (its pose at angle 0); a moving wall turns by
// phi(t) = integral of omega dt about its motion axis. Contacts are computed
// in the wall's rest frame (the particle rotated by -phi) and rotated back.
// The wall surface moves with v_w = omega axis x (p - axis_point) (m/s).
#pragma once

#include <limits>
#include <string>
#include <variant>

#include "core/dem/geometry/contact_geometry.h"
#include "core/dem/geometry/ellipsoid.h"

namespace ustir::core {

// Flat plate through `point` with unit `normal` pointing into the domain.
// A contact counts only where its point lies within [u_min, u_max] along
// u_dir and [v_min, v_max] along v_dir, measured from `point` (m).
struct PlaneWall {
  Vec3 point = Vec3::Zero();
  Vec3 normal = Vec3::UnitY();
  Vec3 u_dir = Vec3::UnitX();
  double u_min = -kInf, u_max = kInf;
  Vec3 v_dir = Vec3::UnitZ();
  double v_min = -kInf, v_max = kInf;
};

// Circular cylinder about the line through axis_point along unit `axis`.
// concave: particles inside (trough); convex: particles outside (shaft).
// A contact counts only where its point has axial coordinate in
// [axial_min, axial_max] and, if keep_dir is non-zero,
// (point - axis_point).keep_dir >= 0 (e.g. keep_dir = -y: lower half only).
struct CylinderWall {
  Vec3 axis_point = Vec3::Zero();
  Vec3 axis = Vec3::UnitZ();
  double radius = 0.0;  // m
  double axial_min = -kInf, axial_max = kInf;
  bool concave = true;
  Vec3 keep_dir = Vec3::Zero();
};

// A curved blade on a shaft along z through (axis_x, axis_y). At rest its
// chord runs from the axis along angle0_rad (counter-clockwise from +x) out
// to `reach`; the blade is a circular arc of radius arc_radius in the XY
// plane through both chord ends, bulging to the trailing side (so the concave
// face leads a counter-clockwise turn), swept along z over width and
// thickened to `thickness` with rounded edges.
struct BladeWall {
  double axis_x = 0.0, axis_y = 0.0;  // m
  double angle0_rad = 0.0;
  double reach = 0.030;       // m, chord length from the axis to the tip
  double arc_radius = 0.062;  // m
  double width = 0.010;       // m, along z
  double thickness = 0.0015;  // m
  double z_center = 0.0;      // m
};

struct WallMotion {
  Vec3 axis_point = Vec3::Zero();
  Vec3 axis = Vec3::UnitZ();
  double omega_rad_s = 0.0;  // positive: counter-clockwise seen from +axis
};

struct WallDef {
  std::string name;
  std::variant<PlaneWall, CylinderWall, BladeWall> shape;
  WallMotion motion;
};

// A wall contact: the geometry plus whether it lies on the wall's bounded part.
struct WallContact {
  ContactGeometry geometry;
  bool valid = false;
};

// A blade's arc in its own frame (derived from BladeWall once per step):
// chord along +x from (0,0) to (L,0), arc centre C = (L/2, +h) so the arc
// bulges to -y (the trailing side of a counter-clockwise turn).
struct BladeArc {
  double L = 0, Ra = 0, h = 0, t_half = 0, z0 = 0, z1 = 0;  // m
  double phi_root = 0, phi_tip = 0;                         // rad, angles of the arc's ends about C
  Eigen::Vector2d C = Eigen::Vector2d::Zero();
  Eigen::Vector2d e_root = Eigen::Vector2d::Zero(),
                  e_tip = Eigen::Vector2d::Zero();  // unit, C -> ends
};

// The rotation of a wall turned by phi about its motion axis, computed once
// per step, not per contact.
struct WallFrame {
  bool turned = false;              // R is not the identity
  Mat3 R = Mat3::Identity();        // rest -> world
  Vec3 origin = Vec3::Zero();       // a point on the motion axis
  Mat3 R_blade = Mat3::Identity();  // blades: blade-local -> world (R times the angle0 turn)
  BladeArc arc;                     // blades: the arc's constants
};
WallFrame wallFrame(const WallDef& wall, double phi_rad);

// Contact of a sphere (centre c, radius r) or an ellipsoid with a wall in
// pose `frame`. Overlap <= 0 or !valid means no contact; reach (m): a gap
// below it also gives the geometry, with overlap = -gap (the contact law's
// gate, contact/contact_law.h).
WallContact sphereWallContact(const WallDef& wall, const WallFrame& frame, const Vec3& c, double r,
                              double reach = 0.0);
// bound_radius: the particle's bounding-sphere radius (m), its largest
// semi-axis; reach (m): past the cheap rejections, a gap below it is not
// rejected (the overlap then is -gap, or an estimate of it).
WallContact ellipsoidWallContact(const WallDef& wall, const WallFrame& frame,
                                 const EllipsoidShape& E, double bound_radius, double reach = 0.0);

// For a blade: a lower bound (m) on how far a sphere of radius r centred at c
// (world) must move in the blade's frame before it can touch the blade (the
// largest distance by which c lies outside the blade's bounding box grown by
// r + t/2); > 0 means apart now. *axis_dist is c's distance from the axis the
// blade turns about (m), so that turning by dphi moves c in the blade's frame
// by at most |dphi| *axis_dist. Other walls: -inf (no bound).
double bladeClearance(const WallDef& wall, const WallFrame& frame, const Vec3& c, double r,
                      double* axis_dist);

// A lower bound (m) on the distance from point p to the wall surface at any
// angle of its motion (so walls turning on their own axis never invalidate
// a candidate list); used to pick candidate walls at neighbour rebuilds.
double wallDistanceBound(const WallDef& wall, const Vec3& p);

// The z interval [lo, hi] (m) a wall is confined to for wallDistanceBound:
// the bound at p is at least the z distance from p to it, max(0, lo - p.z,
// p.z - hi) (to round-off: a plate's normal is a unit vector to 1e-9).
// Blades keep to their z slab, plates facing along z to their z; other
// walls give (-inf, inf). Lets a rebuild skip the walls far away in z in a
// long tank without testing each.
struct ZRange {
  double lo = -kInf, hi = kInf;
};
ZRange wallZRange(const WallDef& wall);

Status validateWall(const WallDef& wall, const std::string& field);

}  // namespace ustir::core
