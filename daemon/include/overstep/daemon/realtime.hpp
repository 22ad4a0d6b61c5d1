#pragma once
// overstepd's real-time settings (the realtime.* keys). The setup itself (mlockall, SCHED_FIFO,
// pinning, the capability probe) is control's, written once: overstep/control/realtime.hpp.
namespace overstep::daemon {

struct RealtimeSettings {
  bool mlockall = true;      ///< realtime.mlockall
  int control_priority = 80; ///< realtime.control_priority (SCHED_FIFO 1..99)
  int control_cpu = -1;      ///< realtime.control_cpu (-1: no pinning)
};

}  // namespace overstep::daemon
