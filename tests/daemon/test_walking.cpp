// The real overstepd walking the flat-floor course with live figures on /metrics (integration;
// the pattern hand-over and the pipeline it runs are tested in tests/runtime). Bounded waits only,
// no timing assertions.
#include <gtest/gtest.h>

#include <cmath>
#include <regex>
#include <thread>

#include "daemon/daemon_process.hpp"
#include "web/test_http.hpp"

namespace t = overstep::testing;
using namespace std::chrono_literals;
using t::Millis;

namespace {

std::string walkingConfig(std::uint16_t port) {
  return "log:\n  level: info\n  format: text\nhttp:\n  port: " + std::to_string(port) +
         "\nrealtime:\n  mlockall: false\nperception:\n  enabled: false\n"
         "walking:\n  enabled: true\n  scene: scenes/flat_floor.yaml\n  goal: [0.6, 0.0, 0.0]\n"
         "  pause: 0.2\n";
}

t::Exposition scrape(std::uint16_t port) { return t::parseExposition(t::get(port, "/metrics", Millis(2000)).body); }

}  // namespace

// overstepd walks the course: /readyz names the active walking stage, /metrics shows control
// cycles, completed steps and the cost figures, and they increase; SIGTERM stops it cleanly.
TEST(Overstepd, WalkingStageWalksTheCourseWithLiveMetrics) {
  t::TempDir dir;
  const std::uint16_t port = t::freePort();
  t::Child d(t::binary("overstepd"), {"--config", dir.write("c.yaml", walkingConfig(port)).string()}, dir);
  t::Reply ready;
  const auto end_ready = t::SteadyClock::now() + 60s;
  while (t::SteadyClock::now() < end_ready && d.running()) {
    ready = t::get(port, "/readyz", Millis(1000));
    if (ready.status == 200) break;
    d.wait(Millis(50));
  }
  ASSERT_EQ(ready.status, 200) << ready.body << d.err();
  EXPECT_NE(ready.body.find("\"name\":\"walking\""), std::string::npos) << ready.body;

  t::Exposition m = scrape(port);
  ASSERT_TRUE(m.errors.empty()) << m.errors.front();
  const double cycles0 = m.value("overstep_control_cycles_total");
  // Poll (bounded) until a step was walked: planning + evaluation + initial weight shift + a step.
  const auto end = t::SteadyClock::now() + 120s;
  while (t::SteadyClock::now() < end && d.running()) {
    m = scrape(port);
    if (m.value("overstep_walk_steps_completed_total") >= 1) break;
    std::this_thread::sleep_for(100ms);
  }
  ASSERT_TRUE(m.errors.empty()) << m.errors.front();
  EXPECT_GE(m.value("overstep_walk_steps_completed_total"), 1) << d.err();
  EXPECT_GT(m.value("overstep_control_cycles_total"), cycles0);
  EXPECT_GE(m.value("overstep_walk_legs_started_total"), 1);
  EXPECT_EQ(m.value("overstep_walk_failures_total", {{"stage", "plan"}}), 0) << d.err();
  EXPECT_EQ(m.value("overstep_control_running"), 1);
  EXPECT_EQ(m.value("overstep_control_estop"), 0);
  EXPECT_EQ(m.value("overstep_control_controller_failures_total"), 0);
  EXPECT_GE(m.value("overstep_control_missed_cycles_total"), 0);
  for (const char* q : {"0.5", "0.99", "1"}) {
    EXPECT_GT(m.value("overstep_control_cycle_time_seconds", {{"quantile", q}}), 0) << q;
    EXPECT_GE(m.value("overstep_control_period_jitter_seconds", {{"quantile", q}}), 0) << q;
  }
  EXPECT_TRUE(std::isfinite(m.value("overstep_control_cost")));
  EXPECT_GE(m.value("overstep_control_cost"), 0);
  EXPECT_TRUE(std::isfinite(m.value("overstep_control_cost_term", {{"term", "comfort"}})));
  EXPECT_GT(m.value("overstep_control_joint_limit_margin_radians"), 0);
  EXPECT_FALSE(std::isnan(m.value("overstep_control_min_self_distance_meters")));
  EXPECT_FALSE(std::isnan(m.value("overstep_control_min_obstacle_distance_meters")));
  EXPECT_EQ(m.type.at("overstep_control_cycles_total"), "counter");
  EXPECT_EQ(m.type.at("overstep_walk_planning_seconds"), "histogram");

  d.signal(SIGTERM);
  const auto code = d.wait(Millis(5000));
  ASSERT_TRUE(code.has_value()) << "did not stop with the walking stage running";
  EXPECT_EQ(*code, 0) << d.err();
  EXPECT_NE(d.err().find("walking: control loop stopped after"), std::string::npos) << d.err();
}

// A scene that does not exist is a clear error of the stage on /readyz, not a crash.
TEST(Overstepd, WalkingStageWithAMissingSceneIsReportedNotFatal) {
  t::TempDir dir;
  const std::uint16_t port = t::freePort();
  std::string text = std::regex_replace(walkingConfig(port), std::regex("scenes/flat_floor.yaml"),
                                        "no/such/scene.yaml");
  t::Child d(t::binary("overstepd"), {"--config", dir.write("c.yaml", text).string()}, dir);
  t::Reply r;
  const auto end = t::SteadyClock::now() + 30s;
  while (t::SteadyClock::now() < end && d.running()) {
    r = t::get(port, "/readyz", Millis(1000));
    if (r.body.find("\"error\"") != std::string::npos) break;
    d.wait(Millis(50));
  }
  EXPECT_EQ(r.status, 503);
  EXPECT_NE(r.body.find("walking.scene: 'no/such/scene.yaml' not found"), std::string::npos) << r.body;
  d.signal(SIGTERM);
  const auto code = d.wait(Millis(5000));
  ASSERT_TRUE(code.has_value());
  EXPECT_EQ(*code, 0) << d.err();
}
