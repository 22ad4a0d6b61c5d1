// Integration tests of the real overstepd binary: started as a child process on a free port of
// 127.0.0.1 with a temporary configuration, driven over HTTP and with signals.
#include <gtest/gtest.h>

#include <fstream>
#include <regex>

#include "daemon/daemon_process.hpp"
#include "web/test_http.hpp"
#include "support/build_paths.hpp"

namespace t = overstep::testing;
using namespace std::chrono_literals;
using t::Millis;

namespace {

std::string config(std::uint16_t port, const std::string& level = "info",
                   const std::string& extra = "") {
  return "log:\n  level: " + level + "\n  format: text\nhttp:\n  port: " + std::to_string(port) +
         "\n  limits:\n    idle_timeout: 0.5\nrealtime:\n  mlockall: false\nperception:\n"
         "  enabled: false\nwalking:\n  enabled: false\n" + extra;
}

// The capture-time span of a TUM recording folder (first to last stamp of depth.txt), seconds.
double recordingSpanSeconds(const std::string& folder) {
  std::ifstream in(folder + "/depth.txt");
  std::string line;
  double first = -1, last = -1;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    const double stamp = std::stod(line);
    if (first < 0) first = stamp;
    last = stamp;
  }
  return last - first;
}

// Polls GET path until it answers `status` (bounded); returns the last reply.
t::Reply waitForStatus(std::uint16_t port, const std::string& path, int status,
                       t::Child& child, Millis timeout = Millis(20000)) {
  const auto end = t::SteadyClock::now() + timeout;
  t::Reply r;
  while (t::SteadyClock::now() < end && child.running()) {
    r = t::get(port, path, Millis(1000));
    if (r.status == status) return r;
    child.wait(Millis(20));
  }
  return r;
}

// Polls /metrics until the sample has the value (bounded).
bool waitForMetric(std::uint16_t port, const std::string& name,
                   const std::map<std::string, std::string>& labels, double value,
                   Millis timeout = Millis(10000)) {
  const auto end = t::SteadyClock::now() + timeout;
  while (t::SteadyClock::now() < end) {
    const auto r = t::get(port, "/metrics", Millis(1000));
    if (r.status == 200 && t::parseExposition(r.body).value(name, labels) == value) return true;
    std::this_thread::sleep_for(20ms);
  }
  return false;
}

// Polls /readyz until a stage reports an error (bounded); returns the last reply.
t::Reply waitForStageError(std::uint16_t port, Millis timeout = Millis(20000)) {
  const auto end = t::SteadyClock::now() + timeout;
  t::Reply r;
  while (t::SteadyClock::now() < end) {
    r = t::get(port, "/readyz");
    if (r.body.find("\"error\"") != std::string::npos) break;
    std::this_thread::sleep_for(20ms);
  }
  return r;
}

}  // namespace

TEST(Overstepd, VersionHelpAndBadUsage) {
  auto r = t::run(t::binary("overstepd"), {"--version"});
  EXPECT_EQ(r.code, 0);
  EXPECT_NE(r.out.find("overstepd 0."), std::string::npos) << r.out;
  r = t::run(t::binary("overstepd"), {"--help"});
  EXPECT_EQ(r.code, 0);
  EXPECT_NE(r.out.find("--check-config"), std::string::npos);
  r = t::run(t::binary("overstepd"), {"--frobnicate"});
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("unknown argument '--frobnicate'"), std::string::npos) << r.err;
  r = t::run(t::binary("overstepd"), {"--config"});
  EXPECT_EQ(r.code, 2);
  r = t::run(t::binary("overstepd"), {"--print-defaults"});
  EXPECT_EQ(r.code, 0);
  EXPECT_NE(r.out.find("port: 8080"), std::string::npos);
}

