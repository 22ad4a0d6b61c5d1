// The Foxglove WebSocket server on the HTTP server's port: handshake (subprotocols, Origin,
// client limit), serverInfo/advertise, subscribe/unsubscribe, message data framing, and hostile
// clients (malformed ops, unknown ids, huge frames, a client that never reads).
#include <gtest/gtest.h>

#include <boost/asio/connect.hpp>
#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/websocket.hpp>
#include <nlohmann/json.hpp>
#include <mutex>
#include <optional>
#include <thread>

#include "overstep/web/foxglove_server.hpp"
#include "overstep/web/http_server.hpp"
#include "overstep/web/metrics.hpp"
#include "web/test_http.hpp"

namespace {

using namespace overstep::web;
namespace t = overstep::testing;
namespace asio = boost::asio;
namespace beast = boost::beast;
namespace websocket = beast::websocket;
using json = nlohmann::json;
using t::Millis;

struct Frame {
  bool text = false;
  std::string data;
};

// A WebSocket client whose every operation is bounded by a deadline (async ops + run_for).
class WsClient {
 public:
  // Returns an empty string on success, the error otherwise.
  std::string connect(std::uint16_t port, std::string protocols = std::string(kFoxgloveSubprotocol),
                      std::string origin = "", std::string* chosen = nullptr) {
    beast::get_lowest_layer(ws_).expires_after(std::chrono::seconds(3));
    boost::system::error_code result = asio::error::timed_out;
    beast::get_lowest_layer(ws_).async_connect(
        asio::ip::tcp::endpoint(asio::ip::make_address("127.0.0.1"), port),
        [&](boost::system::error_code ec) {
          if (ec) {
            result = ec;
            return;
          }
          ws_.set_option(websocket::stream_base::decorator([protocols, origin](websocket::request_type& r) {
            if (!protocols.empty()) r.set(beast::http::field::sec_websocket_protocol, protocols);
            if (!origin.empty()) r.set(beast::http::field::origin, origin);
          }));
          ws_.async_handshake(res_, "127.0.0.1:" + std::to_string(port), "/",
                              [&](boost::system::error_code e) { result = e; });
        });
    run(Millis(3000));
    beast::get_lowest_layer(ws_).expires_never();
    if (chosen) *chosen = std::string(res_[beast::http::field::sec_websocket_protocol]);
    return result ? result.message() : "";
  }
  unsigned handshakeStatus() const { return res_.result_int(); }

  // A read that times out stays pending; the next read() continues it.
  std::optional<Frame> read(Millis timeout = Millis(3000)) {
    if (!pending_) {
      pending_ = true;
      done_ = false;
      buf_.clear();
      ws_.async_read(buf_, [this](boost::system::error_code ec, std::size_t) {
        err_ = ec;
        done_ = true;
      });
    }
    if (!done_) run(timeout);
    if (!done_) return std::nullopt;
    pending_ = false;
    if (err_) {
      error_ = err_;
      return std::nullopt;
    }
    return Frame{ws_.got_text(), beast::buffers_to_string(buf_.data())};
  }

  // Reads until a JSON message with that op (skipping others, binary frames included).
  std::optional<json> readOp(const std::string& op, Millis timeout = Millis(3000)) {
    const auto end = t::SteadyClock::now() + timeout;
    while (t::SteadyClock::now() < end) {
      auto f = read(std::chrono::duration_cast<Millis>(end - t::SteadyClock::now()));
      if (!f) return std::nullopt;
      if (!f->text) continue;
      json j = json::parse(f->data);
      if (j.value("op", "") == op) return j;
    }
    return std::nullopt;
  }

  // Reads until a binary frame.
  std::optional<std::string> readBinary(Millis timeout = Millis(3000)) {
    const auto end = t::SteadyClock::now() + timeout;
    while (t::SteadyClock::now() < end) {
      auto f = read(std::chrono::duration_cast<Millis>(end - t::SteadyClock::now()));
      if (!f) return std::nullopt;
      if (!f->text) return f->data;
    }
    return std::nullopt;
  }

  bool send(const std::string& data, bool text = true) {
    ws_.text(text);
    bool done = false;
    boost::system::error_code err;
    ws_.async_write(asio::buffer(data), [&](boost::system::error_code ec, std::size_t) {
      err = ec;
      done = true;
    });
    run(Millis(3000));
    return done && !err;
  }

