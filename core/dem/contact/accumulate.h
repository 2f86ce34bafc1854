// Adding a contact's force and torque to its two bodies' sums
// (Bodies::sums), in pair order. The pair pass runs on pair ranges, one per
// thread (step/load_balance.h): range r holds the pairs listed under the
// spheres of owned body range r, and adds each contact at once to its
// bodies, so each body's sums are taken term by term in pair order at any
// thread count (bit for bit the same). A body that the pairs of an earlier
// range reach too (a few near each cut: "shared") has its terms kept
// instead, in pair order, by each range that reaches it (Deferred), and
// added after the pass, the ranges in order, by the per-body pass's range
// that holds it.
#pragma once

#include <algorithm>
#include <cstdint>
#include <vector>

#include "core/dem/state/bodies.h"

namespace ustir::core {

// A contact's terms for a shared body, kept for the body's own range: the
// force (N), its torque about the body's centre (N m), the elastic normal
// force (N), the rolling torque's lever (m) and the overlap (m).
struct BodySum {
  std::int32_t body;
  Vec3 fp, torque;
  double F_n, lever, overlap;
};
using Deferred = std::vector<BodySum>;

// The terms added to body sums b; mu_r: the rolling friction coefficient.
template <typename Rolling>
inline void addSum(BodySums& b, const Vec3& fp, const Vec3& torque, double F_n, double lever,
                   double overlap, double mu_r) {
  b.F += fp;
  b.T += torque;
  if constexpr (Rolling::kActive) b.roll += Rolling::size(mu_r, F_n, lever);
  b.overlap = std::max(b.overlap, overlap);
}

// Added at once to a body whose contacts all come from this pair range;
// kept in out, in pair order, for one that others reach too.
template <typename Rolling>
inline void addToBody(std::vector<BodySums>& sums, const std::uint8_t* shared, std::size_t i,
                      const Vec3& fp, const Vec3& torque, double F_n, double lever, double overlap,
                      double mu_r, Deferred& out) {
  if (shared[i]) [[unlikely]] {
    out.push_back(BodySum{static_cast<std::int32_t>(i), fp, torque, F_n, lever, overlap});
    return;
  }
  addSum<Rolling>(sums[i], fp, torque, F_n, lever, overlap, mu_r);
}

}  // namespace ustir::core