TEST(Overstepd, InvalidConfigurationDoesNotStart) {
  t::TempDir dir;
  const auto file = dir.write("bad.yaml", "http:\n  prot: 8080\n");
  auto r = t::run(t::binary("overstepd"), {"--config", file.string()});
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find(file.string() + ":2:3: error: key 'http.prot': unknown key (did you mean "
                                       "'http.port'?)"),
            std::string::npos)
      << r.err;
  EXPECT_NE(r.err.find("not starting"), std::string::npos);
  r = t::run(t::binary("overstepd"), {"--config", (dir.path() / "missing.yaml").string()});
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("No such file"), std::string::npos) << r.err;
}

TEST(Overstepd, CheckConfig) {
  t::TempDir dir;
  const auto good = dir.write("good.yaml", config(8080));
  const auto bad = dir.write("bad.yaml", "http:\n  port: 70000\n");
  auto r = t::run(t::binary("overstepd"), {"--check-config", "--config", good.string()});
  EXPECT_EQ(r.code, 0) << r.err;
  r = t::run(t::binary("overstepd"), {"--check-config", "-c", bad.string()});
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find(bad.string() + ":2:9: error: key 'http.port': 70000 is out of range"),
            std::string::npos)
      << r.err;
  // The same through the command-line tool.
  r = t::run(t::binary("overstep"), {"check-config", good.string()});
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find(": ok"), std::string::npos);
  r = t::run(t::binary("overstep"), {"check-config", good.string(), bad.string()});
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find(":2:9:"), std::string::npos);
  r = t::run(t::binary("overstep"), {"check-config"});
  EXPECT_EQ(r.code, 2);
  r = t::run(t::binary("overstep"), {"check-config", "--defaults"});
  EXPECT_EQ(r.code, 0);
  EXPECT_NE(r.out.find("header_bytes: 16384"), std::string::npos);
  r = t::run(t::binary("overstep"), {"check-config",
                                     std::string(OVERSTEP_SOURCE_DIR) + "/config/overstepd.yaml"});
  EXPECT_EQ(r.code, 0) << r.err;
  r = t::run(t::binary("overstep"), {"version"});
  EXPECT_EQ(r.code, 0);
}

