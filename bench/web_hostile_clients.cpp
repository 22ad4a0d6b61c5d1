// /metrics under hostile clients: the real HttpServer on loopback with a registry of the size
// overstepd exports, while N connections are held open by slow clients that trickle a request
// header one byte every 100 ms (slowloris) and re-connect as soon as the server closes them.
// Each iteration is one probe: connect, GET /metrics, read the whole answer, close. Reports the
// probes per second and the latency quantiles (p50, p99, max) as counters.
//   bench_web_hostile_clients [--benchmark_min_time=5s]
#include <benchmark/benchmark.h>

#include <arpa/inet.h>
#include <errno.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstring>
#include <string>
#include <thread>
#include <vector>

#include "overstep/web/http_server.hpp"
#include "overstep/web/metrics.hpp"

using namespace overstep::web;
using Clock = std::chrono::steady_clock;

namespace {

int connectTo(std::uint16_t port, bool nonblocking) {
  const int fd = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
  if (fd < 0) return -1;
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  a.sin_port = htons(port);
  if (::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) {
    ::close(fd);
    return -1;
  }
  const int one = 1;
  ::setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
  if (nonblocking) ::fcntl(fd, F_SETFL, ::fcntl(fd, F_GETFL) | O_NONBLOCK);
  return fd;
}

/// How a probe ended.
enum class Probe { Ok, NoConnect, NoSend, ClosedUnanswered, TimedOut, NotOk };

/// One probe: Ok when the answer is a complete 200.
Probe probe(std::uint16_t port, double* connect_to_send = nullptr) {
  const int fd = connectTo(port, false);
  if (fd < 0) return Probe::NoConnect;
  const auto connected = Clock::now();
  timeval tv{2, 0};
  ::setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
  static const char req[] = "GET /metrics HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n";
  if (::send(fd, req, sizeof req - 1, MSG_NOSIGNAL) != static_cast<ssize_t>(sizeof req - 1)) {
    ::close(fd);
    return Probe::NoSend;
  }
  if (connect_to_send) *connect_to_send = std::chrono::duration<double>(Clock::now() - connected).count();
  std::string got;
  char buf[16384];
  bool timed_out = false;
  for (;;) {
    const ssize_t n = ::recv(fd, buf, sizeof buf, 0);
    if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK)) timed_out = true;
    if (n <= 0) break;
    got.append(buf, static_cast<std::size_t>(n));
  }
  ::close(fd);
  if (got.rfind("HTTP/1.1 200", 0) == 0) return Probe::Ok;
  if (!got.empty()) return Probe::NotOk;
  return timed_out ? Probe::TimedOut : Probe::ClosedUnanswered;
}

/// Holds `n` slow connections: each sends one more header byte every 100 ms, and is replaced by
/// a new one when the server closes it (evicted or timed out).
class Slowloris {
 public:
  Slowloris(std::uint16_t port, int n) : port_(port), fds_(static_cast<std::size_t>(n), -1) {
    thread_ = std::thread([this] { run(); });
  }
  ~Slowloris() {
    stop_ = true;
    thread_.join();
    for (int fd : fds_)
      if (fd >= 0) ::close(fd);
  }
  std::uint64_t reconnects() const { return reconnects_.load(); }

