// Stage 3 of the step, the pair pass: for each listed pair that touches,
// the geometry kernel (sphere-sphere, or ellipsoid-ellipsoid in
// geometry/ellipsoid.h) gives a ContactGeometry, the law (contact_law.h)
// its force, and the force and torques go to the two bodies
// (accumulate.h); each pair updates its own history. Sphere pairs go in
// batches through a branch-free cheap test, then the contacts, one at a
// time or four at once in AVX2 lanes with the scalar code's bits.
// Ellipsoid pairs go through their cheap tests one at a time; with the
// AVX2 kernel the warm-started solves then go four at once
// (solveEllipsoidPairs4) and the contacts' law four at once, again with
// the scalar code's bits.
#pragma once

#include <algorithm>
#include <array>
#include <cstring>
#include <vector>

#include "core/dem/contact/accumulate.h"
#include "core/dem/contact/contact_law.h"
#include "core/dem/contact/contact_radius.h"
#include "core/dem/geometry/ellipsoid.h"
#include "core/dem/geometry/sphere_pair.h"
#include "core/dem/lanes.h"
#include "core/dem/state/may_touch.h"
#include "core/dem/state/world_state.h"

namespace ustir::core {

// Every cache line that *p may lie on, not only its first byte's: a
// 3-vector (24 bytes) straddles two lines in a quarter of the slots.
template <int kWrite = 0, typename T>
[[gnu::always_inline]] inline void prefetchLines(const T* p) {
  const char* c = reinterpret_cast<const char*>(p);
  for (std::size_t o = 0; o < sizeof(T); o += 64) __builtin_prefetch(c + o, kWrite);
  __builtin_prefetch(c + sizeof(T) - 1, kWrite);
}

template <typename Shape, typename Law>
class PairPass {
  using Tangential = typename Law::TangentialModel;
  using Rolling = typename Law::RollingModel;

 public:
  // Past a few MB the pair pass waits on memory: the loads of the b
  // sphere's centre and radius in the cheap test and of a contact's
  // history stall the most. Those are fetched kTestAhead pairs and kAhead
  // contacts ahead; below that size (all in cache) the prefetches only
  // cost instructions. Set at each rebuild from the pairs and spheres.
  void setPrefetch(std::size_t np, std::size_t ns) {
    prefetch_ = (np + ns) * sizeof(Vec3) > kPrefetchBytes;
  }
  bool prefetching() const { return prefetch_; }

  // The pass over pairs [p0, p1): adds each contact to its bodies' sums,
  // or to out for a shared body, writes the contacts' pairs and overlaps
  // from index p0 on (WorldState::contacts) and returns their end.
  // m_eff: the pairs' effective mass (kg); dt_hist: the step the history
  // advances by (s; 0 for the priming pass).
  std::size_t run(WorldState& w, const std::uint8_t* shared, std::size_t p0, std::size_t p1,
                  double m_eff, double dt_hist, Deferred& out) {
    if constexpr (Shape::kEllipsoid) {
#if USTIR_HAVE_LANES
      if constexpr (Law::kHasLanes)
        if (contactKernel() == ContactKernel::kAvx2)
          return ellipsoidPairsLanes(w, shared, p0, p1, m_eff, dt_hist, out);
#endif
      std::size_t nc = p0;  // the range's next contact
      ContactGeometry g;
      for (std::size_t p = p0; p < p1; ++p) {
        if (!ellipsoidGeometry(w, p, g)) continue;
        w.contacts.touching_slots[nc] = static_cast<std::int32_t>(p);
        nc += contactForce(w, shared, p, g, nc, m_eff, dt_hist, out) ? 1 : 0;
      }
      return nc;
    } else {
      // The AVX2 kernel only for a law all of whose terms have the lane
      // form (ContactLaw::kHasLanes), the scalar one otherwise.
#if USTIR_HAVE_LANES
      if constexpr (Law::kHasLanes)
        if (contactKernel() == ContactKernel::kAvx2)
          return spherePairsAvx2(w, shared, p0, p1, m_eff, dt_hist, out);
#endif
      return spherePairsWith<false>(w, shared, p0, p1, m_eff, dt_hist, out);
    }
  }

  // Clears pair p's contact (its histories and R*) if it touched.
  [[gnu::always_inline]] static inline void noContact(PairList& pairs, std::size_t p) {
    if (!pairs.touching[p]) return;  // cleared already
    clearContact(pairs, p);
  }
  // The same whether it touched or not (a pair the law has just let go,
  // or found not to act).
  [[gnu::always_inline]] static inline void clearContact(PairList& pairs, std::size_t p) {
    pairs.touching[p] = 0;
    pairs.h_n[p] = kNewContact;
    if constexpr (Shape::kEllipsoid) pairs.R_used[p] = 0.0;
    if constexpr (Tangential::kNeedsHistory) pairs.delta_t[p].setZero();
  }

