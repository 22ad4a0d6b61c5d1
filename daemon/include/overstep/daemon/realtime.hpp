#pragma once
// Best-effort real-time settings, as ros2_control_node does them: lock the process memory and run
// the control thread SCHED_FIFO when the system permits it; otherwise warn and carry on.
#include <pthread.h>

#include <string>

namespace overstep::daemon {

struct RealtimeSettings {
  bool mlockall = true;      ///< realtime.mlockall
  int control_priority = 80; ///< realtime.control_priority (SCHED_FIFO 1..99)
  int control_cpu = -1;      ///< realtime.control_cpu (-1: no pinning)
};

struct RealtimeResult {
  bool applied = false;
  std::string message;  ///< what was done, or why not (for a log line)
};

/// mlockall(MCL_CURRENT | MCL_FUTURE). Skipped (not applied) in sanitizer builds, whose shadow
/// memory must not be locked.
RealtimeResult lockProcessMemory();

/// SCHED_FIFO at `priority` for `thread`, and pinning to `cpu` when cpu >= 0. Each part is
/// attempted independently; the message names what failed (EPERM: needs LimitRTPRIO / CAP_SYS_NICE).
RealtimeResult makeThreadRealtime(pthread_t thread, int priority, int cpu = -1);

/// Whether SCHED_FIFO at `priority` would be granted to a new thread of this process (tries it on a
/// short-lived thread). Used at start-up to report the real-time capability once.
RealtimeResult probeRealtimeScheduling(int priority);

/// PREEMPT_RT kernel (/sys/kernel/realtime or the kernel version string).
bool realtimeKernel();

}  // namespace overstep::daemon
