#include "overstep/sim/physics_hardware.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

#include "overstep/model/geometry.hpp"
#include "overstep/model/polygon.hpp"

namespace overstep::sim {

const std::vector<std::string>& hardwareBackends() {
  static const std::vector<std::string> names = [] {
    std::vector<std::string> n = control::hardwareBackends();
    n.push_back("mujoco");
    return n;
  }();
  return names;
}

std::unique_ptr<control::HardwareComponent> makeHardware(const control::HardwareConfig& config,
                                                         std::vector<control::JointSpec> joints,
                                                         const Eigen::VectorXd& q_full, const PhysicsContext& physics) {
  if (config.backend == "mujoco") {
    if (physics.model == nullptr || physics.collision == nullptr || physics.scene == nullptr)
      throw std::invalid_argument("hardware backend 'mujoco' needs the robot, its collision model and a scene");
    return std::make_unique<MujocoRobot>(*physics.model, *physics.collision, *physics.scene, std::move(joints), q_full,
                                         physics.params);
  }
  const int na = static_cast<int>(joints.size());
  if (q_full.size() < na) throw std::invalid_argument("hardware: initial state shorter than the joint list");
  try {
    return control::makeHardware(config, std::move(joints), q_full.tail(na));
  } catch (const std::invalid_argument&) {
    bool known = false;
    for (const auto& n : control::hardwareBackends()) known = known || n == config.backend;
    if (known) throw;
    throw std::invalid_argument("hardware backend '" + config.backend + "' is not one of sim, udp, mujoco");
  }
}

PhysicsVerdict judgePhysics(const MujocoRobot& robot, const PhysicsLimits& lim,
                            const std::vector<PlannedFoothold>& footholds) {
  PhysicsVerdict v;
  const auto& S = robot.samples();
  const double weight = robot.totalMass() * 9.81;
  const double load = lim.load_fraction * weight;
  if (S.empty()) {
    v.message = "no physics samples";
    return v;
  }
  v.max_landing_error = footholds.empty() ? NAN : 0.0;
  std::array<bool, 2> loaded{S.front().normal_force[0] > load, S.front().normal_force[1] > load};
  std::array<Eigen::Vector2d, 2> anchor{S.front().sole[0].head<2>(), S.front().sole[1].head<2>()};
  std::array<double, 2> anchor_yaw{S.front().sole_yaw[0], S.front().sole_yaw[1]};
  std::vector<double> cop_err;
  cop_err.reserve(S.size());
  std::vector<model::Vec2> pts;
  for (const PhysicsSample& s : S) {
    v.duration = s.t;
    const double h = s.base.z() - std::min(s.sole[0].z(), s.sole[1].z());
    v.min_base_height = std::min(v.min_base_height, h);
    v.max_inclination = std::max(v.max_inclination, s.inclination);
    if (!v.fell && (h < lim.min_base_height || s.inclination > lim.max_inclination ||
                    s.other_contact_force > lim.max_other_contact)) {
      v.fell = true;
      v.fall_time = s.t;
      break;
    }
    pts.clear();
    for (int f = 0; f < 2; ++f) {
      const std::size_t i = static_cast<std::size_t>(f);
      v.max_force_ratio = std::max(v.max_force_ratio, s.normal_force[i] / weight);
      // Hysteresis: loaded above load_fraction of the weight, unloaded below half of it.
      const bool now = loaded[i] ? s.normal_force[i] > 0.5 * load : s.normal_force[i] > load;
      if (now && !loaded[i]) {
        if ((s.sole[i].head<2>() - anchor[i]).norm() < lim.new_foothold_distance &&
            std::abs(std::remainder(s.sole_yaw[i] - anchor_yaw[i], 2 * M_PI)) < lim.new_foothold_yaw) {
          // Loaded again where it stood (a bounce, or a heel put down again): the same foothold,
          // whose slip is still measured from where it was first loaded.
          ++v.recontacts;
        } else {  // touch-down on a new foothold
          anchor[i] = s.sole[i].head<2>();
          anchor_yaw[i] = s.sole_yaw[i];
          ++v.touchdowns;
          if (!footholds.empty()) {
            double best = INFINITY;
            for (const PlannedFoothold& p : footholds)
              if (p.foot == f) best = std::min(best, (p.xy - anchor[i]).norm());
            if (std::isfinite(best)) v.max_landing_error = std::max(v.max_landing_error, best);
          }
        }
      }
      loaded[i] = now;
      if (now) {
        v.max_slip = std::max(v.max_slip, (s.sole[i].head<2>() - anchor[i]).norm());
        // The sole's footprint at its pose (yaw only: a loaded sole lies flat).
        const Eigen::Rotation2Dd R(s.sole_yaw[i]);
        const Eigen::Vector2d lo = robot.soleMin(), hi = robot.soleMax();
        for (const Eigen::Vector2d& c : {lo, Eigen::Vector2d(hi.x(), lo.y()), hi, Eigen::Vector2d(lo.x(), hi.y())})
          pts.push_back(s.sole[i].head<2>() + R * c);
      }
    }
    if (pts.size() >= 4) {
      const double m = model::polygonMargin(model::convexHull2D(pts), s.sensor_total_cop);
      v.min_cop_margin = std::min(v.min_cop_margin, m);
      if (m < -lim.cop_tolerance) ++v.cop_outside;
      cop_err.push_back((s.sensor_total_cop - s.cop).norm());
    }
  }
  if (!cop_err.empty()) {
    std::nth_element(cop_err.begin(), cop_err.begin() + static_cast<std::ptrdiff_t>(cop_err.size() / 2), cop_err.end());
    v.cop_error_median = cop_err[cop_err.size() / 2];
  }
  std::ostringstream msg;
  msg.precision(3);
  if (v.fell) {
    msg << "fell at " << v.fall_time << " s (base " << v.min_base_height << " m above the lower sole, inclination "
        << v.max_inclination << " rad)";
  } else if (v.max_slip > lim.max_slip) {
    msg << "a foot slipped " << v.max_slip * 1000 << " mm";
  } else if (!footholds.empty() && v.max_landing_error > lim.max_landing_error) {
    msg << "a foot landed " << v.max_landing_error * 1000 << " mm off its foothold";
  } else if (v.cop_outside > 0) {
    msg << "the measured CoP left the support polygon by " << -v.min_cop_margin * 1000 << " mm (" << v.cop_outside
        << " samples)";
  } else if (v.max_force_ratio > lim.max_force_ratio) {
    msg << "contact force " << v.max_force_ratio << " x body weight";
  } else {
    v.ok = true;
    msg << "stood and walked in physics";
  }
  v.message = msg.str();
  return v;
}

}  // namespace overstep::sim
