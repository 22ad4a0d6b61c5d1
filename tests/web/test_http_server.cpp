#include <gtest/gtest.h>

#include <atomic>
#include <filesystem>
#include <thread>

#include "overstep/web/http_server.hpp"
#include "overstep/web/metrics.hpp"
#include "web/test_http.hpp"

using namespace overstep::web;
namespace t = overstep::testing;
using t::Millis;

namespace {

class HttpServerTest : public ::testing::Test {
 protected:
  void SetUp() override { startWith({}); }

  void startWith(HttpLimits limits) {
    server_.reset();
    HttpOptions o;
    o.port = 0;  // a free port
    if (limits.idle_timeout == HttpLimits{}.idle_timeout) limits.idle_timeout = Millis(300);
    o.limits = limits;
    server_ = std::make_unique<HttpServer>(o, &metrics_);
    server_->route("/hello", {"GET"}, [](const HttpRequest& r) {
      return HttpResponse::text(200, "hello " + r.query + "\n");
    });
    server_->route("/submit", {"POST"}, [](const HttpRequest& r) {
      return HttpResponse::text(200, "got " + std::to_string(r.body.size()) + "\n");
    });
    server_->route("/throws", {"GET"}, [](const HttpRequest&) -> HttpResponse {
      throw std::runtime_error("boom");
    });
    server_->start();
    port_ = server_->port();
    ASSERT_NE(port_, 0);
  }

  // Sends raw bytes on a fresh connection and reads until the server closes (bounded).
  t::ReadResult rawExchange(const std::string& bytes, Millis timeout = Millis(3000)) {
    t::Socket s = t::connectLocal(port_);
    EXPECT_TRUE(s.valid());
    t::sendAll(s, bytes);
    return t::readToClose(s, timeout);
  }

  MetricsRegistry metrics_;
  std::unique_ptr<HttpServer> server_;
  std::uint16_t port_ = 0;
};

}  // namespace

TEST_F(HttpServerTest, ServesARoute) {
  const auto r = t::get(port_, "/hello?name=x");
  EXPECT_EQ(r.status, 200);
  EXPECT_EQ(r.body, "hello name=x\n");
  EXPECT_EQ(r.headers.at("content-type"), "text/plain; charset=utf-8");
}

TEST_F(HttpServerTest, HeadAnswersWithoutBody) {
  const auto r = t::request(port_, "HEAD", "/hello");
  EXPECT_EQ(r.status, 200);
  EXPECT_EQ(r.headers.at("content-length"), "7");
  EXPECT_EQ(r.raw.substr(r.raw.find("\r\n\r\n") + 4), "");
}

TEST_F(HttpServerTest, KeepAliveServesSeveralRequestsOnOneConnection) {
  t::Socket s = t::connectLocal(port_);
  ASSERT_TRUE(s.valid());
  for (int i = 0; i < 3; ++i) {
    ASSERT_TRUE(t::sendAll(s, "GET /hello HTTP/1.1\r\nHost: x\r\n\r\n"));
    const auto rr = t::readUntil(s, Millis(3000), t::completeReply);
    const auto r = t::parseReply(rr.data);
    ASSERT_TRUE(r) << rr.data;
    EXPECT_EQ(r->status, 200);
    EXPECT_FALSE(rr.closed);
  }
}

TEST_F(HttpServerTest, UnknownPathIs404) {
  const auto r = t::get(port_, "/nope");
  EXPECT_EQ(r.status, 404);
}

TEST_F(HttpServerTest, WrongMethodIs405WithAllow) {
  auto r = t::request(port_, "POST", "/hello");
  EXPECT_EQ(r.status, 405);
  EXPECT_EQ(r.headers.at("allow"), "GET, HEAD");
  r = t::request(port_, "DELETE", "/hello");
  EXPECT_EQ(r.status, 405);
  r = t::get(port_, "/submit");
  EXPECT_EQ(r.status, 405);
  EXPECT_EQ(r.headers.at("allow"), "POST");
}

