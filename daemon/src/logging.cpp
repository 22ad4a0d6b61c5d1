#include "overstep/daemon/logging.hpp"

#include <spdlog/pattern_formatter.h>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/sinks/stdout_sinks.h>
#include <spdlog/spdlog.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <string>

namespace overstep::daemon {

std::optional<LogFormat> parseLogFormat(std::string_view s) {
  if (s == "auto") return LogFormat::Auto;
  if (s == "text") return LogFormat::Text;
  if (s == "journal") return LogFormat::Journal;
  return std::nullopt;
}

std::optional<spdlog::level::level_enum> parseLogLevel(std::string_view s) {
  using L = spdlog::level::level_enum;
  if (s == "trace") return L::trace;
  if (s == "debug") return L::debug;
  if (s == "info") return L::info;
  if (s == "warn" || s == "warning") return L::warn;
  if (s == "error") return L::err;
  if (s == "critical") return L::critical;
  if (s == "off") return L::off;
  return std::nullopt;
}

bool stderrIsJournal() {
  const char* js = std::getenv("JOURNAL_STREAM");
  if (!js) return false;
  unsigned long long dev = 0, ino = 0;
  if (std::sscanf(js, "%llu:%llu", &dev, &ino) != 2) return false;
  struct stat st {};
  if (fstat(STDERR_FILENO, &st) != 0) return false;
  return static_cast<unsigned long long>(st.st_dev) == dev &&
         static_cast<unsigned long long>(st.st_ino) == ino;
}

namespace {
// %* -> "<N>", the sd-daemon priority of the message's level.
class SdPriorityFlag : public spdlog::custom_flag_formatter {
 public:
  void format(const spdlog::details::log_msg& msg, const std::tm&,
              spdlog::memory_buf_t& dest) override {
    char p = '6';
    switch (msg.level) {
      case spdlog::level::trace:
      case spdlog::level::debug:
        p = '7';
        break;
      case spdlog::level::info:
        p = '6';
        break;
      case spdlog::level::warn:
        p = '4';
        break;
      case spdlog::level::err:
        p = '3';
        break;
      case spdlog::level::critical:
        p = '2';
        break;
      default:
        break;
    }
    const char buf[3] = {'<', p, '>'};
    dest.append(buf, buf + 3);
  }
  std::unique_ptr<custom_flag_formatter> clone() const override {
    return spdlog::details::make_unique<SdPriorityFlag>();
  }
};
}  // namespace

void setupLogging(LogFormat format, spdlog::level::level_enum level) {
  const bool journal =
      format == LogFormat::Journal || (format == LogFormat::Auto && stderrIsJournal());
  std::shared_ptr<spdlog::logger> logger;
  if (journal) {
    auto sink = std::make_shared<spdlog::sinks::stderr_sink_mt>();
    auto f = std::make_unique<spdlog::pattern_formatter>();
    f->add_flag<SdPriorityFlag>('*').set_pattern("%*%v");
    sink->set_formatter(std::move(f));
    logger = std::make_shared<spdlog::logger>("overstepd", sink);
  } else {
    // Colour only on a terminal (automatic mode checks isatty and TERM).
    auto sink = std::make_shared<spdlog::sinks::stderr_color_sink_mt>(spdlog::color_mode::automatic);
    sink->set_pattern("%Y-%m-%d %H:%M:%S.%e [%^%l%$] %v");
    logger = std::make_shared<spdlog::logger>("overstepd", sink);
  }
  logger->set_level(level);
  logger->flush_on(spdlog::level::trace);  // stderr is unbuffered anyway; keep lines whole
  spdlog::set_default_logger(std::move(logger));
}

void setLogLevel(spdlog::level::level_enum level) { spdlog::default_logger()->set_level(level); }

bool LogRateLimit::allow(std::string_view kind, Clock::time_point now, std::uint64_t& suppressed) {
  auto it = kinds_.find(kind);
  if (it == kinds_.end()) {
    kinds_.emplace(std::string(kind), Kind{now, 0});
    suppressed = 0;
    return true;
  }
  if (now - it->second.last < interval_) {
    ++it->second.suppressed;
    return false;
  }
  suppressed = it->second.suppressed;
  it->second = Kind{now, 0};
  return true;
}

std::string LogRateLimit::suffix(std::uint64_t suppressed) const {
  if (suppressed == 0) return {};
  return " (" + std::to_string(suppressed) + (suppressed == 1 ? " more like this" : " more like these") +
         " since the last one logged)";
}

}  // namespace overstep::daemon
