// overstep reproduce — the paper's results (Hildebrandt et al., §3.7 and §5) reproduced in
// simulation, in one command (issue 13 point 5): every figure as SVG and every table as markdown,
// collected in DIR/README.md.
//
//   Table 1   the minimal model (config/scenarios/table1.yaml): loc / par / nul / com, p and the
//             integrated cost terms; Fig. 6 its cost over time
//   Fig. 10   step_sequence: total (executed, 1 kHz controller) cost per step, loc against com
//   Fig. 11   L_jl and L_self over the gradient iterations of the step of that com walk that
//             iterated most (the predictive model's integrals)
//   Table 3   complex_obstacle: initial and optimised h_cog and dz_step of the stepping-over
//             steps; Fig. 14 their model cost over the iterations
//   Fig. 18   cluttered_course: cost per step for loc / par / nul / com
//
// The walks are runtime::runWalk — `overstep walk --scene S --method M --step-budget B` — on
// simulated time with a budget that is never short by default (--step-budget), so the figures do
// not depend on the machine's load.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include "args.hpp"
#include "command.hpp"
#include "minimal_plots.hpp"
#include "overstep/model/data_path.hpp"
#include "overstep/planning/minimal_scenario.hpp"
#include "overstep/runtime/walk_report.hpp"
#include "overstep/viz/svg.hpp"

