#include "core/analysis/velocity_field.h"

#include <cmath>
#include <string>

namespace ustir::core::analysis {

Result<VelocityField> binVelocityField(std::span<const Eigen::Vector3d> positions_m,
                                       std::span<const Eigen::Vector3d> velocities_m_s,
                                       const GridSpec& grid, SlabFilter filter) {
  if (Status s = validateGrid(grid); !s.ok()) return s.error();
  if (positions_m.size() != velocities_m_s.size()) {
    return invalidArgument("velocities_m_s has " + std::to_string(velocities_m_s.size()) +
                           " entries but " + std::to_string(positions_m.size()) +
                           " positions were given");
  }
  VelocityField field;
  field.nx = grid.nx;
  field.ny = grid.ny;
  field.x_min_m = grid.x_min_m;
  field.y_min_m = grid.y_min_m;
  field.dx_m = grid.dx_m;
  field.dy_m = grid.dy_m;
  const auto n_cells = static_cast<std::size_t>(grid.cellCount());
  field.vx_m_s.assign(n_cells, 0.0);
  field.vy_m_s.assign(n_cells, 0.0);
  field.count.assign(n_cells, 0);

  for (std::size_t p = 0; p < positions_m.size(); ++p) {
    const Eigen::Vector3d& x = positions_m[p];
    const Eigen::Vector3d& v = velocities_m_s[p];
    if (!x.allFinite() || !v.allFinite()) continue;
    if (filter == SlabFilter::kSlabOnly && !inSlab(grid, x.z())) continue;
    const std::optional<int> cell = cellIndex(grid, x.x(), x.y());
    if (!cell) continue;
    const auto c = static_cast<std::size_t>(*cell);
    field.vx_m_s[c] += v.x();
    field.vy_m_s[c] += v.y();
    ++field.count[c];
  }
  for (std::size_t c = 0; c < n_cells; ++c) {
    if (field.count[c] == 0) continue;
    field.vx_m_s[c] /= field.count[c];
    field.vy_m_s[c] /= field.count[c];
  }
  return field;
}

}  // namespace ustir::core::analysis
