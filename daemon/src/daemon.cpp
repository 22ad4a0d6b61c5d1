#include "overstep/daemon/daemon.hpp"

#include <poll.h>
#include <signal.h>
#include <spdlog/spdlog.h>
#include <sys/signalfd.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <chrono>
#include <cstring>
#include <iostream>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>

#include "overstep/daemon/config.hpp"
#include "overstep/daemon/dashboard.hpp"
#include "overstep/daemon/daemon_schema.hpp"
#include "overstep/daemon/logging.hpp"
#include "overstep/daemon/memory.hpp"
#include "overstep/control/realtime.hpp"
#include "overstep/daemon/realtime.hpp"
#include "overstep/daemon/stage.hpp"
#include "overstep/daemon/stages.hpp"
#include "overstep/daemon/systemd.hpp"
#include "overstep/version.hpp"
#include "overstep/web/http_server.hpp"
#include "overstep/web/metrics.hpp"

namespace overstep::daemon {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

int checkConfigFile(const fs::path& file, std::ostream& out, std::ostream& err) {
  const Schema schema = overstepdSchema();
  try {
    (void)loadConfig(schema, file);
  } catch (const ConfigError& e) {
    for (const auto& d : e.diagnostics()) err << d.str() << "\n";
    err << file.string() << ": " << e.diagnostics().size() << " error"
        << (e.diagnostics().size() == 1 ? "" : "s") << "\n";
    return 2;
  }
  out << file.string() << ": ok\n";
  return 0;
}

namespace {

void usage(std::ostream& o) {
  o << "usage: overstepd [--config FILE] [--check-config] [--print-defaults] [--version] [--help]\n"
       "\n"
       "  -c, --config FILE   configuration (default " << kDefaultConfig << "; a relative path is\n"
       "                      looked up in the working directory, the installation's etc/overstep\n"
       "                      (/etc/overstep for /usr), $OVERSTEP_DATA_DIR, <prefix>/share/overstep)\n"
       "      --check-config  validate the configuration and exit (0 valid, 2 invalid)\n"
       "      --print-defaults  print every configuration key with its documented default\n"
       "      --version       print the version\n"
       "  -h, --help          this text\n"
       "\n"
       "Signals: SIGTERM/SIGINT stop cleanly, SIGHUP re-reads the configuration.\n"
       "Exit codes: 0 clean stop, 2 bad usage or configuration, 1 runtime failure.\n";
}

double unixNow() {
  return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
}

double residentBytes() {
  long pages = 0, resident = 0;
  if (FILE* f = std::fopen("/proc/self/statm", "r")) {
    if (std::fscanf(f, "%ld %ld", &pages, &resident) != 2) resident = 0;
    std::fclose(f);
  }
  return static_cast<double>(resident) * static_cast<double>(sysconf(_SC_PAGESIZE));
}

class Daemon {
 public:
  Daemon(Schema schema, fs::path file, Config cfg)
      : schema_(std::move(schema)), file_(std::move(file)), cfg_(std::move(cfg)),
        notifier_(cfg_.getBool("systemd.notify"), cfg_.getBool("systemd.watchdog")),
        realtime_(realtimeSettings(cfg_)) {}

