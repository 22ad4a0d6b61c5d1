// The Embree renderer: analytic depths of a known box, the noise model's statistics, range limits,
// grazing-angle and edge dropouts, determinism, trajectories and the camera convention.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <numeric>

#include "overstep/sim/render.hpp"
#include "overstep/sim/scene.hpp"
#include "support/build_paths.hpp"

namespace om = overstep::model;
namespace os = overstep::sim;

namespace {

constexpr double kPi = 3.14159265358979323846;

os::Scene boxScene() {
  return os::parseScene(R"(
name: box
floor: {x: [-5, 5], y: [-5, 5]}
objects:
  - {type: box, name: box, centre: [0.0, 0.0], size: [1.0, 0.8, 0.5]}
)", "box.yaml");
}

/// Camera 2 m above the floor looking straight down (optical z = -world z), image x along -y.
Eigen::Isometry3d downCamera() { return os::cameraPose(0.0, 0.0, 2.0, 0.0, kPi / 2); }

}  // namespace

TEST(CameraPose, OpticalFrameInTheWorld) {
  const Eigen::Isometry3d T = os::cameraPose(1.0, 2.0, 1.5, 0.0, 0.0);
  EXPECT_TRUE((T.rotation() * Eigen::Vector3d::UnitZ()).isApprox(Eigen::Vector3d::UnitX()));   // forward
  EXPECT_TRUE((T.rotation() * Eigen::Vector3d::UnitX()).isApprox(-Eigen::Vector3d::UnitY()));  // right
  EXPECT_TRUE((T.rotation() * Eigen::Vector3d::UnitY()).isApprox(-Eigen::Vector3d::UnitZ()));  // down
  EXPECT_NEAR(T.rotation().determinant(), 1.0, 1e-12);
  EXPECT_TRUE(T.translation().isApprox(Eigen::Vector3d(1.0, 2.0, 1.5)));
  const Eigen::Isometry3d P = os::cameraPose(0, 0, 1, kPi / 2, 0.5);
  const Eigen::Vector3d f = P.rotation() * Eigen::Vector3d::UnitZ();
  EXPECT_NEAR(f.y(), std::cos(0.5), 1e-12);
  EXPECT_NEAR(f.z(), -std::sin(0.5), 1e-12);
}

TEST(Intrinsics, XtionFieldOfView) {
  const auto k = om::CameraIntrinsics::xtion();
  EXPECT_EQ(k.width, 640);
  EXPECT_EQ(k.height, 480);
  EXPECT_NEAR(2 * std::atan(k.width / 2.0 / k.fx) * 180 / kPi, 58.0, 1.5);
  EXPECT_NEAR(2 * std::atan(k.height / 2.0 / k.fy) * 180 / kPi, 45.0, 1.5);
}

TEST(Render, KnownBoxExactDepthWithoutNoise) {
  const os::Scene scene = boxScene();
  os::SceneRenderer r(scene);
  std::mt19937_64 rng(1);
  const auto k = om::CameraIntrinsics::xtion();
  os::RenderTruth truth;
  om::RgbdFrame f;
  os::renderFrame(r, downCamera(), k, os::DepthNoise::none(), rng, f, &truth);
  ASSERT_EQ(f.depth.size(), 640u * 480u);
  ASSERT_EQ(f.rgb.size(), 3u * 640u * 480u);
  EXPECT_TRUE(f.has_pose);
  std::size_t top = 0, floor = 0;
  for (int v = 0; v < k.height; ++v)
    for (int u = 0; u < k.width; ++u) {
      // Analytic: the ray through (u, v) hits z = 0.5 (box top) where |x|, |y| fit, else z = 0.
      const double xc = (u - k.cx) / k.fx, yc = (v - k.cy) / k.fy;  // per metre of depth
      // Camera: right = -y_world, down = -x_world (yaw 0, looking down).
      const double wx_top = -yc * 1.5, wy_top = -xc * 1.5;
      const bool on_top = std::abs(wx_top) < 0.5 - 0.003 && std::abs(wy_top) < 0.4 - 0.003;
      const bool clear_of_box = std::abs(wx_top) > 0.5 + 0.003 || std::abs(wy_top) > 0.4 + 0.003;
      const double z = f.depthMetres(u, v);
      if (on_top) {
        EXPECT_NEAR(z, 1.5, 1.0 / 5000 + 1e-6) << u << "," << v;
        ++top;
      } else if (clear_of_box) {
        // The floor, or a box side seen from above (between 1.5 and 2 m).
        ASSERT_GE(z, 1.5 - 1e-3);
        ASSERT_LE(z, 2.0 + 1e-3);
        if (std::abs(z - 2.0) < 1e-3) ++floor;
      }
    }
  EXPECT_GT(top, 30000u);
  EXPECT_GT(floor, 100000u);
  // Truth labels: the centre pixel is the box (object 0), a corner pixel is the floor (-1).
  EXPECT_EQ(truth.object[240 * 640 + 320], 0);
  EXPECT_EQ(truth.object[0], -1);
  EXPECT_NEAR(truth.depth[240 * 640 + 320], 1.5, 1e-5);
}