TEST_F(HttpServerTest, MalformedRequestLinesAre400AndClosed) {
  for (const std::string bad : {"GARBAGE\r\n\r\n", "GET /hello HTTP/9\r\n\r\n",
                                "GET /hello HTTP/1.1 extra\r\n\r\n", "G(T /hello HTTP/1.1\r\n\r\n",
                                "GET /hello HTTP/1.1\r\nBad Header\r\n\r\n"}) {
    const auto rr = rawExchange(bad);
    const auto r = t::parseReply(rr.data);
    ASSERT_TRUE(r) << "no answer to " << bad << ": " << rr.data;
    EXPECT_EQ(r->status, 400) << bad;
    EXPECT_TRUE(rr.closed) << bad;
  }
}

TEST_F(HttpServerTest, OversizedHeadersAre431AndClosed) {
  const std::string big = "GET /hello HTTP/1.1\r\nHost: x\r\nX-Big: " + std::string(20 * 1024, 'a') +
                          "\r\n\r\n";
  const auto rr = rawExchange(big);
  const auto r = t::parseReply(rr.data);
  ASSERT_TRUE(r) << rr.data.substr(0, 200);
  EXPECT_EQ(r->status, 431);
  EXPECT_TRUE(rr.closed);
  // Many header fields that add up to more than 16 KiB are caught the same way.
  std::string many = "GET /hello HTTP/1.1\r\nHost: x\r\n";
  for (int i = 0; i < 400; ++i) many += "X-Field-" + std::to_string(i) + ": " + std::string(40, 'b') + "\r\n";
  many += "\r\n";
  const auto r2 = t::parseReply(rawExchange(many).data);
  ASSERT_TRUE(r2);
  EXPECT_EQ(r2->status, 431);
}

TEST_F(HttpServerTest, HeadersJustBelowTheLimitAreServed) {
  const std::string ok = "GET /hello HTTP/1.1\r\nHost: x\r\nConnection: close\r\nX-Big: " +
                         std::string(15 * 1024, 'a') + "\r\n\r\n";
  const auto r = t::parseReply(rawExchange(ok).data);
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 200);
}

TEST_F(HttpServerTest, OversizedBodyIs413) {
  const std::string req = "POST /submit HTTP/1.1\r\nHost: x\r\nContent-Length: 100000\r\n\r\n" +
                          std::string(100000, 'x');
  const auto r = t::parseReply(rawExchange(req).data);
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 413);
  const std::string small = "POST /submit HTTP/1.1\r\nHost: x\r\nConnection: close\r\n"
                            "Content-Length: 5\r\n\r\nhello";
  const auto r2 = t::parseReply(rawExchange(small).data);
  ASSERT_TRUE(r2);
  EXPECT_EQ(r2->status, 200);
  EXPECT_EQ(r2->body, "got 5\n");
}

TEST_F(HttpServerTest, HandlerExceptionIs500) {
  const auto r = t::get(port_, "/throws");
  EXPECT_EQ(r.status, 500);
  EXPECT_NE(r.body.find("boom"), std::string::npos);
  EXPECT_EQ(t::get(port_, "/hello").status, 200);
}

