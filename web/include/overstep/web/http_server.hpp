#pragma once
// The overstep HTTP server (Boost.Beast), running its own io_context on its own thread.
//
// Routes are exact paths with their allowed methods; a GET route answers HEAD as well. The server
// answers on its own: 400 to a malformed request, 431 to a request header larger than
// limits.header_bytes, 413 to a body larger than limits.body_bytes, 404 to an unknown path, 405 (with
// Allow) to a method the route does not take, 500 when a handler throws. Every response is counted
// in `overstep_http_requests_total{code}` of the registry given to the constructor.
//
// Hostile or broken clients cannot lock the server out (a liveness probe must always get in):
//  - deadlines: a connection may wait limits.idle_timeout for the first byte of a request (new
//    connections and keep-alive alike); from that byte on the whole request must arrive within
//    limits.header_timeout. Connections that miss them are closed (overstep_http_timeouts_total);
//  - capacity is kept for clients that make progress: at limits.max_connections open connections
//    (or limits.max_connections_per_address from one peer address), a new connection takes the
//    slot of the connection that has waited longest — idle since its accept or its last answer,
//    or receiving since its request began — which is closed
//    (overstep_http_connections_evicted_total). A client that has just connected has waited
//    least, so no crowd can push a fresh probe out. Connections being answered are never
//    evicted; only when every candidate is answering is the new one closed at accept
//    (overstep_http_connections_rejected_total).
//
// Handlers run on the server thread: keep them short (render a snapshot, never wait on a stage).
// A WebSocket upgrade request is handed to the UpgradeHandler, if one is set (upgrade.hpp).
#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <stdexcept>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace overstep::web {

class MetricsRegistry;
class UpgradeHandler;

struct HttpLimits {
  std::size_t header_bytes = 16 * 1024;  ///< request line + header fields
  std::size_t body_bytes = 64 * 1024;
  std::chrono::milliseconds idle_timeout{5000};   ///< wait for a request's first byte
  std::chrono::milliseconds header_timeout{2000}; ///< first byte -> complete request (0: idle_timeout)
  std::size_t max_connections = 64;
  std::size_t max_connections_per_address = 32;  ///< 0: max_connections
};

struct HttpOptions {
  std::string address = "127.0.0.1";  ///< numeric IPv4 or IPv6 address
  std::uint16_t port = 8080;          ///< 0 picks a free port (see HttpServer::port())
  HttpLimits limits;
};

struct HttpRequest {
  std::string method;  ///< "GET", "POST", ...
  std::string target;  ///< as sent: "/metrics?x=1"
  std::string path;    ///< target without the query: "/metrics"
  std::string query;   ///< after '?', undecoded
  std::vector<std::pair<std::string, std::string>> headers;
  std::string body;
  /// Value of the first header with that name (case-insensitive), empty when absent.
  std::string_view header(std::string_view name) const;
};

struct HttpResponse {
  unsigned status = 200;
  std::string content_type = "text/plain; charset=utf-8";
  std::string body;
  std::vector<std::pair<std::string, std::string>> headers;  ///< extra header fields

  static HttpResponse text(unsigned status, std::string body);
  static HttpResponse json(unsigned status, std::string body);
};

using HttpHandler = std::function<HttpResponse(const HttpRequest&)>;

/// Parses one HTTP/1.x request from `bytes` with the parser and limits a connection uses.
/// Returns 0 and fills `out` for a complete request; 1 when more bytes are needed; otherwise
/// the status the server answers (400 malformed, 413 body too large, 431 header too large).
/// `consumed` (optional) receives the bytes used. For fuzzing and tests.
unsigned parseRequest(std::string_view bytes, const HttpLimits& limits, HttpRequest& out,
                      std::size_t* consumed = nullptr);

/// Start-up failures: bad address, port in use, permission denied.
class HttpError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

class HttpServer {
 public:
  /// metrics may be null (no figures are recorded then); it must outlive the server.
  explicit HttpServer(HttpOptions options, MetricsRegistry* metrics = nullptr);
  ~HttpServer();  ///< stops the server
  HttpServer(const HttpServer&) = delete;
  HttpServer& operator=(const HttpServer&) = delete;

  /// Adds or replaces a route. Allowed before start() only; methods are upper-case ("GET").
  void route(std::string path, std::vector<std::string> methods, HttpHandler handler);

  /// Binds, listens and starts the server thread. Throws HttpError with a message naming the
  /// address, the port and the reason ("address already in use"). Call once.
  void start();
  /// Closes the listener and every connection and joins the thread (bounded: about a second at most).
  void stop();
  bool running() const;

  /// Bound port (the chosen one when options.port was 0). Valid after start().
  std::uint16_t port() const;
  const std::string& address() const;

  /// Limits may change while running (configuration reload); they apply from the next request.
  void setLimits(const HttpLimits& limits);
  HttpLimits limits() const;

  /// Requests with `Upgrade: websocket` go to `handler` (which must outlive the server; it is
  /// told to close its connections by stop()). Before start() only; null: answered as plain HTTP.
  void setUpgradeHandler(UpgradeHandler* handler);

  /// Where the server reports problems that are not a response (accept errors): a log sink.
  void setErrorSink(std::function<void(std::string_view)> sink);

  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

}  // namespace overstep::web
