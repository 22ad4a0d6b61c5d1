// overstep walk — plan a scene's course, evaluate every step kinematically (re-initialising the
// infeasible ones), and drive the simulated robot with the 1 kHz feedback controller; per-step
// report of costs, distances, limit margins, tracking and ZMP margin, with JSON and SVG output.
// The logic is runtime::runWalk (runtime/walk_report.hpp); this file parses and prints.
#include <nlohmann/json.hpp>

#include <cstdlib>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <string>
#include <vector>

#include "args.hpp"
#include "command.hpp"
#include "overstep/daemon/walk_recording.hpp"
#include "overstep/model/data_path.hpp"
#include "overstep/runtime/walk_report.hpp"
#include "overstep/viz/svg.hpp"

namespace {

namespace svg = overstep::viz::svg;
using overstep::runtime::WalkReport;


double finiteOr(double v, double alt) { return std::isfinite(v) ? v : alt; }
nlohmann::json num(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); }

nlohmann::json toJson(const WalkReport& r) {
  using nlohmann::json;
  json j;
  j["ok"] = r.ok;
  j["message"] = r.message;
  j["plan_status"] = r.plan_status;
  j["planning_time_s"] = r.planning_time;
  j["evaluation_time_s"] = r.evaluation_time;
  j["execution_wall_time_s"] = r.execution_wall_time;
  j["duration_s"] = r.duration;
  j["realtime"] = r.realtime;
  j["term_names"] = r.term_names;
  j["summary"] = {{"min_self_distance", num(r.min_self_distance)},
                  {"min_obstacle_distance", num(r.min_obstacle_distance)},
                  {"min_joint_margin", num(r.min_joint_margin)},
                  {"max_velocity_ratio", r.max_velocity_ratio},
                  {"max_task_error", r.max_task_error},
                  {"min_zmp_margin", num(r.min_zmp_margin)},
                  {"goal_error", num(r.goal_error)},
                  {"collision", r.collision},
                  {"limit_exceeded", r.limit_exceeded},
                  {"reinitialised_steps", r.reinitialised_steps},
                  {"zmp_feedback_time", r.zmp_feedback_time},
                  {"pattern_min_zmp_margin", num(r.pattern_min_zmp_margin)},
                  {"infeasible_steps", r.infeasible_steps},
                  {"safety_position_clamps", r.safety.position_clamps},
                  {"safety_velocity_clamps", r.safety.velocity_clamps},
                  {"safety_watchdog_trips", r.safety.watchdog_trips},
                  {"missed_cycles", r.missed_cycles},
                  {"cycle_p50_us", r.cycle_p50_us},
                  {"cycle_p99_us", r.cycle_p99_us}};
  for (const auto& s : r.steps) {
    json js;
    js["index"] = s.index;
    js["kind"] = s.kind;
    js["foot"] = s.foot;
    js["t_begin"] = s.t_begin;
    js["t_end"] = s.t_end;
    js["dz_step_initial"] = s.initial.dz_step;
    js["dz_step"] = s.final_params.dz_step;
    js["t_step"] = s.final_params.t_step;
    js["target"] = {s.final_params.target.position.x(), s.final_params.target.position.y(), s.final_params.target.position.z(),
                    s.final_params.target.yaw};
    js["integrated_L_y"] = s.exec.integrated_L;
    json terms;
    for (std::size_t i = 0; i < r.term_names.size() && static_cast<Eigen::Index>(i) < s.exec.integrated_terms.size(); ++i)
      terms[r.term_names[i]] = s.exec.integrated_terms[static_cast<Eigen::Index>(i)];
    js["integrated_terms"] = terms;
    js["min_self_distance"] = num(s.exec.min_self_distance);
    js["min_obstacle_distance"] = num(s.exec.min_obstacle_distance);
    js["min_joint_margin"] = num(s.exec.min_joint_margin);
    js["max_velocity_ratio"] = s.exec.max_velocity_ratio;
    js["max_task_error"] = s.exec.max_task_error;
    js["max_rca_offset"] = s.exec.max_rca_offset;
    js["min_zmp_margin"] = num(s.min_zmp_margin);
    js["max_joint_tracking_error"] = s.max_joint_tracking_error;
    json verdicts = json::array();
    for (const auto& v : s.verdicts)
      verdicts.push_back({{"attempt", v.attempt},
                          {"feasible", v.feasible},
                          {"reasons", overstep::planning::reasonsToString(v.reasons)},
                          {"dz_step", v.params.dz_step},
                          {"min_obstacle_distance", num(v.metrics.min_obstacle_distance)},
                          {"min_self_distance", num(v.metrics.min_self_distance)},
                          {"min_joint_margin", num(v.metrics.min_joint_margin)},
                          {"max_task_error", v.metrics.max_task_error},
                          {"max_rca_offset", v.metrics.max_rca_offset},
                          {"reinit", v.reinit}});
    js["verdicts"] = verdicts;
    j["steps"].push_back(js);
  }
  j["series"] = {{"t", r.t}, {"L_y", r.L_y}, {"task_error", r.task_error}};
  return j;
}

