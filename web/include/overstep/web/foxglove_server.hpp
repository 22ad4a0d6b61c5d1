#pragma once
// The Foxglove WebSocket protocol (v1) server of overstepd: the one live stream of the dashboard,
// of Foxglove and of Lichtblick. It runs on the HTTP server's port and thread: HttpServer hands it
// every `Upgrade: websocket` request (setUpgradeHandler).
//
//   handshake  subprotocol `foxglove.websocket.v1` or `foxglove.sdk.v1`, the one the client offers
//              is echoed (400 when it offers neither); the Origin header, when present, must be the
//              page's own host or one of options.allowed_origins (403 otherwise); more than
//              options.max_clients clients: 503.
//   server     serverInfo, then advertise (every channel); advertise/unadvertise when channels
//              come and go; status for every problem with a client's request.
//   client     subscribe / unsubscribe. Any other op, malformed JSON, unknown channel or
//              subscription ids and binary client frames answer an error status; the connection
//              stays. A frame larger than options.max_incoming_bytes closes it (1009).
//   data       binary op 0x01: u32 subscription id, u64 log time (ns), payload.
//
// Threads: publish(), advertise(), unadvertise() and status() may be called from any thread; they
// never block on a client: each client has a bounded queue of message data (options.queue_bytes,
// and options.queue_per_channel messages of each channel): when it is full the oldest messages
// are dropped (counted), so a slow client sees every channel's newest messages at a lower rate. Control messages (JSON) are never
// dropped; a client whose control queue passes its own bound, or whose socket has not accepted a
// write for options.write_stall, is disconnected. The control loop must not call publish() (it
// allocates): telemetry threads do.
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "overstep/web/upgrade.hpp"

namespace overstep::web {

class MetricsRegistry;

inline constexpr std::string_view kFoxgloveSubprotocol = "foxglove.websocket.v1";
inline constexpr std::string_view kFoxgloveSdkSubprotocol = "foxglove.sdk.v1";

struct FoxgloveChannel {
  std::string topic;
  std::string encoding = "json";
  std::string schema_name;
  std::string schema;  ///< JSON Schema text as-is
  std::string schema_encoding = "jsonschema";
};

struct FoxgloveOptions {
  std::string name = "overstep";
  /// Origins a browser page may connect from besides the server's own host ("http://host:port",
  /// exact; "*" allows any).
  std::vector<std::string> allowed_origins;
  std::size_t queue_bytes = 4u << 20;          ///< message data queued per client
  std::size_t queue_per_channel = 4;           ///< messages of one channel queued per client
  std::size_t control_queue_bytes = 4u << 20;  ///< JSON control messages queued per client
  std::size_t max_clients = 32;
  /// Kernel send buffer of a client's socket (SO_SNDBUF; 0: the system's, which grows to megabytes
  /// on loopback). Small, so that what a slow client has not taken yet waits in the bounded queue
  /// above, where newer messages replace it, rather than in the kernel, where it only gets older.
  int socket_send_buffer = 256 << 10;
  std::size_t max_incoming_bytes = 64u << 10;  ///< largest frame a client may send
  std::chrono::milliseconds write_stall{10000};
  std::chrono::milliseconds handshake_timeout{5000};
};

/// True when a browser page of `origin` may use the server reached as `host` (the Host header):
/// the origin's host[:port] is `host`, or the origin is listed (or "*" is). An empty origin (a
/// client that is not a browser) is allowed.
bool originAllowed(std::string_view origin, std::string_view host,
                   const std::vector<std::string>& allowed);

/// The subprotocol to answer for the Sec-WebSocket-Protocol values a client sent (each value may be
/// a comma-separated list): the first supported one, empty when none is.
std::string chooseSubprotocol(const std::vector<std::string_view>& offered);

/// A client's text message, parsed: the one parser of the server's sessions (the session applies
/// the result to its subscriptions; fuzz/fuzz_foxglove.cpp feeds it arbitrary bytes). Never throws.
struct FoxgloveClientMessage {
  enum class Op { Subscribe, Unsubscribe, Unsupported, Invalid };
  struct Subscription {
    std::uint32_t id = 0, channel = 0;
  };
  Op op = Op::Invalid;
  std::vector<Subscription> subscriptions;      ///< subscribe: the well-formed entries, in order
  std::vector<std::uint32_t> subscription_ids;  ///< unsubscribe: the well-formed ids, in order
  /// What was wrong (one error status each): the whole message (Invalid, Unsupported) or entries
  /// that were skipped.
  std::vector<std::string> problems;
};
FoxgloveClientMessage parseFoxgloveClientMessage(std::string_view text);

class FoxgloveServer final : public UpgradeHandler {
 public:
  explicit FoxgloveServer(FoxgloveOptions options = {}, MetricsRegistry* metrics = nullptr);
  ~FoxgloveServer() override;
  FoxgloveServer(const FoxgloveServer&) = delete;
  FoxgloveServer& operator=(const FoxgloveServer&) = delete;

  /// Adds a channel (advertised to every connected client); returns its id (from 1).
  std::uint32_t advertise(FoxgloveChannel channel);
  void unadvertise(std::uint32_t channel_id);
  /// True while at least one client is subscribed to the channel (skip encoding otherwise).
  bool subscribed(std::uint32_t channel_id) const;
  /// Queues the message for every client subscribed to the channel.
  void publish(std::uint32_t channel_id, std::uint64_t log_time_ns, std::string_view payload);
  /// Sends a status message (level 0 info, 1 warning, 2 error) to every client.
  void status(int level, std::string_view message);

  struct Stats {
    std::size_t clients = 0;
    std::uint64_t accepted = 0, rejected = 0;
    std::uint64_t messages_sent = 0, messages_dropped = 0, bytes_sent = 0;
    std::size_t queued_bytes = 0;  ///< message data queued for all clients now
  };
  Stats stats() const;

  void upgrade(boost::asio::ip::tcp::socket socket,
               boost::beast::http::request<boost::beast::http::string_body> request,
               boost::beast::flat_buffer leftover) override;
  void closeAll() override;

  struct Core;

 private:
  std::shared_ptr<Core> core_;
};

}  // namespace overstep::web
