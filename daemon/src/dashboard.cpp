// The dashboard: Foxglove stream, telemetry thread, command routes, static files. See dashboard.hpp.
#include "overstep/daemon/dashboard.hpp"

#include <fcntl.h>
#include <spdlog/sinks/ringbuffer_sink.h>
#include <spdlog/spdlog.h>
#include <sys/stat.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <condition_variable>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>
#include <thread>

#include "overstep/daemon/config.hpp"
#include "overstep/daemon/stage.hpp"
#include "overstep/daemon/telemetry.hpp"
#include "overstep/daemon/telemetry_encode.hpp"
#include "overstep/model/collision_model.hpp"
#include "overstep/model/data_path.hpp"
#include "overstep/model/kinematics.hpp"
#include "overstep/model/robot.hpp"
#include "overstep/sim/scene.hpp"
#include "overstep/runtime/pattern_handover.hpp"
#include "overstep/planning/walking_pattern.hpp"
#include "overstep/version.hpp"
#include "overstep/web/foxglove_server.hpp"
#include "overstep/web/http_server.hpp"
#include "overstep/web/mcap_writer.hpp"
#include "overstep/web/metrics.hpp"

namespace overstep::daemon {

namespace fs = std::filesystem;
using json = nlohmann::json;

void addDashboardSchema(Schema& s) {
  s.section("dashboard",
            "The browser dashboard at / and its live stream: the Foxglove WebSocket protocol on the\n"
            "HTTP port (Foxglove and Lichtblick can connect too), optionally recorded to MCAP.");
  s.add(Key::boolean("dashboard.enabled", true).describe("Serve the page, the stream and the commands."));
  s.add(Key::number("dashboard.rate", 30.0).range(1.0, 100.0).inUnit("Hz")
            .describe("Rate of the robot's posed collision model, the costs and the balance channels."));
  s.add(Key::string("dashboard.assets", "")
            .describe("Folder of the built page (web/dist: `npm run build` in web/); empty: `web` of the\n"
                      "data directories (OVERSTEP_DATA_DIR, <prefix>/share/overstep)."));
  s.add(Key::string("dashboard.token", "")
            .describe("Token the page must send with a command (e-stop, reset, walk, goal); empty: read\n"
                      "from token_file, which is created (mode 0600) at the first start."));
  s.add(Key::string("dashboard.token_file", "")
            .describe("File of the command token; empty: $STATE_DIRECTORY/dashboard-token under systemd,\n"
                      "else $XDG_STATE_HOME (or ~/.local/state)/overstep/dashboard-token."));
  s.add(Key::strings("dashboard.allowed_origins", {})
            .describe("Origins of pages on other sites that may connect and command (\"https://host\");\n"
                      "the page served by overstepd itself is always allowed."));
  s.add(Key::integer("dashboard.max_clients", 32).range(1, 1024).describe("WebSocket clients at once."));
  s.add(Key::integer("dashboard.queue_bytes", 1 << 20).range(65536, 1 << 30).inUnit("bytes")
            .describe("Message data queued per client; a slower client loses the oldest messages."));
  s.add(Key::string("dashboard.mcap", "")
            .describe("Record every channel to this MCAP file while overstepd runs; empty: no recording."));
}

namespace {

const std::map<std::string, std::string, std::less<>>& contentTypes() {
  static const std::map<std::string, std::string, std::less<>> m = {
      {".html", "text/html; charset=utf-8"}, {".js", "text/javascript; charset=utf-8"},
      {".mjs", "text/javascript; charset=utf-8"}, {".css", "text/css; charset=utf-8"},
      {".json", "application/json"}, {".map", "application/json"},
      {".svg", "image/svg+xml"}, {".png", "image/png"}, {".ico", "image/x-icon"},
      {".txt", "text/plain; charset=utf-8"}, {".woff2", "font/woff2"}};
  return m;
}

// The built page: dashboard.assets, or `web` of the data directories (model/data_path.hpp: the
// build tree's share/overstep/web links web/dist; installed: <prefix>/share/overstep/web).
fs::path findAssets(const Config& c) {
  const std::string& given = c.getString("dashboard.assets");
  const fs::path base = c.file().empty() ? fs::path() : c.file().parent_path();
  const model::DataLookup l = model::lookupData(given.empty() ? fs::path("web") : fs::path(given), base);
  std::error_code ec;
  if (l.found() && fs::is_regular_file(l.path / "index.html", ec)) return l.path;
  if (!given.empty()) {
    throw std::runtime_error("dashboard.assets: '" + given + "' has no index.html (looked in " + l.triedList() +
                             "; run `npm ci && npm run build` in web/)");
  }
  return {};
}

std::string randomToken() {
  unsigned char b[24];
  std::ifstream in("/dev/urandom", std::ios::binary);
  if (!in.read(reinterpret_cast<char*>(b), sizeof b)) throw std::runtime_error("dashboard: cannot read /dev/urandom");
  static const char* hex = "0123456789abcdef";
  std::string s;
  for (unsigned char x : b) {
    s.push_back(hex[x >> 4]);
    s.push_back(hex[x & 15]);
  }
  return s;
}

fs::path tokenFile(const Config& c) {
  if (const auto& f = c.getString("dashboard.token_file"); !f.empty()) return f;
  if (const char* sd = std::getenv("STATE_DIRECTORY"); sd && *sd) {
    std::string first(sd);
    if (auto colon = first.find(':'); colon != std::string::npos) first.resize(colon);
    return fs::path(first) / "dashboard-token";
  }
  if (const char* x = std::getenv("XDG_STATE_HOME"); x && *x) return fs::path(x) / "overstep" / "dashboard-token";
  if (const char* h = std::getenv("HOME"); h && *h) return fs::path(h) / ".local" / "state" / "overstep" / "dashboard-token";
  return fs::path("/var/lib/overstep/dashboard-token");
}

// Reads the token file, or creates it (0600, exclusive) with a new random token.
std::string loadOrCreateToken(const fs::path& file) {
  std::error_code ec;
  fs::create_directories(file.parent_path(), ec);
  const std::string fresh = randomToken();
  const int fd = ::open(file.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0600);
  if (fd >= 0) {
    const std::string line = fresh + "\n";
    const bool ok = ::write(fd, line.data(), line.size()) == static_cast<ssize_t>(line.size());
    ::close(fd);
    if (!ok) throw std::runtime_error("dashboard.token_file: cannot write " + file.string());
    spdlog::info("dashboard: created the command token in {} (mode 0600)", file.string());
    return fresh;
  }
  if (errno != EEXIST) {
    throw std::runtime_error("dashboard.token_file: cannot create " + file.string() + ": " + std::strerror(errno));
  }
  struct stat st {};
  if (::stat(file.c_str(), &st) == 0 && (st.st_mode & 077) != 0) {
    spdlog::warn("dashboard: {} is readable by other users (mode {:o}); chmod 600 it", file.string(),
                 st.st_mode & 0777);
  }
  std::ifstream in(file);
  std::string tok;
  std::getline(in, tok);
  while (!tok.empty() && std::isspace(static_cast<unsigned char>(tok.back()))) tok.pop_back();
  if (tok.size() < 16) throw std::runtime_error("dashboard.token_file: " + file.string() + " holds no token (16 characters at least)");
  return tok;
}

bool equalConstantTime(std::string_view a, std::string_view b) {
  unsigned char d = a.size() == b.size() ? 0 : 1;
  for (std::size_t i = 0; i < a.size(); ++i) d |= static_cast<unsigned char>(a[i] ^ b[i % (b.empty() ? 1 : b.size())]);
  return d == 0 && !b.empty();
}

std::uint64_t unixNs() {
  return static_cast<std::uint64_t>(
      std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::system_clock::now().time_since_epoch()).count());
}

}  // namespace

