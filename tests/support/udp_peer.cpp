// udp_peer — a robot on the far side of overstep's joint stream, written from
// control/UDP_PROTOCOL.md alone (it shares no code with the overstep libraries: its own byte
// order, CRC, checks and sequence rules), with fault injection for the tests. It binds to
// 127.0.0.1 only.
//
//   udp_peer --joints N [--port P] [--q0 v,v,...] [--rate HZ] [--bandwidth HZ] [--watchdog-ms MS]
//            [--drop P] [--duplicate P] [--reorder P] [--corrupt P] [--delay-ms MS] [--seed S]
//            [--silence-ms MS] [--estop-after-ms MS]
//
// Robot model: each joint follows its target with a first-order lag of the given bandwidth. The
// fault options act on the state packets it sends (P: probability per packet): dropped,
// duplicated (sent twice), reordered (held back and sent after the next one), corrupted (one
// payload byte flipped, CRC left as it was), delayed (by MS). Signals: SIGUSR1 asserts the robot's
// e-stop (its e-stop button), SIGHUP releases and resets it, SIGUSR2 makes it silent (no state
// packets) for --silence-ms, SIGTERM/SIGINT end it. --estop-after-ms asserts the e-stop that long
// after the first command with targets.
//
// Output (stdout, one line per event, flushed): "listening 127.0.0.1:PORT", "controller
// 127.0.0.1:PORT" (first accepted command), "estop latched by command", "estop asserted",
// "estop released", "watchdog hold", "watchdog resumed", "silent", "talking", and at the end
// "stats key=value ...".
#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <signal.h>
#include <sys/socket.h>
#include <time.h>
#include <unistd.h>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <deque>
#include <map>
#include <random>
#include <string>
#include <vector>

