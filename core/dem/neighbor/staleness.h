// Whether the lists may have gone stale. A pair of spheres of different
// bodies is listed when its gap at the rebuild was below the skin, and its
// gap has shrunk since by at most the sum of the two displacements; a
// sphere's gap to a wall whose candidate it is not, by at most its own.
// So the lists hold while
//  - the two largest displacements of spheres of different bodies sum to
//    less than the skin, or else no unlisted pair of spheres touches now,
//    and
//  - every displacement is within the skin, or else no sphere that moved
//    farther touches a wall whose candidate it is not.
// The searches look only at the spheres that moved more than half the
// skin (a pair of two others cannot have closed its gap), and the second
// only at those beyond the skin: at a stirred bed's rebuilds, the largest
// displacements are of a few grains thrown by the blades (or spun: a
// clump's end spheres), through open space, while the bed has moved far
// less, and rebuilding as soon as one sphere passed the skin would come
// every few dozen steps. A pair or wall contact the pair pass would find
// touching is listed, so forces and state do not depend on when the lists
// are rebuilt (Invariant.SkinDecidesWhenListsAreRebuiltNotWhichContactsAct).
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

#include "core/dem/geometry/wall_bins.h"
#include "core/dem/neighbor/cell_grid.h"
#include "core/dem/state/capacity.h"
#include "core/dem/state/may_touch.h"
#include "core/dem/state/moved.h"
#include "core/dem/state/wall_candidates.h"

namespace ustir::core {

template <typename Shape>
class Staleness {
 public:
  // What the test reads.
  struct View {
    const Bodies& bodies;
    const Spheres& spheres;
    const CellGrid& grid;
    const WallCandidates& cands;
    const WallBins& wall_bins;
    const std::vector<WallDef>& walls;
    double skin, rmax, bound_radius;  // m
    // The contact law's gate margin (m): a pair or wall within it of
    // touching counts as touching (contact/contact_law.h); the lists are
    // built with a reach of list_skin = skin + their margin (>= margin,
    // m), so the displacement budget stays the skin.
    double margin, list_skin;
  };

  bool stale(const View& w, const Moved& moved) {
    const double d_max = std::sqrt(moved.top.d1);
    if (d_max + std::sqrt(moved.top.d2) <= w.skin) return false;
    // The pair search widens with d_max (its volume as the cube), and
    // past a few hundred fast spheres it costs about as much as a
    // rebuild's share of the steps in between.
    if (d_max > kOvershootSkins * w.skin) return true;
    if (moved.fast.size() > 64 + w.spheres.sx.size() / 64) return true;
    return unlistedPairTouches(w, moved, d_max) || unlistedWallTouches(w, moved);
  }

  // Per sphere: 1 if it is in moved.fast (far_marked: those set), so that
  // the blade test (walls/wall_forces.h) knows a sphere within half the
  // skin of its centre at the rebuild from one byte, without reading that
  // centre.
  void markFar(const Moved& moved, std::size_t ns) {
    if (sphere_far.size() != ns) {
      sphere_far.assign(ns, 0);
      far_marked_.clear();
    }
    for (const std::int32_t s : far_marked_) sphere_far[static_cast<std::size_t>(s)] = 0;
    far_marked_ = moved.fast;
    for (const std::int32_t s : far_marked_) sphere_far[static_cast<std::size_t>(s)] = 1;
  }
  // At a rebuild: every sphere at its centre, no search kept.
  void reset(std::size_t ns) {
    sphere_far.assign(ns, 0);
    far_marked_.clear();
    forgetFastNear(ns);
  }
  void forgetFastNear(std::size_t ns) {
    if (fast_slot_.size() != ns) {
      fast_slot_.assign(ns, -1);
    } else {
      for (const FastNear& n : fast_near_) fast_slot_[static_cast<std::size_t>(n.sphere)] = -1;
    }
    fast_near_.clear();
    fast_unlisted_.clear();
  }

  std::size_t scratchBytes() const {
    return capacityBytes(sphere_far, far_marked_, fast_near_, fast_unlisted_, fast_slot_);
  }

  std::vector<std::uint8_t> sphere_far;

 private:
  static constexpr double kOvershootSkins = 4.0;
  static constexpr double kSearchMargin = 0.5;

  // Whether a sphere that has moved more than the skin since the rebuild
  // may touch a wall whose candidate it is not: wallDistanceBound, a lower
  // bound on the distance, below its radius (the rebuild lists a wall
  // while it is below radius + skin). Only the walls of the sphere's z bin.
  static bool unlistedWallTouches(const View& w, const Moved& moved) {
    const double skin2 = w.skin * w.skin;
    const Spheres& sp = w.spheres;
    for (const std::int32_t f : moved.fast) {
      const std::size_t s = static_cast<std::size_t>(f);
      if (w.grid.cell_of[s] < 0 || !((sp.sx[s] - sp.sx_built[s]).squaredNorm() > skin2)) continue;
      for (const std::int16_t w16 : w.wall_bins.near(sp.sx[s].z())) {
        const std::size_t wall = static_cast<std::size_t>(w16);
        bool listed = false;
        for (std::int32_t k = w.cands.offset[s]; k < w.cands.offset[s + 1]; ++k)
          listed |= static_cast<std::size_t>(w.cands.wall[static_cast<std::size_t>(k)]) == wall;
        if (!listed &&
            wallDistanceBound(w.walls[wall], sp.sx[s]) < radiusOf<Shape>(sp, s) + w.margin)
          return true;
      }
    }
    return false;
  }

