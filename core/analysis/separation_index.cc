#include "core/analysis/separation_index.h"

#include <cmath>
#include <sstream>

namespace ustir::core::analysis {

Result<SeparationResult> separationIndex(std::span<const Eigen::Vector3d> positions_m,
                                         std::span<const int> layers, const GridSpec& grid,
                                         std::span<const double> volumes_m3) {
  if (Status s = validateGrid(grid); !s.ok()) return s.error();
  if (layers.size() != positions_m.size()) {
    return invalidArgument("layers has " + std::to_string(layers.size()) + " entries but " +
                           std::to_string(positions_m.size()) + " positions were given");
  }
  if (!volumes_m3.empty() && volumes_m3.size() != positions_m.size()) {
    return invalidArgument("volumes_m3 has " + std::to_string(volumes_m3.size()) +
                           " entries; give one per particle or none");
  }

  const auto n_cells = static_cast<std::size_t>(grid.cellCount());
  SeparationResult r;
  r.cell_count.assign(n_cells, 0);
  r.cell_layer1_count.assign(n_cells, 0);
  r.cell_fraction.assign(n_cells, 0.0);
  std::vector<double> cell_volume(n_cells, 0.0);         // V_i [m^3]
  std::vector<double> cell_layer1_volume(n_cells, 0.0);  // V_i of layer 1 [m^3]

  for (std::size_t p = 0; p < positions_m.size(); ++p) {
    const int layer = layers[p];
    if (layer != 0 && layer != 1) {
      return invalidArgument("layers[" + std::to_string(p) + "] must be 0 or 1, got " +
                             std::to_string(layer));
    }
    const double volume = volumes_m3.empty() ? 1.0 : volumes_m3[p];
    if (!(std::isfinite(volume) && volume > 0.0)) {
      std::ostringstream msg;
      msg << "volumes_m3[" << p << "] must be finite and > 0, got " << volume;
      return invalidArgument(msg.str());
    }
    const Eigen::Vector3d& x = positions_m[p];
    if (!std::isfinite(x.z()) || !inSlab(grid, x.z())) continue;
    const std::optional<int> cell = cellIndex(grid, x.x(), x.y());
    if (!cell) continue;
    const auto i = static_cast<std::size_t>(*cell);
    ++r.cell_count[i];
    cell_volume[i] += volume;
    if (layer == 1) {
      ++r.cell_layer1_count[i];
      cell_layer1_volume[i] += volume;
    }
  }

  int N_t = 0;
  double V_t = 0.0, V1_t = 0.0;  // total and layer-1 volume in the slab [m^3]
  for (std::size_t i = 0; i < n_cells; ++i) {
    if (r.cell_count[i] == 0) continue;
    N_t += r.cell_count[i];
    ++r.occupied_cells;
    V_t += cell_volume[i];
    V1_t += cell_layer1_volume[i];
    r.cell_fraction[i] = cell_layer1_volume[i] / cell_volume[i];  // a_i
  }
  if (N_t == 0) {
    std::ostringstream msg;
    msg << "no particle centre lies in the grid and the slab z in ["
        << grid.z_center_m - 0.5 * grid.dz_m << ", " << grid.z_center_m + 0.5 * grid.dz_m
        << ") m; check grid.z_center_m and grid.dz_m";
    return invalidArgument(msg.str());
  }
  r.particles_counted = N_t;
  const double a_bar = V1_t / V_t;
  r.layer1_fraction = a_bar;

  // Eqs. (7)-(9); k = sum k_i = 1 up to rounding, kept to follow the paper.
  double k = 0.0, weighted_sq = 0.0;
  for (std::size_t i = 0; i < n_cells; ++i) {
    if (r.cell_count[i] == 0) continue;
    const double k_i = static_cast<double>(r.cell_count[i]) / N_t;  // eq. (9)
    const double d = r.cell_fraction[i] - a_bar;
    k += k_i;  // eq. (8)
    weighted_sq += k_i * d * d;
  }
  const double S_sq = weighted_sq / k;
  r.separation_index = std::sqrt(S_sq);  // eq. (7)

  // Lacey (1954), variant documented in the header: p = a_bar, s^2 = S^2.
  const double s0_sq = a_bar * (1.0 - a_bar);
  const double n = static_cast<double>(N_t) / r.occupied_cells;  // mean particles per sample
  const double sr_sq = s0_sq / n;
  const double denom = s0_sq - sr_sq;
  if (s0_sq > 0.0 && denom > 1e-15 * s0_sq) r.lacey_index = (s0_sq - S_sq) / denom;
  return r;
}

}  // namespace ustir::core::analysis