  boost::system::error_code error() const { return error_; }
  asio::ip::tcp::socket& socket() { return beast::get_lowest_layer(ws_).socket(); }

 private:
  void run(Millis timeout) {
    ioc_.restart();
    ioc_.run_for(timeout);
  }
  asio::io_context ioc_;
  websocket::stream<beast::tcp_stream> ws_{ioc_};
  websocket::response_type res_;
  beast::flat_buffer buf_;
  boost::system::error_code error_;
  bool pending_ = false, done_ = false;
  boost::system::error_code err_;
};

std::uint32_t le32(const std::string& s, std::size_t at) {
  std::uint32_t v = 0;
  for (int i = 3; i >= 0; --i) v = (v << 8) | static_cast<unsigned char>(s[at + static_cast<std::size_t>(i)]);
  return v;
}
std::uint64_t le64(const std::string& s, std::size_t at) {
  std::uint64_t v = 0;
  for (int i = 7; i >= 0; --i) v = (v << 8) | static_cast<unsigned char>(s[at + static_cast<std::size_t>(i)]);
  return v;
}

class FoxgloveServerTest : public ::testing::Test {
 protected:
  void SetUp() override { startWith({}); }

  void startWith(FoxgloveOptions fo) {
    http_.reset();
    fox_.reset();
    metrics_ = std::make_unique<MetricsRegistry>();
    fox_ = std::make_unique<FoxgloveServer>(fo, metrics_.get());
    scene_ = fox_->advertise({"/scene", "json", "foxglove.SceneUpdate", R"({"type":"object"})", "jsonschema"});
    costs_ = fox_->advertise({"/costs", "json", "overstep.Costs", R"({"type":"object"})", "jsonschema"});
    HttpOptions o;
    o.port = 0;
    http_ = std::make_unique<HttpServer>(o, metrics_.get());
    http_->route("/hello", {"GET"}, [](const HttpRequest&) { return HttpResponse::text(200, "hello\n"); });
    http_->setUpgradeHandler(fox_.get());
    http_->setErrorSink([this](std::string_view m) {
      std::lock_guard lk(problems_mu_);
      problems_.emplace_back(m);
    });
    http_->start();
    port_ = http_->port();
  }

  void TearDown() override {
    http_.reset();  // the HTTP server first: it closes the WebSocket clients
    fox_.reset();
  }

  // Connects, reads serverInfo and advertise, subscribes to `channel` with `sub`.
  void connectAndSubscribe(WsClient& c, std::uint32_t channel, std::uint32_t sub) {
    ASSERT_EQ(c.connect(port_), "");
    ASSERT_TRUE(c.readOp("advertise"));
    ASSERT_TRUE(c.send(json{{"op", "subscribe"}, {"subscriptions", {{{"id", sub}, {"channelId", channel}}}}}.dump()));
    waitSubscribed(channel);
  }

  void waitSubscribed(std::uint32_t channel, bool want = true) {
    const auto end = t::SteadyClock::now() + Millis(3000);
    while (fox_->subscribed(channel) != want && t::SteadyClock::now() < end) {
      std::this_thread::sleep_for(Millis(2));
    }
    ASSERT_EQ(fox_->subscribed(channel), want);
  }

