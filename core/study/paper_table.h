// The coefficients Liu et al., Acta Phys. Sin. 64, 114501 (2015), Table 2,
// fitted with eq. (10), S = s0 + a exp(-b N), to their EDEM runs of the
// reference scene (15 revolutions at each speed), and their pooled eq. (11).
// What ustir's results are set beside.
#pragma once

#include <cmath>
#include <span>

namespace ustir::core {

struct PaperFit {
  double rpm;       // shaft speed [rev/min]
  double s0, a, b;  // eq. (10): [-], [-], [1/revolution]
  double r_squared;
};

inline constexpr PaperFit kPaperTable2[] = {
    {10.0, 0.0756, 0.3857, 0.2311, 0.9956},
    {20.0, 0.0714, 0.3970, 0.2327, 0.9935},
    {30.0, 0.0740, 0.3894, 0.2368, 0.9912},
};

// The row at this speed (within 1e-9 rpm), or nullptr: the paper ran 10,
// 20 and 30 rpm only.
inline const PaperFit* paperFitAt(double rpm) {
  for (const PaperFit& f : kPaperTable2) {
    if (std::abs(f.rpm - rpm) < 1e-9) return &f;
  }
  return nullptr;
}

// The mean of Table 2's s0 over its three speeds (eq. 11's s0), 0.0737.
inline double paperPooledS0() {
  double sum = 0.0;
  for (const PaperFit& f : kPaperTable2) sum += f.s0;
  return sum / static_cast<double>(std::size(kPaperTable2));
}

}  // namespace ustir::core
