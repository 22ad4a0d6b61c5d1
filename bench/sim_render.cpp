// Rendering one 640×480 RGB-D frame of the cluttered course (Embree ray casting + noise model),
// and the pieces: exact depth only (no noise), BVH build of the scene.
#include <benchmark/benchmark.h>

#include <filesystem>

#include "overstep/sim/render.hpp"
#include "overstep/sim/scene.hpp"
#include "support/build_paths.hpp"

namespace {
const overstep::sim::Scene& course() {
  static const overstep::sim::Scene s =
      overstep::sim::loadScene(std::filesystem::path(OVERSTEP_SOURCE_DIR) / "config/scenes/cluttered_course.yaml");
  return s;
}

void renderNoisy(benchmark::State& st, bool noise) {
  overstep::sim::SceneRenderer r(course());
  const auto tr = overstep::sim::makeTrajectory("scene", course());
  const auto k = overstep::sim::CameraIntrinsics::xtion();
  const auto model = noise ? overstep::sim::DepthNoise{} : overstep::sim::DepthNoise::none();
  overstep::sim::RgbdFrame f;
  std::mt19937_64 rng(1);
  std::size_t i = 0;
  for (auto _ : st) {
    overstep::sim::renderFrame(r, tr[i % tr.size()].world_T_camera, k, model, rng, f);
    benchmark::DoNotOptimize(f.depth.data());
    i += 7;
  }
  st.SetItemsProcessed(st.iterations() * k.width * k.height);
}
void BM_RenderFrame640x480(benchmark::State& st) { renderNoisy(st, true); }
void BM_RenderFrame640x480NoNoise(benchmark::State& st) { renderNoisy(st, false); }

void BM_BuildSceneBvh(benchmark::State& st) {
  for (auto _ : st) {
    overstep::sim::SceneRenderer r(course());
    benchmark::DoNotOptimize(&r);
  }
}

void BM_SceneGroundTruth(benchmark::State& st) {
  for (auto _ : st) {
    auto o = course().obstacles();
    auto s = course().stepSurfaces();
    benchmark::DoNotOptimize(o.data());
    benchmark::DoNotOptimize(s.data());
  }
}
}  // namespace

BENCHMARK(BM_RenderFrame640x480)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_RenderFrame640x480NoNoise)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_BuildSceneBvh)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_SceneGroundTruth)->Unit(benchmark::kMicrosecond);
BENCHMARK_MAIN();
