// The Verlet list (core/dem/neighbor/verlet_list.h), found in the cell
// grid, against the all-pairs reference (neighbor/brute_force.h): the same
// pairs exactly, for spheres and for clumps of spheres of unequal radii,
// with lost bodies and a sparse and a dense box. No tolerance: both apply
// the same test to the same numbers, so a pair missed or added is a bug of
// the grid search.
#include <gtest/gtest.h>

#include <random>

#include "core/dem/neighbor/brute_force.h"
#include "core/dem/neighbor/cell_grid.h"
#include "core/dem/neighbor/verlet_list.h"
#include "core/parallel/executor.h"

namespace ustir::core {
namespace {

struct Cloud {
  Bodies bodies;
  Spheres spheres;
  double rmax = 0.0;
};

// n bodies of `per` spheres each, centres uniform in a cube of side L (m),
// a clump's spheres within a radius of its centre; every 17th body lost.
template <typename Shape>
Cloud makeCloud(std::size_t n, int per, double L, std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  Cloud c;
  c.spheres.per_body = per;
  c.spheres.radius = 1e-3;
  c.spheres.inv_per_body = 1.0 / per;
  c.bodies.lost.assign(n, 0);
  for (std::size_t i = 0; i < n; ++i) {
    if (i % 17 == 5) c.bodies.lost[i] = 1;
    const Vec3 centre(L * u(rng), L * u(rng), L * u(rng));
    for (int k = 0; k < per; ++k) {
      const Vec3 off =
          per > 1 ? Vec3(2e-3 * (u(rng) - 0.5), 2e-3 * (u(rng) - 0.5), 0.0) : Vec3::Zero();
      c.spheres.sx.push_back(centre + off);
      if constexpr (kIsClump<Shape>) {
        c.spheres.sphere_body.push_back(static_cast<std::int32_t>(i));
        c.spheres.sphere_radius.push_back(0.5e-3 + 1e-3 * u(rng));
      }
    }
  }
  c.spheres.sx_built = c.spheres.sx;
  c.rmax = kIsClump<Shape> ? 1.5e-3 : c.spheres.radius;
  return c;
}

template <typename Shape>
void expectSameAsBruteForce(std::size_t n, int per, double L, double skin, int threads) {
  Cloud c = makeCloud<Shape>(n, per, L, 7u + static_cast<std::uint32_t>(n));
  ThreadPoolExecutor ex(threads);
  CellGrid grid;
  grid.build<Shape>(c.spheres.sx, c.bodies, c.spheres, c.rmax, skin);
  VerletList<Shape, true> verlet;
  PairList pairs, spare;
  const std::size_t np = verlet.build(ex, grid, c.spheres, {}, pairs, spare);
  const auto ref = bruteForcePairs<Shape>(c.bodies, c.spheres, skin);
  ASSERT_GT(ref.size(), 0u) << "the cloud has no close pairs: the test would prove nothing";
  ASSERT_EQ(np, ref.size());
  for (std::size_t k = 0; k < np; ++k) {
    EXPECT_EQ(pairs.a[k], ref[k].first) << "pair " << k;
    EXPECT_EQ(pairs.b[k], ref[k].second) << "pair " << k;
  }
  // The CSR by a is consistent with the a column.
  ASSERT_EQ(pairs.first_offset.size(), c.spheres.sx.size() + 1);
  for (std::size_t s = 0; s < c.spheres.sx.size(); ++s)
    for (std::int32_t k = pairs.first_offset[s]; k < pairs.first_offset[s + 1]; ++k)
      EXPECT_EQ(pairs.a[static_cast<std::size_t>(k)], static_cast<std::int32_t>(s));
}

TEST(VerletList, SpheresMatchBruteForceSparseAndDense) {
  expectSameAsBruteForce<SpherePolicy>(600, 1, 0.05, 0.15e-3, 1);
  expectSameAsBruteForce<SpherePolicy>(600, 1, 0.012, 0.15e-3, 2);
}

TEST(VerletList, ClumpsMatchBruteForceSparseAndDense) {
  expectSameAsBruteForce<ClumpPolicy>(300, 5, 0.05, 0.15e-3, 1);
  expectSameAsBruteForce<ClumpPolicy>(300, 5, 0.012, 0.15e-3, 2);
}

}  // namespace
}  // namespace ustir::core