struct Dashboard::Impl {
  const Config& cfg;
  web::MetricsRegistry& metrics;
  const Lifecycle& lifecycle;
  bool enabled = true;
  double rate = 30.0;
  std::string token;
  std::vector<std::string> allowed_origins;
  std::map<std::string, std::pair<std::string, std::string>> assets;  // path -> (type, body)
  TelemetryHub hub;
  std::unique_ptr<web::FoxgloveServer> fox;
  std::unique_ptr<web::McapWriter> mcap;
  std::shared_ptr<spdlog::sinks::ringbuffer_sink_mt> warnings;

  struct Channel {
    std::uint32_t fox_id = 0;
    std::uint16_t mcap_id = 0;
  };
  std::map<std::string, Channel, std::less<>> channels;

  std::thread thread;
  std::mutex mu;
  std::condition_variable cv;
  bool stop = false;
  web::Counter* commands_ok = nullptr;
  web::Counter* commands_denied = nullptr;

  Impl(const Config& c, web::MetricsRegistry& m, const Lifecycle& l) : cfg(c), metrics(m), lifecycle(l) {}

  void addChannel(const std::string& topic, const std::string& schema_name, const std::string& schema) {
    Channel ch;
    ch.fox_id = fox->advertise({topic, "json", schema_name, schema, "jsonschema"});
    if (mcap) ch.mcap_id = mcap->addChannel(topic, "json", schema_name, "jsonschema", schema);
    channels[topic] = ch;
  }
  bool wanted(std::string_view topic) const {
    auto it = channels.find(topic);
    return it != channels.end() && (mcap || fox->subscribed(it->second.fox_id));
  }
  void emit(std::string_view topic, std::uint64_t t, const json& j) {
    auto it = channels.find(topic);
    if (it == channels.end()) return;
    const std::string s = j.dump(-1, ' ', false, json::error_handler_t::replace);
    fox->publish(it->second.fox_id, t, s);
    if (mcap) {
      try {
        mcap->write(it->second.mcap_id, t, s);
      } catch (const std::exception& e) {
        spdlog::error("dashboard: MCAP recording stopped: {}", e.what());
        mcap.reset();
      }
    }
  }

