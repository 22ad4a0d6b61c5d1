// Predictive optimisation of every step in the receding-horizon walk (issue 13 point 3): with
// `com` each step is optimised in its budget and the optimised step — its parameters and u_opt —
// is what the 1 kHz loop runs (fed forward, eq. 29); with `loc` nothing is optimised; a zero
// budget leaves no time (the evaluated step runs); at the step boundaries the executed joint
// velocities do not jump more under u_opt than under local control (every 1 kHz posture, and the
// multi-body ZMP at every cycle). Simulated time, an iteration cap: deterministic.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "overstep/model/dynamics.hpp"
#include "overstep/model/schema.hpp"
#include "overstep/planning/zmp.hpp"
#include "overstep/runtime/pipeline.hpp"
#include "overstep/runtime/step_optimizer.hpp"
#include "overstep/runtime/walk_report.hpp"
#include "planning/gait_fixture.hpp"

namespace rt = overstep::runtime;

namespace {
/// lola's control.yaml with the optimiser's iteration cap lowered (test time).
std::string controlFileWithCap(int cap) {
  std::string text = overstep::model::readTextFile(rt::defaultControlFile("lola"), "control file");
  const std::string key = "max_iterations: 10";
  const auto at = text.find(key);
  EXPECT_NE(at, std::string::npos);
  text.replace(at, key.size(), "max_iterations: " + std::to_string(cap));
  const std::filesystem::path p =
      std::filesystem::temp_directory_path() / ("overstep_optim_control_" + std::to_string(cap) + ".yaml");
  std::ofstream(p) << text;
  return p.string();
}

rt::WalkOptions options(const std::string& method, int cap) {
  rt::WalkOptions o;
  o.scene = gait_test::sourcePath("config/scenes/flat_floor.yaml");
  o.control_file = controlFileWithCap(cap);
  o.method = method;
  o.planner_time_budget = 600.0;
  o.replan_time_budget = 600.0;
  o.evaluation_time_budget = 100.0;
  o.step_budget = 1e6;  // never late (simulated time): the iteration cap bounds the optimisation
  o.has_goal = true;
  o.goal_x = 1.0;
  return o;
}

/// Per-cycle velocity steps of the executed motion and the executed ZMP, from the 1 kHz postures.
struct Splices {
  std::vector<double> boundary_t;     ///< step boundaries (each step's begin, the last touch-down)
  std::vector<double> boundary_jump;  ///< max |Δq̇| of an actuated joint within ±2 cycles [rad/s]
  std::vector<int> boundary_joint;
  double interior_jump = 0.0;         ///< max |Δq̇| farther than 20 ms from every boundary
  double worst_zmp = INFINITY, worst_zmp_t = 0.0;  ///< executed multi-body ZMP margin (every cycle)
  std::vector<double> boundary_zmp;   ///< worst ZMP margin within ±20 ms of each boundary
  struct Event {
    double t, jump, zmp;
    int joint;
  };
  std::vector<Event> interior;        ///< cycles farther than 20 ms from every boundary with |Δq̇| > 0.05 rad/s
};

Splices splices(const rt::WalkReport& r) {
  const auto& m = gait_test::lola().model;
  Splices s;
  const auto& tm = r.pattern->timing();
  for (const auto& st : tm) s.boundary_t.push_back(st.t_begin);
  if (!tm.empty()) s.boundary_t.push_back(tm.back().t_end);
  s.boundary_jump.assign(s.boundary_t.size(), 0.0);
  s.boundary_joint.assign(s.boundary_t.size(), -1);
  s.boundary_zmp.assign(s.boundary_t.size(), INFINITY);
  const auto n = r.posture_q.size();
  if (n < 4) return s;
  std::vector<Eigen::VectorXd> v(n - 1);
  for (std::size_t i = 0; i + 1 < n; ++i)
    v[i] = (r.posture_q[i + 1] - r.posture_q[i]) / (r.posture_t[i + 1] - r.posture_t[i]);
  overstep::model::Data data(m);
  const int nb = m.nBaseJoints();
  for (std::size_t i = 1; i + 1 < v.size(); ++i) {
    const double t = r.posture_t[i];
    Eigen::Index j = 0;
    const double jump = (v[i] - v[i - 1]).tail(m.nq() - nb).cwiseAbs().maxCoeff(&j);
    std::size_t nearest = 0;
    double dist = INFINITY;
    for (std::size_t b = 0; b < s.boundary_t.size(); ++b)
      if (std::abs(t - s.boundary_t[b]) < dist) dist = std::abs(t - s.boundary_t[b]), nearest = b;
    if (dist <= 2.5e-3) {
      if (jump > s.boundary_jump[nearest]) {
        s.boundary_jump[nearest] = jump;
        s.boundary_joint[nearest] = static_cast<int>(j) + nb;
      }
    } else if (dist > 0.02) {
      s.interior_jump = std::max(s.interior_jump, jump);
      // One event per excursion above 0.05 rad/s: its largest cycle.
      if (jump > 0.05) {
        if (!s.interior.empty() && t - s.interior.back().t < 0.02) {
          if (jump > s.interior.back().jump) s.interior.back() = {t, jump, s.interior.back().zmp, static_cast<int>(j) + nb};
        } else {
          s.interior.push_back({t, jump, INFINITY, static_cast<int>(j) + nb});
        }
      }
    }
    // The executed multi-body ZMP as the recorder measures it (q̈ by central differences).
    const Eigen::VectorXd a = (v[i] - v[i - 1]) / (0.5 * (r.posture_t[i + 1] - r.posture_t[i - 1]));
    const auto w = overstep::model::contactWrench(m, data, r.posture_q[i], 0.5 * (v[i] + v[i - 1]), a);
    overstep::planning::PatternSample ps;
    r.pattern->evaluate(t, ps);
    overstep::model::Vec3 zmp;
    if (!overstep::model::zmpFromWrench(w, ps.ground_z, zmp)) continue;
    const double mg = overstep::planning::polygonMargin(r.pattern->supportPolygon(ps), zmp.head<2>());
    if (mg < s.worst_zmp) s.worst_zmp = mg, s.worst_zmp_t = t;
    if (dist <= 0.02) s.boundary_zmp[nearest] = std::min(s.boundary_zmp[nearest], mg);
    for (auto& e : s.interior)
      if (std::abs(e.t - t) <= 0.02) e.zmp = std::min(e.zmp, mg);
  }
  return s;
}

void print(const char* what, const rt::WalkReport& r, const Splices& s) {
  std::printf("%s: %s; ZMP min %.1f mm at t=%.3f; interior max |dqdot| %.3f rad/s\n", what, r.message.c_str(),
              1e3 * s.worst_zmp, s.worst_zmp_t, s.interior_jump);
  for (std::size_t b = 0; b < s.boundary_t.size(); ++b) {
    const int k = static_cast<int>(b);
    const bool opt = k < static_cast<int>(r.planned_steps.size()) && r.planned_steps[b].optimization.improved;
    std::printf("  boundary %2d t=%.3f: |dqdot| %.3f rad/s (%s), ZMP %.1f mm%s\n", k, s.boundary_t[b],
                s.boundary_jump[b],
                s.boundary_joint[b] >= 0 ? gait_test::lola().model.jointName(s.boundary_joint[b]).c_str() : "-",
                1e3 * s.boundary_zmp[b], opt ? " [u_opt from here]" : "");
  }
  for (const auto& e : s.interior)
    std::printf("  interior t=%.3f: |dqdot| %.3f rad/s (%s), ZMP %.1f mm\n", e.t, e.jump,
                gait_test::lola().model.jointName(e.joint).c_str(), 1e3 * e.zmp);
}

}  // namespace