void writeSvg(const WalkReport& r, const std::string& dir) {
  std::filesystem::create_directories(dir);
  svg::LinePlot costs("overstep walk: L_y and its terms", "t [s]", "c_i L_i");
  costs.add({"L_y", r.t, r.L_y, "#000", false});
  for (std::size_t i = 0; i < r.term_names.size() && i < r.terms.size(); ++i)
    if (r.terms[i].size() == r.t.size()) costs.add({r.term_names[i], r.t, r.terms[i], "", true});
  costs.save(dir + "/walk_costs.svg");
  svg::LinePlot dist("overstep walk: minimum distances and task error", "t [s]", "m");
  std::vector<double> self(r.min_self.size()), obs(r.min_obstacle.size());
  for (std::size_t i = 0; i < self.size(); ++i) self[i] = finiteOr(r.min_self[i], 0.1);
  for (std::size_t i = 0; i < obs.size(); ++i) obs[i] = finiteOr(r.min_obstacle[i], 0.15);
  dist.add({"min self distance (capped at activation)", r.t, self, "", false});
  dist.add({"min obstacle distance (capped at activation)", r.t, obs, "", false});
  dist.add({"task error", r.t, r.task_error, "", true});
  dist.hline(0.0, "contact");
  dist.save(dir + "/walk_distances.svg");
}

