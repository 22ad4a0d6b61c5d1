#include "overstep/control/stabilizer.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "overstep/model/binder.hpp"

namespace overstep::control {

void describe(model::Binder& b, StabilizerConfig& c) {
  b.boolean("enabled", c.enabled)
      .describe("Walking stabilisation (paper Fig. 8): the ankle F/T sensors and the IMU modify the foot\n"
                "trajectories before the IK. Off: the estimate (CoP, inclination) is still made.");
  b.number("contact_threshold", c.contact_threshold).range(0, 1e4).inUnit("N").describe("A foot with more normal force is loaded.");
  b.number("foot_torque_gain", c.foot_torque_gain)
      .range(0, 1)
      .inUnit("rad/(N m s)")
      .describe("k_τ: the foot's orientation yields to the sole torque error (CoP control).");
  b.number("foot_torque_relax", c.foot_torque_relax).range(0, 1000).inUnit("1/s").describe("Relaxation of the foot angle offset.");
  b.number("max_foot_angle", c.max_foot_angle).range(0, 0.5).inUnit("rad").describe("Bound of the foot angle offset.");
  b.number("force_gain", c.force_gain)
      .range(0, 1)
      .inUnit("m/(N s)")
      .describe("k_f: the feet move apart vertically with the normal-force error (force distribution,\n"
                "touch-down compliance).");
  b.number("force_relax", c.force_relax).range(0, 1000).inUnit("1/s").describe("Relaxation of the height offset.");
  b.number("max_height_offset", c.max_height_offset).range(0, 0.1).inUnit("m").describe("Bound of the height offset.");
  b.number("inclination_gain", c.inclination_gain)
      .range(0, 1e5)
      .inUnit("N m/rad")
      .describe("K_φ: desired torque about the feet per radian of upper-body inclination error.");
  b.number("inclination_damping", c.inclination_damping)
      .range(0, 1e4)
      .inUnit("N m s/rad")
      .describe("D_φ: the same per rad/s of inclination rate.");
  b.number("cop_margin", c.cop_margin).range(0, 0.1).inUnit("m").describe("The desired foot CoP stays this far inside the sole.");
  b.string("left_foot_task", c.left_foot_task).describe("Task of the left sole (a frame_pose task).");
  b.string("right_foot_task", c.right_foot_task).describe("Task of the right sole (a frame_pose task).");
  b.string("torso_task", c.torso_task).describe("Orientation task of the upper body the IMU is mounted on.");
}

namespace {

Eigen::Matrix3d rotXY(const Eigen::Vector2d& a) {
  return (Eigen::AngleAxisd(a.x(), Eigen::Vector3d::UnitX()) * Eigen::AngleAxisd(a.y(), Eigen::Vector3d::UnitY()))
      .toRotationMatrix();
}

}  // namespace

Stabilizer::Stabilizer(const model::Model& model, const model::TaskSpace& tasks, const StabilizerConfig& config)
    : cfg_(config) {
  const std::string names[2] = {cfg_.left_foot_task, cfg_.right_foot_task};
  for (int f = 0; f < 2; ++f) {
    const int i = tasks.findTask(names[f]);
    if (i < 0) throw std::invalid_argument("stabilizer: no task '" + names[f] + "'");
    if (tasks.spec(i).kind != model::TaskSpec::Kind::FramePose)
      throw std::invalid_argument("stabilizer: task '" + names[f] + "' is not a frame_pose task");
    task_[static_cast<std::size_t>(f)] = i;
    const model::Frame& fr = model.frame(tasks.frameOf(i));
    sole_in_sensor_[static_cast<std::size_t>(f)] = fr.placement;  // the sensor sits at the link origin
  }
  torso_task_ = tasks.findTask(cfg_.torso_task);
  if (torso_task_ < 0) throw std::invalid_argument("stabilizer: no task '" + cfg_.torso_task + "'");
  const auto k = tasks.spec(torso_task_).kind;
  if (k != model::TaskSpec::Kind::FrameOrientation && k != model::TaskSpec::Kind::FramePose)
    throw std::invalid_argument("stabilizer: task '" + cfg_.torso_task + "' has no orientation");
  weight_ = model.totalMass() * model.gravity().norm();
  if (!(cfg_.sole_front > 0 && cfg_.sole_back > 0 && cfg_.sole_half_width > 0))
    throw std::invalid_argument("stabilizer: the sole rectangle must have positive extents");
}

void Stabilizer::reset() noexcept {
  angle_ = {Eigen::Vector2d::Zero(), Eigen::Vector2d::Zero()};
  dz_ = 0.0;
  st_ = StabilizerState{};
}

void Stabilizer::apply(const JointState& meas, ControlReference& ref, double dt) noexcept {
  st_.sensors = meas.ft[0].valid && meas.ft[1].valid && meas.imu.valid;
  if (!st_.sensors || !(dt > 0.0)) {
    // No sensors: relax what was applied, so the reference returns to the ideal one.
    const double a = std::exp(-cfg_.foot_torque_relax * std::max(dt, 0.0));
    for (auto& v : angle_) v *= a;
    dz_ *= std::exp(-cfg_.force_relax * std::max(dt, 0.0));
  }
  // --- estimation --------------------------------------------------------------------------
  std::array<Eigen::Vector3d, 2> torque_sole{Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero()};
  double fz_sum = 0.0;
  Eigen::Vector2d cop_sum = Eigen::Vector2d::Zero();
  for (int f = 0; f < 2 && st_.sensors; ++f) {
    const std::size_t i = static_cast<std::size_t>(f);
    const model::Transform& S = sole_in_sensor_[i];
    const Eigen::Vector3d F = S.R.transpose() * meas.ft[i].force;
    // Torque about the sole origin (sensor at the link origin): τ_sole = τ − p_sole × F.
    const Eigen::Vector3d T = S.R.transpose() * (meas.ft[i].torque - S.p.cross(meas.ft[i].force));
    torque_sole[i] = T;
    st_.normal_force[i] = F.z();
    st_.loaded[i] = F.z() > cfg_.contact_threshold;
    const model::TaskPoint& w = ref.w[static_cast<std::size_t>(task_[i])];
    if (st_.loaded[i]) {
      st_.cop_sole[i] = Eigen::Vector2d(-T.y() / F.z(), T.x() / F.z());
      st_.cop_world[i] = (w.position + w.rotation * Eigen::Vector3d(st_.cop_sole[i].x(), st_.cop_sole[i].y(), 0.0)).head<2>();
      fz_sum += F.z();
      cop_sum += F.z() * st_.cop_world[i];
    } else {
      st_.cop_sole[i].setZero();
      st_.cop_world[i] = w.position.head<2>();
    }
  }
  if (fz_sum > 0.0) st_.cop = cop_sum / fz_sum;
  Eigen::Vector2d incl_rate = Eigen::Vector2d::Zero();
  if (st_.sensors) {
    const Eigen::Matrix3d R = meas.imu.orientation.toRotationMatrix();
    const Eigen::Matrix3d Re = R * ref.w[static_cast<std::size_t>(torso_task_)].rotation.transpose();
    const Eigen::Vector3d z = Re.col(2);
    st_.inclination = Eigen::Vector2d(std::atan2(-z.y(), z.z()), std::atan2(z.x(), z.z()));
    incl_rate = (R * meas.imu.angular_velocity).head<2>();
  }
  st_.cop_ref = ref.has_cop ? ref.cop : st_.cop;
  if (!cfg_.enabled || !st_.sensors) {
    st_.foot_angle = angle_;
    st_.height_offset = dz_;
  } else {
    // --- 1. force distribution ---------------------------------------------------------------
    const Eigen::Vector2d pl = ref.w[static_cast<std::size_t>(task_[0])].position.head<2>();
    const Eigen::Vector2d pr = ref.w[static_cast<std::size_t>(task_[1])].position.head<2>();
    double lambda = 0.5;  // share of the left foot
    if (ref.contact[0] && !ref.contact[1]) lambda = 1.0;
    else if (!ref.contact[0] && ref.contact[1]) lambda = 0.0;
    else if (ref.has_cop) {
      const Eigen::Vector2d d = pl - pr;
      const double dd = d.squaredNorm();
      if (dd > 1e-8) lambda = std::clamp((ref.cop - pr).dot(d) / dd, 0.0, 1.0);
    }
    st_.desired_force = {lambda * weight_, (1.0 - lambda) * weight_};
    // --- 2. inclination control: desired torque about the feet (world x, y) ---------------------
    const Eigen::Vector2d dtau = -cfg_.inclination_gain * st_.inclination - cfg_.inclination_damping * incl_rate;
    // --- 3. foot torque control ---------------------------------------------------------------
    for (int f = 0; f < 2; ++f) {
      const std::size_t i = static_cast<std::size_t>(f);
      const model::TaskPoint& w = ref.w[static_cast<std::size_t>(task_[i])];
      if (!st_.loaded[i]) {
        angle_[i] *= std::exp(-cfg_.foot_torque_relax * dt);
        continue;
      }
      const Eigen::Vector3d c_ref = w.rotation.transpose() *
                                    Eigen::Vector3d(st_.cop_ref.x() - w.position.x(), st_.cop_ref.y() - w.position.y(), 0.0);
      const double m = cfg_.cop_margin;
      const double px = std::clamp(c_ref.x(), -cfg_.sole_back + m, cfg_.sole_front - m);
      const double py = std::clamp(c_ref.y(), -cfg_.sole_half_width + m, cfg_.sole_half_width - m);
      const double fz = st_.normal_force[i];
      const double share = weight_ > 0.0 ? st_.desired_force[i] / weight_ : 0.5;
      const Eigen::Vector3d dtau_sole = w.rotation.transpose() * Eigen::Vector3d(dtau.x(), dtau.y(), 0.0) * share;
      const Eigen::Vector2d tau_d(py * fz + dtau_sole.x(), -px * fz + dtau_sole.y());
      const Eigen::Vector2d err = torque_sole[i].head<2>() - tau_d;
      const Eigen::Vector2d rate = cfg_.foot_torque_gain * err - cfg_.foot_torque_relax * angle_[i];
      angle_[i] = (angle_[i] + rate * dt).cwiseMax(-cfg_.max_foot_angle).cwiseMin(cfg_.max_foot_angle);
    }
    // --- 4. height-difference control -----------------------------------------------------------
    const bool double_support = ref.contact[0] && ref.contact[1];
    const bool early = (!ref.contact[0] && st_.loaded[0]) || (!ref.contact[1] && st_.loaded[1]);
    if (double_support || early) {
      const double e = (st_.normal_force[0] - st_.normal_force[1]) - (st_.desired_force[0] - st_.desired_force[1]);
      dz_ += (cfg_.force_gain * e - cfg_.force_relax * dz_) * dt;
    } else {
      dz_ *= std::exp(-cfg_.force_relax * dt);
    }
    dz_ = std::clamp(dz_, -cfg_.max_height_offset, cfg_.max_height_offset);
    st_.foot_angle = angle_;
    st_.height_offset = dz_;
  }
  // --- apply the offsets to the foot tasks (also while relaxing without sensors) ----------------
  for (int f = 0; f < 2; ++f) {
    const std::size_t i = static_cast<std::size_t>(f);
    model::TaskPoint& w = ref.w[static_cast<std::size_t>(task_[i])];
    if (angle_[i].squaredNorm() > 0.0) w.rotation = w.rotation * rotXY(angle_[i]);
    w.position.z() += (f == 0 ? 0.5 : -0.5) * dz_;
  }
}

}  // namespace overstep::control
