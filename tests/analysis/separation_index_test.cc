// Separation index S, eqs. (7)-(9), and Lacey index M (Lacey 1954) of
// Liu et al., Acta Phys. Sin. 64, 114501 (2015), on constructed beds.
#include "core/analysis/separation_index.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

namespace ustir::core::analysis {
namespace {

using ::testing::HasSubstr;

// A bed built cell by cell: `count` particles at the centre of cell (ix, iy)
// of `grid`, in its slab, with the given layers.
struct Bed {
  std::vector<Eigen::Vector3d> positions;
  std::vector<int> layers;
  void add(const GridSpec& g, int ix, int iy, int layer, int count = 1) {
    for (int c = 0; c < count; ++c) {
      positions.emplace_back(g.x_min_m + (ix + 0.5) * g.dx_m, g.y_min_m + (iy + 0.5) * g.dy_m,
                             g.z_center_m);
      layers.push_back(layer);
    }
  }
};

// Perfectly segregated two-layer bed: every occupied cell holds one layer
// only, so a_i is 0 or 1. With p = a_bar = N_1 / N_t (layer-1 fraction),
// eq. (7) with k = sum k_i = 1 gives
//   S^2 = sum_{a_i=1} k_i (1-p)^2 + sum_{a_i=0} k_i p^2
//       = p (1-p)^2 + (1-p) p^2 = p (1-p),
// since the k_i of the layer-1 cells sum to p. So S = sqrt(p (1-p)),
// 0.5 for equal halves, whatever the cell counts. Lacey: s^2 = S^2 =
// p(1-p) = s0^2, so M = 0. Tolerance 1e-12 (round-off of 40 sums).
TEST(SeparationIndex, SegregatedHalvesGiveOneHalf) {
  const GridSpec g;  // paper's 5 x 8 grid
  Bed bed;
  for (int iy = 0; iy < g.ny; ++iy) {
    for (int ix = 0; ix < g.nx; ++ix) bed.add(g, ix, iy, iy < g.ny / 2 ? 0 : 1, 3);
  }
  Result<SeparationResult> r = separationIndex(bed.positions, bed.layers, g);
  ASSERT_TRUE(r.ok()) << r.error().message;
  EXPECT_EQ(r->particles_counted, 120);
  EXPECT_EQ(r->occupied_cells, 40);
  EXPECT_NEAR(r->layer1_fraction, 0.5, 1e-15);
  EXPECT_NEAR(r->separation_index, 0.5, 1e-12);
  ASSERT_TRUE(r->lacey_index.has_value());
  EXPECT_NEAR(*r->lacey_index, 0.0, 1e-12);
}

// Same derivation with unequal cells: 20 layer-0 cells of 3 and 10 layer-1
// cells of 5, so p = 50/110 and S = sqrt(p (1-p)). Tolerance 1e-12.
TEST(SeparationIndex, SegregatedUnequalCellsGiveSqrtPQ) {
  const GridSpec g;
  Bed bed;
  for (int iy = 0; iy < 4; ++iy) {
    for (int ix = 0; ix < g.nx; ++ix) bed.add(g, ix, iy, 0, 3);
  }
  for (int iy = 4; iy < 6; ++iy) {
    for (int ix = 0; ix < g.nx; ++ix) bed.add(g, ix, iy, 1, 5);
  }
  Result<SeparationResult> r = separationIndex(bed.positions, bed.layers, g);
  ASSERT_TRUE(r.ok()) << r.error().message;
  const double p = 50.0 / 110.0;
  EXPECT_EQ(r->particles_counted, 110);
  EXPECT_NEAR(r->separation_index, std::sqrt(p * (1.0 - p)), 1e-12);
  EXPECT_NEAR(*r->lacey_index, 0.0, 1e-12);
}

// Perfectly alternating bed: every cell holds 2 grey and 2 blue, so a_i =
// a_bar = 1/2 in every cell and eq. (7) gives S = 0 (exact in binary).
// Lacey, ordered mixture: s^2 = 0, n = 4, M = s0^2 / (s0^2 - s0^2/4) = 4/3
// (> 1 in this variant; tolerance 1e-12).
TEST(SeparationIndex, AlternatingBedGivesZero) {
  const GridSpec g;
  Bed bed;
  for (int iy = 0; iy < g.ny; ++iy) {
    for (int ix = 0; ix < g.nx; ++ix) {
      for (int j = 0; j < 4; ++j) bed.add(g, ix, iy, j % 2);
    }
  }
  Result<SeparationResult> r = separationIndex(bed.positions, bed.layers, g);
  ASSERT_TRUE(r.ok()) << r.error().message;
  EXPECT_EQ(r->separation_index, 0.0);
  EXPECT_NEAR(*r->lacey_index, 4.0 / 3.0, 1e-12);
}

// Lacey M = 1 exactly: 4 particles per cell, cells alternate a_i = 1/4 and
// 3/4, p = 1/2: s^2 = (1/4)^2 = 1/16 = p(1-p)/n = sr^2. Tolerance 1e-12.
TEST(SeparationIndex, LaceyIsOneAtTheRandomVariance) {
  const GridSpec g;
  Bed bed;
  for (int iy = 0; iy < g.ny; ++iy) {
    for (int ix = 0; ix < g.nx; ++ix) {
      const int blue = (ix + iy) % 2 == 0 ? 1 : 3;
      for (int j = 0; j < 4; ++j) bed.add(g, ix, iy, j < blue ? 1 : 0);
    }
  }
  Result<SeparationResult> r = separationIndex(bed.positions, bed.layers, g);
  ASSERT_TRUE(r.ok()) << r.error().message;
  EXPECT_NEAR(r->separation_index, 0.25, 1e-12);
  EXPECT_NEAR(*r->lacey_index, 1.0, 1e-12);
}

// Random mixture: C = 40 cells with n = 25 particles each (N = 1000),
// each particle blue with probability p = 0.3, independently. With
// X_i ~ Binomial(n, p), a_i = X_i / n and a_bar = sum X_i / N,
//   sum_i n_i (a_i - a_bar)^2 = sum_i n_i (a_i - p)^2 - N (a_bar - p)^2,
//   E[n_i (a_i - p)^2] = p(1-p),  E[N (a_bar - p)^2] = p(1-p),
// so eq. (7) (k_i = n_i / N, k = 1) has the exact expectation
//   E[S^2] = (C - 1) p (1-p) / N = 0.00819.
// 2000 draws; tolerance 4 standard errors of their mean (SE estimated from
// the draws, ~2e-5). Lacey: E[M] ~ (1 - (C-1)/N) / (1 - C/N) = 1.001; the
// mean over the draws must lie within 0.005 of 1 (its SE is ~2e-4).
TEST(SeparationIndex, RandomMixtureMatchesBinomialExpectation) {
  const GridSpec g;
  constexpr int kCells = 40, kPerCell = 25, kDraws = 2000;
  constexpr double p = 0.3;
  constexpr double N = kCells * kPerCell;
  Bed bed;
  for (int iy = 0; iy < g.ny; ++iy) {
    for (int ix = 0; ix < g.nx; ++ix) bed.add(g, ix, iy, 0, kPerCell);
  }
  std::mt19937_64 rng(20150611);
  std::bernoulli_distribution blue(p);
  double sum = 0.0, sum_sq = 0.0, sum_lacey = 0.0;
  for (int d = 0; d < kDraws; ++d) {
    for (int& layer : bed.layers) layer = blue(rng) ? 1 : 0;
    Result<SeparationResult> r = separationIndex(bed.positions, bed.layers, g);
    ASSERT_TRUE(r.ok()) << r.error().message;
    const double S_sq = r->separation_index * r->separation_index;
    sum += S_sq;
    sum_sq += S_sq * S_sq;
    sum_lacey += r->lacey_index.value();
  }
  const double mean = sum / kDraws;
  const double sd = std::sqrt((sum_sq - kDraws * mean * mean) / (kDraws - 1));
  const double se = sd / std::sqrt(static_cast<double>(kDraws));
  const double expected = (kCells - 1) * p * (1.0 - p) / N;
  EXPECT_NEAR(mean, expected, 4.0 * se) << "SE " << se;
  EXPECT_NEAR(sum_lacey / kDraws, 1.0, 0.005);
}

// Counting rule of eqs. (7)-(9): only centres in the slab z_c +- dz/2 and
// inside the grid count; N_i per cell is reported row-major.
TEST(SeparationIndex, CountsOnlyTheSlabAndTheGrid) {
  const GridSpec g;
  Bed bed;
  bed.add(g, 0, 0, 0, 2);
  bed.add(g, 4, 7, 1, 3);
  const std::size_t in_grid = bed.positions.size();
  bed.add(g, 2, 3, 1, 4);  // moved out of the slab below
  for (std::size_t i = in_grid; i < bed.positions.size(); ++i) {
    bed.positions[i].z() = g.z_center_m + 0.5 * g.dz_m + 1e-4;
  }
  bed.positions.emplace_back(g.x_min_m - 1e-3, 0.0, g.z_center_m);  // left of the grid
  bed.layers.push_back(1);
  bed.positions.emplace_back(0.0, g.y_min_m + g.ny * g.dy_m + 1e-3, g.z_center_m);  // above
  bed.layers.push_back(1);
  Result<SeparationResult> r = separationIndex(bed.positions, bed.layers, g);
  ASSERT_TRUE(r.ok()) << r.error().message;
  EXPECT_EQ(r->particles_counted, 5);
  ASSERT_EQ(r->cell_count.size(), 40u);
  EXPECT_EQ(r->cell_count[0], 2);
  EXPECT_EQ(r->cell_count[7 * 5 + 4], 3);
  EXPECT_EQ(r->cell_layer1_count[7 * 5 + 4], 3);
  EXPECT_NEAR(r->layer1_fraction, 0.6, 1e-15);
  // Segregated: S = sqrt(0.6 * 0.4), as derived above.
  EXPECT_NEAR(r->separation_index, std::sqrt(0.24), 1e-12);
}

// Unequal volumes: cell A holds a blue grain of volume 2 and a grey one of
// volume 1 (a_A = 2/3, k_A = 2/3), cell B one grey of volume 1 (a_B = 0,
// k_B = 1/3); a_bar = 2/4 = 1/2. Eq. (7):
//   S^2 = 2/3 (2/3 - 1/2)^2 + 1/3 (1/2)^2 = 1/54 + 1/12 = 11/108.
// Tolerance 1e-14.
TEST(SeparationIndex, VolumeFractionsWithUnequalVolumes) {
  const GridSpec g;
  Bed bed;
  bed.add(g, 1, 1, 1);
  bed.add(g, 1, 1, 0);
  bed.add(g, 3, 2, 0);
  const std::vector<double> volumes = {2e-9, 1e-9, 1e-9};
  Result<SeparationResult> r = separationIndex(bed.positions, bed.layers, g, volumes);
  ASSERT_TRUE(r.ok()) << r.error().message;
  EXPECT_NEAR(r->cell_fraction[1 * 5 + 1], 2.0 / 3.0, 1e-15);
  EXPECT_NEAR(r->layer1_fraction, 0.5, 1e-15);
  EXPECT_NEAR(r->separation_index, std::sqrt(11.0 / 108.0), 1e-14);
}

TEST(SeparationIndex, LaceyUndefinedForOneLayer) {
  const GridSpec g;
  Bed bed;
  bed.add(g, 0, 0, 0, 3);
  bed.add(g, 1, 0, 0, 3);
  Result<SeparationResult> r = separationIndex(bed.positions, bed.layers, g);
  ASSERT_TRUE(r.ok());
  EXPECT_EQ(r->separation_index, 0.0);
  EXPECT_FALSE(r->lacey_index.has_value());
}

TEST(SeparationIndex, RejectsBadInput) {
  const GridSpec g;
  Bed bed;
  bed.add(g, 0, 0, 0, 3);
  const std::vector<int> short_layers = {0, 1};
  EXPECT_THAT(separationIndex(bed.positions, short_layers, g).error().message,
              HasSubstr("layers has 2 entries"));
  std::vector<int> bad_layers = {0, 2, 1};
  EXPECT_THAT(separationIndex(bed.positions, bad_layers, g).error().message,
              HasSubstr("layers[1] must be 0 or 1"));
  GridSpec far = g;
  far.z_center_m = 1.0;
  EXPECT_THAT(separationIndex(bed.positions, bed.layers, far).error().message,
              HasSubstr("no particle centre"));
  GridSpec bad = g;
  bad.dx_m = -0.01;
  EXPECT_THAT(separationIndex(bed.positions, bed.layers, bad).error().message,
              HasSubstr("grid.dx_m"));
}

}  // namespace
}  // namespace ustir::core::analysis