// A client that connects and sends nothing, and one that sends half a request, are closed after the
// idle timeout (300 ms here) while other clients are served throughout.
TEST_F(HttpServerTest, IdleAndSlowClientsAreClosedWhileOthersAreServed) {
  t::Socket idle = t::connectLocal(port_);
  t::Socket slow = t::connectLocal(port_);
  ASSERT_TRUE(idle.valid() && slow.valid());
  ASSERT_TRUE(t::sendAll(slow, "GET /hello HTTP/1.1\r\nHost:"));
  bool idle_closed = false, slow_closed = false;
  int served = 0, failed = 0;
  const auto deadline = t::SteadyClock::now() + std::chrono::seconds(10);
  while ((!idle_closed || !slow_closed) && t::SteadyClock::now() < deadline) {
    const auto r = t::get(port_, "/hello");
    (r.status == 200 ? served : failed)++;
    if (!idle_closed) idle_closed = t::readToClose(idle, Millis(20)).closed;
    if (!slow_closed) slow_closed = t::readToClose(slow, Millis(20)).closed;
  }
  EXPECT_TRUE(idle_closed);
  EXPECT_TRUE(slow_closed);
  EXPECT_GT(served, 0);
  EXPECT_EQ(failed, 0);
  // Beast's timer closes the socket before the read handler runs and counts the timeout, so the
  // client can see the close a moment before the counter moves: wait for it, bounded.
  const auto count_deadline = t::SteadyClock::now() + std::chrono::seconds(2);
  while (metrics_.counter("overstep_http_timeouts_total", "").value() < 2u &&
         t::SteadyClock::now() < count_deadline) {
    std::this_thread::sleep_for(Millis(5));
  }
  EXPECT_GE(metrics_.counter("overstep_http_timeouts_total", "").value(), 2u);
}

TEST_F(HttpServerTest, ManyConcurrentClients) {
  constexpr int kThreads = 16, kEach = 10;
  std::atomic<int> ok{0};
  std::vector<std::thread> ts;
  for (int i = 0; i < kThreads; ++i) {
    ts.emplace_back([&] {
      for (int j = 0; j < kEach; ++j) {
        if (t::get(port_, "/hello").status == 200) ++ok;
      }
    });
  }
  for (auto& th : ts) th.join();
  EXPECT_EQ(ok.load(), kThreads * kEach);
}

namespace {
// Open descriptors of this process.
int openFds() {
  int n = 0;
  for ([[maybe_unused]] const auto& e : std::filesystem::directory_iterator("/proc/self/fd")) ++n;
  return n;
}
// The server closed `s` (EOF or reset) within the timeout.
bool closedByServer(const t::Socket& s, Millis timeout = Millis(3000)) { return t::readToClose(s, timeout).closed; }
bool served(const t::Socket& s) {
  if (!t::sendAll(s, "GET /hello HTTP/1.1\r\nHost: x\r\n\r\n")) return false;
  const auto r = t::parseReply(t::readUntil(s, Millis(3000), t::completeReply).data);
  return r && r->status == 200;
}
}  // namespace

// At max_connections the longest-waiting idle connection yields its slot: a new client (a
// liveness probe) is served at once instead of waiting for the idle timeout.
TEST_F(HttpServerTest, AtTheLimitTheLongestIdleConnectionYields) {
  HttpLimits l;
  l.max_connections = 2;
  l.idle_timeout = Millis(60000);
  startWith(l);
  t::Socket a = t::connectLocal(port_), b = t::connectLocal(port_);
  ASSERT_TRUE(served(a));  // both accepted and kept alive; a has waited longer since
  ASSERT_TRUE(served(b));
  t::Socket c = t::connectLocal(port_);
  EXPECT_TRUE(served(c));
  EXPECT_TRUE(closedByServer(a));
  EXPECT_TRUE(served(b));  // b was not the victim
  EXPECT_GE(metrics_.counter("overstep_http_connections_evicted_total", "").value(), 1u);
  EXPECT_EQ(metrics_.counter("overstep_http_connections_rejected_total", "").value(), 0u);
}

