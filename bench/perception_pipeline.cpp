// Frame → WorldSnapshot on rendered 640×480 frames of the cluttered course (Xtion-like noise),
// overstep's organised pipeline side by side with the lepp3-style PCL baseline on the same
// frames. Google Benchmark timings, then a per-frame latency distribution (median, p99), the
// speed ratio, both pipelines' accuracy against the ground truth and the OctoMap fusion rate.
// Run on one core:  taskset -c 0 bench_perception_pipeline
#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <random>
#include <time.h>
#include <vector>

#include "overstep/perception/baseline_lepp3.hpp"
#include "overstep/perception/pipeline.hpp"
#include "overstep/sim/accuracy.hpp"
#include "overstep/sim/render.hpp"
#include "overstep/sim/scene.hpp"
#include "support/build_paths.hpp"

namespace {
using namespace overstep;
using namespace overstep::perception;
using namespace overstep::sim;

constexpr std::size_t kFrames = 60;

struct Data {
  sim::Scene scene;
  std::vector<RgbdFrame> frames;
  Data() : scene(sim::loadScene(std::string(OVERSTEP_SOURCE_DIR) + "/config/scenes/cluttered_course.yaml")) {
    SceneRenderer r(scene);
    const CameraTrajectory traj = resampleTrajectory(trajectoryFromPath(scene.camera, scene.floor.z), kFrames);
    std::mt19937_64 rng(7);
    for (std::size_t i = 0; i < traj.size(); ++i) {
      RgbdFrame f = renderFrame(r, traj[i].world_T_camera, CameraIntrinsics::xtion(), DepthNoise{}, rng);
      f.sequence = i;
      f.stamp_ns = static_cast<std::int64_t>(traj[i].stamp * 1e9);
      frames.push_back(std::move(f));
    }
  }
};

const Data& data() {
  static const Data d;
  return d;
}

PipelineParams benchParams() {
  PipelineParams p;
  p.fusion.enabled = false;  // fusion runs in its own thread; timed separately
  return p;
}

void BM_OverstepPipeline(benchmark::State& state) {
  const Data& d = data();
  Pipeline pl(benchParams());
  WorldSnapshot snap;
  std::size_t i = 0;
  for (auto _ : state) {
    pl.process(d.frames[i++ % d.frames.size()], snap);
    benchmark::DoNotOptimize(snap.version);
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations()));
}
BENCHMARK(BM_OverstepPipeline)->Unit(benchmark::kMillisecond)->MinTime(2.0);

void BM_Lepp3Baseline(benchmark::State& state) {
  const Data& d = data();
  Lepp3Baseline base;
  Lepp3Result res;
  std::size_t i = 0;
  for (auto _ : state) {
    base.process(d.frames[i++ % d.frames.size()], res);
    benchmark::DoNotOptimize(res.detections.data());
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations()));
}
BENCHMARK(BM_Lepp3Baseline)->Unit(benchmark::kMillisecond)->MinTime(2.0);

void BM_OctomapFusionIntegrate(benchmark::State& state) {
  const Data& d = data();
  PipelineParams p;
  p.fusion.threaded = false;
  p.fusion.every_n_frames = 1;
  Pipeline pl(p);  // integrates synchronously in process(): time = pipeline + fusion
  WorldSnapshot snap;
  std::size_t i = 0;
  for (auto _ : state) {
    pl.process(d.frames[i++ % d.frames.size()], snap);
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations()));
}
BENCHMARK(BM_OctomapFusionIntegrate)->Unit(benchmark::kMillisecond)->MinTime(2.0);

double threadCpuMs() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) * 1e3 + static_cast<double>(ts.tv_nsec) * 1e-6;
}

double percentile(std::vector<double> v, double q) {
  std::sort(v.begin(), v.end());
  const double pos = q * static_cast<double>(v.size() - 1);
  const std::size_t i = static_cast<std::size_t>(pos);
  const double frac = pos - static_cast<double>(i);
  return i + 1 < v.size() ? v[i] * (1 - frac) + v[i + 1] * frac : v[i];
}