  int run(int signal_fd) {
    const auto t0 = Clock::now();
    spdlog::info("overstepd {} starting (pid {}), configuration {}", kVersion, getpid(),
                 file_.string());
    applyRealtime();
    registerMetrics(t0);

    // The HTTP server first, so that /healthz answers while the stages configure.
    http_ = std::make_unique<web::HttpServer>(httpOptions(cfg_), &metrics_);
    http_->setErrorSink([](std::string_view m) { spdlog::warn("{}", m); });
    addRoutes();
    try {
      dashboard_ = std::make_unique<Dashboard>(cfg_, metrics_, lifecycle_);
      dashboard_->install(*http_);
    } catch (const std::exception& e) {
      spdlog::critical("dashboard: {}", e.what());
      return 1;
    }
    try {
      http_->start();
    } catch (const web::HttpError& e) {
      spdlog::critical("{}", e.what());
      return 1;
    }
    spdlog::info("http: listening on http://{}:{} (/healthz /readyz /metrics)",
                 formatHost(http_->address()), http_->port());
    heartbeat();

    for (const auto& f : builtinStages()) {
      if (f.enabled && !f.enabled(cfg_)) {
        spdlog::info("stage '{}': not started (disabled)", f.name);
        continue;
      }
      try {
        lifecycle_.add(f.create(cfg_));
      } catch (const std::exception& e) {
        spdlog::error("stage '{}': cannot be created: {}", f.name, e.what());
      }
    }
    registerStageMetrics();
    const StageContext ctx{cfg_, metrics_, realtime_, dashboard_->enabled() ? &dashboard_->hub() : nullptr, &links_};
    bool ok = lifecycle_.configure(ctx);
    ok = lifecycle_.activate() && ok;
    dashboard_->start();
    heartbeat();
    const std::string status = statusLine(ok);
    notifier_.ready(status);
    spdlog::info("overstepd running: {}", status);

    const int rc = loop(signal_fd);

    notifier_.stopping();
    const auto s0 = Clock::now();
    dashboard_->stop();
    lifecycle_.deactivate();
    lifecycle_.shutdown();
    http_->stop();
    spdlog::info("overstepd stopped cleanly in {:.0f} ms",
                 std::chrono::duration<double, std::milli>(Clock::now() - s0).count());
    return rc;
  }

 private:
  static std::string formatHost(const std::string& a) {
    return a.find(':') != std::string::npos ? "[" + a + "]" : a;
  }

  std::string statusLine(bool ok) const {
    const auto n = lifecycle_.size();
    std::string s = "serving on " + formatHost(http_->address()) + ":" +
                    std::to_string(http_->port()) + ", " + std::to_string(n) + " stage" +
                    (n == 1 ? "" : "s");
    if (!ok) s += " (degraded: a stage failed, see /readyz)";
    return s;
  }

  void applyRealtime() {
    if (realtime_.mlockall) {
      const auto r = control::lockProcessMemory();
      if (r.applied) {
        spdlog::info("realtime: {}", r.message);
      } else {
        spdlog::warn("realtime: {}", r.message);
      }
    }
    const auto p = control::probeRealtimeScheduling(realtime_.control_priority);
    const bool rt = control::realtimeKernel();
    if (p.applied) {
      spdlog::info("realtime: control thread will run {} ({} kernel)", p.message,
                   rt ? "PREEMPT_RT" : "non-real-time");
    } else {
      spdlog::warn("realtime: {}; the control thread will run SCHED_OTHER", p.message);
    }
  }

  void registerMetrics(Clock::time_point t0) {
    metrics_.gauge("overstep_build_info", "Version of the running overstepd (value is 1)",
                   {{"version", kVersion}})
        .set(1);
    metrics_.gauge("overstep_start_time_seconds", "Start time, seconds since the Unix epoch")
        .set(unixNow());
    auto* uptime = &metrics_.gauge("overstep_uptime_seconds", "Seconds since overstepd started");
    auto* rss = &metrics_.gauge("process_resident_memory_bytes", "Resident memory size in bytes");
    auto* ready = &metrics_.gauge("overstep_ready", "1 when every configured stage is active");
    std::vector<std::pair<DaemonState, web::Gauge*>> states;
    for (auto s : kAllDaemonStates) {
      states.emplace_back(s, &metrics_.gauge("overstep_lifecycle_state",
                                             "Lifecycle state of overstepd (1 for the current one)",
                                             {{"state", stateName(s)}}));
    }
    reload_ok_ = &metrics_.counter("overstep_config_reloads_total",
                                   "Configuration reloads (SIGHUP), by result",
                                   {{"result", "success"}});
    reload_fail_ = &metrics_.counter("overstep_config_reloads_total",
                                     "Configuration reloads (SIGHUP), by result",
                                     {{"result", "failure"}});
    watchdog_ = &metrics_.counter("overstep_watchdog_notifications_total",
                                  "WATCHDOG=1 notifications sent to systemd");
    withheld_ = &metrics_.counter("overstep_watchdog_withheld_total",
                                  "WATCHDOG=1 notifications withheld because a stage was not live");
    metrics_.addCollector([this, t0, uptime, rss, ready, states] {
      uptime->set(std::chrono::duration<double>(Clock::now() - t0).count());
      rss->set(residentBytes());
      ready->set(lifecycle_.ready() ? 1 : 0);
      const auto cur = lifecycle_.state();
      for (const auto& [s, g] : states) g->set(s == cur ? 1 : 0);
    });
  }

