#include "overstep/web/foxglove_server.hpp"

#include <algorithm>
#include <atomic>
#include <boost/asio/post.hpp>
#include <boost/asio/steady_timer.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/websocket.hpp>
#include <cctype>
#include <cstring>
#include <deque>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <unordered_map>
#include <unordered_set>

#include "overstep/web/metrics.hpp"

namespace overstep::web {

namespace asio = boost::asio;
namespace beast = boost::beast;
namespace http = boost::beast::http;
namespace websocket = boost::beast::websocket;
using tcp = asio::ip::tcp;
using boost::system::error_code;
using json = nlohmann::json;

namespace {

std::string_view sv(boost::beast::string_view s) { return {s.data(), s.size()}; }

std::string lower(std::string_view s) {
  std::string r(s);
  for (char& c : r) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return r;
}

std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t')) s.remove_suffix(1);
  return s;
}

void putLe(std::string& out, std::uint64_t v, int bytes) {
  for (int i = 0; i < bytes; ++i) out.push_back(static_cast<char>((v >> (8 * i)) & 0xff));
}

}  // namespace

bool originAllowed(std::string_view origin, std::string_view host,
                   const std::vector<std::string>& allowed) {
  origin = trim(origin);
  if (origin.empty()) return true;
  for (const auto& a : allowed) {
    if (a == "*" || lower(a) == lower(origin)) return true;
  }
  const auto p = origin.find("://");
  if (p == std::string_view::npos) return false;  // "null" and other opaque origins
  const std::string scheme = lower(origin.substr(0, p));
  if (scheme != "http" && scheme != "https") return false;
  std::string_view hostport = origin.substr(p + 3);
  if (hostport.empty() || hostport.find('/') != std::string_view::npos) return false;
  host = trim(host);
  return !host.empty() && lower(hostport) == lower(host);
}

std::string chooseSubprotocol(const std::vector<std::string_view>& offered) {
  for (std::string_view field : offered) {
    while (!field.empty()) {
      const auto c = field.find(',');
      const std::string_view item = trim(field.substr(0, c));
      if (item == kFoxgloveSubprotocol || item == kFoxgloveSdkSubprotocol) return std::string(item);
      if (c == std::string_view::npos) break;
      field.remove_prefix(c + 1);
    }
  }
  return {};
}

namespace {
bool isU32(const json& v) { return v.is_number_unsigned() && v.get<std::uint64_t>() <= 0xffffffffu; }
}  // namespace

FoxgloveClientMessage parseFoxgloveClientMessage(std::string_view text) {
  using Op = FoxgloveClientMessage::Op;
  FoxgloveClientMessage m;
  json j = json::parse(text, nullptr, false);
  if (j.is_discarded()) {
    m.problems.push_back("malformed JSON message");
    return m;
  }
  if (!j.is_object() || !j.contains("op") || !j["op"].is_string()) {
    m.problems.push_back("a message must be a JSON object with a string field \"op\"");
    return m;
  }
  const std::string op = j["op"].get<std::string>();
  if (op == "subscribe") {
    if (!j.contains("subscriptions") || !j["subscriptions"].is_array()) {
      m.problems.push_back("subscribe: \"subscriptions\" must be an array");
      return m;
    }
    m.op = Op::Subscribe;
    for (const auto& s : j["subscriptions"]) {
      if (!s.is_object() || !s.contains("id") || !s.contains("channelId") || !isU32(s["id"]) ||
          !isU32(s["channelId"])) {
        m.problems.push_back("subscribe: each subscription needs unsigned 32-bit \"id\" and \"channelId\"");
        continue;
      }
      m.subscriptions.push_back({s["id"].get<std::uint32_t>(), s["channelId"].get<std::uint32_t>()});
    }
    return m;
  }
  if (op == "unsubscribe") {
    if (!j.contains("subscriptionIds") || !j["subscriptionIds"].is_array()) {
      m.problems.push_back("unsubscribe: \"subscriptionIds\" must be an array");
      return m;
    }
    m.op = Op::Unsubscribe;
    for (const auto& v : j["subscriptionIds"]) {
      if (!isU32(v)) {
        m.problems.push_back("unsubscribe: subscription ids are unsigned 32-bit integers");
        continue;
      }
      m.subscription_ids.push_back(v.get<std::uint32_t>());
    }
    return m;
  }
  m.op = Op::Unsupported;
  static const char* const known[] = {"advertise",         "unadvertise",
                                      "getParameters",     "setParameters",
                                      "subscribeParameterUpdates", "unsubscribeParameterUpdates",
                                      "subscribeConnectionGraph",  "unsubscribeConnectionGraph",
                                      "fetchAsset"};
  for (const char* k : known) {
    if (op == k) {
      m.problems.push_back("operation \"" + op + "\" needs a capability this server does not have");
      return m;
    }
  }
  m.problems.push_back("unknown operation \"" + op.substr(0, 64) + "\"");
  return m;
}