namespace {

// ---- the wire format (UDP_PROTOCOL.md "Layout") -------------------------------------------------
constexpr std::size_t kHeader = 28, kTrailer = 4, kPerJoint = 16;
constexpr std::uint8_t kCommand = 1, kState = 2, kEStop = 0x01, kHold = 0x02;

std::uint32_t crcTable[256];
void initCrc() {
  for (std::uint32_t i = 0; i < 256; ++i) {
    std::uint32_t c = i;
    for (int k = 0; k < 8; ++k) c = (c & 1) ? 0xEDB88320u ^ (c >> 1) : c >> 1;
    crcTable[i] = c;
  }
}
std::uint32_t crc(const std::uint8_t* p, std::size_t n) {
  std::uint32_t c = 0xFFFFFFFFu;
  for (std::size_t i = 0; i < n; ++i) c = crcTable[(c ^ p[i]) & 0xFF] ^ (c >> 8);
  return c ^ 0xFFFFFFFFu;
}
void le(std::uint8_t* p, std::uint64_t v, int bytes) {
  for (int i = 0; i < bytes; ++i) p[i] = static_cast<std::uint8_t>(v >> (8 * i));
}
std::uint64_t rd(const std::uint8_t* p, int bytes) {
  std::uint64_t v = 0;
  for (int i = 0; i < bytes; ++i) v |= static_cast<std::uint64_t>(p[i]) << (8 * i);
  return v;
}
double rdF64(const std::uint8_t* p) {
  const std::uint64_t u = rd(p, 8);
  double d;
  std::memcpy(&d, &u, 8);
  return d;
}
void leF64(std::uint8_t* p, double d) {
  std::uint64_t u;
  std::memcpy(&u, &d, 8);
  le(p, u, 8);
}

std::int64_t nowNs() {
  timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

volatile sig_atomic_t g_stop = 0, g_estop_press = 0, g_estop_release = 0, g_silence = 0;
void onSignal(int s) {
  if (s == SIGUSR1) g_estop_press = 1;
  else if (s == SIGHUP) g_estop_release = 1;
  else if (s == SIGUSR2) g_silence = 1;
  else g_stop = 1;
}

void say(const std::string& s) {
  std::fputs((s + "\n").c_str(), stdout);
  std::fflush(stdout);
}

struct Pending {
  std::int64_t due;
  std::vector<std::uint8_t> bytes;
};

}  // namespace

int main(int argc, char** argv) {
  initCrc();
  int n = 0;
  int port = 50100;
  std::vector<double> q0;
  double rate = 1000, bandwidth = 40, watchdog_ms = 50, drop = 0, dup = 0, reorder = 0, corrupt = 0, delay_ms = 0;
  double silence_ms = 1000, estop_after_ms = -1;
  unsigned seed = 1;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    const char* v = i + 1 < argc ? argv[i + 1] : nullptr;
    auto num = [&]() {
      if (!v) {
        std::fprintf(stderr, "udp_peer: %s needs a value\n", a.c_str());
        std::exit(2);
      }
      ++i;
      return std::strtod(v, nullptr);
    };
    if (a == "--joints") n = static_cast<int>(num());
    else if (a == "--port") port = static_cast<int>(num());
    else if (a == "--rate") rate = num();
    else if (a == "--bandwidth") bandwidth = num();
    else if (a == "--watchdog-ms") watchdog_ms = num();
    else if (a == "--drop") drop = num();
    else if (a == "--duplicate") dup = num();
    else if (a == "--reorder") reorder = num();
    else if (a == "--corrupt") corrupt = num();
    else if (a == "--delay-ms") delay_ms = num();
    else if (a == "--silence-ms") silence_ms = num();
    else if (a == "--estop-after-ms") estop_after_ms = num();
    else if (a == "--seed") seed = static_cast<unsigned>(num());
    else if (a == "--q0" && v) {
      ++i;
      for (const char* p = v; *p;) {
        char* end = nullptr;
        q0.push_back(std::strtod(p, &end));
        if (end == p) break;
        p = *end == ',' ? end + 1 : end;
      }
    } else {
      std::fprintf(stderr, "udp_peer: unknown argument '%s'\n", a.c_str());
      return 2;
    }
  }
  if (n < 1 || n > 64 || (!q0.empty() && static_cast<int>(q0.size()) != n)) {
    std::fprintf(stderr, "udp_peer: --joints 1..64 required (and --q0 with that many values)\n");
    return 2;
  }
  if (q0.empty()) q0.assign(static_cast<std::size_t>(n), 0.0);

  struct sigaction sa{};
  sa.sa_handler = onSignal;
  for (int s : {SIGTERM, SIGINT, SIGUSR1, SIGUSR2, SIGHUP}) sigaction(s, &sa, nullptr);

  const int fd = socket(AF_INET, SOCK_DGRAM | SOCK_NONBLOCK, 0);
  sockaddr_in me{};
  me.sin_family = AF_INET;
  me.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  me.sin_port = htons(static_cast<std::uint16_t>(port));
  if (fd < 0 || bind(fd, reinterpret_cast<sockaddr*>(&me), sizeof me) != 0) {
    std::perror("udp_peer: bind");
    return 1;
  }
  socklen_t ml = sizeof me;
  getsockname(fd, reinterpret_cast<sockaddr*>(&me), &ml);
  say("listening 127.0.0.1:" + std::to_string(ntohs(me.sin_port)));

  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  std::vector<double> q = q0, qd(static_cast<std::size_t>(n), 0.0), target = q0, held = q0;
  std::map<std::string, std::uint64_t> c;  // counters, printed at the end
  bool have_controller = false, have_seq = false, estop = false, estop_input = false, hold = false;
  bool silent = false, have_targets = false;
  sockaddr_in controller{};
  std::uint32_t last_seq = 0, tx_seq = 0;
  const std::int64_t period = static_cast<std::int64_t>(1e9 / rate);
  std::int64_t next = nowNs(), last_cmd = 0, silent_until = 0, first_target = 0;
  std::deque<Pending> queue;
  std::vector<std::uint8_t> held_back;  // a reordered packet
  std::uint8_t buf[2048];