TEST(Render, NoisyDepthWithinNoiseOfAnalyticValue) {
  const os::Scene scene = boxScene();
  os::SceneRenderer r(scene);
  std::mt19937_64 rng(42);
  const auto k = om::CameraIntrinsics::xtion();
  os::DepthNoise noise;  // defaults: Nguyen σ, 1/8 px disparity quantisation, dropouts
  const om::RgbdFrame f = os::renderFrame(r, downCamera(), k, noise, rng);
  const double sigma = noise.sigma(1.5);
  const double fb = k.fx * noise.baseline;
  const double quant = 1.5 * 1.5 / fb * noise.disparity_step;  // disparity step at 1.5 m
  std::vector<double> err;
  std::size_t dropped = 0;
  for (int v = 200; v < 280; ++v)
    for (int u = 280; u < 360; ++u) {  // well inside the box top
      const double z = f.depthMetres(u, v);
      if (z == 0) { ++dropped; continue; }
      err.push_back(z - 1.5);
      EXPECT_LT(std::abs(z - 1.5), 5 * sigma + quant) << u << "," << v;
    }
  ASSERT_GT(err.size(), 6000u);
  EXPECT_LT(static_cast<double>(dropped) / 6400.0, 0.02);  // only the random dropouts
  const double mean = std::accumulate(err.begin(), err.end(), 0.0) / err.size();
  double var = 0;
  for (double e : err) var += (e - mean) * (e - mean);
  const double sd = std::sqrt(var / err.size());
  EXPECT_LT(std::abs(mean), 0.6 * quant);  // unbiased up to the quantisation grid's offset
  EXPECT_GT(sd, 0.5 * sigma);
  EXPECT_LT(sd, std::sqrt(sigma * sigma + quant * quant / 12) * 1.3);
}

TEST(Render, AxialNoiseFollowsTheNguyenModel) {
  // Gaussian part alone (no quantisation): σ(z) measured on a fronto-parallel wall.
  const os::Scene wall = os::parseScene(R"(
name: wall
floor: none
objects:
  - {type: box, name: wall, centre: [3.0, 0.0, 0.0], size: [0.1, 10.0, 10.0]}
)", "wall.yaml");
  os::SceneRenderer r(wall);
  os::DepthNoise noise;
  noise.disparity_step = 0;
  noise.random_dropout = 0;
  const auto k = om::CameraIntrinsics::xtion();
  for (double dist : {1.0, 2.0}) {
    std::mt19937_64 rng(5);
    const auto cam = os::cameraPose(3.0 - 0.05 - dist, 0.0, 0.0, 0.0, 0.0);
    const om::RgbdFrame f = os::renderFrame(r, cam, k, noise, rng);
    double s = 0, s2 = 0;
    std::size_t n = 0;
    for (int v = 100; v < 380; ++v)
      for (int u = 100; u < 540; ++u) {
        const double z = f.depthMetres(u, v);
        if (z == 0) continue;
        s += z - dist;
        s2 += (z - dist) * (z - dist);
        ++n;
      }
    ASSERT_GT(n, 100000u);
    const double sd = std::sqrt(s2 / n - (s / n) * (s / n));
    EXPECT_NEAR(sd, noise.sigma(dist), 0.1 * noise.sigma(dist) + 0.0002) << "at " << dist << " m";
  }
  EXPECT_NEAR(noise.sigma(1.0), 0.0012 + 0.0019 * 0.36, 1e-12);
  EXPECT_NEAR(noise.sigma(3.0), 0.0012 + 0.0019 * 2.6 * 2.6, 1e-12);
}

