// Wall contacts of a body's spheres (part of the per-body pass, stage 4):
// for each wall candidate, the wall kernel (geometry/walls.h) gives a
// ContactGeometry, the law its force; a blade candidate proven apart by its
// wake is skipped without a test.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

#include "core/dem/contact/contact_law.h"
#include "core/dem/contact/contact_radius.h"
#include "core/dem/state/world_state.h"

namespace ustir::core {

template <typename Shape, typename Law>
class WallForces {
  using Tangential = typename Law::TangentialModel;
  using Rolling = typename Law::RollingModel;

 public:
  // Wall contacts of body i's spheres; adds to f, tq. hc: the next entry
  // of w.cands.touched, histories read from there on (and hc moved past
  // them); those in contact now go to next. sphere_far: per sphere, 1 if
  // it moved more than half the skin since the rebuild
  // (neighbor/staleness.h). roll: the rolling torques' size before their
  // cap (N m), added to. Returns the count.
  static inline std::int32_t ofBody(WorldState& w, const std::uint8_t* sphere_far, std::size_t i,
                                    Vec3& f, Vec3& tq, double& roll, double& max_overlap,
                                    double dt_hist, std::size_t& hc,
                                    std::vector<WallCandidates::History>& next) {
    WallCandidates& cands = w.cands;
    const Spheres& sp = w.spheres;
    const Bodies& bd = w.bodies;
    std::int32_t n = 0;
    const std::size_t per = spheresPerBody<Shape>(sp);
    for (std::size_t s = i * per; s < (i + 1) * per; ++s) {
      for (std::int32_t k = cands.offset[s]; k < cands.offset[s + 1]; ++k) {
        const std::size_t kk = static_cast<std::size_t>(k);
        const std::size_t wi = static_cast<std::size_t>(cands.wall[kk]);
        const WallDef& wall = w.scene.walls[wi];
        const bool blade = w.walls.is_blade[wi] != 0;
        if (blade && bladeApart(w, sphere_far, s, wi, kk)) continue;
        // Its history and R*, zero unless it touched at the last step; an
        // apart one is dropped (its flag cleared, not carried to next).
        const bool had = cands.touching[kk] != 0;
        WallCandidates::History e;
        if (had) e = cands.touched[hc++];
        // A contact in hand (a normal history) is the law's to end: it may
        // act from a gap (contact/contact_law.h).
        const bool enduring = had && e.h_n != kNewContact;
        if (blade && !enduring && !bladeMayTouch(w, s, wi, kk)) {
          if (had) cands.touching[kk] = 0;
          continue;
        }
        WallContact c;
        if constexpr (Shape::kEllipsoid) {
          const EllipsoidShape E{bd.x[i], bd.M[i], w.scene.semi_axes.prod()};
          c = ellipsoidWallContact(wall, w.walls.frame[wi], E, w.grain.bound_radius,
                                   enduring ? w.grain.bound_radius : w.gate_margin);
        } else {
          // A contact in hand at any gap (the law ends it); a new one from
          // the gate's margin on.
          const double r = radiusOf<Shape>(sp, s);
          c = sphereWallContact(wall, w.walls.frame[wi], sp.sx[s], r, enduring ? r : w.gate_margin);
        }
        // A new contact from a gap below the margin on (WorldState::gateMargin).
        if (!c.valid || (!enduring && !(c.geometry.overlap > -w.gate_margin))) {
          if (had) cands.touching[kk] = 0;
          continue;
        }
        ContactGeometry& g = c.geometry;
        if constexpr (Shape::kEllipsoid) g.R_eff = contactRadius(e.R_used, g.R_eff);
        Vec3 v_wall = Vec3::Zero();
        const double omega = w.walls.omega[wi];
        if (omega != 0.0)
          v_wall = (omega * wall.motion.axis).cross(g.point - wall.motion.axis_point);
        const Vec3 v_rel = pointVelocity(bd, i, g.point) - v_wall;
        Vec3 unused = Vec3::Zero();
        const ContactForce cf =
            Law::evaluate(w.pw, g, v_rel, w.grain.mass, w.dt, dt_hist,
                          Tangential::kNeedsHistory ? e.delta_t : unused, e.h_n, e.d_n);
        if (!cf.active) {
          if (had) cands.touching[kk] = 0;
          continue;
        }
        if (!had) cands.touching[kk] = 1;
        e.candidate = k;
        next.push_back(e);
        const Vec3 r = g.point - bd.x[i];
        f += cf.force;
        tq += r.cross(cf.force);
        if constexpr (Rolling::kActive) roll += Rolling::size(w.pw.mu_r, cf.F_n, r.norm());
        max_overlap = std::max(max_overlap, g.overlap);
        ++n;
      }
    }
    return n;
  }

 private:
  // Whether blade candidate kk (sphere s, or the ellipsoid's bounding
  // sphere, and blade wi) may touch at this step: false when it is proven
  // apart by more than the gate's margin. Most blade candidates are grains the blade sweeps past a
  // few times per revolution, far from it most of the time. A grain that clears the blade's box by
  // G now is, at a later step where it lies within the skin of its centre at the rebuild, at most D
  // + dphi rho nearer to it in the blade's frame: D = skin + its displacement since the rebuild
  // now, dphi the angle the blade turns, rho its distance from the shaft
  // axis. So it stays apart while the blade turns by less than
  // (G - D) / rho, and is not tested again until then (its history is
  // zero: it was apart). A sphere may pass the skin before the next
  // rebuild (neighbor/staleness.h); while it is beyond it, its wake is
  // neither trusted nor set.
  // bladeApart: the wake still holds (so the candidate has no history:
  // its history was dropped as the wake was set, and it has not been
  // tested since). bladeMayTouch: the rest, after that.
  static inline bool bladeApart(const WorldState& w, const std::uint8_t* sphere_far, std::size_t s,
                                std::size_t wi, std::size_t kk) {
    const double skin = w.skin;
    return w.walls.turned[wi] < w.cands.wake[kk] &&
           (!sphere_far[s] ||
            (w.spheres.sx[s] - w.spheres.sx_built[s]).squaredNorm() <= skin * skin);
  }
  static inline bool bladeMayTouch(WorldState& w, std::size_t s, std::size_t wi, std::size_t kk) {
    const double skin = w.skin;
    const double skin2 = skin * skin;
    const Spheres& sp = w.spheres;
    double rho = 0.0;
    const double r = Shape::kEllipsoid ? w.grain.bound_radius : radiusOf<Shape>(sp, s);
    const double G = bladeClearance(w.scene.walls[wi], w.walls.frame[wi], sp.sx[s], r, &rho);
    // Apart by more than the gate's margin (a new contact acts from a gap
    // below it, contact/contact_law.h).
    const double margin = w.gate_margin;
    if (!(G > margin)) return true;
    // Less a round-off margin far above that of the turned angle and the
    // frame.
    const double moved2 = (sp.sx[s] - sp.sx_built[s]).squaredNorm();
    const double slack = G - margin - (skin + std::sqrt(moved2)) - 1e-9;
    if (slack > 0.0 && moved2 <= skin2)
      w.cands.wake[kk] = w.walls.turned[wi] + slack / std::max(rho, 1e-12);
    return false;
  }
};

}  // namespace ustir::core
