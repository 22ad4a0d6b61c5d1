// overstep render: synthetic RGB-D recording of a scene file in TUM layout, plus ground truth.
#ifdef OVERSTEP_HAVE_PERCEPTION
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <string>

#include "command.hpp"
#include "overstep/model/data_path.hpp"
#include "overstep/perception/tum.hpp"
#include "overstep/sim/render.hpp"
#include "overstep/sim/scene.hpp"

namespace {

void usage(FILE* out) {
  std::fprintf(out,
               "usage: overstep render --scene SCENE.yaml --out DIR [--trajectory SPEC|FILE] [--frames N]\n"
               "                       [--seed S] [--no-noise]\n"
               "  Renders a TUM RGB-D recording (rgb/, depth/, rgb.txt, depth.txt, groundtruth.txt,\n"
               "  camera.yaml) of the scene with the Kinect/Xtion depth-noise model, and copies the scene\n"
               "  file (and its meshes) into DIR as ground truth.\n"
               "  --trajectory  scene (default: the scene's camera path) | static:x,y,height,yaw,pitch |\n"
               "                line:x0,y0,x1,y1,height,pitch[,speed] | a TUM groundtruth file\n"
               "  --frames N    resample the trajectory to N frames evenly in time (default: all poses)\n"
               "  --seed S      noise seed (default 1); equal seeds give identical recordings\n"
               "  --no-noise    exact depth (still range-limited to 0.4–4.5 m)\n");
}

bool parseUnsigned(const char* s, unsigned long long& v) {
  if (!s || !*s || *s == '-') return false;
  char* end = nullptr;
  v = std::strtoull(s, &end, 10);
  return end && *end == '\0';
}

int runRender(int argc, char** argv) {
  std::string scene_file, out, trajectory = "scene";
  unsigned long long frames = 0, seed = 1;
  bool noise = true;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&]() -> const char* { return i + 1 < argc ? argv[++i] : nullptr; };
    if (a == "-h" || a == "--help") {
      usage(stdout);
      return 0;
    } else if (a == "--scene") {
      const char* v = value();
      if (!v) { std::fprintf(stderr, "overstep render: --scene needs a file\n"); return 2; }
      scene_file = v;
    } else if (a == "--out") {
      const char* v = value();
      if (!v) { std::fprintf(stderr, "overstep render: --out needs a folder\n"); return 2; }
      out = v;
    } else if (a == "--trajectory") {
      const char* v = value();
      if (!v) { std::fprintf(stderr, "overstep render: --trajectory needs a spec or file\n"); return 2; }
      trajectory = v;
    } else if (a == "--frames") {
      if (!parseUnsigned(value(), frames) || frames == 0 || frames > 1000000) {
        std::fprintf(stderr, "overstep render: --frames needs a positive integer\n");
        return 2;
      }
    } else if (a == "--seed") {
      if (!parseUnsigned(value(), seed)) {
        std::fprintf(stderr, "overstep render: --seed needs a non-negative integer\n");
        return 2;
      }
    } else if (a == "--no-noise") {
      noise = false;
    } else {
      std::fprintf(stderr, "overstep render: unknown argument '%s'\n", a.c_str());
      usage(stderr);
      return 2;
    }
  }
  if (scene_file.empty() || out.empty()) {
    std::fprintf(stderr, "overstep render: --scene and --out are required\n");
    usage(stderr);
    return 2;
  }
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
