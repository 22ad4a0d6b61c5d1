#include "overstep/sim/physics_hardware.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

#include "overstep/control/contact_estimate.hpp"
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
  return judgePhysics(robot.samples(), robot.totalMass(), robot.soleMin(), robot.soleMax(), lim, footholds);
}

PhysicsVerdict judgePhysics(const std::vector<PhysicsSample>& S, double total_mass, const Eigen::Vector2d& sole_min,
                            const Eigen::Vector2d& sole_max, const PhysicsLimits& lim,
                            const std::vector<PlannedFoothold>& footholds) {
  PhysicsVerdict v;
  const double weight = total_mass * 9.81;
  const double on = lim.load_fraction * weight, off = 0.5 * on;
  if (S.empty()) {
    v.message = "no physics samples";
    return v;
  }
  v.max_landing_error = footholds.empty() ? NAN : 0.0;
  // The F/T contact state (see PhysicsLimits; control::ContactSwitch, the stabiliser's too): `contact` is lost once the force has stayed below the
  // lower threshold since `pending`.
  const control::ContactSwitchConfig switch_config{on, off, lim.contact_debounce};
  std::array<control::ContactSwitch, 2> contact{control::ContactSwitch(switch_config), control::ContactSwitch(switch_config)};
  for (std::size_t i = 0; i < 2; ++i) contact[i].start(S.front().sensor_force[i]);
  std::array<Eigen::Vector2d, 2> anchor{S.front().sole[0].head<2>(), S.front().sole[1].head<2>()};
  std::array<double, 2> anchor_yaw{S.front().sole_yaw[0], S.front().sole_yaw[1]};
  std::vector<double> cop_err;
  cop_err.reserve(S.size());
  std::vector<model::Vec2> pts, solver_pts;
  // The footprint of foot i (yaw only: a loaded sole lies flat).
  auto footprint = [&](const PhysicsSample& s, std::size_t i, std::vector<model::Vec2>& out) {
    const Eigen::Rotation2Dd R(s.sole_yaw[i]);
    const Eigen::Vector2d& lo = sole_min;
    const Eigen::Vector2d& hi = sole_max;
    for (const Eigen::Vector2d& c : {lo, Eigen::Vector2d(hi.x(), lo.y()), hi, Eigen::Vector2d(lo.x(), hi.y())})
      out.push_back(s.sole[i].head<2>() + R * c);
  };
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
    solver_pts.clear();
    double fz = 0.0;
    Eigen::Vector2d cop_sum = Eigen::Vector2d::Zero();
    for (int f = 0; f < 2; ++f) {
      const std::size_t i = static_cast<std::size_t>(f);
      v.max_force_ratio = std::max(v.max_force_ratio, s.normal_force[i] / weight);
      const double F = s.sensor_force[i];
      // A touch-down counts at once; a lift-off once it has lasted contact_debounce.
      if (contact[i].update(s.t, F) == control::ContactSwitch::Event::TouchDown) {
        if ((s.sole[i].head<2>() - anchor[i]).norm() < lim.new_foothold_distance &&
            std::abs(std::remainder(s.sole_yaw[i] - anchor_yaw[i], 2 * M_PI)) < lim.new_foothold_yaw) {
          // In contact again where it stood (a bounce, or a heel put down again): the same
          // foothold, whose slip is still measured from where it was first loaded.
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
      if (s.normal_force[i] > off) footprint(s, i, solver_pts);  // the contact solver's own support
      if (contact[i].contact()) {
        v.max_slip = std::max(v.max_slip, (s.sole[i].head<2>() - anchor[i]).norm());
        footprint(s, i, pts);
        // The measured CoP of the feet in contact (a foot's sensor CoP weighted by its force).
        if (F > 0.0) {
          fz += F;
          cop_sum += F * s.sensor_cop[i];
        }
      }
    }
    if (pts.size() >= 4 && fz > 0.0) {
      const std::vector<model::Vec2> hull = model::convexHull2D(pts);
      const Eigen::Vector2d cop = cop_sum / fz;
      const double m = model::polygonMargin(hull, cop);
      v.min_cop_margin = std::min(v.min_cop_margin, m);
      if (m < -lim.cop_tolerance) ++v.cop_outside;
      cop_err.push_back((cop - s.cop).norm());
    }
    if (solver_pts.size() >= 4)
      v.min_solver_cop_margin = std::min(v.min_solver_cop_margin, model::polygonMargin(model::convexHull2D(solver_pts), s.cop));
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
