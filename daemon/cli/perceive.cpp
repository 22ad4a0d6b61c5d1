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

void usage(FILE* out) {
  std::fprintf(out,
               "usage: overstep perceive --input SOURCE [--json FILE] [--svg FILE] [--truth SCENE.yaml]\n"
               "                         [--params FILE.yaml] [--quiet] [--frames N]\n"
               "                         [--camera fr1|fr2|fr3|ros] [--max-pose-gap S] [--no-poses]\n"
               "  Runs the perception pipeline over a TUM RGB-D recording (frames without a pose are\n"
               "  skipped and counted) or an OpenNI2 source and prints per-frame timing. SOURCE: a TUM\n"
               "  folder (DIR or tum:DIR), FILE.oni, openni2 (the first camera) or openni2:URI.\n"
               "  Exit code 1 when no frame was processed.\n"
               "  --frames N     stop after N processed frames (a camera runs until then; 0: all)\n"
               "  --camera NAME  TUM intrinsics preset (Freiburg 1/2/3, ros = 525/525/319.5/239.5) over\n"
               "                 camera.yaml; without both the folder name (freiburg1/2/3) decides\n"
               "  --max-pose-gap S  ground-truth samples further apart are not interpolated (0.25 s)\n"
               "  --no-poses     read a TUM folder without groundtruth.txt (frames without poses)\n"
               "  --json FILE    every snapshot (obstacles with ids and SSVs, surfaces, timing) as JSON\n"
               "  --svg FILE     top-down drawing of the last snapshot (surfaces, SSVs, ground truth)\n"
               "  --truth SCENE  accuracy against the scene's ground truth (e.g. DIR/scene.yaml)\n"
               "  --params FILE  pipeline parameters (YAML; sections projection, normals, surfaces,\n"
               "                 obstacles, fit, tracking, fusion)\n"
               "  --quiet        no per-frame lines, only the summary\n"
               "  --print-params print the effective parameters as YAML and exit\n");
}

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
  std::string input, json_file, svg_file, truth_file, params_file;
  bool quiet = false, print_params = false;
  std::size_t max_frames = 0;
  TumOptions topt;
  topt.load_rgb = false;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&](const char* what) -> const char* {
      if (i + 1 >= argc) {
        std::fprintf(stderr, "overstep perceive: %s needs %s\n", a.c_str(), what);
        return nullptr;
      }
      return argv[++i];
    };
    const char* v = nullptr;
    if (a == "-h" || a == "--help") { usage(stdout); return 0; }
    else if (a == "--quiet") quiet = true;
    else if (a == "--print-params") print_params = true;
    else if (a == "--input") { if (!(v = value("a source"))) return 2; input = v; }
    else if (a == "--camera") {
      if (!(v = value("fr1, fr2, fr3 or ros"))) return 2;
      try {
        tumCameraPreset(v);
      } catch (const std::exception& e) {
        std::fprintf(stderr, "overstep perceive: --camera: %s\n", e.what());
        return 2;
      }
      topt.camera = v;
    }
    else if (a == "--max-pose-gap") {
      if (!(v = value("seconds"))) return 2;
      char* end = nullptr;
      topt.max_interpolation_gap = std::strtod(v, &end);
      if (end == v || *end != '\0' || !(topt.max_interpolation_gap > 0.0)) {
        std::fprintf(stderr, "overstep perceive: --max-pose-gap needs a time in seconds > 0\n");
        return 2;
      }
    }
    else if (a == "--no-poses") { topt.require_groundtruth = false; topt.require_pose = false; }
    else if (a == "--frames") {
      if (!(v = value("a count"))) return 2;
      char* end = nullptr;
      const long n = std::strtol(v, &end, 10);
      if (end == v || *end != '\0' || n < 0) {
        std::fprintf(stderr, "overstep perceive: --frames needs a count >= 0\n");
        return 2;
      }
      max_frames = static_cast<std::size_t>(n);
    }
    else if (a == "--json") { if (!(v = value("a file"))) return 2; json_file = v; }
    else if (a == "--svg") { if (!(v = value("a file"))) return 2; svg_file = v; }
    else if (a == "--truth") { if (!(v = value("a scene file"))) return 2; truth_file = v; }
    else if (a == "--params") { if (!(v = value("a YAML file"))) return 2; params_file = v; }
    else {
      std::fprintf(stderr, "overstep perceive: unknown argument '%s'\n", a.c_str());
      usage(stderr);
      return 2;
    }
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
    std::fprintf(stderr, "overstep perceive: --input is required\n");
    usage(stderr);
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