// The whole lifecycle: start, ready, metrics, reload (changed, then invalid), robustness against a
// misbehaving client, clean stop on SIGTERM within 2 s.
TEST(Overstepd, LifecycleReloadAndCleanStop) {
  t::TempDir dir;
  const std::uint16_t port = t::freePort();
  ASSERT_NE(port, 0);
  const auto file = dir.write("overstepd.yaml", config(port));
  t::Child d(t::binary("overstepd"), {"--config", file.string()}, dir);

  const auto ready = waitForStatus(port, "/readyz", 200, d);
  ASSERT_EQ(ready.status, 200) << d.err();
  EXPECT_NE(ready.body.find("\"ready\":true"), std::string::npos) << ready.body;
  EXPECT_EQ(t::get(port, "/healthz").status, 200);

  // /metrics in Prometheus text format 0.0.4, with real figures.
  auto m = t::get(port, "/metrics");
  ASSERT_EQ(m.status, 200);
  EXPECT_EQ(m.headers["content-type"], "text/plain; version=0.0.4; charset=utf-8");
  auto e = t::parseExposition(m.body);
  ASSERT_TRUE(e.errors.empty()) << e.errors.front() << "\n" << m.body;
  EXPECT_EQ(e.type["overstep_uptime_seconds"], "gauge");
  EXPECT_GT(e.value("overstep_uptime_seconds"), 0.0);
  EXPECT_EQ(e.value("overstep_lifecycle_state", {{"state", "active"}}), 1);
  EXPECT_EQ(e.value("overstep_lifecycle_state", {{"state", "configuring"}}), 0);
  EXPECT_EQ(e.value("overstep_ready"), 1);
  EXPECT_EQ(e.type["overstep_config_reloads_total"], "counter");
  EXPECT_EQ(e.value("overstep_config_reloads_total", {{"result", "success"}}), 0);
  EXPECT_GE(e.value("overstep_http_requests_total", {{"code", "200"}}), 2);
  EXPECT_GT(e.value("process_resident_memory_bytes"), 0);
  EXPECT_EQ(t::get(port, "/nope").status, 404);
  const auto wrong = t::request(port, "POST", "/metrics");
  EXPECT_EQ(wrong.status, 405);
  EXPECT_EQ(wrong.headers.at("allow"), "GET, HEAD");

  // A client that connects and sends nothing is closed after http.limits.idle_timeout (0.5 s),
  // while others are served.
  {
    t::Socket idle = t::connectLocal(port);
    ASSERT_TRUE(idle.valid());
    bool closed = false;
    int served = 0;
    const auto end = t::SteadyClock::now() + 10s;
    while (!closed && t::SteadyClock::now() < end) {
      served += t::get(port, "/healthz").status == 200;
      closed = t::readToClose(idle, Millis(20)).closed;
    }
    EXPECT_TRUE(closed);
    EXPECT_GT(served, 0);
    const auto big = t::connectLocal(port);
    t::sendAll(big, "GET /metrics HTTP/1.1\r\nX: " + std::string(17 * 1024, 'x') + "\r\n\r\n");
    const auto r = t::parseReply(t::readToClose(big, Millis(3000)).data);
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, 431);
    const auto garbage = t::connectLocal(port);
    t::sendAll(garbage, "HELLO\r\n\r\n");
    const auto g = t::parseReply(t::readToClose(garbage, Millis(3000)).data);
    ASSERT_TRUE(g);
    EXPECT_EQ(g->status, 400);
  }

  // SIGHUP with a changed log level: applied.
  dir.write("overstepd.yaml", config(port, "debug"));
  d.signal(SIGHUP);
  EXPECT_TRUE(waitForMetric(port, "overstep_config_reloads_total", {{"result", "success"}}, 1))
      << d.err();
  EXPECT_NE(d.err().find("log.level: info -> debug"), std::string::npos) << d.err();

  // SIGHUP with a non-reloadable change: kept until a restart, and said so.
  dir.write("overstepd.yaml", config(port == 65535 ? port - 1 : port + 1, "debug"));
  d.signal(SIGHUP);
  EXPECT_TRUE(waitForMetric(port, "overstep_config_reloads_total", {{"result", "success"}}, 2));
  EXPECT_NE(d.err().find("http.port: changed to"), std::string::npos) << d.err();
  EXPECT_EQ(t::get(port, "/healthz").status, 200);  // still on the old port

  // SIGHUP with an invalid file: rejected, the old configuration stays, still serving.
  const std::string invalid = config(port, "debug") + "bogus_key: 1\n";
  dir.write("overstepd.yaml", invalid);
  d.signal(SIGHUP);
  EXPECT_TRUE(waitForMetric(port, "overstep_config_reloads_total", {{"result", "failure"}}, 1));
  const std::string log = d.err();
  EXPECT_NE(log.find(file.string() + ":14:1: error: key 'bogus_key': unknown key"),
            std::string::npos)
      << log;
  EXPECT_NE(log.find("keeping the running configuration"), std::string::npos);
  EXPECT_EQ(t::get(port, "/readyz").status, 200);
  m = t::get(port, "/metrics");
  e = t::parseExposition(m.body);
  EXPECT_TRUE(e.errors.empty());
  EXPECT_EQ(e.value("overstep_config_reloads_total", {{"result", "success"}}), 2);

  // SIGTERM: clean stop, exit 0, within 2 s.
  d.signal(SIGTERM);
  const auto code = d.wait(Millis(2000));
  ASSERT_TRUE(code.has_value()) << "overstepd did not stop within 2 s after SIGTERM";
  EXPECT_EQ(*code, 0) << d.err();
  const std::string final_log = d.err();
  EXPECT_NE(final_log.find("SIGTERM received"), std::string::npos);
  EXPECT_NE(final_log.find("lifecycle: active -> deactivating"), std::string::npos);
  EXPECT_NE(final_log.find("stopped cleanly"), std::string::npos) << final_log;
  EXPECT_EQ(t::get(port, "/healthz", Millis(500)).status, 0);  // nothing listens any more
}