  void run();
  web::HttpResponse command(const web::HttpRequest& r, const std::string& what);
};

Dashboard::Dashboard(const Config& config, web::MetricsRegistry& metrics, const Lifecycle& lifecycle)
    : impl_(std::make_unique<Impl>(config, metrics, lifecycle)) {
  auto& d = *impl_;
  d.enabled = config.getBool("dashboard.enabled");
  if (!d.enabled) return;
  d.rate = config.getDouble("dashboard.rate");
  d.allowed_origins = config.getStrings("dashboard.allowed_origins");
  d.token = config.getString("dashboard.token");
  if (d.token.empty()) {
    d.token = loadOrCreateToken(tokenFile(config));
  } else if (d.token.size() < 16) {
    throw std::runtime_error("dashboard.token: 16 characters at least");
  }
  const fs::path dir = findAssets(config);
  if (dir.empty()) {
    spdlog::warn("dashboard: no built page found (run `npm ci && npm run build` in web/); / lists the endpoints");
  } else {
    std::size_t total = 0;
    for (const auto& e : fs::recursive_directory_iterator(dir)) {
      if (!e.is_regular_file()) continue;
      const auto rel = fs::relative(e.path(), dir).generic_string();
      auto ct = contentTypes().find(e.path().extension().string());
      std::ifstream in(e.path(), std::ios::binary);
      std::ostringstream ss;
      ss << in.rdbuf();
      total += ss.str().size();
      if (total > (64u << 20)) throw std::runtime_error("dashboard.assets: " + dir.string() + " holds more than 64 MiB");
      d.assets["/" + rel] = {ct == contentTypes().end() ? "application/octet-stream" : ct->second, ss.str()};
    }
    spdlog::info("dashboard: page from {} ({} files, {} kB)", dir.string(), d.assets.size(), total / 1024);
  }
  web::FoxgloveOptions fo;
  fo.name = std::string("overstepd ") + kVersion;
  fo.allowed_origins = d.allowed_origins;
  fo.max_clients = static_cast<std::size_t>(config.getInt("dashboard.max_clients"));
  fo.queue_bytes = static_cast<std::size_t>(config.getInt("dashboard.queue_bytes"));
  d.fox = std::make_unique<web::FoxgloveServer>(fo, &metrics);
  if (const auto& f = config.getString("dashboard.mcap"); !f.empty()) {
    d.mcap = std::make_unique<web::McapWriter>(f, std::string("overstepd ") + kVersion);  // throws naming the file
    spdlog::info("dashboard: recording every channel to {}", f);
  }
  for (const auto& c : telemetry::channelList()) d.addChannel(c.topic, c.schema_name, c.schema);
  d.warnings = std::make_shared<spdlog::sinks::ringbuffer_sink_mt>(20);
  d.warnings->set_level(spdlog::level::warn);
  d.warnings->set_pattern("%H:%M:%S %l %v");
  spdlog::default_logger()->sinks().push_back(d.warnings);
  d.commands_ok = &metrics.counter("overstep_dashboard_commands_total", "Dashboard commands, by result",
                                   {{"result", "accepted"}});
  d.commands_denied = &metrics.counter("overstep_dashboard_commands_total", "Dashboard commands, by result",
                                       {{"result", "denied"}});
}