 private:
  static constexpr std::size_t kTestAhead = 64, kAhead = 8;
  static constexpr std::size_t kPrefetchBytes = std::size_t{4} << 20;
#if USTIR_HAVE_LANES
  static constexpr std::size_t kLaneWidth = lanes::kWidth;
#else
  static constexpr std::size_t kLaneWidth = 1;
#endif
  bool prefetch_ = false;

#if USTIR_HAVE_LANES
  // The same loop compiled for AVX2 (and so, inlined, all it calls).
  [[gnu::target("avx2")]] std::size_t spherePairsAvx2(WorldState& w, const std::uint8_t* shared,
                                                      std::size_t p0, std::size_t p1, double m_eff,
                                                      double dt_hist, Deferred& out) {
    return spherePairsWith<true>(w, shared, p0, p1, m_eff, dt_hist, out);
  }
#endif

  // In batches, first the cheap test of every pair, branch-free, picking
  // out those that may act: within the gate's margin (contact_law.h) or in
  // contact at the last step (about 1 in 6; kLanes: four pairs at once,
  // testLanes), then
  // the contacts of the batch in one straight loop: one at a time, or four
  // at once (kLanes, contactLanes) with the last one to three carried over
  // to the next batch and the range's last few one at a time. Unlike one
  // loop with a hard-to-predict branch per pair, the second loop lets the
  // processor overlap the long chains of dependent square roots and
  // divisions of consecutive contacts. Each pair updates only its own
  // history, and the contacts are written (and added to their bodies) in
  // pair order, as one loop would: the split into passes changes no result.
  template <bool kLanes>
  [[gnu::always_inline]] inline std::size_t spherePairsWith(WorldState& w,
                                                            const std::uint8_t* shared,
                                                            std::size_t p0, std::size_t p1,
                                                            double m_eff, double dt_hist,
                                                            Deferred& out) {
    constexpr std::size_t kBatch = 256;
    constexpr std::size_t kW = kLanes ? kLaneWidth : 1;
    PairList& pairs = w.pairs;
    std::array<std::int32_t, kBatch + kW - 1> near;
    std::size_t nc = p0, n = 0;
    for (std::size_t q0 = p0; q0 < p1; q0 += kBatch) {
      const std::size_t q1 = std::min(p1, q0 + kBatch);
      const std::size_t carried = n;
      std::size_t p = q0;
#if USTIR_HAVE_LANES
      if constexpr (kLanes) {
        for (; p + kLaneWidth <= q1; p += kLaneWidth) {
          if (prefetch_)
            for (std::size_t j = p + kTestAhead; j < std::min(p1, p + kTestAhead + kLaneWidth); ++j)
              prefetchTest(w, j);
          n = testLanes(w, p, near.data(), n);
        }
      }
#endif
      for (; p < q1; ++p) {
        if (prefetch_ && p + kTestAhead < p1) prefetchTest(w, p + kTestAhead);
        // Within the gate's margin, or a contact in hand (the law ends it).
        const bool may = mayTouch<Shape>(w.bodies, w.spheres, w.grain.bound_radius,
                                         static_cast<std::size_t>(pairs.a[p]),
                                         static_cast<std::size_t>(pairs.b[p]), w.gate_margin);
        near[n] = static_cast<std::int32_t>(p);
        n += (may | (pairs.touching[p] != 0)) ? 1 : 0;
      }
      if (prefetch_)
        for (std::size_t k = carried; k < std::min(n, kAhead); ++k)
          prefetchContact(w, static_cast<std::size_t>(near[k]));
      std::size_t k = 0;
      for (; k + kW <= n; k += kW) {
        if (prefetch_)
          for (std::size_t j = k + kAhead; j < std::min(n, k + kAhead + kW); ++j)
            prefetchContact(w, static_cast<std::size_t>(near[j]));
        if constexpr (kW == 1) {
          w.contacts.touching_slots[nc] = near[k];
          nc += pairForce(w, shared, static_cast<std::size_t>(near[k]), nc, m_eff, dt_hist, out)
                    ? 1
                    : 0;
        } else {
#if USTIR_HAVE_LANES
          nc = contactLanes(w, shared, &near[k], nc, m_eff, dt_hist, out);
#endif
        }
      }
      std::copy(near.begin() + static_cast<std::ptrdiff_t>(k),
                near.begin() + static_cast<std::ptrdiff_t>(n), near.begin());
      n -= k;
    }
    for (std::size_t k = 0; k < n; ++k) {
      w.contacts.touching_slots[nc] = near[k];
      const std::size_t p = static_cast<std::size_t>(near[k]);
      if constexpr (kLanes) {
        nc += pairForceOutOfLine(w, shared, p, nc, m_eff, dt_hist, out) ? 1 : 0;
      } else {
        nc += pairForce(w, shared, p, nc, m_eff, dt_hist, out) ? 1 : 0;
      }
    }
    return nc;
  }