// Waiting connections yield in the order they began to wait, whether idle or trickling a header:
// first the idle one, then the slow one; the probes that made room are served.
TEST_F(HttpServerTest, WaitingConnectionsYieldLongestWaitingFirst) {
  HttpLimits l;
  l.max_connections = 2;
  l.idle_timeout = Millis(60000);
  l.header_timeout = Millis(60000);
  startWith(l);
  t::Socket idle = t::connectLocal(port_);
  std::this_thread::sleep_for(Millis(50));
  t::Socket slow = t::connectLocal(port_);
  ASSERT_TRUE(t::sendAll(slow, "GET /hello HTTP/1.1\r\nHo"));
  std::this_thread::sleep_for(Millis(50));
  t::Socket probe1 = t::connectLocal(port_);
  EXPECT_TRUE(served(probe1));
  EXPECT_TRUE(closedByServer(idle));
  // The slow one is still open: it may finish its request.
  ASSERT_TRUE(t::sendAll(slow, "st: x\r\n"));
  std::this_thread::sleep_for(Millis(50));
  // probe1 is idle again since its answer, later than slow began its request: slow yields next.
  t::Socket probe2 = t::connectLocal(port_);
  EXPECT_TRUE(served(probe2));
  EXPECT_TRUE(closedByServer(slow));
  EXPECT_TRUE(served(probe1));
}

// Connections being answered are never evicted; when every connection is, the new one is closed at
// accept, and once they are done new clients are served again.
TEST_F(HttpServerTest, ConnectionsBeingAnsweredAreNotEvicted) {
  HttpLimits l;
  l.max_connections = 2;
  l.idle_timeout = Millis(5000);
  startWith(l);
  // Handlers are registered before start: a second server with a large route.
  server_.reset();
  HttpOptions o;
  o.port = 0;
  o.limits = l;
  server_ = std::make_unique<HttpServer>(o, &metrics_);
  const std::string big(16u << 20, 'x');  // more than the socket buffers hold (the clients' are small)
  server_->route("/big", {"GET"}, [&big](const HttpRequest&) { return HttpResponse::text(200, big); });
  server_->route("/hello", {"GET"}, [](const HttpRequest&) { return HttpResponse::text(200, "hello\n"); });
  server_->start();
  port_ = server_->port();
  t::Socket a = t::connectLocal(port_), b = t::connectLocal(port_);
  for (auto* s : {&a, &b}) {
    const int small = 4096;  // no receive-buffer autotuning: the answer cannot be absorbed
    ::setsockopt(s->fd(), SOL_SOCKET, SO_RCVBUF, &small, sizeof small);
    ASSERT_TRUE(t::sendAll(*s, "GET /big HTTP/1.1\r\nHost: x\r\n\r\n"));  // never read
  }
  std::this_thread::sleep_for(Millis(500));  // both are answering (writes blocked)
  t::Socket c = t::connectLocal(port_);
  t::sendAll(c, "GET /hello HTTP/1.1\r\nHost: x\r\n\r\n");
  const auto rc = t::readToClose(c, Millis(4500));  // before the answers' own 5 s write deadline
  EXPECT_TRUE(rc.closed);
  EXPECT_FALSE(t::parseReply(rc.data));
  EXPECT_GE(metrics_.counter("overstep_http_connections_rejected_total", "").value(), 1u);
  a.reset();
  b.reset();
  int status = 0;
  const auto deadline = t::SteadyClock::now() + std::chrono::seconds(5);
  while (status != 200 && t::SteadyClock::now() < deadline) status = t::get(port_, "/hello").status;
  EXPECT_EQ(status, 200);
}

// One peer address cannot take more than max_connections_per_address: its own oldest waiting
// connection yields, the other address's connections stay.
TEST_F(HttpServerTest, PerAddressCapEvictsOnlyThatAddress) {
  HttpLimits l;
  l.max_connections = 8;
  l.max_connections_per_address = 3;
  l.idle_timeout = Millis(60000);
  startWith(l);
  t::Socket other = t::connectLocal(port_, "127.0.0.1");
  ASSERT_TRUE(served(other));
  std::vector<t::Socket> hog;
  for (int i = 0; i < 3; ++i) {
    hog.push_back(t::connectLocal(port_, "127.0.0.2"));
    ASSERT_TRUE(hog.back().valid());
    ASSERT_TRUE(served(hog.back()));  // accepted, in order
  }
  t::Socket fourth = t::connectLocal(port_, "127.0.0.2");
  ASSERT_TRUE(served(fourth));
  EXPECT_TRUE(closedByServer(hog[0]));
  EXPECT_TRUE(served(hog[1]));
  EXPECT_TRUE(served(other));  // the other address kept its connection
}

