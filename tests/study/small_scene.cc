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
  useShortTank(s);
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
