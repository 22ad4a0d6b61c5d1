#pragma once
// Real-time setup of the calling thread and the process, written once (the 1 kHz loop applies it
// to its thread, overstepd locks its memory and reports the capability at start-up). Best effort,
// as ros2_control_node does it: each step is attempted on its own and a refusal is reported, never
// thrown.
#include <cstddef>
#include <string>

namespace overstep::control {

struct RealtimeResult {
  bool applied = false;
  std::string message;  ///< what was done, or why not (for a log line)
};

/// mlockall(MCL_CURRENT | MCL_FUTURE) when RLIMIT_MEMLOCK is (or can be raised to) unlimited: with
/// a finite limit MCL_FUTURE would make later allocations fail. Skipped (not applied) in
/// sanitizer builds, whose shadow memory must not be locked.
RealtimeResult lockProcessMemory();
/// SCHED_FIFO at `priority` (1..99) for the calling thread.
RealtimeResult setThreadFifo(int priority);
/// Pins the calling thread to `cpu`.
RealtimeResult pinThreadToCpu(int cpu);
/// Touches `bytes` of the calling thread's stack so the first cycles do not fault it in.
void prefaultStack(std::size_t bytes);
/// Whether SCHED_FIFO at `priority` would be granted to a new thread of this process (tries it on a
/// short-lived thread; the message adds RLIMIT_RTPRIO when refused).
RealtimeResult probeRealtimeScheduling(int priority);
/// PREEMPT_RT kernel (/sys/kernel/realtime or the kernel version string).
bool realtimeKernel();

}  // namespace overstep::control
