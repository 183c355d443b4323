// The breakage-rate fits (dem/analysis/breakage_rate.hpp) against values worked by hand
// and exact exponentials.
#include <doctest/doctest.h>

#include <cmath>
#include <stdexcept>
#include <vector>

#include "dem/analysis/breakage_rate.hpp"

using dem::analysis::BreakageFit;
using dem::analysis::BreakageFitOptions;
using dem::analysis::fit_breakage_rate;
using dem::analysis::fit_line;
using dem::analysis::fit_rate_against_phi;

TEST_CASE("fit_line: an exact line and a hand-worked example") {
  std::vector<double> x, y;
  for (int i = 0; i < 10; ++i) {
    x.push_back(100.0 + 0.1 * i);  // far from 0: the centred sums must not cancel
    y.push_back(3.0 - 2.0 * x.back());
  }
  const auto exact = fit_line(x, y);
  // Round-off only: a few ulps of |y| ~ 200 spread over a span of 0.9 in x.
  CHECK(exact.slope == doctest::Approx(-2.0).epsilon(1e-12));
  CHECK(exact.intercept == doctest::Approx(3.0).epsilon(1e-9));
  CHECK(exact.r_squared == doctest::Approx(1.0).epsilon(1e-12));
  CHECK(exact.slope_stderr < 1e-10);

  // x = 0 1 2 3, y = 0 1 1 2: mean (1.5, 1), Sxx = 5, Sxy = 3, slope 0.6, intercept 0.1,
  // residuals -0.1 0.3 -0.3 0.1, SS_res = 0.2, stderr = sqrt(0.2 / 2 / 5), Syy = 2, R^2 = 0.9.
  const auto hand = fit_line({0, 1, 2, 3}, {0, 1, 1, 2});
  CHECK(hand.slope == doctest::Approx(0.6).epsilon(1e-14));
  CHECK(hand.intercept == doctest::Approx(0.1).epsilon(1e-13));
  CHECK(hand.slope_stderr == doctest::Approx(std::sqrt(0.02)).epsilon(1e-14));
  CHECK(hand.r_squared == doctest::Approx(0.9).epsilon(1e-14));
  CHECK(hand.points == 4);

  CHECK(std::isnan(fit_line({0, 1}, {1, 2}).slope_stderr));  // no degree of freedom left
  CHECK_THROWS_AS(fit_line({1, 1, 1}, {0, 1, 2}), std::invalid_argument);
  CHECK_THROWS_AS(fit_line({0, 1}, {0}), std::invalid_argument);
  CHECK_THROWS_AS(fit_line({0, NAN}, {0, 1}), std::invalid_argument);
}

TEST_CASE("fit_breakage_rate recovers k_d of an exponential and keeps to its window") {
  const double n0 = 33.0, k_d = 25.0;
  BreakageFitOptions options;
  options.broken_fraction = 1.0 / n0;
  std::vector<double> t, fraction;
  for (int k = 0; k <= 100; ++k) {
    t.push_back(0.002 * k);
    // Before the window: the collapse of the bed (values a fit must not see); inside it
    // 0.9 exp(-k_d t*); after the first sample at or below 1/N0 the floor, which would
    // flatten the slope if it were used.
    const double model = 0.9 * std::exp(-k_d * t.back());
    fraction.push_back(t.back() < 0.02 ? 0.5 + 0.5 * (k % 2) : std::max(model, 0.8 / n0));
  }
  const BreakageFit fit = fit_breakage_rate(t, fraction, options);
  REQUIRE(fit.valid);
  // Exact data: round-off of log() only.
  CHECK(fit.k_d == doctest::Approx(k_d).epsilon(1e-12));
  CHECK(std::exp(fit.intercept) == doctest::Approx(0.9).epsilon(1e-12));
  CHECK(fit.t_star_first == doctest::Approx(0.02));
  // 0.9 exp(-25 t*) <= 1/33 first at t* >= ln(29.7)/25 = 0.13565: the sample at 0.136.
  CHECK(fit.t_star_last == doctest::Approx(0.136));
  CHECK(fit.reached_broken);
  CHECK(fit.points == 59);  // 0.020, 0.022, ..., 0.136
  CHECK(fit.r_squared == doctest::Approx(1.0).epsilon(1e-12));

  // A run that ends before the floor: the window runs to the last sample.
  const std::vector<double> t_short(t.begin(), t.begin() + 31), f_short(fraction.begin(), fraction.begin() + 31);
  const BreakageFit open = fit_breakage_rate(t_short, f_short, options);
  REQUIRE(open.valid);
  CHECK_FALSE(open.reached_broken);
  CHECK(open.t_star_last == doctest::Approx(0.06));
  CHECK(open.k_d == doctest::Approx(k_d).epsilon(1e-12));
}

TEST_CASE("fit_breakage_rate: a cluster that does not change has k_d = 0 exactly") {
  // 8/33 throughout: a mean of ln(8/33) could leave a slope of round-off size.
  const BreakageFit flat = fit_breakage_rate({0.0, 0.02, 0.03, 0.04, 0.05}, std::vector<double>(5, 8.0 / 33.0), {});
  REQUIRE(flat.valid);
  CHECK(flat.constant);
  CHECK(flat.k_d == 0.0);
  CHECK(flat.k_d_stderr == 0.0);
  CHECK(flat.points == 4);
  CHECK(std::isnan(flat.r_squared));
}

TEST_CASE("fit_breakage_rate: too few samples give no fit, bad samples are refused") {
  BreakageFitOptions options;
  const BreakageFit none = fit_breakage_rate({0.0, 0.01}, {1.0, 0.5}, options);
  CHECK_FALSE(none.valid);
  CHECK(none.reason == "no sample after the start of the fit window");
  const BreakageFit few = fit_breakage_rate({0.0, 0.02, 0.03}, {1.0, 0.5, 0.4}, options);
  CHECK_FALSE(few.valid);
  CHECK(few.reason == "only 2 samples in the fit window");
  CHECK_THROWS_AS(fit_breakage_rate({0.0, 0.02}, {1.0, 0.0}, options), std::invalid_argument);
  CHECK_THROWS_AS(fit_breakage_rate({0.03, 0.02}, {1.0, 0.5}, options), std::invalid_argument);
  CHECK_THROWS_AS(fit_breakage_rate({0.0}, {1.0, 0.5}, options), std::invalid_argument);
}

TEST_CASE("fit_rate_against_phi: ln k_d = a + b phi over the usable fits") {
  std::vector<double> phi;
  std::vector<BreakageFit> fits;
  for (double p : {5.0, 10.0, 17.0, 25.0}) {
    BreakageFit f;
    f.valid = true;
    f.k_d = 0.5 * std::exp(0.08 * p);
    phi.push_back(p);
    fits.push_back(f);
  }
  // An invalid fit and a non-positive rate (a cluster that grew) have no logarithm: skipped.
  phi.push_back(1.0);
  fits.push_back(BreakageFit{});
  phi.push_back(2.0);
  fits.push_back(fits.front());
  fits.back().k_d = -1.0;
  const auto line = fit_rate_against_phi(phi, fits);
  CHECK(line.points == 4);
  CHECK(line.slope == doctest::Approx(0.08).epsilon(1e-12));
  CHECK(std::exp(line.intercept) == doctest::Approx(0.5).epsilon(1e-12));
  CHECK_THROWS_AS(fit_rate_against_phi({1.0, 2.0}, {fits[4], fits[5]}), std::invalid_argument);
}
