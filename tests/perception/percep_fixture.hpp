#pragma once
// Test fixture for the perception pipeline: scenes written inline, rendered with the Embree
// renderer (with the default Xtion-like noise) straight into memory.
#include <memory>
#include <random>
#include <string>

#include "overstep/perception/frame.hpp"
#include "overstep/sim/render.hpp"
#include "overstep/sim/scene.hpp"

namespace overstep::perception::test {

using sim::cameraPose;
using sim::DepthNoise;
using sim::SceneRenderer;

inline std::string sceneYaml(const std::string& objects, const std::string& name = "test") {
  return "name: " + name + "\nfloor: {x: [-1, 6], y: [-3, 3], z: 0}\nobjects:\n" + objects;
}

struct RenderedScene {
  sim::Scene scene;
  std::unique_ptr<SceneRenderer> renderer;
  DepthNoise noise;

  explicit RenderedScene(const std::string& yaml, bool noisy = true)
      : scene(sim::parseScene(yaml, "inline")), renderer(std::make_unique<SceneRenderer>(scene)) {
    if (!noisy) noise = DepthNoise::none();
  }
  explicit RenderedScene(sim::Scene s, bool noisy = true)
      : scene(std::move(s)), renderer(std::make_unique<SceneRenderer>(scene)) {
    if (!noisy) noise = DepthNoise::none();
  }
  /// Frame `i` from a camera at (x, y, height) with heading yaw and pitch down.
  RgbdFrame frame(std::uint64_t i, double x, double y, double height = 1.25, double yaw = 0.0,
                  double pitch = 0.6) const {
    std::mt19937_64 rng(1000 + i);
    RgbdFrame f = renderFrame(*renderer, cameraPose(x, y, height, yaw, pitch), CameraIntrinsics::xtion(), noise, rng);
    f.sequence = i;
    f.stamp_ns = static_cast<std::int64_t>(i) * 33'333'333;
    return f;
  }
};

}  // namespace overstep::perception::test
