#pragma once
// Logging to stderr through spdlog, in a form the systemd journal reads well.
//
//  text:    "2026-12-12 05:01:02.345 [info] message"; coloured only when stderr is a terminal.
//  journal: "<6>message" — sd-daemon(3) priority prefixes, no timestamp (the journal adds its own).
//  auto:    journal when stderr is connected to the journal (JOURNAL_STREAM), else text.
#include <spdlog/common.h>

#include <chrono>
#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <string_view>

namespace overstep::daemon {

enum class LogFormat { Auto, Text, Journal };

std::optional<LogFormat> parseLogFormat(std::string_view s);
/// "trace" .. "off" (spdlog's names, plus "warning").
std::optional<spdlog::level::level_enum> parseLogLevel(std::string_view s);

/// Installs the default logger (stderr) with the chosen format and level. Call before threads log.
void setupLogging(LogFormat format, spdlog::level::level_enum level);
/// Changes the level of the default logger (configuration reload).
void setLogLevel(spdlog::level::level_enum level);

/// stderr is the systemd journal's stream (JOURNAL_STREAM names stderr's device and inode).
bool stderrIsJournal();

// Log levels of overstepd (docs/architecture.md, "Logging"):
//   critical  the service cannot go on (it exits);
//   error     something failed that the service does not recover from by itself, or that needs
//             the operator: a stage that failed, an E-STOP latched, the camera or perception lost,
//             an exception while planning, a rejected reload;
//   warning   an expected condition the service handles by itself: a goal the planner refuses or
//             has not perceived yet, a step not ready in time or infeasible (the robot stands
//             and plans again), a stale hardware state (held); rate-limited when it repeats;
//   info      lifecycle and walking progress.

/// Rate limit of a condition that repeats while it lasts (a refused goal is planned again every
/// few seconds): the first report of a kind is logged, later ones of the same kind within
/// `interval` of the last logged one are only counted, and the next one logged says how many were
/// left out. reset() (the condition cleared) logs the next one at once. Not thread-safe: one per
/// thread that logs.
class LogRateLimit {
 public:
  using Clock = std::chrono::steady_clock;
  explicit LogRateLimit(Clock::duration interval) : interval_(interval) {}
  /// Whether to log a report of `kind` at `now`; when true, `suppressed` is the number of reports
  /// of that kind left out since the last one logged.
  bool allow(std::string_view kind, Clock::time_point now, std::uint64_t& suppressed);
  /// " (N more like these since the last one logged)" for suppressed > 0, else "".
  std::string suffix(std::uint64_t suppressed) const;
  void reset() { kinds_.clear(); }
  Clock::duration interval() const { return interval_; }

 private:
  struct Kind {
    Clock::time_point last;
    std::uint64_t suppressed = 0;
  };
  Clock::duration interval_;
  std::map<std::string, Kind, std::less<>> kinds_;
};

}  // namespace overstep::daemon
