#pragma once
// Feed-forward of an optimised nullspace input u_opt(t) (paper §4.3, §4.3.3): the planner's input
// lives on its integration grid (a multiple of the control cycle, 6x in the paper); the 1 kHz loop
// interpolates between the nodes u_k with third-order polynomials — cubic Hermite segments whose
// node slopes are central differences (Catmull-Rom; one-sided at the ends), so u(t) passes every
// node, is C¹, and reproduces polynomials of degree ≤ 2 exactly. Before the first node / after the
// last, u is held constant.
#include <Eigen/Core>

namespace overstep::control {

class InputTrajectory {
 public:
  InputTrajectory() = default;
  /// Nodes at t0 + k h, k = 0 .. K-1, one column per node (nq × K, K ≥ 1). Planning time:
  /// allocates; throws std::invalid_argument on h ≤ 0, K = 0 or non-finite values.
  void setNodes(double t0, double h, const Eigen::MatrixXd& nodes);
  void clear();
  bool empty() const noexcept { return nodes_.cols() == 0; }
  int nq() const noexcept { return static_cast<int>(nodes_.rows()); }
  int nodeCount() const noexcept { return static_cast<int>(nodes_.cols()); }
  double startTime() const noexcept { return t0_; }
  double endTime() const noexcept { return t0_ + h_ * static_cast<double>(nodes_.cols() - 1); }
  double nodeSpacing() const noexcept { return h_; }

  /// u(t) into out (size nq). No allocation. Returns false (out untouched) when empty.
  bool evaluate(double t, Eigen::Ref<Eigen::VectorXd> out) const noexcept;
  /// du/dt at t (for tests / diagnostics).
  bool derivative(double t, Eigen::Ref<Eigen::VectorXd> out) const noexcept;

 private:
  double t0_ = 0.0, h_ = 1.0;
  Eigen::MatrixXd nodes_;
  Eigen::MatrixXd slopes_;  ///< nq × K, per-node slopes (du/dt)
};

}  // namespace overstep::control
