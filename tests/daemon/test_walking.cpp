// The real overstepd walking the flat-floor course with live figures on /metrics (integration;
// the pattern hand-over and the pipeline it runs are tested in tests/runtime). Bounded waits only,
// no timing assertions.
#include <gtest/gtest.h>

#include <sys/ptrace.h>
#include <sys/wait.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <regex>
#include <thread>

#include "daemon/daemon_process.hpp"
#include "web/test_http.hpp"
#include "support/wait.hpp"
#include "support/build_paths.hpp"

namespace t = overstep::testing;
using namespace std::chrono_literals;
using t::Millis;

namespace {

using overstep::test::waitUntil;

std::string walkingConfig(std::uint16_t port) {
  return "log:\n  level: info\n  format: text\nhttp:\n  port: " + std::to_string(port) +
         "\nrealtime:\n  mlockall: false\nperception:\n  enabled: false\n"
         "walking:\n  enabled: true\n  scene: scenes/flat_floor.yaml\n  goal: [0.6, 0.0, 0.0]\n"
         "  pause: 0.2\n";
}

t::Exposition scrape(std::uint16_t port) { return t::parseExposition(t::get(port, "/metrics", Millis(2000)).body); }

/// /metrics once the robot is walking a leg and has completed a step (bounded: 120 s, or the
/// daemon exits); the last scrape otherwise.
t::Exposition scrapeOnceWalking(std::uint16_t port, t::Child& d) {
  t::Exposition m;
  const auto end = t::SteadyClock::now() + 120s;
  while (t::SteadyClock::now() < end && d.running()) {
    const t::Reply r = t::get(port, "/metrics", Millis(1000));
    if (r.status == 200) {
      m = t::parseExposition(r.body);
      if (m.value("overstep_walk_walking") == 1 && m.value("overstep_walk_steps_completed_total") >= 1) break;
    }
    std::this_thread::sleep_for(20ms);
  }
  return m;
}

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
  // Receding horizon: a step is planned while the one before runs, against its budget (whether
  // it was late depends on the machine's load: only the figures' presence and consistency here).
  EXPECT_EQ(m.type.at("overstep_walk_step_planning_seconds"), "histogram");
  EXPECT_EQ(m.type.at("overstep_walk_step_budget_use_ratio"), "histogram");
  EXPECT_EQ(m.type.at("overstep_walk_step_budget_overruns_total"), "counter");
  EXPECT_EQ(m.type.at("overstep_walk_stop_steps_total"), "counter");
  // Per optimised step (walking.method par / nul / com; loc here: the families are there, empty):
  // iterations done and estimated, cost before and after, time used against the budget.
  EXPECT_EQ(m.type.at("overstep_walk_optimization_iterations"), "histogram");
  EXPECT_EQ(m.type.at("overstep_walk_optimization_budget_use_ratio"), "histogram");
  for (const char* g : {"overstep_walk_optimization_last_iterations", "overstep_walk_optimization_last_estimated_iterations",
                        "overstep_walk_optimization_last_cost_before", "overstep_walk_optimization_last_cost_after",
                        "overstep_walk_optimization_last_seconds", "overstep_walk_optimization_last_budget_seconds"})
    EXPECT_EQ(m.type.at(g), "gauge") << g;
  EXPECT_EQ(m.type.at("overstep_walk_optimization_aborted_total"), "counter");
  EXPECT_EQ(m.value("overstep_walk_optimized_steps_total"), 0);  // loc
  EXPECT_GE(m.value("overstep_walk_steps_planned_total"), m.value("overstep_walk_steps_completed_total"));
  EXPECT_NEAR(m.value("overstep_walk_step_planning_seconds_count"), m.value("overstep_walk_steps_planned_total"), 1.0);
  EXPECT_LE(m.value("overstep_walk_step_budget_overruns_total"), m.value("overstep_walk_steps_planned_total"));

  d.signal(SIGTERM);
  const auto code = d.wait(Millis(30000));  // the robot first finishes the leg it walks (walking.stop_timeout)
  ASSERT_TRUE(code.has_value()) << "did not stop with the walking stage running";
  EXPECT_EQ(*code, 0) << d.err();
  EXPECT_NE(d.err().find("walking: control loop stopped after"), std::string::npos) << d.err();
}

