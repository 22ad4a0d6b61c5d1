// Predictive optimisation of every step in the receding-horizon walk (issue 13 point 3): with
// `com` each step is optimised in its budget and the optimised step — its parameters and u_opt —
// is what the 1 kHz loop runs (fed forward, eq. 29); with `loc` nothing is optimised; a zero
// budget leaves no time (the evaluated step runs). Simulated time, an iteration cap: deterministic.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>

#include "overstep/model/schema.hpp"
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
