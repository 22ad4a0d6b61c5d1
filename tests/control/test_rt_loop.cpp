// The periodic loop: histogram arithmetic, absolute-deadline scheduling, overrun accounting.
// No timing assertions: only counts and invariants that hold on any (loaded) machine.
#include <gtest/gtest.h>

#include <thread>

#include "overstep/control/rt_loop.hpp"
#include "support/alloc_counter.hpp"

using namespace overstep::control;

TEST(LatencyHistogram, BucketsAreContiguousAndMonotone) {
  for (int i = 0; i + 1 < LatencyHistogram::kBuckets; ++i) {
    const std::int64_t lo = LatencyHistogram::lowerBound(i), hi = LatencyHistogram::lowerBound(i + 1);
    ASSERT_LT(lo, hi) << i;
    ASSERT_EQ(LatencyHistogram::bucketOf(lo), i);
    ASSERT_EQ(LatencyHistogram::bucketOf(hi - 1), i);
    // Relative width at most 1/64 above the exact range.
    if (lo >= 128) {
      ASSERT_LE(static_cast<double>(hi - lo) / static_cast<double>(lo), 1.0 / 64.0 + 1e-12);
    }
  }
  EXPECT_EQ(LatencyHistogram::bucketOf(-5), 0);
  EXPECT_EQ(LatencyHistogram::bucketOf(INT64_MAX), LatencyHistogram::kBuckets - 1);
}

TEST(LatencyHistogram, QuantilesMinMaxMean) {
  auto h = std::make_unique<LatencyHistogram>();
  EXPECT_EQ(h->quantile(0.5), 0);
  for (int v = 1; v <= 1000; ++v) h->record(v * 1000);  // 1 us .. 1 ms
  EXPECT_EQ(h->count(), 1000u);
  EXPECT_EQ(h->min(), 1000);
  EXPECT_EQ(h->max(), 1'000'000);
  EXPECT_NEAR(h->mean(), 500500.0, 1e-9);
  const double q50 = static_cast<double>(h->quantile(0.5));
  EXPECT_NEAR(q50, 500'000.0, 500'000.0 / 64.0 + 1.0);
  const double q99 = static_cast<double>(h->quantile(0.99));
  EXPECT_NEAR(q99, 990'000.0, 990'000.0 / 64.0 + 1.0);
  EXPECT_EQ(h->quantile(1.0), 1'000'000);
  EXPECT_EQ(h->countBelow(1000), 0u);
  EXPECT_NEAR(static_cast<double>(h->countBelow(100'000)), 100.0, 2.0);
  EXPECT_EQ(h->countBelow(2'000'000), 1000u);
  h->reset();
  EXPECT_EQ(h->count(), 0u);
  EXPECT_EQ(h->min(), 0);
}

TEST(LatencyHistogram, RecordAllocatesNothing) {
  auto h = std::make_unique<LatencyHistogram>();
  overstep::test::AllocationCounter c;
  for (int i = 0; i < 10000; ++i) h->record(i * 37);
  EXPECT_EQ(c.count(), 0u);
}

namespace {
struct CountingTask final : CycleTask {
  std::vector<std::int64_t> deadlines;
  std::int64_t sleep_on_cycle = -1;
  std::int64_t sleep_ns = 0;
  int fail_every = 0;
  int n = 0;
  CountingTask() { deadlines.reserve(10000); }
  bool update(std::int64_t now, std::int64_t deadline, std::int64_t) noexcept override {
    deadlines.push_back(deadline);
    EXPECT_GE(now, deadline);  // never woken before the deadline (absolute sleep)
    ++n;
    if (n == sleep_on_cycle) {
      const std::int64_t until = now + sleep_ns;
      while (monotonicNowNs() < until) {
      }
    }
    return !(fail_every > 0 && n % fail_every == 0);
  }
};

RtParams quietParams(std::int64_t period_ns) {
  RtParams p;
  p.period_ns = period_ns;
  p.try_realtime = false;
  p.lock_memory = false;
  return p;
}
}  // namespace

TEST(RtLoop, DeadlinesLieOnAnAbsoluteGrid) {
  auto loop = std::make_unique<RtLoop>(quietParams(1'000'000));
  CountingTask task;
  loop->run(task, 200);
  ASSERT_EQ(task.deadlines.size(), 200u);
  const std::int64_t t0 = task.deadlines.front();
  for (std::size_t k = 0; k < task.deadlines.size(); ++k) {
    // No drift: every deadline is t0 + m * period for an integer m (m == k unless cycles were missed).
    EXPECT_EQ((task.deadlines[k] - t0) % 1'000'000, 0);
    if (k > 0) {
      EXPECT_GT(task.deadlines[k], task.deadlines[k - 1]);
    }
  }
  const LoopStats& s = loop->stats();
  EXPECT_EQ(s.cycles.load(), 200u);
  EXPECT_EQ(s.cycle_time_ns.count(), 200u);
  EXPECT_EQ(s.wake_latency_ns.count(), 200u);
  EXPECT_EQ(s.period_jitter_ns.count(), 199u);
  // Skipped deadlines are exactly the missed cycles.
  const std::int64_t span = (task.deadlines.back() - t0) / 1'000'000;
  EXPECT_EQ(static_cast<std::uint64_t>(span) + 1, 200u + s.missed_cycles.load());
}

TEST(RtLoop, OverrunSkipsDeadlinesAndCountsMissedCycles) {
  auto loop = std::make_unique<RtLoop>(quietParams(1'000'000));
  CountingTask task;
  task.sleep_on_cycle = 10;
  task.sleep_ns = 3'500'000;  // 3.5 periods
  task.fail_every = 25;
  loop->run(task, 50);
  const LoopStats& s = loop->stats();
  EXPECT_GE(s.overruns.load(), 1u);
  EXPECT_GE(s.missed_cycles.load(), 3u);
  EXPECT_EQ(s.task_errors.load(), 2u);
  EXPECT_GE(s.cycle_time_ns.max(), 3'500'000);
  // After the overrun the next deadline is in the future again (no burst of late cycles).
  const std::int64_t gap = task.deadlines[10] - task.deadlines[9];
  EXPECT_GE(gap, 4'000'000);
}

TEST(RtLoop, StartStopOnOwnThreadAndBestEffortRealtime) {
  RtParams p = quietParams(500'000);
  p.try_realtime = true;  // may be refused (no privilege): must warn, not fail
  p.fifo_priority = 10;
  auto loop = std::make_unique<RtLoop>(p);
  CountingTask task;
  const RtSetupReport r = loop->start(task);
  EXPECT_TRUE(r.sched_fifo || !r.warnings.empty());
  while (loop->stats().cycles.load() < 20) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  loop->requestStop();
  loop->join();
  EXPECT_FALSE(loop->running());
  EXPECT_GE(loop->stats().cycles.load(), 20u);
}

TEST(RtLoop, RejectsBadParameters) {
  RtParams p;
  p.period_ns = 0;
  EXPECT_THROW(RtLoop{p}, std::invalid_argument);
  p.period_ns = 1000;
  p.fifo_priority = 0;
  EXPECT_THROW(RtLoop{p}, std::invalid_argument);
}
