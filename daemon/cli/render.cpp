// overstep render: synthetic RGB-D recording of a scene file in TUM layout, plus ground truth.
#ifdef OVERSTEP_HAVE_PERCEPTION
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <string>

#include "args.hpp"
#include "command.hpp"
#include "overstep/model/data_path.hpp"
#include "overstep/perception/tum.hpp"
#include "overstep/sim/render.hpp"
#include "overstep/sim/scene.hpp"

namespace {

int runRender(int argc, char** argv) {
  std::string scene_file, out, trajectory = "scene";
  unsigned long long frames = 0, seed = 1;
  bool no_noise = false;
  overstep::cli::App app(
      "render",
      "Renders a TUM RGB-D recording (rgb/, depth/, rgb.txt, depth.txt, groundtruth.txt, camera.yaml)\n"
      "of the scene with the Kinect/Xtion depth-noise model, and copies the scene file (and its\n"
      "meshes) into DIR as ground truth.");
  app.add_option("--scene", scene_file, "The scene file")->required()->type_name("SCENE.yaml");
  app.add_option("--out", out, "Output folder")->required()->type_name("DIR");
  app.add_option("--trajectory", trajectory,
                 "scene (the scene's camera path) | static:x,y,height,yaw,pitch |\n"
                 "line:x0,y0,x1,y1,height,pitch[,speed] | a TUM groundtruth file")
      ->type_name("SPEC|FILE")
      ->capture_default_str();
  app.add_option("--frames", frames, "Resample the trajectory to N frames evenly in time (default: all poses)")
      ->check(CLI::Range(1ULL, 1000000ULL))
      ->type_name("N");
  app.add_option("--seed", seed, "Noise seed; equal seeds give identical recordings")->capture_default_str()->type_name("S");
  app.add_flag("--no-noise", no_noise, "Exact depth (still range-limited to 0.4–4.5 m)");
  if (auto rc = overstep::cli::parse(app, argc, argv)) return *rc;
  const bool noise = !no_noise;
  overstep::sim::Scene scene;
  overstep::model::CameraTrajectory tr;
  try {
    scene = overstep::sim::loadScene(overstep::model::findData(scene_file, "--scene").string());
    tr = overstep::sim::isTrajectorySpec(trajectory) ? overstep::sim::makeTrajectory(trajectory, scene)
                                                     : overstep::perception::loadTumTrajectory(trajectory);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "overstep render: %s\n", e.what());
    return 2;
  }
  overstep::sim::RecordingOptions opt;
  opt.frames = frames;
  opt.seed = seed;
  opt.noise = noise ? overstep::sim::DepthNoise{} : overstep::sim::DepthNoise::none();
  try {
    const auto t0 = std::chrono::steady_clock::now();
    const std::size_t n = overstep::perception::writeTumRecording(*overstep::sim::recordingSource(scene, tr, opt), out);
    overstep::sim::copySceneFiles(scene, out);
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    std::printf("overstep render: %zu frames of '%s' written to %s in %.2f s (%.1f ms/frame)\n", n, scene.name.c_str(),
                out.c_str(), s, n ? 1000.0 * s / static_cast<double>(n) : 0.0);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "overstep render: %s\n", e.what());
    return 1;
  }
  return 0;
}

}  // namespace

OVERSTEP_COMMAND("render", "render a synthetic RGB-D recording (TUM layout) of a scene file", runRender);
#endif
