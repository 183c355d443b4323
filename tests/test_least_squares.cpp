// The least-squares solver (dem/analysis/least_squares.hpp) and the line fit built on it
// (fit_line, dem/analysis/breakage_rate.hpp) against exact data and closed forms.
#include "dem/eigen.hpp"  // first: see there
#include <doctest/doctest.h>

#include <cmath>
#include <stdexcept>
#include <vector>

#include "dem/analysis/breakage_rate.hpp"
#include "dem/analysis/least_squares.hpp"

using dem::analysis::fit_line;
using dem::analysis::solve_least_squares;

namespace {

// The closed form of the straight-line fit by centred sums (Sxx, Sxy, Syy), as fit_line
// computed it before it was built on the QR: the reference the QR must agree with.
struct ClosedFormLine {
  double slope, intercept, slope_stderr, intercept_stderr, r_squared;
};
ClosedFormLine closed_form_line(const std::vector<double>& x, const std::vector<double>& y) {
  const double n = static_cast<double>(x.size());
  double mean_x = 0.0, mean_y = 0.0;
  for (std::size_t i = 0; i < x.size(); ++i) {
    mean_x += x[i];
    mean_y += y[i];
  }
  mean_x /= n;
  mean_y /= n;
  double sxx = 0.0, sxy = 0.0, syy = 0.0;
  for (std::size_t i = 0; i < x.size(); ++i) {
    sxx += (x[i] - mean_x) * (x[i] - mean_x);
    sxy += (x[i] - mean_x) * (y[i] - mean_y);
    syy += (y[i] - mean_y) * (y[i] - mean_y);
  }
  ClosedFormLine c;
  c.slope = sxy / sxx;
  c.intercept = mean_y - c.slope * mean_x;
  double ss_res = 0.0;
  for (std::size_t i = 0; i < x.size(); ++i) {
    const double r = y[i] - (c.intercept + c.slope * x[i]);
    ss_res += r * r;
  }
  const double s2 = ss_res / (n - 2.0);
  c.slope_stderr = std::sqrt(s2 / sxx);
  c.intercept_stderr = std::sqrt(s2 * (1.0 / n + mean_x * mean_x / sxx));
  c.r_squared = 1.0 - ss_res / syy;
  return c;
}

}  // namespace

TEST_CASE("solve_least_squares recovers the parameters of exact synthetic data") {
  // y = 2 - 3 x + 0.5 x^2 at x = 0 .. 9: integers and halves, every value exact in binary.
  Eigen::MatrixXd a(10, 3);
  Eigen::VectorXd y(10);
  for (int i = 0; i < 10; ++i) {
    const double x = i;
    a.row(i) << 1.0, x, x * x;
    y(i) = 2.0 - 3.0 * x + 0.5 * x * x;
  }
  const auto s = solve_least_squares(a, y);
  // The Vandermonde design's condition number is about 5e2 (columns up to 81); a backward-
  // stable QR then errs by at most about kappa n eps ~ 1e-12 relative.
  CHECK(s.coefficients(0) == doctest::Approx(2.0).epsilon(1e-12));
  CHECK(s.coefficients(1) == doctest::Approx(-3.0).epsilon(1e-12));
  CHECK(s.coefficients(2) == doctest::Approx(0.5).epsilon(1e-12));
  CHECK(s.degrees_of_freedom == 7);
  // Residuals of exact data: round-off of |y| <= 12, 1e-12 absolute is 100 ulps' room.
  CHECK(s.residuals.cwiseAbs().maxCoeff() < 1e-12);
  CHECK(s.residual_sum_of_squares < 1e-22);
}

TEST_CASE("solve_least_squares: the covariance of a line is the closed form s^2 (A^T A)^-1") {
  // x = 0 1 2 3, y = 0 1 1 2 (test_breakage_rate's hand-worked example): slope 0.6,
  // intercept 0.1, SS_res = 0.2, s^2 = 0.1, Sxx = 5, mean x = 1.5. Closed forms:
  // Var(slope) = s^2 / Sxx = 0.02, Var(intercept) = s^2 (1/n + mean^2 / Sxx) = 0.07,
  // Cov = -s^2 mean / Sxx = -0.03.
  Eigen::MatrixXd a(4, 2);
  a << 1, 0, 1, 1, 1, 2, 1, 3;
  const Eigen::VectorXd y = (Eigen::VectorXd(4) << 0, 1, 1, 2).finished();
  const auto s = solve_least_squares(a, y);
  // Small integers, a design of condition number ~5: a few ulps.
  CHECK(s.coefficients(0) == doctest::Approx(0.1).epsilon(1e-14));
  CHECK(s.coefficients(1) == doctest::Approx(0.6).epsilon(1e-14));
  CHECK(s.residual_sum_of_squares == doctest::Approx(0.2).epsilon(1e-14));
  CHECK(s.covariance(1, 1) == doctest::Approx(0.02).epsilon(1e-14));
  CHECK(s.covariance(0, 0) == doctest::Approx(0.07).epsilon(1e-14));
  CHECK(s.covariance(0, 1) == doctest::Approx(-0.03).epsilon(1e-14));
  CHECK(s.covariance(1, 0) == doctest::Approx(-0.03).epsilon(1e-14));
}