// walking.hardware.backend: udp against the stand-alone robot peer (tests/support/udp_peer.cpp,
// standing with every joint at 0): activation waits for its state, the controller starts from
// that measured posture and approaches the planned one, the course is walked, and the link's
// counters are on /metrics and in the log.
TEST(Overstepd, WalksOnTheUdpRobot) {
  t::TempDir dir;
  t::Child peer(OVERSTEP_UDP_PEER, {"--joints", "24", "--port", "0", "--watchdog-ms", "200", "--drop", "0.02"}, dir, {},
                "peer");
  std::uint16_t robot = 0;
  ASSERT_TRUE(waitUntil(
      [&] {
        std::smatch mt;
        const std::string out = peer.out();
        if (!std::regex_search(out, mt, std::regex("listening 127\\.0\\.0\\.1:([0-9]+)"))) return false;
        robot = static_cast<std::uint16_t>(std::stoi(mt[1]));
        return true;
      },
      10s))
      << peer.err();
  const std::uint16_t port = t::freePort();
  // walking.world: scene, explicitly (on the udp robot `auto` needs perception; the peer has no camera).
  const std::string cfg = walkingConfig(port) + "  evaluate: false\n  realtime: false\n  world: scene\n  hardware:\n    backend: udp\n"
                          "    robot_port: " + std::to_string(robot) +
                          "\n    local_address: 127.0.0.1\n    local_port: 0\n    watchdog_timeout: 0.2\n"
                          "    estop_timeout: 1.0\n    activation_timeout: 10\n";
  t::Child d(t::binary("overstepd"), {"--config", dir.write("c.yaml", cfg).string()}, dir);
  t::Exposition m;
  const auto end = t::SteadyClock::now() + 180s;
  while (t::SteadyClock::now() < end && d.running()) {
    m = scrape(port);
    if (m.value("overstep_walk_steps_completed_total") >= 1) break;
    std::this_thread::sleep_for(100ms);
  }
  EXPECT_GE(m.value("overstep_walk_steps_completed_total"), 1) << d.err();
  EXPECT_EQ(m.value("overstep_hardware_approaches_total"), 1) << d.err();
  EXPECT_EQ(m.value("overstep_control_estop"), 0) << d.err();
  EXPECT_EQ(m.value("overstep_hardware_state_estops_total"), 0);
  EXPECT_GT(m.value("overstep_udp_accepted_total"), 100);
  EXPECT_GT(m.value("overstep_udp_sent_total"), 100);
  EXPECT_GT(m.value("overstep_udp_lost_total"), 0);  // the peer drops 2 % of its states
  EXPECT_EQ(m.type.at("overstep_udp_rejected_total"), "counter");
  d.signal(SIGTERM);
  const auto code = d.wait(Millis(30000));
  ASSERT_TRUE(code.has_value());
  EXPECT_EQ(*code, 0) << d.err();
  EXPECT_NE(d.err().find("walking: udp robot active"), std::string::npos) << d.err();
  EXPECT_NE(d.err().find("moving from the measured posture to the planned one"), std::string::npos) << d.err();
  EXPECT_NE(d.err().find("walking: udp link:"), std::string::npos) << d.err();  // the losses, logged
  peer.signal(SIGTERM);
  peer.wait(Millis(5000));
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

// A goal the footstep planner refuses (off the floor) is a condition the robot handles by
// standing and planning again: every refusal is counted on /metrics, the log says it once as a
// warning (rate-limited: the next one at most a minute later, with the count left out), never as
// an error.
TEST(Overstepd, ARefusedGoalIsARateLimitedWarningNotAnError) {
  t::TempDir dir;
  const std::uint16_t port = t::freePort();
  std::string text = std::regex_replace(walkingConfig(port), std::regex("goal: \\[0.6, 0.0, 0.0\\]"),
                                        "goal: [20.0, 0.0, 0.0]\n  retry_delay: 0.1");
  ASSERT_NE(text.find("goal: [20.0"), std::string::npos) << text;
  const auto start = t::SteadyClock::now();
  t::Child d(t::binary("overstepd"), {"--config", dir.write("c.yaml", text).string()}, dir);
  double refused = 0;
  const auto end = t::SteadyClock::now() + 90s;
  while (t::SteadyClock::now() < end && d.running()) {
    const t::Reply r = t::get(port, "/metrics", Millis(1000));
    if (r.status == 200) refused = t::parseExposition(r.body).value("overstep_walk_failures_total", {{"stage", "plan"}});
    if (refused >= 4) break;
    std::this_thread::sleep_for(100ms);
  }
  ASSERT_GE(refused, 4) << d.err();
  const auto minutes = std::chrono::duration_cast<std::chrono::minutes>(t::SteadyClock::now() - start).count();
  d.signal(SIGTERM);
  const auto code = d.wait(Millis(30000));
  ASSERT_TRUE(code.has_value());
  EXPECT_EQ(*code, 0) << d.err();
  const std::string log = d.err();
  EXPECT_EQ(log.find("[error]"), std::string::npos) << log;
  std::size_t warned = 0;
  for (std::size_t p = log.find("(no step planned)"); p != std::string::npos; p = log.find("(no step planned)", p + 1))
    ++warned;
  EXPECT_GE(warned, 1u) << log;
  EXPECT_LE(warned, static_cast<std::size_t>(1 + minutes)) << log;  // at most one a minute
  EXPECT_NE(log.find("[warning] walking: leg 0 to (20.00, 0.00, 0.00) stopped after 0 step(s) (no step planned)"),
            std::string::npos)
      << log;
}

namespace {

/// The thread of `pid` named `comm` (0 when there is none).
pid_t threadNamed(pid_t pid, const std::string& comm) {
  const std::filesystem::path task = "/proc/" + std::to_string(pid) + "/task";
  std::error_code ec;
  for (const auto& e : std::filesystem::directory_iterator(task, ec)) {
    std::ifstream f(e.path() / "comm");
    std::string name;
    std::getline(f, name);
    if (name == comm) return static_cast<pid_t>(std::stol(e.path().filename().string()));
  }
  return 0;
}

}  // namespace

// The watchdog chain: with the control thread stopped (ptrace stops that one thread; the rest of
// overstepd runs on) the daemon withholds WATCHDOG=1 — systemd's WatchdogSec= then restarts the
// service — and /healthz answers 503 naming the stalled loop. Once the thread runs again both
// recover.
TEST(Overstepd, StalledControlThreadIsNoLongerFedToTheWatchdog) {
  t::TempDir dir;
  t::NotifySocket sock(dir.path() / "notify");
  ASSERT_TRUE(sock.ok());
  const std::uint16_t port = t::freePort();
  t::Child d(t::binary("overstepd"), {"--config", dir.write("c.yaml", walkingConfig(port)).string()}, dir,
             {{"NOTIFY_SOCKET", sock.path().string()}, {"WATCHDOG_USEC", "200000"}});
  ASSERT_TRUE(sock.waitFor("READY=1", 60s)) << d.err();
  ASSERT_TRUE(sock.waitFor("WATCHDOG=1", 5s));
  EXPECT_EQ(t::get(port, "/healthz", Millis(2000)).status, 200);
  pid_t rt = 0;
  ASSERT_TRUE(waitUntil([&] { return (rt = threadNamed(d.pid(), "overstep-rt")) != 0; }, Millis(5000)));

  ASSERT_EQ(::ptrace(PTRACE_SEIZE, rt, nullptr, nullptr), 0) << std::strerror(errno);
  ASSERT_EQ(::ptrace(PTRACE_INTERRUPT, rt, nullptr, nullptr), 0) << std::strerror(errno);
  int st = 0;
  ASSERT_EQ(::waitpid(rt, &st, __WALL), rt);
  // walking.stall_timeout is 0.5 s; after it, no more WATCHDOG=1 (one may be in flight).
  std::this_thread::sleep_for(800ms);
  sock.skipPending();
  EXPECT_FALSE(sock.waitFor("WATCHDOG=1", 1500ms)) << "watchdog still fed with the control thread stopped";
  const t::Reply h = t::get(port, "/healthz", Millis(2000));
  EXPECT_EQ(h.status, 503);
  EXPECT_NE(h.body.find("control loop stalled"), std::string::npos) << h.body;
  EXPECT_TRUE(d.running());

  ASSERT_EQ(::ptrace(PTRACE_DETACH, rt, nullptr, nullptr), 0) << std::strerror(errno);
  EXPECT_TRUE(sock.waitFor("WATCHDOG=1", 5s));
  EXPECT_TRUE(waitUntil([&] { return t::get(port, "/healthz", Millis(1000)).status == 200; }, Millis(5000)));
  const t::Exposition m = scrape(port);
  EXPECT_GE(m.value("overstep_watchdog_withheld_total"), 1);
  // The stall of seconds was caught up stably (control_stage.hpp, "Timing and overruns"): no
  // position clamp, every joint inside its limits (it once diverged to margins of -3e5 rad).
  EXPECT_EQ(m.value("overstep_control_safety_clamps_total", {{"kind", "position"}}), 0) << d.err();
  EXPECT_GT(m.value("overstep_control_joint_limit_margin_radians"), 0.0) << d.err();
  EXPECT_NE(d.err().find("withholding WATCHDOG=1: stage 'walking': control loop stalled"), std::string::npos) << d.err();
  d.signal(SIGTERM);
  ASSERT_TRUE(d.wait(Millis(30000)).has_value());
}

// SIGTERM while a leg is being walked: the robot finishes the leg and stands before the control
// loop stops and the process exits (cleanly, within walking.stop_timeout).
TEST(Overstepd, SigtermWhileWalkingStandsBeforeExiting) {
  t::TempDir dir;
  const std::uint16_t port = t::freePort();
  t::Child d(t::binary("overstepd"), {"--config", dir.write("c.yaml", walkingConfig(port)).string()}, dir);
  const t::Exposition m = scrapeOnceWalking(port, d);
  ASSERT_EQ(m.value("overstep_walk_walking"), 1) << d.err();
  const double planned = m.value("overstep_walk_leg_steps");
  d.signal(SIGTERM);
  const auto code = d.wait(Millis(30000));
  ASSERT_TRUE(code.has_value()) << d.err();
  EXPECT_EQ(*code, 0) << d.err();
  const std::string err = d.err();
  EXPECT_NE(err.find("walking: stopping: finishing leg"), std::string::npos) << err;
  EXPECT_NE(err.find("walking: stopping: leg finished, the robot stands"), std::string::npos) << err;
  // The steps of the leg were all walked (the count in the final log line) — unless the step
  // runtime itself ended the leg with a safe stop (a planning overrun on a loaded machine, an
  // infeasible step), which it logs; then every step walked by SIGTERM still counts.
  std::smatch sm;
  ASSERT_TRUE(std::regex_search(err, sm, std::regex(R"(stopped after \d+ cycles \(\d+ missed\), (\d+) steps)")))
      << err;
  const double walked = std::stod(sm[1].str());
  EXPECT_GE(walked, m.value("overstep_walk_steps_completed_total")) << err;
  if (err.find(") stopped after ") == std::string::npos) {
    EXPECT_GE(walked, planned) << err;
  }
}

// SIGTERM with a leg longer than walking.stop_timeout: past the timeout no further step is planned,
// the robot ends the step it is in with the safe stop and stands, and only then the loop stops —
// never mid-step.
TEST(Overstepd, SigtermPastTheStopTimeoutTakesTheSafeStopBeforeTheLoopStops) {
  t::TempDir dir;
  const std::uint16_t port = t::freePort();
  std::string c = walkingConfig(port);
  const std::string goal = "  goal: [0.6, 0.0, 0.0]\n";
  ASSERT_NE(c.find(goal), std::string::npos);
  c.replace(c.find(goal), goal.size(), "  goal: [3.0, 0.0, 0.0]\n  stop_timeout: 0.3\n");
  t::Child d(t::binary("overstepd"), {"--config", dir.write("c.yaml", c).string()}, dir);
  const t::Exposition m = scrapeOnceWalking(port, d);
  ASSERT_EQ(m.value("overstep_walk_walking"), 1) << d.err();
  d.signal(SIGTERM);
  const auto code = d.wait(Millis(30000));
  ASSERT_TRUE(code.has_value()) << d.err();
  EXPECT_EQ(*code, 0) << d.err();
  const std::string err = d.err();
  EXPECT_EQ(err.find("stopping mid-step"), std::string::npos) << err;
  // Either the robot stood within the timeout (the leg ended early: a safe stop of the step
  // runtime, logged) or it took the safe stop after the timeout; both end standing.
  const bool stood = err.find("the robot took the safe stop after its step and stands") != std::string::npos ||
                     err.find("walking: stopping: leg finished, the robot stands") != std::string::npos;
  EXPECT_TRUE(stood) << err;
}

// walking.method: com — every step is optimised by Algorithm 1 inside the step before it, in real
// time: the optimisation families of /metrics move (steps optimised, iterations, cost before and
// after, time against the budget), and the walk goes on. Whether an optimised step was improved
// depends on the machine's load (the iterations that fit the budget): only the figures' presence
// and their consistency are asserted.
TEST(Overstepd, WalkingWithTheCombinedMethodOptimisesStepsWithLiveMetrics) {
  t::TempDir dir;
  const std::uint16_t port = t::freePort();
  std::string cfg = walkingConfig(port);
  cfg.replace(cfg.find("goal: [0.6, 0.0, 0.0]"), std::strlen("goal: [0.6, 0.0, 0.0]"), "goal: [1.2, 0.0, 0.0]");
  cfg += "  method: com\n";
  t::Child d(t::binary("overstepd"), {"--config", dir.write("c.yaml", cfg).string()}, dir);
  t::Exposition m;
  const auto end = t::SteadyClock::now() + 180s;
  while (t::SteadyClock::now() < end && d.running()) {
    const t::Reply r = t::get(port, "/metrics", Millis(1000));
    if (r.status == 200) {
      m = t::parseExposition(r.body);
      if (m.value("overstep_walk_optimized_steps_total") >= 1 && m.value("overstep_walk_optimization_iterations_count") >= 1 &&
          m.value("overstep_walk_optimization_budget_use_ratio_count") >= 1)
        break;
    }
    std::this_thread::sleep_for(100ms);
  }
  ASSERT_TRUE(m.errors.empty()) << m.errors.front();
  ASSERT_GE(m.value("overstep_walk_optimized_steps_total"), 1) << d.err();
  EXPECT_GE(m.value("overstep_walk_optimization_iterations_count"), 1);
  EXPECT_GE(m.value("overstep_walk_optimization_budget_use_ratio_count"), 1);
  EXPECT_LE(m.value("overstep_walk_optimized_steps_improved_total"), m.value("overstep_walk_optimized_steps_total"));
  // The last optimised step: a real budget (the step before it was running), its evaluated cost,
  // the estimate of the iterations that fit (an attempted step had time for at least one).
  EXPECT_GT(m.value("overstep_walk_optimization_last_budget_seconds"), 0);
  EXPECT_GT(m.value("overstep_walk_optimization_last_seconds"), 0);
  EXPECT_GT(m.value("overstep_walk_optimization_last_cost_before"), 0);
  EXPECT_TRUE(std::isfinite(m.value("overstep_walk_optimization_last_cost_after")));
  EXPECT_GE(m.value("overstep_walk_optimization_last_estimated_iterations"), 1);
  EXPECT_EQ(m.value("overstep_walk_failures_total", {{"stage", "plan"}}), 0) << d.err();
  EXPECT_EQ(m.value("overstep_control_estop"), 0);
  EXPECT_EQ(m.value("overstep_control_controller_failures_total"), 0);

  d.signal(SIGTERM);
  const auto code = d.wait(Millis(30000));
  ASSERT_TRUE(code.has_value()) << "did not stop with the walking stage running";
  EXPECT_EQ(*code, 0) << d.err();
}
