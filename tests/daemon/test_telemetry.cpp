// The dashboard's telemetry pieces on their own: the per-step cost integration of the posture tap
// (driven cycle by cycle through the real PatternHandover, allocation-free on the control thread),
// the hub's plan records, the decimated depth preview, and the JSON of the perception channels
// (foxglove.PointCloud bytes, the camera frustum) and of a step's cost; a bad recordings folder.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>

#include "overstep/daemon/config.hpp"
#include "overstep/daemon/daemon_schema.hpp"
#include "overstep/daemon/dashboard.hpp"
#include "overstep/daemon/stage.hpp"
#include "overstep/daemon/telemetry.hpp"
#include "overstep/daemon/telemetry_encode.hpp"
#include "overstep/web/metrics.hpp"
#include "overstep/runtime/pattern_handover.hpp"
#include "overstep/runtime/pipeline.hpp"
#include "overstep/sim/scene.hpp"
#include "support/alloc_counter.hpp"
#include "support/build_paths.hpp"

namespace d = overstep::daemon;
namespace tj = overstep::daemon::telemetry;
namespace rt = overstep::runtime;
namespace pl = overstep::planning;
namespace m = overstep::model;

namespace {

std::vector<unsigned char> unbase64(const std::string& s) {
  auto val = [](char c) -> int {
    if (c >= 'A' && c <= 'Z') return c - 'A';
    if (c >= 'a' && c <= 'z') return c - 'a' + 26;
    if (c >= '0' && c <= '9') return c - '0' + 52;
    return c == '+' ? 62 : c == '/' ? 63 : -1;
  };
  std::vector<unsigned char> out;
  std::uint32_t acc = 0;
  int bits = 0;
  for (char c : s) {
    const int v = val(c);
    if (v < 0) break;  // '=' padding
    acc = (acc << 6) | static_cast<std::uint32_t>(v);
    bits += 6;
    if (bits >= 8) {
      bits -= 8;
      out.push_back(static_cast<unsigned char>((acc >> bits) & 0xff));
    }
  }
  return out;
}

// A 64 x 48 frame looking along +x from (0, 0, 1): every pixel 2 m deep but a 10-pixel border of
// holes.
m::RgbdFrame syntheticFrame() {
  m::RgbdFrame f;
  f.intrinsics.width = 64;
  f.intrinsics.height = 48;
  f.intrinsics.fx = f.intrinsics.fy = 50.0;
  f.intrinsics.cx = 32.0;
  f.intrinsics.cy = 24.0;
  f.depth.assign(64 * 48, 0);
  for (int v = 10; v < 38; ++v)
    for (int u = 10; u < 54; ++u) f.depth[static_cast<std::size_t>(v) * 64 + u] = static_cast<std::uint16_t>(2.0 * m::RgbdFrame::kDepthScale);
  // Optical frame (z forward, x right, y down) -> world (x forward, y left, z up).
  Eigen::Matrix3d R;
  R << 0, 0, 1, -1, 0, 0, 0, -1, 0;
  f.world_T_camera.linear() = R;
  f.world_T_camera.translation() = Eigen::Vector3d(0, 0, 1);
  f.has_pose = true;
  f.sequence = 7;
  return f;
}

}  // namespace

TEST(DepthPreview, KeepsOnlyTheCameraUntilTheCloudIsWanted) {
  d::DepthPreviewSlot slot(200, 100.0);
  const m::RgbdFrame f = syntheticFrame();
  slot.offer(f);
  auto p = slot.latest();
  ASSERT_TRUE(p);
  EXPECT_EQ(p->sequence, 7u);
  EXPECT_TRUE(p->xyz.empty());
  EXPECT_TRUE(p->world_T_camera.isApprox(f.world_T_camera));
}

TEST(DepthPreview, DecimatesToAtMostMaxPointsInTheWorldFrame) {
  d::DepthPreviewSlot slot(200, 1e6);  // clamped to 100 Hz: the second offer may be skipped
  slot.want(true);
  const m::RgbdFrame f = syntheticFrame();
  slot.offer(f);
  const auto p = slot.latest();
  ASSERT_TRUE(p);
  const std::size_t n = p->xyz.size() / 3;
  EXPECT_GT(n, 50u);  // 28 x 44 valid pixels: a grid of about 200 of them
  EXPECT_LE(n, 200u);
  for (std::size_t i = 0; i < n; ++i) {
    // 2 m in front of the camera (world x), within the image's field of view.
    EXPECT_NEAR(p->xyz[3 * i], 2.0f, 1e-4f);
    EXPECT_LE(std::abs(p->xyz[3 * i + 1]), 2.0f * 22.0f / 50.0f + 1e-4f);
    EXPECT_LE(std::abs(p->xyz[3 * i + 2] - 1.0f), 2.0f * 14.0f / 50.0f + 1e-4f);
  }
  // Without a pose there is nothing to place: the previous preview stays.
  m::RgbdFrame nopose = f;
  nopose.has_pose = false;
  nopose.sequence = 8;
  slot.offer(nopose);
  EXPECT_EQ(slot.latest()->sequence, 7u);
}