TEST(Render, RangeLimitsGrazingAndEdgeDropouts) {
  const os::Scene scene = os::parseScene(R"(
name: far
floor: {x: [-1, 20], y: [-10, 10]}
objects:
  - {type: box, name: b, centre: [1.5, 0.0], size: [0.3, 0.3, 0.6]}
)", "far.yaml");
  os::SceneRenderer r(scene);
  const auto k = om::CameraIntrinsics::xtion();
  // Low camera looking almost horizontally: the floor is seen at grazing angles and far away.
  const auto cam = os::cameraPose(0.0, 0.0, 0.2, 0.0, 0.15);
  std::mt19937_64 rng(3);
  os::RenderTruth truth;
  om::RgbdFrame noisy;
  os::renderFrame(r, cam, k, os::DepthNoise{}, rng, noisy, &truth);
  std::size_t far_truth = 0, graze = 0, graze_dropped = 0, edges = 0, edge_dropped = 0;
  for (int v = 1; v < k.height - 1; ++v)
    for (int u = 1; u < k.width - 1; ++u) {
      const std::size_t i = static_cast<std::size_t>(v) * k.width + u;
      const double zt = truth.depth[i];
      const double z = noisy.depthMetres(u, v);
      if (z > 0) {
        EXPECT_GE(z, 0.4);
        EXPECT_LE(z, 4.5);
      }
      if (zt > 4.6) { ++far_truth; EXPECT_EQ(z, 0.0); }
      // Floor pixels whose ray meets the floor at more than 85° from its normal.
      if (truth.object[i] == -1 && zt < 4.4) {
        const Eigen::Vector3d d = cam.rotation() * Eigen::Vector3d((u - k.cx) / k.fx, (v - k.cy) / k.fy, 1.0);
        const double angle = std::acos(std::abs(d.normalized().z()));
        if (angle > 1.49) { ++graze; graze_dropped += z == 0 ? 1 : 0; }
      }
      // Depth edges: the box's silhouette against the floor behind it.
      if (truth.object[i] == 0 && zt > 0.5) {
        bool edge = false;
        for (const std::size_t j : {i - 1, i + 1, i - k.width, i + k.width}) {
          const double zn = truth.depth[j];
          edge = edge || zn <= 0 || std::abs(zn - zt) > 0.05 * zt;
        }
        if (edge) {
          ++edges;
          edge_dropped += z == 0 ? 1 : 0;
        }
      }
    }
  EXPECT_GT(far_truth, 1000u);
  ASSERT_GT(graze, 100u);
  EXPECT_EQ(graze_dropped, graze);  // beyond grazing_full everything drops out
  ASSERT_GT(edges, 100u);
  const double edge_rate = static_cast<double>(edge_dropped) / edges;
  EXPECT_GT(edge_rate, 0.3);
  EXPECT_LT(edge_rate, 0.7);  // edge_dropout = 0.5
  // Near range: a camera 0.3 m from a wall sees nothing.
  const auto close = os::cameraPose(1.5 - 0.15 - 0.3, 0.0, 0.3, 0.0, 0.0);
  std::mt19937_64 rng2(1);
  const auto f = os::renderFrame(r, close, k, os::DepthNoise::none(), rng2);
  EXPECT_EQ(f.depth[240 * 640 + 320], 0);
}

TEST(Render, DeterministicForASeed) {
  const os::Scene scene = boxScene();
  os::SceneRenderer r(scene);
  const auto k = om::CameraIntrinsics::xtion();
  std::mt19937_64 a(9), b(9), c(10);
  const auto fa = os::renderFrame(r, downCamera(), k, os::DepthNoise{}, a);
  const auto fb = os::renderFrame(r, downCamera(), k, os::DepthNoise{}, b);
  const auto fc = os::renderFrame(r, downCamera(), k, os::DepthNoise{}, c);
  EXPECT_EQ(fa.depth, fb.depth);
  EXPECT_EQ(fa.rgb, fb.rgb);
  EXPECT_NE(fa.depth, fc.depth);
  // The RenderSource gives frame i the seed seed + i: frames are reproducible one by one.
  os::RenderSource s1(scene, {{0.0, downCamera()}, {0.1, downCamera()}}, k, os::DepthNoise{}, 9);
  s1.open();
  om::RgbdFrame f0, f1;
  ASSERT_EQ(s1.next(f0), om::SourceStatus::Ok);
  ASSERT_EQ(s1.next(f1), om::SourceStatus::Ok);
  EXPECT_EQ(f0.depth, fa.depth);
  EXPECT_EQ(f1.depth, fc.depth);  // seed 9 + 1
  EXPECT_EQ(f1.stamp_ns, 100'000'000);
  EXPECT_EQ(s1.next(f1), om::SourceStatus::EndOfStream);
  EXPECT_EQ(s1.stats().delivered, 2u);
}

