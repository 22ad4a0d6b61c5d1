#include "overstep/daemon/realtime.hpp"

#include <sched.h>
#include <sys/mman.h>
#include <sys/resource.h>
#include <sys/utsname.h>

#include <cerrno>
#include <cstring>
#include <fstream>
#include <thread>

namespace overstep::daemon {

static std::string errText(int err) {
  std::string s = std::strerror(err);
  if (err == EPERM) s += " (not permitted: needs LimitRTPRIO=/LimitMEMLOCK= or CAP_SYS_NICE/CAP_IPC_LOCK)";
  if (err == ENOMEM) s += " (RLIMIT_MEMLOCK too small: raise LimitMEMLOCK=)";
  return s;
}

RealtimeResult lockProcessMemory() {
#if defined(OVERSTEP_SANITIZED)
  return {false, "mlockall skipped in a sanitizer build (shadow memory must not be locked)"};
#else
  if (::mlockall(MCL_CURRENT | MCL_FUTURE) == 0) return {true, "process memory locked (mlockall)"};
  return {false, "mlockall failed: " + errText(errno) + "; page faults may delay the control loop"};
#endif
}

RealtimeResult makeThreadRealtime(pthread_t thread, int priority, int cpu) {
  RealtimeResult r{true, ""};
  sched_param sp{};
  sp.sched_priority = priority;
  if (const int err = pthread_setschedparam(thread, SCHED_FIFO, &sp); err != 0) {
    r.applied = false;
    r.message = "SCHED_FIFO priority " + std::to_string(priority) + " refused: " + errText(err);
  } else {
    r.message = "SCHED_FIFO priority " + std::to_string(priority);
  }
  if (cpu >= 0) {
    cpu_set_t set;
    CPU_ZERO(&set);
    CPU_SET(cpu, &set);
    if (const int err = pthread_setaffinity_np(thread, sizeof set, &set); err != 0) {
      r.applied = false;
      r.message += "; pinning to CPU " + std::to_string(cpu) + " refused: " + std::strerror(err);
    } else {
      r.message += ", pinned to CPU " + std::to_string(cpu);
    }
  }
  return r;
}

RealtimeResult probeRealtimeScheduling(int priority) {
  RealtimeResult r;
  std::thread t([&] { r = makeThreadRealtime(pthread_self(), priority, -1); });
  t.join();
  if (!r.applied) {
    rlimit rl{};
    if (getrlimit(RLIMIT_RTPRIO, &rl) == 0) {
      r.message += "; RLIMIT_RTPRIO is " + std::to_string(static_cast<long long>(rl.rlim_cur));
    }
  }
  return r;
}

bool realtimeKernel() {
  std::ifstream f("/sys/kernel/realtime");
  int v = 0;
  if (f >> v && v == 1) return true;
  utsname u{};
  if (uname(&u) == 0 && std::strstr(u.version, "PREEMPT_RT") != nullptr) return true;
  return false;
}

}  // namespace overstep::daemon
