#pragma once
// JSON encoding of the dashboard's channels (Foxglove schemas where one exists, overstep.* of our
// own otherwise). Runs on the telemetry thread (allocates).
#include <Eigen/Core>
#include <Eigen/Geometry>

#include <cmath>

#include <cstdint>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "overstep/control/control_stage.hpp"
#include "overstep/model/rgbd.hpp"
#include "overstep/model/ssv.hpp"
#include "overstep/model/world.hpp"
#include "overstep/model/world_snapshot.hpp"

namespace overstep::model {
class Model;
struct Data;
class CollisionModel;
struct CollisionData;
}  // namespace overstep::model
namespace overstep::sim {
class Scene;
}  // namespace overstep::sim
namespace overstep::planning {
class WalkingPattern;
struct WalkingConfig;
}  // namespace overstep::planning

namespace overstep::runtime {
class PatternHandover;
}  // namespace overstep::runtime

namespace overstep::daemon {
class Lifecycle;
struct WalkTelemetry;
}  // namespace overstep::daemon

namespace overstep::daemon::telemetry {

using json = nlohmann::json;

struct ChannelInfo {
  std::string topic, schema_name, schema;
};
/// Every channel of the stream, in advertise order.
const std::vector<ChannelInfo>& channelList();

json timestamp(std::uint64_t unix_ns);
/// Colour of an id (obstacle, track): well-separated hues.
json colorOf(std::uint64_t id, double alpha = 0.55);
/// Appends the Foxglove primitives of one SSV (spheres, cylinders, triangles) to an entity.
void appendSsv(json& entity, const model::Ssv& s, const json& color);
json entity(const std::string& id, std::uint64_t unix_ns, const std::string& frame = "world");

/// The robot posed: forward kinematics and the world SSVs of its collision model.
class RobotView {
 public:
  RobotView();
  ~RobotView();
  void pose(const model::Model& model, const Eigen::VectorXd& q);
  json sceneUpdate(std::uint64_t unix_ns) const;
  json baseTransform(std::uint64_t unix_ns) const;

 private:
  const model::Model* model_ = nullptr;
  std::unique_ptr<model::Data> data_;
  std::unique_ptr<model::CollisionModel> cmodel_;
  std::unique_ptr<model::CollisionData> cdata_;
};

json costs(std::uint64_t unix_ns, const control::ControlStageStats& s, const std::vector<std::string>& names);
/// The same message from plain values (recordings of `overstep walk`).
json costs(std::uint64_t unix_ns, double L_y, const std::vector<std::string>& names, const std::vector<double>& terms,
           double min_self, double min_obstacle, double joint_margin, double task_error);
/// Control timing over the window since the previous sample (bucket differences of the loop's
/// histograms): cycle time mean/p99/max, period jitter p99, wake latency p99, missed cycles.
class TimingView {
 public:
  json sample(std::uint64_t unix_ns, const control::ControlStageStats& s, const control::LoopStats& ls,
              double planning_time, double planning_budget);

 private:
  struct Window {
    std::vector<std::uint64_t> last;
    std::uint64_t last_count = 0;
    std::int64_t last_sum = 0;
  };
  json window(Window& w, const control::LatencyHistogram& h);
  Window cycle_, jitter_, latency_;
  std::uint64_t missed_ = 0, overruns_ = 0, cycles_ = 0;
  bool first_ = true;
};
/// At pattern time t (clamped to the pattern).
json balance(std::uint64_t unix_ns, const planning::WalkingPattern& p, double t);
json footsteps(std::uint64_t unix_ns, const planning::WalkingPattern& p, double t, const planning::WalkingConfig& wc,
               long leg);
/// Obstacles as their SSVs, coloured by id (a scene's object or perception's track id); info,
/// when given, is parallel to the list (perception's hits and whether seen in the last frame).
json obstacles(std::uint64_t unix_ns, const std::vector<model::Obstacle>& list,
               const std::vector<model::ObstacleInfo>* info = nullptr);
json obstacles(std::uint64_t unix_ns, const sim::Scene& scene);
json surfaces(std::uint64_t unix_ns, const std::vector<model::StepSurface>& list);
json surfaces(std::uint64_t unix_ns, const sim::Scene& scene);
/// The camera's viewing frustum (apex to the image corners at `range` m) in the world frame.
json cameraFrustum(std::uint64_t unix_ns, const model::CameraIntrinsics& in, const Eigen::Isometry3d& world_T_camera,
                   double range);
json cameraTransform(std::uint64_t unix_ns, const Eigen::Isometry3d& world_T_camera);
/// foxglove.PointCloud of world-frame points (x, y, z float32, base64 in JSON).
json pointCloud(std::uint64_t unix_ns, const std::vector<float>& xyz);

/// One executed step with what planned it (overstep.StepCost).
struct StepCostReport {
  long leg = -1;
  int step = 0;
  std::string kind, foot;
  double duration = 0.0, cost = NAN, peak = NAN;
  std::vector<double> terms;
  double predicted_planned = NAN, predicted_run = NAN;
  int evaluation_attempts = 0;
  double evaluation_time = NAN, evaluation_budget = NAN, planning_time = NAN, planning_budget = NAN;
};
json stepCost(std::uint64_t unix_ns, const StepCostReport& r, const std::vector<std::string>& names);
json status(std::uint64_t unix_ns, const Lifecycle& lifecycle, const WalkTelemetry* walk);

}  // namespace overstep::daemon::telemetry
