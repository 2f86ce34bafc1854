#include "core/dem/geometry/walls.h"

#include <algorithm>
#include <cmath>
#include <sstream>

namespace ustir::core {

namespace {

// R* of a particle of Gaussian radius Rg on a cylinder of radius Rc: the
// relative principal curvatures are 1/Rg +- 1/Rc across and 1/Rg along.
inline double cylinderReff(double Rg, double Rc, bool concave) {
  const double k1 = concave ? std::max(1.0 / Rg - 1.0 / Rc, 0.1 / Rg) : 1.0 / Rg + 1.0 / Rc;
  return 1.0 / std::sqrt(k1 / Rg);
}

using BladeFrame = BladeArc;

// The point of the arc nearest to p (blade-local XY), and whether p's
// direction from C lies within the arc's span (less than a half-turn, so
// two cross products decide it without trigonometry).
inline Eigen::Vector2d arcNearest(const BladeFrame& f, const Eigen::Vector2d& p, bool* in_span) {
  const Eigen::Vector2d q = p - f.C;
  auto cross = [](const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
    return a.x() * b.y() - a.y() * b.x();
  };
  const bool after_root = cross(f.e_root, q) >= 0.0, before_tip = cross(q, f.e_tip) >= 0.0;
  *in_span = after_root && before_tip && q.squaredNorm() > 0.0;
  if (*in_span) return f.C + f.Ra * q.normalized();
  const Eigen::Vector2d root = f.C + f.Ra * f.e_root, tip = f.C + f.Ra * f.e_tip;
  return (p - root).squaredNorm() < (p - tip).squaredNorm() ? root : tip;
}

// Cheap rejection for a body of bounding radius r centred at c (blade-local):
// the blade lies within t/2 of an arc whose points have x in [0, L],
// y in [-(Ra - h), 0] (the sagitta) and z in [z0, z1]. A blade turning past
// a grain is near it for a few percent of a revolution, so most candidate
// checks end here.
// The largest distance (m) by which c lies outside that box grown by r + t/2
// along one axis (a lower bound on its distance to the grown box): > 0 is
// outside.
inline double bladeBoxGap(const BladeFrame& f, const Vec3& c, double r) {
  const double m = r + f.t_half;
  return std::max({-m - c.x(), c.x() - (f.L + m), c.y() - m, -(f.Ra - f.h) - m - c.y(),
                   f.z0 - m - c.z(), c.z() - (f.z1 + m)});
}
inline bool outsideBladeBox(const BladeFrame& f, const Vec3& c, double r) {
  return bladeBoxGap(f, c, r) > 0.0;
}

BladeFrame bladeFrame(const BladeWall& b) {
  BladeFrame f;
  f.L = b.reach;
  f.Ra = b.arc_radius;
  f.h = std::sqrt(b.arc_radius * b.arc_radius - 0.25 * b.reach * b.reach);
  f.C = Eigen::Vector2d(0.5 * b.reach, f.h);
  f.t_half = 0.5 * b.thickness;
  f.z0 = b.z_center - 0.5 * b.width;
  f.z1 = b.z_center + 0.5 * b.width;
  f.phi_root = std::atan2(-f.h, -0.5 * b.reach);
  f.phi_tip = std::atan2(-f.h, 0.5 * b.reach);
  f.e_root = Eigen::Vector2d(-0.5 * b.reach, -f.h) / b.arc_radius;
  f.e_tip = Eigen::Vector2d(0.5 * b.reach, -f.h) / b.arc_radius;
  return f;
}

inline ContactGeometry toWorld(const ContactGeometry& local, const Mat3& R, const Vec3& o) {
  ContactGeometry g = local;
  g.normal = R * local.normal;
  g.point = o + R * (local.point - o);
  return g;
}

}  // namespace

WallFrame wallFrame(const WallDef& wall, double phi_rad) {
  WallFrame f;
  f.origin = wall.motion.axis_point;
  // A full cylinder turning about its own axis looks the same at every angle.
  const auto* cyl = std::get_if<CylinderWall>(&wall.shape);
  const bool symmetric = cyl != nullptr && cyl->keep_dir.isZero();
  f.turned = phi_rad != 0.0 && !symmetric;
  if (f.turned) f.R = Eigen::AngleAxisd(phi_rad, wall.motion.axis.normalized()).toRotationMatrix();
  if (const auto* b = std::get_if<BladeWall>(&wall.shape)) {
    f.R_blade = f.R * Eigen::AngleAxisd(b->angle0_rad, Vec3::UnitZ()).toRotationMatrix();
    f.arc = bladeFrame(*b);
  }
  return f;
}

double bladeClearance(const WallDef& wall, const WallFrame& frame, const Vec3& c, double r,
                      double* axis_dist) {
  const auto* b = std::get_if<BladeWall>(&wall.shape);
  if (b == nullptr) return -kInf;
  const Vec3 rel = c - Vec3(b->axis_x, b->axis_y, 0.0);
  // A plain square root, as in wallDistanceBound (tank-sized arguments).
  *axis_dist = std::sqrt(rel.x() * rel.x() + rel.y() * rel.y());
  const Vec3 cl = frame.R_blade.transpose() * rel;  // blade-local (see sphereWallContact)
  return bladeBoxGap(frame.arc, cl, r);
}

WallContact sphereWallContact(const WallDef& wall, const WallFrame& frame, const Vec3& c, double r,
                              double reach) {
  WallContact out;
  // Rest frame (a wall at angle 0, static or not, needs no turning).
  const Vec3 cr = frame.turned ? Vec3(frame.origin + frame.R.transpose() * (c - frame.origin)) : c;
  ContactGeometry g;
  if (const auto* p = std::get_if<PlaneWall>(&wall.shape)) {
    const double dist = p->normal.dot(cr - p->point);
    // One-sided: a grain whose centre is behind the plate (outside the tank,
    // e.g. landed beside a side wall after flying over the top) does not
    // touch it; it falls on until it leaves the domain and is counted lost.
    if (dist < 0.0 || dist >= r + reach) return out;  // behind it, or apart
    g.overlap = r - dist;
    g.normal = -p->normal;
    g.point = cr - (r - 0.5 * g.overlap) * p->normal;
    g.R_eff = r;
    const Vec3 rel = g.point - p->point;
    const double u = rel.dot(p->u_dir), v = rel.dot(p->v_dir);
    out.valid = u >= p->u_min && u <= p->u_max && v >= p->v_min && v <= p->v_max;
  } else if (const auto* cy = std::get_if<CylinderWall>(&wall.shape)) {
    const Vec3 d = cr - cy->axis_point;  // NOLINT(readability-else-after-return)
    const double axial = d.dot(cy->axis);
    const Vec3 radial = d - axial * cy->axis;
    const double rho = radial.norm();
    if (rho <= 0.0) return out;  // on the axis: no defined normal (and no contact)
    const double overlap = cy->concave ? rho + r - cy->radius : cy->radius + r - rho;
    if (overlap <= -reach) return out;  // apart
    const Vec3 u = radial / rho;
    g.overlap = overlap;
    g.normal = cy->concave ? u : Vec3(-u);
    g.point = cr + (r - 0.5 * g.overlap) * g.normal;
    g.R_eff = cylinderReff(r, cy->radius, cy->concave);
    const Vec3 rel = g.point - cy->axis_point;
    const double ax = rel.dot(cy->axis);
    out.valid = ax >= cy->axial_min && ax <= cy->axial_max &&
                (cy->keep_dir.isZero() || rel.dot(cy->keep_dir) >= 0.0);
  } else {
    // Blades turn about their own axis (validateWall), so blade-local
    // coordinates come straight from world ones through R_blade.
    const auto& b = std::get<BladeWall>(wall.shape);
    const BladeFrame& f = frame.arc;
    const Vec3 axis_pt(b.axis_x, b.axis_y, 0.0);
    const Vec3 cl = frame.R_blade.transpose() * (c - axis_pt);  // blade-local
    if (outsideBladeBox(f, cl, r + reach)) return out;
    const Eigen::Vector2d q = cl.head<2>() - f.C;
    bool phi_in = false;
    const Eigen::Vector2d P = arcNearest(f, cl.head<2>(), &phi_in);
    const double zc = std::clamp(cl.z(), f.z0, f.z1);
    const bool z_in = zc == cl.z();
    const Vec3 Q(P.x(), P.y(), zc);
    const Vec3 d = Q - cl;
    const double dist = d.norm();
    if (dist <= 0.0) return out;
    ContactGeometry gl;
    gl.overlap = r + f.t_half - dist;
    gl.normal = d / dist;
    gl.point = cl + (r - 0.5 * gl.overlap) * gl.normal;
    if (phi_in && z_in) {
      const bool concave_side = q.norm() < f.Ra;
      gl.R_eff = cylinderReff(r, concave_side ? f.Ra - f.t_half : f.Ra + f.t_half, concave_side);
    } else if (phi_in || z_in) {  // along a rounded edge
      gl.R_eff = cylinderReff(r, f.t_half, false);
    } else {  // a rounded corner
      gl.R_eff = r * f.t_half / (r + f.t_half);
    }
    out.geometry = toWorld(gl, frame.R_blade, Vec3::Zero());
    out.geometry.point += axis_pt;
    out.valid = true;
    return out;
  }
  out.geometry = frame.turned ? toWorld(g, frame.R, frame.origin) : g;
  return out;
}

namespace {

// Ellipsoid against the blade, in blade-local coordinates (see BladeFrame).
// The blade is the union of its face (a cylinder of radius Ra -+ t/2 about
// C), its tip edge (a convex cylinder of radius t/2 along z through the
// tip), its z edges (convex cylinders of radius t/2 along the arc's tangent,
// re-linearised) and its two tip corners (spheres of radius t/2); the depth
// into a union is the largest depth into its parts, each counted only where
// its deepest point lies on that part's bounded piece.
// Cheap rejection: the bounding sphere (centre c, blade-local) against the
// blade's core patch. Its z extent first, then the distance to the arc.
bool bladeMayTouch(const BladeFrame& f, const Vec3& c, double bound_r) {
  const double reach = bound_r + f.t_half;
  if (outsideBladeBox(f, c, bound_r)) return false;
  bool in_span = false;
  const Eigen::Vector2d P = arcNearest(f, c.head<2>(), &in_span);
  const Vec3 Q(P.x(), P.y(), std::clamp(c.z(), f.z0, f.z1));
  return (Q - c).squaredNorm() <= reach * reach;
}

WallContact ellipsoidBladeLocal(const BladeFrame& f, const EllipsoidShape& E) {
  WallContact out;
  auto phiOf = [&](const Vec3& p) { return std::atan2(p.y() - f.C.y(), p.x() - f.C.x()); };
  auto zIn = [&](const Vec3& p) { return p.z() >= f.z0 && p.z() <= f.z1; };
  auto support = [&](const Vec3& u) { return std::sqrt(u.dot(E.M * u)); };  // h(u), m
  bool have = false;
  ContactGeometry best;
  auto consider = [&](const ContactGeometry& g) {
    if (!have || g.overlap > best.overlap) {
      best = g;
      have = true;
    }
  };
  bool corner[2] = {false, false};  // at z0, z1
  const double z_edge[2] = {f.z0, f.z1};
  // The face.
  const Eigen::Vector2d q = E.center.head<2>() - f.C;
  const Vec3 Cz(f.C.x(), f.C.y(), 0.0);
  const bool concave_side = q.norm() < f.Ra;
  const ContactGeometry gf = ellipsoidCylinder(
      E, Cz, Vec3::UnitZ(), concave_side ? f.Ra - f.t_half : f.Ra + f.t_half, concave_side);
  const double phi = phiOf(gf.point);
  if (phi < f.phi_root) return out;  // the root is buried in the shaft
  // Every other part lies within t/2 of the arc, i.e. inside the face's
  // cylinder band, so a grain point d deep in one of them is at least d
  // beyond the face cylinder: the face's depth bounds theirs. So a face
  // solution on the face itself is the deepest, and the rest is tried only
  // when it lands past the tip or beyond a z edge.
  if (phi <= f.phi_tip && zIn(gf.point)) {
    out.geometry = gf;
    out.valid = true;
    return out;
  }
  // The tip edge, where the grain reaches within t/2 of its line (the
  // support function bounds the grain's extent towards it), whichever way
  // the face solution fell off: a grain past the tip and tilted over a z
  // edge has its face solution beyond that edge while the tip edge,
  // mid-width, cuts into it (a 5000-grain run at 30 rpm reported 0.018 mm
  // on the z edge for a grain 0.4-0.7 mm into the tip, until the overlap
  // limit stopped it).
  const Vec3 tip(f.L, 0.0, 0.0);
  const Vec3 to_tip(f.L - E.center.x(), -E.center.y(), 0.0);
  const double d_tip = to_tip.norm();
  if (d_tip <= 0.0 || d_tip - support(to_tip / d_tip) < f.t_half) {
    const ContactGeometry gt = ellipsoidCylinder(E, tip, Vec3::UnitZ(), f.t_half, false);
    if (zIn(gt.point)) {
      consider(gt);
    } else {
      corner[gt.point.z() < f.z0 ? 0 : 1] = true;
    }
  }
  // The z edges the grain's z extent comes within t/2 of. The face
  // solution's phi says where the grain bulges furthest from the arc's
  // centre, which need not be where it comes nearest the edge (a grain below
  // the blade with its tip poking up past the edge, say), so each edge is
  // also tried from the phi of the grain's extreme point towards it (along
  // +-z); a try that ends beyond the arc's ends goes to the corner.
  const double hz = support(Vec3::UnitZ());
  for (int e = 0; e < 2; ++e) {
    const double ze = z_edge[e];
    if (E.center.z() - hz >= ze + f.t_half || E.center.z() + hz <= ze - f.t_half) continue;
    const Vec3 toward(0.0, 0.0, e == 0 ? 1.0 : -1.0);
    const Vec3 Mt = E.M * toward;
    const Vec3 extreme = E.center + Mt / std::sqrt(toward.dot(Mt));
    for (const double phi0 : {phi, phiOf(extreme)}) {
      double ph = phi0;
      ContactGeometry ge;
      for (int it = 0; it < 3; ++it) {
        const double pc = std::clamp(ph, f.phi_root, f.phi_tip);
        const Vec3 P(f.C.x() + f.Ra * std::cos(pc), f.C.y() + f.Ra * std::sin(pc), ze);
        const Vec3 tangent(-std::sin(pc), std::cos(pc), 0.0);
        // From the second try on, the last solution's direction starts the
        // solve: the edge's axis has turned by the change in phi only.
        const Vec3 from = -ge.normal;
        ge = ellipsoidCylinder(E, P, tangent, f.t_half, false, it > 0 ? &from : nullptr);
        ph = phiOf(ge.point);
      }
      if (ph < f.phi_root || ph > f.phi_tip) {
        corner[e] = true;
      } else {
        consider(ge);
      }
    }
  }
  for (int e = 0; e < 2; ++e) {
    if (!corner[e]) continue;
    const Vec3 c(f.L, 0.0, z_edge[e]);
    EllipsoidShape S;
    S.center = c;
    S.M = f.t_half * f.t_half * Mat3::Identity();
    S.abc = f.t_half * f.t_half * f.t_half;
    consider(solveEllipsoidPair(E, S, (c - E.center).normalized()).geometry);
  }
  if (!have) return out;
  out.geometry = best;
  out.valid = true;
  return out;
}

}  // namespace

WallContact ellipsoidWallContact(const WallDef& wall, const WallFrame& frame,
                                 const EllipsoidShape& E, double bound_radius, double reach) {
  WallContact out;
  if (const auto* b = std::get_if<BladeWall>(&wall.shape)) {
    const Vec3 axis_pt(b->axis_x, b->axis_y, 0.0);
    const Mat3& Rb = frame.R_blade;
    EllipsoidShape El;  // blade-local; the shape matrix is turned only if needed
    El.center = Rb.transpose() * (E.center - axis_pt);
    El.abc = E.abc;
    const BladeFrame& f = frame.arc;
    if (!bladeMayTouch(f, El.center, bound_radius + reach)) return out;
    El.M = Rb.transpose() * E.M * Rb;
    WallContact local = ellipsoidBladeLocal(f, El);
    if (!local.valid) return out;
    out.geometry = toWorld(local.geometry, Rb, Vec3::Zero());
    out.geometry.point += axis_pt;
    out.valid = true;
    return out;
  }
  EllipsoidShape Er = E;  // in the wall's rest frame
  if (frame.turned) {
    Er.center = frame.origin + frame.R.transpose() * (E.center - frame.origin);
    Er.M = frame.R.transpose() * E.M * frame.R;
  }
  ContactGeometry g;
  if (const auto* p = std::get_if<PlaneWall>(&wall.shape)) {
    if (p->normal.dot(Er.center - p->point) < 0.0) return out;  // behind: see sphereWallContact
    g = ellipsoidPlane(Er, p->point, p->normal);
    const Vec3 rel = g.point - p->point;
    const double u = rel.dot(p->u_dir), v = rel.dot(p->v_dir);
    out.valid = u >= p->u_min && u <= p->u_max && v >= p->v_min && v <= p->v_max;
  } else {
    const auto& cy = std::get<CylinderWall>(wall.shape);
    // Cheap rejection before the Newton solve. With u the radial direction of
    // the centre (distance rho from the axis) and w = axis x u, a point c + p
    // of the ellipsoid lies at squared distance (rho + p.u)^2 + (p.w)^2 from
    // the axis, and |p.u| <= h(u) = sqrt(u'Mu) (the support function), so
    // all of it lies within sqrt((rho + h(u))^2 + h(w)^2) and beyond rho - h(u).
    const Vec3 d = Er.center - cy.axis_point;
    const Vec3 radial = d - d.dot(cy.axis) * cy.axis;
    const double rho = radial.norm();
    if (rho > 0.0) {
      const Vec3 u = radial / rho, w = cy.axis.cross(u);
      const double hu = std::sqrt(u.dot(Er.M * u));
      if (cy.concave) {
        const double far = rho + hu;
        const double inner = std::max(cy.radius - reach, 0.0);
        if (far * far + w.dot(Er.M * w) < inner * inner) return out;
      } else if (rho - hu > cy.radius + reach) {
        return out;
      }
    }
    g = ellipsoidCylinder(Er, cy.axis_point, cy.axis, cy.radius, cy.concave);
    const Vec3 rel = g.point - cy.axis_point;
    const double ax = rel.dot(cy.axis);
    out.valid = ax >= cy.axial_min && ax <= cy.axial_max &&
                (cy.keep_dir.isZero() || rel.dot(cy.keep_dir) >= 0.0);
  }
  out.geometry = frame.turned ? toWorld(g, frame.R, frame.origin) : g;
  return out;
}

double wallDistanceBound(const WallDef& wall, const Vec3& p) {
  if (const auto* pl = std::get_if<PlaneWall>(&wall.shape)) {
    return std::abs(pl->normal.dot(p - pl->point));
  }
  if (const auto* cy = std::get_if<CylinderWall>(&wall.shape)) {
    const Vec3 d = p - cy->axis_point;
    const Vec3 radial = d - d.dot(cy->axis) * cy->axis;
    return std::abs(radial.norm() - cy->radius);
  }
  const auto& b = std::get<BladeWall>(wall.shape);
  // Plain square roots: the arguments are tank-sized (no overflow to guard
  // against), and std::hypot's care costs ~10x here.
  const double dx = p.x() - b.axis_x, dy = p.y() - b.axis_y;
  const double r = std::sqrt(dx * dx + dy * dy);
  const double dr = std::max(0.0, r - (b.reach + 0.5 * b.thickness));
  const double dz = std::max(0.0, std::abs(p.z() - b.z_center) - 0.5 * (b.width + b.thickness));
  return std::sqrt(dr * dr + dz * dz);
}

ZRange wallZRange(const WallDef& wall) {
  if (const auto* pl = std::get_if<PlaneWall>(&wall.shape)) {
    // |n . (p - point)| = |p.z - point.z| when n = +-z.
    if (pl->normal.x() == 0.0 && pl->normal.y() == 0.0) return {pl->point.z(), pl->point.z()};
    return {};
  }
  if (const auto* b = std::get_if<BladeWall>(&wall.shape)) {
    const double half = 0.5 * (b->width + b->thickness);
    return {b->z_center - half, b->z_center + half};
  }
  return {};
}

Status validateWall(const WallDef& wall, const std::string& field) {
  auto bad = [&](const std::string& what) { return invalidArgument(field + what); };
  auto finite = [](const Vec3& v) { return v.allFinite(); };
  if (!finite(wall.motion.axis_point) || !finite(wall.motion.axis) ||
      std::abs(wall.motion.axis.norm() - 1.0) > 1e-9)
    return bad(".motion.axis must be a finite unit vector");
  if (!std::isfinite(wall.motion.omega_rad_s)) return bad(".motion.omega_rad_s must be finite");
  if (const auto* p = std::get_if<PlaneWall>(&wall.shape)) {
    if (std::abs(p->normal.norm() - 1.0) > 1e-9) return bad(".normal must be a unit vector");
    if (wall.motion.omega_rad_s != 0.0)
      return bad(": a plane cannot move (motion is for cylinders on their axis and blades)");
  } else if (const auto* cy = std::get_if<CylinderWall>(&wall.shape)) {
    if (!(cy->radius > 0)) {
      std::ostringstream os;
      os << ".radius must be > 0, got " << cy->radius;
      return bad(os.str());
    }
    if (std::abs(cy->axis.norm() - 1.0) > 1e-9) return bad(".axis must be a unit vector");
    if (wall.motion.omega_rad_s != 0.0) {
      const Vec3 d = cy->axis_point - wall.motion.axis_point;
      if (cy->axis.cross(wall.motion.axis).norm() > 1e-9 ||
          (d - d.dot(cy->axis) * cy->axis).norm() > 1e-12)
        return bad(": a moving cylinder must turn about its own axis");
    }
  } else {
    const auto& b = std::get<BladeWall>(wall.shape);
    if (!(b.reach > 0) || !(b.width > 0) || !(b.thickness > 0))
      return bad(": reach, width and thickness must be > 0");
    if (!(b.arc_radius > 0.5 * b.reach))
      return bad(".arc_radius must exceed half the reach (the arc must span the chord)");
    if ((wall.motion.axis - Vec3::UnitZ()).norm() > 1e-12 ||
        std::abs(wall.motion.axis_point.x() - b.axis_x) > 1e-12 ||
        std::abs(wall.motion.axis_point.y() - b.axis_y) > 1e-12)
      return bad(".motion must turn about +z through the blade's axis");
  }
  return okStatus();
}

}  // namespace ustir::core