TEST_CASE("solve_least_squares: no degree of freedom, bad shapes, dependent columns") {
  Eigen::MatrixXd square(2, 2);
  square << 1, 0, 1, 1;
  const auto exact = solve_least_squares(square, Eigen::Vector2d(1.0, 3.0));
  CHECK(exact.coefficients(0) == doctest::Approx(1.0).epsilon(1e-15));
  CHECK(exact.coefficients(1) == doctest::Approx(2.0).epsilon(1e-15));
  CHECK(std::isnan(exact.covariance(0, 0)));  // s^2 undefined with n == p
  Eigen::MatrixXd dependent(3, 2);
  dependent << 1, 2, 1, 2, 1, 2;
  CHECK_THROWS_AS(solve_least_squares(dependent, Eigen::Vector3d(1, 2, 3)), std::invalid_argument);
  CHECK_THROWS_AS(solve_least_squares(square, Eigen::Vector3d(1, 2, 3)), std::invalid_argument);
  CHECK_THROWS_AS(solve_least_squares(Eigen::MatrixXd(1, 2), Eigen::VectorXd(1)), std::invalid_argument);
  CHECK_THROWS_AS(solve_least_squares(Eigen::MatrixXd(3, 0), Eigen::VectorXd(3)), std::invalid_argument);
}

TEST_CASE("fit_line by QR agrees with the closed form of centred sums") {
  // Three data sets like the analysis's: ln(N/N0) against t* in [0.02, 0.4] (noisy decay),
  // ln k_d against phi in [5, 30], and x far from 0 (x ~ 1e3, span 2), where uncentred
  // normal equations would lose 6 digits. The noise is a fixed sine, not random.
  struct Data {
    double x0, dx, a, b, noise;
  };
  for (const Data d : {Data{0.02, 0.004, -0.1, -8.0, 0.05}, Data{5.0, 0.25, -3.0, 0.08, 0.1},
                       Data{1000.0, 0.02, 7.0, 1.5, 0.01}}) {
    std::vector<double> x, y;
    for (int i = 0; i < 100; ++i) {
      x.push_back(d.x0 + d.dx * i);
      y.push_back(d.a + d.b * x.back() + d.noise * std::sin(1.7 * i));
    }
    CAPTURE(d.x0);
    const auto qr = fit_line(x, y);
    const auto ref = closed_form_line(x, y);
    // Both are backward stable on the centred problem, whose condition is about
    // |y| / (|slope| |x - mean x|) <= 1e2 here: slopes and R^2 agree to about 1e2 n eps
    // ~ 2e-12. For x ~ 1e3 two figures inherit more: the intercept, the slope's error times
    // |slope mean x / intercept| ~ 2e2 (so 1e-9); the standard errors, made of residuals of
    // 0.01 out of |y| ~ 1.5e3, which lose 5 digits (1e5 eps ~ 2e-11 each, so 1e-9). Measured:
    // at most 5e-15 on the slope, 1.2e-12 on the intercept, 4.6e-13 on the standard errors.
    const bool far = d.x0 > 100.0;
    const double far_tolerance = far ? 1e-9 : 1e-12;
    MESSAGE("x0 = " << d.x0 << ": relative differences QR / closed form: slope " << std::abs(qr.slope / ref.slope - 1.0)
                    << ", intercept " << std::abs(qr.intercept / ref.intercept - 1.0) << ", slope stderr "
                    << std::abs(qr.slope_stderr / ref.slope_stderr - 1.0) << ", intercept stderr "
                    << std::abs(qr.intercept_stderr / ref.intercept_stderr - 1.0) << ", R^2 "
                    << std::abs(qr.r_squared / ref.r_squared - 1.0));
    CHECK(qr.slope == doctest::Approx(ref.slope).epsilon(1e-12));
    CHECK(qr.intercept == doctest::Approx(ref.intercept).epsilon(far_tolerance));
    CHECK(qr.slope_stderr == doctest::Approx(ref.slope_stderr).epsilon(far_tolerance));
    CHECK(qr.intercept_stderr == doctest::Approx(ref.intercept_stderr).epsilon(far_tolerance));
    CHECK(qr.r_squared == doctest::Approx(ref.r_squared).epsilon(1e-12));
  }
}