namespace {

namespace svg = overstep::viz::svg;
namespace fs = std::filesystem;
using overstep::planning::Method;
using overstep::runtime::WalkReport;

std::string fmt(double v, int prec = 4) {
  if (!std::isfinite(v)) return "—";
  char b[64];
  std::snprintf(b, sizeof b, "%.*f", prec, v);
  return b;
}

struct Context {
  std::string out;
  double step_budget = 1e6;
  std::ostringstream md;  // DIR/README.md
  std::map<std::string, WalkReport> walks;  // "scene/method"
};

/// One walk of a shipped scene with a method (cached: several figures use the same walk).
const WalkReport& walk(Context& c, const std::string& scene, const std::string& method) {
  const std::string key = scene + "/" + method;
  auto it = c.walks.find(key);
  if (it != c.walks.end()) return it->second;
  overstep::runtime::WalkOptions o;
  o.scene = overstep::model::findData("scenes/" + scene + ".yaml", "--scene").string();
  o.method = method;
  o.step_budget = c.step_budget;
  o.planner_time_budget = 2.0;
  std::fprintf(stderr, "reproduce: walking %s with %s ...\n", scene.c_str(), method.c_str());
  WalkReport r = overstep::runtime::runWalk(o);
  std::fprintf(stderr, "reproduce: %s %s: %s (%zu steps planned)\n", scene.c_str(), method.c_str(),
               r.ok ? "ok" : r.message.c_str(), r.planned_steps.size());
  return c.walks.emplace(key, std::move(r)).first->second;
}

/// Executed ∫L_y per walking step (no initial shift, no settling).
std::vector<std::pair<int, double>> stepCosts(const WalkReport& r) {
  std::vector<std::pair<int, double>> out;
  for (const auto& s : r.steps)
    if (s.index >= 0 && s.kind != "settle" && s.kind != "initial_shift") out.emplace_back(s.index, s.exec.integrated_L);
  return out;
}

double totalCost(const WalkReport& r) {
  double sum = 0.0;
  for (const auto& s : r.steps) sum += s.exec.integrated_L;
  return sum;
}

svg::Series perStep(const WalkReport& r, const std::string& name) {
  svg::Series s;
  s.name = name;
  for (const auto& [k, L] : stepCosts(r)) {
    s.x.push_back(k);
    s.y.push_back(L);
  }
  return s;
}

std::string verdict(const WalkReport& r) {
  std::string v = r.ok ? "goal" : (r.stopped ? "stopped" : "not ok");
  if (r.collision) v += ", collision";
  if (r.limit_exceeded) v += ", limit";
  if (!r.zmp_inside) v += ", ZMP exit";
  return v;
}

// ---- Table 1 / Fig. 6 -------------------------------------------------------------------------
void table1(Context& c, const std::string& scenario) {
  overstep::planning::MinimalScenario sc(
      overstep::planning::loadMinimalScenario(overstep::model::findData(scenario, "--minimal").string()));
  std::vector<overstep::planning::MethodResult> res;
  for (Method m : {Method::Local, Method::Parameter, Method::Nullspace, Method::Combined}) res.push_back(sc.run(m));
  const auto& cfg = sc.config();
  c.md << "## Table 1 — the minimal model\n\n"
       << "`" << scenario << "`: " << sc.robot().name() << ", " << sc.shooting(overstep::planning::InputMode::OpenLoop).nodes()
       << " nodes of " << cfg.dt << " s, p_ref = " << cfg.p_reference << ", p ∈ [" << cfg.p_lower << ", " << cfg.p_upper
       << "].\n\n"
       << "| method | p | L_vel | L_cmf | L_coll,self | L_coll,obs | L_jl | total | obstacle vs loc | iterations |\n"
       << "|---|---|---|---|---|---|---|---|---|---|\n";
  const double obs_loc = res.front().termIntegral("obstacle_collision");
  for (const auto& r : res) {
    const double obs = r.termIntegral("obstacle_collision");
    c.md << "| " << overstep::planning::methodName(r.method) << " | " << fmt(r.p, 1) << " | "
         << fmt(r.termIntegral("velocity")) << " | " << fmt(r.termIntegral("comfort")) << " | "
         << fmt(r.termIntegral("self_collision")) << " | " << fmt(obs) << " | " << fmt(r.termIntegral("joint_limits"))
         << " | " << fmt(r.total) << " | " << (obs_loc > 0 ? fmt(100.0 * (obs / obs_loc - 1.0), 1) + " %" : "—") << " | "
         << r.report.iterations << " |\n";
  }
  overstep::cli::minimalCostPlot(cfg, res, "Fig. 6 (minimal model): cost over time").save(c.out + "/fig6_minimal_cost.svg");
  c.md << "\n![Fig. 6](fig6_minimal_cost.svg)\n\n";
}

// ---- Fig. 10 / Fig. 11 -------------------------------------------------------------------------
void fig10and11(Context& c) {
  const WalkReport& loc = walk(c, "step_sequence", "loc");
  const WalkReport& com = walk(c, "step_sequence", "com");
  svg::LinePlot plot("Fig. 10 (step_sequence): executed cost per step", "step", "∫L dt");
  plot.add(perStep(loc, "loc"));
  plot.add(perStep(com, "com"));
  plot.save(c.out + "/fig10_step_sequence_cost.svg");
  c.md << "## Fig. 10 — step sequence, cost per step, loc against com\n\n"
       << "Executed ∫L_y dt (1 kHz controller) per step. Whole walk: loc " << fmt(totalCost(loc), 2) << " ("
       << verdict(loc) << "), com " << fmt(totalCost(com), 2) << " (" << verdict(com) << "): com / loc = "
       << fmt(totalCost(com) / std::max(1e-12, totalCost(loc)), 3) << ".\n\n![Fig. 10](fig10_step_sequence_cost.svg)\n\n";

  // Fig. 11: the step whose optimisation iterated most.
  const overstep::runtime::StepRecord* best = nullptr;
  for (const auto& s : com.planned_steps)
    if (s.optimization.term_history.size() > 1 &&
        (!best || s.optimization.term_history.size() > best->optimization.term_history.size()))
      best = &s;
  c.md << "## Fig. 11 — L_jl and L_self over the gradient iterations\n\n";
  if (!best) {
    c.md << "No step of the com walk iterated.\n\n";
    return;
  }
  const auto& o = best->optimization;
  auto series = [&](const std::string& term, const std::string& label) {
    svg::Series s;
    s.name = label;
    for (std::size_t i = 0; i < o.term_names.size(); ++i) {
      if (o.term_names[i] != term) continue;
      for (std::size_t it = 0; it < o.term_history.size(); ++it) {
        s.x.push_back(static_cast<double>(it));
        s.y.push_back(o.term_history[it](static_cast<Eigen::Index>(i)));
      }
    }
    return s;
  };
  svg::LinePlot plot11("Fig. 11 (step " + std::to_string(best->index) + " of step_sequence, com): model cost terms",
                       "iteration", "∫ c_i L_i dt");
  plot11.add(series("joint_limits", "L_jl"));
  plot11.add(series("self_collision", "L_self"));
  plot11.save(c.out + "/fig11_iterations.svg");
  c.md << "Step " << best->index << " of the com walk (" << o.iterations << " iterations, " << o.stop
       << "): the predictive model's ∫ c_jl L_jl and ∫ c_self L_self of each accepted iterate.\n\n"
       << "| iteration | L_jl | L_self | J |\n|---|---|---|---|\n";
  int jl = -1, self = -1;
  for (std::size_t i = 0; i < o.term_names.size(); ++i) {
    if (o.term_names[i] == "joint_limits") jl = static_cast<int>(i);
    if (o.term_names[i] == "self_collision") self = static_cast<int>(i);
  }
  for (std::size_t it = 0; it < o.term_history.size(); ++it)
    c.md << "| " << it << " | " << (jl >= 0 ? fmt(o.term_history[it](jl), 5) : "—") << " | "
         << (self >= 0 ? fmt(o.term_history[it](self), 5) : "—") << " | "
         << (it < o.cost_history.size() ? fmt(o.cost_history[it], 5) : "—") << " |\n";
  c.md << "\n![Fig. 11](fig11_iterations.svg)\n\n";
}

// ---- Table 3 / Fig. 14 -------------------------------------------------------------------------
void table3(Context& c) {
  const WalkReport& com = walk(c, "complex_obstacle", "com");
  c.md << "## Table 3 / Fig. 14 — complex obstacle, the stepping-over steps\n\n"
       << "Walk: " << verdict(com) << ". Parameters of each step over an obstacle before (the planned "
       << "step) and after the optimisation (handed over only when the controller found it better).\n\n"
       << "| step | h_cog initial | h_cog optimised | dz_step initial | dz_step optimised | iterations | handed over |\n"
       << "|---|---|---|---|---|---|---|\n";
  svg::LinePlot plot("Fig. 14 (complex_obstacle, com): model cost over the iterations", "iteration", "J");
  int rows = 0;
  for (const auto& s : com.planned_steps) {
    const auto& o = s.optimization;
    bool over = false;
    for (const auto& st : com.steps)
      if (st.index == s.index && st.kind == "step_over") over = true;
    if (!over) continue;
    auto value = [&](const Eigen::VectorXd& p, const char* name) -> std::string {
      for (std::size_t i = 0; i < o.param_names.size(); ++i)
        if (o.param_names[i] == name && static_cast<Eigen::Index>(i) < p.size()) return fmt(p(static_cast<Eigen::Index>(i)), 3);
      return "—";
    };
    const Eigen::VectorXd& after = o.improved ? o.p : o.p0;
    c.md << "| " << s.index << " | " << value(o.p0, "h_cog") << " | " << value(after, "h_cog") << " | "
         << value(o.p0, "dz_step") << " | " << value(after, "dz_step") << " | " << o.iterations << " | "
         << (o.improved ? "yes" : "no (" + o.stop + ")") << " |\n";
    svg::Series ser;
    ser.name = "step " + std::to_string(s.index);
    for (std::size_t i = 0; i < o.cost_history.size(); ++i) {
      ser.x.push_back(static_cast<double>(i));
      ser.y.push_back(o.cost_history[i]);
    }
    if (!ser.x.empty()) plot.add(std::move(ser));
    ++rows;
  }
  if (rows == 0) c.md << "| — | the plan has no step over an obstacle | | | | | |\n";
  plot.save(c.out + "/fig14_complex_obstacle_iterations.svg");
  c.md << "\n![Fig. 14](fig14_complex_obstacle_iterations.svg)\n\n";
}

// ---- Fig. 18 -----------------------------------------------------------------------------------
void fig18(Context& c) {
  svg::LinePlot plot("Fig. 18 analogue (cluttered_course): executed cost per step", "step", "∫L dt");
  c.md << "## Fig. 18 — cluttered course, cost per step for loc / par / nul / com\n\n"
       << "| method | ∫L_y whole walk | vs loc | verdict | min ZMP margin [m] |\n|---|---|---|---|---|\n";
  double loc_total = 0.0;
  for (const char* m : {"loc", "par", "nul", "com"}) {
    const WalkReport& r = walk(c, "cluttered_course", m);
    const double tot = totalCost(r);
    if (std::string(m) == "loc") loc_total = tot;
    plot.add(perStep(r, m));
    c.md << "| " << m << " | " << fmt(tot, 2) << " | " << fmt(tot / std::max(1e-12, loc_total), 3) << " | "
         << verdict(r) << " | " << fmt(r.min_zmp_margin, 3) << " |\n";
  }
  plot.save(c.out + "/fig18_cluttered_course_cost.svg");
  c.md << "\n![Fig. 18](fig18_cluttered_course_cost.svg)\n\n";
}

const char* const kDescription =
    "Reproduces the paper's results in simulation and writes them to DIR: Table 1 and Fig. 6 on\n"
    "the minimal model (--minimal, default scenarios/table1.yaml), Fig. 10 (step_sequence, cost\n"
    "per step, loc against com), Fig. 11 (L_jl and L_self over the iterations of a com step),\n"
    "Table 3 / Fig. 14 (complex_obstacle: h_cog and dz_step of the stepping-over steps, initial\n"
    "and optimised; cost over the iterations) and a Fig. 18 analogue (cluttered_course: cost per\n"
    "step for loc, par, nul, com). SVG figures and DIR/README.md with the markdown tables.\n"
    "The walks are `overstep walk --method M --step-budget B` (simulated time; the default budget\n"
    "is never short, so the results do not depend on the machine). --only picks parts.";

int runReproduce(int argc, char** argv) {
  Context c;
  std::string minimal = "scenarios/table1.yaml";
  std::vector<std::string> only;
  overstep::cli::App app("reproduce", kDescription);
  app.add_option("--out", c.out, "Output directory (created)")->required()->type_name("DIR");
  app.add_option("--minimal", minimal, "Scenario of Table 1 (looked up in the data directories)")
      ->capture_default_str()
      ->type_name("FILE");
  app.add_option("--step-budget", c.step_budget, "Planning budget of every walking step [s]")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app.add_option("--only", only, "Parts: table1, fig10 (with fig11), table3, fig18 (default: all)")
      ->check(CLI::IsMember({"table1", "fig10", "table3", "fig18"}))
      ->delimiter(',');
  if (auto rc = overstep::cli::parse(app, argc, argv)) return *rc;
  auto want = [&](const std::string& part) {
    return only.empty() || std::find(only.begin(), only.end(), part) != only.end();
  };
  try {
    fs::create_directories(c.out);
  } catch (const std::exception& e) {
    std::cerr << "overstep reproduce: cannot create " << c.out << ": " << e.what() << "\n";
    return 2;
  }
  try {
    c.md << "# Hildebrandt et al., Kinematic Optimization for Bipedal Robots — reproduced\n\n"
         << "Written by `overstep reproduce --out DIR` (walks with --step-budget " << c.step_budget << " s).\n\n";
    if (want("table1")) table1(c, minimal);
    if (want("fig10")) fig10and11(c);
    if (want("table3")) table3(c);
    if (want("fig18")) fig18(c);
  } catch (const std::exception& e) {
    std::cerr << "overstep reproduce: " << e.what() << "\n";
    return 2;
  }
  std::ofstream f(c.out + "/README.md");
  f << c.md.str();
  if (!f) {
    std::cerr << "overstep reproduce: cannot write " << c.out << "/README.md\n";
    return 1;
  }
  std::cout << c.md.str();
  return 0;
}

}  // namespace

OVERSTEP_COMMAND("reproduce", "the paper's tables and figures in simulation (Table 1, Figs. 10, 11, 14, 18)", runReproduce);
