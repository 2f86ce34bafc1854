// The DEM step, compiled once per combination of shape model (sphere,
// multisphere clump, ellipsoid: state/shape.h) and active contact terms
// (tangential friction on/off, rolling friction on/off: contact/contact_law.h),
// as a short list of stage calls over the world's state (state/):
//   1. kickDrift    first half kick and drift (integrate/kick_drift.h);
//      walls turn   (state/wall_state.h)
//      reorder      at the first step and every scene.reorder_steps steps,
//                   bodies sorted along a Morton curve
//                   (neighbor/morton_reorder.h), which forces a rebuild
//   2. rebuild      when a pair or a wall the lists lack may touch
//                   (neighbor/staleness.h): cell grid, Verlet list with
//                   history carried over (neighbor/cell_grid.h,
//                   verlet_list.h), wall candidates
//                   (walls/wall_candidates.h), load balance
//                   (step/load_balance.h)
//   3. pair pass    parallel over pair ranges (contact/pair_pass.h)
//   4. body pass    parallel over body ranges of about equal work: the
//                   shared bodies' kept sums, wall contacts
//                   (walls/wall_forces.h) and rolling torque, the second
//                   half kick v += a dt/2, L += T dt/2, health flags
//   5. health       the first flagged body (lowest slot) stops the run
//                   (step/health.h)
// Instantiated in engine_sphere.cc, engine_multisphere.cc and
// engine_ellipsoid.cc.
#pragma once

#include <algorithm>
#include <cmath>
#include <memory>
#include <string>
#include <vector>

#include "core/dem/contact/pair_pass.h"
#include "core/dem/integrate/kick_drift.h"
#include "core/dem/neighbor/cell_grid.h"
#include "core/dem/neighbor/morton_reorder.h"
#include "core/dem/neighbor/staleness.h"
#include "core/dem/neighbor/verlet_list.h"
#include "core/dem/state/capacity.h"
#include "core/dem/state/world_state.h"
#include "core/dem/step/health.h"
#include "core/dem/step/load_balance.h"
#include "core/dem/walls/wall_candidates.h"
#include "core/dem/walls/wall_forces.h"

namespace ustir::core {

template <typename Shape, typename Law>
class Engine final : public WorldState {
  using Tangential = typename Law::TangentialModel;
  using Rolling = typename Law::RollingModel;

 public:
  explicit Engine(const SceneDef& s) : WorldState(s) {
    rmax_ = *std::max_element(grain.sub_radius.begin(), grain.sub_radius.end());
    inv_inertia_ = grain.inertia.cwiseInverse();
  }

  std::string description() const override {
    std::string d = std::string(Shape::kName) + " + hertz";
    d += Tangential::kNeedsHistory ? " + mindlin" : "";
    d += Rolling::kActive ? " + rolling" : "";
    return d;
  }

  std::size_t bodyScratchBytes() const override {
    return walls_.scratchBytes() +
           capacityBytes(grid_.start, grid_.items, grid_.cell_of, grid_.cell_pos, grid_.cell_reach,
                         grid_.cell_body, moved_.fast, balance_.body_work, balance_.body_shared) +
           staleness_.scratchBytes();
  }
  std::size_t pairScratchBytes() const override {
    std::size_t bytes = verlet_.scratchBytes();
    for (const Deferred& d : deferred_) bytes += d.capacity() * sizeof(BodySum);
    for (const auto& next : wall_touched_next_) bytes += capacityBytes(next);
    return bytes;
  }