// ---- shared state --------------------------------------------------------------------------------

namespace {
class Client;
}

struct FoxgloveServer::Core {
  FoxgloveOptions options;
  std::string session_id;

  mutable std::mutex mu;  // guards channels, clients, next_channel
  std::map<std::uint32_t, FoxgloveChannel> channels;
  std::uint32_t next_channel = 1;
  std::unordered_set<std::shared_ptr<Client>> clients;
  std::unordered_map<std::uint32_t, int> subscribers;  // channel -> subscribed clients

  std::atomic<std::uint64_t> accepted{0}, rejected{0}, sent{0}, dropped{0}, bytes{0};
  std::atomic<std::size_t> queued{0};

  Gauge* clients_g = nullptr;
  Counter *sent_c = nullptr, *dropped_c = nullptr, *bytes_c = nullptr, *accepted_c = nullptr;
  Counter *rej_origin = nullptr, *rej_proto = nullptr, *rej_full = nullptr, *rej_bad = nullptr;

  std::string advertiseJson(const std::vector<std::uint32_t>& ids) const;  // under mu
  void addSubscriber(std::uint32_t ch, int delta) {
    std::lock_guard lk(mu);
    auto& n = subscribers[ch];
    n += delta;
    if (n <= 0) subscribers.erase(ch);
  }
};

std::string FoxgloveServer::Core::advertiseJson(const std::vector<std::uint32_t>& ids) const {
  json arr = json::array();
  for (auto id : ids) {
    auto it = channels.find(id);
    if (it == channels.end()) continue;
    const auto& c = it->second;
    arr.push_back({{"id", id},
                   {"topic", c.topic},
                   {"encoding", c.encoding},
                   {"schemaName", c.schema_name},
                   {"schema", c.schema},
                   {"schemaEncoding", c.schema_encoding}});
  }
  return json{{"op", "advertise"}, {"channels", std::move(arr)}}.dump();
}

namespace {

std::string statusJson(int level, std::string_view message) {
  return json{{"op", "status"}, {"level", level}, {"message", std::string(message)}}.dump();
}

// ---- one client ------------------------------------------------------------------------------------

class Client : public std::enable_shared_from_this<Client> {
 public:
  Client(tcp::socket socket, std::shared_ptr<FoxgloveServer::Core> core)
      : ws_(std::move(socket)), core_(std::move(core)), timer_(ws_.get_executor()) {}

  ~Client() {
    // Whatever is still queued is gone with the client.
    core_->queued.fetch_sub(data_bytes_, std::memory_order_relaxed);
  }

  void start(http::request<http::string_body> req, std::string subprotocol) {
    req_ = std::move(req);
    websocket::stream_base::timeout t{};
    t.handshake_timeout = core_->options.handshake_timeout;
    t.idle_timeout = std::chrono::seconds(60);  // no frame (pong included) for 60 s: gone
    t.keep_alive_pings = true;
    ws_.set_option(t);
    if (core_->options.socket_send_buffer > 0) {
      boost::system::error_code ec;  // best effort: the queue bounds the client anyway
      beast::get_lowest_layer(ws_).socket().set_option(
          boost::asio::socket_base::send_buffer_size(core_->options.socket_send_buffer), ec);
    }
    beast::get_lowest_layer(ws_).expires_never();  // the websocket stream's own timeouts apply
    ws_.read_message_max(core_->options.max_incoming_bytes);
    ws_.set_option(websocket::stream_base::decorator([p = std::move(subprotocol)](websocket::response_type& res) {
      res.set(http::field::server, "overstep");
      res.set(http::field::sec_websocket_protocol, p);
    }));
    ws_.async_accept(req_, [self = shared_from_this()](error_code ec) { self->onAccept(ec); });
  }

