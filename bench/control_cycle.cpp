// One 1 kHz control cycle for lola: task kinematics + pseudoinverse, nullspace gradient of L_y
// (joint limits, comfort, velocity, self collision over collision.yaml's pairs, obstacle collision
// against 20 obstacle SSVs around the legs), RCA on the swing foot, angular-momentum term, safety
// filter and the sim servo. Reports median and p99 per cycle (counters) besides Google
// Benchmark's mean.
#include <benchmark/benchmark.h>

#include <cmath>
#include <memory>

#include "overstep/control/feedback_controller.hpp"
#include "overstep/control/robot_costs.hpp"
#include "overstep/control/rt_loop.hpp"
#include "overstep/control/safety.hpp"
#include "overstep/control/sim_robot.hpp"
#include "overstep/model/collision_model.hpp"
#include "overstep/model/collision_world.hpp"
#include "overstep/model/kinematics.hpp"

using namespace overstep;
using namespace overstep::control;

namespace {
struct Fixture {
  model::Model m = model::loadRobot("lola");
  model::TaskSpace tasks{m};
  model::CollisionModel cm = model::CollisionModel::load(m);
  model::CollisionWorld world;
  std::unique_ptr<FeedbackController> fc;
  ControlReference ref;
  model::TaskValue w0;
  int self_pairs = 0;

  Fixture() {
    // 20 obstacle SSVs (spheres, capsules, triangles) 4-12 cm around the feet and shins.
    model::Data d(m);
    model::forwardKinematics(m, d, m.qComfort());
    const Eigen::Vector3d lf = model::framePose(m, d, m.frameId("l_sole")).p;
    const Eigen::Vector3d rf = model::framePose(m, d, m.frameId("r_sole")).p;
    for (int i = 0; i < 20; ++i) {
      const Eigen::Vector3d base = (i % 2 == 0 ? lf : rf) + Eigen::Vector3d(0.22 + 0.01 * i, 0.0, 0.03 + 0.01 * (i % 5));
      model::Obstacle o;
      o.id = static_cast<std::uint32_t>(i + 1);
      if (i % 3 == 0) o.parts.push_back(model::Ssv::point(base, 0.03));
      else if (i % 3 == 1) o.parts.push_back(model::Ssv::line(base, base + Eigen::Vector3d(0, 0.1, 0), 0.02));
      else o.parts.push_back(model::Ssv::triangle(base, base + Eigen::Vector3d(0.05, 0, 0), base + Eigen::Vector3d(0, 0.05, 0.02), 0.01));
      world.setObstacle(o);
    }
    CostConfig cc;
    cc.self_activation_distance = 0.05;
    cc.obstacle_activation_distance = 0.15;
    CostSet costs = makeRobotCosts(m, &cm, &world, cc);
    FeedbackConfig fcfg;
    fcfg.rca_gain = 0.02;
    fcfg.angular_momentum = 0.5;
    fcfg.input_drift_gain = 5.0;
    fc = std::make_unique<FeedbackController>(m, tasks, costs, fcfg);
    fc->reset(m.qComfort());
    fc->law().update(m.qComfort());
    w0 = fc->law().taskValue();
    ref = fc->makeReference();
    ref.w = w0;
    ref.swing_task = tasks.taskIndex("left_foot");
    ref.swing_phase = 0.5;
    self_pairs = cm.npairs();
  }
  void reference(double t) {
    ref.w = w0;
    ref.wdot.setZero();
    const int com = tasks.taskIndex("com"), lfi = tasks.taskIndex("left_foot");
    const double om = 2 * M_PI;
    ref.w[static_cast<std::size_t>(com)].position.y() += 0.03 * std::sin(om * t);
    ref.wdot[tasks.range(com).start + 1] = 0.03 * om * std::cos(om * t);
    ref.w[static_cast<std::size_t>(lfi)].position.z() += 0.025 * (1 - std::cos(om * t));
    ref.wdot[tasks.range(lfi).start + 2] = 0.025 * om * std::sin(om * t);
  }
};

void recordQuantiles(benchmark::State& state, const LatencyHistogram& h) {
  state.counters["p50_us"] = static_cast<double>(h.quantile(0.5)) * 1e-3;
  state.counters["p99_us"] = static_cast<double>(h.quantile(0.99)) * 1e-3;
  state.counters["max_us"] = static_cast<double>(h.max()) * 1e-3;
}
}  // namespace

