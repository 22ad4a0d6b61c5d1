#pragma once
// The predictive model the optimisers drive, in the style of crocoddyl's action models
// (calc / calcDiff / createData), extended by the trajectory parameters p of the paper:
//
//   state q ∈ R^nq, input u(t) ∈ R^nu, parameters p ∈ R^np, time t
//   q̇ = f(q, u, p, t)                      (eq. 1 / 11 / 14)
//   running cost L(q, u, p, t)             (eq. 6, 28; reads q̇ = f through the velocity terms)
//   terminal cost g(q, p)                  (eq. 7, 10, 13)
//
// DifferentialModel is the continuous-time model; shooting.hpp discretises it with a fixed step
// (explicit Euler) and computes gradients that are exact for that discretisation. Nothing in this
// header or in the optimisers knows about a particular robot: the 5-DoF minimal model and the
// humanoid are both a DifferentialModel (see kinematic_model.hpp).
//
// Threading: a model may own mutable workspace (cost terms, kinematics Data), so calc/calcDiff are
// non-const; use one model instance per thread. Data objects hold results only.
#include <Eigen/Core>

#include <memory>
#include <string>
#include <vector>

namespace overstep::planning {

using VecRef = Eigen::Ref<Eigen::VectorXd>;
using CVecRef = Eigen::Ref<const Eigen::VectorXd>;
using MatRef = Eigen::Ref<Eigen::MatrixXd>;

/// Results of one evaluation of a DifferentialModel at (t, q, u, p). Sizes fixed by createData().
struct DifferentialData {
  DifferentialData(int nq, int nu, int np, int nterms);
  virtual ~DifferentialData() = default;

  // ---- calc ----
  Eigen::VectorXd f;          ///< q̇ = f(q, u, p, t)
  Eigen::VectorXd u_applied;  ///< the input actually applied, as the model reports it (KinematicModel: its nullspace part N·(u + κ u_loc))
  double cost = 0.0;          ///< L(q, u, p, t)
  Eigen::VectorXd terms;      ///< per-term parts of L (weighted), names from termNames()
  // ---- calcDiff (total derivatives, q̇ = f substituted) ----
  Eigen::MatrixXd Fq;  ///< ∂f/∂q  (nq × nq)
  Eigen::MatrixXd Fu;  ///< ∂f/∂u  (nq × nu)
  Eigen::MatrixXd Fp;  ///< ∂f/∂p  (nq × np)
  Eigen::VectorXd Lq;  ///< (dL/dq)ᵀ
  Eigen::VectorXd Lu;  ///< (dL/du)ᵀ
  Eigen::VectorXd Lp;  ///< (dL/dp)ᵀ
};

/// Continuous-time predictive model. Implementations must not allocate in calc / calcDiff.
class DifferentialModel {
 public:
  DifferentialModel(int nq, int nu, int np) : nq_(nq), nu_(nu), np_(np) {}
  virtual ~DifferentialModel() = default;

  int nq() const noexcept { return nq_; }
  int nu() const noexcept { return nu_; }
  int np() const noexcept { return np_; }
  /// Names of the per-term costs in DifferentialData::terms.
  virtual const std::vector<std::string>& termNames() const = 0;

  virtual std::unique_ptr<DifferentialData> createData() const;
  /// f, u_applied, cost, terms.
  virtual void calc(DifferentialData& d, double t, const CVecRef& q, const CVecRef& u,
                    const CVecRef& p) = 0;
  /// calc plus Fq, Fu, Fp, Lq, Lu, Lp.
  virtual void calcDiff(DifferentialData& d, double t, const CVecRef& q, const CVecRef& u,
                        const CVecRef& p) = 0;
  /// The discrete adjoint's step without forming the Jacobians: calc plus the products
  ///   lq = Lq + Fqᵀ λ,   lu = Lu + Fuᵀ λ,   lp = Lp + Fpᵀ λ
  /// (Fq, Fu, Fp, Lq, Lu, Lp may be left unset). The default forms them with calcDiff; a model
  /// overrides it with products (KinematicModel: one adjoint product of the control law, products
  /// with the factor of J Jᵀ and one Hessian-vector product of the cost instead of nq of each).
  virtual void calcAdjoint(DifferentialData& d, double t, const CVecRef& q, const CVecRef& u, const CVecRef& p,
                           const CVecRef& lambda, VecRef lq, VecRef lu, VecRef lp);

 private:
  int nq_, nu_, np_;
};

/// Terminal cost g(q, p). Optional in a problem (absent: g = 0).
class TerminalCost {
 public:
  virtual ~TerminalCost() = default;
  /// Value; writes gq = (∂g/∂q)ᵀ and gp = (∂g/∂p)ᵀ when they are non-null.
  virtual double calc(const CVecRef& q, const CVecRef& p, Eigen::VectorXd* gq,
                      Eigen::VectorXd* gp) = 0;
};

/// Box bounds on p (projection in the optimisers). Defaults: unbounded.
struct ParameterBounds {
  Eigen::VectorXd lower, upper;  ///< empty = unbounded; otherwise np entries (±inf allowed)
  void project(VecRef p) const;
  bool empty() const noexcept { return lower.size() == 0 && upper.size() == 0; }
};

}  // namespace overstep::planning
