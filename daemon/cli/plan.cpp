// `overstep plan`: footstep plan + walking pattern + multi-body ZMP check on a scene, with the
// walking pipeline of `overstep walk` and overstepd (runtime/pipeline.hpp) without evaluation.
#include <nlohmann/json.hpp>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <fstream>
#include <memory>
#include <string>
#include <vector>

#include "args.hpp"
#include "command.hpp"
#include "overstep/model/data_path.hpp"
#include "overstep/runtime/pipeline.hpp"
#include "overstep/sim/scene.hpp"
#include "overstep/viz/gait_svg.hpp"

namespace {

using namespace overstep;
using namespace overstep::planning;

nlohmann::json footholdJson(const Foothold& f) {
  return {{"foot", toString(f.foot)},
          {"position", {f.position.x(), f.position.y(), f.position.z()}},
          {"yaw", f.yaw},
          {"surface_id", f.surface_id}};
}

/// What `overstep plan` plans on: the scene (its ground truth is the world), the goal, the pipeline.
struct PlanInputs {
  sim::Scene scene;
  std::vector<model::StepSurface> surfaces;
  std::vector<model::Obstacle> obstacles;
  double gx = 0, gy = 0, gyaw = 0;
  Stance start;
  FootstepGoal goal;
  std::unique_ptr<runtime::WalkPipeline> pipeline;
};

/// Loads scene, goal and the walking pipeline; 0 or the exit code (message printed).
int loadInputs(const std::string& scene_path, const std::string& goal_str, const std::string& robot,
               const std::string& walking_path, double budget, PlanInputs& in) {
  try {
    in.scene = sim::loadScene(model::findData(scene_path, "--scene").string());
    in.gx = in.scene.goal.x;
    in.gy = in.scene.goal.y;
    in.gyaw = in.scene.goal.yaw;
    if (!goal_str.empty()) {
      const auto g = cli::parseGoal(goal_str);  // validated by the option already
      in.gx = g->x;
      in.gy = g->y;
      in.gyaw = g->yaw;
    }
    runtime::WalkOptions o;
    o.robot = robot;
    o.walking_file = walking_path;
    o.planner_time_budget = budget;
    o.control_file = runtime::defaultControlFile(robot);
    runtime::World world = runtime::sceneWorld(in.scene);
    in.surfaces = world.surfaces;
    in.obstacles = world.obstacles;
    in.pipeline = std::make_unique<runtime::WalkPipeline>(o, std::move(world));
  } catch (const std::exception& e) {
    std::fprintf(stderr, "overstep plan: %s\n", e.what());
    return 2;
  }
  const auto& st = in.scene.start;
  in.start = in.pipeline->standingAt(st.x, st.y, st.yaw, in.scene.heightAt(st.x, st.y));
  in.goal = FootstepGoal::pose(in.gx, in.gy, in.gyaw);
  return 0;
}

void printPlan(const PlanInputs& in, const FootstepPlan& plan) {
  std::printf("scene %s: goal (%.3f, %.3f, %.3f)\n", in.scene.name.c_str(), in.gx, in.gy, in.gyaw);
  std::printf("plan: %s (%s)\n", toString(plan.status), plan.message.c_str());
  std::printf("planning time %.2f ms (first solution %.2f ms), expansions %d, successors %d, foothold checks %d, "
              "passes %d, final weight %.2f, cost %.3f\n",
              plan.stats.time * 1e3, plan.stats.first_solution_time * 1e3, plan.stats.expansions, plan.stats.generated,
              plan.stats.foothold_checks, plan.stats.passes, plan.stats.final_weight, plan.stats.cost);
  std::printf("%4s %-5s %8s %8s %8s %7s %6s %7s %6s %6s %-10s %s\n", "#", "foot", "x", "y", "z", "yaw", "T", "dz", "dy",
              "H_cog", "kind", "p_SF (phase:progress,lateral,height,rise)");
  for (std::size_t i = 0; i < plan.steps.size(); ++i) {
    const auto& s = plan.steps[i];
    std::string psf;
    for (const auto& p : s.p_sf) {
      char b[96];
      std::snprintf(b, sizeof b, " %.2f:%.2f,%.2f,%.2f,%.2f", p.phase, p.progress, p.lateral, p.height, p.rise);
      psf += b;
    }
    std::printf("%4zu %-5s %8.3f %8.3f %8.3f %7.3f %6.2f %7.3f %6.3f %6.3f %-10s%s\n", i + 1, toString(s.target.foot),
                s.target.position.x(), s.target.position.y(), s.target.position.z(), s.target.yaw, s.t_step, s.dz_step,
                s.dy, s.h_cog, toString(s.kind), psf.c_str());
  }
}

void printPattern(const WalkingPattern& pattern, const WalkingConfig& config, const runtime::LegPlan& lp, bool zmp_check) {
  std::printf("walking pattern: %.2f s, %zu samples at %.0f Hz, generated in %.2f ms; three-mass ZMP - CoP max "
              "%.4f m rms %.4f m\n",
              pattern.duration(), pattern.samples().size(), config.pattern.control_rate,
              pattern.stats().generation_time * 1e3, pattern.stats().model_zmp_error_max,
              pattern.stats().model_zmp_error_rms);
  if (!zmp_check) return;
  const ZmpFeedbackResult& fb = lp.balance;
  const ZmpReport& zmp = fb.report;
  if (!fb.pass_rms.empty())
    std::printf("multi-body ZMP feedback: %d passes in %.1f ms; before: min margin %.4f m, ZMP - CoP max %.4f m "
                "rms %.4f m\n",
                fb.iterations, fb.time * 1e3, fb.pass_margin.front(), fb.pass_max.front(), fb.pass_rms.front());
  std::printf("multi-body ZMP: %s; min margin %.4f m at t = %.2f s (required %.3f m); ZMP - CoP max %.4f m rms "
              "%.4f m; ZMP - three-mass max %.4f m; IK task error max %.2e m\n",
              zmp.feasible ? "feasible" : "NOT feasible", zmp.min_margin, zmp.t_min_margin, zmp.required_margin,
              zmp.max_error, zmp.rms_error, zmp.max_error_model, zmp.max_task_error);
}

nlohmann::json planJson(const PlanInputs& in, const runtime::LegPlan& lp, bool zmp_check) {
  const FootstepPlan& plan = lp.plan;
  nlohmann::json j;
  j["scene"] = in.scene.name;
  j["goal"] = {in.gx, in.gy, in.gyaw};
  j["status"] = toString(plan.status);
  j["message"] = plan.message;
  j["stats"] = {{"time_s", plan.stats.time},
                {"first_solution_time_s", plan.stats.first_solution_time},
                {"expansions", plan.stats.expansions},
                {"generated", plan.stats.generated},
                {"foothold_checks", plan.stats.foothold_checks},
                {"passes", plan.stats.passes},
                {"final_weight", plan.stats.final_weight},
                {"cost", plan.stats.cost}};
  j["start"] = {footholdJson(plan.start.left), footholdJson(plan.start.right)};
  nlohmann::json steps = nlohmann::json::array();
  for (const auto& s : plan.steps) {
    nlohmann::json psf = nlohmann::json::array();
    for (const auto& p : s.p_sf)
      psf.push_back({{"phase", p.phase}, {"progress", p.progress}, {"lateral", p.lateral}, {"height", p.height}, {"rise", p.rise}});
    steps.push_back({{"foothold", footholdJson(s.target)},
                     {"t_step", s.t_step},
                     {"dz_step", s.dz_step},
                     {"dy", s.dy},
                     {"h_cog", s.h_cog},
                     {"p_sf", psf},
                     {"kind", toString(s.kind)},
                     {"obstacle_id", s.obstacle_id}});
  }
  j["steps"] = steps;
  if (lp.pattern) {
    const WalkingPattern& pattern = *lp.pattern;
    j["pattern"] = {{"duration_s", pattern.duration()},
                    {"generation_time_s", pattern.stats().generation_time},
                    {"model_zmp_error_max", pattern.stats().model_zmp_error_max},
                    {"model_zmp_error_rms", pattern.stats().model_zmp_error_rms}};
  }
  if (lp.pattern && zmp_check) {
    const ZmpReport& zmp = lp.balance.report;
    j["zmp"] = {{"feasible", zmp.feasible},        {"min_margin", zmp.min_margin},
                {"t_min_margin", zmp.t_min_margin}, {"required_margin", zmp.required_margin},
                {"max_error", zmp.max_error},       {"rms_error", zmp.rms_error},
                {"max_error_model", zmp.max_error_model}, {"max_task_error", zmp.max_task_error}};
  }
  return j;
}

void writeSvgs(const PlanInputs& in, const runtime::LegPlan& lp, bool zmp_check, const std::string& svg_path) {
  const ZmpReport* zmp = lp.pattern && zmp_check ? &lp.balance.report : nullptr;
  viz::drawPlanTopView(in.surfaces, in.obstacles, lp.plan, in.pipeline->walkingConfig(), lp.pattern.get(), zmp,
                  "overstep plan: " + in.scene.name + " (" + toString(lp.plan.status) + ")")
      .save(svg_path);
  std::printf("wrote %s\n", svg_path.c_str());
  if (!lp.pattern) return;
  std::string base = svg_path;
  if (base.size() > 4 && base.substr(base.size() - 4) == ".svg") base.resize(base.size() - 4);
  for (int axis = 0; axis < 2; ++axis) {
    const std::string p = base + (axis == 0 ? "_x.svg" : "_y.svg");
    viz::plotCopZmp(*lp.pattern, zmp, axis).save(p);
    std::printf("wrote %s\n", p.c_str());
  }
}

/// 0 plan found and dynamically feasible, 1 no plan or infeasible, 2 bad start, goal or world.
int exitCode(const FootstepPlan& plan, const runtime::LegPlan& lp, bool zmp_check) {
  switch (plan.status) {
    case PlanStatus::Success: break;
    case PlanStatus::Partial:
    case PlanStatus::Unreachable: return 1;
    default: return 2;
  }
  if (lp.pattern && zmp_check && !lp.balance.report.feasible) return 1;
  return 0;
}

int runPlan(int argc, char** argv) {
  std::string scene_path, robot = "lola", walking_path, json_path, svg_path, goal_str;
  double budget = 0.0;
  bool zmp_check = true;
  bool no_zmp = false;
  cli::App app(
      "plan",
      "Plans footsteps from the scene's start to the goal (default: the scene's goal) on the scene's\n"
      "ground truth, generates the walking pattern, runs the robot's IK along it and checks the\n"
      "multi-body ZMP. Prints every step's p_wp, the planning time and expansions.\n"
      "Exit codes: 0 plan found and dynamically feasible, 1 no plan or infeasible, 2 bad usage or input.");
  app.add_option("--scene", scene_path, "The scene file")->required()->type_name("SCENE.yaml");
  app.add_option("--goal", goal_str, "Goal pose of the robot (default: the scene's goal)")->check(cli::goalValidator())->type_name("X,Y,YAW");
  app.add_option("--robot", robot, "Robot name or path")->capture_default_str()->type_name("NAME|PATH");
  app.add_option("--walking", walking_path, "Walking configuration instead of the robot's walking.yaml")->type_name("FILE");
  app.add_option("--budget", budget, "Planner wall-clock budget")->check(CLI::PositiveNumber)->type_name("SECONDS");
  app.add_flag("--no-zmp", no_zmp, "Skip the multi-body ZMP check");
  app.add_option("--json", json_path, "Write the plan as JSON")->type_name("FILE");
  app.add_option("--svg", svg_path, "Write the top view to FILE and the CoM/CoP/ZMP curves to FILE_x.svg, FILE_y.svg")
      ->type_name("FILE");
  if (auto rc = cli::parse(app, argc, argv)) return *rc;
  zmp_check = !no_zmp;
  PlanInputs in;
  if (const int rc = loadInputs(scene_path, goal_str, robot, walking_path, budget, in); rc != 0) return rc;
  runtime::LegOptions leg;
  leg.evaluate = false;
  leg.balance = zmp_check;
  const Eigen::Vector3d free_com = Eigen::Vector3d::Constant(NAN);
  const runtime::LegPlan lp = in.pipeline->planLeg(in.start, in.goal, free_com, {}, leg);
  const FootstepPlan& plan = lp.plan;
  printPlan(in, plan);
  if (lp.failed_stage == "evaluation") {
    std::fprintf(stderr, "overstep plan: walking pattern: %s\n", lp.message.c_str());
    return 1;
  }
  if (lp.pattern) printPattern(*lp.pattern, in.pipeline->walkingConfig(), lp, zmp_check);
  try {
    if (!json_path.empty()) {
      std::ofstream out(json_path);
      out << planJson(in, lp, zmp_check).dump(2) << "\n";
      if (!out) throw std::runtime_error("cannot write " + json_path);
      std::printf("wrote %s\n", json_path.c_str());
    }
    if (!svg_path.empty()) writeSvgs(in, lp, zmp_check, svg_path);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "overstep plan: %s\n", e.what());
    return 1;
  }
  return exitCode(plan, lp, zmp_check);
}

}  // namespace

OVERSTEP_COMMAND("plan", "plan footsteps and the walking pattern on a scene, check the multi-body ZMP", runPlan);