  // pairForce, called: the lanes' loop takes only the range's last one to
  // three contacts one at a time, and inlining the scalar contact law there
  // as well doubled the sanitizer build's compile time.
  [[gnu::noinline]] bool pairForceOutOfLine(WorldState& w, const std::uint8_t* shared,
                                            std::size_t p, std::size_t c, double m_eff,
                                            double dt_hist, Deferred& out) {
    return pairForce(w, shared, p, c, m_eff, dt_hist, out);
  }

#if USTIR_HAVE_LANES
  // Pairs pk[0..3], which touch by the cheap test, as pairForce would take
  // them one after the other, in four lanes: the inputs gathered, then
  // pairForce's geometry (spherePairGeometry) and lawLanes. Inlined in
  // spherePairsAvx2 only. Returns the next contact index.
  [[gnu::always_inline]] inline std::size_t contactLanes(WorldState& w, const std::uint8_t* shared,
                                                         const std::int32_t* pk, std::size_t nc,
                                                         double m_eff, double dt_hist,
                                                         Deferred& out) {
    using lanes::V;
    constexpr int W = lanes::kWidth;
    const PairList& pairs = w.pairs;
    const Spheres& sp = w.spheres;
    std::size_t p[W], sa[W], sb[W], ia[W], ib[W];
    for (int l = 0; l < W; ++l) {
      p[l] = static_cast<std::size_t>(pk[l]);
      sa[l] = static_cast<std::size_t>(pairs.a[p[l]]);
      sb[l] = static_cast<std::size_t>(pairs.b[p[l]]);
      ia[l] = bodyOf<Shape>(sp, sa[l]);
      ib[l] = bodyOf<Shape>(sp, sb[l]);
    }
    const auto of_sa = [&](int l) { return sa[l]; };
    const auto of_sb = [&](int l) { return sb[l]; };
    const ContactGeometryOf<V> g =
        spherePairGeometry(lanes::gather3(sp.sx.data(), of_sa), lanes::gather3(sp.sx.data(), of_sb),
                           lanes::gather([&](int l) { return radiusOf<Shape>(sp, sa[l]); }),
                           lanes::gather([&](int l) { return radiusOf<Shape>(sp, sb[l]); }));
    return lawLanes(w, shared, p, ia, ib, g, nc, m_eff, dt_hist, out);
  }

  // Ellipsoid pairs pk[0 .. n) with their geometries gk (ellipsoidGeometry,
  // n a multiple of four), four at a time through lawLanes: what
  // contactForce does for each, in pair order, with its bits. Returns the
  // next contact index.
  [[gnu::target("avx2")]] [[gnu::noinline]] std::size_t ellipsoidLawAvx2(
      WorldState& w, const std::uint8_t* shared, const std::int32_t* pk, const ContactGeometry* gk,
      std::size_t n, std::size_t nc, double m_eff, double dt_hist, Deferred& out) {
    using lanes::V;
    constexpr int W = lanes::kWidth;
    for (std::size_t k = 0; k + W <= n; k += W) {
      std::size_t p[W], ia[W], ib[W];
      for (int l = 0; l < W; ++l) {
        p[l] = static_cast<std::size_t>(pk[k + static_cast<std::size_t>(l)]);
        ia[l] = bodyOf<Shape>(w.spheres, static_cast<std::size_t>(w.pairs.a[p[l]]));
        ib[l] = bodyOf<Shape>(w.spheres, static_cast<std::size_t>(w.pairs.b[p[l]]));
      }
      const ContactGeometry* gl = gk + k;
      ContactGeometryOf<V> g;
      g.normal = {lanes::gather([&](int l) { return gl[l].normal.x(); }),
                  lanes::gather([&](int l) { return gl[l].normal.y(); }),
                  lanes::gather([&](int l) { return gl[l].normal.z(); })};
      g.point = {lanes::gather([&](int l) { return gl[l].point.x(); }),
                 lanes::gather([&](int l) { return gl[l].point.y(); }),
                 lanes::gather([&](int l) { return gl[l].point.z(); })};
      g.overlap = lanes::gather([&](int l) { return gl[l].overlap; });
      g.R_eff = lanes::gather([&](int l) { return gl[l].R_eff; });
      nc = lawLanes(w, shared, p, ia, ib, g, nc, m_eff, dt_hist, out);
    }
    return nc;
  }

