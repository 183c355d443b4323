// The breakage-rate fits (dem/analysis/breakage_rate.hpp).
#include "dem/analysis/breakage_rate.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace dem::analysis {

LineFit fit_line(const std::vector<double>& x, const std::vector<double>& y) {
  if (x.size() != y.size()) throw std::invalid_argument("fit_line: x and y differ in length");
  const std::size_t n = x.size();
  if (n < 2) throw std::invalid_argument("fit_line: fewer than 2 points");
  double mean_x = 0.0, mean_y = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    if (!std::isfinite(x[i]) || !std::isfinite(y[i])) throw std::invalid_argument("fit_line: a non-finite value");
    mean_x += x[i];
    mean_y += y[i];
  }
  mean_x /= static_cast<double>(n);
  mean_y /= static_cast<double>(n);
  // Centred sums: no cancellation when x sits far from 0.
  double sxx = 0.0, sxy = 0.0, syy = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    const double dx = x[i] - mean_x, dy = y[i] - mean_y;
    sxx += dx * dx;
    sxy += dx * dy;
    syy += dy * dy;
  }
  if (!(sxx > 0.0)) throw std::invalid_argument("fit_line: all x equal");
  LineFit f;
  f.points = n;
  f.slope = sxy / sxx;
  f.intercept = mean_y - f.slope * mean_x;
  double ss_res = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    const double r = y[i] - (f.intercept + f.slope * x[i]);
    ss_res += r * r;
  }
  f.slope_stderr = n > 2 ? std::sqrt(ss_res / static_cast<double>(n - 2) / sxx) : std::numeric_limits<double>::quiet_NaN();
  // Var(intercept) = s^2 (1/n + mean_x^2 / Sxx), s^2 = SS_res / (n - 2).
  f.intercept_stderr = n > 2 ? std::sqrt(ss_res / static_cast<double>(n - 2) *
                                         (1.0 / static_cast<double>(n) + mean_x * mean_x / sxx))
                             : std::numeric_limits<double>::quiet_NaN();
  f.r_squared = syy > 0.0 ? 1.0 - ss_res / syy : std::numeric_limits<double>::quiet_NaN();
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
