// Test main with floating-point traps (docs/design.md, Verification; after
// Jolt's UnitTests):
// an invalid operation, a division by zero or an overflow raises SIGFPE at
// the instruction that caused it instead of propagating NaN silently.
#include <gtest/gtest.h>

#include <cfenv>

int main(int argc, char** argv) {
  ::testing::InitGoogleTest(&argc, argv);
  feenableexcept(FE_DIVBYZERO | FE_INVALID | FE_OVERFLOW);
  return RUN_ALL_TESTS();
}