TEST(Overstepd, SigintStopsCleanly) {
  t::TempDir dir;
  const std::uint16_t port = t::freePort();
  t::Child d(t::binary("overstepd"), {"--config", dir.write("c.yaml", config(port)).string()}, dir);
  ASSERT_EQ(waitForStatus(port, "/readyz", 200, d).status, 200) << d.err();
  d.signal(SIGINT);
  const auto code = d.wait(Millis(2000));
  ASSERT_TRUE(code.has_value());
  EXPECT_EQ(*code, 0);
}

TEST(Overstepd, PortInUseIsAClearErrorWithExitCode1) {
  t::TempDir dir;
  // Hold a listening socket on a port.
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  socklen_t len = sizeof a;
  ASSERT_EQ(::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a), 0);
  ASSERT_EQ(::listen(fd, 4), 0);
  ASSERT_EQ(::getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len), 0);
  const std::uint16_t port = ntohs(a.sin_port);
  t::Child d(t::binary("overstepd"), {"--config", dir.write("c.yaml", config(port)).string()}, dir);
  const auto code = d.wait(Millis(20000));
  ::close(fd);
  ASSERT_TRUE(code.has_value()) << "overstepd kept running on a port in use";
  EXPECT_EQ(*code, 1);
  const std::string err = d.err();
  EXPECT_NE(err.find("cannot listen on 127.0.0.1:" + std::to_string(port) +
                     ": address already in use"),
            std::string::npos)
      << err;
}

// systemd integration: READY=1, WATCHDOG=1 at half of WATCHDOG_USEC, RELOADING=1, STOPPING=1.
TEST(Overstepd, NotifiesSystemd) {
  t::TempDir dir;
  t::NotifySocket sock(dir.path() / "notify");
  ASSERT_TRUE(sock.ok());
  const std::uint16_t port = t::freePort();
  const auto file = dir.write("c.yaml", config(port));
  t::Child d(t::binary("overstepd"), {"--config", file.string()}, dir,
             {{"NOTIFY_SOCKET", sock.path().string()}, {"WATCHDOG_USEC", "200000"}});
  ASSERT_TRUE(sock.waitFor("READY=1", 20s)) << d.err();
  EXPECT_TRUE(sock.waitFor("WATCHDOG=1", 5s));
  EXPECT_TRUE(sock.waitFor("WATCHDOG=1", 5s));
  EXPECT_NE(d.err().find("watchdog every 100 ms"), std::string::npos) << d.err();
  d.signal(SIGHUP);
  EXPECT_TRUE(sock.waitFor("RELOADING=1", 10s));
  EXPECT_TRUE(sock.waitFor("READY=1", 10s));
  EXPECT_TRUE(waitForMetric(port, "overstep_config_reloads_total", {{"result", "success"}}, 1));
  const auto m = t::parseExposition(t::get(port, "/metrics").body);
  EXPECT_GE(m.value("overstep_watchdog_notifications_total"), 2);
  d.signal(SIGTERM);
  EXPECT_TRUE(sock.waitFor("STOPPING=1", 5s));
  const auto code = d.wait(Millis(2000));
  ASSERT_TRUE(code.has_value());
  EXPECT_EQ(*code, 0);
}