  /// Any thread. Queues message data for the client's subscription to `channel`, if any.
  void enqueueData(std::uint32_t channel, std::uint64_t t_ns, std::string_view payload) {
    std::lock_guard lk(mu_);
    if (closed_) return;
    auto it = sub_of_channel_.find(channel);
    if (it == sub_of_channel_.end()) return;
    std::string frame;
    frame.reserve(13 + payload.size());
    frame.push_back('\x01');
    putLe(frame, it->second, 4);
    putLe(frame, t_ns, 8);
    frame.append(payload);
    // At most queue_per_channel messages of one channel wait: a client that cannot keep up gets
    // the newest state of every channel (a low-rate channel is never starved by a busy one).
    if (++per_channel_[channel] > core_->options.queue_per_channel) {
      for (auto q = data_.begin(); q != data_.end(); ++q) {
        if (q->channel != channel) continue;
        dropLocked(q);
        break;
      }
    }
    data_bytes_ += frame.size();
    core_->queued.fetch_add(frame.size(), std::memory_order_relaxed);
    data_.push_back({channel, std::move(frame)});
    while (data_bytes_ > core_->options.queue_bytes && !data_.empty()) dropLocked(data_.begin());
    kickLocked();
  }

  struct Queued {
    std::uint32_t channel;
    std::string frame;
  };
  void dropLocked(std::deque<Queued>::iterator q) {
    data_bytes_ -= q->frame.size();
    core_->queued.fetch_sub(q->frame.size(), std::memory_order_relaxed);
    --per_channel_[q->channel];
    data_.erase(q);
    core_->dropped.fetch_add(1, std::memory_order_relaxed);
    if (core_->dropped_c) core_->dropped_c->inc();
  }

  /// Any thread. Queues a JSON control message (never dropped).
  void enqueueControl(std::string text) {
    std::lock_guard lk(mu_);
    enqueueControlLocked(std::move(text));
  }

  void enqueueControlLocked(std::string text) {
    if (closed_) return;
    control_bytes_ += text.size();
    control_.push_back(std::move(text));
    if (control_bytes_ > core_->options.control_queue_bytes) {
      // A client that does not read even the control messages is disconnected.
      closed_ = true;
      asio::post(ws_.get_executor(), [self = shared_from_this()] { self->abort(); });
      return;
    }
    kickLocked();
  }

  /// Server thread.
  void abort() {
    {
      std::lock_guard lk(mu_);
      closed_ = true;
    }
    error_code ec;
    timer_.cancel();
    beast::get_lowest_layer(ws_).socket().shutdown(tcp::socket::shutdown_both, ec);
    beast::get_lowest_layer(ws_).socket().close(ec);
  }

  void forgetChannel(std::uint32_t channel) {
    std::lock_guard lk(mu_);
    auto it = sub_of_channel_.find(channel);
    if (it == sub_of_channel_.end()) return;
    channel_of_sub_.erase(it->second);
    sub_of_channel_.erase(it);
  }

  asio::any_io_executor executor() { return ws_.get_executor(); }

 private:
  void kickLocked() {
    if (writing_ || kick_pending_ || !open_) return;
    kick_pending_ = true;
    asio::post(ws_.get_executor(), [self = shared_from_this()] { self->doWrite(); });
  }

  void onAccept(error_code ec) {
    if (ec) return finish();
    req_ = {};
    core_->accepted.fetch_add(1, std::memory_order_relaxed);
    if (core_->accepted_c) core_->accepted_c->inc();
    std::string info = json{{"op", "serverInfo"},
                            {"name", core_->options.name},
                            {"capabilities", json::array()},
                            {"metadata", json::object()},
                            {"sessionId", core_->session_id}}
                           .dump();
    std::string adv;
    {
      std::lock_guard lk(core_->mu);
      std::vector<std::uint32_t> ids;
      for (const auto& [id, c] : core_->channels) ids.push_back(id);
      adv = core_->advertiseJson(ids);
    }
    {
      std::lock_guard lk(mu_);
      open_ = true;
    }
    enqueueControl(std::move(info));
    enqueueControl(std::move(adv));
    armStallTimer();
    doRead();
  }

  void doRead() {
    ws_.async_read(rbuf_, [self = shared_from_this()](error_code ec, std::size_t) { self->onRead(ec); });
  }

  void onRead(error_code ec) {
    if (ec) return finish();
    if (!ws_.got_text()) {
      reply(2, "binary client messages are not supported (no clientPublish capability)");
    } else {
      const auto data = rbuf_.cdata();
      handleText(std::string_view(static_cast<const char*>(data.data()), data.size()));
    }
    rbuf_.consume(rbuf_.size());
    doRead();
  }

