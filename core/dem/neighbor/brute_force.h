// The reference Verlet list for tests: every pair of live spheres of
// different bodies whose gap is below the skin, by testing all n^2 / 2
// pairs, with the rebuild's own test (|c_b - c_a| < r_a + r_b + skin,
// from the lower body's side). Sorted by (a, b), a the lower body's.
#pragma once

#include <cstdint>
#include <utility>
#include <vector>

#include "core/dem/state/bodies.h"
#include "core/dem/state/spheres.h"

namespace ustir::core {

template <typename Shape>
std::vector<std::pair<std::int32_t, std::int32_t>> bruteForcePairs(const Bodies& b,
                                                                   const Spheres& sp, double skin) {
  std::vector<std::pair<std::int32_t, std::int32_t>> out;
  const std::size_t ns = sp.sx.size();
  for (std::size_t s = 0; s < ns; ++s) {
    const std::size_t bs = bodyOf<Shape>(sp, s);
    if (b.lost[bs]) continue;
    for (std::size_t o = 0; o < ns; ++o) {
      const std::size_t bo = bodyOf<Shape>(sp, o);
      if (bo <= bs || b.lost[bo]) continue;
      const double cut = radiusOf<Shape>(sp, s) + (radiusOf<Shape>(sp, o) + skin);
      if ((sp.sx[o] - sp.sx[s]).squaredNorm() < cut * cut)
        out.emplace_back(static_cast<std::int32_t>(s), static_cast<std::int32_t>(o));
    }
  }
  return out;
}

}  // namespace ustir::core
