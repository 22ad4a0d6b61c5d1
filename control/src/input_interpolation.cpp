#include "overstep/control/input_interpolation.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace overstep::control {

void InputTrajectory::setNodes(double t0, double h, const Eigen::MatrixXd& nodes) {
  if (!std::isfinite(t0) || !std::isfinite(h) || h <= 0.0)
    throw std::invalid_argument("input trajectory: need finite t0 and node spacing h > 0");
  if (nodes.cols() == 0 || nodes.rows() == 0) throw std::invalid_argument("input trajectory: no nodes");
  if (!nodes.allFinite()) throw std::invalid_argument("input trajectory: non-finite node values");
  t0_ = t0;
  h_ = h;
  nodes_ = nodes;
  const Eigen::Index K = nodes.cols();
  slopes_.setZero(nodes.rows(), K);
  if (K >= 2) {
    slopes_.col(0) = (nodes.col(1) - nodes.col(0)) / h;
    slopes_.col(K - 1) = (nodes.col(K - 1) - nodes.col(K - 2)) / h;
    for (Eigen::Index k = 1; k + 1 < K; ++k) slopes_.col(k) = (nodes.col(k + 1) - nodes.col(k - 1)) / (2.0 * h);
    if (K >= 3) {
      // Second-order one-sided end slopes keep quadratics exact at the ends too.
      slopes_.col(0) = (-3.0 * nodes.col(0) + 4.0 * nodes.col(1) - nodes.col(2)) / (2.0 * h);
      slopes_.col(K - 1) = (3.0 * nodes.col(K - 1) - 4.0 * nodes.col(K - 2) + nodes.col(K - 3)) / (2.0 * h);
    }
  }
}

void InputTrajectory::clear() {
  nodes_.resize(0, 0);
  slopes_.resize(0, 0);
}

bool InputTrajectory::evaluate(double t, Eigen::Ref<Eigen::VectorXd> out) const noexcept {
  const Eigen::Index K = nodes_.cols();
  if (K == 0 || out.size() != nodes_.rows()) return false;
  if (K == 1 || t <= t0_) {
    out = nodes_.col(0);
    return true;
  }
  if (t >= endTime()) {
    out = nodes_.col(K - 1);
    return true;
  }
  const double x = (t - t0_) / h_;
  const Eigen::Index k = std::min<Eigen::Index>(static_cast<Eigen::Index>(std::floor(x)), K - 2);
  const double s = x - static_cast<double>(k), s2 = s * s, s3 = s2 * s;
  const double h00 = 2 * s3 - 3 * s2 + 1, h10 = s3 - 2 * s2 + s, h01 = -2 * s3 + 3 * s2, h11 = s3 - s2;
  out.noalias() = h00 * nodes_.col(k) + (h10 * h_) * slopes_.col(k) + h01 * nodes_.col(k + 1) +
                  (h11 * h_) * slopes_.col(k + 1);
  return true;
}

bool InputTrajectory::derivative(double t, Eigen::Ref<Eigen::VectorXd> out) const noexcept {
  const Eigen::Index K = nodes_.cols();
  if (K == 0 || out.size() != nodes_.rows()) return false;
  if (K == 1 || t < t0_ || t > endTime()) {
    out.setZero();
    return true;
  }
  const double x = (t - t0_) / h_;
  const Eigen::Index k = std::min<Eigen::Index>(static_cast<Eigen::Index>(std::floor(x)), K - 2);
  const double s = x - static_cast<double>(k), s2 = s * s;
  const double d00 = 6 * s2 - 6 * s, d10 = 3 * s2 - 4 * s + 1, d01 = -6 * s2 + 6 * s, d11 = 3 * s2 - 2 * s;
  out.noalias() = (d00 / h_) * nodes_.col(k) + d10 * slopes_.col(k) + (d01 / h_) * nodes_.col(k + 1) +
                  d11 * slopes_.col(k + 1);
  return true;
}

}  // namespace overstep::control
