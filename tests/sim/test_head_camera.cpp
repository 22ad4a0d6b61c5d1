// The simulated head camera (issue 12 point 3) and time windows of scene objects (point 5): the
// camera pose is the forward kinematics of robot.yaml's camera frame at the posture, the frame is
// rendered by Embree from there, and an object with appears_at / vanishes_at is rendered (and in
// the ground truth) only inside its window; bad windows are clear errors.
#include <gtest/gtest.h>

#include <cmath>

#include "overstep/model/kinematics.hpp"
#include "overstep/model/robot.hpp"
#include "overstep/sim/head_camera.hpp"
#include "overstep/sim/render.hpp"
#include "overstep/sim/scene.hpp"

namespace om = overstep::model;
namespace os = overstep::sim;

namespace {

os::Scene timedScene() {
  return os::parseScene(R"(
name: timed
floor: {x: [-2, 8], y: [-3, 3]}
objects:
  - {type: box, name: always, centre: [2.5, 1.0], size: [0.4, 0.4, 0.4]}
  - {type: box, name: later, centre: [2.5, 0.0], size: [0.4, 0.4, 0.6], appears_at: 2.0}
  - {type: box, name: gone, centre: [2.5, -1.0], size: [0.4, 0.4, 0.4], vanishes_at: 1.0}
)", "timed.yaml");
}

std::size_t pixelsOf(const os::RenderTruth& t, int object) {
  std::size_t n = 0;
  for (auto o : t.object) n += o == object ? 1 : 0;
  return n;
}

}  // namespace

TEST(SceneTime, ObjectsExistOnlyInTheirWindow) {
  const os::Scene s = timedScene();
  ASSERT_EQ(s.objects.size(), 3u);
  EXPECT_TRUE(s.timed());
  EXPECT_EQ(s.at(0.0).objects.size(), 2u);  // always, gone
  EXPECT_EQ(s.at(1.5).objects.size(), 1u);  // always
  EXPECT_EQ(s.at(2.0).objects.size(), 2u);  // always, later
  EXPECT_EQ(s.at(2.0).objects[1].name, "later");
  EXPECT_DOUBLE_EQ(s.objects[1].appears_at, 2.0);
  EXPECT_TRUE(std::isinf(s.objects[1].vanishes_at));
}