Dashboard::~Dashboard() {
  stop();
  if (impl_->warnings) {
    auto& sinks = spdlog::default_logger()->sinks();
    sinks.erase(std::remove(sinks.begin(), sinks.end(), impl_->warnings), sinks.end());
  }
  if (impl_->mcap) impl_->mcap->close();
}

bool Dashboard::enabled() const { return impl_->enabled; }
TelemetryHub& Dashboard::hub() { return impl_->hub; }

web::HttpResponse Dashboard::Impl::command(const web::HttpRequest& r, const std::string& what) {
  auto deny = [&](unsigned code, const std::string& msg) {
    commands_denied->inc();
    return web::HttpResponse::json(code, json{{"ok", false}, {"error", msg}}.dump() + "\n");
  };
  if (!web::originAllowed(r.header("Origin"), r.header("Host"), allowed_origins)) {
    return deny(403, "origin not allowed");
  }
  std::string_view auth = r.header("Authorization");
  constexpr std::string_view bearer = "Bearer ";
  if (auth.substr(0, bearer.size()) != bearer || !equalConstantTime(auth.substr(bearer.size()), token)) {
    return deny(401, "a valid token is needed (Authorization: Bearer TOKEN)");
  }
  json body = json::object();
  if (!r.body.empty()) {
    body = json::parse(r.body, nullptr, false);
    if (body.is_discarded() || !body.is_object()) return deny(400, "the body must be a JSON object");
  }
  json out{{"ok", true}};
  std::string err;
  if (what == "auth") {
    // Only checks the token.
  } else if (!hub.withWalk([&](const WalkTelemetry& w) {
               if (what == "estop") {
                 w.estop();
                 spdlog::warn("dashboard: E-STOP from {}", r.header("Origin").empty() ? "a client" : r.header("Origin"));
               } else if (what == "reset") {
                 const int res = w.reset_estop();
                 out["result"] = control::toString(static_cast<control::EStopResetResult>(res));
               } else if (what == "walk") {
                 if (!body.contains("walking") || !body["walking"].is_boolean()) {
                   err = "expected {\"walking\": true|false}";
                   return;
                 }
                 w.set_walking(body["walking"].get<bool>());
               } else if (what == "goal") {
                 auto num = [&](const char* k, double def) -> std::optional<double> {
                   if (!body.contains(k)) return def;
                   if (!body[k].is_number()) return std::nullopt;
                   const double v = body[k].get<double>();
                   return std::isfinite(v) && std::abs(v) < 1e4 ? std::optional<double>(v) : std::nullopt;
                 };
                 const auto x = num("x", NAN), y = num("y", NAN), yaw = num("yaw", 0.0);
                 if (!x || !y || !yaw || !std::isfinite(*x) || !std::isfinite(*y)) {
                   err = "expected {\"x\": m, \"y\": m, \"yaw\": rad (optional)} with finite numbers";
                   return;
                 }
                 w.set_goal(*x, *y, *yaw);
                 spdlog::info("dashboard: new goal ({:.2f}, {:.2f}, {:.2f})", *x, *y, *yaw);
               }
             })) {
    return deny(409, "the walking stage is not running");
  }
  if (!err.empty()) return deny(400, err);
  commands_ok->inc();
  return web::HttpResponse::json(200, out.dump() + "\n");
}