void sideBySide() {
  using Clock = std::chrono::steady_clock;
  const Data& d = data();
  const int passes = 3;
  std::vector<double> ours, base, ours_cpu, base_cpu;
  Pipeline pl(benchParams());
  Lepp3Baseline lepp;
  WorldSnapshot snap;
  Lepp3Result res;
  AccuracyEvaluator acc_ours(d.scene), acc_base(d.scene);
  AccuracyEvaluator acc_ours_frame(d.scene);
  StageTiming stage_sum;
  for (int pass = 0; pass < passes; ++pass) {
    Pipeline fresh(benchParams());
    Lepp3Baseline fresh_base;
    for (const auto& f : d.frames) {
      const double c0 = threadCpuMs();
      auto t0 = Clock::now();
      fresh.process(f, snap);
      auto t1 = Clock::now();
      const double c1 = threadCpuMs();
      fresh_base.process(f, res);
      auto t2 = Clock::now();
      const double c2 = threadCpuMs();
      ours_cpu.push_back(c1 - c0);
      base_cpu.push_back(c2 - c1);
      ours.push_back(std::chrono::duration<double, std::milli>(t1 - t0).count());
      base.push_back(std::chrono::duration<double, std::milli>(t2 - t1).count());
      stage_sum.project += snap.timing.project;
      stage_sum.normals += snap.timing.normals;
      stage_sum.surfaces += snap.timing.surfaces;
      stage_sum.obstacles += snap.timing.obstacles;
      stage_sum.fit += snap.timing.fit;
      stage_sum.tracking += snap.timing.tracking;
      if (pass == 0) {
        acc_ours.addFrame(f, snap.obstacles, snap.surfaces);
        // This frame's detections only (before confirmation), for the enclosure of every detection.
        std::vector<model::Obstacle> now;
        for (const auto& det : fresh.detections()) now.push_back(model::Obstacle{det.track_id, det.parts});
        acc_ours_frame.addFrame(f, now, snap.surfaces);
        acc_base.addFrame(f, res.obstacles, res.surfaces);
      }
    }
  }
  const double n = static_cast<double>(ours.size());
  const double om = percentile(ours, 0.5), o99 = percentile(ours, 0.99);
  const double bm = percentile(base, 0.5), b99 = percentile(base, 0.99);
  std::printf("\n== cluttered_course, %zu rendered 640x480 frames x %d passes, one thread ==\n", d.frames.size(), passes);
  std::printf("overstep pipeline : median %7.2f ms  p99 %7.2f ms  max %7.2f ms   (target median <= 15, p99 <= 33)\n", om, o99,
              *std::max_element(ours.begin(), ours.end()));
  std::printf("lepp3-style (PCL) : median %7.2f ms  p99 %7.2f ms  max %7.2f ms\n", bm, b99,
              *std::max_element(base.begin(), base.end()));
  std::printf("speed ratio (median lepp3 / median overstep): %.2fx   (goal >= 2x)\n", bm / om);
  const double ocm = percentile(ours_cpu, 0.5), oc99 = percentile(ours_cpu, 0.99);
  const double bcm = percentile(base_cpu, 0.5), bc99 = percentile(base_cpu, 0.99);
  std::printf("thread CPU time (robust on a shared machine):\n");
  std::printf("overstep pipeline : median %7.2f ms  p99 %7.2f ms\n", ocm, oc99);
  std::printf("lepp3-style (PCL) : median %7.2f ms  p99 %7.2f ms\n", bcm, bc99);
  std::printf("speed ratio (CPU time, medians): %.2fx\n", bcm / ocm);
  std::printf("overstep stages (mean ms): project %.2f normals %.2f surfaces %.2f obstacles %.2f fit %.2f tracking %.2f\n",
              stage_sum.project / n, stage_sum.normals / n, stage_sum.surfaces / n, stage_sum.obstacles / n,
              stage_sum.fit / n, stage_sum.tracking / n);
  std::printf("\n-- accuracy against ground truth (published obstacles) --\n%s%s", acc_ours.report().summary("overstep").c_str(),
              acc_base.report().summary("lepp3   ").c_str());
  std::printf("-- overstep, this frame's detections (unconfirmed included) --\n%s",
              acc_ours_frame.report().summary("overstep/frame").c_str());
  // OctoMap fusion rate in its own thread while the pipeline runs at full speed.
  {
    PipelineParams p;
    p.fusion.every_n_frames = 1;
    Pipeline fp(p);
    const auto t0 = Clock::now();
    for (int pass = 0; pass < 2; ++pass)
      for (const auto& f : d.frames) fp.process(f, snap);
    const double secs = std::chrono::duration<double>(Clock::now() - t0).count();
    const auto fo = fp.fusion()->latest();
    const std::uint64_t integrated = fp.fusion()->integrated();
    std::printf("\n-- OctoMap fusion (own thread, res %.2f m, every frame offered, latest wins) --\n", p.fusion.resolution);
    std::printf("frames offered %zu in %.2f s, integrated %llu (dropped %llu): %.1f Hz; last insert %.1f ms, %zu leafs\n",
                2 * d.frames.size(), secs, static_cast<unsigned long long>(integrated),
                static_cast<unsigned long long>(fp.fusion()->dropped()), static_cast<double>(integrated) / secs,
                fo ? fo->integrate_ms : 0.0, fo ? fo->leafs : 0);
  }
}
}  // namespace

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  data();
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  sideBySide();
  return 0;
}
