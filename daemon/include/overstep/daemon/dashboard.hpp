#pragma once
// The dashboard of overstepd (section `dashboard`): the Foxglove WebSocket stream on the HTTP port,
// the telemetry thread that feeds it (and an optional MCAP recording), the command routes
// (POST /api/estop, /api/reset, /api/walk, /api/goal; token required), the recordings the page
// replays (GET /api/recordings, /api/recording?name=) and the page's static files
// at / (built by npm in web/, see web/README section of the main README).
//
// Channels (topic: schema):
//   /robot/collision_model   foxglove.SceneUpdate   the robot's SSVs posed (dashboard.rate)
//   /tf                      foxglove.FrameTransform world -> base; world -> camera (perception)
//   /robot/balance           foxglove.SceneUpdate   CoM, ZMP (model and reference), support polygon
//   /scene/obstacles         foxglove.SceneUpdate   the walking world's obstacle SSVs, coloured by id (1 Hz)
//   /scene/step_surfaces     foxglove.SceneUpdate   its step surfaces (1 Hz)
//   /plan/footsteps          foxglove.SceneUpdate   footholds: done, current, planned; step kinds (2 Hz)
//   /overstep/costs          overstep.Costs         L_y and every c_i L_i, distances, margins
//   /overstep/timing         overstep.Timing        control cycle, jitter, missed cycles, planning
//   /overstep/status         overstep.Status        lifecycle, stages, e-stop, leg, step, warnings
//   /overstep/steps          overstep.StepCost      per executed step: ∫ L_y dt and each term (1 kHz),
//                                                   the evaluation's prediction before / after
//                                                   re-initialisation, evaluation time vs budget
//   /perception/obstacles    foxglove.SceneUpdate   tracked obstacles' SSVs, coloured by track id
//   /perception/step_surfaces foxglove.SceneUpdate  perceived step surfaces (each new snapshot, <= 5 Hz)
//   /perception/camera       foxglove.SceneUpdate   the camera's frustum (dashboard.cloud_rate)
//   /perception/depth        foxglove.PointCloud    decimated depth cloud, world frame (only while wanted)
//
// Recordings: GET /api/recordings lists the .mcap files of dashboard.recordings (default: the
// folder of dashboard.mcap), GET /api/recording?name=FILE serves one; the page replays it at
// /?replay=FILE (or a local file) on a timeline. Viewing needs no token.
#include <memory>

#include "overstep/daemon/schema.hpp"

namespace overstep::web {
class HttpServer;
class MetricsRegistry;
}  // namespace overstep::web

namespace overstep::model {
class Config;
}  // namespace overstep::model

namespace overstep::daemon {

using model::Config;
class Lifecycle;
class TelemetryHub;

void addDashboardSchema(Schema& s);

class Dashboard {
 public:
  /// Reads the `dashboard` section; loads the static files and the command token (creating the
  /// token file on first start). Throws naming the key or file.
  Dashboard(const Config& config, web::MetricsRegistry& metrics, const Lifecycle& lifecycle);
  ~Dashboard();  ///< stops the telemetry thread
  Dashboard(const Dashboard&) = delete;
  Dashboard& operator=(const Dashboard&) = delete;

  bool enabled() const;
  /// Routes (/, the assets, /api/...) and the WebSocket upgrade. Before http.start().
  void install(web::HttpServer& http);
  TelemetryHub& hub();
  /// The telemetry thread (after the stages are active) / stopped (before they deactivate).
  void start();
  void stop();

  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

}  // namespace overstep::daemon
