#pragma once
// The minimal scenario of paper §3.2 (Fig. 2, Table 1): a redundant planar arm moves its
// end-effector along w1 → w2(p) → w3 at fixed times between two obstacles; p is the horizontal
// coordinate of w2. The four methods of §3.3–3.6 — local control (loc), parameter optimisation
// (par), nullspace optimisation (nul) and combined optimisation (com) — run on the same
// discretised model (shooting.hpp) and the same optimiser (optimizer.hpp).
//
// Configuration: config/scenarios/minimal.yaml (every key documented there). Units: SI, except p,
// which is given in `p_unit` metres per unit (default 0.01: p in centimetres, reference 60 cm).
#include <Eigen/Core>

#include <memory>
#include <string>
#include <vector>

#include "overstep/control/costs.hpp"
#include "overstep/model/collision_model.hpp"
#include "overstep/model/collision_world.hpp"
#include "overstep/model/robot.hpp"
#include "overstep/model/task_space.hpp"
#include "overstep/planning/kinematic_model.hpp"
#include "overstep/planning/optimizer.hpp"
#include "overstep/planning/shooting.hpp"

namespace overstep::model {
class Binder;
}

namespace overstep::planning {

enum class Method { Local, Parameter, Nullspace, Combined };
const char* methodName(Method m);  ///< "loc", "par", "nul", "com"
/// Parses "loc" / "par" / "nul" / "com"; throws std::invalid_argument otherwise.
Method parseMethod(const std::string& s);

struct MinimalScenarioConfig {
  std::string source;               ///< file it was read from
  std::string robot = "planar5";    ///< name or path (model::loadRobot)
  std::string task = "ee";          ///< position task with two rows (x, z)
  Eigen::Vector2d w1{0.9, 0.8}, w3{0.7, -0.2};  ///< [m] (x, z)
  double w2_z = 0.3;                ///< [m]
  double p_reference = 60.0;        ///< w2_x = p · p_unit
  double p_unit = 0.01;             ///< [m per unit of p]
  double p_lower = 20.0, p_upper = 100.0;
  std::vector<double> times{0.0, 1.0, 2.0};  ///< [s] at w1, w2, w3
  double dt = 0.006;                ///< [s]
  double alpha = 1.0;
  double drift_gain = 20.0;         ///< [1/s]
  std::vector<model::Ssv> obstacles;
  control::CostConfig costs;
  // optimiser
  int max_iterations = 200;
  double time_budget = 10.0;        ///< [s] per method
  double tol = 1e-4;
  double initial_step = 1.0;
  double p_step_scale = 1.0;        ///< diagonal scaling P of the parameter direction
};

/// The keys of a scenario file (config/scenarios/minimal.yaml) bound to c's fields (binder.hpp).
void describe(model::Binder& b, MinimalScenarioConfig& c);
/// Reads a scenario; throws model::ConfigError naming file, line, column and key on bad input.
MinimalScenarioConfig loadMinimalScenario(const std::string& path);

struct MethodResult {
  Method method = Method::Local;
  double p = 0.0;
  std::vector<std::string> term_names;
  Eigen::VectorXd term_integrals;   ///< ∫ c_i L_i dt
  double total = 0.0;               ///< J
  CgReport report;                  ///< iterations, cost history, timing (loc: one rollout)
  double seconds = 0.0;             ///< wall time of the method
  Trajectory trajectory;
  double error_w1 = 0.0, error_w2 = 0.0, error_w3 = 0.0;  ///< end-effector error [m] at the waypoint times
  double min_obstacle_distance = 0.0;  ///< over the motion [m]
  double termIntegral(const std::string& name) const;  ///< 0 when the term is absent
};

class MinimalScenario {
 public:
  explicit MinimalScenario(MinimalScenarioConfig cfg);
  MinimalScenario(const MinimalScenario&) = delete;
  MinimalScenario& operator=(const MinimalScenario&) = delete;

  const MinimalScenarioConfig& config() const noexcept { return cfg_; }
  const model::Model& robot() const noexcept { return robot_; }
  const model::CollisionModel& collisionModel() const noexcept { return *cmodel_; }
  const model::CollisionWorld& world() const noexcept { return world_; }
  const Eigen::VectorXd& q0() const noexcept { return q0_; }
  const WaypointTrajectory& trajectory() const noexcept { return *traj_; }
  /// The discretised problem with local-control feedback (loc, par) or open-loop input (nul, com).
  Shooting& shooting(InputMode mode);
  KinematicModel& model(InputMode mode);

  /// Runs one method. `deadline` overrides the configured time budget when not max().
  MethodResult run(Method m, SteadyTime deadline = SteadyTime::max());
  /// End-effector position (x, z) at q.
  Eigen::Vector2d endEffector(const Eigen::VectorXd& q);
  /// World positions (x, z) of the joint origins and the end-effector at q (for drawings).
  std::vector<Eigen::Vector2d> armPoints(const Eigen::VectorXd& q);

 private:
  MinimalScenarioConfig cfg_;
  model::Model robot_;
  model::TaskSpace tasks_;
  std::unique_ptr<model::CollisionModel> cmodel_;
  model::CollisionWorld world_;
  control::CostSet costs_;
  std::unique_ptr<WaypointTrajectory> traj_;
  std::unique_ptr<KinematicModel> model_fb_, model_ol_;
  std::unique_ptr<Shooting> sh_fb_, sh_ol_;
  Eigen::VectorXd q0_;
  model::Data data_;
  int ee_frame_ = -1;
};

}  // namespace overstep::planning
