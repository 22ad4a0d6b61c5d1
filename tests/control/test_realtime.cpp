// The one real-time setup (control/realtime.hpp): each step either applies or says why not, and
// the start-up probe agrees with what a thread actually gets.
#include <gtest/gtest.h>

#include <unistd.h>

#include <string>
#include <thread>

#include "overstep/control/realtime.hpp"

namespace oc = overstep::control;

TEST(Realtime, ProbeAgreesWithAThreadAskingForFifo) {
  oc::RealtimeResult direct;
  std::thread t([&] { direct = oc::setThreadFifo(10); });
  t.join();
  const oc::RealtimeResult probe = oc::probeRealtimeScheduling(10);
  EXPECT_EQ(probe.applied, direct.applied);
  EXPECT_NE(probe.message.find("SCHED_FIFO priority 10"), std::string::npos) << probe.message;
  if (!probe.applied) {
    EXPECT_NE(probe.message.find("refused"), std::string::npos) << probe.message;
  }
}

TEST(Realtime, PinningToAMissingCpuIsRefusedWithItsNumber) {
  const long n = sysconf(_SC_NPROCESSORS_CONF);
  const int missing = static_cast<int>(n) + 8;  // below CPU_SETSIZE, above every CPU
  oc::RealtimeResult bad, good;
  std::thread t([&] {
    bad = oc::pinThreadToCpu(missing);
    good = oc::pinThreadToCpu(0);  // CPU 0 exists (it may still be outside a cpuset)
  });
  t.join();
  EXPECT_FALSE(bad.applied);
  EXPECT_NE(bad.message.find("CPU " + std::to_string(missing)), std::string::npos) << bad.message;
  EXPECT_FALSE(good.message.empty());
}