TEST(SceneTime, BadWindowsAreClearErrors) {
  auto error = [](const std::string& yaml) {
    try {
      os::parseScene(yaml, "w.yaml");
    } catch (const std::runtime_error& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  const std::string e1 = error("name: a\nobjects:\n  - {type: box, centre: [1, 0], size: [1, 1, 1], appears_at: -1}\n");
  EXPECT_NE(e1.find("w.yaml:3:"), std::string::npos) << e1;
  EXPECT_NE(e1.find("appears_at"), std::string::npos) << e1;
  const std::string e2 = error("name: a\nobjects:\n  - {type: box, centre: [1, 0], size: [1, 1, 1], appears_at: 2, vanishes_at: 1}\n");
  EXPECT_NE(e2.find("vanishes_at: must be after appears_at"), std::string::npos) << e2;
  const std::string e3 = error("name: a\nobjects:\n  - {type: box, centre: [1, 0], size: [1, 1, 1], appears: 2}\n");
  EXPECT_NE(e3.find("appears_at"), std::string::npos) << e3;  // the nearest valid key
}

TEST(SceneTime, TheRendererDrawsAnObjectOnlyInItsWindow) {
  const os::Scene s = timedScene();
  os::SceneRenderer r(s);
  const Eigen::Isometry3d cam = os::cameraPose(0.0, 0.0, 1.5, 0.0, 0.45);
  std::mt19937_64 rng(1);
  om::RgbdFrame f;
  os::RenderTruth truth;
  auto render = [&](double t) {
    r.setTime(t);
    os::renderFrame(r, cam, om::CameraIntrinsics::xtion(), os::DepthNoise::none(), rng, f, &truth);
  };
  render(0.0);
  EXPECT_GT(pixelsOf(truth, 0), 100u);
  EXPECT_EQ(pixelsOf(truth, 1), 0u);
  EXPECT_GT(pixelsOf(truth, 2), 100u);
  render(2.5);
  EXPECT_GT(pixelsOf(truth, 0), 100u);
  EXPECT_GT(pixelsOf(truth, 1), 100u);  // appeared
  EXPECT_EQ(pixelsOf(truth, 2), 0u);    // vanished
  render(0.5);
  EXPECT_EQ(pixelsOf(truth, 1), 0u);
  EXPECT_GT(pixelsOf(truth, 2), 100u);
}

TEST(HeadCamera, PoseIsTheCameraFrameOfTheRobotsKinematics) {
  const om::Model m = om::loadRobot("lola");
  const os::Scene s = timedScene();
  Eigen::VectorXd q = m.qComfort();
  bool have = true;
  os::HeadCamera cam(s, m, [&](Eigen::VectorXd& out, double& t) {
    if (!have) return false;
    out = q;
    t = 0.25;
    return true;
  }, os::headCameraOptions(m, 0.25));
  cam.open();
  om::Data data(m);
  om::forwardKinematics(m, data, q);
  const om::Transform T = om::framePose(m, data, m.findFrame(m.camera().frame));
  const Eigen::Isometry3d P = cam.cameraPose(q);
  EXPECT_TRUE(P.translation().isApprox(T.p, 1e-12));
  EXPECT_TRUE(P.linear().isApprox(T.R, 1e-12));
  // The optical axis looks forward and down (the head's tilt), the camera above the hips.
  const Eigen::Vector3d fwd = P.linear() * Eigen::Vector3d::UnitZ();
  EXPECT_GT(fwd.x(), 0.3);
  EXPECT_LT(fwd.z(), -0.3);
  EXPECT_GT(P.translation().z(), 1.0);
  om::RgbdFrame f;
  ASSERT_EQ(cam.next(f), om::SourceStatus::Ok);
  EXPECT_TRUE(f.has_pose);
  EXPECT_TRUE(f.world_T_camera.isApprox(P));
  EXPECT_EQ(f.stamp_ns, 250'000'000);
  EXPECT_EQ(f.intrinsics.width, 160);
  std::size_t valid = 0;
  for (auto d : f.depth) valid += d > 0 ? 1 : 0;
  EXPECT_GT(valid, f.depth.size() / 2) << "the floor ahead is in view";
  // The robot moves: the camera moves with it (a base translation of 1 m forward).
  q[0] += 1.0;
  ASSERT_EQ(cam.next(f), om::SourceStatus::Ok);
  EXPECT_NEAR(f.world_T_camera.translation().x() - P.translation().x(), 1.0, 1e-9);
  // No posture at all: an error, not a frame from nowhere.
  have = false;
  os::HeadCamera blind(s, m, [&](Eigen::VectorXd&, double&) { return false; }, os::headCameraOptions(m, 0.25));
  blind.open();
  EXPECT_EQ(blind.next(f), om::SourceStatus::Error);
}

TEST(HeadCamera, ARobotWithoutACameraIsAClearError) {
  const om::Model planar = om::loadRobot("planar5");  // robot.yaml has no camera:
  try {
    os::HeadCamera cam(timedScene(), planar, {}, os::headCameraOptions(planar));
    FAIL() << "no error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("camera: frame"), std::string::npos) << e.what();
  }
  const om::Model m = om::loadRobot("lola");
  const os::HeadCameraOptions o = os::headCameraOptions(m);
  EXPECT_EQ(o.intrinsics.width, m.camera().width);
  EXPECT_NEAR(2.0 * std::atan(0.5 * o.intrinsics.width / o.intrinsics.fx), m.camera().hfov, 1e-12);
  EXPECT_DOUBLE_EQ(o.noise.min_range, m.camera().min_range);
}
