#include "overstep/web/http_server.hpp"

#include <algorithm>
#include <atomic>
#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/post.hpp>
#include <boost/asio/steady_timer.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/websocket/rfc6455.hpp>
#include <cctype>
#include <future>
#include <map>
#include <mutex>
#include <optional>
#include <thread>
#include <unordered_set>

#include "overstep/web/metrics.hpp"
#include "overstep/web/upgrade.hpp"

namespace overstep::web {

namespace asio = boost::asio;
namespace beast = boost::beast;
namespace http = boost::beast::http;
using tcp = asio::ip::tcp;
using boost::system::error_code;

// ---- request / response helpers ------------------------------------------------------------------

static bool iequals(std::string_view a, std::string_view b) {
  if (a.size() != b.size()) return false;
  for (std::size_t i = 0; i < a.size(); ++i) {
    if (std::tolower(static_cast<unsigned char>(a[i])) !=
        std::tolower(static_cast<unsigned char>(b[i]))) {
      return false;
    }
  }
  return true;
}

std::string_view HttpRequest::header(std::string_view name) const {
  for (const auto& [k, v] : headers) {
    if (iequals(k, name)) return v;
  }
  return {};
}

HttpResponse HttpResponse::text(unsigned status, std::string body) {
  HttpResponse r;
  r.status = status;
  r.body = std::move(body);
  return r;
}

HttpResponse HttpResponse::json(unsigned status, std::string body) {
  HttpResponse r;
  r.status = status;
  r.content_type = "application/json";
  r.body = std::move(body);
  return r;
}

// ---- request parsing (shared by the connections and parseRequest) -----------------------------

namespace {
using RequestParser = http::request_parser<http::string_body>;

void configureParser(RequestParser& p, std::size_t header_bytes, std::size_t body_bytes) {
  p.header_limit(static_cast<std::uint32_t>(std::min<std::size_t>(header_bytes, UINT32_MAX)));
  p.body_limit(body_bytes);
}

/// The answer to a request that could not be parsed (0: not a protocol error of the request).
unsigned parseErrorStatus(error_code ec) {
  if (ec == http::error::header_limit) return 431;
  if (ec == http::error::body_limit) return 413;
  if (ec && ec.category() == http::make_error_code(http::error::bad_method).category() &&
      ec != http::error::end_of_stream && ec != http::error::partial_message && ec != http::error::need_more)
    return 400;
  return 0;
}

HttpRequest toRequest(http::request<http::string_body>& req) {
  HttpRequest r;
  r.method = std::string(req.method_string());
  r.target = std::string(req.target());
  const auto q = r.target.find('?');
  r.path = r.target.substr(0, q);
  if (q != std::string::npos) r.query = r.target.substr(q + 1);
  for (const auto& f : req) r.headers.emplace_back(std::string(f.name_string()), std::string(f.value()));
  r.body = std::move(req.body());
  return r;
}
}  // namespace

unsigned parseRequest(std::string_view bytes, const HttpLimits& limits, HttpRequest& out, std::size_t* consumed) {
  RequestParser p;
  configureParser(p, limits.header_bytes, limits.body_bytes);
  p.eager(true);
  error_code ec;
  std::size_t used = 0;
  while (!p.is_done()) {
    // Every byte given and the request not complete, or the parser took none of them (an
    // incomplete start line or header block is only taken whole): wait for more. Looping on here
    // would spin for ever on a partial request (found by fuzz_http: a partial pipelined request,
    // a chunk announced longer than the bytes that follow).
    if (used >= bytes.size()) {
      if (consumed) *consumed = used;
      return 1;
    }
    const std::size_t n = p.put(asio::buffer(bytes.data() + used, bytes.size() - used), ec);
    used += n;
    if (ec == http::error::need_more) ec = {};
    if (ec) {
      if (consumed) *consumed = used;
      const unsigned status = parseErrorStatus(ec);
      return status != 0 ? status : 400;
    }
    if (n == 0) {
      if (consumed) *consumed = used;
      return 1;
    }
  }
  if (consumed) *consumed = used;
  out = toRequest(p.get());
  return 0;
}

// ---- server internals ----------------------------------------------------------------------------

namespace {
struct Route {
  std::vector<std::string> methods;
  HttpHandler handler;
};

class Session;
}  // namespace

struct HttpServer::Impl {
  HttpOptions options;
  MetricsRegistry* metrics = nullptr;
  std::map<std::string, Route, std::less<>> routes;
  std::function<void(std::string_view)> error_sink;
  UpgradeHandler* upgrade = nullptr;  // WebSocket upgrades (the dashboard stream), may be null