// The shipped configuration starts and serves /healthz (only the port is changed here) and becomes
// ready (the head camera needs no recording).
TEST(Overstepd, ShippedConfigurationStartsAndServes) {
  t::TempDir dir;
  std::string text = t::readFile(std::string(OVERSTEP_SOURCE_DIR) + "/config/overstepd.yaml");
  const std::uint16_t port = t::freePort();
  text = std::regex_replace(text, std::regex("port: 8080"), "port: " + std::to_string(port));
  ASSERT_NE(text.find("port: " + std::to_string(port)), std::string::npos);
  const auto file = dir.write("overstepd.yaml", text);
  t::Child d(t::binary("overstepd"), {"--config", file.string()}, dir);
  EXPECT_EQ(waitForStatus(port, "/healthz", 200, d).status, 200) << d.err();
  // The shipped configuration's perception source is the simulated head camera (no recording
  // needed): it becomes ready once the walking loop runs and a first frame is perceived.
  const auto r = waitForStatus(port, "/readyz", 200, d, Millis(90000));
  EXPECT_EQ(r.status, 200) << r.body << d.err();
  d.signal(SIGTERM);
  // The shipped configuration walks: a leg in progress is finished first (walking.stop_timeout).
  const auto code = d.wait(Millis(25000));
  ASSERT_TRUE(code.has_value());
  EXPECT_EQ(*code, 0) << d.err();
}

#ifdef OVERSTEP_HAVE_PERCEPTION
// A stage whose data is missing is a clear error on /readyz and in the log, not a crash: the daemon
// keeps serving /healthz and /metrics and stops cleanly.
TEST(Overstepd, StageWithMissingDataIsReportedNotFatal) {
  t::TempDir dir;
  const std::uint16_t port = t::freePort();
  std::string text = config(port);
  text = std::regex_replace(text, std::regex("perception:\n  enabled: false\n"),
                            "perception:\n  enabled: true\n  source: no/such/recording\n");
  t::Child d(t::binary("overstepd"), {"--config", dir.write("c.yaml", text).string()}, dir);
  ASSERT_EQ(waitForStatus(port, "/healthz", 200, d).status, 200) << d.err();
  const t::Reply r = waitForStageError(port);
  EXPECT_EQ(r.status, 503);
  EXPECT_NE(r.body.find("perception.source 'no/such/recording' not found"), std::string::npos)
      << r.body;
  const auto m = t::parseExposition(t::get(port, "/metrics").body);
  EXPECT_TRUE(m.errors.empty());
  EXPECT_EQ(m.value("overstep_stage_state", {{"stage", "perception"}, {"state", "error"}}), 1);
  EXPECT_EQ(m.value("overstep_ready"), 0);
  d.signal(SIGTERM);
  const auto code = d.wait(Millis(2000));
  ASSERT_TRUE(code.has_value());
  EXPECT_EQ(*code, 0) << d.err();
}

// `perception.source: openni2` selects the live camera (it is not looked up as a folder); with no
// camera attached the stage fails saying so, /readyz is not ready and /metrics shows it.
TEST(Overstepd, Openni2SourceWithoutACameraFailsTheStageClearly) {
  t::TempDir dir;
  const std::uint16_t port = t::freePort();
  std::string text = config(port);
  text = std::regex_replace(text, std::regex("perception:\n  enabled: false\n"),
                            "perception:\n  enabled: true\n  source: openni2\n");
  t::Child d(t::binary("overstepd"), {"--config", dir.write("c.yaml", text).string()}, dir);
  ASSERT_EQ(waitForStatus(port, "/healthz", 200, d).status, 200) << d.err();
  const t::Reply r = waitForStageError(port);
  EXPECT_EQ(r.status, 503);
  EXPECT_EQ(r.body.find("not found (looked in"), std::string::npos) << r.body;
  EXPECT_TRUE(r.body.find("no OpenNI2 device attached") != std::string::npos ||
              r.body.find("without OpenNI2") != std::string::npos ||
              r.body.find("OpenNI2 initialisation failed") != std::string::npos)
      << r.body;
  const auto m = t::parseExposition(t::get(port, "/metrics").body);
  EXPECT_EQ(m.value("overstep_stage_state", {{"stage", "perception"}, {"state", "error"}}), 1);
  EXPECT_EQ(m.value("overstep_ready"), 0);
  d.signal(SIGTERM);
  const auto code = d.wait(Millis(2000));
  ASSERT_TRUE(code.has_value());
  EXPECT_EQ(*code, 0) << d.err();
}

