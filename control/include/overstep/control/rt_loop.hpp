#pragma once
// The periodic real-time loop (1 kHz by default) and its timing statistics.
//
// The loop sleeps until absolute deadlines on CLOCK_MONOTONIC (clock_nanosleep TIMER_ABSTIME):
// deadline k = t0 + k * period, so periods never drift. Real-time settings are best effort, as
// ros2_control_node does it: SCHED_FIFO and mlockall when permitted, a warning otherwise.
// Each cycle records (no allocation, no lock):
//  - wake latency   = wake time - deadline                 (how late the OS woke us)
//  - period jitter  = |(wake k - wake k-1) - period|
//  - cycle time     = end of the task - wake time
// into lock-free histograms that other threads (the /metrics exporter) read at any time.
// A cycle whose task ends after the next deadline is missed; the loop then skips the deadlines
// it cannot meet (counted) instead of running a burst of late cycles.
#include <array>
#include <atomic>
#include <cstdint>
#include <string>
#include <thread>
#include <vector>

namespace overstep::control {

/// Steady-clock (CLOCK_MONOTONIC) time in ns.
std::int64_t monotonicNowNs() noexcept;

/// Log-linear histogram of non-negative int64 values (ns), HDR style: 64 linear sub-buckets per
/// power of two (relative resolution 1/64), exact below 128 ns, range up to 2^40 ns (~18 min).
/// One writer thread calls record(); any thread may read. Storage is fixed (no allocation).
class LatencyHistogram {
 public:
  static constexpr int kSubBits = 6;
  static constexpr int kSub = 1 << kSubBits;  // 64
  static constexpr int kMaxExp = 40;
  static constexpr int kBuckets = (kMaxExp - kSubBits + 1) * kSub + kSub;  // 2304

  static int bucketOf(std::int64_t v) noexcept;
  /// Smallest value that falls into bucket i; bucket i holds [lowerBound(i), lowerBound(i+1)).
  static std::int64_t lowerBound(int i) noexcept;

  void record(std::int64_t v) noexcept;
  void reset() noexcept;  ///< not concurrent with record()

  std::uint64_t count() const noexcept { return count_.load(std::memory_order_acquire); }
  std::int64_t min() const noexcept;
  std::int64_t max() const noexcept { return max_.load(std::memory_order_relaxed); }
  double mean() const noexcept;
  std::int64_t sum() const noexcept { return sum_.load(std::memory_order_relaxed); }
  /// Value at quantile q in [0,1] (upper bound of the bucket that holds it; max for q = 1).
  std::int64_t quantile(double q) const noexcept;
  /// Number of recorded values < v rounded to bucket resolution (for Prometheus `le` buckets).
  std::uint64_t countBelow(std::int64_t v) const noexcept;
  std::uint64_t bucketCount(int i) const noexcept { return buckets_[i].load(std::memory_order_relaxed); }

 private:
  std::array<std::atomic<std::uint64_t>, kBuckets> buckets_{};
  std::atomic<std::uint64_t> count_{0};
  std::atomic<std::int64_t> sum_{0};
  std::atomic<std::int64_t> min_{INT64_MAX};
  std::atomic<std::int64_t> max_{0};
};

/// What the loop measured. All members readable from any thread while the loop runs.
struct LoopStats {
  LatencyHistogram wake_latency_ns;
  LatencyHistogram period_jitter_ns;
  LatencyHistogram cycle_time_ns;
  std::atomic<std::uint64_t> cycles{0};
  std::atomic<std::uint64_t> missed_cycles{0};   ///< deadlines skipped because a cycle overran
  std::atomic<std::uint64_t> overruns{0};        ///< cycles that ended after the next deadline
  std::atomic<std::uint64_t> task_errors{0};     ///< cycles whose task returned an error
  void reset() noexcept;
};

struct RtParams {
  std::int64_t period_ns = 1'000'000;  ///< 1 kHz
  bool try_realtime = true;            ///< attempt SCHED_FIFO
  int fifo_priority = 80;              ///< 1..99
  bool lock_memory = true;             ///< attempt mlockall(MCL_CURRENT | MCL_FUTURE)
  int cpu = -1;                        ///< pin to this CPU, -1 = no pinning
  std::size_t prefault_stack_bytes = 256 * 1024;
};

/// What the real-time setup achieved; warnings say what was refused and why.
struct RtSetupReport {
  bool sched_fifo = false;
  bool memory_locked = false;
  bool pinned = false;
  std::vector<std::string> warnings;
};

/// Applies RtParams to the calling thread (best effort). Never throws.
RtSetupReport applyRealtime(const RtParams& p);

/// The task run every cycle. update() must not block, allocate or throw.
class CycleTask {
 public:
  virtual ~CycleTask() = default;
  /// Returns false on an error (counted; the loop continues unless the task requests a stop).
  virtual bool update(std::int64_t now_ns, std::int64_t deadline_ns, std::int64_t period_ns) noexcept = 0;
};

/// Runs a CycleTask periodically, on the calling thread (run) or on an owned thread (start).
class RtLoop {
 public:
  explicit RtLoop(const RtParams& p);  // throws on period <= 0 or bad priority
  ~RtLoop();
  RtLoop(const RtLoop&) = delete;
  RtLoop& operator=(const RtLoop&) = delete;

  /// Runs until requestStop() or until max_cycles (> 0) cycles ran. Applies the RT settings to
  /// the calling thread first. Returns the setup report.
  RtSetupReport run(CycleTask& task, std::uint64_t max_cycles = 0);
  /// Starts run() on a new thread. Returns the setup report once the thread applied it.
  RtSetupReport start(CycleTask& task, std::uint64_t max_cycles = 0);
  void requestStop() noexcept { stop_.store(true, std::memory_order_release); }
  /// Joins the owned thread (after requestStop or max_cycles).
  void join();
  bool running() const noexcept { return running_.load(std::memory_order_acquire); }

  const LoopStats& stats() const { return stats_; }
  LoopStats& stats() { return stats_; }
  const RtParams& params() const { return params_; }

 private:
  void loop(CycleTask& task, std::uint64_t max_cycles) noexcept;

  RtParams params_;
  LoopStats stats_;
  std::atomic<bool> stop_{false};
  std::atomic<bool> running_{false};
  std::thread thread_;
};

}  // namespace overstep::control
