// Fit of the mixing curve, Liu et al., Acta Phys. Sin. 64, 114501 (2015),
// eq. (10):
//   S(N) = s0 + a exp(-b N)
// S: separation index [-]; N: shaft revolutions [-]; s0: asymptotic S [-];
// a: initial excess S(0) - s0 [-]; b: decay rate [1/revolution].
// Table 2 of the paper: s0 ~ 0.074, a ~ 0.39, b ~ 0.23, R^2 > 0.99.
// And the pooled coefficients over runs (paper: over 10, 20, 30 rpm),
// eq. (11): each coefficient as mean +- sample standard deviation.
#pragma once

#include <span>

#include "core/common/result.h"

namespace ustir::core::analysis {

struct ExponentialFit {
  double s0 = 0.0;  // [-]
  double a = 0.0;   // [-]
  double b = 0.0;   // [1/revolution]
  // Standard errors from the Jacobian J at the solution:
  //   cov = sigma^2 (J^T J)^-1, sigma^2 = SSR / (n - 3)
  double s0_se = 0.0, a_se = 0.0, b_se = 0.0;
  double r_squared = 0.0;     // 1 - SSR / SST [-]
  double rms_residual = 0.0;  // sqrt(SSR / n) [-]
  int points = 0;
  int iterations = 0;
};

struct FitOptions {
  int max_iterations = 200;
  double relative_tolerance = 1e-12;  // stop when the cost or the step changes less than this
};

// Levenberg-Marquardt (Marquardt 1963, diagonal scaling; Nielsen's damping
// update) on the sum of squared residuals r_j = S_j - f(N_j). Starts from
// s0 = mean of the tail, a, b from a log-linear fit of ln(S - s0) on N.
// Errors, each with the reason: sizes differ; fewer than 4 points; a
// non-finite value (names the index); fewer than 3 distinct N; flat S;
// no convergence; a singular J^T J at the solution (S does not determine
// s0, a and b).
Result<ExponentialFit> fitExponentialDecay(std::span<const double> revolutions,
                                           std::span<const double> separation_index,
                                           const FitOptions& options = {});

// Eq. (10) with the asymptote s0 held at a given value and a, b fitted: for
// runs too short to see S level off (a few revolutions, where s0 and a trade
// off against each other and the three-coefficient fit is degenerate). For a
// fixed b the best a is linear, a(b) = sum e_j (S_j - s0) / sum e_j^2 with
// e_j = exp(-b N_j); b minimises the sum of squared residuals over
// [1e-4, 20] per revolution (golden section on a log scale after a scan).
// s0_se is 0; a_se, b_se from J = [e_j, -a N_j e_j] with sigma^2 = SSR / (n - 2).
// Errors: sizes differ; fewer than 3 points or 2 distinct N; non-finite
// values; S - s0 flat at zero.
Result<ExponentialFit> fitExponentialDecayFixedAsymptote(std::span<const double> revolutions,
                                                         std::span<const double> separation_index,
                                                         double s0);

// Mean +- sample standard deviation (divisor n - 1) of one coefficient.
struct MeanSd {
  double mean = 0.0;
  double sd = 0.0;
};

struct PooledFit {
  MeanSd s0, a, b, r_squared;
  int runs = 0;
};

// Eq. (11): pools the coefficients of several runs. Needs at least 2 runs.
Result<PooledFit> poolFits(std::span<const ExponentialFit> fits);

// Mean and sample standard deviation of values (>= 2 values, all finite).
Result<MeanSd> meanSd(std::span<const double> values);

}  // namespace ustir::core::analysis