  void reply(int level, std::string_view msg) { enqueueControl(statusJson(level, msg)); }

  // A text message: parsed by parseFoxgloveClientMessage, applied here (channel ids against the
  // server's channels, subscription ids against this client's).
  void handleText(std::string_view text) {
    FoxgloveClientMessage m = parseFoxgloveClientMessage(text);
    for (const auto& p : m.problems) reply(2, p);
    if (m.op == FoxgloveClientMessage::Op::Subscribe) subscribe(m.subscriptions);
    if (m.op == FoxgloveClientMessage::Op::Unsubscribe) unsubscribe(m.subscription_ids);
  }

  void subscribe(const std::vector<FoxgloveClientMessage::Subscription>& subs) {
    for (const auto& s : subs) {
      const auto sub = s.id;
      const auto ch = s.channel;
      bool known;
      {
        std::lock_guard lk(core_->mu);
        known = core_->channels.count(ch) > 0;
      }
      if (!known) {
        reply(1, "subscribe: unknown channel " + std::to_string(ch));
        continue;
      }
      {
        std::lock_guard lk(mu_);
        if (channel_of_sub_.count(sub)) {
          enqueueControlLocked(statusJson(1, "subscribe: subscription id " + std::to_string(sub) + " is in use"));
          continue;
        }
        if (sub_of_channel_.count(ch)) {
          enqueueControlLocked(
              statusJson(1, "subscribe: already subscribed to channel " + std::to_string(ch)));
          continue;
        }
        channel_of_sub_[sub] = ch;
        sub_of_channel_[ch] = sub;
      }
      core_->addSubscriber(ch, +1);
    }
  }

  void unsubscribe(const std::vector<std::uint32_t>& ids) {
    for (const auto sub : ids) {
      std::uint32_t ch = 0;
      {
        std::lock_guard lk(mu_);
        auto it = channel_of_sub_.find(sub);
        if (it == channel_of_sub_.end()) {
          enqueueControlLocked(statusJson(1, "unsubscribe: unknown subscription " + std::to_string(sub)));
          continue;
        }
        ch = it->second;
        channel_of_sub_.erase(it);
        sub_of_channel_.erase(ch);
      }
      core_->addSubscriber(ch, -1);
    }
  }

  void doWrite() {
    bool binary;
    {
      std::lock_guard lk(mu_);
      kick_pending_ = false;
      if (writing_ || closed_) return;
      if (!control_.empty()) {
        inflight_ = std::move(control_.front());
        control_.pop_front();
        control_bytes_ -= inflight_.size();
        binary = false;
      } else if (!data_.empty()) {
        inflight_ = std::move(data_.front().frame);
        --per_channel_[data_.front().channel];
        data_.pop_front();
        data_bytes_ -= inflight_.size();
        core_->queued.fetch_sub(inflight_.size(), std::memory_order_relaxed);
        binary = true;
      } else {
        return;
      }
      writing_ = true;
      write_since_ = std::chrono::steady_clock::now();
    }
    ws_.binary(binary);
    ws_.async_write(asio::buffer(inflight_), [self = shared_from_this(), binary](error_code ec, std::size_t n) {
      self->onWrite(ec, n, binary);
    });
  }

  void onWrite(error_code ec, std::size_t n, bool binary) {
    {
      std::lock_guard lk(mu_);
      writing_ = false;
    }
    if (ec) return finish();
    core_->bytes.fetch_add(n, std::memory_order_relaxed);
    if (core_->bytes_c) core_->bytes_c->inc(n);
    if (binary) {
      core_->sent.fetch_add(1, std::memory_order_relaxed);
      if (core_->sent_c) core_->sent_c->inc();
    }
    doWrite();
  }

  // A write that does not complete within write_stall: the client stopped reading. Close it.
  void armStallTimer() {
    timer_.expires_after(std::chrono::milliseconds(250));
    timer_.async_wait([self = shared_from_this()](error_code ec) {
      if (ec) return;
      bool stalled;
      {
        std::lock_guard lk(self->mu_);
        if (self->closed_) return;
        stalled = self->writing_ &&
                  std::chrono::steady_clock::now() - self->write_since_ > self->core_->options.write_stall;
      }
      if (stalled) return self->abort();
      self->armStallTimer();
    });
  }

