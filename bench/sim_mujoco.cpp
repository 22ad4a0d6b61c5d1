// The `mujoco` physics backend: one 1 kHz control cycle of lola standing on the flat floor
// (write the targets, read = advance the physics by 1 ms in its 0.5 ms steps, sense, record),
// and a single physics step; the same cycle on the stairs scene (more static geoms).
#include <benchmark/benchmark.h>

#include <filesystem>

#include "overstep/control/feedback_controller.hpp"
#include "overstep/model/collision_model.hpp"
#include "overstep/model/robot.hpp"
#include "overstep/sim/mujoco_robot.hpp"
#include "overstep/sim/scene.hpp"
#include "support/build_paths.hpp"

namespace {

const overstep::model::Model& lola() {
  static const overstep::model::Model m = overstep::model::loadRobot(std::string(OVERSTEP_SOURCE_DIR) + "/config/robots/lola");
  return m;
}

void cycle(benchmark::State& st, const char* scene_file, bool record) {
  const overstep::sim::Scene scene = overstep::sim::loadScene(std::filesystem::path(OVERSTEP_SOURCE_DIR) / scene_file);
  const auto cm = overstep::model::CollisionModel::load(lola());
  overstep::sim::MujocoParams p;
  p.record_seconds = record ? 120.0 : 0.0;
  overstep::sim::MujocoRobot r(lola(), cm, scene, overstep::control::actuatedJointSpecs(lola()), lola().qComfort(), p);
  r.configure();
  r.activate();
  overstep::control::JointState s;
  s.resize(r.numJoints());
  overstep::control::JointCommand c;
  c.resize(r.numJoints());
  c.q_d = lola().qComfort().tail(r.numJoints());
  std::int64_t t = 0;
  for (auto _ : st) {
    r.write(t, c);
    r.read(t, 1'000'000, s);
    benchmark::DoNotOptimize(s.q.data());
    t += 1'000'000;
  }
  st.counters["physics_steps_per_cycle"] = static_cast<double>(r.physicsSteps()) / static_cast<double>(st.iterations());
}

void BM_MujocoCycleFlatFloor(benchmark::State& st) { cycle(st, "config/scenes/flat_floor.yaml", true); }
void BM_MujocoCycleStairs(benchmark::State& st) { cycle(st, "config/scenes/stairs.yaml", true); }

void BM_MujocoPhysicsStep(benchmark::State& st) {
  const overstep::sim::Scene scene =
      overstep::sim::loadScene(std::filesystem::path(OVERSTEP_SOURCE_DIR) / "config/scenes/flat_floor.yaml");
  const auto cm = overstep::model::CollisionModel::load(lola());
  overstep::sim::MujocoRobot r(lola(), cm, scene, overstep::control::actuatedJointSpecs(lola()), lola().qComfort());
  for (auto _ : st) r.simulate(1e-9);  // one step
  st.counters["steps"] = static_cast<double>(r.physicsSteps());
}

}  // namespace

BENCHMARK(BM_MujocoCycleFlatFloor)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_MujocoCycleStairs)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_MujocoPhysicsStep)->Unit(benchmark::kMicrosecond);
BENCHMARK_MAIN();