int runWalkCmd(int argc, char** argv) {
  overstep::runtime::WalkOptions opt;
  // One plan before the walk: give the anytime search room (walking.yaml's 50 ms is the
  // replanning budget of the running service).
  opt.planner_time_budget = 2.0;
  std::string json_path, svg_dir, mcap_path, goal;
  bool no_evaluate = false;
  overstep::cli::App app(
      "walk",
      "Plans the scene (goal: --goal or the scene's), evaluates each step with the feedback-control\n"
      "model (6x the control cycle) and re-initialises infeasible steps, then drives the sim robot\n"
      "at 1 kHz (faster than real time unless --realtime). Prints per step L_y and each cost term,\n"
      "min self / obstacle distance, joint-limit margin, velocity ratio, task error, ZMP margin and\n"
      "the evaluation verdicts.\n"
      "Exit code 0 when the goal is reached without collision, limit violation or > 1 mm task error.");
  app.add_option("--scene", opt.scene, "The scene file")->required()->type_name("SCENE.yaml");
  app.add_option("--goal", goal, "Goal pose (default: the scene's goal)")->check(overstep::cli::goalValidator())->type_name("X,Y,YAW");
  app.add_flag("--realtime", opt.realtime, "Run the control loop at 1 kHz wall clock");
  app.add_flag("--no-evaluate", no_evaluate, "Skip the kinematic evaluation and re-initialisation");
  app.add_option("--control", opt.control_file, "Feedback gains, cost weights and evaluation limits (default: the robot's control.yaml)")->type_name("FILE");
  app.add_option("--planner-budget", opt.planner_time_budget,
                 "The footstep planner's wall-clock budget (walking.yaml's 50 ms is the service's replanning\n"
                 "budget; a large one gives the same plan on any machine)")
      ->check(CLI::PositiveNumber)
      ->capture_default_str()
      ->type_name("SECONDS");
  app.add_option("--json", json_path, "Write the report as JSON")->type_name("FILE");
  app.add_option("--svg", svg_dir, "Write DIR/walk_costs.svg and DIR/walk_distances.svg")->type_name("DIR");
  app.add_option("--mcap", mcap_path,
                 "Record the walk with the channels of overstepd's live stream (posed collision model,\n"
                 "balance, plan, costs, scene) for the dashboard, Foxglove or Lichtblick")
      ->type_name("FILE");
  if (auto rc = overstep::cli::parse(app, argc, argv)) return *rc;
  if (const auto g = overstep::cli::parseGoal(goal); !goal.empty() && g) {
    opt.goal_x = g->x;
    opt.goal_y = g->y;
    opt.goal_yaw = g->yaw;
    opt.has_goal = true;
  }
  opt.evaluate = !no_evaluate;
  if (!mcap_path.empty()) opt.posture_interval = 1.0 / 30.0;
  WalkReport r;
  try {
    opt.scene = overstep::model::findData(opt.scene, "--scene").string();
    if (opt.control_file.empty()) opt.control_file = overstep::runtime::defaultControlFile(opt.robot);
    r = overstep::runtime::runWalk(opt);
  } catch (const std::exception& e) {
    std::cerr << "overstep walk: " << e.what() << "\n";
    return 2;
  }
  std::printf("plan: %s, %zu steps, planning %.1f ms, evaluation %.1f ms, ZMP feedback %.1f ms, pattern %.2f s, "
              "execution %.2f s wall%s\n",
              r.plan_status.c_str(), r.steps.size() >= 2 ? r.steps.size() - 2 : 0, r.planning_time * 1e3,
              r.evaluation_time * 1e3, r.zmp_feedback_time * 1e3, r.duration, r.execution_wall_time,
              r.realtime ? " (realtime)" : "");
  std::printf("pattern: multi-body ZMP margin %.4f m along the IK model of the evaluated pattern\n", r.pattern_min_zmp_margin);
  std::printf("%5s %-6s %-13s %6s %6s %9s", "step", "foot", "kind", "dz0", "dz", "int L_y");
  for (const auto& n : r.term_names) std::printf(" %12.12s", n.c_str());
  std::printf(" %8s %8s %8s %-15s %6s %8s %8s %8s  verdicts\n", "self[m]", "obs[m]", "jmarg", "joint", "v/vmax", "task[mm]", "zmp[m]", "rca[m]");
  // (the joint with the smallest margin is printed after jmarg)
  for (const auto& s : r.steps) {
    std::printf("%5d %-6s %-13s %6.3f %6.3f %9.4f", s.index, s.foot.c_str(), s.kind.c_str(), s.initial.dz_step,
                s.final_params.dz_step, s.exec.integrated_L);
    for (Eigen::Index i = 0; i < s.exec.integrated_terms.size(); ++i) std::printf(" %12.5f", s.exec.integrated_terms[i]);
    const int mj = s.exec.min_margin_joint;
    const std::string jn = mj >= 0 && mj < static_cast<int>(r.joint_names.size()) ? r.joint_names[static_cast<std::size_t>(mj)] : "-";
    std::printf(" %8.4f %8.4f %8.4f %-15s %6.3f %8.4f %8.4f %8.4f ", finiteOr(s.exec.min_self_distance, INFINITY),
                finiteOr(s.exec.min_obstacle_distance, INFINITY), s.exec.min_joint_margin, jn.c_str(), s.exec.max_velocity_ratio,
                s.exec.max_task_error * 1e3, s.min_zmp_margin, s.exec.max_rca_offset);
    for (const auto& v : s.verdicts)
      std::printf(" [%d:%s%s%s]", v.attempt, overstep::planning::reasonsToString(v.reasons).c_str(),
                  v.reinit.empty() ? "" : " -> ", v.reinit.c_str());
    std::printf("\n");
  }
  std::printf("summary: %s | min self %.4f m, min obstacle %.4f m, min joint margin %.4f rad, max v/vmax %.3f, "
              "max task error %.3f mm, min ZMP margin %.4f m, feet off plan %.4f m, re-initialised %d, infeasible %d, "
              "safety clamps %llu/%llu, missed cycles %llu\n",
              r.message.c_str(), r.min_self_distance, r.min_obstacle_distance, r.min_joint_margin, r.max_velocity_ratio,
              r.max_task_error * 1e3, r.min_zmp_margin, r.goal_error, r.reinitialised_steps, r.infeasible_steps,
              static_cast<unsigned long long>(r.safety.position_clamps),
              static_cast<unsigned long long>(r.safety.velocity_clamps), static_cast<unsigned long long>(r.missed_cycles));
  try {
    if (!json_path.empty()) {
      std::ofstream f(json_path);
      if (!f) throw std::runtime_error("cannot write " + json_path);
      f << toJson(r).dump(2) << "\n";
    }
    if (!svg_dir.empty()) writeSvg(r, svg_dir);
    if (!mcap_path.empty()) overstep::daemon::writeWalkMcap(r, opt, mcap_path);
  } catch (const std::exception& e) {
    std::cerr << "overstep walk: " << e.what() << "\n";
    return 1;
  }
  return r.ok ? 0 : 1;
}

}  // namespace

OVERSTEP_COMMAND("walk", "plan, evaluate and walk a scene with the sim robot at 1 kHz", runWalkCmd);