  void registerStageMetrics() {
    std::vector<std::pair<std::pair<std::string, StageState>, web::Gauge*>> gauges;
    for (const auto& info : lifecycle_.snapshot()) {
      for (auto s : kAllStageStates) {
        gauges.push_back({{info.name, s},
                          &metrics_.gauge("overstep_stage_state",
                                          "Lifecycle state of each stage (1 for the current one)",
                                          {{"stage", info.name}, {"state", stateName(s)}})});
      }
    }
    if (gauges.empty()) return;
    metrics_.addCollector([this, gauges] {
      const auto snap = lifecycle_.snapshot();
      for (const auto& [key, g] : gauges) {
        double v = 0;
        for (const auto& i : snap) {
          if (i.name == key.first && i.state == key.second) v = 1;
        }
        g->set(v);
      }
    });
  }

  void addRoutes() {
    http_->route("/healthz", {"GET"}, [this](const web::HttpRequest&) {
      const auto age = std::chrono::duration<double>(
          Clock::now() - Clock::time_point(Clock::duration(heartbeat_.load())));
      // The main loop beats every 250 ms once running; during start-up and shutdown the stage
      // transitions run on it instead (they are bounded and logged), so only a running loop stalls.
      if (lifecycle_.state() == DaemonState::Active && age.count() > 5.0) {
        return web::HttpResponse::text(
            503, "main loop stalled for " + std::to_string(age.count()) + " s\n");
      }
      if (std::string why; lifecycle_.state() == DaemonState::Active && !lifecycle_.live(&why)) {
        return web::HttpResponse::text(503, why + "\n");
      }
      return web::HttpResponse::text(200, "ok\n");
    });
    http_->route("/readyz", {"GET"}, [this](const web::HttpRequest&) {
      nlohmann::json j;
      const bool ready = lifecycle_.ready();
      j["ready"] = ready;
      j["state"] = stateName(lifecycle_.state());
      j["stages"] = nlohmann::json::array();
      for (const auto& s : lifecycle_.snapshot()) {
        nlohmann::json e{{"name", s.name}, {"state", stateName(s.state)}, {"ready", s.ready}};
        if (!s.error.empty()) e["error"] = s.error;
        if (!s.status.empty()) e["status"] = s.status;
        j["stages"].push_back(std::move(e));
      }
      return web::HttpResponse::json(ready ? 200 : 503, j.dump() + "\n");
    });
    http_->route("/metrics", {"GET"}, [this](const web::HttpRequest&) {
      web::HttpResponse r;
      r.content_type = std::string(web::MetricsRegistry::kContentType);
      r.body = metrics_.render();
      return r;
    });
    http_->route("/", {"GET"}, [](const web::HttpRequest&) {
      return web::HttpResponse::text(200, std::string("overstepd ") + kVersion +
                                              "\n/healthz  liveness\n/readyz   readiness (JSON)\n"
                                              "/metrics  Prometheus metrics\n");
    });
  }

  void heartbeat() {
    heartbeat_.store(Clock::now().time_since_epoch().count(), std::memory_order_relaxed);
  }

