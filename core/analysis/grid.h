// GridSpec: the sampling grid of the separation index, eqs. (7)-(9) of
// Liu et al., Acta Phys. Sin. 64, 114501 (2015), section 3.3 and Fig. 8:
// nx x ny cells in the XY plane (the tank cross-section), counted in one
// slab along the tank axis z. Every length in metres.
//
// Frames: tank axis along +z through the origin, gravity -y, the
// half-cylinder bottom is y < 0 (docs/design.md, Frames and units; the
// grid itself: docs/design.md, Sampling grid).
#pragma once

#include <optional>
#include <string>

#include "core/common/result.h"

namespace ustir::core::analysis {

struct GridSpec {
  int nx = 5;                 // cells along x (paper: 5)
  int ny = 8;                 // cells along y (paper: 8)
  double x_min_m = -0.03575;  // left edge of the grid (-2.5 cells of 14.3 mm)
  double y_min_m = -0.033;    // bottom edge of the grid (the tank bottom, y = -R)
  double dx_m = 0.0143;       // cell width along x (paper: 14.3 mm)
  double dy_m = 0.0145;       // cell height along y (paper: 14.5 mm)
  double z_center_m = 0.041;  // centre of the counting slab (mid-length of B = 82 mm)
  double dz_m = 0.014;        // slab thickness along z (paper: 14 mm)

  int cellCount() const { return nx * ny; }
};

// Checks sizes and finiteness; the message names the field, e.g.
// "grid.dx_m must be finite and > 0, got -0.01".
Status validateGrid(const GridSpec& grid);

// Row-major cell index iy * nx + ix of the cell holding (x_m, y_m), cells
// half-open [x_min + ix dx, x_min + (ix+1) dx); nullopt outside the grid.
std::optional<int> cellIndex(const GridSpec& grid, double x_m, double y_m);

// True when z_m lies in the slab [z_center - dz/2, z_center + dz/2).
bool inSlab(const GridSpec& grid, double z_m);

}  // namespace ustir::core::analysis
