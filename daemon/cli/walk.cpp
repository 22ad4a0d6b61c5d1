// overstep walk — walk a scene's course step by step (receding horizon: each step is replanned,
// generated and evaluated kinematically while the one before runs, re-initialising the infeasible
// ones and planning around those that stay infeasible) and drive the simulated robot with the
// 1 kHz feedback controller; per-step report of planning time against its budget, costs,
// distances, limit margins, tracking and ZMP margin, with JSON and SVG output.
// The logic is runtime::runWalk (runtime/walk_report.hpp); this file parses and prints.
#include <nlohmann/json.hpp>

#include <cstdlib>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <string>
#include <vector>

#include "args.hpp"
#include "command.hpp"
#include "overstep/daemon/perceived_walk.hpp"
#include "overstep/daemon/walk_recording.hpp"
#include "overstep/model/data_path.hpp"
#include "overstep/model/kinematics.hpp"
#include "overstep/model/robot.hpp"
#include "overstep/runtime/walk_report.hpp"
#include "overstep/viz/svg.hpp"

namespace {

namespace svg = overstep::viz::svg;
using overstep::runtime::WalkReport;

const char* const kDescription =
    "Walks the scene (goal: --goal or the scene's) step by step on the robot at 1 kHz: while\n"
    "step k runs, the footsteps are replanned, step k+1 is generated, evaluated with the\n"
    "feedback-control model (6x the control cycle, infeasible steps re-initialised, then planned\n"
    "around) and spliced in at the touch-down of step k. Its budget is T_step,k minus walking.yaml\n"
    "receding.margin (--step-budget: a fixed one); a step not ready in time is not run: the robot\n"
    "takes the safe stop and stands. Faster than real time unless --realtime (simulated time:\n"
    "the loop waits while a step is planned; a step is late when its planning took longer than\n"
    "its budget). Prints per step its planning time and budget, L_y and each cost term, min self /\n"
    "obstacle distance, joint-limit margin, velocity ratio, task error, ZMP margin and the\n"
    "evaluation verdicts. --svg DIR writes DIR/walk_costs.svg and DIR/walk_distances.svg.\n"
    "--mcap FILE records the walk with the channels of overstepd's live stream (posed collision\n"
    "model, balance, plan, costs, each step's integrated cost, scene) for the dashboard, Foxglove or\n"
    "Lichtblick.\n"
    "--control FILE: feedback gains, cost weights and evaluation limits (default: the robot's\n"
    "control.yaml, config/robots/lola/control.yaml). --planner-budget: the footstep planner's\n"
    "wall-clock budget of the plan made while standing (default 2 s; a large one gives the same\n"
    "plan on any machine); --replan-budget: of each replanning while walking (default walking.yaml\n"
    "receding.replan_time_budget).\n"
    "--hardware udp drives a robot over the joint stream of control/UDP_PROTOCOL.md (implies\n"
    "--realtime): --robot its address (default 127.0.0.1:50100), --local the local port (default\n"
    "0.0.0.0:50101); activation waits --activation-timeout (1 s) for its first state. State older\n"
    "than --watchdog-timeout (0.02 s) holds, older than --estop-timeout (0.1 s) e-stops.\n"
    "--physics (= --hardware mujoco) runs the robot in a multibody simulation of the scene\n"
    "(MuJoCo: URDF inertias, collision model, compliant contacts, joint servos, ankle F/T sensors,\n"
    "IMU) and judges it: no fall, no foot slip or landing off its foothold, the measured CoP in the\n"
    "support polygon, contact forces in bounds. The walking stabilisation of the control file's\n"
    "`stabilizer:` section runs on its sensors (--no-stabilize: off).\n"
    "Exit code 0 when the goal is reached step by step (no safe stop) without collision, limit\n"
    "violation, > 1 mm task error or the executed multi-body ZMP leaving the support polygon\n"
    "(and, with --physics, the physics verdict above).\n"
    "\n"
    "--perceive: perception in the loop, judged on truth. The simulated head camera (robot.yaml's\n"
    "camera frame at the simulated posture) renders the scene with the noise model; perception\n"
    "runs on its own thread; the planner, the evaluation and the controller see only its world.\n"
    "The judge checks the executed motion against the true scene (collisions, feet on true\n"
    "surfaces) and reports per step whether its foothold had been observed. The walk is the same\n"
    "step runtime as above and overstepd's (perception's latest world taken before each step is\n"
    "planned), on the simulated clock only; --step-budget 10 makes it independent of the machine.\n"
    "Exit code 0 only when every criterion above held and, on the truth, no collision and every\n"
    "foot on a true surface.\n";


double finiteOr(double v, double alt) { return std::isfinite(v) ? v : alt; }
nlohmann::json num(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); }
std::string jointName(const WalkReport& r, int j) {
  return j >= 0 && j < static_cast<int>(r.joint_names.size()) ? r.joint_names[static_cast<std::size_t>(j)] : "-";
}