  int loop(int sfd) {
    using namespace std::chrono;
    const auto wd = notifier_.watchdogPeriod();
    if (wd.count() > 0) {
      spdlog::info("systemd: watchdog every {:.0f} ms", wd.count() / 1000.0);
    }
    milliseconds tick{250};
    if (wd.count() > 0) tick = std::min(tick, duration_cast<milliseconds>(wd));
    if (tick.count() < 1) tick = milliseconds(1);
    auto next_wd = Clock::now();
    for (;;) {
      heartbeat();
      if (wd.count() > 0 && Clock::now() >= next_wd) {
        // The watchdog chain: WATCHDOG=1 only while this loop runs *and* every stage's threads
        // are live (the control loop cycling); otherwise systemd's WatchdogSec= expires and it
        // restarts the service.
        std::string why;
        if (lifecycle_.live(&why)) {
          notifier_.watchdog();
          watchdog_->inc();
          if (withholding_) spdlog::warn("systemd: watchdog resumed");
          withholding_ = false;
        } else {
          withheld_->inc();
          if (!withholding_) spdlog::error("systemd: withholding WATCHDOG=1: {}", why);
          withholding_ = true;
        }
        next_wd = Clock::now() + wd;
      }
      pollfd pfd{sfd, POLLIN, 0};
      const int r = ::poll(&pfd, 1, static_cast<int>(tick.count()));
      if (r < 0) {
        if (errno == EINTR) continue;
        spdlog::critical("poll on the signal fd failed: {}", std::strerror(errno));
        return 1;
      }
      if (r == 0) continue;
      signalfd_siginfo si{};
      const ssize_t n = ::read(sfd, &si, sizeof si);
      if (n != static_cast<ssize_t>(sizeof si)) continue;
      if (si.ssi_signo == SIGHUP) {
        reload();
      } else if (si.ssi_signo == SIGTERM || si.ssi_signo == SIGINT) {
        spdlog::info("{} received: stopping", si.ssi_signo == SIGTERM ? "SIGTERM" : "SIGINT");
        return 0;
      }
    }
  }

  void reload() {
    notifier_.reloading();
    spdlog::info("SIGHUP: re-reading {}", file_.string());
    std::optional<Config> next;
    try {
      next = loadConfig(schema_, file_);
    } catch (const ConfigError& e) {
      for (const auto& d : e.diagnostics()) spdlog::error("{}", d.str());
      spdlog::error("configuration reload rejected: keeping the running configuration");
      reload_fail_->inc();
      notifier_.ready(statusLine(true) + " (last reload rejected)");
      return;
    }
    const auto changed = cfg_.changedKeys(*next);
    int applied = 0;
    for (const auto& k : changed) {
      const auto& e = next->entry(k);
      if (!e.reloadable) {
        spdlog::warn("{}: changed to {} but takes effect only after a restart (running: {})", k,
                     valueToYaml(e.value), valueToYaml(cfg_.value(k)));
        continue;
      }
      spdlog::info("{}: {} -> {}", k, valueToYaml(cfg_.value(k)), valueToYaml(e.value));
      ++applied;
    }
    const Config adopted = cfg_.reloadFrom(*next);
    if (auto lvl = parseLogLevel(adopted.getString("log.level"))) setLogLevel(*lvl);
    http_->setLimits(httpLimits(adopted));
    cfg_ = adopted;
    lifecycle_.reload(cfg_, changed);
    reload_ok_->inc();
    spdlog::info("configuration reloaded: {} change{} applied", applied, applied == 1 ? "" : "s");
    notifier_.ready(statusLine(lifecycle_.ready() || lifecycle_.size() == 0));
  }