  std::unique_ptr<MetricsRegistry> metrics_;
  std::unique_ptr<FoxgloveServer> fox_;
  std::unique_ptr<HttpServer> http_;
  std::uint16_t port_ = 0;
  std::uint32_t scene_ = 0, costs_ = 0;
  std::mutex problems_mu_;
  std::vector<std::string> problems_;
};

TEST(FoxgloveHandshake, ChoosesAnOfferedSubprotocol) {
  EXPECT_EQ(chooseSubprotocol({"foxglove.websocket.v1"}), "foxglove.websocket.v1");
  EXPECT_EQ(chooseSubprotocol({"x, foxglove.sdk.v1"}), "foxglove.sdk.v1");
  EXPECT_EQ(chooseSubprotocol({"x", " foxglove.sdk.v1 ,y"}), "foxglove.sdk.v1");
  EXPECT_EQ(chooseSubprotocol({"foxglove.websocket.v2"}), "");
  EXPECT_EQ(chooseSubprotocol({}), "");
}

TEST(FoxgloveHandshake, OriginMustBeTheServersOwnHostOrListed) {
  EXPECT_TRUE(originAllowed("", "127.0.0.1:8080", {}));
  EXPECT_TRUE(originAllowed("http://127.0.0.1:8080", "127.0.0.1:8080", {}));
  EXPECT_TRUE(originAllowed("http://LOCALHOST:8080", "localhost:8080", {}));
  EXPECT_FALSE(originAllowed("http://evil.example", "127.0.0.1:8080", {}));
  EXPECT_FALSE(originAllowed("http://127.0.0.1:9090", "127.0.0.1:8080", {}));
  EXPECT_FALSE(originAllowed("null", "127.0.0.1:8080", {}));
  EXPECT_FALSE(originAllowed("file://", "127.0.0.1:8080", {}));
  EXPECT_TRUE(originAllowed("https://app.foxglove.dev", "127.0.0.1:8080", {"https://app.foxglove.dev"}));
  EXPECT_TRUE(originAllowed("http://anything", "h", {"*"}));
}

TEST_F(FoxgloveServerTest, EchoesEitherSubprotocolAndSendsServerInfoThenAdvertise) {
  for (const std::string proto : {"foxglove.websocket.v1", "foxglove.sdk.v1"}) {
    WsClient c;
    std::string chosen;
    ASSERT_EQ(c.connect(port_, proto, "", &chosen), "");
    EXPECT_EQ(chosen, proto);
    auto f = c.read();
    ASSERT_TRUE(f && f->text);
    const json info = json::parse(f->data);
    EXPECT_EQ(info["op"], "serverInfo");
    EXPECT_EQ(info["name"], "overstep");
    EXPECT_TRUE(info["capabilities"].is_array());
    EXPECT_TRUE(info["sessionId"].is_string());
    f = c.read();
    ASSERT_TRUE(f && f->text);
    const json adv = json::parse(f->data);
    ASSERT_EQ(adv["op"], "advertise");
    ASSERT_EQ(adv["channels"].size(), 2u);
    EXPECT_EQ(adv["channels"][0]["id"], scene_);
    EXPECT_EQ(adv["channels"][0]["topic"], "/scene");
    EXPECT_EQ(adv["channels"][0]["encoding"], "json");
    EXPECT_EQ(adv["channels"][0]["schemaName"], "foxglove.SceneUpdate");
    EXPECT_EQ(adv["channels"][0]["schemaEncoding"], "jsonschema");
    EXPECT_EQ(adv["channels"][0]["schema"], R"({"type":"object"})");
  }
  // Plain HTTP still works on the same port.
  EXPECT_EQ(t::get(port_, "/hello").status, 200);
}

TEST_F(FoxgloveServerTest, RefusesAHandshakeWithoutTheSubprotocol) {
  WsClient c;
  EXPECT_NE(c.connect(port_, "json"), "");
  EXPECT_EQ(c.handshakeStatus(), 400u);
  WsClient d;
  EXPECT_NE(d.connect(port_, ""), "");
  EXPECT_EQ(d.handshakeStatus(), 400u);
  EXPECT_EQ(fox_->stats().clients, 0u);
  EXPECT_EQ(fox_->stats().rejected, 2u);
}

TEST_F(FoxgloveServerTest, RefusesAPageFromAnotherSite) {
  WsClient evil;
  EXPECT_NE(evil.connect(port_, std::string(kFoxgloveSubprotocol), "http://evil.example"), "");
  EXPECT_EQ(evil.handshakeStatus(), 403u);
  WsClient own;
  EXPECT_EQ(own.connect(port_, std::string(kFoxgloveSubprotocol), "http://127.0.0.1:" + std::to_string(port_)), "");
}

TEST_F(FoxgloveServerTest, RefusesClientsBeyondTheLimit) {
  FoxgloveOptions o;
  o.max_clients = 2;
  startWith(o);
  WsClient a, b, c;
  ASSERT_EQ(a.connect(port_), "");
  ASSERT_EQ(b.connect(port_), "");
  EXPECT_NE(c.connect(port_), "");
  EXPECT_EQ(c.handshakeStatus(), 503u);
}

TEST_F(FoxgloveServerTest, MessageDataCarriesTheSubscriptionIdTimestampAndPayload) {
  WsClient c;
  connectAndSubscribe(c, costs_, 77);
  fox_->publish(scene_, 1, "not subscribed");
  fox_->publish(costs_, 1234567890123ull, R"({"L_y":1.5})");
  auto b = c.readBinary();
  ASSERT_TRUE(b);
  ASSERT_EQ(b->size(), 13u + 11u);
  EXPECT_EQ(static_cast<unsigned char>((*b)[0]), 0x01);
  EXPECT_EQ(le32(*b, 1), 77u);
  EXPECT_EQ(le64(*b, 5), 1234567890123ull);
  EXPECT_EQ(b->substr(13), R"({"L_y":1.5})");

  // Unsubscribed: nothing more arrives on that channel.
  ASSERT_TRUE(c.send(R"({"op":"unsubscribe","subscriptionIds":[77]})"));
  waitSubscribed(costs_, false);
  fox_->publish(costs_, 2, "x");
  EXPECT_FALSE(fox_->subscribed(costs_));
}

TEST_F(FoxgloveServerTest, ChannelsAdvertisedLaterAndUnadvertisedReachConnectedClients) {
  WsClient c;
  connectAndSubscribe(c, scene_, 1);
  const auto id = fox_->advertise({"/late", "json", "overstep.Late", R"({"type":"object"})", "jsonschema"});
  auto adv = c.readOp("advertise");
  ASSERT_TRUE(adv);
  ASSERT_EQ((*adv)["channels"].size(), 1u);
  EXPECT_EQ((*adv)["channels"][0]["id"], id);
  fox_->unadvertise(scene_);
  auto un = c.readOp("unadvertise");
  ASSERT_TRUE(un);
  EXPECT_EQ((*un)["channelIds"], json::array({scene_}));
  EXPECT_FALSE(fox_->subscribed(scene_));
}

TEST_F(FoxgloveServerTest, HostileOpsAnswerAStatusAndKeepTheConnection) {
  WsClient c;
  ASSERT_EQ(c.connect(port_), "");
  ASSERT_TRUE(c.readOp("advertise"));
  const std::vector<std::string> bad = {
      "{not json",
      "[1,2,3]",
      R"({"op":42})",
      R"({"nop":"subscribe"})",
      R"({"op":"subscribe"})",
      R"({"op":"subscribe","subscriptions":[{"id":-1,"channelId":1}]})",
      R"({"op":"subscribe","subscriptions":[{"id":1,"channelId":99999}]})",
      R"({"op":"subscribe","subscriptions":[{"id":1,"channelId":1.5}]})",
      R"({"op":"unsubscribe","subscriptionIds":[12345]})",
      R"({"op":"unsubscribe","subscriptionIds":"all"})",
      R"({"op":"advertise","channels":[]})",
      R"({"op":"setParameters","parameters":[]})",
      R"({"op":"callService"})",
      std::string(1000, '{'),
  };
  for (const auto& m : bad) {
    ASSERT_TRUE(c.send(m)) << m;
    auto st = c.readOp("status");
    ASSERT_TRUE(st) << m;
    EXPECT_GE((*st)["level"].get<int>(), 1) << m;
    EXPECT_FALSE((*st)["message"].get<std::string>().empty()) << m;
  }
  ASSERT_TRUE(c.send(std::string("\x01\0\0\0\0", 5), false));
  auto st = c.readOp("status");
  ASSERT_TRUE(st);
  EXPECT_EQ((*st)["level"], 2);
  // Duplicate subscription ids and channels are refused, the first subscription stays.
  ASSERT_TRUE(c.send(json{{"op", "subscribe"}, {"subscriptions", {{{"id", 5}, {"channelId", scene_}}}}}.dump()));
  ASSERT_TRUE(c.send(json{{"op", "subscribe"}, {"subscriptions", {{{"id", 5}, {"channelId", costs_}}}}}.dump()));
  ASSERT_TRUE(c.readOp("status"));
  ASSERT_TRUE(c.send(json{{"op", "subscribe"}, {"subscriptions", {{{"id", 6}, {"channelId", scene_}}}}}.dump()));
  ASSERT_TRUE(c.readOp("status"));
  // Still served.
  waitSubscribed(scene_);
  fox_->publish(scene_, 9, "{}");
  auto b = c.readBinary();
  ASSERT_TRUE(b);
  EXPECT_EQ(le32(*b, 1), 5u);
  EXPECT_FALSE(fox_->subscribed(costs_));
}

TEST_F(FoxgloveServerTest, AHugeFrameClosesTheConnection) {
  WsClient c;
  ASSERT_EQ(c.connect(port_), "");
  ASSERT_TRUE(c.readOp("advertise"));
  c.send(std::string(1u << 20, 'x'));
  // The server answers with a close frame (1009) and closes: the client's read ends with `closed`,
  // or its write of the rest of the frame fails first (broken pipe / reset).
  for (int i = 0; i < 10; ++i) {
    if (!c.read(Millis(3000))) break;
  }
  const auto e = c.error();
  // (operation_aborted: the client's pending read was cancelled as the socket closed under it —
  // seen once in a full run; the server-side count below is what proves the close)
  EXPECT_TRUE(e == websocket::error::closed || e == asio::error::broken_pipe || e == asio::error::connection_reset ||
              e == asio::error::eof || e == asio::error::operation_aborted)
      << e.message();
  const auto end = t::SteadyClock::now() + Millis(3000);
  while (fox_->stats().clients != 0 && t::SteadyClock::now() < end) std::this_thread::sleep_for(Millis(5));
  EXPECT_EQ(fox_->stats().clients, 0u);
}

TEST_F(FoxgloveServerTest, ASlowReaderLosesOldMessagesNotMemoryAndOthersKeepUp) {
  FoxgloveOptions o;
  o.queue_bytes = 256u << 10;
  o.write_stall = Millis(1500);
  startWith(o);
  WsClient slow, fast;
  connectAndSubscribe(slow, scene_, 1);
  // The slow client stops reading; shrink its receive buffer so the kernel cannot hide that.
  slow.socket().set_option(asio::socket_base::receive_buffer_size(4096));
  connectAndSubscribe(fast, scene_, 2);

  const std::string payload(16u << 10, 'p');
  std::size_t max_queued = 0;
  int received = 0;
  for (int i = 0; i < 1000; ++i) {  // 16 MB in all
    fox_->publish(scene_, static_cast<std::uint64_t>(i), payload);
    max_queued = std::max(max_queued, fox_->stats().queued_bytes);
    if (i % 4 == 3) {
      while (auto b = fast.readBinary(Millis(20))) {
        ++received;
        if (received % 64 == 0) break;
      }
    }
  }
  // Both clients' queues are bounded (the fast one may hold up to its bound too).
  EXPECT_LE(max_queued, 2 * (o.queue_bytes + payload.size() + 13));
  EXPECT_GT(fox_->stats().messages_dropped, 0u);
  // The fast client got a fair share of the stream.
  while (fast.readBinary(Millis(200))) ++received;
  EXPECT_GT(received, 100);
  // The slow client is disconnected once its write stalls for write_stall.
  const auto end = t::SteadyClock::now() + Millis(5000);
  while (fox_->stats().clients != 1 && t::SteadyClock::now() < end) std::this_thread::sleep_for(Millis(20));
  EXPECT_EQ(fox_->stats().clients, 1u);
}

TEST_F(FoxgloveServerTest, ABusyChannelDoesNotStarveAQuietOneOfASlowClient) {
  FoxgloveOptions o;
  o.queue_per_channel = 2;
  // The client reads only after 800 publications; on a slow build (ThreadSanitizer) those take
  // longer than the default write_stall, which would disconnect it — not what this test is about.
  o.write_stall = std::chrono::seconds(300);
  startWith(o);
  WsClient c;
  connectAndSubscribe(c, scene_, 1);
  ASSERT_TRUE(c.send(json{{"op", "subscribe"}, {"subscriptions", {{{"id", 2}, {"channelId", costs_}}}}}.dump()));
  waitSubscribed(costs_);
  c.socket().set_option(asio::socket_base::receive_buffer_size(4096));
  const std::string big(64u << 10, 'b');
  for (int i = 0; i < 400; ++i) fox_->publish(scene_, static_cast<std::uint64_t>(i), big);  // 25 MB
  fox_->publish(costs_, 7, "{\"quiet\":1}");
  for (int i = 400; i < 800; ++i) fox_->publish(scene_, static_cast<std::uint64_t>(i), big);
  EXPECT_GT(fox_->stats().messages_dropped, 0u);
  bool quiet = false;
  for (int n = 0; n < 1000 && !quiet; ++n) {
    auto b = c.readBinary(Millis(2000));
    if (!b) break;
    quiet = le32(*b, 1) == 2u && b->substr(13) == "{\"quiet\":1}";
  }
  EXPECT_TRUE(quiet);
}

TEST_F(FoxgloveServerTest, StopClosesOpenWebSockets) {
  WsClient c;
  connectAndSubscribe(c, scene_, 1);
  http_->stop();
  // Closed by the server, not cut off by stopping the io_context after the grace period.
  std::lock_guard lk(problems_mu_);
  EXPECT_TRUE(problems_.empty()) << problems_.front();
  EXPECT_FALSE(c.read(Millis(1000)));
}

}  // namespace