  // Whether a pair not in the lists, of a sphere in moved.fast and one of
  // another body, may touch now: the pair pass's own test, on pairs the
  // rebuild's own test did not list. A sphere o that now touches fast
  // sphere s was, at the rebuild, within reach = r_s + r_o + d_s + d_o <=
  // r_s + rmax + d_s + d_max of s, so only the spheres whose centres at
  // the rebuild lie that near s's can.
  //
  // Which spheres those are, and which of them are listed, is a matter of
  // the centres at the rebuild alone, so each fast sphere's unlisted ones
  // within a somewhat wider reach (kSearchMargin skins more) are found in
  // the grid once and kept (fast_near_) until s's reach outgrows it or the
  // next rebuild; each step then tests only those, not the grid.
  bool unlistedPairTouches(const View& w, const Moved& moved, double d_max) {
    const Spheres& sp = w.spheres;
    if (fast_slot_.size() != sp.sx.size()) forgetFastNear(sp.sx.size());
    for (const std::int32_t f : moved.fast) {
      const std::size_t s = static_cast<std::size_t>(f);
      // Widened by far more than the round-off of the sum.
      const double reach = (radiusOf<Shape>(sp, s) + w.rmax + (sp.sx[s] - sp.sx_built[s]).norm() +
                            d_max + w.margin) *
                           (1.0 + 1e-9);
      std::int32_t slot = fast_slot_[s];
      if (slot < 0 || fast_near_[static_cast<std::size_t>(slot)].reach < reach) {
        slot = static_cast<std::int32_t>(fast_near_.size());
        fast_slot_[s] = slot;
        fast_near_.push_back(nearUnlisted(w, s, reach + kSearchMargin * w.skin));
      }
      const FastNear& near = fast_near_[static_cast<std::size_t>(slot)];
      for (std::int32_t k = near.begin; k < near.end; ++k) {
        const std::size_t o = static_cast<std::size_t>(fast_unlisted_[static_cast<std::size_t>(k)]);
        if (mayTouch<Shape>(w.bodies, sp, w.bound_radius, std::min(s, o), std::max(s, o), w.margin))
          return true;
      }
    }
    return false;
  }

  // Fast sphere s's search: the spheres of other bodies whose centres at
  // the rebuild lie within reach (m) of s's, not listed with s, in
  // fast_unlisted_[begin, end).
  struct FastNear {
    double reach;
    std::int32_t sphere, begin, end;
  };
  std::vector<FastNear> fast_near_;          // in the order they were made
  std::vector<std::int32_t> fast_unlisted_;  // their spheres
  std::vector<std::int32_t> fast_slot_;      // per sphere: its latest in fast_near_, or -1
  std::vector<std::int32_t> far_marked_;

  // Finds them in the rebuild's grid (in the cells of the box of
  // half-width reach about s's centre then) and appends them.
  FastNear nearUnlisted(const View& w, std::size_t s, double reach) {
    const CellGrid& gr = w.grid;
    const Spheres& sp = w.spheres;
    const Vec3 p0 = sp.sx_built[s];
    const double rs = radiusOf<Shape>(sp, s), rs_skin = rs + w.list_skin;
    const std::int32_t bs = static_cast<std::int32_t>(bodyOf<Shape>(sp, s));
    FastNear out{reach, static_cast<std::int32_t>(s),
                 static_cast<std::int32_t>(fast_unlisted_.size()), 0};
    const Eigen::Array3i c0 = gr.cellOf(p0 - Vec3::Constant(reach));
    const Eigen::Array3i c1 = gr.cellOf(p0 + Vec3::Constant(reach));
    for (int cz = c0[2]; cz <= c1[2]; ++cz)
      for (int cy = c0[1]; cy <= c1[1]; ++cy) {
        const std::size_t row = gr.row(cy, cz);
        const std::size_t k0 =
            static_cast<std::size_t>(gr.start[row + static_cast<std::size_t>(c0[0])]);
        const std::size_t k1 =
            static_cast<std::size_t>(gr.start[row + static_cast<std::size_t>(c1[0]) + 1]);
        for (std::size_t k = k0; k < k1; ++k) {
          const std::int32_t bo = gr.cell_body[k];
          if (bo == bs) continue;
          const double d2 = (gr.cell_pos[k] - p0).squaredNorm();
          if (!(d2 <= reach * reach)) continue;  // cannot touch s (see above)
          const std::size_t o = static_cast<std::size_t>(gr.items[k]);
          // Listed or not, by the rebuild's test from the lower body's side.
          bool listed;
          if (bs < bo) {
            const double cut = rs + gr.cell_reach[k];
            listed = (gr.cell_pos[k] - p0).squaredNorm() < cut * cut;
          } else {
            const double cut = radiusOf<Shape>(sp, o) + rs_skin;
            listed = (p0 - gr.cell_pos[k]).squaredNorm() < cut * cut;
          }
          if (!listed) fast_unlisted_.push_back(static_cast<std::int32_t>(o));
        }
      }
    out.end = static_cast<std::int32_t>(fast_unlisted_.size());
    return out;
  }
};

}  // namespace ustir::core
