// Velocity vector field of the particle flow in the tank cross-section,
// Liu et al., Acta Phys. Sin. 64, 114501 (2015), section 3.2, Figs. 5-7:
// the mean particle velocity per XY cell,
//   v_c = (1/N_c) sum_{p in c} (v_x,p, v_y,p)   [m/s]
// over the particles whose centre lies in cell c (and, optionally, in the
// z slab of the grid). The axial component v_z is not part of the picture.
#pragma once

#include <Eigen/Core>
#include <span>
#include <vector>

#include "core/analysis/grid.h"
#include "core/common/result.h"

namespace ustir::core::analysis {

struct VelocityField {
  int nx = 0, ny = 0;
  double x_min_m = 0.0, y_min_m = 0.0;  // lower-left corner of the grid [m]
  double dx_m = 0.0, dy_m = 0.0;        // cell size [m]
  std::vector<double> vx_m_s, vy_m_s;  // mean velocity [m/s], row-major iy * nx + ix; 0 where empty
  std::vector<int> count;              // particles averaged in each cell

  double cellCenterX(int ix) const { return x_min_m + (ix + 0.5) * dx_m; }
  double cellCenterY(int iy) const { return y_min_m + (iy + 0.5) * dy_m; }
};

enum class SlabFilter {
  kAllZ,      // every particle, whatever its z (a projection along the axis)
  kSlabOnly,  // only particles in the grid's z slab
};

// positions_m [m] and velocities_m_s [m/s], one per particle. Errors on
// mismatched sizes or a bad grid. Non-finite particles are skipped.
Result<VelocityField> binVelocityField(std::span<const Eigen::Vector3d> positions_m,
                                       std::span<const Eigen::Vector3d> velocities_m_s,
                                       const GridSpec& grid, SlabFilter filter = SlabFilter::kAllZ);

}  // namespace ustir::core::analysis
