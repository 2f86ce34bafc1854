// Fit of eq. (10), S = s0 + a exp(-b N), and the pooled coefficients of
// eq. (11) of Liu et al., Acta Phys. Sin. 64, 114501 (2015).
#include "core/analysis/exponential_fit.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>
#include <vector>

namespace ustir::core::analysis {
namespace {

using ::testing::HasSubstr;

// Table 2, 30 rpm: s0 = 0.0740, a = 0.3894, b = 0.2368.
constexpr double kS0 = 0.0740, kA = 0.3894, kB = 0.2368;

struct Curve {
  std::vector<double> N, S;
};

// Eq. (10) sampled at N = 0, 0.25, ..., 20 revolutions (81 points, as with
// 4 samples per revolution), plus Gaussian noise of SD sigma.
Curve syntheticCurve(double sigma, unsigned seed) {
  Curve c;
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> noise(0.0, sigma);
  for (int j = 0; j <= 80; ++j) {
    const double N = 0.25 * j;
    c.N.push_back(N);
    c.S.push_back(kS0 + kA * std::exp(-kB * N) + (sigma > 0.0 ? noise(rng) : 0.0));
  }
  return c;
}

// Noiseless eq. (10): the fit must land on the generating coefficients to
// 1e-8 (LM stops at a relative tolerance of 1e-12 on cost and step) and
// R^2 = 1 to 1e-12.
TEST(ExponentialFit, RecoversExactCurve) {
  const Curve c = syntheticCurve(0.0, 1);
  Result<ExponentialFit> fit = fitExponentialDecay(c.N, c.S);
  ASSERT_TRUE(fit.ok()) << fit.error().message;
  EXPECT_NEAR(fit->s0, kS0, 1e-8);
  EXPECT_NEAR(fit->a, kA, 1e-8);
  EXPECT_NEAR(fit->b, kB, 1e-8);
  EXPECT_NEAR(fit->r_squared, 1.0, 1e-12);
  EXPECT_EQ(fit->points, 81);
}

// Noisy eq. (10) (sigma = 0.01, about the paper's scatter in Fig. 9): each
// coefficient within 3 of its standard errors (cov = sigma^2 (J^T J)^-1),
// and R^2 > 0.95.
TEST(ExponentialFit, RecoversNoisyCurveWithinThreeStandardErrors) {
  const Curve c = syntheticCurve(0.01, 42);
  Result<ExponentialFit> fit = fitExponentialDecay(c.N, c.S);
  ASSERT_TRUE(fit.ok()) << fit.error().message;
  EXPECT_NEAR(fit->s0, kS0, 3.0 * fit->s0_se);
  EXPECT_NEAR(fit->a, kA, 3.0 * fit->a_se);
  EXPECT_NEAR(fit->b, kB, 3.0 * fit->b_se);
  EXPECT_GT(fit->s0_se, 0.0);
  EXPECT_GT(fit->r_squared, 0.95);
  EXPECT_NEAR(fit->rms_residual, 0.01, 0.003);  // ~ sigma, within 30 %
}

// The standard errors are calibrated: over 200 noisy curves, the fraction
// of fits whose b lies within 1 SE of the truth is near 68.3 % (a normal
// 1-sigma interval). Binomial SD of that fraction over 200 draws is 3.3 %;
// accepted band 0.55..0.82 (4 SD). Same for s0 and a.
TEST(ExponentialFit, StandardErrorsCoverTheTruth) {
  constexpr int kRuns = 200;
  int s0_in = 0, a_in = 0, b_in = 0;
  for (int run = 0; run < kRuns; ++run) {
    const Curve c = syntheticCurve(0.01, 1000u + static_cast<unsigned>(run));
    Result<ExponentialFit> fit = fitExponentialDecay(c.N, c.S);
    ASSERT_TRUE(fit.ok()) << fit.error().message;
    s0_in += std::abs(fit->s0 - kS0) <= fit->s0_se;
    a_in += std::abs(fit->a - kA) <= fit->a_se;
    b_in += std::abs(fit->b - kB) <= fit->b_se;
  }
  for (int in : {s0_in, a_in, b_in}) {
    const double fraction = static_cast<double>(in) / kRuns;
    EXPECT_GT(fraction, 0.55);
    EXPECT_LT(fraction, 0.82);
  }
}

// Unsorted input and a rising curve (a < 0) are fitted as well; noiseless,
// tolerance 1e-8.
TEST(ExponentialFit, HandlesUnsortedAndRisingData) {
  std::vector<double> N, S;
  for (int j = 12; j >= 0; --j) {
    N.push_back(j);
    S.push_back(0.5 - 0.3 * std::exp(-0.4 * j));
  }
  Result<ExponentialFit> fit = fitExponentialDecay(N, S);
  ASSERT_TRUE(fit.ok()) << fit.error().message;
  EXPECT_NEAR(fit->s0, 0.5, 1e-8);
  EXPECT_NEAR(fit->a, -0.3, 1e-8);
  EXPECT_NEAR(fit->b, 0.4, 1e-8);
}

TEST(ExponentialFit, RejectsFlatData) {
  const std::vector<double> N = {0, 1, 2, 3, 4, 5};
  const std::vector<double> S(6, 0.3);
  Result<ExponentialFit> fit = fitExponentialDecay(N, S);
  ASSERT_FALSE(fit.ok());
  EXPECT_THAT(fit.error().message, HasSubstr("S is flat"));
}

TEST(ExponentialFit, RejectsTooFewPoints) {
  const std::vector<double> N = {0, 1, 2}, S = {0.5, 0.3, 0.2};
  Result<ExponentialFit> fit = fitExponentialDecay(N, S);
  ASSERT_FALSE(fit.ok());
  EXPECT_THAT(fit.error().message, HasSubstr("at least 4 points"));
}

TEST(ExponentialFit, RejectsNonFiniteAndDegenerateData) {
  std::vector<double> N = {0, 1, 2, 3, 4}, S = {0.5, 0.3, 0.2, 0.15, 0.12};
  S[2] = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THAT(fitExponentialDecay(N, S).error().message, HasSubstr("point 2 is not finite"));
  S[2] = 0.2;
  const std::vector<double> N_two = {0, 0, 1, 1, 1};
  EXPECT_THAT(fitExponentialDecay(N_two, S).error().message, HasSubstr("3 distinct N"));
  const std::vector<double> N_short = {0, 1};
  EXPECT_THAT(fitExponentialDecay(N_short, S).error().message, HasSubstr("revolutions has 2"));
}

// An iteration budget too small to reach the minimum is reported as a
// failure that says so, never returned as a fit.
TEST(ExponentialFit, NoConvergenceIsReported) {
  FitOptions options;
  options.max_iterations = 1;
  const Curve c = syntheticCurve(0.01, 7);
  Result<ExponentialFit> fit = fitExponentialDecay(c.N, c.S, options);
  ASSERT_FALSE(fit.ok());
  EXPECT_THAT(fit.error().message, HasSubstr("did not converge in 1 iterations"));
}

// meanSd on hand-computable input: {1, 2, 3, 4}: mean 2.5, sample SD
// sqrt(((1.5)^2 + (0.5)^2 + (0.5)^2 + (1.5)^2) / 3) = sqrt(5/3). Tol 1e-15.
// With s0 held at its true value, a and b come back from a short run
// (N = 0 .. 3 by 0.25, 13 points, like a 3-revolution study): exactly
// without noise (golden section to 1e-13 in log b), within 3 standard errors
// with sigma = 0.01, and the SEs are positive. Source of the curve: Table 2,
// 30 rpm.
TEST(ExponentialFit, FixedAsymptoteRecoversAAndBFromAShortRun) {
  Curve exact, noisy;
  std::mt19937_64 rng(5);
  std::normal_distribution<double> noise(0.0, 0.01);
  for (int j = 0; j <= 12; ++j) {
    const double N = 0.25 * j;
    const double S = kS0 + kA * std::exp(-kB * N);
    exact.N.push_back(N);
    exact.S.push_back(S);
    noisy.N.push_back(N);
    noisy.S.push_back(S + noise(rng));
  }
  Result<ExponentialFit> e = fitExponentialDecayFixedAsymptote(exact.N, exact.S, kS0);
  ASSERT_TRUE(e.ok()) << e.error().message;
  EXPECT_EQ(e->s0, kS0);
  EXPECT_NEAR(e->a, kA, 1e-9);
  EXPECT_NEAR(e->b, kB, 1e-9);
  EXPECT_NEAR(e->r_squared, 1.0, 1e-12);
  Result<ExponentialFit> f = fitExponentialDecayFixedAsymptote(noisy.N, noisy.S, kS0);
  ASSERT_TRUE(f.ok()) << f.error().message;
  EXPECT_GT(f->a_se, 0.0);
  EXPECT_GT(f->b_se, 0.0);
  EXPECT_NEAR(f->a, kA, 3.0 * f->a_se);
  EXPECT_NEAR(f->b, kB, 3.0 * f->b_se);
  // The free three-coefficient fit of the same short noisy run either fails
  // or is less certain of b than the fixed-asymptote one.
  Result<ExponentialFit> free_fit = fitExponentialDecay(noisy.N, noisy.S);
  EXPECT_TRUE(!free_fit.ok() || free_fit->b_se > f->b_se);
}

TEST(ExponentialFit, FixedAsymptoteRejectsWhatItCannotFit) {
  const std::vector<double> N = {0, 1, 2}, S = {0.3, 0.2, 0.15};
  EXPECT_THAT(fitExponentialDecayFixedAsymptote(std::span(N).first(2), std::span(S).first(2), 0.07)
                  .error()
                  .message,
              HasSubstr("at least 3 points"));
  const std::vector<double> flat = {0.07, 0.07, 0.07};
  EXPECT_THAT(fitExponentialDecayFixedAsymptote(N, flat, 0.07).error().message,
              HasSubstr("not determined"));
  const std::vector<double> same_N = {1, 1, 1};
  EXPECT_FALSE(fitExponentialDecayFixedAsymptote(same_N, S, 0.07).ok());
  const std::vector<double> bad = {0.3, std::numeric_limits<double>::quiet_NaN(), 0.1};
  EXPECT_THAT(fitExponentialDecayFixedAsymptote(N, bad, 0.07).error().message,
              HasSubstr("point 1"));
}

TEST(PooledFit, MeanAndSampleSd) {
  const std::vector<double> v = {1, 2, 3, 4};
  Result<MeanSd> m = meanSd(v);
  ASSERT_TRUE(m.ok());
  EXPECT_NEAR(m->mean, 2.5, 1e-15);
  EXPECT_NEAR(m->sd, std::sqrt(5.0 / 3.0), 1e-15);
  EXPECT_FALSE(meanSd(std::vector<double>{1.0}).ok());
}

// Eq. (11) from Table 2: pooling the 10, 20, 30 rpm coefficients as
// mean +- sample SD gives the paper's ranges s0 0.0715-0.0758, a
// 0.3849-0.3965, b 0.2306-0.2365. Tolerance 5e-5: half a unit of the
// paper's last printed digit.
TEST(PooledFit, ReproducesEquationElevenFromTableTwo) {
  std::vector<ExponentialFit> fits(3);
  const double table2[3][4] = {{0.0756, 0.3857, 0.2311, 0.9956},
                               {0.0714, 0.3970, 0.2327, 0.9935},
                               {0.0740, 0.3894, 0.2368, 0.9912}};
  for (int i = 0; i < 3; ++i) {
    fits[i].s0 = table2[i][0];
    fits[i].a = table2[i][1];
    fits[i].b = table2[i][2];
    fits[i].r_squared = table2[i][3];
  }
  Result<PooledFit> pooled = poolFits(fits);
  ASSERT_TRUE(pooled.ok()) << pooled.error().message;
  EXPECT_EQ(pooled->runs, 3);
  constexpr double kTol = 5e-5;
  EXPECT_NEAR(pooled->s0.mean - pooled->s0.sd, 0.0715, kTol);
  EXPECT_NEAR(pooled->s0.mean + pooled->s0.sd, 0.0758, kTol);
  EXPECT_NEAR(pooled->a.mean - pooled->a.sd, 0.3849, kTol);
  EXPECT_NEAR(pooled->a.mean + pooled->a.sd, 0.3965, kTol);
  EXPECT_NEAR(pooled->b.mean - pooled->b.sd, 0.2306, kTol);
  EXPECT_NEAR(pooled->b.mean + pooled->b.sd, 0.2365, kTol);
  EXPECT_THAT(poolFits(std::span<const ExponentialFit>(fits.data(), 1)).error().message,
              HasSubstr("at least 2 runs"));
}

}  // namespace
}  // namespace ustir::core::analysis
