#include "overstep/planning/predictive_model.hpp"

#include <stdexcept>

namespace overstep::planning {

DifferentialData::DifferentialData(int nq, int nu, int np, int nterms)
    : f(Eigen::VectorXd::Zero(nq)),
      u_applied(Eigen::VectorXd::Zero(nu)),
      terms(Eigen::VectorXd::Zero(nterms)),
      Fq(Eigen::MatrixXd::Zero(nq, nq)),
      Fu(Eigen::MatrixXd::Zero(nq, nu)),
      Fp(Eigen::MatrixXd::Zero(nq, np)),
      Lq(Eigen::VectorXd::Zero(nq)),
      Lu(Eigen::VectorXd::Zero(nu)),
      Lp(Eigen::VectorXd::Zero(np)) {}

std::unique_ptr<DifferentialData> DifferentialModel::createData() const {
  return std::make_unique<DifferentialData>(nq_, nu_, np_, static_cast<int>(termNames().size()));
}

void DifferentialModel::calcAdjoint(DifferentialData& d, double t, const CVecRef& q, const CVecRef& u,
                                    const CVecRef& p, const CVecRef& lambda, VecRef lq, VecRef lu, VecRef lp) {
  calcDiff(d, t, q, u, p);
  lq = d.Lq;
  lq.noalias() += d.Fq.transpose() * lambda;
  lu = d.Lu;
  lu.noalias() += d.Fu.transpose() * lambda;
  lp = d.Lp;
  lp.noalias() += d.Fp.transpose() * lambda;
}

void ParameterBounds::project(VecRef p) const {
  if (lower.size() != 0) {
    if (lower.size() != p.size()) throw std::invalid_argument("ParameterBounds: lower has the wrong size");
    p = p.cwiseMax(lower);
  }
  if (upper.size() != 0) {
    if (upper.size() != p.size()) throw std::invalid_argument("ParameterBounds: upper has the wrong size");
    p = p.cwiseMin(upper);
  }
}

}  // namespace overstep::planning
