#pragma once
// Test helpers: a plain-socket HTTP client (loopback only) and a Prometheus text-format 0.0.4
// parser that checks the format while it reads. Header-only, shared by tests/web and tests/daemon.
// Every wait is bounded by a deadline.
#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <charconv>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <map>
#include <optional>
#include <set>
#include <string>
#include <string_view>
#include <vector>

namespace overstep::testing {

using Millis = std::chrono::milliseconds;
using SteadyClock = std::chrono::steady_clock;

/// A port that was free a moment ago (bind to :0 and release).
inline std::uint16_t freePort() {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  a.sin_port = 0;
  socklen_t len = sizeof a;
  if (fd < 0 || ::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0 ||
      ::getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len) != 0) {
    if (fd >= 0) ::close(fd);
    return 0;
  }
  const std::uint16_t p = ntohs(a.sin_port);
  ::close(fd);
  return p;
}

/// Owning socket descriptor.
class Socket {
 public:
  Socket() = default;
  explicit Socket(int fd) : fd_(fd) {}
  Socket(Socket&& o) noexcept : fd_(o.fd_) { o.fd_ = -1; }
  Socket& operator=(Socket&& o) noexcept {
    if (this != &o) {
      reset();
      fd_ = o.fd_;
      o.fd_ = -1;
    }
    return *this;
  }
  ~Socket() { reset(); }
  void reset() {
    if (fd_ >= 0) ::close(fd_);
    fd_ = -1;
  }
  int fd() const { return fd_; }
  bool valid() const { return fd_ >= 0; }

 private:
  int fd_ = -1;
};

