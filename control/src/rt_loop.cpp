#include "overstep/control/rt_loop.hpp"

#include <time.h>

#include <algorithm>
#include <bit>
#include <cerrno>
#include <stdexcept>

#include "overstep/control/realtime.hpp"

namespace overstep::control {

std::int64_t monotonicNowNs() noexcept {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

// ---------------------------------------------------------------------------------------------
int LatencyHistogram::bucketOf(std::int64_t v) noexcept {
  if (v < 0) v = 0;
  const auto u = static_cast<std::uint64_t>(v);
  if (u < 2 * kSub) return static_cast<int>(u);
  const int msb = 63 - std::countl_zero(u);
  if (msb > kMaxExp) return kBuckets - 1;
  const int shift = msb - kSubBits;
  return (shift + 1) * kSub + static_cast<int>((u >> shift) - kSub);
}

std::int64_t LatencyHistogram::lowerBound(int i) noexcept {
  if (i < 2 * kSub) return i;
  const int shift = i / kSub - 1;
  return static_cast<std::int64_t>(static_cast<std::uint64_t>(i % kSub + kSub) << shift);
}

void LatencyHistogram::record(std::int64_t v) noexcept {
  if (v < 0) v = 0;
  buckets_[bucketOf(v)].fetch_add(1, std::memory_order_relaxed);
  sum_.fetch_add(v, std::memory_order_relaxed);
  if (v < min_.load(std::memory_order_relaxed)) min_.store(v, std::memory_order_relaxed);
  if (v > max_.load(std::memory_order_relaxed)) max_.store(v, std::memory_order_relaxed);
  count_.fetch_add(1, std::memory_order_release);
}

void LatencyHistogram::reset() noexcept {
  for (auto& b : buckets_) b.store(0, std::memory_order_relaxed);
  count_.store(0);
  sum_.store(0);
  min_.store(INT64_MAX);
  max_.store(0);
}

std::int64_t LatencyHistogram::min() const noexcept {
  const std::int64_t m = min_.load(std::memory_order_relaxed);
  return m == INT64_MAX ? 0 : m;
}

double LatencyHistogram::mean() const noexcept {
  const std::uint64_t c = count();
  return c == 0 ? 0.0 : static_cast<double>(sum()) / static_cast<double>(c);
}

std::int64_t LatencyHistogram::quantile(double q) const noexcept {
  const std::uint64_t c = count();
  if (c == 0) return 0;
  if (q >= 1.0) return max();
  q = std::max(q, 0.0);
  const auto rank = static_cast<std::uint64_t>(q * static_cast<double>(c - 1)) + 1;  // 1-based
  std::uint64_t acc = 0;
  for (int i = 0; i < kBuckets; ++i) {
    acc += buckets_[i].load(std::memory_order_relaxed);
    if (acc >= rank) {
      const std::int64_t hi = i + 1 < kBuckets ? lowerBound(i + 1) - 1 : max();
      return std::min(hi, max());
    }
  }
  return max();
}

std::uint64_t LatencyHistogram::countBelow(std::int64_t v) const noexcept {
  if (v <= 0) return 0;
  const int b = bucketOf(v);
  std::uint64_t acc = 0;
  for (int i = 0; i < b; ++i) acc += buckets_[i].load(std::memory_order_relaxed);
  return acc;
}

void LoopStats::reset() noexcept {
  wake_latency_ns.reset();
  period_jitter_ns.reset();
  cycle_time_ns.reset();
  cycles = 0;
  missed_cycles = 0;
  overruns = 0;
  task_errors = 0;
}

// ---------------------------------------------------------------------------------------------
RtSetupReport applyRealtime(const RtParams& p) {
  // The steps are control/realtime.hpp's (shared with overstepd); this only collects the report.
  RtSetupReport r;
  auto note = [&r](const RealtimeResult& res, bool& done, const char* consequence) {
    done = res.applied;
    if (!res.applied) r.warnings.push_back(res.message + consequence);
  };
  if (p.lock_memory) note(lockProcessMemory(), r.memory_locked, "");
  if (p.prefault_stack_bytes > 0) prefaultStack(p.prefault_stack_bytes);
  if (p.cpu >= 0) note(pinThreadToCpu(p.cpu), r.pinned, "");
  if (p.try_realtime)
    note(setThreadFifo(p.fifo_priority), r.sched_fifo, "; running with the default scheduler, expect more jitter");
  return r;
}

// ---------------------------------------------------------------------------------------------
RtLoop::RtLoop(const RtParams& p) : params_(p) {
  if (p.period_ns <= 0) throw std::invalid_argument("rt loop: period_ns must be > 0");
  if (p.try_realtime && (p.fifo_priority < 1 || p.fifo_priority > 99))
    throw std::invalid_argument("rt loop: fifo_priority must be in 1..99");
}

RtLoop::~RtLoop() {
  requestStop();
  join();
}

namespace {
timespec toTimespec(std::int64_t ns) {
  timespec ts{};
  ts.tv_sec = ns / 1'000'000'000;
  ts.tv_nsec = ns % 1'000'000'000;
  return ts;
}
}  // namespace

RtSetupReport RtLoop::run(CycleTask& task, std::uint64_t max_cycles) {
  RtSetupReport report = applyRealtime(params_);
  running_.store(true, std::memory_order_release);
  loop(task, max_cycles);
  return report;
}

void RtLoop::loop(CycleTask& task, std::uint64_t max_cycles) noexcept {
  const std::int64_t period = params_.period_ns;
  std::int64_t deadline = monotonicNowNs() + period;
  std::int64_t prev_wake = 0;
  std::uint64_t done = 0;
  while (!stop_.load(std::memory_order_acquire) && (max_cycles == 0 || done < max_cycles)) {
    const timespec ts = toTimespec(deadline);
    while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
    }
    const std::int64_t wake = monotonicNowNs();
    stats_.wake_latency_ns.record(wake - deadline);
    if (prev_wake != 0) {
      const std::int64_t d = (wake - prev_wake) - period;
      stats_.period_jitter_ns.record(d < 0 ? -d : d);
    }
    prev_wake = wake;
    if (!task.update(wake, deadline, period)) stats_.task_errors.fetch_add(1, std::memory_order_relaxed);
    const std::int64_t end = monotonicNowNs();
    stats_.cycle_time_ns.record(end - wake);
    stats_.cycles.fetch_add(1, std::memory_order_relaxed);
    ++done;
    // The last cycle has no next deadline: an overrun of it misses nothing.
    if (max_cycles != 0 && done >= max_cycles) break;
    deadline += period;
    if (end > deadline) {
      // Overran into the next period(s): skip the deadlines already past, stay on the grid.
      stats_.overruns.fetch_add(1, std::memory_order_relaxed);
      const std::int64_t behind = (end - deadline) / period + 1;
      stats_.missed_cycles.fetch_add(static_cast<std::uint64_t>(behind), std::memory_order_relaxed);
      deadline += behind * period;
    }
  }
  running_.store(false, std::memory_order_release);
}

RtSetupReport RtLoop::start(CycleTask& task, std::uint64_t max_cycles) {
  if (thread_.joinable()) throw std::logic_error("rt loop: already started");
  stop_.store(false);
  std::atomic<bool> ready{false};
  RtSetupReport report;
  running_.store(true, std::memory_order_release);
  thread_ = std::thread([this, &task, max_cycles, &report, &ready] {
    report = applyRealtime(params_);
    ready.store(true, std::memory_order_release);
    loop(task, max_cycles);
  });
  // Named, so that tools (top -H, perf, a debugger, the stall test) can tell it from the others.
  pthread_setname_np(thread_.native_handle(), "overstep-rt");
  while (!ready.load(std::memory_order_acquire)) std::this_thread::yield();
  return report;
}

void RtLoop::join() {
  if (thread_.joinable()) thread_.join();
}

}  // namespace overstep::control