  while (!g_stop) {
    // Receive until the next tick.
    for (;;) {
      const std::int64_t t = nowNs();
      if (t >= next) break;
      pollfd p{fd, POLLIN, 0};
      const int ms = static_cast<int>((next - t) / 1'000'000);
      if (poll(&p, 1, ms) <= 0) {
        if (nowNs() >= next) break;
        continue;
      }
      sockaddr_in from{};
      socklen_t fl = sizeof from;
      const ssize_t len = recvfrom(fd, buf, sizeof buf, MSG_TRUNC, reinterpret_cast<sockaddr*>(&from), &fl);
      if (len < 0) continue;
      ++c["datagrams"];
      // The checks in the document's order; the first failing one names the rejection.
      const std::size_t L = static_cast<std::size_t>(len);
      const char* why = nullptr;
      std::size_t jn = 0;
      if (L < kHeader + kTrailer) why = "too_short";
      else if (std::memcmp(buf, "OSJS", 4) != 0) why = "bad_magic";
      else if (rd(buf + 4, 2) != 1) why = "bad_version";
      else if (buf[6] != kCommand && buf[6] != kState) why = "bad_type";
      else if (buf[7] & ~(kEStop | kHold)) why = "bad_flags";
      else if ((jn = rd(buf + 24, 2)) < 1 || jn > 64 || static_cast<int>(jn) != n) why = "bad_joint_count";
      else if (L != kHeader + kPerJoint * jn + kTrailer) why = "bad_length";
      else if (rd(buf + 26, 2) != 0) why = "bad_reserved";
      else if (rd(buf + L - 4, 4) != crc(buf, L - 4)) why = "bad_crc";
      else {
        for (std::size_t j = 0; j < 2 * jn && !why; ++j)
          if (!std::isfinite(rdF64(buf + kHeader + 8 * j))) why = "non_finite";
      }
      if (why) {
        ++c[std::string("rejected_") + why];
        continue;
      }
      if (buf[6] != kCommand) {
        ++c["wrong_type"];
        continue;
      }
      const std::int64_t t_rx = nowNs();
      // A stream silent beyond the watchdog is over: any sequence starts the next one.
      if (have_seq && t_rx - last_cmd > static_cast<std::int64_t>(watchdog_ms * 1e6)) have_seq = false;
      const std::uint32_t seq = static_cast<std::uint32_t>(rd(buf + 8, 4));
      if (have_seq) {
        const auto d = static_cast<std::int32_t>(seq - last_seq);
        if (d <= 0) {
          ++c["stale"];
          continue;
        }
        if (d > 1) c["lost"] += static_cast<std::uint64_t>(d - 1);
      }
      have_seq = true;
      last_seq = seq;
      last_cmd = t_rx;
      ++c["accepted"];
      if (!have_controller || from.sin_port != controller.sin_port) {
        say("controller 127.0.0.1:" + std::to_string(ntohs(from.sin_port)));
      }
      controller = from;
      have_controller = true;
      const std::uint8_t flags = buf[7];
      if ((flags & kEStop) && !estop) {
        estop = true;
        held = q;
        ++c["estops_by_command"];
        say("estop latched by command");
      }
      if (flags & kHold) {
        ++c["hold_commands"];
      } else {
        ++c["target_commands"];
        if (!have_targets) first_target = t_rx;
        have_targets = true;
        for (int j = 0; j < n; ++j) target[static_cast<std::size_t>(j)] = rdF64(buf + kHeader + kPerJoint * static_cast<std::size_t>(j));
      }
    }
    const std::int64_t t = nowNs();
    next += period;
    if (next < t) next = t + period;  // fell behind: no burst

    // Events.
    if (g_estop_press || (estop_after_ms >= 0 && have_targets && t - first_target > estop_after_ms * 1e6 && !c.count("estop_timer"))) {
      if (!g_estop_press) c["estop_timer"] = 1;
      g_estop_press = 0;
      estop_input = true;
      if (!estop) held = q;
      estop = true;
      say("estop asserted");
    }
    if (g_estop_release) {
      g_estop_release = 0;
      estop_input = false;
      estop = false;
      held = q;
      target = q;  // reset in a safe state: hold where it stands until new targets
      say("estop released");
    }
    if (g_silence) {
      g_silence = 0;
      silent = true;
      silent_until = t + static_cast<std::int64_t>(silence_ms * 1e6);
      say("silent");
    }
    if (silent && t >= silent_until) {
      silent = false;
      say("talking");
    }
    // The robot's own watchdog: no command for watchdog_ms holds the posture.
    const bool stale = have_controller && t - last_cmd > static_cast<std::int64_t>(watchdog_ms * 1e6);
    if (stale && !hold) {
      hold = true;
      held = q;
      ++c["watchdog_holds"];
      say("watchdog hold");
    } else if (!stale && hold) {
      hold = false;
      target = q;
      say("watchdog resumed");
    }
    // Servo.
    const double dt = 1.0 / rate, k = 1.0 - std::exp(-2.0 * M_PI * bandwidth * dt);
    for (int j = 0; j < n; ++j) {
      const auto J = static_cast<std::size_t>(j);
      const double goal = (estop || hold) ? held[J] : target[J];
      const double qn = q[J] + k * (goal - q[J]);
      qd[J] = (qn - q[J]) / dt;
      q[J] = qn;
    }
    // State packet to the controller (when known), with the faults.
    if (have_controller && !silent) {
      std::vector<std::uint8_t> p(kHeader + kPerJoint * static_cast<std::size_t>(n) + kTrailer, 0);
      std::memcpy(p.data(), "OSJS", 4);
      le(p.data() + 4, 1, 2);
      p[6] = kState;
      p[7] = static_cast<std::uint8_t>((estop ? kEStop : 0) | (hold ? kHold : 0));
      le(p.data() + 8, ++tx_seq, 4);
      le(p.data() + 12, last_seq, 4);
      le(p.data() + 16, static_cast<std::uint64_t>(t), 8);
      le(p.data() + 24, static_cast<std::uint64_t>(n), 2);
      for (int j = 0; j < n; ++j) {
        leF64(p.data() + kHeader + kPerJoint * static_cast<std::size_t>(j), q[static_cast<std::size_t>(j)]);
        leF64(p.data() + kHeader + kPerJoint * static_cast<std::size_t>(j) + 8, qd[static_cast<std::size_t>(j)]);
      }
      le(p.data() + p.size() - 4, crc(p.data(), p.size() - 4), 4);
      ++c["states"];
      if (uni(rng) < drop) {
        ++c["dropped"];
      } else {
        if (uni(rng) < corrupt) {
          p[kHeader + static_cast<std::size_t>(uni(rng) * 8.0 * n) % (kPerJoint * n)] ^= 0x5A;
          ++c["corrupted"];
        }
        const std::int64_t due = t + static_cast<std::int64_t>(delay_ms * 1e6);
        if (uni(rng) < reorder && held_back.empty()) {
          held_back = p;  // goes out after the next packet
          ++c["reordered"];
        } else {
          queue.push_back({due, p});
          if (!held_back.empty()) {
            queue.push_back({due, held_back});
            held_back.clear();
          }
          if (uni(rng) < dup) {
            queue.push_back({due, p});
            ++c["duplicated"];
          }
        }
      }
    }
    while (!queue.empty() && queue.front().due <= t) {
      const auto& b = queue.front().bytes;
      sendto(fd, b.data(), b.size(), 0, reinterpret_cast<const sockaddr*>(&controller), sizeof controller);
      queue.pop_front();
    }
  }
  std::string s = "stats";
  for (const auto& [k, v] : c) s += " " + k + "=" + std::to_string(v);
  s += std::string(" estop=") + (estop ? "1" : "0") + " estop_input=" + (estop_input ? "1" : "0") +
       " hold=" + (hold ? "1" : "0");
  s += " q=";
  for (int j = 0; j < n; ++j) s += (j ? "," : "") + std::to_string(q[static_cast<std::size_t>(j)]);
  say(s);
  close(fd);
  return 0;
}