  // The ellipsoid pass with the law in lanes: the geometry of each pair
  // in turn (ellipsoidGeometry, scalar), the pairs that may act and their
  // geometries gathered in batches, each batch's groups of four through
  // ellipsoidLawAvx2 and the range's last one to three through
  // contactForce. Each pair updates only its own history and the contacts
  // are added in pair order, so the state is the scalar pass's, bit for
  // bit.
  std::size_t ellipsoidPairsLanes(WorldState& w, const std::uint8_t* shared, std::size_t p0,
                                  std::size_t p1, double m_eff, double dt_hist, Deferred& out) {
    constexpr std::size_t kBatch = 64;  // a multiple of the lane width
    std::array<std::int32_t, kBatch> near{};
    std::array<ContactGeometry, kBatch> geo;
    std::size_t nc = p0, n = 0;
    // The pairs left to the solver, in pair order, until four of them are
    // warm starts (or the queue is full): then solved, the warm ones four
    // at once, and judged in pair order.
    constexpr std::size_t kQueue = 16;
    std::array<EllipsoidPending, kQueue> queue;
    std::array<EllipsoidSolve, kQueue> solved;
    std::size_t nq = 0, nwarm = 0;
    std::size_t warm_at[lanes::kWidth];
    const auto flush = [&] {
      if (nwarm == lanes::kWidth) {
        const Bodies& bd = w.bodies;
        const double abc = w.scene.semi_axes.prod();
        EllipsoidRef A[lanes::kWidth], B[lanes::kWidth];
        const Vec3* n0[lanes::kWidth];
        EllipsoidSolve four[lanes::kWidth];
        for (std::size_t l = 0; l < lanes::kWidth; ++l) {
          const EllipsoidPending& q = queue[warm_at[l]];
          A[l] = EllipsoidRef{&bd.x[q.ia], &bd.M[q.ia], abc};
          B[l] = EllipsoidRef{&bd.x[q.ib], &bd.M[q.ib], abc};
          n0[l] = &q.n0;
        }
        solveEllipsoidPairs4(A, B, n0, four);
        for (std::size_t l = 0; l < lanes::kWidth; ++l) solved[warm_at[l]] = four[l];
      }
      for (std::size_t k = 0; k < nq; ++k) {
        if (!queue[k].warm || nwarm < lanes::kWidth) solved[k] = ellipsoidSolve(w, queue[k]);
        ContactGeometry g = solved[k].geometry;
        if (!ellipsoidSolved(w, queue[k], g)) continue;
        near[n] = static_cast<std::int32_t>(queue[k].p);
        geo[n] = g;
        if (++n == kBatch) {
          nc = ellipsoidLawAvx2(w, shared, near.data(), geo.data(), n, nc, m_eff, dt_hist, out);
          n = 0;
        }
      }
      nq = 0;
      nwarm = 0;
    };
    // In batches, first the cheap tests four pairs at a time
    // (ellipsoidTestLanes, branch-free: about three pairs in four end
    // there), then ellipsoidPrepare for the pairs left, in pair order.
    constexpr std::size_t kTest = 256;
    std::array<std::int32_t, kTest> left;
    for (std::size_t q0 = p0; q0 < p1; q0 += kTest) {
      const std::size_t q1 = std::min(p1, q0 + kTest);
      const std::size_t nl = ellipsoidTestsAvx2(w, q0, q1, left.data());
      for (std::size_t k = 0; k < nl; ++k) {
        if (!ellipsoidPrepare(w, static_cast<std::size_t>(left[k]), queue[nq])) continue;
        if (queue[nq].warm) warm_at[nwarm++] = nq;
        ++nq;
        if (nwarm == lanes::kWidth || nq == kQueue) flush();
      }
    }
    flush();
    const std::size_t full = n - n % kLaneWidth;
    nc = ellipsoidLawAvx2(w, shared, near.data(), geo.data(), full, nc, m_eff, dt_hist, out);
    for (std::size_t k = full; k < n; ++k) {
      const std::size_t p = static_cast<std::size_t>(near[k]);
      w.contacts.touching_slots[nc] = near[k];
      nc += contactForce(w, shared, p, geo[k], nc, m_eff, dt_hist, out) ? 1 : 0;
    }
    return nc;
  }

  // ellipsoidTestLanes over pairs [q0, q1), four at a time, and the last
  // one to three left to ellipsoidPrepare: the pairs left, in pair order,
  // in left[0 ..), and their count returned.
  [[gnu::target("avx2")]] [[gnu::noinline]] std::size_t ellipsoidTestsAvx2(WorldState& w,
                                                                           std::size_t q0,
                                                                           std::size_t q1,
                                                                           std::int32_t* left) {
    std::size_t n = 0, p = q0;
    for (; p + lanes::kWidth <= q1; p += lanes::kWidth) n = ellipsoidTestLanes(w, p, left, n);
    for (; p < q1; ++p) left[n++] = static_cast<std::int32_t>(p);
    return n;
  }