// The sessions' parser of client messages (parseFoxgloveClientMessage, also fuzz/fuzz_foxglove.cpp):
// well-formed entries are kept in order, every bad one is a problem of its own, the rest of the
// message still applies; nothing a client sends throws.
TEST(FoxgloveClientMessage, SubscribeKeepsTheGoodEntriesAndNamesTheBadOnes) {
  const auto m = parseFoxgloveClientMessage(
      R"({"op":"subscribe","subscriptions":[{"id":1,"channelId":2},{"id":-1,"channelId":2},)"
      R"({"id":4294967296,"channelId":1},{"id":3},"x",{"id":4294967295,"channelId":0}]})");
  EXPECT_EQ(m.op, FoxgloveClientMessage::Op::Subscribe);
  ASSERT_EQ(m.subscriptions.size(), 2u);
  EXPECT_EQ(m.subscriptions[0].id, 1u);
  EXPECT_EQ(m.subscriptions[0].channel, 2u);
  EXPECT_EQ(m.subscriptions[1].id, 4294967295u);
  EXPECT_EQ(m.subscriptions[1].channel, 0u);
  EXPECT_EQ(m.problems.size(), 4u);
  for (const auto& p : m.problems) EXPECT_NE(p.find("unsigned 32-bit"), std::string::npos) << p;
}