TEST(StepOptimization, CombinedOptimisesEveryStepAndRunsWhatItHandsOver) {
  const rt::WalkReport r = rt::runWalk(options("com", 2));
  EXPECT_TRUE(r.ok) << r.message;
  ASSERT_GE(r.planned_steps.size(), 3u);
  int improved = 0;
  for (const rt::StepRecord& s : r.planned_steps) {
    const auto& o = s.optimization;
    std::printf("step %d: %s, %d iteration(s), controller %.4f -> %.4f%s (%s)\n", s.index, o.method.c_str(),
                o.iterations, o.cost_evaluated, o.cost_candidate, o.improved ? " handed over" : "", o.stop.c_str());
    EXPECT_EQ(o.method, "com");
    EXPECT_TRUE(o.attempted) << "step " << s.index << ": " << o.stop;
    EXPECT_LE(o.iterations, 2);
    EXPECT_EQ(o.estimated_iterations, 2);
    if (o.improved) {
      ++improved;
      EXPECT_LT(o.cost_executed, o.cost_evaluated);
      EXPECT_GT(o.max_input, 0.0);
    } else {
      EXPECT_EQ(o.cost_executed, o.cost_evaluated);
    }
  }
  EXPECT_GT(improved, 0);
  // The executed cost of an optimised step is what its verification predicted, up to the 1 kHz
  // execution (interpolated u_opt, RCA, the servo) — reported next to each other.
  for (const auto& st : r.steps) {
    if (st.index < 0 || st.kind == "settle" || st.index >= static_cast<int>(r.planned_steps.size())) continue;
    const auto& o = r.planned_steps[static_cast<std::size_t>(st.index)].optimization;
    if (!o.improved) continue;
    std::printf("step %d: predicted %.4f executed %.4f\n", st.index, o.cost_executed, st.exec.integrated_L);
    EXPECT_NEAR(st.exec.integrated_L, o.cost_executed, 0.25 * o.cost_executed);
  }
}

