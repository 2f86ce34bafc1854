// The pair pass's and the per-body pass's ranges, one per thread, cut to
// about equal work at each rebuild. Grains deep in the bed have more
// contacts than those at its surface, and slot order follows space, so
// ranges of equal length are not of equal work. The work is estimated from
// the contacts carried over (a touching pair costs about ten apart ones in
// the pair pass) and the wall candidates, and given to the threads in
// proportion to the executor's work shares (its measure of their speeds).
// The pair ranges are whole bodies' (owned range r: pair range r is the
// pairs listed under its spheres); a body that pairs of an earlier range
// reach too (as their b body) is marked shared (contact/accumulate.h).
// Each index is still done by one thread alone, so the state does not
// depend on the cuts.
#pragma once

#include <cstdint>
#include <vector>

#include "core/dem/state/pair_list.h"
#include "core/dem/state/spheres.h"
#include "core/dem/state/wall_candidates.h"

namespace ustir::core {

struct LoadBalance {
  std::vector<std::size_t> pair_split, owned_split, body_split;
  std::vector<std::int32_t> body_work;
  // Per body: 1 when the pairs of an earlier range than its own reach it.
  std::vector<std::uint8_t> body_shared;

  // Whether the cuts are for these counts and this many threads.
  bool fits(std::size_t parts, std::size_t np, std::size_t nb) const {
    return pair_split.size() == parts + 1 && pair_split.back() == np && body_split.back() == nb &&
           owned_split.back() == nb;
  }

  template <typename Shape>
  void balance(const std::vector<double>& shares, const PairList& pairs,
               const WallCandidates& cands, const Spheres& sp, std::size_t nb) {
    const std::size_t np = pairs.a.size(), per = spheresPerBody<Shape>(sp);
    body_work.assign(nb, 0);
    std::vector<std::int32_t> rows_touching(nb, 0);
    for (std::size_t p = 0; p < np; ++p) {
      if (!pairs.touching[p]) continue;
      const std::size_t ia = bodyOf<Shape>(sp, static_cast<std::size_t>(pairs.a[p]));
      ++rows_touching[ia];
      ++body_work[ia];
      ++body_work[bodyOf<Shape>(sp, static_cast<std::size_t>(pairs.b[p]))];
    }
    cutByWeight(
        nb, shares,
        [&](std::size_t i) {
          const double rows = pairs.first_offset[(i + 1) * per] - pairs.first_offset[i * per];
          return 1.0 + rows + 10.0 * rows_touching[i];
        },
        owned_split);
    const std::size_t parts = owned_split.size() - 1;
    pair_split.assign(parts + 1, np);
    for (std::size_t r = 0; r <= parts; ++r)
      pair_split[r] = static_cast<std::size_t>(pairs.first_offset[owned_split[r] * per]);
    body_shared.assign(nb, 0);
    for (std::size_t r = 0; r < parts; ++r)
      for (std::size_t p = pair_split[r]; p < pair_split[r + 1]; ++p) {
        const std::size_t ib = bodyOf<Shape>(sp, static_cast<std::size_t>(pairs.b[p]));
        if (ib >= owned_split[r + 1]) body_shared[ib] = 1;
      }
    cutByWeight(
        nb, shares,
        [&](std::size_t i) {
          const double walls = cands.offset[(i + 1) * per] - cands.offset[i * per];
          return 4.0 + body_work[i] + 0.5 * walls;
        },
        body_split);
  }

  // Cuts [0, n) into shares.size() ranges, range k of about shares[k] of
  // the total weight w(i) > 0: split gets shares.size() + 1 bounds.
  template <typename W>
  static void cutByWeight(std::size_t n, const std::vector<double>& shares, W&& w,
                          std::vector<std::size_t>& split) {
    const std::size_t parts = shares.size();
    double total = 0.0;
    for (std::size_t i = 0; i < n; ++i) total += w(i);
    split.assign(parts + 1, n);
    split[0] = 0;
    double acc = 0.0, target = shares[0] * total;
    std::size_t k = 1;
    for (std::size_t i = 0; i < n && k < parts; ++i) {
      acc += w(i);
      while (k < parts && acc >= target) {
        split[k] = i + 1;
        target += shares[k++] * total;
      }
    }
  }
};

}  // namespace ustir::core
