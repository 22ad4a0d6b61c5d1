// overstep perception-bench: perception accuracy on rendered scenes (shipped files or generated
// ones), aggregated per object kind: detection and enclosure after confirmation, phantom frames,
// confirmation latency, SSV volume ratio and its frame-to-frame spread.
#ifdef OVERSTEP_HAVE_PERCEPTION
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <map>
#include <random>
#include <string>
#include <vector>

#include "args.hpp"
#include "command.hpp"
#include "overstep/sim/scene.hpp"
#include "overstep/sim/scene_random.hpp"
#include "overstep/sim/accuracy.hpp"
#include "overstep/perception/pipeline.hpp"
#include "overstep/sim/render.hpp"

namespace {
using namespace overstep;
using namespace overstep::perception;
using namespace overstep::sim;

double median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

struct KindAgg {
  int objects = 0, confirmed = 0;
  int required_after = 0, detected_after = 0;
  std::uint64_t points_after = 0, enclosed_after = 0;
  std::vector<double> latency, ratio, spread, steps;
};

// The row of the per-kind table: the object kind, with lying cylinders (the generator's bars
// across the lane, 2-5 cm thin: their SSV radius is mostly depth noise) apart from upright ones.
std::string kindLabel(const sim::SceneObject& o) {
  if (o.kind == ObjectKind::Cylinder && std::fabs(o.axis.z()) < 0.7) return "bar";
  return sim::toString(o.kind);
}

// What the pipeline saw behind each new phantom of this frame (phantom_list[from..]).
void explainPhantoms(const sim::Scene& scene, const Pipeline& pl, const RgbdFrame& f, const AccuracyReport& r,
                     std::size_t from) {
  if (r.phantom_list.size() <= from) return;
  const auto& regions = pl.regions();
  const Eigen::Vector3d cam = f.world_T_camera.translation();
  const ObstacleExtractor ex(pl.params().obstacles);
  std::printf("%s frame %d: %zu surfaces:", scene.name.c_str(), r.frames - 1, regions.size());
  for (std::size_t k = 0; k < regions.size(); ++k) {
    const auto& g = regions[k];
    std::printf(" [%zu id %u z %.3f tilt %.1f deg area %.2f rms %.1f mm at (%.2f %.2f) %.1f m]", k, g.id, g.centroid.z(),
                std::acos(std::min(1.0, g.normal.z())) * 180 / M_PI, g.area, 1e3 * g.rms, g.centroid.x(),
                g.centroid.y(), (g.centroid - cam).norm());
  }
  std::printf("\n");
  for (std::size_t q = from; q < r.phantom_list.size(); ++q) {
    const PhantomInfo& ph = r.phantom_list[q];
    for (std::size_t d = 0; d < pl.detections().size(); ++d) {
      if (pl.detections()[d].track_id != ph.id) continue;
      const auto& pts = pl.detectionPoints(d);
      const int sup = pl.detections()[d].support;
      double hmin = 1e9, hmax = -1e9, fmin = 1e9, fmax = -1e9, rmin = 1e9, rmax = 0, cut_min = 1e9, cut_max = 0;
      for (const auto& xf : pts) {
        const Eigen::Vector3d x = xf.cast<double>();
        const double range = (x - cam).norm();
        rmin = std::min(rmin, range);
        rmax = std::max(rmax, range);
        fmin = std::min(fmin, x.z() - scene.floor.z);
        fmax = std::max(fmax, x.z() - scene.floor.z);
        if (sup < 0) continue;
        const auto& g = regions[static_cast<std::size_t>(sup)];
        const double h = g.signedDistance(x);
        hmin = std::min(hmin, h);
        hmax = std::max(hmax, h);
        const Eigen::Vector3d ray = (x - cam) / range;
        const double zc = (f.world_T_camera.inverse() * x).z();
        const double cut = ex.cutHeight(zc, std::fabs(ray.dot(g.normal)), f.intrinsics.fx);
        cut_min = std::min(cut_min, cut);
        cut_max = std::max(cut_max, cut);
      }
      std::printf("  phantom id %u: %zu points, range %.2f..%.2f m, above the true floor %.1f..%.1f mm, support %d: "
                  "height above it %.1f..%.1f mm, cut there %.1f..%.1f mm\n",
                  ph.id, pts.size(), rmin, rmax, 1e3 * fmin, 1e3 * fmax, sup, 1e3 * hmin, 1e3 * hmax, 1e3 * cut_min,
                  1e3 * cut_max);
    }
  }
}

int runBench(int argc, char** argv) {
  std::vector<std::string> scene_files;
  int random = 0;
  unsigned long long first_seed = 1, frames = 60;
  std::string params_file;
  bool per_scene = false;
  std::string difficulty_name = "medium";
  cli::App app(
      "perception-bench",
      "Renders each scene along its camera path (Xtion-like noise, N frames evenly in time; 0: every\n"
      "pose at the path's rate, 30 Hz), runs the perception pipeline and reports, over all scenes:\n"
      "detection and enclosure from confirmation on, phantom frames per 100 frames, latency from\n"
      "first view to publication, SSV/true volume, its spread and its frame-to-frame step per object kind.");
  app.add_option("--scene", scene_files, "Scene files")->type_name("FILE.yaml");
  app.add_option("--random", random, "N generated scenes with seeds S..S+N-1 (`overstep scene --random`)")
      ->check(CLI::Range(0, 10000))
      ->type_name("N");
  app.add_option("--first-seed", first_seed, "First seed of --random")->capture_default_str()->type_name("S");
  app.add_option("--difficulty", difficulty_name, "Difficulty of --random")
      ->check(CLI::IsMember({"easy", "medium", "hard"}))
      ->capture_default_str();
  app.add_option("--frames", frames, "Frames per scene (0: every pose)")->capture_default_str()->type_name("N");
  app.add_option("--params", params_file, "Perception parameters file")->type_name("FILE");
  app.add_flag("--per-scene", per_scene, "Also report each scene, and each object in it (latency, before / after confirmation, volume)");
  bool explain = false;
  bool static_camera = false;
  app.add_flag("--static", static_camera,
               "The camera stands at its path's first pose for --frames frames at 30 Hz (noise only): the\n"
               "spread is then a static obstacle's frame-to-frame volume spread");
  app.add_flag("--explain", explain,
               "For each phantom: the detection behind it (its support surface, heights of its points above\n"
               "the support and the true floor, their range, the cut height there) and this frame's surfaces");
  if (auto rc = cli::parse(app, argc, argv)) return *rc;
  const sim::SceneDifficulty difficulty = sim::parseSceneDifficulty(difficulty_name);
  if (scene_files.empty() && random == 0) {
    std::fprintf(stderr, "overstep perception-bench: give --scene FILE or --random N\n");
    return 2;
  }
  PipelineParams params;
  std::vector<sim::Scene> scenes;
  try {
    if (!params_file.empty()) params = loadPipelineParams(params_file);
    for (const auto& f : scene_files) scenes.push_back(sim::loadScene(f));
    for (int k = 0; k < random; ++k) {
      sim::RandomSceneOptions o;
      o.seed = first_seed + static_cast<unsigned long long>(k);
      o.difficulty = difficulty;
      scenes.push_back(sim::parseScene(sim::generateRandomScene(o), "random seed " + std::to_string(o.seed)));
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "overstep perception-bench: %s\n", e.what());
    return 2;
  }
  params.fusion.threaded = false;
  std::map<std::string, KindAgg> kinds;
  int total_frames = 0, phantom_frames = 0, phantoms = 0;
  std::uint64_t pts_before = 0, enc_before = 0;
  int never = 0, in_view = 0;
  double max_height_error = 0;
  std::uint64_t conf_n = 0;
  double conf_sum = 0, conf_max = 0;
  double fit_ms = 0, total_ms = 0;
  int timed = 0;
  std::size_t detections = 0, max_detections = 0;
  for (const auto& scene : scenes) {
    SceneRenderer renderer(scene);
    const CameraTrajectory path = trajectoryFromPath(scene.camera, scene.floor.z);
    CameraTrajectory traj = frames ? resampleTrajectory(path, frames) : path;
    if (static_camera && !path.empty()) {
      traj.assign(std::max<std::size_t>(1, frames), path.front());
      for (std::size_t i = 0; i < traj.size(); ++i) traj[i].stamp = path.front().stamp + static_cast<double>(i) / 30.0;
    }
    Pipeline pl(params);
    AccuracyEvaluator acc(scene);
    WorldSnapshot snap;
    for (std::size_t i = 0; i < traj.size(); ++i) {
      std::mt19937_64 rng(1000 + i);
      RgbdFrame f = renderFrame(renderer, traj[i].world_T_camera, CameraIntrinsics::xtion(), DepthNoise{}, rng);
      f.sequence = i;
      f.stamp_ns = static_cast<std::int64_t>(traj[i].stamp * 1e9);
      if (pl.process(f, snap) != FrameStatus::Ok) continue;
      fit_ms += snap.timing.fit;
      total_ms += snap.timing.total;
      ++timed;
      detections += pl.detections().size();
      max_detections = std::max(max_detections, pl.detections().size());
      const std::size_t listed = acc.report().phantom_list.size();
      acc.addFrame(f, snap.obstacles, snap.surfaces);
      if (explain) explainPhantoms(scene, pl, f, acc.report(), listed);
    }
    conf_n += snap.confirmations;
    conf_sum += snap.confirmation_latency_sum_s;
    conf_max = std::max(conf_max, snap.confirmation_latency_max_s);
    const AccuracyReport& r = acc.report();
    if (per_scene) std::printf("%s%s", r.summary(scene.name).c_str(), r.objectLines(scene.name).c_str());
    if (per_scene)
      for (const auto& ph : r.phantom_list)
        std::printf("  phantom: frame %d id %u at %.2f m, box [%.2f %.2f %.2f]..[%.2f %.2f %.2f]\n", ph.frame, ph.id,
                    ph.distance, ph.lo.x(), ph.lo.y(), ph.lo.z(), ph.hi.x(), ph.hi.y(), ph.hi.z());
    total_frames += r.frames;
    phantom_frames += r.phantom_frames;
    phantoms += r.phantoms;
    max_height_error = std::max(max_height_error, r.max_height_error);
    for (std::size_t oi = 0; oi < r.objects.size(); ++oi) {
      const ObjectStats& o = r.objects[oi];
      pts_before += o.points_before;
      enc_before += o.enclosed_before;
      if (o.first_in_view_ns < 0) continue;
      ++in_view;
      KindAgg& k = kinds[kindLabel(scene.objects[oi])];
      ++k.objects;
      if (!o.confirmed()) { ++never; continue; }
      ++k.confirmed;
      k.required_after += o.required_after;
      k.detected_after += o.detected_after;
      k.points_after += o.points_after;
      k.enclosed_after += o.enclosed_after;
      k.latency.push_back(o.latencyS());
      if (!o.volume_ratios.empty()) k.ratio.push_back(median(o.volume_ratios));
      if (o.volume_ratios.size() >= 2) k.spread.push_back(o.volumeSpread());
      k.steps.insert(k.steps.end(), o.volume_steps.begin(), o.volume_steps.end());
    }
  }
  std::printf("perception-bench: %zu scenes, %d frames, %llu frames per scene%s\n", scenes.size(), total_frames, frames,
              static_camera ? ", static camera at each path's first pose (spread: a static obstacle's)" : "");
  std::printf("phantoms: %d obstacle-frames, %d frames with a phantom = %.1f per 100 frames\n", phantoms,
              phantom_frames, total_frames ? 100.0 * phantom_frames / total_frames : 0.0);
  std::printf("tracker: %llu obstacles confirmed, first detection -> published: mean %.0f ms, max %.0f ms\n",
              static_cast<unsigned long long>(conf_n), conf_n ? 1e3 * conf_sum / static_cast<double>(conf_n) : 0.0,
              1e3 * conf_max);
  std::printf("pipeline (wall, loaded machine): mean %.1f ms per frame, of which SSV fit %.1f ms; obstacle clusters per "
              "frame: mean %.1f, max %zu\n",
              timed ? total_ms / timed : 0.0, timed ? fit_ms / timed : 0.0,
              timed ? static_cast<double>(detections) / timed : 0.0, max_detections);
  std::printf("surfaces: max height error %.1f mm\n", 1e3 * max_height_error);
  std::printf("objects in view: %d, never published: %d; points before confirmation enclosed: %.2f %% of %llu\n",
              in_view, never, pts_before ? 100.0 * static_cast<double>(enc_before) / static_cast<double>(pts_before) : 100.0,
              static_cast<unsigned long long>(pts_before));
  std::printf("%-9s %4s %4s %9s %9s %11s %11s %9s %9s %9s %9s %9s\n", "kind", "objs", "conf", "detect%", "enclose%",
              "lat_med_ms", "lat_max_ms", "vol_med", "vol_max", "spread", "step_med", "step_p90");
  for (const auto& [name, k] : kinds) {
    std::vector<double> lat = k.latency;
    std::sort(lat.begin(), lat.end());
    std::vector<double> ratio = k.ratio;
    std::sort(ratio.begin(), ratio.end());
    std::vector<double> steps = k.steps;
    std::sort(steps.begin(), steps.end());
    const double p90 = steps.empty() ? 0.0 : steps[static_cast<std::size_t>(0.9 * static_cast<double>(steps.size() - 1))];
    std::printf("%-9s %4d %4d %9.1f %9.2f %11.0f %11.0f %9.2f %9.2f %8.0f%% %8.1f%% %8.1f%%\n", name.c_str(), k.objects, k.confirmed,
                k.required_after ? 100.0 * k.detected_after / k.required_after : 100.0,
                k.points_after ? 100.0 * static_cast<double>(k.enclosed_after) / static_cast<double>(k.points_after) : 100.0,
                lat.empty() ? 0.0 : 1e3 * median(lat), lat.empty() ? 0.0 : 1e3 * lat.back(),
                ratio.empty() ? 0.0 : median(ratio), ratio.empty() ? 0.0 : ratio.back(), 100 * median(k.spread),
                100 * median(steps), 100 * p90);
  }
  return 0;
}

}  // namespace

OVERSTEP_COMMAND("perception-bench", "perception accuracy on rendered shipped or generated scenes, per object kind",
                 runBench);
#endif
