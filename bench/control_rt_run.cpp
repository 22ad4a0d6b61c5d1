// A long real-time run of the full control stage in its 1 kHz loop (lola: feedback controller with
// self/obstacle collision costs, RCA and angular momentum; safety filter; sim servo), tracking a
// CoM sway and a lifting swing foot, and reporting wake latency, period jitter, cycle time and
// missed cycles. Not a Google Benchmark (it measures the loop, not a function):
//   bench_control_rt_run [seconds=600] [--no-rt]
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <thread>

#include "overstep/control/control_stage.hpp"
#include "overstep/control/robot_costs.hpp"
#include "overstep/control/sim_robot.hpp"
#include "overstep/model/collision_model.hpp"
#include "overstep/model/collision_world.hpp"

using namespace overstep;
using namespace overstep::control;

namespace {
struct Sway final : ReferenceSource {
  const model::TaskSpace& tasks;
  model::TaskValue w0;
  Sway(const model::TaskSpace& t, model::TaskValue w) : tasks(t), w0(std::move(w)) {}
  bool reference(double t, ControlReference& ref) noexcept override {
    ref.w = w0;
    ref.wdot.setZero();
    const int com = tasks.taskIndex("com"), lf = tasks.taskIndex("left_foot");
    const double om = 2 * M_PI * 0.8;
    ref.w[static_cast<std::size_t>(com)].position.y() += 0.03 * std::sin(om * t);
    ref.wdot[tasks.range(com).start + 1] = 0.03 * om * std::cos(om * t);
    ref.w[static_cast<std::size_t>(lf)].position.z() += 0.025 * (1 - std::cos(om * t));
    ref.wdot[tasks.range(lf).start + 2] = 0.025 * om * std::sin(om * t);
    ref.swing_task = lf;
    ref.swing_phase = 0.5;
    ref.has_u_opt = false;
    return true;
  }
};

void print(const char* name, const LatencyHistogram& h) {
  std::printf("%-14s n=%llu mean=%.2fus p50=%.2fus p99=%.2fus p99.9=%.2fus max=%.2fus\n", name,
              static_cast<unsigned long long>(h.count()), h.mean() * 1e-3, h.quantile(0.5) * 1e-3,
              h.quantile(0.99) * 1e-3, h.quantile(0.999) * 1e-3, static_cast<double>(h.max()) * 1e-3);
}
}  // namespace

int main(int argc, char** argv) {
  double seconds = 600.0;
  bool rt = true;
  for (int i = 1; i < argc; ++i) {
    if (std::strcmp(argv[i], "--no-rt") == 0) rt = false;
    else seconds = std::atof(argv[i]);
  }
  const model::Model m = model::loadRobot("lola");
  const model::TaskSpace tasks(m);
  const model::CollisionModel cm = model::CollisionModel::load(m);
  model::CollisionWorld world;
  CostSet costs = makeRobotCosts(m, &cm, &world, CostConfig{}, 64);
  ControlStageConfig cfg;
  cfg.feedback.rca_gain = 0.02;
  cfg.feedback.angular_momentum = 0.5;
  cfg.feedback.input_drift_gain = 5.0;
  cfg.rt.try_realtime = rt;
  cfg.rt.lock_memory = rt;
  const auto joints = actuatedJointSpecs(m);
  const int na = m.nq() - m.nBaseJoints();
  auto stage = std::make_unique<ControlStage>(m, tasks, costs,
                                              std::make_unique<SimRobot>(joints, ServoParams{}, m.qComfort().tail(na)), cfg);
  ControlLaw law(m, tasks);
  law.update(m.qComfort());
  Sway sway(tasks, law.taskValue());
  if (stage->configure() != HardwareStatus::Ok) return 1;
  stage->setReferenceSource(&sway);
  RtSetupReport r;
  if (stage->activate(&r) != HardwareStatus::Ok) return 1;
  std::printf("sched_fifo=%d memory_locked=%d\n", r.sched_fifo, r.memory_locked);
  for (const auto& w : r.warnings) std::printf("warning: %s\n", w.c_str());
  std::fflush(stdout);
  const auto t_end = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
  while (std::chrono::steady_clock::now() < t_end) std::this_thread::sleep_for(std::chrono::milliseconds(100));
  stage->deactivate();
  const ControlStageStats s = stage->stats();
  std::printf("seconds=%.0f cycles=%llu missed=%llu overruns=%llu read_err=%llu write_err=%llu ctrl_fail=%llu "
              "watchdog_trips=%llu task_error_max=%.3gm safety=%s\n",
              seconds, static_cast<unsigned long long>(s.cycles), static_cast<unsigned long long>(s.missed_cycles),
              static_cast<unsigned long long>(s.overruns), static_cast<unsigned long long>(s.hardware_read_errors),
              static_cast<unsigned long long>(s.hardware_write_errors),
              static_cast<unsigned long long>(s.controller_failures), static_cast<unsigned long long>(s.watchdog_trips),
              s.task_error_max, toString(s.safety_mode));
  print("wake_latency", stage->loopStats().wake_latency_ns);
  print("period_jitter", stage->loopStats().period_jitter_ns);
  print("cycle_time", stage->loopStats().cycle_time_ns);
  return 0;
}