  // The read loop ended (peer closed, error, abort): leave the server's set.
  void finish() {
    std::vector<std::uint32_t> chans;
    {
      std::lock_guard lk(mu_);
      closed_ = true;
      for (const auto& [ch, sub] : sub_of_channel_) chans.push_back(ch);
      sub_of_channel_.clear();
      channel_of_sub_.clear();
      core_->queued.fetch_sub(data_bytes_, std::memory_order_relaxed);
      data_bytes_ = 0;
      data_.clear();
      per_channel_.clear();
      control_.clear();
    }
    for (auto ch : chans) core_->addSubscriber(ch, -1);
    error_code ec;
    timer_.cancel();
    beast::get_lowest_layer(ws_).socket().close(ec);
    bool erased = false;
    {
      std::lock_guard lk(core_->mu);
      erased = core_->clients.erase(shared_from_this()) > 0;
    }
    if (erased && core_->clients_g) core_->clients_g->add(-1);
  }

  websocket::stream<beast::tcp_stream> ws_;
  std::shared_ptr<FoxgloveServer::Core> core_;
  asio::steady_timer timer_;
  http::request<http::string_body> req_;
  beast::flat_buffer rbuf_;

  std::mutex mu_;  // everything below
  bool open_ = false, closed_ = false, writing_ = false, kick_pending_ = false;
  std::deque<std::string> control_;
  std::deque<Queued> data_;
  std::unordered_map<std::uint32_t, std::size_t> per_channel_;
  std::size_t control_bytes_ = 0, data_bytes_ = 0;
  std::string inflight_;
  std::chrono::steady_clock::time_point write_since_;
  std::unordered_map<std::uint32_t, std::uint32_t> channel_of_sub_, sub_of_channel_;
};

// A refused handshake: a plain HTTP answer, then close.
void refuse(tcp::socket socket, unsigned status, std::string body, unsigned version) {
  auto stream = std::make_shared<beast::tcp_stream>(std::move(socket));
  auto res = std::make_shared<http::response<http::string_body>>(static_cast<http::status>(status), version);
  res->set(http::field::server, "overstep");
  res->set(http::field::content_type, "text/plain; charset=utf-8");
  res->keep_alive(false);
  res->body() = std::move(body);
  res->prepare_payload();
  stream->expires_after(std::chrono::seconds(2));
  http::async_write(*stream, *res, [stream, res](error_code, std::size_t) {
    error_code ec;
    stream->socket().shutdown(tcp::socket::shutdown_send, ec);
    stream->close();
  });
}

}  // namespace

// ---- FoxgloveServer ------------------------------------------------------------------------------------

FoxgloveServer::FoxgloveServer(FoxgloveOptions options, MetricsRegistry* metrics)
    : core_(std::make_shared<Core>()) {
  core_->options = std::move(options);
  core_->session_id = std::to_string(
      std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::system_clock::now().time_since_epoch())
          .count());
  if (metrics) {
    core_->clients_g = &metrics->gauge("overstep_ws_clients", "Connected Foxglove WebSocket clients");
    core_->accepted_c = &metrics->counter("overstep_ws_connections_total", "Foxglove WebSocket handshakes completed");
    core_->sent_c = &metrics->counter("overstep_ws_messages_sent_total", "Message data frames sent to clients");
    core_->dropped_c = &metrics->counter("overstep_ws_messages_dropped_total",
                                         "Message data frames dropped because a client's queue was full");
    core_->bytes_c = &metrics->counter("overstep_ws_sent_bytes_total", "WebSocket payload bytes sent");
    const char* help = "WebSocket handshakes refused, by reason";
    core_->rej_origin = &metrics->counter("overstep_ws_rejected_total", help, {{"reason", "origin"}});
    core_->rej_proto = &metrics->counter("overstep_ws_rejected_total", help, {{"reason", "subprotocol"}});
    core_->rej_full = &metrics->counter("overstep_ws_rejected_total", help, {{"reason", "max_clients"}});
    core_->rej_bad = &metrics->counter("overstep_ws_rejected_total", help, {{"reason", "bad_request"}});
  }
}

FoxgloveServer::~FoxgloveServer() = default;

std::uint32_t FoxgloveServer::advertise(FoxgloveChannel channel) {
  std::vector<std::shared_ptr<Client>> clients;
  std::string msg;
  std::uint32_t id;
  {
    std::lock_guard lk(core_->mu);
    id = core_->next_channel++;
    core_->channels.emplace(id, std::move(channel));
    msg = core_->advertiseJson({id});
    clients.assign(core_->clients.begin(), core_->clients.end());
  }
  for (auto& c : clients) c->enqueueControl(msg);
  return id;
}

