// Walls by z bin, for the wall candidate search and the staleness test:
// bin k covers [z0 + k w, z0 + (k+1) w) and lists, in ascending order, the
// walls whose z range (wallZRange) widened by `cut` meets it; the last list
// (z outside all bins) holds the walls unbounded in z. A wall not listed
// for a sphere's bin is more than cut away in z, so wallDistanceBound rules
// it out too: a search of the bin finds exactly what testing every wall
// finds, in the same order, while a long tank's far blades cost nothing.
#pragma once

#include <cmath>
#include <cstdint>
#include <span>
#include <vector>

#include "core/dem/geometry/walls.h"

namespace ustir::core {

struct WallBins {
  double z0 = 0.0, inv_w = 0.0;
  std::size_t n = 0;  // bins; list n is "outside"
  std::vector<std::int32_t> start;
  std::vector<std::int16_t> wall;

  std::span<const std::int16_t> near(double z) const {
    std::size_t b = n;
    if (n > 0) {
      const double k = std::floor((z - z0) * inv_w);
      if (k >= 0.0 && k < static_cast<double>(n)) b = static_cast<std::size_t>(k);
    }
    return {wall.data() + start[b], static_cast<std::size_t>(start[b + 1] - start[b])};
  }
  // Bins the walls with bins of about cut (m), at least the largest sphere
  // radius plus the skin.
  void bin(const std::vector<WallDef>& walls, double cut);
};

}  // namespace ustir::core
