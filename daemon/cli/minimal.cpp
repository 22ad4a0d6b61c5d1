// overstep minimal — the minimal scenario of paper §3.2: runs local control, parameter, nullspace
// and combined optimisation, prints Table 1, optionally writes JSON and the SVG figures 5 and 6.
#include <nlohmann/json.hpp>

#include <cstdio>
#include <cstring>
#include <fstream>
#include <iostream>
#include <string>
#include <vector>

#include "args.hpp"
#include "command.hpp"
#include "minimal_plots.hpp"
#include "overstep/planning/minimal_scenario.hpp"
#include "overstep/model/data_path.hpp"
#include "overstep/viz/svg.hpp"

namespace {

using overstep::planning::Method;
using overstep::planning::MethodResult;
namespace svg = overstep::viz::svg;

void drawSnapshots(overstep::planning::MinimalScenario& sc, const std::vector<MethodResult>& res,
                   const std::string& path) {
  const MethodResult* loc = nullptr;
  const MethodResult* com = nullptr;
  for (const auto& r : res) {
    if (r.method == Method::Local) loc = &r;
    if (r.method == Method::Combined) com = &r;
  }
  std::vector<const MethodResult*> panels;
  if (loc) panels.push_back(loc);
  if (com) panels.push_back(com);
  if (panels.empty()) panels.push_back(&res.front());
  const double width = 1.9;  // metres per panel
  svg::SvgDocument doc(-0.3, -0.3 + width * static_cast<double>(panels.size()), -0.7, 1.5, 260.0);
  const auto& cfg = sc.config();
  const double radius = 0.04;
  for (std::size_t pi = 0; pi < panels.size(); ++pi) {
    const MethodResult& r = *panels[pi];
    const Eigen::Vector2d off(width * static_cast<double>(pi), 0.0);
    doc.text(off + Eigen::Vector2d(-0.25, 1.42),
             std::string(overstep::planning::methodName(r.method)) + "  p = " + std::to_string(r.p).substr(0, 5) +
                 "  J = " + std::to_string(r.total).substr(0, 6),
             14.0);
    for (const auto& o : cfg.obstacles) {
      overstep::model::Ssv s = o;
      for (auto& pt : s.p) pt.x() += off.x();
      doc.ssv(s, svg::View::Side, svg::Style{"#c55a11", "#f4b183", 1.0, 0.9, ""});
    }
    // desired path
    const std::vector<Eigen::Vector2d> path_pts{cfg.w1 + off, Eigen::Vector2d(r.p * cfg.p_unit, cfg.w2_z) + off,
                                                cfg.w3 + off};
    doc.polyline(path_pts, svg::Style{"#7f7f7f", "none", 1.5, 1.0, "6,4"});
    const int N = static_cast<int>(r.trajectory.q.cols()) - 1;
    const int snaps = 9;
    for (int s = 0; s < snaps; ++s) {
      const int k = N * s / (snaps - 1);
      auto pts = sc.armPoints(r.trajectory.q.col(k));
      const double shade = 0.25 + 0.75 * s / (snaps - 1.0);
      svg::Style st{"#1f4e79", "#9dc3e6", 0.8, shade, ""};
      for (std::size_t i = 1; i + 1 < pts.size(); ++i) doc.capsule(pts[i - 1] + off, pts[i] + off, radius, st);
    }
    // end-effector trace
    std::vector<Eigen::Vector2d> trace;
    for (int k = 0; k <= N; ++k) trace.push_back(sc.endEffector(r.trajectory.q.col(k)) + off);
    doc.polyline(trace, svg::Style{"#2e7d32", "none", 1.5, 1.0, ""});
  }
  doc.title("Fig. 5: snapshots, local control (left) vs combined optimisation (right)");
  doc.save(path);
}

int runMinimal(int argc, char** argv) {
  std::string method = "all", json_path, svg_dir;
  std::string config = "scenarios/minimal.yaml";  // looked up as model/data_path.hpp says
  overstep::cli::App app(
      "minimal",
      "Runs the minimal scenario (paper §3.2) and prints Table 1: p, the integrated cost terms and the\n"
      "total, with iterations and time per method.");
  app.add_option("--method", method, "Optimisation method")
      ->check(CLI::IsMember({"loc", "par", "nul", "com", "all"}))
      ->capture_default_str();
  app.add_option("--config", config, "Scenario file (looked up in the data directories)")->capture_default_str()->type_name("FILE");
  app.add_option("--json", json_path, "Write the results as JSON")->type_name("FILE");
  app.add_option("--svg", svg_dir,
                 "Write DIR/minimal_cost.svg (Fig. 6, total cost over time) and DIR/minimal_snapshots.svg\n"
                 "(Fig. 5, the arm under local control vs combined optimisation)")
      ->type_name("DIR");
  if (auto rc = overstep::cli::parse(app, argc, argv)) return *rc;
  std::vector<Method> methods;
  try {
    if (method == "all") {
      methods = {Method::Local, Method::Parameter, Method::Nullspace, Method::Combined};
    } else {
      methods = {overstep::planning::parseMethod(method)};
    }
  } catch (const std::exception& e) {
    std::cerr << "overstep minimal: " << e.what() << "\n";
    return 2;
  }
  std::unique_ptr<overstep::planning::MinimalScenario> sc;
  try {
    sc = std::make_unique<overstep::planning::MinimalScenario>(overstep::planning::loadMinimalScenario(overstep::model::findData(config, "--config").string()));
  } catch (const std::exception& e) {
    std::cerr << "overstep minimal: " << e.what() << "\n";
    return 2;
  }
  std::vector<MethodResult> results;
  try {
    for (Method m : methods) results.push_back(sc->run(m));
  } catch (const std::exception& e) {
    std::cerr << "overstep minimal: " << e.what() << "\n";
    return 1;
  }

  const auto& cfg = sc->config();
  std::printf("minimal scenario (%s): robot %s, %d nodes of dt = %.3f s, reference p = %.2f (x of w2 = p * %.3g m)\n",
              cfg.source.c_str(), sc->robot().name().c_str(), sc->shooting(overstep::planning::InputMode::OpenLoop).nodes(),
              cfg.dt, cfg.p_reference, cfg.p_unit);
  std::printf("%-4s %8s %9s %9s %12s %12s %9s %10s %6s %9s %9s %9s  %s\n", "", "p", "L_vel", "L_cmf",
              "L_coll,self", "L_coll,obs", "L_jl", "total", "iter", "time[ms]", "e_w3[mm]", "d_min[m]", "stop");
  for (const auto& r : results) {
    std::printf("%-4s %8.2f %9.4f %9.4f %12.4f %12.4f %9.4f %10.4f %6d %9.1f %9.4f %9.4f  %s\n",
                overstep::planning::methodName(r.method), r.p, r.termIntegral("velocity"),
                r.termIntegral("comfort"), r.termIntegral("self_collision"),
                r.termIntegral("obstacle_collision"), r.termIntegral("joint_limits"), r.total,
                r.report.iterations, 1e3 * r.seconds, 1e3 * r.error_w3, r.min_obstacle_distance,
                overstep::planning::toString(r.report.reason));
  }
  for (const auto& r : results) {
    std::printf("%s: %d rollouts (%.1f us each), %d gradients (%.1f us each), e_w1 = %.3g mm, e_w2 = %.3g mm\n",
                overstep::planning::methodName(r.method), r.report.rollouts, 1e6 * r.report.mean_rollout_seconds,
                r.report.gradients, 1e6 * r.report.mean_gradient_seconds, 1e3 * r.error_w1, 1e3 * r.error_w2);
  }

  if (!json_path.empty()) {
    nlohmann::json j;
    j["config"] = cfg.source;
    j["dt"] = cfg.dt;
    j["p_reference"] = cfg.p_reference;
    for (const auto& r : results) {
      nlohmann::json m;
      m["method"] = overstep::planning::methodName(r.method);
      m["p"] = r.p;
      m["total"] = r.total;
      for (std::size_t i = 0; i < r.term_names.size(); ++i) {
        m["integrals"][r.term_names[i]] = r.term_integrals(static_cast<Eigen::Index>(i));
      }
      m["iterations"] = r.report.iterations;
      m["rollouts"] = r.report.rollouts;
      m["gradients"] = r.report.gradients;
      m["seconds"] = r.seconds;
      m["mean_rollout_seconds"] = r.report.mean_rollout_seconds;
      m["mean_gradient_seconds"] = r.report.mean_gradient_seconds;
      m["stop"] = overstep::planning::toString(r.report.reason);
      m["cost_history"] = r.report.cost_history;
      m["step_history"] = r.report.step_history;
      m["gradient_norm_history"] = r.report.gradient_norm_history;
      m["error_w1_m"] = r.error_w1;
      m["error_w2_m"] = r.error_w2;
      m["error_w3_m"] = r.error_w3;
      m["min_obstacle_distance_m"] = r.min_obstacle_distance;
      m["running_cost"] = std::vector<double>(r.trajectory.running.data(),
                                              r.trajectory.running.data() + r.trajectory.running.size());
      for (Eigen::Index k = 0; k < r.trajectory.q.cols(); k += 25) {
        nlohmann::json pts;
        for (const auto& x : sc->armPoints(r.trajectory.q.col(k))) pts.push_back({x.x(), x.y()});
        m["arm_snapshots"].push_back({{"t", cfg.times.front() + cfg.dt * static_cast<double>(k)}, {"points", pts}});
      }
      j["methods"].push_back(m);
    }
    std::ofstream f(json_path);
    f << j.dump(2) << "\n";
    if (!f) {
      std::cerr << "overstep minimal: cannot write " << json_path << "\n";
      return 1;
    }
  }
  if (!svg_dir.empty()) {
    try {
      overstep::cli::minimalCostPlot(cfg, results, "Fig. 6: total cost over time").save(svg_dir + "/minimal_cost.svg");
      drawSnapshots(*sc, results, svg_dir + "/minimal_snapshots.svg");
    } catch (const std::exception& e) {
      std::cerr << "overstep minimal: " << e.what() << "\n";
      return 1;
    }
  }
  return 0;
}

}  // namespace

OVERSTEP_COMMAND("minimal", "run the minimal scenario of paper §3.2 (Table 1, Fig. 5, Fig. 6)", runMinimal);
