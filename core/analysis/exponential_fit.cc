#include "core/analysis/exponential_fit.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <sstream>
#include <vector>

namespace ustir::core::analysis {

namespace {

// exp(x) overflows a double past x ~ 709.78; steps that would need it are
// rejected (treated as an infinite cost) instead of trapping FE_OVERFLOW.
constexpr double kMaxExponent = 700.0;

// Model of eq. (10) at theta = (s0, a, b): fills the residuals r_j =
// S_j - f(N_j) and the Jacobian J_jk = d f(N_j) / d theta_k; false where
// exp(-b N_j) would overflow.
bool evaluate(std::span<const double> N, std::span<const double> S, const Eigen::Vector3d& theta,
              Eigen::VectorXd& r, Eigen::MatrixXd* J) {
  const double s0 = theta[0], a = theta[1], b = theta[2];
  for (std::size_t j = 0; j < N.size(); ++j) {
    if (-b * N[j] > kMaxExponent) return false;
  }
  for (std::size_t j = 0; j < N.size(); ++j) {
    const auto row = static_cast<Eigen::Index>(j);
    const double e_j = std::exp(-b * N[j]);  // [-]
    r[row] = S[j] - (s0 + a * e_j);
    if (J != nullptr) {
      (*J)(row, 0) = 1.0;              // d f / d s0
      (*J)(row, 1) = e_j;              // d f / d a
      (*J)(row, 2) = -a * N[j] * e_j;  // d f / d b
    }
  }
  return true;
}

std::string coefficients(const Eigen::Vector3d& theta) {
  std::ostringstream msg;
  msg << "s0=" << theta[0] << ", a=" << theta[1] << ", b=" << theta[2];
  return msg.str();
}

// Initial guess: s0 from the tail (mean of the last quarter in N, at least
// 2 points), a and b from the least-squares line ln|S - s0| = ln|a| - b N
// through the points still clearly above (or below) the tail.
Eigen::Vector3d initialGuess(std::span<const double> N, std::span<const double> S) {
  const std::size_t n = N.size();
  std::vector<std::size_t> order(n);
  std::iota(order.begin(), order.end(), std::size_t{0});
  std::stable_sort(order.begin(), order.end(),
                   [&](std::size_t i, std::size_t j) { return N[i] < N[j]; });

  const std::size_t tail = std::max<std::size_t>(2, n / 4);
  double s0 = 0.0;
  for (std::size_t t = n - tail; t < n; ++t) s0 += S[order[t]];
  s0 /= static_cast<double>(tail);

  const double head = S[order[0]] - s0;  // excess of the first point
  const double sign = head >= 0.0 ? 1.0 : -1.0;
  const double threshold = 0.05 * std::abs(head);
  double sx = 0.0, sy = 0.0, sxx = 0.0, sxy = 0.0;
  int m = 0;
  for (std::size_t j = 0; j < n; ++j) {
    const double d = sign * (S[j] - s0);
    if (d <= threshold || d <= 0.0) continue;
    const double y = std::log(d);
    sx += N[j];
    sy += y;
    sxx += N[j] * N[j];
    sxy += N[j] * y;
    ++m;
  }
  const double n_range = N[order[n - 1]] - N[order[0]];
  double b = 3.0 / n_range;  // fallback: decays by e^-3 over the data
  double log_a = 0.0;
  bool have_line = false;
  if (m >= 2) {
    const double det = m * sxx - sx * sx;
    if (det > 1e-12 * m * sxx) {
      const double slope = (m * sxy - sx * sy) / det;
      if (slope < 0.0) {
        b = -slope;
        log_a = (sy - slope * sx) / m;
        have_line = true;
      }
    }
  }
  if (!have_line) {
    const double exponent = std::min(b * N[order[0]], kMaxExponent);
    log_a = std::log(std::max(std::abs(head), 1e-300)) + exponent;
  }
  return {s0, sign * std::exp(std::min(log_a, kMaxExponent)), b};
}

// Names the first point with a non-finite N or S.
Status checkFinite(std::span<const double> N, std::span<const double> S) {
  for (std::size_t j = 0; j < N.size(); ++j) {
    if (!std::isfinite(N[j]) || !std::isfinite(S[j])) {
      std::ostringstream msg;
      msg << "point " << j << " is not finite (N=" << N[j] << ", S=" << S[j]
          << "); drop it before fitting";
      return invalidArgument(msg.str());
    }
  }
  return okStatus();
}

}  // namespace

Result<ExponentialFit> fitExponentialDecay(std::span<const double> revolutions,
                                           std::span<const double> separation_index,
                                           const FitOptions& options) {
  std::span<const double> N = revolutions, S = separation_index;
  if (N.size() != S.size()) {
    return invalidArgument("revolutions has " + std::to_string(N.size()) +
                           " values but separation_index has " + std::to_string(S.size()));
  }
  const std::size_t n = N.size();
  if (n < 4) {
    return invalidArgument(
        "fitting S = s0 + a exp(-b N) needs at least 4 points (3 coefficients "
        "and one degree of freedom for the errors), got " +
        std::to_string(n));
  }
  if (Status st = checkFinite(N, S); !st.ok()) return st.error();
  std::vector<double> sorted_N(N.begin(), N.end());
  std::sort(sorted_N.begin(), sorted_N.end());
  const auto distinct = std::unique(sorted_N.begin(), sorted_N.end()) - sorted_N.begin();
  if (distinct < 3) {
    return invalidArgument("fitting S = s0 + a exp(-b N) needs at least 3 distinct N, got " +
                           std::to_string(distinct));
  }
  const auto [s_min, s_max] = std::minmax_element(S.begin(), S.end());
  double s_scale = 1.0;
  for (double s : S) s_scale = std::max(s_scale, std::abs(s));
  if (*s_max - *s_min <= 1e-12 * s_scale) {
    std::ostringstream msg;
    msg << "S is flat (all " << n << " values equal " << *s_min
        << "): no decay to fit, s0, a and b are not determined";
    return invalidArgument(msg.str());
  }

  const auto rows = static_cast<Eigen::Index>(n);
  Eigen::VectorXd r(rows), r_new(rows);
  Eigen::MatrixXd J(rows, 3);
  Eigen::Vector3d theta = initialGuess(N, S);
  if (!evaluate(N, S, theta, r, &J)) {
    return invalidArgument("initial guess " + coefficients(theta) + " overflows exp(-b N)");
  }
  double F = 0.5 * r.squaredNorm();  // cost [-]

  // Levenberg-Marquardt: (J^T J + lambda D) delta = J^T r, D = diag(J^T J)
  // (Marquardt 1963); gain-ratio damping update of Nielsen (1999), as in
  // Madsen, Nielsen & Tingleff, "Methods for non-linear least squares
  // problems" (2004), algorithm 3.16.
  double lambda = 1e-3, nu = 2.0;
  const double tol = options.relative_tolerance;
  bool converged = false;
  int iteration = 0;
  for (; iteration < options.max_iterations && !converged; ++iteration) {
    const Eigen::Matrix3d A = J.transpose() * J;
    const Eigen::Vector3d g = J.transpose() * r;
    if (g.lpNorm<Eigen::Infinity>() <= 1e-30) {
      converged = true;
      break;
    }
    Eigen::Vector3d D = A.diagonal();
    const double d_floor = 1e-12 * std::max(D.maxCoeff(), 1e-300);
    for (int k = 0; k < 3; ++k) D[k] = std::max(D[k], d_floor);
    Eigen::Matrix3d A_damped = A;
    A_damped.diagonal() += lambda * D;
    const Eigen::Vector3d delta = A_damped.ldlt().solve(g);
    if (!delta.allFinite()) break;
    if (delta.norm() <= tol * (theta.norm() + tol)) {
      converged = true;
      break;
    }
    const Eigen::Vector3d theta_new = theta + delta;
    double F_new = 0.0;
    const bool finite = evaluate(N, S, theta_new, r_new, nullptr);
    if (finite) F_new = 0.5 * r_new.squaredNorm();
    const double predicted = 0.5 * delta.dot(lambda * D.cwiseProduct(delta) + g);
    const double rho = (finite && predicted > 0.0) ? (F - F_new) / predicted : -1.0;
    if (rho > 0.0) {
      const double F_old = F;
      theta = theta_new;
      evaluate(N, S, theta, r, &J);
      F = 0.5 * r.squaredNorm();
      lambda *= std::max(1.0 / 3.0, 1.0 - std::pow(2.0 * rho - 1.0, 3));
      nu = 2.0;
      if (F_old - F <= tol * F_old) converged = true;
    } else {
      lambda *= nu;
      nu *= 2.0;
      if (lambda > 1e30) break;
    }
  }
  if (!converged) {
    return invalidArgument("Levenberg-Marquardt did not converge in " + std::to_string(iteration) +
                           " iterations (last " + coefficients(theta) +
                           "); the data may not follow S = s0 + a exp(-b N)");
  }

  // Covariance cov = sigma^2 (J^T J)^-1, sigma^2 = SSR / (n - 3). J^T J is
  // inverted after scaling to unit diagonal, and refused when ill-posed.
  const Eigen::Matrix3d A = J.transpose() * J;
  const Eigen::Vector3d d = A.diagonal();
  if (d.minCoeff() <= 0.0) {
    return invalidArgument("the fit " + coefficients(theta) +
                           " does not depend on every coefficient (a column of J is zero)");
  }
  const Eigen::Vector3d d_inv_sqrt = d.cwiseSqrt().cwiseInverse();
  const Eigen::Matrix3d A_scaled = d_inv_sqrt.asDiagonal() * A * d_inv_sqrt.asDiagonal();
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(A_scaled);
  if (eig.eigenvalues().minCoeff() <= 1e-13 * eig.eigenvalues().maxCoeff()) {
    return invalidArgument("J^T J is singular at " + coefficients(theta) +
                           ": the data do not determine s0, a and b separately");
  }
  const Eigen::Matrix3d A_inv =
      d_inv_sqrt.asDiagonal() * A_scaled.inverse() * d_inv_sqrt.asDiagonal();

  const double SSR = r.squaredNorm();
  double mean = 0.0;
  for (double s : S) mean += s;
  mean /= static_cast<double>(n);
  double SST = 0.0;
  for (double s : S) SST += (s - mean) * (s - mean);
  const double sigma_sq = SSR / static_cast<double>(n - 3);
  const Eigen::Matrix3d cov = sigma_sq * A_inv;

  ExponentialFit fit;
  fit.s0 = theta[0];
  fit.a = theta[1];
  fit.b = theta[2];
  fit.s0_se = std::sqrt(std::max(cov(0, 0), 0.0));
  fit.a_se = std::sqrt(std::max(cov(1, 1), 0.0));
  fit.b_se = std::sqrt(std::max(cov(2, 2), 0.0));
  fit.r_squared = 1.0 - SSR / SST;
  fit.rms_residual = std::sqrt(SSR / static_cast<double>(n));
  fit.points = static_cast<int>(n);
  fit.iterations = iteration;
  return fit;
}

Result<MeanSd> meanSd(std::span<const double> values) {
  if (values.size() < 2) {
    return invalidArgument("a standard deviation needs at least 2 values, got " +
                           std::to_string(values.size()));
  }
  double sum = 0.0;
  for (std::size_t i = 0; i < values.size(); ++i) {
    if (!std::isfinite(values[i])) {
      return invalidArgument("value " + std::to_string(i) + " is not finite");
    }
    sum += values[i];
  }
  const double m = static_cast<double>(values.size());
  MeanSd out;
  out.mean = sum / m;
  double sq = 0.0;
  for (double v : values) sq += (v - out.mean) * (v - out.mean);
  out.sd = std::sqrt(sq / (m - 1.0));  // sample standard deviation
  return out;
}

Result<PooledFit> poolFits(std::span<const ExponentialFit> fits) {
  if (fits.size() < 2) {
    return invalidArgument("pooling coefficients (eq. 11) needs at least 2 runs, got " +
                           std::to_string(fits.size()));
  }
  std::vector<double> s0, a, b, r2;
  for (const ExponentialFit& f : fits) {
    s0.push_back(f.s0);
    a.push_back(f.a);
    b.push_back(f.b);
    r2.push_back(f.r_squared);
  }
  PooledFit pooled;
  pooled.runs = static_cast<int>(fits.size());
  const std::pair<std::vector<double>*, MeanSd*> columns[] = {
      {&s0, &pooled.s0}, {&a, &pooled.a}, {&b, &pooled.b}, {&r2, &pooled.r_squared}};
  for (auto [values, out] : columns) {
    Result<MeanSd> m = meanSd(*values);
    if (!m.ok()) return Error{m.error().kind, "pooling coefficients: " + m.error().message};
    *out = *m;
  }
  return pooled;
}

Result<ExponentialFit> fitExponentialDecayFixedAsymptote(std::span<const double> revolutions,
                                                         std::span<const double> separation_index,
                                                         double s0) {
  std::span<const double> N = revolutions, S = separation_index;
  if (N.size() != S.size())
    return invalidArgument("revolutions has " + std::to_string(N.size()) +
                           " values but separation_index has " + std::to_string(S.size()));
  const std::size_t n = N.size();
  if (n < 3)
    return invalidArgument(
        "fitting S = s0 + a exp(-b N) with s0 fixed needs at least 3 points (2 coefficients and "
        "one degree of freedom for the errors), got " +
        std::to_string(n));
  if (!std::isfinite(s0)) return invalidArgument("the fixed s0 must be finite");
  if (Status st = checkFinite(N, S); !st.ok()) return st.error();
  double n_max = 0.0;
  for (double x : N) n_max = std::max(n_max, std::abs(x));
  std::vector<double> sorted_N(N.begin(), N.end());
  std::sort(sorted_N.begin(), sorted_N.end());
  if (std::unique(sorted_N.begin(), sorted_N.end()) - sorted_N.begin() < 2)
    return invalidArgument("fitting with s0 fixed needs at least 2 distinct N");
  double y_scale = 0.0;
  for (std::size_t j = 0; j < n; ++j) y_scale = std::max(y_scale, std::abs(S[j] - s0));
  if (y_scale <= 1e-12)
    return invalidArgument("S equals the fixed s0 everywhere: a and b are not determined");

  // a(b) and the sum of squared residuals at b.
  auto solve = [&](double b, double* a_out) {
    double see = 0.0, sey = 0.0;
    for (std::size_t j = 0; j < n; ++j) {
      const double e = std::exp(-b * N[j]);
      see += e * e;
      sey += e * (S[j] - s0);
    }
    const double a = see > 0.0 ? sey / see : 0.0;
    double ssr = 0.0;
    for (std::size_t j = 0; j < n; ++j) {
      const double r = S[j] - s0 - a * std::exp(-b * N[j]);
      ssr += r * r;
    }
    if (a_out) *a_out = a;
    return ssr;
  };
  // Scan log b over [1e-4, 20] / revolution (bounded so exp(-b N) stays finite),
  // then golden section around the best.
  const double lo_b = 1e-4, hi_b = std::min(20.0, kMaxExponent / std::max(n_max, 1e-12));
  constexpr int kScan = 200;
  int best = 0;
  double best_ssr = std::numeric_limits<double>::infinity();
  auto bAt = [&](double t) { return lo_b * std::pow(hi_b / lo_b, t); };
  for (int k = 0; k <= kScan; ++k) {
    const double ssr = solve(bAt(static_cast<double>(k) / kScan), nullptr);
    if (ssr < best_ssr) {
      best_ssr = ssr;
      best = k;
    }
  }
  double t0 = std::max(0, best - 1) / static_cast<double>(kScan);
  double t1 = std::min(kScan, best + 1) / static_cast<double>(kScan);
  const double gr = 0.5 * (std::sqrt(5.0) - 1.0);
  int iterations = 0;
  double ta = t1 - gr * (t1 - t0), tb = t0 + gr * (t1 - t0);
  double fa = solve(bAt(ta), nullptr), fb = solve(bAt(tb), nullptr);
  while (t1 - t0 > 1e-13 && iterations < 200) {
    ++iterations;
    if (fa < fb) {
      t1 = tb;
      tb = ta;
      fb = fa;
      ta = t1 - gr * (t1 - t0);
      fa = solve(bAt(ta), nullptr);
    } else {
      t0 = ta;
      ta = tb;
      fa = fb;
      tb = t0 + gr * (t1 - t0);
      fb = solve(bAt(tb), nullptr);
    }
  }
  ExponentialFit fit;
  fit.s0 = s0;
  fit.b = bAt(0.5 * (t0 + t1));
  const double ssr = solve(fit.b, &fit.a);
  fit.points = static_cast<int>(n);
  fit.iterations = iterations;
  double mean = 0.0;
  for (double s : S) mean += s;
  mean /= static_cast<double>(n);
  double sst = 0.0;
  for (double s : S) sst += (s - mean) * (s - mean);
  fit.r_squared = sst > 0.0 ? 1.0 - ssr / sst : 0.0;
  fit.rms_residual = std::sqrt(ssr / static_cast<double>(n));
  Eigen::Matrix2d JtJ = Eigen::Matrix2d::Zero();
  for (std::size_t j = 0; j < n; ++j) {
    const double e = std::exp(-fit.b * N[j]);
    const Eigen::Vector2d row(e, -fit.a * N[j] * e);
    JtJ += row * row.transpose();
  }
  if (n > 2 && std::abs(JtJ.determinant()) > 0.0) {
    const Eigen::Matrix2d cov = ssr / static_cast<double>(n - 2) * JtJ.inverse();
    fit.a_se = std::sqrt(std::max(cov(0, 0), 0.0));
    fit.b_se = std::sqrt(std::max(cov(1, 1), 0.0));
  }
  return fit;
}

}  // namespace ustir::core::analysis
