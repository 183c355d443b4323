// Linear least squares by QR (dem/analysis/least_squares.hpp).
#include "dem/analysis/least_squares.hpp"  // first: it includes dem/eigen.hpp

#include <limits>
#include <stdexcept>
#include <string>

namespace dem::analysis {

LeastSquaresSolution solve_least_squares(const Eigen::MatrixXd& design, const Eigen::VectorXd& y) {
  const Eigen::Index n = design.rows(), p = design.cols();
  if (y.size() != n)
    throw std::invalid_argument("solve_least_squares: the design matrix has " + std::to_string(n) +
                                " rows and y " + std::to_string(y.size()) + " values");
  if (p == 0 || n < p)
    throw std::invalid_argument("solve_least_squares: " + std::to_string(n) + " observations for " +
                                std::to_string(p) + " parameters");
  const Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(design);
  if (qr.rank() < p) throw std::invalid_argument("solve_least_squares: the design matrix is rank-deficient");

  LeastSquaresSolution s;
  s.coefficients = qr.solve(y);
  s.residuals = y - design * s.coefficients;
  s.residual_sum_of_squares = s.residuals.squaredNorm();
  s.degrees_of_freedom = n - p;
  if (s.degrees_of_freedom == 0) {
    s.covariance = Eigen::MatrixXd::Constant(p, p, std::numeric_limits<double>::quiet_NaN());
    return s;
  }
  // A P = Q R, so (A^T A)^-1 = P (R^T R)^-1 P^T = P R^-1 R^-T P^T.
  const auto r = qr.matrixR().topLeftCorner(p, p).triangularView<Eigen::Upper>();
  const Eigen::MatrixXd r_inverse = r.solve(Eigen::MatrixXd::Identity(p, p));
  const Eigen::MatrixXd pivoted = r_inverse * r_inverse.transpose();
  const auto& permutation = qr.colsPermutation();
  const double residual_variance = s.residual_sum_of_squares / static_cast<double>(s.degrees_of_freedom);
  s.covariance = residual_variance * (permutation * pivoted * permutation.transpose());
  return s;
}

}  // namespace dem::analysis