// walking.hardware.backend: udp with no robot answering: the walking stage fails at activation
// with the reason; nothing walks. (walking.world: scene, explicitly: on the udp robot `auto`
// needs perception.)
TEST(Overstepd, UdpHardwareWithoutARobotFailsTheWalkingStage) {
  t::TempDir dir;
  const std::uint16_t port = t::freePort();
  std::string text = config(port);
  text = std::regex_replace(text, std::regex("walking:\n  enabled: false\n"),
                            "walking:\n  enabled: true\n  evaluate: false\n  realtime: false\n  world: scene\n"
                            "  hardware:\n    backend: udp\n    robot_port: " + std::to_string(t::freePort()) +
                            "\n    local_address: 127.0.0.1\n    local_port: 0\n    activation_timeout: 0.2\n");
  t::Child d(t::binary("overstepd"), {"--config", dir.write("c.yaml", text).string()}, dir);
  ASSERT_EQ(waitForStatus(port, "/healthz", 200, d, Millis(60000)).status, 200) << d.err();
  const t::Reply r = waitForStageError(port, Millis(60000));
  EXPECT_EQ(r.status, 503);
  EXPECT_NE(r.body.find("udp robot: activation failed: udp: no valid state from the robot at 127.0.0.1:"),
            std::string::npos)
      << r.body;
  // The link counters are on /metrics: start-up packets went out, nothing came back.
  const auto m = t::parseExposition(t::get(port, "/metrics").body);
  EXPECT_GE(m.value("overstep_udp_sent_total"), 1);
  EXPECT_EQ(m.value("overstep_udp_received_total"), 0);
  EXPECT_EQ(m.value("overstep_udp_rejected_total", {{"reason", "bad_crc"}}), 0);
  d.signal(SIGTERM);
  const auto code = d.wait(Millis(5000));
  ASSERT_TRUE(code.has_value());
}

// The perception stage replays the bundled recording and publishes snapshots with live figures.
TEST(Overstepd, PerceptionStageReplaysTheBundledRecording) {
  const std::string rec = std::string(OVERSTEP_BINARY_DIR) + "/share/overstep/recordings/cluttered_course";
  if (!std::filesystem::exists(rec + "/depth.txt")) {
    GTEST_SKIP() << "bundled recording not built (target overstep_recordings)";
  }
  t::TempDir dir;
  const std::uint16_t port = t::freePort();
  std::string text = config(port);
  text = std::regex_replace(text, std::regex("perception:\n  enabled: false\n"),
                            "perception:\n  enabled: true\n  source: " + rec + "\n  rate: 60\n");
  t::Child d(t::binary("overstepd"), {"--config", dir.write("c.yaml", text).string()}, dir);
  const auto ready = waitForStatus(port, "/readyz", 200, d, Millis(60000));
  ASSERT_EQ(ready.status, 200) << ready.body << d.err();
  EXPECT_NE(ready.body.find("\"name\":\"perception\""), std::string::npos) << ready.body;
  EXPECT_TRUE(waitForMetric(port, "overstep_stage_state", {{"stage", "perception"}, {"state", "active"}}, 1));
  // The stage's thread exports a snapshot's figures at its next frame: poll (bounded).
  t::Exposition m;
  const auto end = t::SteadyClock::now() + 20s;
  do {
    m = t::parseExposition(t::get(port, "/metrics").body);
    if (m.value("overstep_perception_snapshots_total") >= 1 && m.value("overstep_perception_confirmations") >= 1 &&
        m.value("overstep_perception_confirmation_latency_seconds_count") >= 1)
      break;
    std::this_thread::sleep_for(20ms);
  } while (t::SteadyClock::now() < end);
  ASSERT_TRUE(m.errors.empty()) << m.errors.front();
  EXPECT_GE(m.value("overstep_perception_snapshots_total"), 1);
  // Obstacles of the recording get published, with their latency from first detection.
  EXPECT_GE(m.value("overstep_perception_confirmations"), 1);
  // The latency is measured in capture time. Its value per frame is pinned by perception's own
  // test (test_issue19: two frame periods at 30 Hz); here the replay drops frames whenever the
  // pipeline is slower than the source (a loaded machine), so each dropped frame adds a period and
  // only the recording's own span bounds it.
  EXPECT_GT(m.value("overstep_perception_confirmation_latency_max_seconds"), 0.0);
  EXPECT_LT(m.value("overstep_perception_confirmation_latency_max_seconds"), recordingSpanSeconds(rec));
  // And per obstacle, once when it is published: a histogram of the same latencies (an obstacle
  // confirmed and removed between two snapshots the stage read is not in it).
  const double published = m.value("overstep_perception_confirmation_latency_seconds_count");
  EXPECT_GE(published, 1);
  EXPECT_LE(published, m.value("overstep_perception_confirmations"));
  EXPECT_GT(m.value("overstep_perception_confirmation_latency_seconds_sum"), 0.0);
  EXPECT_LE(m.value("overstep_perception_confirmation_latency_seconds_sum"),
            published * m.value("overstep_perception_confirmation_latency_max_seconds") + 1e-9);
  EXPECT_GE(m.value("overstep_perception_frames_total"), 1);
  EXPECT_GE(m.value("overstep_perception_frame_seconds_count"), 1);
  // The stage stops between frames: a frame in flight finishes first (seconds under the
  // sanitizers on a loaded machine), so the bound is the service's stop timeout, not a frame time.
  d.signal(SIGTERM);
  const auto code = d.wait(Millis(30000));
  ASSERT_TRUE(code.has_value()) << "did not stop within 30 s with perception running";
  EXPECT_EQ(*code, 0) << d.err();
}
#endif