  // ellipsoidPrepare's first two tests of pairs p .. p + 3 in four lanes,
  // the same operations in the same order. Appends to left (from index n
  // on, in pair order) the pairs it leaves to ellipsoidPrepare: those in
  // contact at the last step, and those whose bounding spheres are within
  // the margin and that are not still proven apart by their separating
  // plane. Of the others, each pair whose bounding spheres are apart loses
  // its warm start, as in ellipsoidPrepare (its contact is cleared
  // already: it is not touching); the rest are still proven apart and
  // stay as they are. Returns the new count. Inlined in
  // ellipsoidTestsAvx2 only.
  [[gnu::always_inline]] inline std::size_t ellipsoidTestLanes(WorldState& w, std::size_t p,
                                                               std::int32_t* left, std::size_t n) {
    using lanes::V;
    constexpr int W = lanes::kWidth;
    PairList& pairs = w.pairs;
    const Bodies& bd = w.bodies;
    std::size_t ia[W], ib[W];
    for (int l = 0; l < W; ++l) {
      ia[l] = static_cast<std::size_t>(pairs.a[p + static_cast<std::size_t>(l)]);
      ib[l] = static_cast<std::size_t>(pairs.b[p + static_cast<std::size_t>(l)]);
    }
    // mayTouch's test for ellipsoids.
    const double reach = 2.0 * w.grain.bound_radius + w.gate_margin;
    const lanes::V3 d = lanes::gather3(bd.x.data(), [&](int l) { return ib[l]; }) -
                        lanes::gather3(bd.x.data(), [&](int l) { return ia[l]; });
    const int may = lanes::signMask(lanes::squaredNorm(d) < lanes::splat<V>(reach * reach));
    const V moved = lanes::gather([&](int l) { return bd.travel[ia[l]]; }) +
                    lanes::gather([&](int l) { return bd.travel[ib[l]]; });
    const V until =
        lanes::gather([&](int l) { return pairs.apart_until[p + static_cast<std::size_t>(l)]; });
    const int apart = lanes::signMask(moved < until);
    std::uint32_t touching, warm;
    std::memcpy(&touching, &pairs.touching[p], sizeof touching);
    std::memcpy(&warm, &pairs.warm_ok[p], sizeof warm);
    std::uint32_t keep = 0;  // bit 8l: pair p + l keeps its warm start
    for (int l = 0; l < W; ++l) {
      const std::uint32_t t = (touching >> (8 * l)) & 1u,
                          m = static_cast<std::uint32_t>(may >> l) & 1u;
      const std::uint32_t proven = static_cast<std::uint32_t>(apart >> l) & (warm >> (8 * l)) & 1u;
      left[n] = static_cast<std::int32_t>(p + static_cast<std::size_t>(l));
      n += t | (m & (proven ^ 1u));
      keep |= (m | t) << (8 * l);
    }
    // warm_ok is 0 or 1: cleared where the bounding spheres are apart and
    // the pair is not touching.
    warm &= keep;
    std::memcpy(&pairs.warm_ok[p], &warm, sizeof warm);
    return n;
  }

  // The contact law of four contacts, pairs p[0..3] of bodies ia, ib with
  // geometries g, in lanes: the relative velocity, the law and addContact's
  // products on lanes::V (the same templates, so each lane's numbers are
  // the scalar code's bit for bit), then, one lane after the other, what
  // contactForce writes. Returns the next contact index.
  [[gnu::always_inline]] inline std::size_t lawLanes(WorldState& w, const std::uint8_t* shared,
                                                     const std::size_t* p, const std::size_t* ia,
                                                     const std::size_t* ib,
                                                     const ContactGeometryOf<lanes::V>& g,
                                                     std::size_t nc, double m_eff, double dt_hist,
                                                     Deferred& out) {
    using lanes::V;
    using lanes::V3;
    constexpr int W = lanes::kWidth;
    PairList& pairs = w.pairs;
    Bodies& bd = w.bodies;
    const auto of_ia = [&](int l) { return ia[l]; };
    const auto of_ib = [&](int l) { return ib[l]; };
    // The relative velocity (pointVelocity).
    const V3 r_a = g.point - lanes::gather3(bd.x.data(), of_ia);
    const V3 r_b = g.point - lanes::gather3(bd.x.data(), of_ib);
    const V3 v_rel = (lanes::gather3(bd.v.data(), of_ia) +
                      lanes::cross(lanes::gather3(bd.omega.data(), of_ia), r_a)) -
                     (lanes::gather3(bd.v.data(), of_ib) +
                      lanes::cross(lanes::gather3(bd.omega.data(), of_ib), r_b));
    V3 delta{};
    if constexpr (Tangential::kNeedsHistory)
      delta = lanes::gather3(pairs.delta_t.data(), [&](int l) { return p[l]; });
    V h_n = lanes::gather([&](int l) { return pairs.h_n[p[l]]; });
    V d_n = lanes::gather([&](int l) { return pairs.d_n[p[l]]; });
    // A lane that does not act after all (a gap the window does not cross;
    // pairForce stops there) is evaluated too, raising no floating-point
    // exception (HertzNormal), and its results are dropped.
    const ContactForceOf<V> cf =
        Law::evaluate(w.pp, g, v_rel, m_eff, w.dt, dt_hist, delta, h_n, d_n);
    // addContact's products: the torques r x fp and the levers |r|.
    const V3 minus = -cf.force;
    const V3 torque_a = lanes::cross(r_a, cf.force), torque_b = lanes::cross(r_b, minus);
    const V lever_a = Rolling::lever(r_a), lever_b = Rolling::lever(r_b);
    const auto at = [](const V3& u, int l) { return Vec3(u.x[l], u.y[l], u.z[l]); };
    for (int l = 0; l < W; ++l) {
      if (!cf.active[l]) {
        clearContact(pairs, p[l]);
        continue;
      }
      w.contacts.touching_slots[nc] = static_cast<std::int32_t>(p[l]);
      pairs.touching[p[l]] = 1;
      pairs.h_n[p[l]] = h_n[l];
      pairs.d_n[p[l]] = d_n[l];
      w.contacts.contact_overlap[nc] = g.overlap[l];
      if constexpr (Tangential::kNeedsHistory) pairs.delta_t[p[l]] = at(delta, l);
      addToBody<Rolling>(bd.sums, shared, ia[l], at(cf.force, l), at(torque_a, l), cf.F_n[l],
                         lever_a[l], g.overlap[l], w.pp.mu_r, out);
      addToBody<Rolling>(bd.sums, shared, ib[l], at(minus, l), at(torque_b, l), cf.F_n[l],
                         lever_b[l], g.overlap[l], w.pp.mu_r, out);
      ++nc;
    }
    return nc;
  }