TEST(TelemetryJson, PointCloudCarriesTheFloatsAsBase64) {
  const std::vector<float> xyz = {1.0f, -2.5f, 0.125f, 3.0f, 4.0f, 5.0f};
  const tj::json j = tj::pointCloud(42, xyz);
  EXPECT_EQ(j["point_stride"], 12);
  EXPECT_EQ(j["frame_id"], "world");
  ASSERT_EQ(j["fields"].size(), 3u);
  EXPECT_EQ(j["fields"][2]["name"], "z");
  EXPECT_EQ(j["fields"][2]["offset"], 8);
  EXPECT_EQ(j["fields"][2]["type"], 7);  // FLOAT32
  const auto bytes = unbase64(j["data"].get<std::string>());
  ASSERT_EQ(bytes.size(), xyz.size() * 4);
  std::vector<float> back(xyz.size());
  std::memcpy(back.data(), bytes.data(), bytes.size());
  EXPECT_EQ(back, xyz);
  // Padding: 4 bytes (one left over: "=="), 8 bytes (two left over: "=").
  for (const std::vector<float>& v : {std::vector<float>{1.5f}, std::vector<float>{1.5f, -7.0f}}) {
    const std::string data = tj::pointCloud(0, v)["data"];
    EXPECT_EQ(data.size() % 4, 0u);
    EXPECT_EQ(data.back(), '=');
    const auto b = unbase64(data);
    ASSERT_EQ(b.size(), v.size() * 4);
    EXPECT_EQ(std::memcmp(b.data(), v.data(), b.size()), 0);
  }
  EXPECT_EQ(tj::pointCloud(0, {}).at("data"), "");
}

TEST(TelemetryJson, CameraFrustumReachesTheImageCornersAtItsRange) {
  const m::RgbdFrame f = syntheticFrame();
  const tj::json j = tj::cameraFrustum(1, f.intrinsics, f.world_T_camera, 1.0);
  const auto& lines = j["entities"][0]["lines"][0];
  EXPECT_EQ(lines["type"], 2);
  ASSERT_EQ(lines["points"].size(), 16u);
  // The first ray: apex (0, 0, 1), then pixel (0, 0) at 1 m depth: 1 m ahead, left and up.
  EXPECT_DOUBLE_EQ(lines["points"][0]["z"].get<double>(), 1.0);
  EXPECT_NEAR(lines["points"][1]["x"].get<double>(), 1.0, 1e-5);
  EXPECT_NEAR(lines["points"][1]["y"].get<double>(), 32.0 / 50.0, 1e-5);
  EXPECT_NEAR(lines["points"][1]["z"].get<double>(), 1.0 + 24.0 / 50.0, 1e-5);
  const tj::json tf = tj::cameraTransform(1, f.world_T_camera);
  EXPECT_EQ(tf["child_frame_id"], "camera");
}

TEST(TelemetryJson, PerceptionObstaclesAreColouredByTrackId) {
  m::Obstacle a, b;
  a.id = 3;
  b.id = 4;
  a.parts.push_back(m::Ssv::point(Eigen::Vector3d(1, 0, 0.2), 0.1));
  b.parts.push_back(m::Ssv::line(Eigen::Vector3d(2, 0, 0.2), Eigen::Vector3d(2, 1, 0.2), 0.05));
  std::vector<m::ObstacleInfo> info(2);
  info[0].hits = 5;
  info[1].seen_now = true;
  const tj::json j = tj::obstacles(1, {a, b}, &info);
  ASSERT_EQ(j["entities"].size(), 2u);
  EXPECT_EQ(j["entities"][0]["id"], "obstacle/3");
  EXPECT_EQ(j["entities"][0]["spheres"].size(), 1u);
  EXPECT_EQ(j["entities"][1]["cylinders"].size(), 1u);
  EXPECT_NE(j["entities"][0]["spheres"][0]["color"], j["entities"][1]["spheres"][0]["color"]);
  EXPECT_EQ(j["entities"][0]["spheres"][0]["color"], tj::colorOf(3));
  EXPECT_EQ(j["deletions"][0]["type"], 1);  // replaces every entity of the topic
}