  // Limits are read by the server thread at every request and written by reload.
  std::atomic<std::size_t> header_bytes{0}, body_bytes{0}, max_connections{0}, max_per_address{0};
  std::atomic<std::int64_t> idle_ms{0}, header_ms{0};

  // Touched on the server thread only. Declared before the io_context so that handlers (which own
  // sessions) are destroyed while the set still exists.
  std::unordered_set<Session*> sessions;             ///< open and counted (evicted ones leave at once)
  std::map<asio::ip::address, std::size_t> per_address;  ///< open connections by peer address
  std::map<unsigned, Counter*> status_counters;
  Gauge* open_gauge = nullptr;
  Counter* accepted = nullptr;
  Counter* rejected = nullptr;
  Counter* timeouts = nullptr;
  Counter* evicted = nullptr;

  asio::io_context ioc{1};
  std::optional<tcp::acceptor> acceptor;
  std::optional<asio::steady_timer> accept_retry;
  std::thread thread;
  std::promise<void> finished;
  std::atomic<bool> is_running{false};
  std::uint16_t bound_port = 0;

  void report(std::string_view msg) {
    if (error_sink) error_sink(msg);
  }

  void countStatus(unsigned code) {
    if (!metrics) return;
    auto it = status_counters.find(code);
    if (it == status_counters.end()) {
      Counter& c = metrics->counter("overstep_http_requests_total",
                                    "HTTP requests answered, by status code",
                                    {{"code", std::to_string(code)}});
      it = status_counters.emplace(code, &c).first;
    }
    it->second->inc();
  }

  void doAccept();
  void onAccept(error_code ec, tcp::socket socket);
  /// Makes room for a new connection from `peer`: closes the connection that has waited longest
  /// (idle, or still sending its request), among that address's when it is the address cap that
  /// is reached. False when every candidate is being answered.
  bool makeRoom(const asio::ip::address& peer);
  void closeAll();
};

namespace {

class Session : public std::enable_shared_from_this<Session> {
 public:
  /// Where the connection is: waiting for a request (nothing of it received yet), receiving one,
  /// or answering one (handler and write).
  enum class Phase { Idle, Receiving, Answering };

  Session(tcp::socket socket, asio::ip::address peer, HttpServer::Impl& server)
      : stream_(std::move(socket)), server_(server), peer_(std::move(peer)) {
    server_.sessions.insert(this);
    ++server_.per_address[peer_];
    if (server_.open_gauge) server_.open_gauge->add(1);
  }
  ~Session() { release(); }

  void start() { doRead(); }

  void close() {
    error_code ec;
    stream_.socket().shutdown(tcp::socket::shutdown_both, ec);
    stream_.socket().close(ec);
  }

  /// Closed to make room for a new connection: leaves the counts at once (its handlers finish
  /// later, when the aborted operations complete).
  void evict() {
    release();
    close();
  }

  Phase phase() const { return phase_; }
  std::chrono::steady_clock::time_point since() const { return since_; }
  const asio::ip::address& peer() const { return peer_; }

 private:
  void release() {
    if (!counted_) return;
    counted_ = false;
    server_.sessions.erase(this);
    auto it = server_.per_address.find(peer_);
    if (it != server_.per_address.end() && --it->second == 0) server_.per_address.erase(it);
    if (server_.open_gauge) server_.open_gauge->add(-1);
  }

  void enter(Phase p) {
    phase_ = p;
    since_ = std::chrono::steady_clock::now();
  }

  std::chrono::milliseconds idle() const {
    return std::chrono::milliseconds(server_.idle_ms.load(std::memory_order_relaxed));
  }
  std::chrono::milliseconds headerTime() const {
    const std::int64_t ms = server_.header_ms.load(std::memory_order_relaxed);
    return ms > 0 ? std::chrono::milliseconds(ms) : idle();
  }

  // Two deadlines: a connection may wait idle_timeout for the first byte of a request (a new
  // connection, or keep-alive between requests); from that byte on, the whole request must
  // arrive within header_timeout. A client that connects and sends nothing, or trickles bytes,
  // is closed when its deadline passes — and sooner when a new connection needs its slot.
  void doRead() {
    parser_.emplace();
    configureParser(*parser_, server_.header_bytes.load(), server_.body_bytes.load());
    if (buffer_.size() > 0) return readRequest();  // pipelined: the next request has begun
    enter(Phase::Idle);
    stream_.expires_after(idle());
    stream_.async_read_some(buffer_.prepare(kFirstRead),
                            [self = shared_from_this()](error_code ec, std::size_t n) {
                              self->buffer_.commit(n);
                              if (ec) return self->onRead(ec);
                              self->readRequest();
                            });
  }