  Schema schema_;
  fs::path file_;
  Config cfg_;
  SystemdNotifier notifier_;
  RealtimeSettings realtime_;
  web::MetricsRegistry metrics_;
  // Destroyed in reverse: the HTTP server (routes into the dashboard) first, then the stages
  // (they detach from the dashboard's hub), then the dashboard.
  std::unique_ptr<Dashboard> dashboard_;
  StageLinks links_;  // outlives the stages
  Lifecycle lifecycle_;
  std::unique_ptr<web::HttpServer> http_;
  std::atomic<Clock::rep> heartbeat_{0};
  web::Counter* reload_ok_ = nullptr;
  web::Counter* reload_fail_ = nullptr;
  web::Counter* watchdog_ = nullptr;
  web::Counter* withheld_ = nullptr;
  bool withholding_ = false;
};

}  // namespace

int overstepdMain(int argc, char** argv) {
  const MallocSettings heap = configureMalloc();  // before any thread exists (memory.hpp)
  std::optional<fs::path> config_arg;
  bool check_only = false;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "-h" || a == "--help") {
      usage(std::cout);
      return 0;
    } else if (a == "--version") {
      std::cout << "overstepd " << kVersion << "\n";
      return 0;
    } else if (a == "--print-defaults") {
      std::cout << overstepdSchema().renderDefaults(
          "overstepd configuration: every key with its default (overstepd --print-defaults)");
      return 0;
    } else if (a == "--check-config") {
      check_only = true;
    } else if (a == "-c" || a == "--config") {
      if (i + 1 >= argc) {
        std::cerr << "overstepd: " << a << " needs a file name\n";
        usage(std::cerr);
        return 2;
      }
      config_arg = argv[++i];
    } else if (a.rfind("--config=", 0) == 0) {
      config_arg = a.substr(9);
    } else {
      std::cerr << "overstepd: unknown argument '" << a << "'\n";
      usage(std::cerr);
      return 2;
    }
  }
  const fs::path given = config_arg.value_or(fs::path(kDefaultConfig));
  const model::DataLookup found = lookupConfigFile(given);
  if (!found.found() && given.is_relative()) {
    std::cerr << "overstepd: configuration '" << given.string() << "' not found (looked in "
              << found.triedList() << ")\n";
    return 2;
  }
  const fs::path file = found.found() ? found.path : given;  // absolute: loadConfig says why not
  if (check_only) return checkConfigFile(file, std::cout, std::cerr);

  Schema schema = overstepdSchema();
  std::optional<Config> cfg;
  try {
    cfg = loadConfig(schema, file);
  } catch (const ConfigError& e) {
    for (const auto& d : e.diagnostics()) std::cerr << d.str() << "\n";
    std::cerr << "overstepd: invalid configuration, not starting\n";
    return 2;
  }

  // Signals are handled synchronously through a signalfd: block them before any thread exists so
  // that every thread inherits the mask.
  sigset_t set;
  sigemptyset(&set);
  sigaddset(&set, SIGTERM);
  sigaddset(&set, SIGINT);
  sigaddset(&set, SIGHUP);
  if (pthread_sigmask(SIG_BLOCK, &set, nullptr) != 0) {
    std::cerr << "overstepd: cannot block signals\n";
    return 1;
  }
  ::signal(SIGPIPE, SIG_IGN);
  const int sfd = ::signalfd(-1, &set, SFD_CLOEXEC | SFD_NONBLOCK);
  if (sfd < 0) {
    std::cerr << "overstepd: signalfd failed: " << std::strerror(errno) << "\n";
    return 1;
  }

  setupLogging(parseLogFormat(cfg->getString("log.format")).value_or(LogFormat::Auto),
               parseLogLevel(cfg->getString("log.level")).value_or(spdlog::level::info));
  spdlog::debug("malloc: {} arenas, blocks from {} bytes mapped on their own (0: glibc's or the environment's)",
                heap.arena_max, heap.mmap_threshold);
  int rc = 1;
  try {
    Daemon d(std::move(schema), file, std::move(*cfg));
    rc = d.run(sfd);
  } catch (const std::exception& e) {
    spdlog::critical("overstepd: fatal: {}", e.what());
    rc = 1;
  }
  ::close(sfd);
  return rc;
}

}  // namespace overstep::daemon
