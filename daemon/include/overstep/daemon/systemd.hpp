#pragma once
// sd_notify(3) through libsystemd: READY=1, RELOADING=1, STOPPING=1, STATUS=, WATCHDOG=1.
// Without NOTIFY_SOCKET (not started by systemd) every call is a no-op.
#include <chrono>
#include <string_view>

namespace overstep::daemon {

class SystemdNotifier {
 public:
  /// notify: send state changes; watchdog: honour WatchdogSec= (WATCHDOG_USEC).
  SystemdNotifier(bool notify, bool watchdog);

  bool active() const { return notify_; }  ///< NOTIFY_SOCKET was set and notify enabled
  void ready(std::string_view status);
  void reloading();
  void stopping();
  void status(std::string_view status);
  /// Half of the watchdog interval systemd asks for; zero when the watchdog is off.
  std::chrono::microseconds watchdogPeriod() const { return period_; }
  void watchdog();

 private:
  void send(const char* text);
  bool notify_ = false;
  std::chrono::microseconds period_{0};
};

}  // namespace overstep::daemon
