#include "tests/study/small_scene.h"

#include <cstdlib>
#include <fstream>
#include <iterator>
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

std::vector<std::uint8_t> settleSmallBed() {
  ThreadPoolExecutor ex(2);
  Result<std::vector<std::uint8_t>> b = settleBed(smallSpec(), ex);
  if (!b.ok()) throw std::runtime_error("settleSmallBed: " + b.error().message);
  return std::move(b).value();
}

const std::vector<std::uint8_t>& sharedBed() {
  static const std::vector<std::uint8_t> bed = [] {
    // Under ctest the fixture test (small_bed_main.cc) has settled it once
    // for all the test processes; a file that is missing or is not a bed of
    // smallSpec() is settled here instead.
    if (const char* path = std::getenv(kSmallBedEnv)) {
      std::ifstream in(path, std::ios::binary);
      std::vector<std::uint8_t> bytes((std::istreambuf_iterator<char>(in)),
                                      std::istreambuf_iterator<char>());
      if (in && worldFromBed(smallSpec(), bytes).ok()) return bytes;
    }
    return settleSmallBed();
  }();
  return bed;
}

}  // namespace ustir::core::testing