// overstep walk --hardware udp: bad options are usage errors; no robot is a clear error.
TEST(OverstepCli, WalkOnTheUdpHardware) {
  auto r = t::run(t::binary("overstep"), {"walk", "--scene", "scenes/flat_floor.yaml", "--hardware", "usb"});
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("--hardware needs sim, udp or mujoco"), std::string::npos) << r.err;
  r = t::run(t::binary("overstep"), {"walk", "--scene", "scenes/flat_floor.yaml", "--robot", "1.2.3.4:99999"});
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("--robot needs HOST[:PORT]"), std::string::npos) << r.err;
  const std::string robot = "127.0.0.1:" + std::to_string(t::freePort());
  r = t::run(t::binary("overstep"),
             {"walk", "--scene", "scenes/flat_floor.yaml", "--goal", "0.3,0,0", "--no-evaluate", "--hardware", "udp",
              "--robot", robot, "--local", "127.0.0.1:0", "--activation-timeout", "0.2"},
             Millis(120000));
  EXPECT_EQ(r.code, 2) << r.out << r.err;
  EXPECT_NE(r.err.find("udp hardware: activation failed: udp: no valid state from the robot at " + robot + " within 200 ms"),
            std::string::npos)
      << r.err;
}

// overstep perceive: the camera spec is not a folder; a folder that yields no frame is an error;
// a folder without ground truth is an error unless --no-poses.
TEST(OverstepCli, PerceiveSourcesAndEmptyRuns) {
  auto r = t::run(t::binary("overstep"), {"perceive", "--input", "openni2", "--frames", "1"});
  EXPECT_EQ(r.code, 2);
  EXPECT_EQ(r.err.find("recording folder not found"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("openni2"), std::string::npos) << r.err;
  t::TempDir dir;
  const auto rec = dir.path() / "rec";
  std::filesystem::create_directories(rec);
  dir.write("rec/depth.txt", "# timestamp filename\n1.0 depth/1.0.png\n");  // the image is missing
  dir.write("rec/camera.yaml", "width: 640\nheight: 480\nfx: 525\nfy: 525\ncx: 319.5\ncy: 239.5\n");
  r = t::run(t::binary("overstep"), {"perceive", "--input", rec.string()});
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("groundtruth.txt: not found"), std::string::npos) << r.err;
  dir.write("rec/groundtruth.txt", "1.0 0 0 1 0 0 0 1\n");
  r = t::run(t::binary("overstep"), {"perceive", "--input", rec.string(), "--quiet"});
  EXPECT_EQ(r.code, 1) << r.out << r.err;
  EXPECT_NE(r.err.find("no frame was processed"), std::string::npos) << r.err;
}

