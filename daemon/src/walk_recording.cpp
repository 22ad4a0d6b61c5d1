#include "overstep/daemon/walk_recording.hpp"

#include <chrono>
#include <cmath>
#include <map>

#include "overstep/daemon/telemetry_encode.hpp"
#include "overstep/model/robot.hpp"
#include "overstep/sim/scene.hpp"
#include "overstep/planning/walking_config.hpp"
#include "overstep/version.hpp"
#include "overstep/web/mcap_writer.hpp"

namespace overstep::daemon {

void writeWalkMcap(const runtime::WalkReport& r, const runtime::WalkOptions& o, const std::string& file) {
  namespace tm = telemetry;
  const sim::Scene scene = sim::loadScene(o.scene);
  const model::Model m = model::loadRobot(o.robot);
  const planning::WalkingConfig wc = planning::loadWalkingConfig(m.robotDirectory() + "/walking.yaml");
  web::McapWriter w(file, std::string("overstep walk ") + kVersion);
  std::map<std::string, std::uint16_t> ch;
  for (const auto& c : tm::channelList()) ch[c.topic] = w.addChannel(c.topic, "json", c.schema_name, "jsonschema", c.schema);
  const auto t0 = static_cast<std::uint64_t>(
      std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::system_clock::now().time_since_epoch()).count());
  auto at = [&](double t) { return t0 + static_cast<std::uint64_t>(std::llround(std::max(0.0, t) * 1e9)); };
  auto put = [&](const char* topic, double t, const tm::json& j) { w.write(ch.at(topic), at(t), j.dump()); };

  put("/scene/obstacles", 0.0, tm::obstacles(at(0.0), scene));
  put("/scene/step_surfaces", 0.0, tm::surfaces(at(0.0), scene));
  tm::RobotView robot;
  for (std::size_t i = 0; i < r.posture_q.size(); ++i) {
    const double t = r.posture_t[i];
    robot.pose(m, r.posture_q[i]);
    put("/robot/collision_model", t, robot.sceneUpdate(at(t)));
    put("/tf", t, robot.baseTransform(at(t)));
    if (r.pattern) {
      put("/robot/balance", t, tm::balance(at(t), *r.pattern, t));
      if (i % 15 == 0) put("/plan/footsteps", t, tm::footsteps(at(t), *r.pattern, t, wc, 0));
    }
  }
  std::vector<double> terms(r.terms.size());
  for (std::size_t k = 0; k < r.t.size(); ++k) {
    for (std::size_t i = 0; i < terms.size(); ++i) terms[i] = k < r.terms[i].size() ? r.terms[i][k] : NAN;
    const double t = r.t[k];
    put("/overstep/costs", t,
        tm::costs(at(t), r.L_y[k], r.term_names, terms, r.min_self[k], r.min_obstacle[k], NAN, r.task_error[k]));
  }
  const double end = r.t.empty() ? 0.0 : r.t.back();
  tm::json timing{{"timestamp", tm::timestamp(at(end))},
                  {"window", end},
                  {"cycle_time", {{"p50", r.cycle_p50_us * 1e-6}, {"p99", r.cycle_p99_us * 1e-6}}},
                  {"period_jitter", {{"p99", r.jitter_p99_us * 1e-6}}},
                  {"missed_cycles", r.missed_cycles},
                  {"planning_time", r.planning_time},
                  {"planning_budget", o.planner_time_budget > 0 ? o.planner_time_budget : wc.planner.time_budget}};
  put("/overstep/timing", end, timing);
  tm::json status{{"timestamp", tm::timestamp(at(end))}, {"daemon", "overstep walk"}, {"stages", tm::json::array()},
                  {"estop", false}, {"walking", {{"ok", r.ok}, {"message", r.message}, {"steps", r.steps.size()}}},
                  {"warnings", tm::json::array()}};
  put("/overstep/status", end, status);
  w.close();
}

}  // namespace overstep::daemon