 private:
  void run() {
    static const char kHeader[] = "GET /metrics HTTP/1.1\r\nHost: x\r\nX-Padding: aaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaa";
    std::vector<std::size_t> sent(fds_.size(), 0);
    while (!stop_) {
      for (std::size_t i = 0; i < fds_.size() && !stop_; ++i) {
        if (fds_[i] >= 0) {
          char c;
          const ssize_t r = ::recv(fds_[i], &c, 1, MSG_DONTWAIT);
          if (r == 0 || (r < 0 && errno != EAGAIN && errno != EWOULDBLOCK)) {
            ::close(fds_[i]);
            fds_[i] = -1;
          }
        }
        if (fds_[i] < 0) {
          fds_[i] = connectTo(port_, true);
          sent[i] = 0;
          if (fds_[i] >= 0) ++reconnects_;
          continue;
        }
        const std::size_t k = sent[i] % (sizeof kHeader - 1);
        if (::send(fds_[i], kHeader + k, 1, MSG_NOSIGNAL) == 1) ++sent[i];
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
  }
  std::uint16_t port_;
  std::vector<int> fds_;
  std::atomic<bool> stop_{false};
  std::atomic<std::uint64_t> reconnects_{0};
  std::thread thread_;
};

void registerLikeOverstepd(MetricsRegistry& m) {
  // About the size of overstepd's exposition: counters, gauges and histograms with labels.
  for (int i = 0; i < 60; ++i) m.counter("bench_counter_" + std::to_string(i) + "_total", "a counter").inc(i);
  for (int i = 0; i < 60; ++i) m.gauge("bench_gauge_" + std::to_string(i), "a gauge", {{"kind", "k"}}).set(i * 0.5);
  for (int i = 0; i < 6; ++i)
    m.histogram("bench_histogram_" + std::to_string(i) + "_seconds", "a histogram",
                exponentialBuckets(0.001, 2.0, 12))
        .observe(0.01 * i);
}

void BM_MetricsUnderSlowClients(benchmark::State& state) {
  const int slow = static_cast<int>(state.range(0));
  MetricsRegistry metrics;
  registerLikeOverstepd(metrics);
  HttpOptions o;
  o.port = 0;
  HttpServer server(o, &metrics);  // the shipped limits: 64 connections, 32 per address, 2 s header
  server.route("/metrics", {"GET"}, [&metrics](const HttpRequest&) { return HttpResponse::text(200, metrics.render()); });
  server.start();
  std::vector<double> lat;
  lat.reserve(1 << 16);
  std::uint64_t failed = 0, unanswered = 0, timed_out = 0;
  double gap_max = 0.0, unanswered_gap_max = 0.0;  // [s] from the probe's connect() to its send()
  {
    Slowloris crowd(server.port(), slow);
    std::this_thread::sleep_for(std::chrono::milliseconds(slow > 0 ? 1500 : 0));  // the crowd is in
    for (auto _ : state) {
      const auto t0 = Clock::now();
      double gap = 0.0;
      const Probe p = probe(server.port(), &gap);
      if (p != Probe::Ok) ++failed;
      if (p == Probe::ClosedUnanswered) {
        ++unanswered;
        unanswered_gap_max = std::max(unanswered_gap_max, gap);
      }
      gap_max = std::max(gap_max, gap);
      if (p == Probe::TimedOut) ++timed_out;
      lat.push_back(std::chrono::duration<double>(Clock::now() - t0).count());
    }
    state.counters["slow_reconnects"] = static_cast<double>(crowd.reconnects());
  }
  std::sort(lat.begin(), lat.end());
  auto q = [&](double p) { return lat.empty() ? 0.0 : lat[static_cast<std::size_t>(p * static_cast<double>(lat.size() - 1))]; };
  state.counters["probes_per_s"] = benchmark::Counter(static_cast<double>(lat.size()), benchmark::Counter::kIsRate);
  state.counters["p50_ms"] = q(0.5) * 1e3;
  state.counters["p99_ms"] = q(0.99) * 1e3;
  state.counters["max_ms"] = q(1.0) * 1e3;
  state.counters["failed"] = static_cast<double>(failed);
  state.counters["failed_closed_unanswered"] = static_cast<double>(unanswered);  // closed before any reply byte
  state.counters["failed_timed_out"] = static_cast<double>(timed_out);
  state.counters["connect_to_send_max_ms"] = gap_max * 1e3;
  state.counters["unanswered_connect_to_send_max_ms"] = unanswered_gap_max * 1e3;
  // The server's side: connections closed at accept (no room: every candidate was being answered
  // or had unread bytes) and header timeouts.
  state.counters["server_rejected"] = static_cast<double>(
      metrics.counter("overstep_http_connections_rejected_total", "HTTP connections closed at accept (max_connections)").value());
  state.counters["server_timeouts"] = static_cast<double>(
      metrics.counter("overstep_http_timeouts_total", "HTTP connections closed for not sending a request in time").value());
  server.stop();
}
BENCHMARK(BM_MetricsUnderSlowClients)->Arg(0)->Arg(200)->UseRealTime()->Unit(benchmark::kMicrosecond)->MinTime(5.0);

}  // namespace

BENCHMARK_MAIN();
