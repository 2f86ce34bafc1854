// Separation index S and Lacey mixing index M of a two-layer bed.
//
// Separation index, Liu et al., Acta Phys. Sin. 64, 114501 (2015), section
// 3.3, eqs. (7)-(9) (after Zhou et al. [26] of that paper):
//   S   = sqrt( (1/k) sum_i k_i (a_i - a_bar)^2 )      (7)  [-]
//   k   = sum_i k_i                                     (8)  [-]
//   k_i = N_i / N_t                                     (9)  [-]
// N_i: particles whose centre lies in cell i (and in the z slab);
// N_t = sum_i N_i; a_i: volume fraction of layer-1 ("blue") particles in
// cell i; a_bar: volume fraction of layer-1 particles over all counted
// particles. Cells with N_i = 0 have k_i = 0 and contribute nothing.
// Segregated halves give S = sqrt(p (1-p)) (0.5 at p = 1/2); a bed whose
// every cell holds the mean fraction gives S = 0.
//
// Lacey index, P. M. C. Lacey, "Developments in the theory of particle
// mixing", J. Appl. Chem. 4, 257-268 (1954):
//   M = (s0^2 - s^2) / (s0^2 - sr^2)
//   s0^2 = p (1 - p)          variance of the fully segregated bed
//   sr^2 = p (1 - p) / n      variance of the fully random bed, n particles per sample
//   s^2  = sum_i k_i (a_i - p)^2   measured variance, particle-weighted
// Variant used here: p = a_bar (the measured overall fraction, not a
// nominal one), samples are the occupied cells with n = N_t / (occupied
// cells), and s^2 is weighted by k_i as in eq. (7); so s^2 = S^2 exactly
// and M = (s0^2 - S^2) / (s0^2 - sr^2). M = 0 segregated, ~1 random; an
// ordered bed (every cell at p) gives M = 1 / (1 - 1/n) > 1.
#pragma once

#include <Eigen/Core>
#include <optional>
#include <span>
#include <vector>

#include "core/analysis/grid.h"
#include "core/common/result.h"

namespace ustir::core::analysis {

struct SeparationResult {
  double separation_index = 0.0;  // S, eq. (7) [-]
  // Lacey M [-]; nullopt where it is undefined: only one layer in the slab
  // (s0^2 = 0) or one particle per occupied cell (sr^2 = s0^2).
  std::optional<double> lacey_index;
  int particles_counted = 0;           // N_t, eq. (9)
  int occupied_cells = 0;              // cells with N_i > 0
  double layer1_fraction = 0.0;        // a_bar [-]
  std::vector<int> cell_count;         // N_i, row-major iy * nx + ix
  std::vector<int> cell_layer1_count;  // layer-1 particles in cell i
  std::vector<double> cell_fraction;   // a_i (0 where N_i = 0)
};

// positions_m: particle centres [m]; layers: 0 (grey, below) or 1 (blue,
// above) per particle; volumes_m3: per-particle volume [m^3], or empty for
// equal volumes (then the volume fraction a_i is the number fraction).
// Errors: mismatched sizes, a layer other than 0/1, a bad grid, or no
// particle centre in the slab (N_t = 0).
Result<SeparationResult> separationIndex(std::span<const Eigen::Vector3d> positions_m,
                                         std::span<const int> layers, const GridSpec& grid = {},
                                         std::span<const double> volumes_m3 = {});

}  // namespace ustir::core::analysis
