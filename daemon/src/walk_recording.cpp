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
  // The evaluation budget as the pipeline read it (the control file over the options).
  runtime::WalkOptions oc = o;
  if (!oc.control_file.empty()) runtime::loadControlFile(oc.control_file, oc);
  const double eval_budget = oc.evaluation_time_budget > 0 ? oc.evaluation_time_budget : oc.evaluation.time_budget;
  const double budget = o.planner_time_budget > 0 ? o.planner_time_budget : wc.planner.time_budget;
  for (const auto& s : r.steps) {
    if (s.index < 0 || s.kind == "settle") continue;  // the initial weight shift, the settling
    tm::StepCostReport sr;
    sr.leg = 0;
    sr.step = s.index;
    sr.kind = s.kind;
    sr.foot = s.foot;
    sr.duration = s.t_end - s.t_begin;
    sr.cost = s.exec.integrated_L;
    sr.peak = s.exec.max_L;
    sr.terms.assign(s.exec.integrated_terms.data(), s.exec.integrated_terms.data() + s.exec.integrated_terms.size());
    if (!s.verdicts.empty()) {
      sr.predicted_planned = s.verdicts.front().metrics.integrated_L;
      sr.predicted_run = s.verdicts.back().metrics.integrated_L;
      sr.evaluation_time = 0.0;
      for (const auto& v : s.verdicts) sr.evaluation_time += v.metrics.wall_time;
    }
    sr.evaluation_attempts = static_cast<int>(s.verdicts.size());
    sr.evaluation_budget = eval_budget > 0 ? eval_budget : s.initial.t_step;
    sr.planning_time = r.planning_time;
    sr.planning_budget = budget;
    put("/overstep/steps", s.t_end, tm::stepCost(at(s.t_end), sr, r.term_names));
  }
  const double end = r.t.empty() ? 0.0 : r.t.back();
  tm::json timing{{"timestamp", tm::timestamp(at(end))},
                  {"window", end},
                  {"cycle_time", {{"p50", r.cycle_p50_us * 1e-6}, {"p99", r.cycle_p99_us * 1e-6}}},
                  {"period_jitter", {{"p99", r.jitter_p99_us * 1e-6}}},
                  {"missed_cycles", r.missed_cycles},
                  {"planning_time", r.planning_time},
                  {"planning_budget", budget}};
  put("/overstep/timing", end, timing);
  tm::json status{{"timestamp", tm::timestamp(at(end))}, {"daemon", "overstep walk"}, {"stages", tm::json::array()},
                  {"estop", false}, {"walking", {{"ok", r.ok}, {"message", r.message}, {"steps", r.steps.size()}}},
                  {"warnings", tm::json::array()}};
  put("/overstep/status", end, status);
  w.close();
}

}  // namespace overstep::daemon