nlohmann::json toJson(const WalkReport& r) {
  using nlohmann::json;
  json j;
  j["ok"] = r.ok;
  j["message"] = r.message;
  j["plan_status"] = r.plan_status;
  j["planning_time_s"] = r.planning_time;
  j["stopped"] = r.stopped;
  j["stop_reason"] = r.stop_reason;
  j["receding"] = {{"overruns", r.overruns},
                   {"stop_steps", r.stop_steps},
                   {"excluded_footholds", r.exclusions},
                   {"step_planning_p50_s", r.step_planning_p50},
                   {"step_planning_max_s", r.step_planning_max},
                   {"step_budget_min_s", num(r.step_budget_min)}};
  json planned = json::array();
  for (const auto& p : r.planned_steps) {
    json verdicts = json::array();
    for (const auto& v : p.verdicts)
      verdicts.push_back({{"attempt", v.attempt},
                          {"reasons", overstep::planning::reasonsToString(v.reasons)},
                          {"min_joint_margin", num(v.metrics.min_joint_margin)},
                          {"min_margin_joint", jointName(r, v.metrics.min_margin_joint)},
                          {"max_velocity_ratio", v.metrics.max_velocity_ratio},
                          {"max_velocity_joint", jointName(r, v.metrics.max_velocity_joint)},
                          {"margin_com_rate", v.metrics.margin_com_rate},
                          {"h_cog", v.params.h_cog},
                          {"t_step", v.params.t_step},
                          {"max_task_error", v.metrics.max_task_error},
                          {"reinit", v.reinit}});
    planned.push_back({{"index", p.index},
                       {"verdicts", verdicts},
                       {"planning_time_s", p.planning_time},
                       {"budget_s", num(p.budget)},
                       {"footsteps_s", p.footstep_time},
                       {"generation_s", p.generation_time},
                       {"zmp_feedback_s", p.balance_time},
                       {"evaluation_s", p.evaluation_time},
                       {"optimization", {{"method", p.optimization.method},
                                         {"attempted", p.optimization.attempted},
                                         {"improved", p.optimization.improved},
                                         {"stop", p.optimization.stop},
                                         {"iterations", p.optimization.iterations},
                                         {"estimated_iterations", p.optimization.estimated_iterations},
                                         {"cost_evaluated", p.optimization.cost_evaluated},
                                         {"cost_candidate", p.optimization.cost_candidate},
                                         {"cost_executed_predicted", p.optimization.cost_executed},
                                         {"model_cost_before", p.optimization.predicted_before},
                                         {"model_cost_after", p.optimization.predicted_after},
                                         {"seconds", p.optimization.seconds},
                                         {"threads", p.optimization.threads},
                                         {"line_search_batches", p.optimization.batches},
                                         {"rollout_s", p.optimization.rollout_seconds},
                                         {"gradient_s", p.optimization.gradient_seconds},
                                         {"budget_s", num(p.optimization.budget)}}},
                       {"overrun", p.overrun},
                       {"executed", p.executed},
                       {"feasible", p.feasible},
                       {"exclusions", p.exclusions},
                       {"plan_status", p.plan_status},
                       {"message", p.message}});
  }
  j["planned_steps"] = planned;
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
                  {"zmp_inside", r.zmp_inside},
                  {"max_velocity_step", r.max_velocity_step},
                  {"velocity_step_joint", jointName(r, r.velocity_step_joint)},
                  {"velocity_step_t", num(r.velocity_step_t)},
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
  if (r.physics) {
    const auto& v = r.physics_verdict;
    j["physics"] = {{"ok", v.ok},
                    {"message", v.message},
                    {"stabilized", r.stabilized},
                    {"duration_s", v.duration},
                    {"fell", v.fell},
                    {"fall_time_s", num(v.fall_time)},
                    {"min_base_height", num(v.min_base_height)},
                    {"max_inclination", v.max_inclination},
                    {"max_slip", v.max_slip},
                    {"max_landing_error", num(v.max_landing_error)},
                    {"touchdowns", v.touchdowns},
                    {"recontacts", v.recontacts},
                    {"max_force_ratio", v.max_force_ratio},
                    {"min_cop_margin", num(v.min_cop_margin)},
                    {"min_solver_cop_margin", num(v.min_solver_cop_margin)},
                    {"cop_outside_samples", v.cop_outside},
                    {"cop_error_median", num(v.cop_error_median)}};
  }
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
    js["max_velocity_step"] = s.max_velocity_step;
    js["velocity_step_joint"] = jointName(r, s.velocity_step_joint);
    js["max_joint_tracking_error"] = s.max_joint_tracking_error;
    js["planning_time_s"] = s.planning_time;
    js["budget_s"] = num(s.budget);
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

// HOST[:PORT] or [HOST:]PORT into an endpoint (the part not given keeps its value).
bool parseEndpoint(const char* s, overstep::control::UdpEndpoint& e, bool port_alone) {
  std::string v = s;
  const auto colon = v.rfind(':');
  std::string host = colon == std::string::npos ? (port_alone ? "" : v) : v.substr(0, colon);
  std::string port = colon == std::string::npos ? (port_alone ? v : "") : v.substr(colon + 1);
  if (!port.empty()) {
    char* end = nullptr;
    const long p = std::strtol(port.c_str(), &end, 10);
    if (end == port.c_str() || *end != '\0' || p < 0 || p > 65535) return false;
    e.port = static_cast<std::uint16_t>(p);
  }
  if (!host.empty()) e.host = host;
  return true;
}

#ifdef OVERSTEP_HAVE_PERCEPTION
nlohmann::json toJson(const overstep::daemon::PerceivedWalkReport& r) {
  using nlohmann::json;
  json j;
  j["judged_on"] = "truth";
  j["planned_on"] = "perception";
  j["ok"] = r.ok;
  j["message"] = r.message;
  j["failure"] = r.failure;
  j["goal_reached"] = r.goal_reached;
  j["steps_planned"] = r.plans;
  j["world_updates"] = r.world_updates;
  j["walk"] = toJson(r.walk);
  j["truth"] = {{"min_obstacle_distance", num(r.truth_min_distance)},
                {"collision", r.truth_collision},
                {"unsupported_steps", r.unsupported_steps}};
  j["perceived"] = {{"min_obstacle_distance", num(r.perceived_min_distance)},
                    {"final_obstacles", r.final_obstacles},
                    {"final_surfaces", r.final_surfaces}};
  j["unobserved_steps"] = r.unobserved_steps;
  j["frames"] = r.frames;
  j["snapshots"] = r.snapshots;
  j["perception_ms_mean"] = r.perception_ms_mean;
  j["perception_ms_max"] = r.perception_ms_max;
  j["render_ms_mean"] = r.render_ms_mean;
  j["walk_time_s"] = r.walk_time;
  j["wall_time_s"] = r.wall_time;
  j["goal_error"] = num(r.goal_error);
  j["max_task_error"] = r.max_task_error;
  j["safety_position_clamps"] = r.safety.position_clamps;
  j["safety_velocity_clamps"] = r.safety.velocity_clamps;
  j["steps"] = json::array();
  for (const auto& s : r.steps)
    j["steps"].push_back({{"index", s.index}, {"plan_status", s.plan_status}, {"executed", s.executed}, {"foot", s.foot},
                          {"target", {s.target.position.x(), s.target.position.y(), s.target.position.z(), s.target.yaw}},
                          {"t_begin", s.t_begin}, {"t_end", s.t_end}, {"observed", s.observed},
                          {"support_ok", s.support_ok}, {"support_error", num(s.support_error)},
                          {"min_zmp_margin", num(s.min_zmp_margin)},
                          {"truth_min_distance", num(s.truth_min_distance)},
                          {"perceived_min_distance", num(s.perceived_min_distance)}});
  return j;
}

int runPerceived(overstep::daemon::PerceivedWalkOptions& po, const std::string& json_path) {
  overstep::daemon::PerceivedWalkReport r;
  try {
    po.walk.scene = overstep::model::findData(po.walk.scene, "--scene").string();
    if (po.walk.control_file.empty()) po.walk.control_file = overstep::runtime::defaultControlFile(po.walk.robot);
    r = overstep::daemon::runPerceivedWalk(po);
  } catch (const std::exception& e) {
    std::cerr << "overstep walk: " << e.what() << "\n";
    return 2;
  }
  const auto& w = r.walk;
  std::printf("planned on perception, judged on truth: %d step(s) planned step by step, %d world update(s); "
              "%d overrun(s), %d safe stop(s), %d foothold(s) excluded\n",
              r.plans, r.world_updates, w.overruns, w.stop_steps, w.exclusions);
  std::printf("%5s %-6s %-8s %8s %8s %7s %9s %8s %10s %10s %8s\n", "step", "foot", "plan", "x", "y", "z", "observed",
              "support", "truth[m]", "seen[m]", "zmp[m]");
  for (const auto& s : r.steps) {
    if (!s.executed) continue;
    std::printf("%5d %-6s %-8.8s %8.3f %8.3f %7.3f %9s %8s %10.4f %10.4f %8.4f\n", s.index, s.foot.c_str(),
                s.plan_status.c_str(), s.target.position.x(), s.target.position.y(), s.target.position.z(),
                s.observed ? "yes" : "NO", s.support_ok ? "ok" : "NO", s.truth_min_distance, s.perceived_min_distance,
                s.min_zmp_margin);
  }
  for (const auto& p : w.planned_steps)
    if (!p.executed) std::printf("step %d not run: %s\n", p.index, p.message.c_str());
  std::printf("perception: %llu frames, %llu snapshots, %.2f ms per frame (max %.2f), render %.1f ms per frame; "
              "final world %zu obstacles, %zu surfaces\n",
              static_cast<unsigned long long>(r.frames), static_cast<unsigned long long>(r.snapshots), r.perception_ms_mean,
              r.perception_ms_max, r.render_ms_mean, r.final_obstacles, r.final_surfaces);
  std::printf("summary: %s%s%s | truth: min obstacle %.4f m, %d unsupported step(s) | perceived: min obstacle %.4f m | "
              "%d unobserved foothold(s) | min ZMP margin %.4f m, max task error %.3f mm, min joint margin %.4f rad, "
              "max v/vmax %.3f | goal error %.3f m | walk %.1f s simulated, %.1f s wall | clamps %llu/%llu\n",
              r.failure.empty() ? "" : r.failure.c_str(), r.failure.empty() ? "" : ": ", r.message.c_str(),
              r.truth_min_distance, r.unsupported_steps, r.perceived_min_distance, r.unobserved_steps, w.min_zmp_margin,
              w.max_task_error * 1e3, w.min_joint_margin, w.max_velocity_ratio, r.goal_error, r.walk_time, r.wall_time,
              static_cast<unsigned long long>(r.safety.position_clamps),
              static_cast<unsigned long long>(r.safety.velocity_clamps));
  if (!json_path.empty()) {
    std::ofstream f(json_path);
    if (!f) {
      std::cerr << "overstep walk: cannot write " << json_path << "\n";
      return 1;
    }
    f << toJson(r).dump(2) << "\n";
  }
  return r.ok ? 0 : 1;
}
#endif


/// --physics-trace: one row per physics sample (one per control cycle): the simulated robot (base,
/// inclination, soles, their lowest points, contact forces, CoPs, servo tracking) next to the
/// planned one — the controller's model posture q_M of the same cycle (its floating base follows
/// the pattern): its root and sole poses by forward kinematics.
void writePhysicsTrace(std::FILE* f, const WalkReport& r, const std::string& robot,
                       const overstep::sim::MujocoParams& params) {
  namespace om = overstep::model;
  const om::Model m = om::loadRobot(robot);
  om::Data d(m);
  const int root = m.nBaseJoints();
  const int sole[2] = {m.findFrame(params.left_sole), m.findFrame(params.right_sole)};
  std::fprintf(f, "t,base_x,base_y,base_z,inclination,base_roll,base_pitch,l_x,l_y,l_z,l_yaw,l_roll,l_pitch,l_bottom,"
                  "r_x,r_y,r_z,r_yaw,r_roll,r_pitch,r_bottom,l_force,l_toe_force,r_force,r_toe_force,cop_x,cop_y,"
                  "sensor_cop_x,sensor_cop_y,l_cop_x,l_cop_y,r_cop_x,r_cop_y,other_force,track_err,worst_joint,saturated,"
                  "contacts,constraints,solver_iterations,l_sensor_force,r_sensor_force,"
                  "plan_base_x,plan_base_y,plan_base_z,plan_base_roll,plan_base_pitch,plan_l_x,plan_l_y,plan_l_z,"
                  "plan_l_roll,plan_l_pitch,plan_r_x,plan_r_y,plan_r_z,plan_r_roll,plan_r_pitch\n");
  std::size_t j = 0;
  for (const auto& s : r.physics_samples) {
    std::fprintf(f,
                 "%.4f,%.5f,%.5f,%.5f,%.5f,%.5f,%.5f,%.5f,%.5f,%.5f,%.4f,%.5f,%.5f,%.5f,%.5f,%.5f,%.5f,%.4f,%.5f,%.5f,"
                 "%.5f,%.1f,%.1f,%.1f,%.1f,%.5f,%.5f,%.5f,%.5f,%.5f,%.5f,%.5f,%.5f,%.1f,%.5f,%d,%d,%d,%d,%d,%.1f,%.1f",
                 s.t, s.base.x(), s.base.y(), s.base.z(), s.inclination, s.base_rp.x(), s.base_rp.y(), s.sole[0].x(),
                 s.sole[0].y(), s.sole[0].z(), s.sole_yaw[0], s.sole_rp[0].x(), s.sole_rp[0].y(), s.sole_bottom[0],
                 s.sole[1].x(), s.sole[1].y(), s.sole[1].z(), s.sole_yaw[1], s.sole_rp[1].x(), s.sole_rp[1].y(),
                 s.sole_bottom[1], s.normal_force[0], s.toe_force[0], s.normal_force[1], s.toe_force[1], s.cop.x(),
                 s.cop.y(), s.sensor_total_cop.x(), s.sensor_total_cop.y(), s.sensor_cop[0].x(), s.sensor_cop[0].y(),
                 s.sensor_cop[1].x(), s.sensor_cop[1].y(), s.other_contact_force, s.max_tracking_error,
                 s.worst_joint, s.saturated, s.contacts, s.constraints, s.solver_iterations, s.sensor_force[0],
                 s.sensor_force[1]);
    // The model posture nearest in time (reference time and physics time both start at the first cycle).
    while (j + 1 < r.posture_t.size() && std::abs(r.posture_t[j + 1] - s.t) <= std::abs(r.posture_t[j] - s.t)) ++j;
    if (j < r.posture_q.size() && sole[0] >= 0 && sole[1] >= 0) {
      om::forwardKinematics(m, d, r.posture_q[j]);
      om::updateFramePlacements(m, d);
      const om::Transform& b = d.link_pose[static_cast<std::size_t>(root)];
      const om::Vec3 brpy = om::matrixToRpy(b.R);
      std::fprintf(f, ",%.5f,%.5f,%.5f,%.5f,%.5f", b.p.x(), b.p.y(), b.p.z(), brpy.x(), brpy.y());
      for (int k = 0; k < 2; ++k) {
        const om::Transform T = om::framePose(m, d, sole[k]);
        const om::Vec3 rpy = om::matrixToRpy(T.R);
        std::fprintf(f, ",%.5f,%.5f,%.5f,%.5f,%.5f", T.p.x(), T.p.y(), T.p.z(), rpy.x(), rpy.y());
      }
    }
    std::fprintf(f, "\n");
  }
}

int runWalkCmd(int argc, char** argv) {
  overstep::runtime::WalkOptions opt;
  // One plan before the walk: give the anytime search room (walking.yaml's 50 ms is the
  // replanning budget of the running service).
  opt.planner_time_budget = 2.0;
  std::string json_path, svg_dir, mcap_path, goal, robot, local;
  bool perceive = false, no_evaluate = false;
  double watchdog = 0.0, estop = 0.0, activation = 0.0;
  overstep::cli::App app("walk", kDescription);
  app.add_option("--scene", opt.scene, "The scene file")->required()->type_name("SCENE.yaml");
  app.add_option("--goal", goal, "Goal pose (default: the scene's goal)")
      ->check(overstep::cli::goalValidator())
      ->type_name("X,Y,YAW");
  app.add_flag("--realtime", opt.realtime, "Run the control loop at 1 kHz wall clock");
  app.add_flag("--no-evaluate", no_evaluate, "Skip the kinematic evaluation and re-initialisation");
  app.add_option("--control", opt.control_file,
                 "Feedback gains, cost weights and evaluation limits (default: the robot's control.yaml)")
      ->type_name("FILE");
  app.add_option("--planner-budget", opt.planner_time_budget,
                 "The footstep planner's wall-clock budget of the plan made while standing (a large one\n"
                 "gives the same plan on any machine)")
      ->check(CLI::PositiveNumber)
      ->capture_default_str()
      ->type_name("SECONDS");
  app.add_option("--replan-budget", opt.replan_time_budget,
                 "The footstep planner's budget of each replanning while walking (default walking.yaml\n"
                 "receding.replan_time_budget)")
      ->check(CLI::PositiveNumber)
      ->type_name("SECONDS");
  app.add_option("--step-budget", opt.step_budget,
                 "A fixed planning budget of every step instead of T_step,k - receding.margin (0: every\n"
                 "step is late)")
      ->check(CLI::NonNegativeNumber)
      ->type_name("SECONDS");
  app.add_option("--method", opt.method,
                 "Predictive optimisation of every step (paper Algorithm 1): loc (evaluation only), par\n"
                 "(step parameters), nul (nullspace input), com (both); default: the control file's\n"
                 "optimization.method")
      ->check([](const std::string& v) {
        return v == "loc" || v == "par" || v == "nul" || v == "com" ? std::string()
                                                                  : std::string("--method needs loc, par, nul or com");
      })
      ->type_name("METHOD");
  app.add_option("--json", json_path, "Write the report as JSON")->type_name("FILE");
  app.add_option("--svg", svg_dir, "Write DIR/walk_costs.svg and DIR/walk_distances.svg")->type_name("DIR");
  app.add_option("--mcap", mcap_path,
                 "Record the walk with the channels of overstepd's live stream (posed collision model,\n"
                 "balance, plan, costs, each step's integrated cost, scene) for the dashboard, Foxglove or\n"
                 "Lichtblick")
      ->type_name("FILE");
  app.add_option("--hardware", opt.hardware,
                 "sim (the simulated servo), udp (a robot over control/UDP_PROTOCOL.md) or mujoco (physics)")
      ->check(CLI::Validator(
          [](std::string& v) {
            return v == "sim" || v == "udp" || v == "mujoco" ? std::string() : std::string("--hardware needs sim, udp or mujoco");
          },
          "sim|udp|mujoco"))
      ->capture_default_str();
  bool physics = false, no_stabilize = false;
  app.add_flag("--physics", physics, "Run on the physics backend (--hardware mujoco) and judge the walk in physics");
  app.add_flag("--no-stabilize", no_stabilize, "Switch the walking stabilisation off (control file `stabilizer:`)");
  std::string physics_trace;
  app.add_option("--physics-trace", physics_trace,
                 "--physics: write the physics samples (one per control cycle: base, inclination, soles,\n"
                 "contact forces, CoPs) as CSV")
      ->type_name("FILE");
  app.add_option("--physics-stiffness", opt.physics.stiffness, "--physics: joint servo stiffness kp [N m/rad]")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app.add_option("--physics-damping", opt.physics.damping, "--physics: joint servo damping kd [N m s/rad]")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  app.add_option("--physics-integral-time", opt.physics.integral_time,
                 "--physics: integral time T_i of the joint servos' integral action [s] (0: PD servos)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  app.add_option("--physics-contact-debounce", opt.physics_limits.contact_debounce,
                 "--physics judge: a foot's F/T contact is lost only after its force stayed below the\n"
                 "lower threshold this long [s] (0: every crossing of the hysteresis counts)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  app.add_option("--physics-mass-scale", opt.physics.mass_scale,
                 "--physics: every simulated link's mass and inertia x this (the controller keeps its model)")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  std::vector<double> com_offset, push;
  app.add_option("--physics-com-offset", com_offset,
                 "--physics: X Y Z [m]: the simulated upper body's CoM moved (the controller keeps its model)")
      ->expected(3);
  app.add_option("--physics-push", push,
                 "--physics: T FX FY FZ DURATION: a push (N, world) at the pelvis from T s on for DURATION s")
      ->expected(5);
  app.add_option("--robot", robot, "udp: the robot's address (default 127.0.0.1:50100)")
      ->check(CLI::Validator(
          [](std::string& v) {
            overstep::control::UdpEndpoint e;
            return parseEndpoint(v.c_str(), e, false) ? std::string() : std::string("--robot needs HOST[:PORT]");
          },
          "HOST[:PORT]"));
  app.add_option("--local", local, "udp: the local address (default 0.0.0.0:50101)")
      ->check(CLI::Validator(
          [](std::string& v) {
            overstep::control::UdpEndpoint e;
            return parseEndpoint(v.c_str(), e, true) ? std::string() : std::string("--local needs [HOST:]PORT");
          },
          "[HOST:]PORT"));
  app.add_option("--watchdog-timeout", watchdog, "State older than this holds the last posture (default 0.02)")
      ->check(CLI::PositiveNumber)
      ->type_name("SECONDS");
  app.add_option("--estop-timeout", estop, "State older than this latches the e-stop (default 0.1)")
      ->check(CLI::PositiveNumber)
      ->type_name("SECONDS");
  app.add_option("--activation-timeout", activation, "udp: activation waits this long for the first state (default 1)")
      ->check(CLI::PositiveNumber)
      ->type_name("SECONDS");
  app.add_flag("--perceive", perceive, "Perception in the loop, judged on truth (see above)");
#ifdef OVERSTEP_HAVE_PERCEPTION
  overstep::daemon::PerceivedWalkOptions po;
  app.add_option("--camera-rate", po.camera_rate, "--perceive: head camera frames per second")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app.add_option("--camera-scale", po.camera_scale, "--perceive: image size relative to robot.yaml's")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app.add_option("--seed", po.seed, "--perceive: seed of the depth noise")->capture_default_str();
  app.add_option("--max-time", po.max_time, "--perceive: simulated time limit")
      ->check(CLI::PositiveNumber)
      ->capture_default_str()
      ->type_name("SECONDS");
  app.add_option("--evaluation-budget", opt.evaluation_time_budget,
                 "The kinematic evaluation's budget per step (a large one: load-independent)")
      ->check(CLI::PositiveNumber)
      ->type_name("SECONDS");
  bool async = false;
  app.add_flag("--async", async, "--perceive: perception on its own clock (default: every frame before the walk goes on)");
  app.add_option("--perception-params", po.perception_params, "--perceive: perception parameters")->type_name("FILE");
#endif
  if (auto rc = overstep::cli::parse(app, argc, argv)) return *rc;
  if (const auto g = overstep::cli::parseGoal(goal); !goal.empty() && g) {
    opt.goal_x = g->x;
    opt.goal_y = g->y;
    opt.goal_yaw = g->yaw;
    opt.has_goal = true;
  }
  opt.evaluate = !no_evaluate;
  if (!robot.empty()) parseEndpoint(robot.c_str(), opt.udp.remote, false);  // validated above
  if (!local.empty()) parseEndpoint(local.c_str(), opt.udp.local, true);
  if (watchdog > 0.0) opt.udp.state_timeout_ns = opt.state_hold_timeout_ns = static_cast<std::int64_t>(watchdog * 1e9);
  if (estop > 0.0) opt.state_estop_timeout_ns = static_cast<std::int64_t>(estop * 1e9);
  if (activation > 0.0) opt.udp.activation_timeout_ns = static_cast<std::int64_t>(activation * 1e9);
  if (!mcap_path.empty()) opt.posture_interval = 1.0 / 30.0;
  if (opt.state_estop_timeout_ns < opt.state_hold_timeout_ns) {
    std::cerr << "overstep walk: --estop-timeout must not be shorter than --watchdog-timeout\n";
    return 2;
  }
  if (physics) opt.hardware = "mujoco";
  if (com_offset.size() == 3) opt.physics.com_offset = Eigen::Vector3d(com_offset[0], com_offset[1], com_offset[2]);
  if (push.size() == 5) {
    opt.physics.push_time = push[0];
    opt.physics.push_force = Eigen::Vector3d(push[1], push[2], push[3]);
    opt.physics.push_duration = push[4];
  }
  if (!physics_trace.empty()) opt.posture_interval = 1e-3;  // the planned poses of the trace
  opt.allow_stabilizer = !no_stabilize;
  opt.physics_trace = !physics_trace.empty();
  if (opt.hardware == "udp") opt.realtime = true;  // a real robot lives on the wall clock
  if (perceive) {
#ifdef OVERSTEP_HAVE_PERCEPTION
    po.synchronous = !async;
    po.walk = opt;
    return runPerceived(po, json_path);
#else
    std::cerr << "overstep walk: --perceive needs a build with perception/\n";
    return 2;
#endif
  }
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
  std::printf("pattern: multi-body ZMP margin %.4f m along the IK model of the evaluated horizon patterns\n",
              r.pattern_min_zmp_margin);
  std::printf("receding horizon: %zu steps planned while walking, planning median %.1f ms, max %.1f ms, smallest "
              "budget %.1f ms, %d overrun(s), %d safe stop(s), %d foothold(s) excluded\n",
              r.planned_steps.size() > 0 ? r.planned_steps.size() - 1 : 0, r.step_planning_p50 * 1e3,
              r.step_planning_max * 1e3, std::isfinite(r.step_budget_min) ? r.step_budget_min * 1e3 : 0.0, r.overruns,
              r.stop_steps, r.exclusions);
  for (const auto& p : r.planned_steps)
    if (!p.executed) std::printf("step %d not run: %s\n", p.index, p.message.c_str());
  std::printf("%5s %-6s %-13s %8s %8s %6s %6s %9s", "step", "foot", "kind", "plan[ms]", "bdgt[ms]", "dz0", "dz",
              "int L_y");
  for (const auto& n : r.term_names) std::printf(" %12.12s", n.c_str());
  std::printf(" %8s %8s %8s %-15s %6s %8s %8s %8s %8s  verdicts\n", "self[m]", "obs[m]", "jmarg", "joint", "v/vmax",
              "task[mm]", "zmp[m]", "rca[m]", "dqd[r/s]");
  // (the joint with the smallest margin is printed after jmarg)
  for (const auto& s : r.steps) {
    const bool is_step = s.index >= 0 && s.kind != "settle";
    std::printf("%5d %-6s %-13s %8.1f %8.1f %6.3f %6.3f %9.4f", s.index, s.foot.c_str(), s.kind.c_str(),
                is_step ? s.planning_time * 1e3 : 0.0, is_step && std::isfinite(s.budget) ? s.budget * 1e3 : 0.0,
                s.initial.dz_step, s.final_params.dz_step, s.exec.integrated_L);
    for (Eigen::Index i = 0; i < s.exec.integrated_terms.size(); ++i) std::printf(" %12.5f", s.exec.integrated_terms[i]);
    const std::string jn = jointName(r, s.exec.min_margin_joint);
    std::printf(" %8.4f %8.4f %8.4f %-15s %6.3f %8.4f %8.4f %8.4f %8.3f ", finiteOr(s.exec.min_self_distance, INFINITY),
                finiteOr(s.exec.min_obstacle_distance, INFINITY), s.exec.min_joint_margin, jn.c_str(), s.exec.max_velocity_ratio,
                s.exec.max_task_error * 1e3, s.min_zmp_margin, s.exec.max_rca_offset, s.max_velocity_step);
    for (const auto& v : s.verdicts)
      std::printf(" [%d:%s%s%s]", v.attempt, overstep::planning::reasonsToString(v.reasons).c_str(),
                  v.reinit.empty() ? "" : " -> ", v.reinit.c_str());
    std::printf("\n");
  }
  if (r.physics) {
    const auto& v = r.physics_verdict;
    std::printf("physics%s: %s | %.2f s simulated, base >= %.3f m above the lower sole, inclination <= %.3f rad, "
                "slip %.1f mm, landing %.1f mm off (%d touch-downs, %d re-contacts), CoP margin %.1f mm (%d samples outside; contact solver's %.1f mm), peak "
                "foot force %.2f x weight\n",
                r.stabilized ? " (stabilised)" : "", v.message.c_str(), v.duration, v.min_base_height, v.max_inclination,
                v.max_slip * 1e3, std::isfinite(v.max_landing_error) ? v.max_landing_error * 1e3 : 0.0, v.touchdowns, v.recontacts,
                std::isfinite(v.min_cop_margin) ? v.min_cop_margin * 1e3 : 0.0, v.cop_outside,
                std::isfinite(v.min_solver_cop_margin) ? v.min_solver_cop_margin * 1e3 : 0.0, v.max_force_ratio);
  }
  if (!physics_trace.empty()) {
    std::FILE* f = std::fopen(physics_trace.c_str(), "w");
    if (f == nullptr) {
      std::cerr << "overstep walk: cannot write " << physics_trace << "\n";
      return 2;
    }
    writePhysicsTrace(f, r, opt.robot, opt.physics);
    std::fclose(f);
  }
  // Predictive optimisation per step: what the optimiser did, predicted against executed cost.
  double executed_total = 0.0;
  for (const auto& s : r.steps)
    if (s.index >= 0) executed_total += s.exec.integrated_L;
  for (const auto& p : r.planned_steps) {
    const auto& o = p.optimization;
    if (!o.attempted) continue;
    double executed = NAN;
    for (const auto& s : r.steps)
      if (s.index == p.index && s.kind != "settle") executed = s.exec.integrated_L;
    std::printf("optimisation %s step %d: %d iteration(s) (estimated %d), model J %.4f -> %.4f, controller %.4f -> "
                "%.4f %s, executed %.4f, %.1f ms of %.1f ms (%s)\n",
                o.method.c_str(), p.index, o.iterations, o.estimated_iterations, o.predicted_before, o.predicted_after,
                o.cost_evaluated, o.cost_candidate, o.improved ? "handed over" : "kept the evaluated step", executed,
                o.seconds * 1e3, std::isfinite(o.budget) ? o.budget * 1e3 : 0.0, o.stop.c_str());
  }
  std::printf("executed cost: int L_y over the walk %.4f (method %s)\n", executed_total,
              opt.method.empty() ? "of the control file" : opt.method.c_str());
  std::printf("summary: %s | min self %.4f m, min obstacle %.4f m, min joint margin %.4f rad, max v/vmax %.3f, "
              "max task error %.3f mm, min ZMP margin %.4f m, max one-cycle q̇ step %.3f rad/s (%s, t %.3f s), feet off "
              "plan %.4f m, re-initialised %d, infeasible %d, safety clamps %llu/%llu, missed cycles %llu\n",
              r.message.c_str(), r.min_self_distance, r.min_obstacle_distance, r.min_joint_margin, r.max_velocity_ratio,
              r.max_task_error * 1e3, r.min_zmp_margin, r.max_velocity_step, jointName(r, r.velocity_step_joint).c_str(),
              std::isfinite(r.velocity_step_t) ? r.velocity_step_t : 0.0, r.goal_error, r.reinitialised_steps,
              r.infeasible_steps,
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

OVERSTEP_COMMAND("walk", "plan, evaluate and walk a scene with the sim robot (or a udp robot) at 1 kHz", runWalkCmd);
