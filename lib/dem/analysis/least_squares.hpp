#pragma once
// Linear least squares y ~ A beta by a column-pivoting Householder QR of the design matrix
// A (Eigen's ColPivHouseholderQR): no normal equations, whose condition number is the
// square of A's. The covariance of the estimate is s^2 (A^T A)^-1 = s^2 (R^T R)^-1 (with
// the pivoting undone), s^2 = RSS / (n - p) the residual variance (Golub & Van Loan,
// "Matrix Computations", 4th ed., sec. 5.3). The fits of the breakage analysis
// (breakage_rate.hpp) are built on it; docs/breakage.md.
#include "dem/eigen.hpp"

namespace dem::analysis {

struct LeastSquaresSolution {
  Eigen::VectorXd coefficients;  // beta, one per column of A
  // s^2 (A^T A)^-1; NaN throughout when n == p (no degree of freedom for s^2).
  Eigen::MatrixXd covariance;
  Eigen::VectorXd residuals;     // y - A beta
  double residual_sum_of_squares = 0.0;
  Eigen::Index degrees_of_freedom = 0;  // n - p
};

// Deterministic: the same A and y give the same bits (A and y are Eigen-owned, aligned
// storage; Eigen's vectorised sums over mapped, unaligned data would not be).
// Throws std::invalid_argument when A and y differ in rows, when A has fewer rows than
// columns or no column, or when A is rank-deficient by the QR's default threshold (a pivot
// below p eps times the largest): the caller scales its columns to comparable size, so that
// this threshold means "linearly dependent", not "small".
LeastSquaresSolution solve_least_squares(const Eigen::MatrixXd& design, const Eigen::VectorXd& y);

}  // namespace dem::analysis
