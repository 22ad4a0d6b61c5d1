#include "overstep/daemon/systemd.hpp"

#include <spdlog/spdlog.h>
#include <systemd/sd-daemon.h>
#include <time.h>

#include <cstdlib>
#include <cstring>
#include <string>

namespace overstep::daemon {

SystemdNotifier::SystemdNotifier(bool notify, bool watchdog) {
  const char* sock = std::getenv("NOTIFY_SOCKET");
  notify_ = notify && sock != nullptr && *sock != '\0';
  if (notify_ && watchdog) {
    std::uint64_t usec = 0;
    const int r = sd_watchdog_enabled(0, &usec);
    if (r > 0 && usec > 0) period_ = std::chrono::microseconds(usec / 2);
    if (r < 0) spdlog::warn("systemd: invalid watchdog settings: {}", std::strerror(-r));
  }
}

void SystemdNotifier::send(const char* text) {
  if (!notify_) return;
  const int r = sd_notify(0, text);
  if (r < 0) spdlog::warn("systemd: sd_notify failed: {}", std::strerror(-r));
}

void SystemdNotifier::ready(std::string_view status) {
  send(("READY=1\nSTATUS=" + std::string(status)).c_str());
}

void SystemdNotifier::reloading() {
  // MONOTONIC_USEC lets Type=notify-reload units (systemd >= 253) match the reload; older systemd
  // ignores it.
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  const auto usec = static_cast<unsigned long long>(ts.tv_sec) * 1000000ull +
                    static_cast<unsigned long long>(ts.tv_nsec) / 1000ull;
  send(("RELOADING=1\nMONOTONIC_USEC=" + std::to_string(usec) +
        "\nSTATUS=reloading the configuration")
           .c_str());
}

void SystemdNotifier::stopping() { send("STOPPING=1\nSTATUS=stopping"); }

void SystemdNotifier::status(std::string_view status) {
  send(("STATUS=" + std::string(status)).c_str());
}

void SystemdNotifier::watchdog() {
  if (period_.count() > 0) send("WATCHDOG=1");
}

}  // namespace overstep::daemon
