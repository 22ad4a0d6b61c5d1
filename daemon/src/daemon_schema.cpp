#include "overstep/daemon/daemon_schema.hpp"

#include <boost/asio/ip/address.hpp>

#include "overstep/daemon/stages.hpp"
#include "overstep/daemon/dashboard.hpp"
#include "overstep/web/http_server.hpp"

namespace overstep::daemon {

void addLogSchema(Schema& s) {
  s.section("log", "Logging to stderr (the systemd journal when run as a service).");
  s.add(Key::choice("log.level", "info", {"trace", "debug", "info", "warn", "error", "critical", "off"})
            .describe("Least severe level that is written.")
            .reloadable());
  s.add(Key::choice("log.format", "auto", {"auto", "text", "journal"})
            .describe("text: timestamped lines, coloured on a terminal; journal: <N> priority\n"
                      "prefixes without timestamps; auto: journal when stderr is the journal."));
}

static std::optional<std::string> checkAddress(const Value& v) {
  boost::system::error_code ec;
  boost::asio::ip::make_address(std::get<std::string>(v), ec);
  if (ec) return "'" + std::get<std::string>(v) + "' is not a numeric IPv4 or IPv6 address";
  return std::nullopt;
}

void addHttpSchema(Schema& s) {
  s.section("http", "HTTP server: /healthz, /readyz, /metrics (and the dashboard).");
  s.add(Key::string("http.address", "127.0.0.1")
            .describe("Listen address. 127.0.0.1 keeps the server local; 0.0.0.0 or :: exposes it.")
            .check(checkAddress));
  s.add(Key::integer("http.port", 8080).range(1, 65535).describe("TCP port."));
  s.section("http.limits", "Protection against misbehaving clients.");
  s.add(Key::integer("http.limits.header_bytes", 16384)
            .range(1024, 1 << 20)
            .inUnit("bytes")
            .describe("Largest request line + header accepted; larger requests get 431.")
            .reloadable());
  s.add(Key::integer("http.limits.body_bytes", 65536)
            .range(0, 16 << 20)
            .inUnit("bytes")
            .describe("Largest request body accepted; larger bodies get 413.")
            .reloadable());
  s.add(Key::number("http.limits.idle_timeout", 5.0)
            .range(0.05, 3600.0)
            .inUnit("s")
            .describe("A connection may wait this long for the first byte of a request\n"
                      "(new connections and keep-alive alike); otherwise it is closed.")
            .reloadable());
  s.add(Key::number("http.limits.header_timeout", 2.0)
            .range(0.05, 3600.0)
            .inUnit("s")
            .describe("From a request's first byte, the whole request must arrive within this\n"
                      "time; slower clients are closed.")
            .reloadable());
  s.add(Key::integer("http.limits.max_connections", 64)
            .range(1, 10000)
            .describe("Open connections at most. At the limit a new connection takes the slot of\n"
                      "the longest-waiting idle or slow one; it is refused only when every\n"
                      "connection is being answered.")
            .reloadable());
  s.add(Key::integer("http.limits.max_connections_per_address", 32)
            .range(0, 10000)
            .describe("Open connections at most from one peer address (0: max_connections);\n"
                      "beyond it that address's own longest-waiting connection yields.")
            .reloadable());
}

void addRealtimeSchema(Schema& s) {
  s.section("realtime", "Real-time settings, applied when the system permits them (warning if not).");
  s.add(Key::boolean("realtime.mlockall", true)
            .describe("Lock all process memory (mlockall) so the control loop never page-faults."));
  s.add(Key::integer("realtime.control_priority", 80)
            .range(1, 99)
            .describe("SCHED_FIFO priority of the control thread."));
  s.add(Key::integer("realtime.control_cpu", -1)
            .range(-1, 1023)
            .describe("CPU the control thread is pinned to; -1 leaves it to the scheduler."));
}

void addSystemdSchema(Schema& s) {
  s.section("systemd", "Service manager integration (active only when started by systemd).");
  s.add(Key::boolean("systemd.notify", true)
            .describe("Send READY=1, RELOADING=1, STOPPING=1 and STATUS= (Type=notify)."));
  s.add(Key::boolean("systemd.watchdog", true)
            .describe("Send WATCHDOG=1 at half of the unit's WatchdogSec= while the main loop runs."));
}

Schema overstepdSchema() {
  Schema s;
  addLogSchema(s);
  addHttpSchema(s);
  addRealtimeSchema(s);
  addSystemdSchema(s);
  addDashboardSchema(s);
  for (const auto& f : builtinStages()) {
    if (f.add_schema) f.add_schema(s);
  }
  return s;
}

web::HttpLimits httpLimits(const Config& c) {
  web::HttpLimits l;
  l.header_bytes = static_cast<std::size_t>(c.getInt("http.limits.header_bytes"));
  l.body_bytes = static_cast<std::size_t>(c.getInt("http.limits.body_bytes"));
  l.idle_timeout = std::chrono::milliseconds(
      static_cast<std::int64_t>(c.getDouble("http.limits.idle_timeout") * 1000.0 + 0.5));
  l.max_connections = static_cast<std::size_t>(c.getInt("http.limits.max_connections"));
  l.max_connections_per_address = static_cast<std::size_t>(c.getInt("http.limits.max_connections_per_address"));
  l.header_timeout = std::chrono::milliseconds(
      static_cast<std::int64_t>(c.getDouble("http.limits.header_timeout") * 1000.0 + 0.5));
  return l;
}

web::HttpOptions httpOptions(const Config& c) {
  web::HttpOptions o;
  o.address = c.getString("http.address");
  o.port = static_cast<std::uint16_t>(c.getInt("http.port"));
  o.limits = httpLimits(c);
  return o;
}

RealtimeSettings realtimeSettings(const Config& c) {
  RealtimeSettings r;
  r.mlockall = c.getBool("realtime.mlockall");
  r.control_priority = static_cast<int>(c.getInt("realtime.control_priority"));
  r.control_cpu = static_cast<int>(c.getInt("realtime.control_cpu"));
  return r;
}

}  // namespace overstep::daemon
