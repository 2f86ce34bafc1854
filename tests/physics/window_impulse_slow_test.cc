// The restitution of the window impulse over the whole grid of
// bench/restitution: within 1% of e for e = 0.1, 0.2, ..., 0.9, steps of
// 0.1-0.4 T_R, speeds 0.1, 1 and 5 m/s, four onset phases, for the four
// impacts (docs/design.md, Tolerances). Slow: about 4000 impacts.
#include <gtest/gtest.h>

#include "tests/physics/restitution_grid.h"

namespace ustir::core {
namespace {

TEST(WindowImpulseSlow, RestitutionFullGrid) {
  const testing::Worst w = testing::restitutionGrid({0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9},
                                                    {0.1, 0.2, 0.3, 0.4}, {0.1, 1.0, 5.0}, 4);
  RecordProperty("worst", std::to_string(w.err));
  EXPECT_LT(w.err, 0.01) << w.where;
}

}  // namespace
}  // namespace ustir::core