/// Connects to 127.0.0.1:port (blocking connect on loopback; the socket is then non-blocking).
/// `source` (another loopback address such as "127.0.0.2") is the peer address the server sees.
inline Socket connectLocal(std::uint16_t port, const char* source = nullptr) {
  Socket s(::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0));
  if (!s.valid()) return s;
  if (source != nullptr) {
    sockaddr_in b{};
    b.sin_family = AF_INET;
    if (::inet_pton(AF_INET, source, &b.sin_addr) != 1 ||
        ::bind(s.fd(), reinterpret_cast<sockaddr*>(&b), sizeof b) != 0)
      return Socket();
  }
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  a.sin_port = htons(port);
  if (::connect(s.fd(), reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) return Socket();
  const int one = 1;
  ::setsockopt(s.fd(), IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
  ::fcntl(s.fd(), F_SETFL, ::fcntl(s.fd(), F_GETFL) | O_NONBLOCK);
  return s;
}

/// Writes everything or gives up at the deadline (false also when the peer closed).
inline bool sendAll(const Socket& s, std::string_view data, Millis timeout = Millis(3000)) {
  const auto end = SteadyClock::now() + timeout;
  while (!data.empty()) {
    const ssize_t n = ::send(s.fd(), data.data(), data.size(), MSG_NOSIGNAL);
    if (n > 0) {
      data.remove_prefix(static_cast<std::size_t>(n));
      continue;
    }
    if (n < 0 && errno != EAGAIN && errno != EWOULDBLOCK && errno != EINTR) return false;
    const auto left = std::chrono::duration_cast<Millis>(end - SteadyClock::now()).count();
    if (left <= 0) return false;
    pollfd p{s.fd(), POLLOUT, 0};
    ::poll(&p, 1, static_cast<int>(left));
  }
  return true;
}

struct ReadResult {
  std::string data;
  bool closed = false;  ///< the peer closed (EOF or reset) before the deadline
  bool reset = false;   ///< ECONNRESET
};

/// Reads until the peer closes, `stop_when` returns true on the data so far, or the deadline.
template <class Pred>
ReadResult readUntil(const Socket& s, Millis timeout, Pred stop_when) {
  ReadResult r;
  const auto end = SteadyClock::now() + timeout;
  char buf[8192];
  for (;;) {
    const ssize_t n = ::recv(s.fd(), buf, sizeof buf, 0);
    if (n > 0) {
      r.data.append(buf, static_cast<std::size_t>(n));
      if (stop_when(r.data)) return r;
      continue;
    }
    if (n == 0) {
      r.closed = true;
      return r;
    }
    if (errno == ECONNRESET || errno == EPIPE) {
      r.closed = r.reset = true;
      return r;
    }
    if (errno != EAGAIN && errno != EWOULDBLOCK && errno != EINTR) {
      r.closed = true;
      return r;
    }
    const auto left = std::chrono::duration_cast<Millis>(end - SteadyClock::now()).count();
    if (left <= 0) return r;
    pollfd p{s.fd(), POLLIN, 0};
    ::poll(&p, 1, static_cast<int>(left));
  }
}

inline ReadResult readToClose(const Socket& s, Millis timeout) {
  return readUntil(s, timeout, [](const std::string&) { return false; });
}

struct Reply {
  int status = 0;
  std::map<std::string, std::string> headers;  ///< lower-case names
  std::string body;
  std::string raw;
  bool closed = false;
};

/// Parses one HTTP/1.x response (status line, headers, Content-Length body) from raw bytes.
inline std::optional<Reply> parseReply(const std::string& raw, std::size_t* consumed = nullptr) {
  const auto hend = raw.find("\r\n\r\n");
  if (hend == std::string::npos || raw.compare(0, 5, "HTTP/") != 0) return std::nullopt;
  Reply r;
  const auto sp = raw.find(' ');
  if (sp == std::string::npos || sp > hend) return std::nullopt;
  r.status = std::atoi(raw.c_str() + sp + 1);
  std::size_t pos = raw.find("\r\n") + 2;
  while (pos < hend) {
    const auto eol = raw.find("\r\n", pos);
    const auto line = raw.substr(pos, eol - pos);
    const auto colon = line.find(':');
    if (colon != std::string::npos) {
      std::string k = line.substr(0, colon);
      for (auto& c : k) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
      std::string v = line.substr(colon + 1);
      while (!v.empty() && v.front() == ' ') v.erase(v.begin());
      r.headers[k] = v;
    }
    pos = eol + 2;
  }
  std::size_t len = 0;
  if (auto it = r.headers.find("content-length"); it != r.headers.end()) {
    len = std::strtoul(it->second.c_str(), nullptr, 10);
  }
  if (raw.size() < hend + 4 + len) return std::nullopt;
  r.body = raw.substr(hend + 4, len);
  r.raw = raw.substr(0, hend + 4 + len);
  if (consumed) *consumed = hend + 4 + len;
  return r;
}

/// True once raw holds a complete response (for readUntil).
inline bool completeReply(const std::string& raw) { return parseReply(raw).has_value(); }

/// One request on a fresh connection ("Connection: close"); status 0 when no answer came.
inline Reply request(std::uint16_t port, std::string_view method, std::string_view path,
                     Millis timeout = Millis(3000)) {
  Socket s = connectLocal(port);
  if (!s.valid()) return {};
  std::string req = std::string(method) + " " + std::string(path) +
                    " HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n";
  if (!sendAll(s, req, timeout)) return {};
  auto rr = readUntil(s, timeout, [method](const std::string& d) {
    // HEAD answers carry a Content-Length but no body.
    if (method == "HEAD") return d.find("\r\n\r\n") != std::string::npos;
    return completeReply(d);
  });
  Reply r;
  if (method == "HEAD") {
    const auto hend = rr.data.find("\r\n\r\n");
    if (hend == std::string::npos) return {};
    auto copy = rr.data.substr(0, hend + 4);
    auto p = parseReply(copy + std::string(1 << 20, ' '));  // satisfy Content-Length
    if (!p) return {};
    r = *p;
    r.body.clear();
    r.raw = rr.data;
  } else {
    auto p = parseReply(rr.data);
    if (!p) return {};
    r = *p;
  }
  r.closed = rr.closed;
  return r;
}

inline Reply get(std::uint16_t port, std::string_view path, Millis timeout = Millis(3000)) {
  return request(port, "GET", path, timeout);
}

// ---- Prometheus text format 0.0.4 --------------------------------------------------------------

struct Sample {
  std::string name;
  std::map<std::string, std::string> labels;
  double value = 0;
};

struct Exposition {
  std::map<std::string, std::string> type;  ///< family -> counter/gauge/histogram/...
  std::map<std::string, std::string> help;
  std::vector<Sample> samples;
  std::vector<std::string> errors;  ///< format violations, with the line number

  /// Value of the sample with exactly these labels; NaN when absent.
  double value(std::string_view name, const std::map<std::string, std::string>& labels = {}) const {
    for (const auto& s : samples) {
      if (s.name == name && s.labels == labels) return s.value;
    }
    return std::nan("");
  }
  bool has(std::string_view name) const {
    for (const auto& s : samples) {
      if (s.name == name) return true;
    }
    return false;
  }
};

inline bool promNameOk(std::string_view n, bool label) {
  if (n.empty()) return false;
  for (std::size_t i = 0; i < n.size(); ++i) {
    const char c = n[i];
    const bool alpha = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || c == '_' ||
                       (!label && c == ':');
    if (!(alpha || (i > 0 && c >= '0' && c <= '9'))) return false;
  }
  return true;
}

inline std::optional<double> promValue(std::string_view v) {
  if (v == "+Inf") return INFINITY;
  if (v == "-Inf") return -INFINITY;
  if (v == "NaN") return NAN;
  double d = 0;
  auto r = std::from_chars(v.data(), v.data() + v.size(), d);
  if (r.ec != std::errc() || r.ptr != v.data() + v.size()) return std::nullopt;
  return d;
}

/// Parses and checks an exposition: every line is HELP, TYPE or a sample; every sample belongs to a
/// family declared by a TYPE line before it; TYPE at most once per family; label syntax and escapes;
/// histogram buckets cumulative with +Inf equal to _count.
inline Exposition parseExposition(const std::string& text) {
  Exposition e;
  if (!text.empty() && text.back() != '\n') e.errors.push_back("does not end with a newline");
  std::set<std::string> families_with_samples;
  std::size_t pos = 0;
  int lineno = 0;
  auto err = [&](const std::string& m) { e.errors.push_back("line " + std::to_string(lineno) + ": " + m); };
  while (pos < text.size()) {
    ++lineno;
    auto eol = text.find('\n', pos);
    if (eol == std::string::npos) eol = text.size();
    const std::string line = text.substr(pos, eol - pos);
    pos = eol + 1;
    if (line.empty()) continue;
    if (line[0] == '#') {
      std::string_view l = line;
      if (l.starts_with("# HELP ") || l.starts_with("# TYPE ")) {
        const bool is_type = l[2] == 'T';
        l.remove_prefix(7);
        const auto sp = l.find(' ');
        const std::string name(l.substr(0, sp));
        const std::string rest = sp == std::string_view::npos ? "" : std::string(l.substr(sp + 1));
        if (!promNameOk(name, false)) err("bad metric name '" + name + "'");
        if (is_type) {
          static const std::set<std::string> kinds = {"counter", "gauge", "histogram", "summary",
                                                      "untyped"};
          if (!kinds.count(rest)) err("bad TYPE '" + rest + "'");
          if (e.type.count(name)) err("second TYPE line for " + name);
          if (families_with_samples.count(name)) err("TYPE after samples for " + name);
          e.type[name] = rest;
        } else {
          if (e.help.count(name)) err("second HELP line for " + name);
          e.help[name] = rest;
        }
      }
      continue;  // other comments are allowed
    }
    Sample s;
    std::size_t i = 0;
    while (i < line.size() && line[i] != '{' && line[i] != ' ') ++i;
    s.name = line.substr(0, i);
    if (!promNameOk(s.name, false)) err("bad sample name '" + s.name + "'");
    if (i < line.size() && line[i] == '{') {
      ++i;
      while (i < line.size() && line[i] != '}') {
        std::size_t j = i;
        while (j < line.size() && line[j] != '=') ++j;
        const std::string lname = line.substr(i, j - i);
        if (!promNameOk(lname, true)) err("bad label name '" + lname + "'");
        if (j + 1 >= line.size() || line[j + 1] != '"') {
          err("label value not quoted");
          break;
        }
        std::string val;
        std::size_t k = j + 2;
        for (; k < line.size() && line[k] != '"'; ++k) {
          if (line[k] == '\\') {
            ++k;
            if (k >= line.size()) break;
            if (line[k] == 'n') val += '\n';
            else if (line[k] == '\\' || line[k] == '"') val += line[k];
            else err("bad escape in label value");
          } else {
            val += line[k];
          }
        }
        if (k >= line.size()) {
          err("unterminated label value");
          break;
        }
        s.labels[lname] = val;
        i = k + 1;
        if (i < line.size() && line[i] == ',') ++i;
      }
      if (i >= line.size()) {
        err("unterminated label set");
        continue;
      }
      ++i;  // '}'
    }
    if (i >= line.size() || line[i] != ' ') {
      err("no value");
      continue;
    }
    std::string rest = line.substr(i + 1);
    const auto sp = rest.find(' ');  // optional timestamp
    auto v = promValue(rest.substr(0, sp));
    if (!v) {
      err("bad value '" + rest + "'");
      continue;
    }
    s.value = *v;
    // The family: the name itself, or the name without a histogram/summary suffix.
    std::string fam = s.name;
    if (!e.type.count(fam)) {
      for (const char* suf : {"_bucket", "_sum", "_count"}) {
        const std::string sf = suf;
        if (fam.size() > sf.size() && fam.compare(fam.size() - sf.size(), sf.size(), sf) == 0) {
          const std::string base = fam.substr(0, fam.size() - sf.size());
          if (e.type.count(base)) {
            fam = base;
            break;
          }
        }
      }
    }
    if (!e.type.count(fam)) err("sample " + s.name + " has no TYPE line before it");
    families_with_samples.insert(fam);
    e.samples.push_back(std::move(s));
  }
  // Histogram consistency.
  for (const auto& [fam, kind] : e.type) {
    if (kind != "histogram") continue;
    std::map<std::map<std::string, std::string>, std::vector<std::pair<double, double>>> buckets;
    for (const auto& s : e.samples) {
      if (s.name != fam + "_bucket") continue;
      auto labels = s.labels;
      auto le = labels.find("le");
      if (le == labels.end()) {
        e.errors.push_back(fam + ": bucket without le");
        continue;
      }
      auto bound = promValue(le->second);
      labels.erase(le);
      buckets[labels].push_back({bound.value_or(NAN), s.value});
    }
    for (const auto& [labels, bs] : buckets) {
      for (std::size_t i = 1; i < bs.size(); ++i) {
        if (!(bs[i].first > bs[i - 1].first)) e.errors.push_back(fam + ": bucket bounds not increasing");
        if (bs[i].second < bs[i - 1].second) e.errors.push_back(fam + ": buckets not cumulative");
      }
      if (bs.empty() || !std::isinf(bs.back().first)) {
        e.errors.push_back(fam + ": no +Inf bucket");
      } else if (e.value(fam + "_count", labels) != bs.back().second) {
        e.errors.push_back(fam + ": +Inf bucket differs from _count");
      }
    }
  }
  return e;
}

}  // namespace overstep::testing