  // The cheap test (mayTouch) of pairs p .. p + 3 in four lanes, the same
  // operations in the same order: appends those that may act (within the
  // gate's margin, or in contact at the last step) to near (from index n
  // on, in pair order). Returns the new count. Inlined in spherePairsAvx2
  // only.
  [[gnu::always_inline]] inline std::size_t testLanes(WorldState& w, std::size_t p,
                                                      std::int32_t* near, std::size_t n) {
    constexpr int W = lanes::kWidth;
    PairList& pairs = w.pairs;
    const Spheres& sp = w.spheres;
    std::size_t sa[W], sb[W];
    for (int l = 0; l < W; ++l) {
      sa[l] = static_cast<std::size_t>(pairs.a[p + static_cast<std::size_t>(l)]);
      sb[l] = static_cast<std::size_t>(pairs.b[p + static_cast<std::size_t>(l)]);
    }
    const int may = lanes::signMask(spheresMayTouch(
        lanes::gather3(sp.sx.data(), [&](int l) { return sa[l]; }),
        lanes::gather3(sp.sx.data(), [&](int l) { return sb[l]; }),
        lanes::gather([&](int l) { return radiusOf<Shape>(sp, sa[l]); }),
        lanes::gather([&](int l) { return radiusOf<Shape>(sp, sb[l]); }), w.gate_margin));
    std::uint32_t touching;
    std::memcpy(&touching, &pairs.touching[p], sizeof touching);
    for (int l = 0; l < W; ++l) {
      near[n] = static_cast<std::int32_t>(p + static_cast<std::size_t>(l));
      n += static_cast<std::size_t>(((may >> l) | (touching >> (8 * l))) & 1);
    }
    return n;
  }
#endif

  // What the cheap test of pair p reads of its b sphere (the a spheres
  // come in order).
  [[gnu::always_inline]] static inline void prefetchTest(const WorldState& w, std::size_t p) {
    const std::size_t sb = static_cast<std::size_t>(w.pairs.b[p]);
    prefetchLines(&w.spheres.sx[sb]);
    if constexpr (Shape::kRotates) __builtin_prefetch(&w.spheres.sphere_radius[sb]);
  }
  // What the contact of pair p reads: its history and its b body's state.
  [[gnu::always_inline]] static inline void prefetchContact(const WorldState& w, std::size_t p) {
    if constexpr (Tangential::kNeedsHistory) prefetchLines<1>(&w.pairs.delta_t[p]);
    __builtin_prefetch(&w.pairs.h_n[p], 1);
    __builtin_prefetch(&w.pairs.d_n[p], 1);
    // The b body's state, which the contact reads and adds to (the a
    // bodies come in order). Its index by arithmetic, not from the
    // sphere_body table: a load there misses the cache about as often as
    // the state itself and holds up the prefetches behind it.
    const std::size_t sb = static_cast<std::size_t>(w.pairs.b[p]);
    // Its centre again: the cheap test read it up to a batch of pairs
    // before, about an L1's worth of lines ago.
    prefetchLines(&w.spheres.sx[sb]);
    std::size_t ib = sb;
    if constexpr (kIsClump<Shape>) {
      __builtin_prefetch(&w.spheres.sphere_body[sb]);
      // s / per exactly: (s + 1/2) / per lies at least 1/(2 per) from an
      // integer, far beyond the product's rounding (s < 2^31).
      ib = static_cast<std::size_t>((static_cast<double>(sb) + 0.5) * w.spheres.inv_per_body);
    }
    prefetchLines(&w.bodies.x[ib]);
    prefetchLines(&w.bodies.v[ib]);
    prefetchLines(&w.bodies.omega[ib]);
    // And its sums, which addSum reads and writes (80 bytes: two lines or
    // three).
    prefetchLines<1>(&w.bodies.sums[ib]);
  }

