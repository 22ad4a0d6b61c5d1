// Real-time setup: memory locking, SCHED_FIFO, CPU pinning, the capability probe.
#include "overstep/control/realtime.hpp"

#include <alloca.h>
#include <pthread.h>
#include <sched.h>
#include <sys/mman.h>
#include <sys/resource.h>
#include <sys/utsname.h>

#include <cerrno>
#include <cstring>
#include <fstream>
#include <thread>

namespace overstep::control {

namespace {
std::string errText(int err) {
  std::string s = std::strerror(err);
  if (err == EPERM) s += " (not permitted: needs LimitRTPRIO=/LimitMEMLOCK= or CAP_SYS_NICE/CAP_IPC_LOCK)";
  if (err == ENOMEM) s += " (RLIMIT_MEMLOCK too small: raise LimitMEMLOCK=)";
  return s;
}
}  // namespace

RealtimeResult lockProcessMemory() {
#if defined(OVERSTEP_SANITIZED)
  return {false, "mlockall skipped in a sanitizer build (shadow memory must not be locked)"};
#else
  rlimit lim{};
  getrlimit(RLIMIT_MEMLOCK, &lim);
  if (lim.rlim_cur != RLIM_INFINITY) {
    rlimit want{RLIM_INFINITY, RLIM_INFINITY};
    if (setrlimit(RLIMIT_MEMLOCK, &want) == 0) lim = want;
  }
  if (lim.rlim_cur != RLIM_INFINITY)
    return {false, "memory not locked: RLIMIT_MEMLOCK is " + std::to_string(lim.rlim_cur / 1024) +
                       " KiB (raise LimitMEMLOCK= or grant CAP_IPC_LOCK); page faults may add latency"};
  if (::mlockall(MCL_CURRENT | MCL_FUTURE) == 0) return {true, "process memory locked (mlockall)"};
  return {false, "mlockall refused: " + errText(errno) + "; page faults may add latency"};
#endif
}

RealtimeResult setThreadFifo(int priority) {
  sched_param sp{};
  sp.sched_priority = priority;
  if (const int err = pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp); err != 0)
    return {false, "SCHED_FIFO priority " + std::to_string(priority) + " refused: " + errText(err)};
  return {true, "SCHED_FIFO priority " + std::to_string(priority)};
}

RealtimeResult pinThreadToCpu(int cpu) {
  cpu_set_t set;
  CPU_ZERO(&set);
  CPU_SET(cpu, &set);
  if (const int err = pthread_setaffinity_np(pthread_self(), sizeof set, &set); err != 0)
    return {false, "pinning to CPU " + std::to_string(cpu) + " refused: " + std::strerror(err)};
  return {true, "pinned to CPU " + std::to_string(cpu)};
}

void prefaultStack(std::size_t bytes) {
  volatile unsigned char* buf = static_cast<volatile unsigned char*>(alloca(bytes));
  for (std::size_t i = 0; i < bytes; i += 4096) buf[i] = 0;
}

RealtimeResult probeRealtimeScheduling(int priority) {
  RealtimeResult r;
  std::thread t([&] { r = setThreadFifo(priority); });
  t.join();
  if (!r.applied) {
    rlimit rl{};
    if (getrlimit(RLIMIT_RTPRIO, &rl) == 0)
      r.message += "; RLIMIT_RTPRIO is " + std::to_string(static_cast<long long>(rl.rlim_cur));
  }
  return r;
}

bool realtimeKernel() {
  std::ifstream f("/sys/kernel/realtime");
  int v = 0;
  if (f >> v && v == 1) return true;
  utsname u{};
  return uname(&u) == 0 && std::strstr(u.version, "PREEMPT_RT") != nullptr;
}

}  // namespace overstep::control