// 100 idle connections (more than max_connections = 64) and 100 that trickle a header: /healthz
// is answered at once, every time, and the slow ones are closed by the header timeout.
TEST_F(HttpServerTest, IdleAndSlowCrowdsCannotLockOutAProbe) {
  HttpLimits l;
  l.idle_timeout = Millis(60000);
  l.header_timeout = Millis(1500);
  l.max_connections_per_address = 0;  // all from 127.0.0.1: the total cap is what is tested
  startWith(l);
  server_.reset();
  HttpOptions o;
  o.port = 0;
  o.limits = l;
  server_ = std::make_unique<HttpServer>(o, &metrics_);
  server_->route("/healthz", {"GET"}, [](const HttpRequest&) { return HttpResponse::text(200, "ok\n"); });
  server_->start();
  port_ = server_->port();
  std::vector<t::Socket> crowd;
  for (int i = 0; i < 100; ++i) crowd.push_back(t::connectLocal(port_));
  for (int i = 0; i < 100; ++i) {
    crowd.push_back(t::connectLocal(port_));
    t::sendAll(crowd.back(), "GET /healthz HTTP/1.1\r\nX-Slow: ");
  }
  for (int i = 0; i < 20; ++i) {
    const auto r = t::get(port_, "/healthz", Millis(1000));
    EXPECT_EQ(r.status, 200) << "probe " << i;
  }
  // The header timeout closes every trickling client that was not evicted yet.
  int slow_closed = 0;
  for (int i = 100; i < 200; ++i) slow_closed += closedByServer(crowd[static_cast<std::size_t>(i)], Millis(4000)) ? 1 : 0;
  EXPECT_EQ(slow_closed, 100);
}

// 10 000 connections, served, idle-evicted or closed by the client in every phase: afterwards the
// server holds no more descriptors than before.
TEST_F(HttpServerTest, NoDescriptorLeakAfterTenThousandConnections) {
  HttpLimits l;
  l.max_connections = 16;
  l.idle_timeout = Millis(200);
  l.header_timeout = Millis(200);
  startWith(l);
  const int before = openFds();
  for (int i = 0; i < 10000; ++i) {
    t::Socket s = t::connectLocal(port_);
    ASSERT_TRUE(s.valid()) << i;
    switch (i % 4) {
      case 0: served(s); break;                                   // a request, then client close
      case 1: break;                                              // connect and leave
      case 2: t::sendAll(s, "GET /hello HTTP/1.1\r\nHo"); break;  // half a request, then leave
      case 3: t::sendAll(s, "BAD\r\n\r\n"); t::readToClose(s, Millis(1000)); break;  // 400
    }
  }
  // The server notices the last closes within its timeouts.
  const auto deadline = t::SteadyClock::now() + std::chrono::seconds(5);
  while (openFds() > before && t::SteadyClock::now() < deadline) std::this_thread::sleep_for(Millis(20));
  EXPECT_LE(openFds(), before);
  EXPECT_EQ(t::get(port_, "/hello").status, 200);
}

TEST_F(HttpServerTest, LimitsChangeWhileRunning) {
  HttpLimits l = server_->limits();
  l.header_bytes = 2048;
  server_->setLimits(l);
  const std::string req = "GET /hello HTTP/1.1\r\nHost: x\r\nX-Big: " + std::string(4096, 'a') +
                          "\r\n\r\n";
  const auto r = t::parseReply(rawExchange(req).data);
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 431);
  EXPECT_EQ(server_->limits().header_bytes, 2048u);
}

