#include "tests/study/small_scene.h"

#include <stdexcept>

#include "core/parallel/executor.h"
#include "core/study/fill.h"

namespace ustir::core::testing {

MixingSpec smallSpec() {
  MixingSpec s;
  s.particle_count = kSmallCount;
  s.shape = ShapeModel{ShapeKind::kSphere, 1};
  s.rayleigh_fraction = 0.3;
  s.rpm = 30.0;
  s.revolutions = 0.5;
  s.analysis.samples_per_revolution = 4;
  s.seed = 7;
  s.tank.tank_length_m = 0.022;
  s.tank.blade_count = 2;
  s.tank.shaft_z_max_m = 0.0215;
  s.analysis.slab_center_z_m = 0.011;
  s.analysis.grid_nx = 10;
  s.analysis.grid_ny = 16;
  s.analysis.cell_dx_m = 0.00715;
  s.analysis.cell_dy_m = 0.00725;
  return s;
}

const std::vector<std::uint8_t>& sharedBed() {
  static const std::vector<std::uint8_t> bed = [] {
    ThreadPoolExecutor ex(2);
    Result<std::vector<std::uint8_t>> b = settleBed(smallSpec(), ex);
    if (!b.ok()) throw std::runtime_error("sharedBed: " + b.error().message);
    return std::move(b).value();
  }();
  return bed;
}

}  // namespace ustir::core::testing
