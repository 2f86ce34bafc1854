// The cell grid over the live spheres, made at each rebuild of the lists
// and kept until the next: the Verlet list (neighbor/verlet_list.h) is
// found in it, and the staleness test (neighbor/staleness.h) searches it.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

#include "core/dem/state/bodies.h"
#include "core/dem/state/spheres.h"

namespace ustir::core {

struct CellGrid {
  Vec3 lo = Vec3::Zero();
  Eigen::Array3d inv_cell = Eigen::Array3d::Zero();
  Eigen::Array3i dims = Eigen::Array3i::Ones();
  std::vector<std::int32_t> start, items;  // CSR by cell of sphere indices
  std::vector<std::int32_t> cell_of;       // per sphere: its cell, -1 if lost
  // The live spheres in grid order, as at the rebuild: centre, reach
  // (radius + skin) and body, copied so that a row of cells is read front
  // to back.
  std::vector<Vec3> cell_pos;
  std::vector<double> cell_reach;
  std::vector<std::int32_t> cell_body;

  // The cell of p, clamped to the grid (spheres beyond it lie in the
  // border cells), so cellOf is monotone in each coordinate.
  Eigen::Array3i cellOf(const Vec3& p) const {
    Eigen::Array3i c = ((p - lo).array() * inv_cell).floor().cast<int>();
    return c.max(0).min(dims - 1);
  }
  std::size_t row(int cy, int cz) const {
    return static_cast<std::size_t>((cz * dims[1] + cy) * dims[0]);
  }

  // The grid over the live spheres centred at pos: it spans their
  // bounding box (not the domain, which may be far larger), with cells of
  // at least 2 rmax + skin (m) and at most about 2 cells per sphere.
  template <typename Shape>
  void build(const std::vector<Vec3>& pos, const Bodies& b, const Spheres& sp, double rmax,
             double skin) {
    const std::size_t ns = pos.size();
    Vec3 blo = Vec3::Constant(kInf), bhi = Vec3::Constant(-kInf);
    for (std::size_t s = 0; s < ns; ++s) {
      if (b.lost[bodyOf<Shape>(sp, s)]) continue;
      blo = blo.cwiseMin(pos[s]);
      bhi = bhi.cwiseMax(pos[s]);
    }
    if (!(blo.array() <= bhi.array()).all()) blo = bhi = Vec3::Zero();
    double cell = 2.0 * rmax + skin;
    const Vec3 extent = (bhi - blo).cwiseMax(cell);
    while ((extent / cell).prod() > 2.0 * static_cast<double>(ns) + 64.0) cell *= 1.26;
    lo = blo;
    for (int k = 0; k < 3; ++k)
      dims[k] = std::max(1, static_cast<int>(std::floor(extent[k] / cell)));
    inv_cell = dims.template cast<double>() / extent.array();
    const std::size_t ncell = static_cast<std::size_t>(dims.prod());
    start.assign(ncell + 1, 0);
    items.resize(ns);
    cell_of.resize(ns);
    for (std::size_t s = 0; s < ns; ++s) {
      if (b.lost[bodyOf<Shape>(sp, s)]) {
        cell_of[s] = -1;
        continue;
      }
      const Eigen::Array3i c = cellOf(pos[s]);
      cell_of[s] = static_cast<std::int32_t>(row(c[1], c[2])) + c[0];
      ++start[static_cast<std::size_t>(cell_of[s]) + 1];
    }
    for (std::size_t c = 0; c < ncell; ++c) start[c + 1] += start[c];
    {
      std::vector<std::int32_t> fill(start.begin(), start.end() - 1);
      for (std::size_t s = 0; s < ns; ++s)
        if (cell_of[s] >= 0)
          items[static_cast<std::size_t>(fill[cell_of[s]]++)] = static_cast<std::int32_t>(s);
    }
    const std::size_t n_live = static_cast<std::size_t>(start[ncell]);
    cell_pos.resize(n_live);
    cell_reach.resize(n_live);
    cell_body.resize(n_live);
    for (std::size_t k = 0; k < n_live; ++k) {
      const std::size_t o = static_cast<std::size_t>(items[k]);
      cell_pos[k] = pos[o];
      cell_reach[k] = radiusOf<Shape>(sp, o) + skin;
      cell_body[k] = static_cast<std::int32_t>(bodyOf<Shape>(sp, o));
    }
  }
};

}  // namespace ustir::core