  Status step(Executor& ex, std::int64_t steps, const std::atomic<bool>* cancel) override {
    gate_margin = 0.5 * kGateSpeed * dt;
    if (restored) {  // checkpoint: same lists, derived quantities anew
      // Built for this step's margin (a rebuild follows a longer step at once).
      list_margin = gate_margin;
      integrator_.updateDerived(ex, integratorParams(), bodies, spheres);
      // The grid is the rebuild's, a function of the centres then; the
      // wall bins are the walls' (the staleness test searches both).
      if (pairs.first_offset.size() == spheres.sx.size() + 1)
        grid_.template build<Shape>(spheres.sx_built, bodies, spheres, rmax_, listSkin());
      walls_.bins.bin(scene.walls, wallBinCut());
      staleness_.forgetFastNear(spheres.sx.size());
      restored = false;
    }
    if (!primed) {
      reorder();
      integrator_.updateDerived(ex, integratorParams(), bodies, spheres);
      rebuild(ex);
      if (Status s = computeForces(ex, /*kick=*/false); !s.ok()) return s;
      primed = true;
    }
    for (std::int64_t n = 0; n < steps; ++n) {
      if (cancel && (n & 63) == 0 && cancel->load(std::memory_order_relaxed))
        return Error{Error::Kind::kCancelled, "cancelled"};
      if (integrator_.kickDrift(ex, integratorParams(), bodies, spheres, moved_))
        need_rebuild = true;
      staleness_.markFar(moved_, spheres.sx.size());
      t += dt;
      ++step_count;
      walls.advance(scene.walls, dt);
      // On a schedule of steps, not at the rebuilds: the order decides the
      // order of each body's sums, and so must not depend on the skin.
      if (scene.reorder_steps > 0 && step_count % scene.reorder_steps == 0) reorder();
      if (gate_margin > list_margin) need_rebuild = true;  // a longer step than the lists'
      if (need_rebuild || listsStale()) rebuild(ex);
      if (Status s = computeForces(ex, /*kick=*/true); !s.ok()) return s;
    }
    return okStatus();
  }

 private:
  Integrator<Shape> integrator_;
  CellGrid grid_;
  VerletList<Shape, Tangential::kNeedsHistory> verlet_;
  Staleness<Shape> staleness_;
  WallCandidateList<Shape> walls_;
  PairPass<Shape, Law> pair_pass_;
  LoadBalance balance_;
  Moved moved_;                      // the spheres' displacements since the rebuild
  double rmax_ = 0.0;                // the largest sphere radius (m)
  Vec3 inv_inertia_ = Vec3::Zero();  // 1 / the principal moments (1/(kg m^2))

  std::vector<Deferred> deferred_;               // per pair range, in pair order
  std::vector<std::size_t> range_touching_end_;  // per pair range: its contacts' end
  std::vector<RangeSummary> range_summary_;      // per body range
  // Per body range, the wall candidates in contact after this step's pass,
  // in order, with their histories (WallCandidates::touched).
  std::vector<std::vector<WallCandidates::History>> wall_touched_next_;
  // The per-body pass fetches the sphere centres kWallAhead bodies ahead.
  static constexpr std::size_t kWallAhead = 8;

  typename Integrator<Shape>::Params integratorParams() const { return {scene, grain, dt, skin}; }
  double wallBinCut() const { return rmax_ + listSkin(); }
  // The lists' reach beyond the radii (m): the skin and the gate's margin
  // they were built for.
  double listSkin() const { return skin + list_margin; }

  // dir . I^-1 dir for body i in the world frame (1/(kg m^2)), dir a unit
  // vector: with R the body's rotation, I^-1 = R diag(1/I) R^T.
  double inverseInertiaAlong(std::size_t i, const Vec3& dir) const {
    const Vec3& inv_I = inv_inertia_;
    if constexpr (!Shape::kRotates) {
      return inv_I.x();
    } else {
      Mat3 Rm;
      if constexpr (Shape::kEllipsoid) {
        Rm = bodies.R[i];
      } else {
        rigid::rotationMatrix(bodies.q[i].coeffs().data(), Rm.data());
      }
      const Vec3 u = Rm.transpose() * dir;
      return u.cwiseAbs2().dot(inv_I);
    }
  }

  void reorder() {
    if (reorderBodies(bodies, spheres, spheresPerBody<Shape>(spheres), pairs, cands))
      need_rebuild = true;
  }

  bool listsStale() {
    const typename Staleness<Shape>::View view{bodies,      spheres,     grid_,
                                               cands,       walls_.bins, scene.walls,
                                               skin,        rmax_,       grain.bound_radius,
                                               gate_margin, listSkin()};
    return staleness_.stale(view, moved_);
  }

  // Stage 2: cell grid + Verlet list, wall candidates, history carried over.
  void rebuild(Executor& ex) {
    ++stats.rebuilds;
    need_rebuild = false;
    list_margin = gate_margin;
    grid_.template build<Shape>(spheres.sx, bodies, spheres, rmax_, listSkin());
    const std::size_t np = verlet_.build(ex, grid_, spheres, bodies.sphere_was, pairs, spare_pairs);
    const std::size_t ns = spheres.sx.size();
    staleness_.reset(ns);
    walls_.build(ex, scene.walls, spheres, grid_.cell_of, bodies.sphere_was, listSkin(),
                 wallBinCut(), cands, spare_cands);
    stats.wall_candidates = cands.wall.size();
    std::vector<std::int32_t>().swap(bodies.sphere_was);  // till the next reorder
    stats.pairs = np;
    pair_pass_.setPrefetch(np, ns);
    balance_.template balance<Shape>(ex.workShares(), pairs, cands, spheres, bodies.size());
  }

