// overstep perceive: runs the perception pipeline over a TUM RGB-D recording, prints per-frame
// timing, optionally writes JSON snapshots, a top-down SVG and accuracy against ground truth.
#ifdef OVERSTEP_HAVE_PERCEPTION
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cstdlib>
#include <memory>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "args.hpp"
#include "command.hpp"
#include "overstep/perception/pipeline.hpp"
#include "overstep/perception/source.hpp"
#include "overstep/perception/tum.hpp"
#include "overstep/sim/accuracy.hpp"
#include "overstep/sim/scene.hpp"
#include "overstep/viz/perception_svg.hpp"

namespace {
using namespace overstep;
using namespace overstep::perception;


nlohmann::json toJson(const model::Ssv& s) {
  nlohmann::json pts = nlohmann::json::array();
  for (int k = 0; k < s.pointCount(); ++k) {
    const auto& p = s.p[static_cast<std::size_t>(k)];
    pts.push_back({p.x(), p.y(), p.z()});
  }
  return {{"type", model::toString(s.type)}, {"radius", s.radius}, {"points", pts}};
}

nlohmann::json toJson(const WorldSnapshot& w) {
  nlohmann::json j;
  j["format_version"] = w.format_version;
  j["version"] = w.version;
  j["stamp_ns"] = w.stamp_ns;
  j["frame_sequence"] = w.frame_sequence;
  j["frame_id"] = w.frame_id;
  j["obstacles"] = nlohmann::json::array();
  for (std::size_t i = 0; i < w.obstacles.size(); ++i) {
    nlohmann::json o;
    o["id"] = w.obstacles[i].id;
    o["parts"] = nlohmann::json::array();
    for (const auto& s : w.obstacles[i].parts) o["parts"].push_back(toJson(s));
    if (i < w.obstacle_info.size()) {
      o["seen_now"] = w.obstacle_info[i].seen_now;
      o["hits"] = w.obstacle_info[i].hits;
      o["support_surface"] = w.obstacle_info[i].support_surface;
    }
    j["obstacles"].push_back(o);
  }
  j["surfaces"] = nlohmann::json::array();
  for (const auto& s : w.surfaces) {
    nlohmann::json poly = nlohmann::json::array();
    for (const auto& v : s.polygon) poly.push_back({v.x(), v.y(), v.z()});
    j["surfaces"].push_back({{"id", s.id}, {"normal", {s.normal.x(), s.normal.y(), s.normal.z()}}, {"offset", s.offset},
                             {"polygon", poly}});
  }
  j["timing_ms"] = {{"project", w.timing.project}, {"normals", w.timing.normals}, {"surfaces", w.timing.surfaces},
                    {"obstacles", w.timing.obstacles}, {"fit", w.timing.fit}, {"tracking", w.timing.tracking},
                    {"total", w.timing.total}};
  return j;
}

int runPerceive(int argc, char** argv) {
  std::string input, json_file, svg_file, truth_file, params_file, camera;
  bool quiet = false, print_params = false, no_poses = false;
  std::size_t max_frames = 0;
  TumOptions topt;
  topt.load_rgb = false;
  overstep::cli::App app(
      "perceive",
      "Runs the perception pipeline over a TUM RGB-D recording (frames without a pose are skipped and\n"
      "counted) or an OpenNI2 source and prints per-frame timing. SOURCE: a TUM folder (DIR or\n"
      "tum:DIR), FILE.oni, openni2 (the first camera) or openni2:URI.\n"
      "Exit code 1 when no frame was processed.");
  app.add_option("--input", input, "The source (required unless --print-params)")->type_name("SOURCE");
  app.add_option("--frames", max_frames, "Stop after N processed frames (a camera runs until then; 0: all)")
      ->check(CLI::NonNegativeNumber)
      ->type_name("N");
  app.add_option("--camera", camera,
                 "TUM intrinsics preset (Freiburg 1/2/3, ros = 525/525/319.5/239.5) over camera.yaml; without\n"
                 "both the folder name (freiburg1/2/3) decides")
      ->check(CLI::Validator(
          [](std::string& v) {
            try {
              tumCameraPreset(v);
              return std::string();
            } catch (const std::exception& e) {
              return std::string(e.what());
            }
          },
          "fr1|fr2|fr3|ros"));
  app.add_option("--max-pose-gap", topt.max_interpolation_gap,
                 "Ground-truth samples further apart are not interpolated")
      ->check(CLI::PositiveNumber)
      ->capture_default_str()
      ->type_name("SECONDS");
  app.add_flag("--no-poses", no_poses, "Read a TUM folder without groundtruth.txt (frames without poses)");
  app.add_option("--json", json_file, "Every snapshot (obstacles with ids and SSVs, surfaces, timing) as JSON")->type_name("FILE");
  app.add_option("--svg", svg_file, "Top-down drawing of the last snapshot (surfaces, SSVs, ground truth)")->type_name("FILE");
  app.add_option("--truth", truth_file, "Accuracy against the scene's ground truth (e.g. DIR/scene.yaml)")->type_name("SCENE.yaml");
  app.add_option("--params", params_file,
                 "Pipeline parameters (YAML; sections projection, normals, surfaces, obstacles, fit, tracking,\n"
                 "fusion)")
      ->type_name("FILE.yaml");
  app.add_flag("--quiet", quiet, "No per-frame lines, only the summary");
  app.add_flag("--print-params", print_params, "Print the effective parameters as YAML and exit");
  if (auto rc = overstep::cli::parse(app, argc, argv)) return *rc;
  if (!camera.empty()) topt.camera = camera;
  if (no_poses) {
    topt.require_groundtruth = false;
    topt.require_pose = false;
  }
  if (print_params) {
    try {
      std::printf("%s", toYaml(params_file.empty() ? PipelineParams{} : loadPipelineParams(params_file)).c_str());
    } catch (const std::exception& e) {
      std::fprintf(stderr, "overstep perceive: %s\n", e.what());
      return 2;
    }
    return 0;
  }
  if (input.empty()) {
    std::fprintf(stderr, "overstep perceive: --input is required\nRun with --help for more information.\n");
    return 2;
  }
  PipelineParams params;
  sim::Scene scene;
  std::unique_ptr<FrameSource> source_ptr;
  try {
    if (!params_file.empty()) params = loadPipelineParams(params_file);
    if (!truth_file.empty()) scene = sim::loadScene(truth_file);
    const SourceSpec spec = parseSourceSpec(input);
    if (spec.kind == SourceKind::Tum) source_ptr = std::make_unique<TumSource>(spec.target, topt);
    else source_ptr = makeSource(input);
    source_ptr->open();
    if (const auto* tum = dynamic_cast<const TumSource*>(source_ptr.get())) {
      for (const auto& w : tum->warnings()) std::fprintf(stderr, "overstep perceive: WARNING: %s\n", w.c_str());
      std::printf("intrinsics: %s\n", tum->intrinsicsOrigin().c_str());
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "overstep perceive: %s\n", e.what());
    return 2;
  }
  FrameSource& source = *source_ptr;
  params.fusion.threaded = false;  // replay: deterministic, the map integrates in line
  try {
    Pipeline pipeline(params);
    std::unique_ptr<sim::AccuracyEvaluator> acc;
    if (!truth_file.empty()) acc = std::make_unique<sim::AccuracyEvaluator>(scene);
    nlohmann::json frames = nlohmann::json::array();
    RgbdFrame frame;
    WorldSnapshot snap;
    std::vector<double> totals;
    std::vector<Eigen::Vector3d> path;
    std::uint64_t skipped = 0;
    if (!quiet) std::printf("%6s %9s %7s %7s %7s %7s %7s %7s %5s %5s\n", "frame", "stamp_s", "total", "proj", "normal",
                            "surf", "obst", "fit", "obst", "surf");
    while (max_frames == 0 || totals.size() < max_frames) {
      const SourceStatus st = source.next(frame);
      if (st == SourceStatus::EndOfStream) break;
      if (st == SourceStatus::Error) {
        std::fprintf(stderr, "overstep perceive: source failed: %s\n", source.stats().last_error.c_str());
        return 1;
      }
      const FrameStatus fs = pipeline.process(frame, snap);
      if (fs != FrameStatus::Ok) {
        ++skipped;
        std::fprintf(stderr, "overstep perceive: frame %llu skipped: %s\n",
                     static_cast<unsigned long long>(frame.sequence), toString(fs));
        continue;
      }
      totals.push_back(snap.timing.total);
      path.push_back(frame.world_T_camera.translation());
      if (acc) acc->addFrame(frame, snap.obstacles, snap.surfaces);
      if (!json_file.empty()) frames.push_back(toJson(snap));
      if (!quiet)
        std::printf("%6llu %9.3f %7.2f %7.2f %7.2f %7.2f %7.2f %7.2f %5zu %5zu\n",
                    static_cast<unsigned long long>(frame.sequence), static_cast<double>(frame.stamp_ns) * 1e-9,
                    snap.timing.total, snap.timing.project, snap.timing.normals, snap.timing.surfaces,
                    snap.timing.obstacles, snap.timing.fit, snap.obstacles.size(), snap.surfaces.size());
    }
    const SourceStats& ss = source.stats();
    std::printf("frames: %zu processed, %llu skipped by the source, %llu by the pipeline\n", totals.size(),
                static_cast<unsigned long long>(ss.skippedTotal()), static_cast<unsigned long long>(skipped));
    if (!totals.empty()) {
      std::vector<double> s = totals;
      std::sort(s.begin(), s.end());
      std::printf("time per frame: median %.2f ms, p99 %.2f ms, max %.2f ms\n", s[s.size() / 2],
                  s[std::min(s.size() - 1, static_cast<std::size_t>(0.99 * static_cast<double>(s.size())))], s.back());
    }
    std::printf("last snapshot: version %llu, %zu obstacles, %zu surfaces\n",
                static_cast<unsigned long long>(snap.version), snap.obstacles.size(), snap.surfaces.size());
    if (acc) std::printf("%s", acc->report().summary("accuracy").c_str());
    if (const auto* tum = dynamic_cast<const TumSource*>(&source); tum && tum->poseGapSkips() > 0)
      std::printf("frames in ground-truth gaps (not interpolated): %llu\n",
                  static_cast<unsigned long long>(tum->poseGapSkips()));
    if (!json_file.empty()) {
      std::ofstream out(json_file);
      out << nlohmann::json{{"input", input}, {"snapshots", frames}}.dump(1) << "\n";
      if (!out) {
        std::fprintf(stderr, "overstep perceive: cannot write %s\n", json_file.c_str());
        return 1;
      }
    }
    if (!svg_file.empty()) {
      viz::TopViewOptions o;
      o.title = "overstep perceive: " + input + " (last snapshot v" + std::to_string(snap.version) + ")";
      o.truth = truth_file.empty() ? nullptr : &scene;
      o.camera_path = path;
      viz::saveTopView(svg_file, snap, o);
    }
    if (totals.empty()) {
      std::fprintf(stderr, "overstep perceive: no frame was processed (%llu skipped by the source%s)\n",
                   static_cast<unsigned long long>(ss.skippedTotal()),
                   ss.last_error.empty() ? "" : (", last: " + ss.last_error).c_str());
      return 1;
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "overstep perceive: %s\n", e.what());
    return 1;
  }
  return 0;
}
}  // namespace

OVERSTEP_COMMAND("perceive", "run the perception pipeline over a TUM recording or an OpenNI2 source", runPerceive);
#endif
