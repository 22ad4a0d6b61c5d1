// The dashboard: Foxglove stream, telemetry thread, command routes, static files. See dashboard.hpp.
#include "overstep/daemon/dashboard.hpp"

#include <fcntl.h>
#include <spdlog/sinks/ringbuffer_sink.h>
#include <spdlog/spdlog.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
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
  s.add(Key::string("dashboard.recordings", "")
            .describe("Folder of MCAP recordings the page can replay (GET /api/recordings, /?replay=NAME);\n"
                      "empty: the folder of dashboard.mcap (none when that is empty too)."));
  s.add(Key::integer("dashboard.cloud_points", 3000).range(100, 100000)
            .describe("Points of the decimated depth cloud (/perception/depth), at most."));
  s.add(Key::number("dashboard.cloud_rate", 5.0).range(0.2, 30.0).inUnit("Hz")
            .describe("Rate of the depth cloud and the camera frustum (only while a client subscribes)."));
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
  fs::path recordings;  ///< folder served by /api/recordings (empty: none)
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
  json stepReport(std::uint64_t now, const StepCostSample& st, const WalkTelemetry& w) const;
  web::HttpResponse command(const web::HttpRequest& r, const std::string& what);
  web::HttpResponse listRecordings() const;
  web::HttpResponse recording(const web::HttpRequest& r) const;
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
  if (const auto& r = config.getString("dashboard.recordings"); !r.empty()) {
    const fs::path base = config.file().empty() ? fs::path() : config.file().parent_path();
    d.recordings = fs::path(r).is_absolute() || base.empty() ? fs::path(r) : base / r;
    std::error_code ec;
    if (!fs::is_directory(d.recordings, ec)) {
      throw std::runtime_error("dashboard.recordings: '" + d.recordings.string() + "' is not a folder");
    }
  } else if (const auto& f = config.getString("dashboard.mcap"); !f.empty()) {
    d.recordings = fs::absolute(fs::path(f)).parent_path();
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

namespace {
// The value of `key` in a request target's query (percent-decoded), empty when absent.
std::string queryValue(const std::string& target, std::string_view key) {
  const auto q = target.find('?');
  if (q == std::string::npos) return {};
  std::string_view rest = std::string_view(target).substr(q + 1);
  while (!rest.empty()) {
    const auto amp = rest.find('&');
    const std::string_view kv = rest.substr(0, amp);
    rest = amp == std::string_view::npos ? std::string_view() : rest.substr(amp + 1);
    const auto eq = kv.find('=');
    if (kv.substr(0, eq) != key || eq == std::string_view::npos) continue;
    std::string out;
    const std::string_view v = kv.substr(eq + 1);
    for (std::size_t i = 0; i < v.size(); ++i) {
      if (v[i] == '%' && i + 2 < v.size() && std::isxdigit(static_cast<unsigned char>(v[i + 1])) &&
          std::isxdigit(static_cast<unsigned char>(v[i + 2]))) {
        out.push_back(static_cast<char>(std::stoi(std::string(v.substr(i + 1, 2)), nullptr, 16)));
        i += 2;
      } else {
        out.push_back(v[i] == '+' ? ' ' : v[i]);
      }
    }
    return out;
  }
  return {};
}

constexpr std::uintmax_t kMaxReplayBytes = 256u << 20;
}  // namespace

web::HttpResponse Dashboard::Impl::listRecordings() const {
  json list = json::array();
  std::error_code ec;
  if (!recordings.empty()) {
    for (const auto& e : fs::directory_iterator(recordings, ec)) {
      if (!e.is_regular_file(ec) || e.path().extension() != ".mcap") continue;
      const auto mtime = std::chrono::duration_cast<std::chrono::seconds>(
                             std::chrono::file_clock::to_sys(e.last_write_time(ec)).time_since_epoch())
                             .count();
      list.push_back({{"name", e.path().filename().string()}, {"size", e.file_size(ec)}, {"mtime", mtime},
                      {"recording_now", mcap != nullptr && fs::equivalent(e.path(), mcap->path(), ec)}});
    }
  }
  std::sort(list.begin(), list.end(), [](const json& a, const json& b) { return a["name"] < b["name"]; });
  return web::HttpResponse::json(200, json{{"recordings", std::move(list)}}.dump() + "\n");
}

web::HttpResponse Dashboard::Impl::recording(const web::HttpRequest& r) const {
  auto fail = [](unsigned code, const std::string& msg) {
    return web::HttpResponse::json(code, json{{"ok", false}, {"error", msg}}.dump() + "\n");
  };
  const std::string name = queryValue(r.target, "name");
  if (name.empty()) return fail(400, "expected ?name=FILE.mcap (GET /api/recordings lists them)");
  if (name.find('/') != std::string::npos || name.find('\\') != std::string::npos || name.front() == '.' ||
      fs::path(name).extension() != ".mcap") {
    return fail(400, "'" + name + "' is not the name of an .mcap file in the recordings folder");
  }
  if (recordings.empty()) return fail(404, "no recordings folder (dashboard.recordings)");
  const fs::path file = recordings / name;
  std::error_code ec;
  const auto size = fs::file_size(file, ec);
  if (ec || !fs::is_regular_file(file, ec)) return fail(404, "no recording '" + name + "'");
  if (size > kMaxReplayBytes) {
    return fail(413, "'" + name + "' is " + std::to_string(size >> 20) + " MiB; the page replays up to " +
                         std::to_string(kMaxReplayBytes >> 20) + " MiB (open it in Foxglove instead)");
  }
  std::ifstream in(file, std::ios::binary);
  std::string body(static_cast<std::size_t>(size), '\0');
  if (!in.read(body.data(), static_cast<std::streamsize>(size))) {
    // Being written: the file may have grown or shrunk; take what was read.
    body.resize(static_cast<std::size_t>(std::max<std::streamsize>(0, in.gcount())));
  }
  web::HttpResponse res;
  res.content_type = "application/octet-stream";
  res.body = std::move(body);
  res.headers.emplace_back("Cache-Control", "no-store");
  return res;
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
  // Viewing needs no token: the recordings are read like the stream.
  http.route("/api/recordings", {"GET"}, [this](const web::HttpRequest&) { return impl_->listRecordings(); });
  http.route("/api/recording", {"GET"}, [this](const web::HttpRequest& r) { return impl_->recording(r); });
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

// One executed step with its plan: the leg, kind and foot from the pattern it ran in, the
// evaluation's prediction and time, the leg's planning time.
json Dashboard::Impl::stepReport(std::uint64_t now, const StepCostSample& st, const WalkTelemetry& w) const {
  telemetry::StepCostReport r;
  r.step = st.step;
  r.duration = st.duration;
  r.cost = st.cost;
  r.peak = st.peak;
  r.terms.assign(st.terms.begin(), st.terms.begin() + std::clamp(st.term_count, 0, control::kMaxReportedTerms));
  r.planning_budget = w.planning_budget;
  PlanRecord plan;
  if (hub.plan(st.pattern, plan) && plan.pattern) {
    r.leg = plan.leg;
    r.planning_time = plan.planning_time;
    const auto k = static_cast<std::size_t>(st.step);
    if (k < plan.pattern->steps().size()) {
      const auto& sp = plan.pattern->steps()[k];
      r.kind = planning::toString(sp.kind);
      r.foot = planning::toString(sp.target.foot);
    }
    if (k < plan.evaluations.size()) {
      const auto& e = plan.evaluations[k];
      r.predicted_planned = e.cost_planned;
      r.predicted_run = e.cost_run;
      r.evaluation_attempts = e.attempts;
      r.evaluation_time = e.wall_time;
      r.evaluation_budget = e.budget;
    }
  }
  return telemetry::stepCost(now, r, w.control->termNames());
}

void Dashboard::Impl::run() {
  using Clock = std::chrono::steady_clock;
  const auto period = std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(1.0 / rate));
  const int per_second = std::max(1, static_cast<int>(std::lround(rate)));
  telemetry::RobotView robot;  // model workspace, built on first use for the attached model
  telemetry::TimingView timing;
  Eigen::VectorXd q;
  double q_t = 0.0;
  bool have_q = false;
  std::vector<StepCostSample> steps;
  std::uint64_t snapshot_seen = 0;
  std::shared_ptr<const DepthPreview> depth_seen;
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
        // Steps finished since the last tick (drained always, so the ring never laps).
        steps.clear();
        if (w.posture) w.posture->readSteps(steps);
        for (const auto& st : steps) {
          if (!wanted("/overstep/steps")) break;
          emit("/overstep/steps", now, stepReport(now, st, w));
        }
      }
      // Perception: each new snapshot (at most 5 Hz), the camera and the depth cloud as offered.
      hub.withPerception([&](const PerceptionTelemetry& p) {
        const bool want_depth = wanted("/perception/depth");
        if (p.depth) p.depth->want(want_depth);
        model::WorldSnapshotPtr snap;
        if (tick % static_cast<std::uint64_t>(std::max(1, per_second / 5)) == 0) snap = p.snapshots->latest();
        if (snap && snap->version != snapshot_seen) {
          snapshot_seen = snap->version;
          if (wanted("/perception/obstacles"))
            emit("/perception/obstacles", now, telemetry::obstacles(now, snap->obstacles, &snap->obstacle_info));
          if (wanted("/perception/step_surfaces"))
            emit("/perception/step_surfaces", now, telemetry::surfaces(now, snap->surfaces));
        }
        const auto depth = p.depth ? p.depth->latest() : nullptr;
        if (depth && depth != depth_seen) {
          depth_seen = depth;
          if (wanted("/perception/camera"))
            emit("/perception/camera", now, telemetry::cameraFrustum(now, depth->intrinsics, depth->world_T_camera, 1.0));
          if (wanted("/tf")) emit("/tf", now, telemetry::cameraTransform(now, depth->world_T_camera));
          if (want_depth && !depth->xyz.empty()) emit("/perception/depth", now, telemetry::pointCloud(now, depth->xyz));
        }
      });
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