  // Sphere pair p's contact, if it touches: its force and torques are
  // added to the two bodies (addToBody), its overlap kept at contact index
  // c, for a fault's message (returns true), and its history is updated;
  // else it is cleared. (Ellipsoid pairs: ellipsoidGeometry, then
  // contactForce.)
  inline bool pairForce(WorldState& w, const std::uint8_t* shared, std::size_t p, std::size_t c,
                        double m_eff, double dt_hist, Deferred& out) {
    static_assert(!Shape::kEllipsoid);
    PairList& pairs = w.pairs;
    const Spheres& sp = w.spheres;
    const std::size_t sa = static_cast<std::size_t>(pairs.a[p]);
    const std::size_t sb = static_cast<std::size_t>(pairs.b[p]);
    // A new contact acts from a gap below the margin on; one in hand
    // (enduring) until the law lets it go (contact_law.h).
    const double margin = w.gate_margin;
    const bool enduring = pairs.touching[p] && pairs.h_n[p] != kNewContact;
    const lanes::V3T<double> ca = toV3T(sp.sx[sa]), cb = toV3T(sp.sx[sb]);
    const double ra = radiusOf<Shape>(sp, sa), rb = radiusOf<Shape>(sp, sb);
    if (!enduring && !spheresMayTouch(ca, cb, ra, rb, margin)) {
      noContact(pairs, p);
      return false;
    }
    const ContactGeometry g = toContactGeometry(spherePairGeometry(ca, cb, ra, rb));
    if (!enduring && !(g.overlap > -margin)) {
      noContact(pairs, p);
      return false;
    }
    return contactForce(w, shared, p, g, c, m_eff, dt_hist, out);
  }

  // An ellipsoid pair that the cheap tests leave to the solver: its shapes,
  // the start of the solve (the last step's normal, or cold) and what its
  // outcome is judged by.
  struct EllipsoidPending {
    std::size_t p, ia, ib;
    Vec3 n0;
    double moved;  // travel[a] + travel[b] (m)
    bool warm, enduring;
  };

  // The cheap outcomes of ellipsoid pair p: bounding spheres apart by more
  // than the gate's margin, still proven so by the last separating plane,
  // or proven apart by the support function at the last normal; not for a
  // contact in hand, which the law ends (enduring). Returns false where
  // one holds (the pair cleared, its separating plane kept); else q is
  // filled for the solve. Reads the bodies and writes only pair p's
  // history.
  [[gnu::always_inline]] inline bool ellipsoidPrepare(WorldState& w, std::size_t p,
                                                      EllipsoidPending& q) {
    PairList& pairs = w.pairs;
    const Bodies& bd = w.bodies;
    const std::size_t ia = static_cast<std::size_t>(pairs.a[p]);
    const std::size_t ib = static_cast<std::size_t>(pairs.b[p]);
    const double margin = w.gate_margin;
    const bool enduring = pairs.touching[p] && pairs.h_n[p] != kNewContact;
    if (!enduring && !mayTouch<Shape>(bd, w.spheres, w.grain.bound_radius, ia, ib, margin)) {
      noContact(pairs, p);
      pairs.warm_ok[p] = 0;
      return false;
    }
    // Still proven apart by the last separating plane (Bodies::travel):
    // the test below would reject the pair again, with the same outcome.
    if (!enduring && pairs.warm_ok[p] && bd.travel[ia] + bd.travel[ib] < pairs.apart_until[p])
      return false;
    const double bound_radius = w.grain.bound_radius;
    const double moved = bd.travel[ia] + bd.travel[ib];
    q.p = p;
    q.ia = ia;
    q.ib = ib;
    q.warm = pairs.warm_ok[p] != 0;
    q.n0 = q.warm ? pairs.warm_n[p] : Vec3((bd.x[ib] - bd.x[ia]).normalized());
    q.moved = moved;
    q.enduring = enduring;
    if (!enduring) {
      const Vec3& n = q.n0;
      const double bound = n.dot(bd.x[ia] - bd.x[ib]) + std::sqrt(n.dot(bd.M[ia] * n)) +
                           std::sqrt(n.dot(bd.M[ib] * n));  // supportOverlapBound
      if (bound < -margin) {  // proof of a gap -bound (m), beyond the margin
        pairs.warm_n[p] = q.n0;
        pairs.warm_ok[p] = 1;
        // Less a round-off margin on the gap.
        pairs.apart_until[p] = moved - bound - margin - 1e-9 * bound_radius;
        noContact(pairs, p);
        return false;
      }
    }
    return true;
  }