  void readRequest() {
    enter(Phase::Receiving);
    stream_.expires_after(headerTime());
    http::async_read(stream_, buffer_, *parser_,
                     [self = shared_from_this()](error_code ec, std::size_t) { self->onRead(ec); });
  }

  void onRead(error_code ec) {
    if (ec == asio::error::operation_aborted) return;
    if (ec == http::error::end_of_stream || ec == asio::error::eof) return gracefulClose();
    if (ec == beast::error::timeout) {
      if (server_.timeouts) server_.timeouts->inc();
      return close();
    }
    if (ec == http::error::partial_message) return close();  // peer went away mid-request
    if (const unsigned status = parseErrorStatus(ec); status != 0) {
      if (status == 431)
        return sendError(431, "request header larger than " + std::to_string(server_.header_bytes.load()) + " bytes\n");
      if (status == 413)
        return sendError(413, "request body larger than " + std::to_string(server_.body_bytes.load()) + " bytes\n");
      return sendError(400, "malformed request: " + ec.message() + "\n");
    }
    if (ec) return close();  // connection reset and other transport errors
    enter(Phase::Answering);
    dispatch();
  }

  void dispatch() {
    auto& req = parser_->get();
    if (server_.upgrade && boost::beast::websocket::is_upgrade(req)) {
      // The connection now belongs to the upgrade handler (foxglove_server.cpp); it leaves this
      // server's connection counts when this session ends right after.
      stream_.expires_never();
      return server_.upgrade->upgrade(stream_.release_socket(), parser_->release(), std::move(buffer_));
    }
    const bool keep_alive = req.keep_alive();
    const unsigned version = req.version();
    HttpRequest r = toRequest(req);

    HttpResponse out;
    bool head = false;
    auto it = server_.routes.find(r.path);
    if (it == server_.routes.end()) {
      out = HttpResponse::text(404, "no such resource: " + r.path + "\n");
    } else {
      const auto& m = it->second.methods;
      const bool has_get = std::find(m.begin(), m.end(), "GET") != m.end();
      head = r.method == "HEAD" && has_get;
      if (std::find(m.begin(), m.end(), r.method) == m.end() && !head) {
        std::string allow;
        for (const auto& x : m) allow += (allow.empty() ? "" : ", ") + x;
        if (has_get && std::find(m.begin(), m.end(), "HEAD") == m.end()) allow += ", HEAD";
        out = HttpResponse::text(405, "method " + r.method + " not allowed on " + r.path + "\n");
        out.headers.emplace_back("Allow", allow);
      } else {
        try {
          out = it->second.handler(r);
        } catch (const std::exception& e) {
          out = HttpResponse::text(500, std::string("internal error: ") + e.what() + "\n");
        } catch (...) {
          out = HttpResponse::text(500, "internal error\n");
        }
      }
    }
    send(std::move(out), version, keep_alive, head);
  }

  void send(HttpResponse out, unsigned version, bool keep_alive, bool head) {
    auto res = std::make_shared<http::response<http::string_body>>(
        static_cast<http::status>(out.status), version);
    res->set(http::field::server, "overstep");
    res->set(http::field::content_type, out.content_type);
    res->set(http::field::cache_control, "no-store");
    for (const auto& [k, v] : out.headers) res->set(k, v);
    res->keep_alive(keep_alive);
    const std::size_t n = out.body.size();
    if (!head) res->body() = std::move(out.body);
    res->prepare_payload();
    if (head) res->content_length(n);
    server_.countStatus(out.status);
    stream_.expires_after(idle());
    http::async_write(stream_, *res,
                      [self = shared_from_this(), res, keep_alive](error_code ec, std::size_t) {
                        if (ec) return self->close();
                        if (!keep_alive) return self->gracefulClose();
                        self->doRead();
                      });
  }

  // Protocol errors: answer, then close without losing the answer.
  void sendError(unsigned status, std::string body) {
    auto res = std::make_shared<http::response<http::string_body>>(
        static_cast<http::status>(status), 11);
    res->set(http::field::server, "overstep");
    res->set(http::field::content_type, "text/plain; charset=utf-8");
    res->keep_alive(false);
    res->body() = std::move(body);
    res->prepare_payload();
    server_.countStatus(status);
    stream_.expires_after(idle());
    http::async_write(stream_, *res, [self = shared_from_this(), res](error_code ec, std::size_t) {
      if (ec) return self->close();
      self->lingeringClose();
    });
  }

