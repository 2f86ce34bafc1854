#include "core/dem/neighbor/morton_reorder.h"

#include <algorithm>
#include <cstdint>
#include <utility>
#include <vector>

#include "core/dem/types.h"

namespace ustir::core {

namespace {

// The low 21 bits of v, spread to every third bit.
std::uint64_t spreadBits(std::uint64_t v) {
  v &= 0x1fffffULL;
  v = (v | v << 32) & 0x1f00000000ffffULL;
  v = (v | v << 16) & 0x1f0000ff0000ffULL;
  v = (v | v << 8) & 0x100f00f00f00f00fULL;
  v = (v | v << 4) & 0x10c30c30c30c30c3ULL;
  v = (v | v << 2) & 0x1249249249249249ULL;
  return v;
}

// v[k * per + j] = old v[from[k] * per + j]; vectors not (yet) sized for
// the bodies are left alone.
template <typename T>
void permute(std::vector<T>& v, const std::vector<std::int32_t>& from, std::size_t per) {
  if (v.size() != from.size() * per) return;
  std::vector<T> out(v.size());
  for (std::size_t k = 0; k < from.size(); ++k)
    std::copy_n(v.begin() + static_cast<std::ptrdiff_t>(static_cast<std::size_t>(from[k]) * per),
                per, out.begin() + static_cast<std::ptrdiff_t>(k * per));
  v.swap(out);
}

}  // namespace

bool reorderBodies(Bodies& b, Spheres& sp, std::size_t per, const PairList& pairs,
                   const WallCandidates& cands) {
  const std::size_t nb = b.size();
  Vec3 lo = Vec3::Constant(kInf), hi = Vec3::Constant(-kInf);
  for (std::size_t i = 0; i < nb; ++i) {
    if (b.lost[i]) continue;
    lo = lo.cwiseMin(b.x[i]);
    hi = hi.cwiseMax(b.x[i]);
  }
  if (nb < 2 || !(lo.array() <= hi.array()).all()) return false;
  const double extent = (hi - lo).maxCoeff();
  const double scale = extent > 0.0 ? static_cast<double>((1 << 21) - 1) / extent : 0.0;
  std::vector<std::pair<std::uint64_t, std::int32_t>> key(nb);
  for (std::size_t i = 0; i < nb; ++i) {
    std::uint64_t code = ~std::uint64_t{0};
    if (!b.lost[i]) {
      code = 0;
      for (int k = 0; k < 3; ++k)
        code |= spreadBits(static_cast<std::uint64_t>((b.x[i][k] - lo[k]) * scale)) << k;
    }
    key[i] = {code, static_cast<std::int32_t>(i)};
  }
  std::sort(key.begin(), key.end());
  std::vector<std::int32_t> from(nb);
  bool moved = false;
  for (std::size_t k = 0; k < nb; ++k) {
    from[k] = key[k].second;
    moved = moved || from[k] != static_cast<std::int32_t>(k);
  }
  if (!moved) return false;
  // Every per-body array, then the per-sphere ones.
  const auto each = [&](std::size_t n, auto&... arrays) { (permute(arrays, from, n), ...); };
  each(1, b.x, b.v, b.L, b.omega, b.sums, b.q, b.R, b.M, b.travel, b.tag, b.lost, b.id_of);
  each(per, sp.sx, sp.sx_built);
  for (std::size_t k = 0; k < nb; ++k)
    b.slot_of[static_cast<std::size_t>(b.id_of[k])] = static_cast<std::int32_t>(k);
  // The lists (if any) are the old slots' until the next rebuild.
  if (pairs.first_offset.size() == nb * per + 1 || cands.offset.size() == nb * per + 1) {
    b.sphere_was.resize(nb * per);
    for (std::size_t k = 0; k < nb; ++k)
      for (std::size_t j = 0; j < per; ++j)
        b.sphere_was[k * per + j] =
            static_cast<std::int32_t>(static_cast<std::size_t>(from[k]) * per + j);
  }
  return true;
}

}  // namespace ustir::core
