#include "overstep/daemon/truth_judge.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace overstep::daemon {

TruthJudge::TruthJudge(const runtime::WalkPipeline& p, const sim::Scene& scene)
    : scene_(scene),
      model_(&p.model()),
      foot_(p.walkingConfig().foot),
      data_(p.model()),
      distances_(p.model(), p.collisionModel(), nullptr, 256) {
  scene_.options.max_inflation = 0.01;
  scene_.options.max_slabs = 32;
  scene_.options.mesh_cell = 0.05;
  const planning::PatternTaskMap map = planning::PatternTaskMap::resolve(p.tasks());
  sole_[0] = p.tasks().frameOf(map.left_foot);
  sole_[1] = p.tasks().frameOf(map.right_foot);
  distances_.setSupportLinks(control::supportLinks(p.model(), {sole_[0]}), control::supportLinks(p.model(), {sole_[1]}));
  d_.resize(distances_.capacity());
  g_.resize(distances_.capacity(), p.model().nq());
}

double TruthJudge::distance(const Eigen::VectorXd& q, double t, const std::array<double, 2>& support_z) {
  refresh(t);
  distances_.setSupportHeights(support_z[0], support_z[1]);
  const int n = distances_.evaluate(q, 0.5, d_, g_);
  return n > 0 ? d_.head(n).minCoeff() : std::numeric_limits<double>::infinity();
}

bool TruthJudge::supported(const Eigen::VectorXd& q, planning::Foot foot, double t, double& error) {
  model::forwardKinematics(*model_, data_, q);
  const model::Transform T = model::framePose(*model_, data_, sole_[foot == planning::Foot::Left ? 0 : 1]);
  planning::Foothold f;
  f.foot = foot;
  f.position = T.p;
  f.yaw = std::atan2(T.R(1, 0), T.R(0, 0));
  const sim::Scene now = scene_.at(t);
  std::vector<Eigen::Vector2d> pts = planning::solePolygon(foot_, f);
  pts.push_back(T.p.head<2>());
  error = 0.0;
  for (const auto& p : pts) {
    const double h = now.heightAt(p.x(), p.y());
    error = std::max(error, std::isfinite(h) ? std::abs(h - T.p.z()) : std::numeric_limits<double>::infinity());
  }
  return error <= 0.02;
}

void TruthJudge::refresh(double t) {
  std::vector<char> exists(scene_.objects.size());
  for (std::size_t i = 0; i < exists.size(); ++i) exists[i] = scene_.objects[i].existsAt(t) ? 1 : 0;
  if (world_ && exists == exists_) return;
  exists_ = exists;
  auto w = std::make_unique<model::CollisionWorld>();
  for (const auto& o : runtime::sceneWorld(scene_.at(t), true).control_obstacles) w->setObstacle(o);
  world_ = std::move(w);
  distances_.setWorld(world_.get());
}

JudgedStep& WalkJudge::step(std::uint64_t k) {
  if (steps_.size() <= k) steps_.resize(k + 1);
  return steps_[k];
}

void WalkJudge::sample(const Eigen::VectorXd& q, double t, const std::array<bool, 2>& contact,
                       const std::array<double, 2>& support_z, std::uint64_t steps_begun,
                       std::uint64_t steps_completed, bool with_distance) {
  for (; begun_ < steps_begun; ++begun_) step(begun_).t_begin = t;
  for (; completed_ < steps_completed; ++completed_) {
    // Touch-down: the foot that swung must stand on a true surface (both, if no swing was seen).
    JudgedStep& s = step(completed_);
    s.t_end = t;
    s.landed = true;
    const int first = swinging_ >= 0 ? swinging_ : 0, last = swinging_ >= 0 ? swinging_ : 1;
    s.support_ok = true;
    s.support_error = 0.0;
    for (int f = first; f <= last; ++f) {
      double err = 0.0;
      const planning::Foot foot = f == 0 ? planning::Foot::Left : planning::Foot::Right;
      if (!judge_->supported(q, foot, t, err)) s.support_ok = false;
      s.foot = foot;
      s.support_error = std::max(s.support_error, err);
    }
    if (!s.support_ok) ++unsupported_;
    swinging_ = -1;
  }
  if (!contact[0]) swinging_ = 0;
  else if (!contact[1]) swinging_ = 1;
  current_ = begun_ > completed_ ? static_cast<int>(completed_) : -1;
  if (!with_distance) return;
  last_distance_ = judge_->distance(q, t, support_z);
  min_distance_ = std::min(min_distance_, last_distance_);
  if (last_distance_ <= 0.0) ++collision_samples_;
  if (current_ >= 0) {
    JudgedStep& s = step(static_cast<std::uint64_t>(current_));
    s.truth_min_distance = std::min(s.truth_min_distance, last_distance_);
  }
}

}  // namespace overstep::daemon