  void gracefulClose() {
    error_code ec;
    stream_.socket().shutdown(tcp::socket::shutdown_send, ec);
    stream_.close();
  }

  // Half-close, then read and discard what the client is still sending (bounded in bytes and
  // time), so that closing does not reset the connection before the client has read the answer.
  void lingeringClose() {
    error_code ec;
    stream_.socket().shutdown(tcp::socket::shutdown_send, ec);
    stream_.expires_after(std::min(idle(), std::chrono::milliseconds(2000)));
    drain();
  }

  void drain() {
    stream_.async_read_some(asio::buffer(scratch_),
                            [self = shared_from_this()](error_code ec, std::size_t n) {
                              self->drained_ += n;
                              if (ec || self->drained_ > (1u << 20)) return self->close();
                              self->drain();
                            });
  }

  static constexpr std::size_t kFirstRead = 4096;

  beast::tcp_stream stream_;
  beast::flat_buffer buffer_;
  std::optional<RequestParser> parser_;
  HttpServer::Impl& server_;
  asio::ip::address peer_;
  Phase phase_ = Phase::Idle;
  std::chrono::steady_clock::time_point since_ = std::chrono::steady_clock::now();
  bool counted_ = true;
  std::array<char, 4096> scratch_{};
  std::size_t drained_ = 0;
};

}  // namespace

void HttpServer::Impl::doAccept() {
  acceptor->async_accept([this](error_code ec, tcp::socket s) { onAccept(ec, std::move(s)); });
}

void HttpServer::Impl::onAccept(error_code ec, tcp::socket socket) {
  if (ec == asio::error::operation_aborted || !acceptor->is_open()) return;
  if (ec) {
    // Typically EMFILE: back off briefly instead of spinning on the error.
    report("http: accept failed: " + ec.message());
    accept_retry.emplace(ioc, std::chrono::milliseconds(100));
    accept_retry->async_wait([this](error_code e) {
      if (!e && acceptor->is_open()) doAccept();
    });
    return;
  }
  error_code pe;
  const asio::ip::address peer = socket.remote_endpoint(pe).address();
  if (pe) {  // gone before we looked
    error_code ignored;
    socket.close(ignored);
    return doAccept();
  }
  if (makeRoom(peer)) {
    if (accepted) accepted->inc();
    std::make_shared<Session>(std::move(socket), peer, *this)->start();
  } else {
    if (rejected) rejected->inc();
    error_code ignored;
    socket.close(ignored);
  }
  doAccept();
}

bool HttpServer::Impl::makeRoom(const asio::ip::address& peer) {
  const std::size_t total_cap = std::max<std::size_t>(max_connections.load(), 1);
  std::size_t addr_cap = max_per_address.load();
  if (addr_cap == 0 || addr_cap > total_cap) addr_cap = total_cap;
  const auto it = per_address.find(peer);
  const std::size_t from_peer = it == per_address.end() ? 0 : it->second;
  const bool addr_full = from_peer >= addr_cap;
  if (!addr_full && sessions.size() < total_cap) return true;
  // A victim: the connection that has waited longest — idle since its accept or its last answer,
  // or receiving since its request began (a slow client) — never one being answered. A client
  // that has just connected has waited least, so a crowd cannot push a new probe out.
  Session* victim = nullptr;
  for (Session* s : sessions) {
    if (s->phase() == Session::Phase::Answering) continue;
    if (addr_full && s->peer() != peer) continue;
    if (victim == nullptr || s->since() < victim->since()) victim = s;
  }
  if (victim == nullptr) return false;
  victim->evict();
  if (evicted) evicted->inc();
  return sessions.size() < total_cap;
}

void HttpServer::Impl::closeAll() {
  error_code ec;
  if (acceptor) acceptor->close(ec);
  if (accept_retry) accept_retry->cancel();
  // Closing aborts the sessions' pending operations; they end (and leave the set) in their handlers.
  std::vector<Session*> all(sessions.begin(), sessions.end());
  for (Session* s : all) s->close();
  if (upgrade) upgrade->closeAll();
}

// ---- HttpServer ----------------------------------------------------------------------------------

HttpServer::HttpServer(HttpOptions options, MetricsRegistry* metrics)
    : impl_(std::make_unique<Impl>()) {
  impl_->options = std::move(options);
  impl_->metrics = metrics;
  setLimits(impl_->options.limits);
  if (metrics) {
    impl_->open_gauge = &metrics->gauge("overstep_http_connections", "Open HTTP connections");
    impl_->accepted =
        &metrics->counter("overstep_http_connections_total", "HTTP connections accepted");
    impl_->rejected = &metrics->counter("overstep_http_connections_rejected_total",
                                        "HTTP connections closed at accept (max_connections)");
    impl_->timeouts = &metrics->counter("overstep_http_timeouts_total",
                                        "HTTP connections closed for not sending a request in time");
    impl_->evicted = &metrics->counter("overstep_http_connections_evicted_total",
                                       "Waiting HTTP connections (idle or slow) closed to make room for a new one");
  }
}

HttpServer::~HttpServer() { stop(); }

void HttpServer::route(std::string path, std::vector<std::string> methods, HttpHandler handler) {
  if (impl_->is_running) throw std::logic_error("HttpServer::route: server already started");
  impl_->routes[std::move(path)] = Route{std::move(methods), std::move(handler)};
}

void HttpServer::start() {
  if (impl_->is_running || impl_->thread.joinable()) {
    throw std::logic_error("HttpServer::start: called twice");
  }
  const auto& o = impl_->options;
  const std::string where = o.address + ":" + std::to_string(o.port);
  error_code ec;
  const auto addr = asio::ip::make_address(o.address, ec);
  if (ec) throw HttpError("http: invalid listen address '" + o.address + "': " + ec.message());
  const tcp::endpoint ep(addr, o.port);
  auto& acc = impl_->acceptor.emplace(impl_->ioc);
  acc.open(ep.protocol(), ec);
  if (!ec) acc.set_option(asio::socket_base::reuse_address(true), ec);
  if (!ec) acc.bind(ep, ec);
  if (ec == asio::error::address_in_use) {
    throw HttpError("http: cannot listen on " + where +
                    ": address already in use (is another overstepd running? set http.port)");
  }
  if (!ec) acc.listen(asio::socket_base::max_listen_connections, ec);
  if (ec) throw HttpError("http: cannot listen on " + where + ": " + ec.message());
  impl_->bound_port = acc.local_endpoint().port();
  impl_->doAccept();
  impl_->is_running = true;
  impl_->thread = std::thread([impl = impl_.get()] {
    for (;;) {
      try {
        impl->ioc.run();
        break;
      } catch (const std::exception& e) {
        impl->report(std::string("http: handler error: ") + e.what());
      }
    }
    impl->finished.set_value();
  });
}

void HttpServer::stop() {
  if (!impl_->thread.joinable()) return;
  auto done = impl_->finished.get_future();
  asio::post(impl_->ioc, [impl = impl_.get()] { impl->closeAll(); });
  if (done.wait_for(std::chrono::milliseconds(1000)) != std::future_status::ready) {
    impl_->report("http: connections did not close within 1 s; stopping the io_context");
    impl_->ioc.stop();
  }
  impl_->thread.join();
  impl_->is_running = false;
}

bool HttpServer::running() const { return impl_->is_running; }
std::uint16_t HttpServer::port() const { return impl_->bound_port; }
const std::string& HttpServer::address() const { return impl_->options.address; }

void HttpServer::setLimits(const HttpLimits& l) {
  impl_->header_bytes = l.header_bytes;
  impl_->body_bytes = l.body_bytes;
  impl_->max_connections = l.max_connections;
  impl_->max_per_address = l.max_connections_per_address;
  impl_->idle_ms = l.idle_timeout.count();
  impl_->header_ms = l.header_timeout.count();
  impl_->options.limits = l;  // informational copy (limits())
}

HttpLimits HttpServer::limits() const {
  HttpLimits l;
  l.header_bytes = impl_->header_bytes;
  l.body_bytes = impl_->body_bytes;
  l.max_connections = impl_->max_connections;
  l.max_connections_per_address = impl_->max_per_address;
  l.idle_timeout = std::chrono::milliseconds(impl_->idle_ms.load());
  l.header_timeout = std::chrono::milliseconds(impl_->header_ms.load());
  return l;
}

void HttpServer::setUpgradeHandler(UpgradeHandler* handler) {
  if (impl_->is_running) throw std::logic_error("HttpServer::setUpgradeHandler: server already started");
  impl_->upgrade = handler;
}

void HttpServer::setErrorSink(std::function<void(std::string_view)> sink) {
  impl_->error_sink = std::move(sink);
}

}  // namespace overstep::web