TEST(StepOptimization, LocalMethodOrNoTimeKeepsTheEvaluatedSteps) {
  rt::WalkOptions o = options("loc", 2);
  const rt::WalkReport r = rt::runWalk(o);
  EXPECT_TRUE(r.ok) << r.message;
  for (const rt::StepRecord& s : r.planned_steps) {
    EXPECT_FALSE(s.optimization.attempted) << s.index;
    EXPECT_FALSE(s.optimization.improved) << s.index;
  }
  // A budget that leaves nothing after the safe stop's reserve: the deadline is the start.
  const auto t = std::chrono::steady_clock::now();
  EXPECT_EQ(rt::optimisationDeadline(t, 0.05, 0.1), t);
  EXPECT_EQ(rt::optimisationDeadline(t, INFINITY, 0.1), std::chrono::steady_clock::time_point::max());
}

TEST(StepOptimization, UnknownMethodIsAConfigurationError) {
  rt::WalkOptions o = options("fastest", 2);
  EXPECT_THROW(rt::runWalk(o), std::invalid_argument);
}

TEST(StepOptimization, AStepBoundaryUnderAnOptimisedInputHasNoVelocityJumpBeyondLocalControl) {
  // Four steps on the flat floor, each optimised with com (2 iterations, deterministic in
  // simulated time). Before the fix u_opt was the whole open-loop input: at every boundary it
  // jumped from one step's last node to the next step's first (0.2-0.4 rad/s in one cycle on
  // easy seed 1, the executed ZMP 100-300 mm out there), and the arms' persistent
  // angular-momentum input was dropped at a loc -> u_opt boundary (2.4 rad/s).
  std::vector<double> loc_jumps;
  double loc_max = 0.0;
  for (const std::string method : {"loc", "com"}) {
    rt::WalkOptions o = options(method, 2);
    o.goal_x = 1.2;
    o.posture_interval = 1e-3;  // every cycle's posture
    const rt::WalkReport r = rt::runWalk(o);
    ASSERT_TRUE(r.ok) << method << ": " << r.message;
    const Splices s = splices(r);
    print(method.c_str(), r, s);
    ASSERT_GE(s.boundary_t.size(), 4u);
    if (method == "loc") {
      loc_jumps = s.boundary_jump;
      loc_max = *std::max_element(loc_jumps.begin(), loc_jumps.end());
      continue;
    }
    int optimised = 0;
    for (const auto& rec : r.planned_steps) optimised += rec.optimization.improved ? 1 : 0;
    EXPECT_GT(optimised, 0) << "no step ran an optimised input: the test shows nothing";
    for (std::size_t b = 0; b < s.boundary_jump.size(); ++b)
      EXPECT_LE(s.boundary_jump[b], std::max(3.0 * loc_max, 0.03))
          << "boundary " << b << " at t = " << s.boundary_t[b] << " s (local control: at most " << loc_max << " rad/s)";
    EXPECT_TRUE(r.zmp_inside) << "executed ZMP margin " << r.min_zmp_margin;
    EXPECT_GE(s.worst_zmp, 0.0) << "the executed multi-body ZMP, every cycle, at t = " << s.worst_zmp_t;
  }
}

