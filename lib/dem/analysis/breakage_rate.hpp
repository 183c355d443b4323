#pragma once
// First-order breakage of the agglomerate (paper section 3.3): over the breakage phase
//   ln(N/N0) = c - k_d t*,   t* = t / T,
// with N the size of the largest cluster, fitted by least squares from t* = 0.02 until
// the agglomerate is fully broken; then the rate constant against the energy ratio,
//   ln k_d = a + b phi                        (paper Fig. 7: k_d ~ exp(phi)).
// Reference: "Modelling the breakage of a spherical agglomerate in a vertically vibrated
// granular bed" (the paper this project reproduces), section 3.3 and Figs. 6 and 7.
#include <cstddef>
#include <string>
#include <vector>

namespace dem::analysis {

// y = intercept + slope x by ordinary least squares, with the standard error of the slope
// (residual variance over n - 2 degrees of freedom) and the coefficient of determination.
struct LineFit {
  double slope = 0.0;
  double intercept = 0.0;
  double slope_stderr = 0.0;  // NaN with fewer than 3 points
  double intercept_stderr = 0.0;  // NaN with fewer than 3 points
  double r_squared = 0.0;     // 1 when the residuals vanish; NaN when y is constant
  std::size_t points = 0;
};
// Throws std::invalid_argument for unequal lengths, fewer than 2 points, non-finite values
// or all x equal.
LineFit fit_line(const std::vector<double>& x, const std::vector<double>& y);

struct BreakageFitOptions {
  double fit_from_t_star = 0.02;  // the paper's start of the breakage phase
  // "Fully broken": the largest cluster is at most this fraction of N0 (1/N0: one
  // particle, no bond left in the largest cluster). The fit ends at the first sample at
  // or below it (included); later samples only repeat the floor.
  double broken_fraction = 0.0;
  std::size_t min_points = 3;     // fewer: no fit (BreakageFit::valid false, with the reason)
};

struct BreakageFit {
  bool valid = false;
  std::string reason;          // why there is no fit, when !valid
  double k_d = 0.0;            // -slope of ln(N/N0) against t*
  double k_d_stderr = 0.0;
  double intercept = 0.0;      // c
  double r_squared = 0.0;
  double t_star_first = 0.0;   // the window the fit used
  double t_star_last = 0.0;
  std::size_t points = 0;
  bool reached_broken = false; // the window ended at the broken floor, not at the run's end
  bool constant = false;       // N did not change in the window: k_d = 0 exactly, R^2 NaN
};

// fraction: N/N0 at each t_star (increasing times). Samples with N/N0 <= 0 are refused
// (std::invalid_argument): the largest cluster holds at least one particle.
BreakageFit fit_breakage_rate(const std::vector<double>& t_star, const std::vector<double>& fraction,
                              const BreakageFitOptions& options);

// ln k_d = a + b phi over the valid fits with k_d > 0; `slope` is b, exp(intercept) is k_0.
// Throws std::invalid_argument when fewer than 2 such fits remain.
LineFit fit_rate_against_phi(const std::vector<double>& phi, const std::vector<BreakageFit>& fits);

}  // namespace dem::analysis
