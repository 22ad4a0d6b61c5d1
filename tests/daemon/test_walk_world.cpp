// "Don't walk blind": what the walking stage plans on (walking.world) and what it does when the
// perception it depends on failed or stalls — the robot stands, the stage says why on /readyz and
// /metrics, and it never falls back to the scene's ground truth. Unit tests of the choice and of
// the freshness watch; integration tests of the real overstepd. Bounded waits, no timing
// assertions.
#include <gtest/gtest.h>

#include <filesystem>
#include <memory>
#include <regex>
#include <thread>

#include "daemon/daemon_process.hpp"
#include "overstep/daemon/walk_stage.hpp"
#include "overstep/model/world_snapshot.hpp"
#include "support/wait.hpp"
#include "web/test_http.hpp"
#include "support/build_paths.hpp"

namespace t = overstep::testing;
namespace d = overstep::daemon;
using namespace std::chrono_literals;
using t::Millis;
using overstep::test::waitUntil;

TEST(WalkWorld, ChoiceNeverPlansTheRealRobotOnAFileByDefault) {
  using W = d::WalkWorld;
  EXPECT_EQ(d::chooseWalkWorld("scene", false, "sim"), W::Scene);
  EXPECT_EQ(d::chooseWalkWorld("scene", true, "sim"), W::Scene);
  EXPECT_EQ(d::chooseWalkWorld("scene", false, "udp"), W::Scene);  // explicit: the stage warns
  EXPECT_EQ(d::chooseWalkWorld("perception", true, "sim"), W::Perception);
  EXPECT_EQ(d::chooseWalkWorld("perception", true, "udp"), W::Perception);
  // auto: perception whenever a perception stage is configured (whether or not it comes up)
  EXPECT_EQ(d::chooseWalkWorld("auto", true, "sim"), W::Perception);
  EXPECT_EQ(d::chooseWalkWorld("auto", true, "udp"), W::Perception);
  EXPECT_EQ(d::chooseWalkWorld("auto", false, "sim"), W::Scene);
  try {
    d::chooseWalkWorld("auto", false, "udp");
    ADD_FAILURE() << "auto on the udp robot without perception must be an error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("walking.world: auto on the udp robot needs perception"), std::string::npos)
        << e.what();
  }
  try {
    d::chooseWalkWorld("perception", false, "sim");
    ADD_FAILURE() << "perception without a perception stage must be an error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("perception.enabled: true"), std::string::npos) << e.what();
  }
}

TEST(WalkWorld, PerceptionWatchFreshStaleMissingAndBack) {
  using C = d::PerceptionWatch::Clock;
  const C::time_point t0{};
  // A perception stage that did not come up: never fresh.
  d::PerceptionWatch none(nullptr, 1s, t0);
  EXPECT_NE(none.check(t0).find("the perception stage is not running"), std::string::npos);
  EXPECT_NE(none.check(t0 + 1h).find("the perception stage is not running"), std::string::npos);

  overstep::model::SnapshotChannel ch;
  d::PerceptionWatch w(&ch, 1s, t0);
  // Nothing published yet: the robot waits for a first world (however long that takes).
  EXPECT_NE(w.check(t0).find("waiting for perception's first world snapshot"), std::string::npos);
  EXPECT_NE(w.check(t0 + 10s).find("waiting for perception's first world snapshot"), std::string::npos);
  ch.publish(std::make_shared<overstep::model::WorldSnapshot>());
  EXPECT_EQ(w.check(t0 + 10s), "");
  EXPECT_EQ(w.check(t0 + 10s + 900ms), "");  // within the timeout of the last new snapshot
  const std::string stale = w.check(t0 + 11s + 500ms);
  EXPECT_NE(stale.find("perception stalled: no new world snapshot for 1.5 s (walking.perception_timeout 1.0 s)"),
            std::string::npos)
      << stale;
  // A new snapshot: fresh again at once.
  ch.publish(std::make_shared<overstep::model::WorldSnapshot>());
  EXPECT_EQ(w.check(t0 + 12s), "");
  EXPECT_NE(w.check(t0 + 13s + 100ms), "");
}

namespace {

std::string walkConfig(std::uint16_t port, const std::string& perception, const std::string& walking_extra = "") {
  return "log:\n  level: info\n  format: text\nhttp:\n  port: " + std::to_string(port) +
         "\nrealtime:\n  mlockall: false\nperception:\n" + perception +
         "walking:\n  enabled: true\n  scene: scenes/flat_floor.yaml\n  goal: [0.6, 0.0, 0.0]\n"
         "  pause: 0.2\n  realtime: false\n" + walking_extra;
}

t::Exposition scrape(std::uint16_t port) { return t::parseExposition(t::get(port, "/metrics", Millis(2000)).body); }

}  // namespace

// The udp robot has no ground truth: walking.world auto without perception is a configuration
// error of the walking stage (named on /readyz), not a walk on the scene file.
TEST(Overstepd, AutoWorldOnTheUdpRobotWithoutPerceptionIsAnError) {
  t::TempDir dir;
  const std::uint16_t port = t::freePort();
  const std::string text = walkConfig(port, "  enabled: false\n",
                                      "  hardware:\n    backend: udp\n    robot_port: " + std::to_string(t::freePort()) +
                                          "\n    local_address: 127.0.0.1\n    local_port: 0\n");
  t::Child c(t::binary("overstepd"), {"--config", dir.write("c.yaml", text).string()}, dir);
  t::Reply r;
  ASSERT_TRUE(waitUntil([&] { return (r = t::get(port, "/readyz", Millis(1000))).body.find("\"error\"") != std::string::npos; },
                        Millis(60000)))
      << r.body << c.err();
  EXPECT_EQ(r.status, 503);
  EXPECT_NE(r.body.find("walking.world: auto on the udp robot needs perception"), std::string::npos) << r.body;
  const auto m = scrape(port);
  EXPECT_EQ(m.value("overstep_stage_state", {{"stage", "walking"}, {"state", "error"}}), 1);
  c.signal(SIGTERM);
  const auto code = c.wait(Millis(5000));
  ASSERT_TRUE(code.has_value());
  EXPECT_EQ(*code, 0) << c.err();
}

