// Small scenes for the study tests: 400 equal-volume spheres at
// rayleigh_fraction 0.3, so a fill and a fraction of a revolution run in
// seconds on 2 cores. The tank is the reference cross-section (R = 33 mm,
// H = 115 mm) cut to B = 22 mm with the first two blades (z = 6, 16 mm,
// up and down), so 400 grains make a bed ~25 mm deep, like the 51 mm deep
// bed of 5000 grains in the full tank, rather than a 6 mm crust; the
// separation grid is halved (10 x 16 cells of 7.15 x 7.25 mm, ~15 grains a
// full cell) in a 14 mm slab centred at z = 11 mm.
#pragma once

#include <cstdint>
#include <vector>

#include "core/study/mixing_spec.h"

namespace ustir::core::testing {

inline constexpr int kSmallCount = 400;

MixingSpec smallSpec();
// A layered bed of smallSpec() (settleBed bytes), settled now.
std::vector<std::uint8_t> settleSmallBed();
// The same bed, once per test process: read from the file named by the
// environment variable kSmallBedEnv when it holds one (ctest's fixture
// writes it before the tests that need it run), else settled.
inline constexpr const char* kSmallBedEnv = "USTIR_SMALL_BED";
const std::vector<std::uint8_t>& sharedBed();

}  // namespace ustir::core::testing
