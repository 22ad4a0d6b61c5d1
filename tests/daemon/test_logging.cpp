// overstepd's log-rate limit (daemon/logging.hpp): a condition that repeats while it lasts is
// logged once, then at most once per interval with the number left out; kinds are independent and
// reset() makes the next report news again.
#include <gtest/gtest.h>

#include "overstep/daemon/logging.hpp"

using overstep::daemon::LogRateLimit;
using namespace std::chrono_literals;

TEST(LogRateLimit, FirstOfAKindLogsThenOnePerIntervalWithTheCountLeftOut) {
  LogRateLimit limit(60s);
  const LogRateLimit::Clock::time_point t0{};
  std::uint64_t n = 99;
  EXPECT_TRUE(limit.allow("no step planned", t0, n));
  EXPECT_EQ(n, 0u);
  EXPECT_EQ(limit.suffix(n), "");
  for (int i = 1; i <= 19; ++i) EXPECT_FALSE(limit.allow("no step planned", t0 + i * 3s, n)) << i;  // every 3 s
  EXPECT_TRUE(limit.allow("no step planned", t0 + 60s, n));
  EXPECT_EQ(n, 19u);
  EXPECT_EQ(limit.suffix(n), " (19 more like these since the last one logged)");
  EXPECT_EQ(limit.suffix(1), " (1 more like this since the last one logged)");
  // The interval runs from the last one logged.
  EXPECT_FALSE(limit.allow("no step planned", t0 + 119s, n));
  EXPECT_TRUE(limit.allow("no step planned", t0 + 120s, n));
  EXPECT_EQ(n, 1u);
}

TEST(LogRateLimit, KindsAreIndependentAndResetMakesTheNextOneNews) {
  LogRateLimit limit(60s);
  const LogRateLimit::Clock::time_point t0{};
  std::uint64_t n = 0;
  EXPECT_TRUE(limit.allow("step late", t0, n));
  EXPECT_TRUE(limit.allow("no step planned", t0 + 1s, n));
  EXPECT_FALSE(limit.allow("step late", t0 + 2s, n));
  EXPECT_FALSE(limit.allow("no step planned", t0 + 2s, n));
  limit.reset();  // e.g. a leg was completed
  EXPECT_TRUE(limit.allow("step late", t0 + 3s, n));
  EXPECT_EQ(n, 0u);  // what was left out before the reset is not carried over
}

// overstepd's malloc set-up (daemon/memory.hpp): its own bounds unless the environment sets them.
#include "overstep/daemon/memory.hpp"

TEST(MallocSettings, BoundedArenasAndAFixedMmapThresholdUnlessTheEnvironmentSetsThem) {
  namespace d = overstep::daemon;
  d::MallocSettings s = d::mallocSettingsFor(nullptr, nullptr, nullptr);
  EXPECT_EQ(s.arena_max, d::kMallocArenas);
  EXPECT_EQ(s.mmap_threshold, d::kMallocMmapThreshold);
  s = d::mallocSettingsFor("4", nullptr, nullptr);
  EXPECT_EQ(s.arena_max, 0);
  EXPECT_EQ(s.mmap_threshold, d::kMallocMmapThreshold);
  s = d::mallocSettingsFor(nullptr, "65536", nullptr);
  EXPECT_EQ(s.arena_max, d::kMallocArenas);
  EXPECT_EQ(s.mmap_threshold, 0u);
  s = d::mallocSettingsFor(nullptr, nullptr, "glibc.malloc.tcache_count=0:glibc.malloc.arena_max=1");
  EXPECT_EQ(s.arena_max, 0);
  EXPECT_EQ(s.mmap_threshold, d::kMallocMmapThreshold);
  s = d::mallocSettingsFor(nullptr, nullptr, "glibc.malloc.mmap_threshold=1048576");
  EXPECT_EQ(s.mmap_threshold, 0u);
}