TEST_F(HttpServerTest, CountsResponsesByStatusCode) {
  t::get(port_, "/hello");
  t::get(port_, "/nope");
  t::request(port_, "POST", "/hello");
  rawExchange("GARBAGE\r\n\r\n");
  const auto e = t::parseExposition(metrics_.render());
  ASSERT_TRUE(e.errors.empty()) << e.errors.front();
  EXPECT_GE(e.value("overstep_http_requests_total", {{"code", "200"}}), 1);
  EXPECT_GE(e.value("overstep_http_requests_total", {{"code", "404"}}), 1);
  EXPECT_GE(e.value("overstep_http_requests_total", {{"code", "405"}}), 1);
  EXPECT_GE(e.value("overstep_http_requests_total", {{"code", "400"}}), 1);
}

TEST_F(HttpServerTest, PortInUseIsAClearError) {
  HttpOptions o;
  o.port = port_;
  HttpServer second(o);
  try {
    second.start();
    FAIL() << "second server on the same port started";
  } catch (const HttpError& e) {
    EXPECT_NE(std::string(e.what()).find("already in use"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find(std::to_string(port_)), std::string::npos) << e.what();
  }
  EXPECT_EQ(t::get(port_, "/hello").status, 200);  // the first keeps serving
}

TEST(HttpServer, InvalidAddressIsAClearError) {
  HttpOptions o;
  o.address = "not-an-address";
  o.port = 0;
  HttpServer s(o);
  EXPECT_THROW(s.start(), HttpError);
}

TEST(HttpServer, StopsPromptlyWithOpenConnections) {
  HttpOptions o;
  o.port = 0;
  o.limits.idle_timeout = std::chrono::seconds(60);
  HttpServer s(o);
  s.route("/x", {"GET"}, [](const HttpRequest&) { return HttpResponse::text(200, "x"); });
  s.start();
  std::vector<t::Socket> open;
  for (int i = 0; i < 8; ++i) open.push_back(t::connectLocal(s.port()));
  t::sendAll(open[0], "GET /x HTTP/1.1\r\nHost:");  // one mid-request
  s.stop();
  EXPECT_FALSE(s.running());
  for (auto& c : open) EXPECT_TRUE(t::readToClose(c, Millis(3000)).closed);
}

// Regression (fuzz_http): bytes that are only the start of a request — here what follows a
// complete request on a kept-alive connection — are "need more", not an endless loop.
TEST(HttpParse, PartialRequestAfterACompleteOneNeedsMore) {
  const std::string bytes = "POST /submit?x=1 HTTP/1.1\r\nHost: x\r\noCntent-Length: 5\r\n\r\nhello";
  overstep::web::HttpLimits limits;
  overstep::web::HttpRequest r;
  std::size_t used = 0;
  ASSERT_EQ(overstep::web::parseRequest(bytes, limits, r, &used), 0u);  // the POST without a body
  EXPECT_EQ(r.path, "/submit");
  EXPECT_TRUE(r.body.empty());
  const std::string rest = bytes.substr(used);
  EXPECT_EQ(rest, "hello");
  overstep::web::HttpRequest next;
  std::size_t used_next = 0;
  EXPECT_EQ(overstep::web::parseRequest(rest, limits, next, &used_next), 1u);  // need more
  EXPECT_EQ(used_next, 0u);
}

// Regression (fuzz_http): a chunk announced longer than the bytes that follow is "need more".
TEST(HttpParse, ShortChunkNeedsMore) {
  const std::string bytes = "POST ?/ HTTP/1.1\r\nHost: x\r\nTransfer-Encoding: chunked\r\n\r\n5\r\n\r\n";
  overstep::web::HttpLimits limits;
  overstep::web::HttpRequest r;
  std::size_t used = 0;
  EXPECT_EQ(overstep::web::parseRequest(bytes, limits, r, &used), 1u);
}