  // Runs f(k, begin, end) on each range k of split (empty ones too), one
  // range per chunk.
  template <typename F>
  static void parallelRanges(Executor& ex, const std::vector<std::size_t>& split, F&& f) {
    ex.parallelFor(split.size() - 1, [&](std::size_t k0, std::size_t k1) {
      for (std::size_t k = k0; k < k1; ++k) f(k, split[k], split[k + 1]);
    });
  }

  // Stage 3 (pairs) and stage 4 (shared bodies' sums, walls, second half
  // kick, health).
  Status computeForces(Executor& ex, bool kick) {
    const double dt_hist = kick ? dt : 0.0;  // priming pass adds no history
    const double m_eff_pp = 0.5 * grain.mass;
    const std::size_t np = pairs.a.size();
    const std::size_t nb = bodies.size();
    const std::size_t parts = static_cast<std::size_t>(ex.concurrency());
    if (!balance_.fits(parts, np, nb))  // another executor, or restored from a checkpoint
      balance_.template balance<Shape>(ex.workShares(), pairs, cands, spheres, nb);
    const std::uint8_t* shared = balance_.body_shared.data();
    contacts.touching_slots.resize(np);
    contacts.contact_overlap.resize(np);
    range_touching_end_.resize(parts);
    deferred_.resize(parts);
    parallelRanges(ex, balance_.pair_split, [&](std::size_t r, std::size_t p0, std::size_t p1) {
      for (std::size_t i = balance_.owned_split[r]; i < balance_.owned_split[r + 1]; ++i) {
        BodySums& b = bodies.sums[i];
        b.F.setZero();
        b.T.setZero();
        b.overlap = 0.0;
        b.roll = 0.0;
        if constexpr (Rolling::kActive) b.spin = Rolling::direction(bodies.omega[i]);
      }
      deferred_[r].clear();
      range_touching_end_[r] =
          pair_pass_.run(*this, shared, p0, p1, m_eff_pp, dt_hist, deferred_[r]);
    });
    range_summary_.assign(parts, RangeSummary{});
    wall_touched_next_.resize(parts);
    parallelRanges(ex, balance_.body_split, [&](std::size_t range, std::size_t b0, std::size_t b1) {
      range_summary_[range] = bodyPass(b0, b1, kick, dt_hist, wall_touched_next_[range]);
    });
    // The ranges' histories in order: in candidate order.
    if (parts == 1) {
      std::swap(cands.touched, wall_touched_next_[0]);
    } else {
      cands.touched.clear();
      for (const auto& next : wall_touched_next_)
        cands.touched.insert(cands.touched.end(), next.begin(), next.end());
    }
    // Ranges in body order: the first range's first fault is the lowest
    // body's, as a serial loop would report it.
    RangeSummary all;
    for (const RangeSummary& sum : range_summary_) {
      all.wall_contacts += sum.wall_contacts;
      all.worst = std::max(all.worst, sum.worst);
      if (all.fault == Fault::kNone && sum.fault != Fault::kNone) {
        all.fault = sum.fault;
        all.fault_body = sum.fault_body;
        all.fault_overlap = sum.fault_overlap;
      }
    }
    // Each contact once.
    stats.contacts = 0;
    for (std::size_t r = 0; r < parts; ++r)
      stats.contacts += range_touching_end_[r] - balance_.pair_split[r];
    stats.wall_contacts = all.wall_contacts;
    stats.max_overlap_ratio = all.worst / grain.minor_semi_axis;
    stats.overlap_fault = all.fault == Fault::kOverlap;
    if (all.fault != Fault::kNone)
      return physicsError(describeFault(ex, *this, balance_.pair_split, range_touching_end_,
                                        all.fault_body, all.fault, all.fault_overlap));
    return okStatus();
  }

