// Wall candidates: per sphere, the walls within its radius plus the skin
// at the rebuild (searched in the sphere's z bin, geometry/wall_bins.h; cell_of < 0: a lost sphere,
// which has none), each candidate's contact flag and history carried over by its (sphere, wall)
// match.
#pragma once

#include <algorithm>
#include <cstdint>
#include <vector>

#include "core/dem/geometry/wall_bins.h"
#include "core/dem/state/spheres.h"
#include "core/dem/state/wall_candidates.h"
#include "core/parallel/executor.h"

namespace ustir::core {

// The first entry of c.touched at or after candidate k.
inline std::vector<WallCandidates::History>::const_iterator firstTouchedFrom(
    const WallCandidates& c, std::int32_t k) {
  return std::lower_bound(
      c.touched.begin(), c.touched.end(), k,
      [](const WallCandidates::History& e, std::int32_t cand) { return e.candidate < cand; });
}

template <typename Shape>
class WallCandidateList {
 public:
  // The candidates of every sphere into `spare` (storage reused, as for
  // the pairs), their flags and histories carried from `cands` (in the
  // slots before a reorder: sphere_was), then swapped with it. The bins
  // are made anew (cut: the largest sphere radius plus the skin, m).
  void build(Executor& ex, const std::vector<WallDef>& walls, const Spheres& sp,
             const std::vector<std::int32_t>& cell_of, const std::vector<std::int32_t>& sphere_was,
             double skin, double cut, WallCandidates& cands, WallCandidates& spare) {
    const std::size_t ns = sp.sx.size();
    WallCandidates& nc = spare;
    nc.offset.assign(ns + 1, 0);
    auto wallNear = [&](std::size_t s, std::size_t w) {
      return wallDistanceBound(walls[w], sp.sx[s]) < radiusOf<Shape>(sp, s) + skin;
    };
    bins.bin(walls, cut);
    // As for the pairs: the count pass keeps up to kWallScratch near walls.
    scratch_.resize(ns * kWallScratch);
    ex.parallelFor(ns, [&](std::size_t s0, std::size_t s1) {
      for (std::size_t s = s0; s < s1; ++s) {
        std::int32_t n = 0;
        std::int16_t* keep = scratch_.data() + s * kWallScratch;
        if (cell_of[s] >= 0)
          for (const std::int16_t w16 : bins.near(sp.sx[s].z()))
            if (const std::size_t w = static_cast<std::size_t>(w16); wallNear(s, w)) {
              if (n < static_cast<std::int32_t>(kWallScratch))
                keep[n] = static_cast<std::int16_t>(w);
              ++n;
            }
        nc.offset[s + 1] = n;
      }
    });
    for (std::size_t s = 0; s < ns; ++s) nc.offset[s + 1] += nc.offset[s];
    nc.wall.resize(static_cast<std::size_t>(nc.offset[ns]));
    nc.wake.assign(nc.wall.size(), 0.0);
    nc.touching.assign(nc.wall.size(), 0);
    const bool have_old_c = cands.offset.size() == ns + 1;
    const auto oldSphere = [&](std::size_t s) {
      return sphere_was.empty() ? s : static_cast<std::size_t>(sphere_was[s]);
    };
    ex.parallelFor(ns, [&](std::size_t s0, std::size_t s1) {
      for (std::size_t s = s0; s < s1; ++s) {
        if (cell_of[s] < 0) continue;
        std::size_t k = static_cast<std::size_t>(nc.offset[s]);
        const std::size_t n = static_cast<std::size_t>(nc.offset[s + 1]) - k;
        const std::int16_t* keep = scratch_.data() + s * kWallScratch;
        const std::size_t was = oldSphere(s);
        auto add = [&](std::size_t w) {
          nc.wall[k] = static_cast<std::int16_t>(w);
          if (have_old_c) {
            const std::int32_t j = oldCandidate(cands, was, w);
            if (j >= 0) nc.touching[k] = cands.touching[static_cast<std::size_t>(j)];
          }
          ++k;
        };
        if (n <= kWallScratch) {
          for (std::size_t m = 0; m < n; ++m) add(static_cast<std::size_t>(keep[m]));
        } else {
          for (const std::int16_t w : bins.near(sp.sx[s].z()))
            if (wallNear(s, static_cast<std::size_t>(w))) add(static_cast<std::size_t>(w));
        }
      }
    });
    // The histories of those carried in contact, in the new order (a
    // few in a hundred candidates: a serial pass).
    nc.touched.clear();
    for (std::size_t s = 0; s < ns; ++s)
      for (std::int32_t k = nc.offset[s]; k < nc.offset[s + 1]; ++k) {
        const std::size_t kk = static_cast<std::size_t>(k);
        if (!nc.touching[kk]) continue;
        const std::int32_t j =
            oldCandidate(cands, oldSphere(s), static_cast<std::size_t>(nc.wall[kk]));
        // Touching: listed (checked all the same; a default is no history).
        const auto it = firstTouchedFrom(cands, j);
        WallCandidates::History e;
        if (it != cands.touched.end() && it->candidate == j) e = *it;
        e.candidate = k;
        nc.touched.push_back(e);
      }
    std::swap(cands, spare);
  }

  std::size_t scratchBytes() const { return scratch_.capacity() * sizeof(std::int16_t); }

  WallBins bins;

 private:
  static constexpr std::size_t kWallScratch = 8;
  std::vector<std::int16_t> scratch_;

  // The last rebuild's candidate of sphere slot `was` and wall w, or -1.
  static std::int32_t oldCandidate(const WallCandidates& c, std::size_t was, std::size_t w) {
    for (std::int32_t j = c.offset[was]; j < c.offset[was + 1]; ++j)
      if (c.wall[static_cast<std::size_t>(j)] == static_cast<std::int16_t>(w)) return j;
    return -1;
  }
};

}  // namespace ustir::core