// The tap integrates L_y over each step, from touch-down to touch-down, while the real handover
// counts the touch-downs; the hub tells which plan (leg, evaluations) the pattern was.
TEST(PostureTap, IntegratesTheCostOfEveryStepBetweenTouchDowns) {
  rt::WalkOptions o;
  o.scene = std::string(OVERSTEP_SOURCE_DIR) + "/config/scenes/flat_floor.yaml";
  o.robot = "lola";
  o.control_file = rt::defaultControlFile(o.robot);
  o.evaluate = false;
  const auto scene = overstep::sim::loadScene(o.scene);
  rt::WalkPipeline w(o, rt::sceneWorld(scene));
  const pl::Stance start = w.standingAt(scene.start.x, scene.start.y, scene.start.yaw, 0.0);
  const auto plan = w.planFootsteps(start, pl::FootstepGoal::pose(0.6, 0.0, 0.0));
  ASSERT_GE(plan.steps.size(), 2u);
  pl::PatternRequest req;
  req.start = plan.start;
  req.steps = plan.steps;
  const auto pattern = std::make_shared<const pl::WalkingPattern>(w.generatePattern(req));
  const auto standing = w.standing(start);

  rt::PatternHandover h(w.tasks());
  d::TelemetryHub hub;
  d::WalkTelemetry wt;
  wt.handover = &h;
  hub.attachWalk(wt);
  d::PostureTap tap(w.model().nq(), 10, &h);
  overstep::control::ControlReference ref;  // sized as FeedbackController::makeReference() does
  ref.w.resize(static_cast<std::size_t>(w.tasks().taskCount()));
  ref.wdot.setZero(w.tasks().rows());
  ref.u_opt.setZero(w.model().nq());
  overstep::control::ControlDiagnostics diag;
  diag.L_y = 2.0;
  diag.terms = Eigen::VectorXd::Constant(3, 0.5);
  const Eigen::VectorXd q = Eigen::VectorXd::Zero(w.model().nq());
  overstep::control::JointState meas;
  overstep::control::JointCommand sent;

  ASSERT_TRUE(h.publish(standing));
  double t = 0.0;
  auto cycle = [&] {
    const bool has = h.reference(t, ref);
    tap.onCycle(t, has, diag, q, q, meas, sent);
    t += 1e-3;
  };
  for (int i = 0; i < 50; ++i) cycle();  // standing: no step
  hub.planPublished(pattern, 4, 0.25);
  ASSERT_TRUE(h.publish(pattern));
  const std::size_t steps = pattern->timing().size();
  {
    overstep::test::AllocationCounter count;  // the control thread's side allocates nothing
    while (h.stepsCompleted() < steps) cycle();
    EXPECT_EQ(count.count(), 0u);
  }
  std::vector<d::StepCostSample> out;
  tap.readSteps(out);
  ASSERT_EQ(out.size(), steps);
  double t_prev = 0.0;
  for (std::size_t k = 0; k < steps; ++k) {
    EXPECT_EQ(out[k].pattern, 2u);
    EXPECT_EQ(out[k].step, static_cast<int>(k));
    const double dur = pattern->timing()[k].t_end - t_prev;
    t_prev = pattern->timing()[k].t_end;
    EXPECT_NEAR(out[k].duration, dur, 2.5e-3) << k;
    EXPECT_NEAR(out[k].cost, 2.0 * out[k].duration, 1e-9);
    EXPECT_DOUBLE_EQ(out[k].peak, 2.0);
    ASSERT_EQ(out[k].term_count, 3);
    EXPECT_NEAR(out[k].terms[1], 0.5 * out[k].duration, 1e-9);
  }
  out.clear();
  tap.readSteps(out);
  EXPECT_TRUE(out.empty());  // drained

  d::PlanRecord rec;
  ASSERT_TRUE(hub.plan(2, rec));
  EXPECT_EQ(rec.leg, 4);
  EXPECT_DOUBLE_EQ(rec.planning_time, 0.25);
  EXPECT_FALSE(hub.plan(3, rec));
}

TEST(TelemetryJson, StepCostNamesTheTerms) {
  tj::StepCostReport r;
  r.leg = 2;
  r.step = 1;
  r.kind = "normal";
  r.cost = 0.5;
  r.terms = {0.25, 0.25};
  r.predicted_planned = 0.75;
  const tj::json j = tj::stepCost(1, r, {"joint_limits", "comfort"});
  EXPECT_EQ(j["terms"]["comfort"], 0.25);
  EXPECT_EQ(j["predicted_planned"], 0.75);
  EXPECT_TRUE(j["predicted_run"].is_null());  // not evaluated
  EXPECT_EQ(j["leg"], 2);
}

// dashboard.recordings must name a folder; the error names the key and the path.
TEST(Dashboard, RecordingsThatAreNotAFolderAreAConfigurationError) {
  const overstep::daemon::Schema s = overstep::daemon::overstepdSchema();
  const auto c = overstep::daemon::parseConfig(
      s, "dashboard:\n  token: 0123456789abcdef0123\n  recordings: /nonexistent/overstep-recordings\n", "t.yaml");
  overstep::web::MetricsRegistry metrics;
  overstep::daemon::Lifecycle lifecycle;
  try {
    overstep::daemon::Dashboard d(c, metrics, lifecycle);
    FAIL() << "accepted a missing recordings folder";
  } catch (const std::exception& e) {
    EXPECT_NE(std::string(e.what()).find("dashboard.recordings"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("/nonexistent/overstep-recordings"), std::string::npos) << e.what();
  }
}