TEST(FoxgloveClientMessage, UnsubscribeUnsupportedAndInvalid) {
  auto m = parseFoxgloveClientMessage(R"({"op":"unsubscribe","subscriptionIds":[7,1.5,8]})");
  EXPECT_EQ(m.op, FoxgloveClientMessage::Op::Unsubscribe);
  EXPECT_EQ(m.subscription_ids, (std::vector<std::uint32_t>{7, 8}));
  EXPECT_EQ(m.problems.size(), 1u);
  m = parseFoxgloveClientMessage(R"({"op":"unsubscribe","subscriptionIds":"all"})");
  EXPECT_EQ(m.op, FoxgloveClientMessage::Op::Invalid);
  ASSERT_EQ(m.problems.size(), 1u);
  m = parseFoxgloveClientMessage(R"({"op":"fetchAsset","uri":"x"})");
  EXPECT_EQ(m.op, FoxgloveClientMessage::Op::Unsupported);
  ASSERT_EQ(m.problems.size(), 1u);
  EXPECT_NE(m.problems[0].find("needs a capability"), std::string::npos);
  m = parseFoxgloveClientMessage(R"({"op":")" + std::string(5000, 'z') + R"("})");
  EXPECT_EQ(m.op, FoxgloveClientMessage::Op::Unsupported);
  ASSERT_EQ(m.problems.size(), 1u);
  EXPECT_LT(m.problems[0].size(), 100u);  // the client's text is cut, not echoed in full
  for (const std::string& bad : {std::string("{not json"), std::string("[1]"), std::string(R"({"op":1})"),
                                std::string(), std::string("\xff\xfe", 2), std::string(100000, '[')}) {
    m = parseFoxgloveClientMessage(bad);
    EXPECT_EQ(m.op, FoxgloveClientMessage::Op::Invalid) << bad.substr(0, 20);
    EXPECT_EQ(m.problems.size(), 1u);
  }
}