void Dashboard::install(web::HttpServer& http) {
  auto& d = *impl_;
  if (!d.enabled) return;
  http.setUpgradeHandler(d.fox.get());
  for (const auto& [path, asset] : d.assets) {
    if (path == "/index.html") continue;
    http.route(path, {"GET"}, [&a = asset](const web::HttpRequest&) {
      web::HttpResponse r;
      r.content_type = a.first;
      r.body = a.second;
      return r;
    });
  }
  if (auto it = d.assets.find("/index.html"); it != d.assets.end()) {
    const auto& a = it->second;
    http.route("/", {"GET"}, [&a](const web::HttpRequest&) {
      web::HttpResponse r;
      r.content_type = a.first;
      r.body = a.second;
      r.headers.emplace_back("Content-Security-Policy",
                             "default-src 'self'; connect-src 'self' ws: wss:; style-src 'self' 'unsafe-inline'");
      r.headers.emplace_back("X-Frame-Options", "DENY");
      return r;
    });
    http.route("/index.html", {"GET"}, [&a](const web::HttpRequest&) {
      web::HttpResponse r;
      r.content_type = a.first;
      r.body = a.second;
      return r;
    });
  }
  for (const char* what : {"estop", "reset", "walk", "goal", "auth"}) {
    http.route(std::string("/api/") + what, {"POST"},
               [this, w = std::string(what)](const web::HttpRequest& r) { return impl_->command(r, w); });
  }
}

void Dashboard::start() {
  auto& d = *impl_;
  if (!d.enabled || d.thread.joinable()) return;
  d.stop = false;
  d.thread = std::thread([&d] { d.run(); });
}

void Dashboard::stop() {
  auto& d = *impl_;
  {
    std::lock_guard lk(d.mu);
    d.stop = true;
  }
  d.cv.notify_all();
  if (d.thread.joinable()) d.thread.join();
}

// ---- the telemetry thread ------------------------------------------------------------------------

void Dashboard::Impl::run() {
  using Clock = std::chrono::steady_clock;
  const auto period = std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(1.0 / rate));
  const int per_second = std::max(1, static_cast<int>(std::lround(rate)));
  telemetry::RobotView robot;  // model workspace, built on first use for the attached model
  telemetry::TimingView timing;
  Eigen::VectorXd q;
  double q_t = 0.0;
  bool have_q = false;
  std::uint64_t tick = 0;
  auto next = Clock::now();
  for (;;) {
    {
      std::unique_lock lk(mu);
      if (cv.wait_until(lk, next, [this] { return stop; })) break;
    }
    next += period;
    if (Clock::now() > next + period * 5) next = Clock::now() + period;  // fell behind: skip, never burst
    const std::uint64_t now = unixNs();
    const TelemetryHub::View v = hub.view();
    try {
      if (v.attached) {
        const auto& w = v.walk;
        if (w.posture && w.posture->read(q, q_t)) have_q = true;
        if (have_q && (wanted("/robot/collision_model") || wanted("/tf"))) {
          robot.pose(*w.model, q);
          if (wanted("/robot/collision_model")) emit("/robot/collision_model", now, robot.sceneUpdate(now));
          if (wanted("/tf")) emit("/tf", now, robot.baseTransform(now));
        }
        const control::ControlStageStats s = w.control->stats();
        if (wanted("/overstep/costs")) emit("/overstep/costs", now, telemetry::costs(now, s, w.control->termNames()));
        if (wanted("/robot/balance") && v.pattern) {
          emit("/robot/balance", now, telemetry::balance(now, *v.pattern, w.handover->patternTime()));
        }
        if (tick % static_cast<std::uint64_t>(std::max(1, per_second / 10)) == 0 && wanted("/overstep/timing")) {
          emit("/overstep/timing", now, timing.sample(now, s, w.control->loopStats(), v.planning_time, w.planning_budget));
        }
        if (tick % static_cast<std::uint64_t>(std::max(1, per_second / 2)) == 0 && wanted("/plan/footsteps") && v.pattern) {
          emit("/plan/footsteps", now, telemetry::footsteps(now, *v.pattern, w.handover->patternTime(), *w.walking_config, v.pattern_leg));
        }
        if (tick % static_cast<std::uint64_t>(per_second) == 0) {
          if (wanted("/scene/obstacles")) emit("/scene/obstacles", now, telemetry::obstacles(now, *w.scene));
          if (wanted("/scene/step_surfaces")) emit("/scene/step_surfaces", now, telemetry::surfaces(now, *w.scene));
        }
      }
      if (tick % static_cast<std::uint64_t>(std::max(1, per_second / 2)) == 0 && wanted("/overstep/status")) {
        json st = telemetry::status(now, lifecycle, v.attached ? &v.walk : nullptr);
        st["warnings"] = warnings->last_formatted(10);
        emit("/overstep/status", now, st);
      }
    } catch (const std::exception& e) {
      spdlog::error("dashboard: telemetry: {}", e.what());
    }
    ++tick;
  }
}

}  // namespace overstep::daemon