  // The pair's solve, from its warm or cold start.
  static inline EllipsoidSolve ellipsoidSolve(const WorldState& w, const EllipsoidPending& q) {
    const Bodies& bd = w.bodies;
    const double abc = w.scene.semi_axes.prod();
    const EllipsoidShape A{bd.x[q.ia], bd.M[q.ia], abc}, B{bd.x[q.ib], bd.M[q.ib], abc};
    if (q.warm) return solveEllipsoidPair(A, B, q.n0);
    return solveEllipsoidPairCold(A, B, bd.R[q.ia], bd.R[q.ib]);
  }

  // What the solve's geometry g means for the pair: its normal kept for
  // the next warm start, a gap beyond the margin kept as a separating
  // plane; returns true where the pair may act (a new contact from a gap
  // below the margin on, one in hand until the law lets it go), with g's
  // R* the one the contact keeps; else the pair is cleared.
  [[gnu::always_inline]] inline bool ellipsoidSolved(WorldState& w, const EllipsoidPending& q,
                                                     ContactGeometry& g) {
    PairList& pairs = w.pairs;
    const std::size_t p = q.p;
    const double margin = w.gate_margin;
    pairs.warm_n[p] = g.normal;
    pairs.warm_ok[p] = 1;
    if (g.overlap < -margin)
      pairs.apart_until[p] = q.moved - g.overlap - margin - 1e-9 * w.grain.bound_radius;
    if (!q.enduring && !(g.overlap > -margin)) {
      noContact(pairs, p);
      return false;
    }
    g.R_eff = contactRadius(pairs.R_used[p], g.R_eff);
    return true;
  }

  // The geometry of ellipsoid pair p, when it may act (returns true, with
  // g), one pair at a time (the scalar kernel's pass).
  [[gnu::always_inline]] inline bool ellipsoidGeometry(WorldState& w, std::size_t p,
                                                       ContactGeometry& g) {
    EllipsoidPending q;
    if (!ellipsoidPrepare(w, p, q)) return false;
    g = ellipsoidSolve(w, q).geometry;
    return ellipsoidSolved(w, q, g);
  }

  // The law of pair p with its geometry g, as pairForce ends: the force
  // and torques added to the two bodies and the overlap kept at contact
  // index c (returns true), or the contact cleared where the law does not
  // act.
  inline bool contactForce(WorldState& w, const std::uint8_t* shared, std::size_t p,
                           const ContactGeometry& g, std::size_t c, double m_eff, double dt_hist,
                           Deferred& out) {
    PairList& pairs = w.pairs;
    Bodies& bd = w.bodies;
    const Spheres& sp = w.spheres;
    const std::size_t ia = bodyOf<Shape>(sp, static_cast<std::size_t>(pairs.a[p]));
    const std::size_t ib = bodyOf<Shape>(sp, static_cast<std::size_t>(pairs.b[p]));
    const Vec3 v_rel = pointVelocity(bd, ia, g.point) - pointVelocity(bd, ib, g.point);
    Vec3 unused = Vec3::Zero();
    const ContactForce cf =
        Law::evaluate(w.pp, g, v_rel, m_eff, w.dt, dt_hist, historySlot(pairs.delta_t, p, unused),
                      pairs.h_n[p], pairs.d_n[p]);
    if (!cf.active) {
      clearContact(pairs, p);
      return false;
    }
    pairs.touching[p] = 1;
    w.contacts.contact_overlap[c] = g.overlap;
    // For body a with the force and for body b with its opposite.
    addContact(w, shared, ia, cf.force, g.point, cf.F_n, g.overlap, out);
    addContact(w, shared, ib, Vec3(-cf.force), g.point, cf.F_n, g.overlap, out);
    return true;
  }

  // A contact's force fp (N) at point (m) on body i, with its elastic
  // normal force F_n (N) and overlap (m): added to its sums, with its
  // torque r x fp (N m) and the lever |r| (m) of the rolling torque.
  static inline void addContact(WorldState& w, const std::uint8_t* shared, std::size_t i,
                                const Vec3& fp, const Vec3& point, double F_n, double overlap,
                                Deferred& out) {
    const Vec3 r = point - w.bodies.x[i];
    addToBody<Rolling>(w.bodies.sums, shared, i, fp, r.cross(fp), F_n,
                       Rolling::kActive ? r.norm() : 0.0, overlap, w.pp.mu_r, out);
  }

  // The tangential history of slot k, or a scratch value when the law
  // keeps none (and allocated none).
  static inline Vec3& historySlot(std::vector<Vec3>& history, std::size_t k, Vec3& unused) {
    if constexpr (Tangential::kNeedsHistory) {
      return history[k];
    } else {
      return unused;
    }
  }
};

}  // namespace ustir::core