  // Stage 4 over bodies [b0, b1): the shared bodies' sums, range by range,
  // each range's in pair order (a body's come from its owned range and
  // earlier ones); wall contacts, with this range's candidates' histories
  // read from the first of its candidates in cands.touched on and written
  // to next; the second half kick; health flags.
  RangeSummary bodyPass(std::size_t b0, std::size_t b1, bool kick, double dt_hist,
                        std::vector<WallCandidates::History>& next) {
    Bodies& bd = bodies;
    const Spheres& sp = spheres;
    const double h = 0.5 * dt;
    const double inv_m = 1.0 / grain.mass;
    const Vec3 g = scene.gravity;
    const double vmax2 = scene.health.max_speed_m_s * scene.health.max_speed_m_s;
    const double overlap_limit = overlap_limit_fraction * grain.minor_semi_axis;
    const std::size_t per = spheresPerBody<Shape>(sp);
    const bool prefetch = pair_pass_.prefetching();
    const std::uint8_t* sphere_far = staleness_.sphere_far.data();
    for (std::size_t r = 0; r < deferred_.size(); ++r)
      for (const BodySum& e : deferred_[r]) {
        const std::size_t i = static_cast<std::size_t>(e.body);
        if (i >= b0 && i < b1)
          addSum<Rolling>(bd.sums[i], e.fp, e.torque, e.F_n, e.lever, e.overlap, pp.mu_r);
      }
    next.clear();
    std::size_t hc = static_cast<std::size_t>(firstTouchedFrom(cands, cands.offset[b0 * per]) -
                                              cands.touched.begin());
    RangeSummary sum;
    for (std::size_t i = b0; i < b1; ++i) {
      // Since the blade test reads the sphere centres only for spheres far
      // from their centres at the rebuild, the walls' reads of the
      // centres, the centres at the rebuild (a wake run out) and the radii
      // are too sparse for the hardware to foresee: fetched kWallAhead
      // bodies ahead.
      if (prefetch && i + kWallAhead < b1) {
        const std::size_t s0 = (i + kWallAhead) * per, s1 = s0 + per - 1;
        __builtin_prefetch(&sp.sx[s0]);
        __builtin_prefetch(&sp.sx[s1]);
        __builtin_prefetch(&sp.sx_built[s0]);
        __builtin_prefetch(&sp.sx_built[s1]);
        if constexpr (kIsClump<Shape>) {
          __builtin_prefetch(&sp.sphere_radius[s0]);
          __builtin_prefetch(&sp.sphere_radius[s1]);
        }
      }
      if (bd.lost[i]) {  // its histories kept as they are
        for (;
             hc < cands.touched.size() && cands.touched[hc].candidate < cands.offset[(i + 1) * per];
             ++hc)
          next.push_back(cands.touched[hc]);
        continue;
      }
      Vec3 f = bd.sums[i].F, tq = bd.sums[i].T;
      double max_overlap = bd.sums[i].overlap;
      double roll = bd.sums[i].roll;
      sum.wall_contacts += static_cast<std::size_t>(WallForces<Shape, Law>::ofBody(
          *this, sphere_far, i, f, tq, roll, max_overlap, dt_hist, hc, next));
      // The rolling torques oppose the spin (its direction set by the pair
      // pass), capped so that they can only take it away.
      if constexpr (Rolling::kActive) {
        const Vec3& spin = bd.sums[i].spin;
        tq += Rolling::bodyTorque(roll, spin, bd.omega[i], dt,
                                  [&] { return inverseInertiaAlong(i, spin); });
      }
      bd.sums[i].F = f;
      bd.sums[i].T = tq;
      // The second half kick. omega is left as it was: stage 1 sets it
      // anew from L before anything reads it (the next step's, or the
      // next call's; a checkpoint's restore recomputes it).
      if (kick) {
        bd.v[i] += (f * inv_m + g) * h;
        bd.L[i] += tq * h;
      }
      sum.worst = std::max(sum.worst, max_overlap);
      // One test for all nine numbers: a NaN or an infinity makes the sum
      // non-finite (inf - inf is NaN).
      Fault fault = Fault::kNone;
      if (!std::isfinite(bd.x[i].sum() + bd.v[i].sum() + bd.L[i].sum())) {
        fault = Fault::kNotFinite;
      } else if (bd.v[i].squaredNorm() > vmax2) {
        fault = Fault::kSpeed;
      } else if (max_overlap > overlap_limit) {
        fault = Fault::kOverlap;
      }
      if (fault != Fault::kNone && sum.fault == Fault::kNone) {
        sum.fault = fault;
        sum.fault_body = i;
        sum.fault_overlap = max_overlap;
      }
    }
    return sum;
  }
};

// The engine for shape model Shape, with the contact terms the scene's
// parameters switch on (engine_<shape>.cc).
template <typename Shape>
std::unique_ptr<WorldState> makeForShape(const SceneDef& s);

}  // namespace ustir::core