#ifdef OVERSTEP_HAVE_PERCEPTION
// The camera is missing (openni2 with no device): the perception stage fails, the walking stage
// comes up (the control loop holds the standing posture) but plans no leg — not on the scene's
// ground truth either — and says why; /readyz is not ready, /metrics shows both.
TEST(Overstepd, FailedPerceptionLeavesTheRobotStanding) {
  t::TempDir dir;
  const std::uint16_t port = t::freePort();
  t::Child c(t::binary("overstepd"),
             {"--config", dir.write("c.yaml", walkConfig(port, "  enabled: true\n  source: openni2\n")).string()}, dir);
  t::Exposition m;
  ASSERT_TRUE(waitUntil([&] { return (m = scrape(port)).value("overstep_walk_perception_blocked") == 1; }, Millis(90000)))
      << c.err();
  EXPECT_EQ(m.value("overstep_stage_state", {{"stage", "perception"}, {"state", "error"}}), 1);
  EXPECT_EQ(m.value("overstep_stage_state", {{"stage", "walking"}, {"state", "active"}}), 1);
  EXPECT_EQ(m.value("overstep_ready"), 0);
  EXPECT_EQ(m.value("overstep_control_running"), 1);  // holding the posture
  EXPECT_EQ(m.value("overstep_walk_legs_started_total"), 0);
  EXPECT_EQ(m.value("overstep_walk_steps_planned_total"), 0);
  EXPECT_EQ(m.value("overstep_walk_steps_completed_total"), 0);
  const t::Reply r = t::get(port, "/readyz");
  EXPECT_EQ(r.status, 503);
  EXPECT_NE(r.body.find("standing: the perception stage is not running (see /readyz): no world to plan on"),
            std::string::npos)
      << r.body;
  EXPECT_NE(c.err().find("the perception stage did not come up"), std::string::npos) << c.err();
  EXPECT_EQ(c.err().find("planning on the scene's ground truth"), std::string::npos) << c.err();
  c.signal(SIGTERM);
  const auto code = c.wait(Millis(10000));
  ASSERT_TRUE(code.has_value());
  EXPECT_EQ(*code, 0) << c.err();
}

// Perception stalls (a recording that ends, perception.loop: false): no step is planned on the
// stale world; the robot finishes the step it is in (when it walks) and stands, the stage says
// why, /readyz is not ready, no joint limit is touched.
TEST(Overstepd, StalledPerceptionStopsTheWalkAndTheRobotStands) {
  const std::string rec = std::string(OVERSTEP_BINARY_DIR) + "/share/overstep/recordings/cluttered_course";
  if (!std::filesystem::exists(rec + "/depth.txt")) GTEST_SKIP() << "bundled recording not built (overstep_recordings)";
  t::TempDir dir;
  const std::uint16_t port = t::freePort();
  const std::string text =
      walkConfig(port, "  enabled: true\n  source: " + rec + "\n  rate: 10\n  loop: false\n",
                 "  perception_timeout: 0.5\n  evaluate: false\n");
  t::Child c(t::binary("overstepd"), {"--config", dir.write("c.yaml", text).string()}, dir);
  t::Exposition m;
  t::Reply r;
  ASSERT_TRUE(waitUntil([&] {
    r = t::get(port, "/readyz", Millis(1000));
    if (r.body.find("standing: perception stalled: no new world snapshot for") == std::string::npos) return false;
    m = scrape(port);
    return m.value("overstep_walk_perception_blocked") == 1 && m.value("overstep_walk_walking") == 0;
  }, Millis(120000))) << r.body << c.err();
  EXPECT_EQ(r.status, 503);
  EXPECT_GE(m.value("overstep_perception_snapshots_total"), 1);  // it did see a world first
  // Standing: nothing more is planned while the world is stale.
  const double planned = m.value("overstep_walk_steps_planned_total");
  const double legs = m.value("overstep_walk_legs_started_total");
  std::this_thread::sleep_for(2s);
  m = scrape(port);
  EXPECT_EQ(m.value("overstep_walk_perception_blocked"), 1);
  EXPECT_EQ(m.value("overstep_walk_steps_planned_total"), planned);
  EXPECT_EQ(m.value("overstep_walk_legs_started_total"), legs);
  EXPECT_EQ(m.value("overstep_control_safety_clamps_total", {{"kind", "position"}}), 0);
  EXPECT_GT(m.value("overstep_control_joint_limit_margin_radians"), 0);
  EXPECT_EQ(m.value("overstep_control_estop"), 0);
  EXPECT_NE(c.err().find("walking: no step is planned: perception stalled"), std::string::npos) << c.err();
  c.signal(SIGTERM);
  const auto code = c.wait(Millis(30000));
  ASSERT_TRUE(code.has_value());
  EXPECT_EQ(*code, 0) << c.err();
}
#endif