static void BM_ControlCycle_Lola(benchmark::State& state) {
  Fixture f;
  auto hist = std::make_unique<LatencyHistogram>();
  const auto joints = actuatedJointSpecs(f.m);
  const int na = f.fc->numActuated();
  SimRobot sim(joints, {}, f.m.qComfort().tail(na));
  sim.configure();
  sim.activate();
  SafetyFilter safety(joints, {});
  safety.start(f.m.qComfort().tail(na), 0);
  JointState meas;
  meas.resize(na);
  JointCommand cmd, out;
  cmd.resize(na);
  out.resize(na);
  std::int64_t k = 0;
  int obstacle_pairs = 0;
  for (auto _ : state) {
    const std::int64_t t0 = monotonicNowNs();
    const std::int64_t now = k * 1'000'000;
    sim.read(now, 1'000'000, meas);
    f.reference(static_cast<double>(k % 1000) * 1e-3);
    f.fc->step(f.ref, &meas, 1e-3);
    f.fc->actuatedTargets(cmd, now);
    safety.filter(now, 1e-3, cmd, out);
    sim.write(now, out);
    hist->record(monotonicNowNs() - t0);
    ++k;
  }
  recordQuantiles(state, *hist);
  (void)obstacle_pairs;
  state.counters["self_pairs"] = f.self_pairs;
  state.counters["obstacle_ssvs"] = 20;
}
BENCHMARK(BM_ControlCycle_Lola)->Unit(benchmark::kMicrosecond);

// The controller step alone (what the planner integrates), for comparison.
static void BM_FeedbackStep_Lola(benchmark::State& state) {
  Fixture f;
  auto hist = std::make_unique<LatencyHistogram>();
  std::int64_t k = 0;
  for (auto _ : state) {
    const std::int64_t t0 = monotonicNowNs();
    f.reference(static_cast<double>(k % 1000) * 1e-3);
    f.fc->step(f.ref, nullptr, 1e-3);
    hist->record(monotonicNowNs() - t0);
    ++k;
  }
  recordQuantiles(state, *hist);
}
BENCHMARK(BM_FeedbackStep_Lola)->Unit(benchmark::kMicrosecond);

// Parts of the cycle: task kinematics as the cycle uses them (FK, J, Cholesky factor of J Jᵀ;
// every J# / N product is then an O(m nq) solve), and with J# and N formed explicitly (what the
// planner's derivatives read).
static void BM_TaskKinematics_Lola(benchmark::State& state) {
  Fixture f;
  for (auto _ : state) {
    benchmark::DoNotOptimize(f.fc->law().update(f.fc->q()).min_pivot);
  }
}
BENCHMARK(BM_TaskKinematics_Lola)->Unit(benchmark::kMicrosecond);

static void BM_TaskKinematicsExplicitProjector_Lola(benchmark::State& state) {
  Fixture f;
  for (auto _ : state) {
    f.fc->law().update(f.fc->q());
    benchmark::DoNotOptimize(f.fc->law().N().data());
  }
}
BENCHMARK(BM_TaskKinematicsExplicitProjector_Lola)->Unit(benchmark::kMicrosecond);

static void BM_CostGradients_Lola(benchmark::State& state) {
  Fixture f;
  Eigen::VectorXd g(f.m.nq());
  for (auto _ : state) benchmark::DoNotOptimize(f.fc->costs().positionGradient(f.fc->q(), g));
}
BENCHMARK(BM_CostGradients_Lola)->Unit(benchmark::kMicrosecond);

BENCHMARK_MAIN();