// An e-stop timeout shorter than the watchdog timeout is a configuration error of the stage.
TEST(Overstepd, EStopTimeoutShorterThanTheWatchdogIsAnError) {
  t::TempDir dir;
  const std::uint16_t port = t::freePort();
  std::string text = config(port);
  text = std::regex_replace(text, std::regex("walking:\n  enabled: false\n"),
                            "walking:\n  enabled: true\n  hardware:\n    watchdog_timeout: 0.05\n"
                            "    estop_timeout: 0.01\n");
  t::Child d(t::binary("overstepd"), {"--config", dir.write("c.yaml", text).string()}, dir);
  ASSERT_EQ(waitForStatus(port, "/healthz", 200, d).status, 200) << d.err();
  const t::Reply r = waitForStageError(port);
  EXPECT_EQ(r.status, 503);
  EXPECT_NE(r.body.find("walking.hardware.estop_timeout (0.010000 s) must not be shorter than "
                        "walking.hardware.watchdog_timeout (0.050000 s)"),
            std::string::npos)
      << r.body;
  d.signal(SIGTERM);
  d.wait(Millis(5000));
}

#ifdef OVERSTEP_HAVE_PERCEPTION
// Issue 12: the shipped configuration walks on what the simulated head camera sees — the walking
// stage takes perception's snapshots as its world before each plan (no ground truth into the
// planner) and the judge finds no contact with the true scene.
TEST(Overstepd, ShippedConfigurationWalksOnWhatTheHeadCameraSees) {
  t::TempDir dir;
  std::string text = t::readFile(std::string(OVERSTEP_SOURCE_DIR) + "/config/overstepd.yaml");
  const std::uint16_t port = t::freePort();
  text = std::regex_replace(text, std::regex("port: 8080"), "port: " + std::to_string(port));
  ASSERT_NE(text.find("source: head_camera"), std::string::npos);
  t::Child d(t::binary("overstepd"), {"--config", dir.write("overstepd.yaml", text).string()}, dir);
  const auto ready = waitForStatus(port, "/readyz", 200, d, Millis(60000));
  ASSERT_EQ(ready.status, 200) << ready.body << d.err();
  t::Exposition m;
  const auto end = t::SteadyClock::now() + 180s;
  do {
    m = t::parseExposition(t::get(port, "/metrics").body);
    if (m.value("overstep_walk_world_updates_total") >= 1 && m.value("overstep_walk_steps_completed_total") >= 4) break;
    std::this_thread::sleep_for(100ms);
  } while (t::SteadyClock::now() < end && d.running());
  ASSERT_TRUE(m.errors.empty()) << m.errors.front();
  EXPECT_GE(m.value("overstep_walk_world_updates_total"), 1) << d.err();
  EXPECT_GE(m.value("overstep_walk_steps_completed_total"), 4) << d.err();
  EXPECT_GE(m.value("overstep_perception_snapshots_total"), 1);
  EXPECT_EQ(m.value("overstep_walk_truth_collisions_total"), 0);
  EXPECT_NE(d.err().find("planning on perception's world"), std::string::npos) << d.err();
  d.signal(SIGTERM);
  const auto code = d.wait(Millis(30000));
  ASSERT_TRUE(code.has_value());
  EXPECT_EQ(*code, 0) << d.err();
}
#endif
