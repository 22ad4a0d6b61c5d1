#pragma once
// Logging to stderr through spdlog, in a form the systemd journal reads well.
//
//  text:    "2026-12-12 05:01:02.345 [info] message"; coloured only when stderr is a terminal.
//  journal: "<6>message" — sd-daemon(3) priority prefixes, no timestamp (the journal adds its own).
//  auto:    journal when stderr is connected to the journal (JOURNAL_STREAM), else text.
#include <spdlog/common.h>

#include <optional>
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

}  // namespace overstep::daemon
