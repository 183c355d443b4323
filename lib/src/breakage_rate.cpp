// The breakage-rate fits (dem/analysis/breakage_rate.hpp).
#include "dem/eigen.hpp"  // first: see there
#include "dem/analysis/breakage_rate.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "dem/analysis/least_squares.hpp"

namespace dem::analysis {

LineFit fit_line(const std::vector<double>& x, const std::vector<double>& y) {
  if (x.size() != y.size()) throw std::invalid_argument("fit_line: x and y differ in length");
  const std::size_t n = x.size();
  if (n < 2) throw std::invalid_argument("fit_line: fewer than 2 points");
  for (std::size_t i = 0; i < n; ++i)
    if (!std::isfinite(x[i]) || !std::isfinite(y[i])) throw std::invalid_argument("fit_line: a non-finite value");
  if (std::all_of(x.begin(), x.end(), [&](double v) { return v == x.front(); }))
    throw std::invalid_argument("fit_line: all x equal");
  const Eigen::Index rows = static_cast<Eigen::Index>(n);
  // Copied into Eigen's own (aligned) storage, not mapped: Eigen's vectorised sums peel
  // the elements before the first aligned one, so over a std::vector their order of
  // summation, and so the last bit of the fit, would depend on where the heap put the data.
  const Eigen::VectorXd xs = Eigen::Map<const Eigen::VectorXd>(x.data(), rows);
  const Eigen::VectorXd ys = Eigen::Map<const Eigen::VectorXd>(y.data(), rows);
  // The design [1, (x - mean_x) / scale]: centred, so that x far from 0 does not make the
  // columns nearly parallel, and scaled to |entries| <= 1 like the column of ones, so that
  // the QR's rank threshold judges dependence, not the units of x (least_squares.hpp).
  const double mean_x = xs.mean();
  const double scale = (xs.array() - mean_x).abs().maxCoeff();
  Eigen::MatrixXd design(rows, 2);
  design.col(0).setOnes();
  design.col(1) = (xs.array() - mean_x) / scale;
  const LeastSquaresSolution solution = solve_least_squares(design, ys);

  // Back to y = intercept + slope x: (intercept, slope) = J beta, J = [1, -mean_x / scale;
  // 0, 1 / scale], and their covariance J C J^T.
  const double shift = mean_x / scale;
  const Eigen::Vector2d beta = solution.coefficients;
  const Eigen::Matrix2d c = solution.covariance;
  LineFit f;
  f.points = n;
  f.slope = beta(1) / scale;
  f.intercept = beta(0) - shift * beta(1);
  f.slope_stderr = std::sqrt(c(1, 1)) / scale;  // NaN with 2 points (no degree of freedom)
  f.intercept_stderr = std::sqrt(c(0, 0) - 2.0 * shift * c(0, 1) + shift * shift * c(1, 1));
  const double syy = (ys.array() - ys.mean()).square().sum();
  f.r_squared = syy > 0.0 ? 1.0 - solution.residual_sum_of_squares / syy : std::numeric_limits<double>::quiet_NaN();
  return f;
}

BreakageFit fit_breakage_rate(const std::vector<double>& t_star, const std::vector<double>& fraction,
                              const BreakageFitOptions& options) {
  if (t_star.size() != fraction.size()) throw std::invalid_argument("fit_breakage_rate: t* and N/N0 differ in length");
  std::vector<double> x, y;
  BreakageFit fit;
  for (std::size_t i = 0; i < t_star.size(); ++i) {
    if (!(fraction[i] > 0.0) || !std::isfinite(fraction[i]))
      throw std::invalid_argument("fit_breakage_rate: N/N0 must be positive and finite");
    if (i > 0 && !(t_star[i] > t_star[i - 1])) throw std::invalid_argument("fit_breakage_rate: t* must increase");
    // (1 - 1e-9): a sample meant to fall on the window's start may sit an ulp below it.
    if (t_star[i] < options.fit_from_t_star * (1.0 - 1e-9)) continue;
    x.push_back(t_star[i]);
    y.push_back(std::log(fraction[i]));
    if (fraction[i] <= options.broken_fraction) {
      fit.reached_broken = true;
      break;
    }
  }
  fit.points = x.size();
  if (x.size() < std::max<std::size_t>(options.min_points, 2)) {
    fit.reason = x.empty() ? "no sample after the start of the fit window"
                           : "only " + std::to_string(x.size()) + " samples in the fit window";
    return fit;
  }
  fit.valid = true;
  fit.t_star_first = x.front();
  fit.t_star_last = x.back();
  if (std::all_of(y.begin(), y.end(), [&](double v) { return v == y.front(); })) {
    // No breakage in the window: the slope is 0, not the round-off of a mean.
    fit.constant = true;
    fit.intercept = y.front();
    fit.r_squared = std::numeric_limits<double>::quiet_NaN();
    return fit;
  }
  const LineFit line = fit_line(x, y);
  fit.k_d = -line.slope;
  fit.k_d_stderr = line.slope_stderr;
  fit.intercept = line.intercept;
  fit.r_squared = line.r_squared;
  return fit;
}

LineFit fit_rate_against_phi(const std::vector<double>& phi, const std::vector<BreakageFit>& fits) {
  if (phi.size() != fits.size()) throw std::invalid_argument("fit_rate_against_phi: phi and fits differ in length");
  std::vector<double> x, y;
  for (std::size_t i = 0; i < phi.size(); ++i)
    if (fits[i].valid && fits[i].k_d > 0.0) {
      x.push_back(phi[i]);
      y.push_back(std::log(fits[i].k_d));
    }
  if (x.size() < 2) throw std::invalid_argument("fit_rate_against_phi: fewer than 2 positive rate constants");
  return fit_line(x, y);
}

}  // namespace dem::analysis