void FoxgloveServer::unadvertise(std::uint32_t channel_id) {
  std::vector<std::shared_ptr<Client>> clients;
  {
    std::lock_guard lk(core_->mu);
    if (!core_->channels.erase(channel_id)) return;
    core_->subscribers.erase(channel_id);
    clients.assign(core_->clients.begin(), core_->clients.end());
  }
  const std::string msg = json{{"op", "unadvertise"}, {"channelIds", {channel_id}}}.dump();
  for (auto& c : clients) {
    c->forgetChannel(channel_id);
    c->enqueueControl(msg);
  }
}

bool FoxgloveServer::subscribed(std::uint32_t channel_id) const {
  std::lock_guard lk(core_->mu);
  return core_->subscribers.count(channel_id) > 0;
}

void FoxgloveServer::publish(std::uint32_t channel_id, std::uint64_t log_time_ns, std::string_view payload) {
  std::vector<std::shared_ptr<Client>> clients;
  {
    std::lock_guard lk(core_->mu);
    if (!core_->subscribers.count(channel_id)) return;
    clients.assign(core_->clients.begin(), core_->clients.end());
  }
  for (auto& c : clients) c->enqueueData(channel_id, log_time_ns, payload);
}

void FoxgloveServer::status(int level, std::string_view message) {
  std::vector<std::shared_ptr<Client>> clients;
  {
    std::lock_guard lk(core_->mu);
    clients.assign(core_->clients.begin(), core_->clients.end());
  }
  const std::string msg = statusJson(level, message);
  for (auto& c : clients) c->enqueueControl(msg);
}

FoxgloveServer::Stats FoxgloveServer::stats() const {
  Stats s;
  {
    std::lock_guard lk(core_->mu);
    s.clients = core_->clients.size();
  }
  s.accepted = core_->accepted.load();
  s.rejected = core_->rejected.load();
  s.messages_sent = core_->sent.load();
  s.messages_dropped = core_->dropped.load();
  s.bytes_sent = core_->bytes.load();
  s.queued_bytes = core_->queued.load();
  return s;
}

void FoxgloveServer::upgrade(tcp::socket socket, http::request<http::string_body> request,
                             beast::flat_buffer leftover) {
  auto refuseWith = [&](Counter* c, unsigned status, std::string body) {
    core_->rejected.fetch_add(1, std::memory_order_relaxed);
    if (c) c->inc();
    refuse(std::move(socket), status, std::move(body), request.version());
  };
  if (leftover.size() != 0) {
    return refuseWith(core_->rej_bad, 400, "data sent before the WebSocket handshake completed\n");
  }
  if (!originAllowed(sv(request[http::field::origin]), sv(request[http::field::host]), core_->options.allowed_origins)) {
    return refuseWith(core_->rej_origin, 403,
                      "origin '" + std::string(sv(request[http::field::origin])) + "' may not connect\n");
  }
  std::vector<std::string_view> offered;
  for (const auto& f : request) {
    if (f.name() == http::field::sec_websocket_protocol) offered.push_back(sv(f.value()));
  }
  std::string proto = chooseSubprotocol(offered);
  if (proto.empty()) {
    return refuseWith(core_->rej_proto, 400,
                      "WebSocket subprotocol foxglove.websocket.v1 or foxglove.sdk.v1 required\n");
  }
  std::shared_ptr<Client> client;
  {
    std::lock_guard lk(core_->mu);
    if (core_->clients.size() < core_->options.max_clients) {
      client = std::make_shared<Client>(std::move(socket), core_);
      core_->clients.insert(client);
    }
  }
  if (!client) {
    return refuseWith(core_->rej_full, 503,
                      "too many WebSocket clients (" + std::to_string(core_->options.max_clients) + ")\n");
  }
  if (core_->clients_g) core_->clients_g->add(1);
  client->start(std::move(request), std::move(proto));
}

void FoxgloveServer::closeAll() {
  std::vector<std::shared_ptr<Client>> clients;
  {
    std::lock_guard lk(core_->mu);
    clients.assign(core_->clients.begin(), core_->clients.end());
  }
  for (auto& c : clients) c->abort();
}

}  // namespace overstep::web