TEST(Render, ShadedColourShowsObjects) {
  const os::Scene scene = boxScene();
  os::SceneRenderer r(scene);
  std::mt19937_64 rng(1);
  const auto f = os::renderFrame(r, downCamera(), om::CameraIntrinsics::xtion(), os::DepthNoise::none(), rng);
  const std::size_t c = 3 * (240 * 640 + 320);
  const auto col = scene.objects[0].color;
  const double shade = 0.35 + 0.65 * Eigen::Vector3d(0.35, 0.25, 1.0).normalized().z();
  for (int ch = 0; ch < 3; ++ch) EXPECT_NEAR(f.rgb[c + ch], 255.0 * col[ch] * shade, 1.0);
}

TEST(Trajectory, SceneSpecsAndResampling) {
  const os::Scene s = os::loadScene(std::filesystem::path(OVERSTEP_SOURCE_DIR) / "config/scenes/cluttered_course.yaml");
  const auto tr = os::makeTrajectory("scene", s);
  ASSERT_GT(tr.size(), 100u);
  EXPECT_NEAR(tr[1].stamp - tr[0].stamp, 1.0 / 30, 1e-6);
  EXPECT_NEAR(tr.front().world_T_camera.translation().z(), 1.6, 1e-12);
  EXPECT_NEAR(tr.back().world_T_camera.translation().x(), 4.0, 0.02);
  const auto r60 = os::resampleTrajectory(tr, 60);
  ASSERT_EQ(r60.size(), 60u);
  EXPECT_DOUBLE_EQ(r60.front().stamp, tr.front().stamp);
  EXPECT_NEAR(r60.back().stamp, tr.back().stamp, 1e-6);
  for (std::size_t i = 1; i < r60.size(); ++i) EXPECT_GT(r60[i].stamp, r60[i - 1].stamp);
  const auto st = os::makeTrajectory("static:1,2,1.5,0.3,0.6", s);
  ASSERT_EQ(st.size(), 1u);
  EXPECT_EQ(os::resampleTrajectory(st, 5).size(), 5u);
  const auto line = os::makeTrajectory("line:0,0,3,0,1.4,0.5,0.5", s);
  EXPECT_NEAR(line.back().stamp, 6.0, 1e-6);
  EXPECT_THROW(os::makeTrajectory("static:1,2", s), std::runtime_error);
  EXPECT_THROW(os::makeTrajectory("line:0,0,a,0,1,1", s), std::runtime_error);
  EXPECT_THROW(os::makeTrajectory("/nonexistent/trajectory.txt", s), std::runtime_error);  // files: perception
  EXPECT_FALSE(os::isTrajectorySpec("/nonexistent/trajectory.txt"));
  EXPECT_TRUE(os::isTrajectorySpec("scene"));
  EXPECT_TRUE(os::isTrajectorySpec("line:0,0,3,0,1.4,0.5"));
}

TEST(Render, EveryShippedSceneRenders) {
  for (const char* name : {"flat_floor", "step_sequence", "complex_obstacle", "cluttered_course", "platform", "stairs"}) {
    const os::Scene s = os::loadScene(std::filesystem::path(OVERSTEP_SOURCE_DIR) / "config/scenes" / (std::string(name) + ".yaml"));
    os::SceneRenderer r(s);
    std::mt19937_64 rng(1);
    const auto tr = os::makeTrajectory("scene", s);
    os::RenderTruth truth;
    om::RgbdFrame f;
    os::renderFrame(r, tr.front().world_T_camera, om::CameraIntrinsics::xtion(), os::DepthNoise{}, rng, f, &truth);
    const auto valid = std::count_if(f.depth.begin(), f.depth.end(), [](std::uint16_t d) { return d > 0; });
    EXPECT_GT(valid, 640 * 480 / 2) << name;
    // Every object of the scene appears in the first frames of its own path (except objects
    // deliberately off to the side): at least one object pixel when the scene has objects.
    if (!s.objects.empty()) {
      const auto obj = std::count_if(truth.object.begin(), truth.object.end(), [](std::int32_t o) { return o >= 0; });
      EXPECT_GT(obj, 500) << name;
    }
  }
}
