#include "core/dem/geometry/wall_bins.h"

#include <algorithm>

namespace ustir::core {

void WallBins::bin(const std::vector<WallDef>& walls, double cut) {
  const std::size_t nw = walls.size();
  std::vector<ZRange> range(nw);
  double lo = kInf, hi = -kInf;
  for (std::size_t w = 0; w < nw; ++w) {
    range[w] = wallZRange(walls[w]);
    if (std::isfinite(range[w].lo) && std::isfinite(range[w].hi)) {
      lo = std::min(lo, range[w].lo - cut);
      hi = std::max(hi, range[w].hi + cut);
    }
  }
  n = lo < hi ? static_cast<std::size_t>(std::clamp((hi - lo) / cut, 1.0, 4096.0)) : 0;
  const double width = n > 0 ? (hi - lo) / static_cast<double>(n) : 0.0;
  z0 = n > 0 ? lo : 0.0;
  inv_w = n > 0 ? 1.0 / width : 0.0;
  start.assign(1, 0);
  wall.clear();
  // A margin far above the round-off of z, of the bin edges and of a
  // plate's unit normal.
  const double margin = cut + 1e-9;
  for (std::size_t b = 0; b <= n; ++b) {
    const double b_lo = z0 + static_cast<double>(b) * width, b_hi = b_lo + width;
    for (std::size_t w = 0; w < nw; ++w) {
      const bool unbounded = !std::isfinite(range[w].lo) || !std::isfinite(range[w].hi);
      if (unbounded || (b < n && range[w].lo - margin <= b_hi && range[w].hi + margin >= b_lo))
        wall.push_back(static_cast<std::int16_t>(w));
    }
    start.push_back(static_cast<std::int32_t>(wall.size()));
  }
}

}  // namespace ustir::core
