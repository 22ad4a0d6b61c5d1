#include "overstep/control/udp_hardware.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <poll.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstring>
#include <stdexcept>

namespace overstep::control {

namespace {
in_addr parseIpv4(const std::string& host, const char* what) {
  in_addr a{};
  if (inet_pton(AF_INET, host.c_str(), &a) != 1)
    throw std::invalid_argument(std::string("udp: ") + what + " '" + host + "' is not an IPv4 address");
  return a;
}

sockaddr_in makeAddr(std::uint32_t ip_be, std::uint16_t port) noexcept {
  sockaddr_in sa{};
  sa.sin_family = AF_INET;
  sa.sin_addr.s_addr = ip_be;
  sa.sin_port = htons(port);
  return sa;
}

void countError(UdpRxCounters& rx, udp::DecodeError e) noexcept {
  rx.malformed.fetch_add(1, std::memory_order_relaxed);
  rx.by_error[static_cast<int>(e)].fetch_add(1, std::memory_order_relaxed);
}

void publishSeq(UdpRxCounters& rx, const udp::SequenceTracker& s) noexcept {
  rx.accepted.store(s.accepted, std::memory_order_relaxed);
  rx.lost.store(s.lost, std::memory_order_relaxed);
  rx.gaps.store(s.gaps, std::memory_order_relaxed);
  rx.stale.store(s.stale, std::memory_order_relaxed);
}
}  // namespace

int openUdpSocket(const UdpEndpoint& local) {
  const in_addr a = parseIpv4(local.host, "local host");
  const int fd = ::socket(AF_INET, SOCK_DGRAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
  if (fd < 0) throw std::runtime_error(std::string("udp: socket(): ") + std::strerror(errno));
  sockaddr_in sa = makeAddr(a.s_addr, local.port);
  if (::bind(fd, reinterpret_cast<const sockaddr*>(&sa), sizeof sa) != 0) {
    const int err = errno;
    ::close(fd);
    throw std::runtime_error("udp: bind(" + local.host + ":" + std::to_string(local.port) +
                             "): " + std::strerror(err));
  }
  return fd;
}

std::uint16_t boundPort(int fd) {
  sockaddr_in sa{};
  socklen_t len = sizeof sa;
  if (::getsockname(fd, reinterpret_cast<sockaddr*>(&sa), &len) != 0) return 0;
  return ntohs(sa.sin_port);
}

// ---------------------------------------------------------------------------------------------
UdpHardware::UdpHardware(std::vector<JointSpec> joints, const UdpParams& params)
    : HardwareComponent(std::move(joints)), params_(params) {
  if (numJoints() > udp::kMaxJoints)
    throw std::invalid_argument("udp: at most " + std::to_string(udp::kMaxJoints) + " joints");
  parseIpv4(params.local.host, "local host");
  remote_ip_be_ = parseIpv4(params.remote.host, "remote host").s_addr;
  if (params.remote.port == 0) throw std::invalid_argument("udp: remote port must be set");
  remote_port_ = params.remote.port;
  if (params.state_timeout_ns <= 0) throw std::invalid_argument("udp: the state watchdog timeout must be > 0");
  if (params.activation_timeout_ns <= 0) throw std::invalid_argument("udp: the activation timeout must be > 0");
  if (params.hello_interval_ns <= 0) throw std::invalid_argument("udp: the start-up packet interval must be > 0");
  q_last_.setZero(numJoints());
  qd_last_.setZero(numJoints());
}

UdpHardware::~UdpHardware() {
  if (fd_ >= 0) ::close(fd_);
}

HardwareStatus UdpHardware::onConfigure() {
  try {
    fd_ = openUdpSocket(params_.local);
  } catch (const std::exception& e) {
    error_ = e.what();
    return fail(error_.c_str());
  }
  local_port_ = boundPort(fd_);
  return HardwareStatus::Ok;
}

// Start-up (UDP_PROTOCOL.md "Start-up"): discard what queued while inactive, then send command
// packets with the hold bit (no targets: the robot holds where it stands and learns our address)
// every hello_interval until the first valid state arrives, at most activation_timeout.
HardwareStatus UdpHardware::onActivate() {
  while (::recv(fd_, rx_buf_.data(), rx_buf_.size(), MSG_DONTWAIT) >= 0) {
  }
  seq_.have_last = false;
  have_state_ = false;
  timed_out_ = false;
  rx_at_activation_ = false;
  last_rx_ns_ = 0;
  tx_seq_ = 0;
  const int n = numJoints();
  std::array<double, udp::kMaxJoints> zero{};
  const auto t0 = std::chrono::steady_clock::now();
  const auto deadline = t0 + std::chrono::nanoseconds(params_.activation_timeout_ns);
  auto next_hello = t0;
  for (;;) {
    const auto now = std::chrono::steady_clock::now();
    if (drain()) break;
    if (now >= deadline) {
      error_ = "udp: no valid state from the robot at " + params_.remote.host + ":" +
               std::to_string(params_.remote.port) + " within " +
               std::to_string(params_.activation_timeout_ns / 1'000'000) + " ms (listening on port " +
               std::to_string(local_port_) + "; " + std::to_string(rx_.datagrams.load()) + " datagrams received, " +
               std::to_string(rx_.malformed.load() + rx_.wrong_type.load()) + " rejected)";
      return fail(error_.c_str());
    }
    if (now >= next_hello) {
      const std::int64_t stamp =
          std::chrono::duration_cast<std::chrono::nanoseconds>(now.time_since_epoch()).count();
      sendCommand(stamp, zero.data(), zero.data(), static_cast<std::uint8_t>(udp::kFlagHold | cmd_flags_));
      next_hello = now + std::chrono::nanoseconds(params_.hello_interval_ns);
    }
    pollfd p{fd_, POLLIN, 0};
    ::poll(&p, 1, 1);
  }
  (void)n;
  have_state_ = true;
  rx_at_activation_ = true;
  return HardwareStatus::Ok;
}

HardwareStatus UdpHardware::onDeactivate() { return HardwareStatus::Ok; }

HardwareStatus UdpHardware::onCleanup() {
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
  local_port_ = 0;
  return HardwareStatus::Ok;
}

bool UdpHardware::drain() noexcept {
  bool got = false;
  const int n = numJoints();
  for (;;) {
    const ssize_t len = ::recv(fd_, rx_buf_.data(), rx_buf_.size(), MSG_DONTWAIT | MSG_TRUNC);
    if (len < 0) break;  // EAGAIN: drained (other errors: treat as drained; the watchdog sees silence)
    rx_.datagrams.fetch_add(1, std::memory_order_relaxed);
    const std::size_t size = static_cast<std::size_t>(len);
    if (size > rx_buf_.size()) {  // truncated: longer than any valid packet
      countError(rx_, udp::DecodeError::BadLength);
      continue;
    }
    udp::PacketHeader h;
    const udp::DecodeError e = udp::decode({rx_buf_.data(), size}, n, h, a_.data(), b_.data());
    if (e != udp::DecodeError::None) {
      countError(rx_, e);
      continue;
    }
    if (h.type != udp::PacketType::State) {
      rx_.wrong_type.fetch_add(1, std::memory_order_relaxed);
      continue;
    }
    if (!seq_.have_last && seq_.accepted > 0) rx_.restarts.fetch_add(1, std::memory_order_relaxed);
    if (!seq_.accept(h.sequence)) continue;  // reordered / duplicate: older than what we have
    for (int j = 0; j < n; ++j) {
      q_last_[j] = a_[j];
      qd_last_[j] = b_[j];
    }
    last_ack_.store(h.ack, std::memory_order_relaxed);
    ack_lag_.store(tx_seq_ - h.ack, std::memory_order_relaxed);
    peer_flags_.store(h.flags, std::memory_order_relaxed);
    got = true;
  }
  publishSeq(rx_, seq_);
  return got;
}

HardwareStatus UdpHardware::onRead(std::int64_t now_ns, std::int64_t, JointState& out) noexcept {
  if (rx_at_activation_) {  // the state activate() received counts as received now (this clock)
    last_rx_ns_ = now_ns;
    rx_at_activation_ = false;
  }
  const bool got = drain();
  if (got) {
    last_rx_ns_ = now_ns;
    have_state_ = true;
    timed_out_ = false;
  } else if (!timed_out_ && now_ns - last_rx_ns_ > params_.state_timeout_ns) {
    // Silence beyond the watchdog: counted once per silence; the next valid packet starts a new
    // sequence (the robot may have restarted and counts from 1 again).
    timed_out_ = true;
    rx_.timeouts.fetch_add(1, std::memory_order_relaxed);
    seq_.have_last = false;
  }
  const std::uint8_t f = peer_flags_.load(std::memory_order_relaxed);
  out.q = q_last_;
  out.qd = qd_last_;
  out.stamp_ns = last_rx_ns_;
  out.fresh = got;
  out.estop = (f & udp::kFlagEStop) != 0;
  out.hold = (f & udp::kFlagHold) != 0;
  return HardwareStatus::Ok;
}

HardwareStatus UdpHardware::sendCommand(std::int64_t stamp_ns, const double* a, const double* b,
                                        std::uint8_t flags) noexcept {
  udp::PacketHeader h;
  h.type = udp::PacketType::Command;
  h.flags = flags;
  h.sequence = ++tx_seq_;
  h.ack = 0;
  h.stamp_ns = stamp_ns;
  h.joints = static_cast<std::uint16_t>(numJoints());
  const std::size_t size = udp::encode(h, a, b, tx_buf_);
  if (size == 0) return fail("udp: encode failed");
  const sockaddr_in sa = makeAddr(remote_ip_be_, remote_port_);
  const ssize_t sent = ::sendto(fd_, tx_buf_.data(), size, MSG_DONTWAIT, reinterpret_cast<const sockaddr*>(&sa),
                                sizeof sa);
  if (sent != static_cast<ssize_t>(size)) {
    send_errors_.fetch_add(1, std::memory_order_relaxed);
    return fail("udp: sendto failed");
  }
  sent_.fetch_add(1, std::memory_order_relaxed);
  return HardwareStatus::Ok;
}

HardwareStatus UdpHardware::onWrite(std::int64_t now_ns, const JointCommand& cmd) noexcept {
  const int n = numJoints();
  for (int j = 0; j < n; ++j) {
    a_[j] = cmd.q_d[j];
    b_[j] = cmd.qd_d[j];
  }
  const std::uint8_t flags = static_cast<std::uint8_t>(cmd_flags_ | (cmd.estop ? udp::kFlagEStop : 0) |
                                                       (cmd.hold ? udp::kFlagHold : 0));
  return sendCommand(now_ns, a_.data(), b_.data(), flags);
}

// ---------------------------------------------------------------------------------------------
UdpTestPeer::UdpTestPeer(std::vector<JointSpec> joints, const ServoParams& servo, const SafetyParams& safety,
                         const Eigen::VectorXd& q0, std::uint16_t port)
    : joints_(std::move(joints)), servo_(joints_, servo), safety_(joints_, safety) {
  if (static_cast<int>(joints_.size()) > udp::kMaxJoints) throw std::invalid_argument("udp peer: too many joints");
  servo_.reset(q0);
  requested_.resize(static_cast<int>(joints_.size()));
  applied_.resize(static_cast<int>(joints_.size()));
  requested_.q_d = q0;
  fd_ = openUdpSocket({"127.0.0.1", port});
  port_ = boundPort(fd_);
}

UdpTestPeer::~UdpTestPeer() {
  if (fd_ >= 0) ::close(fd_);
}

int UdpTestPeer::poll(std::int64_t now_ns, double dt) {
  const int n = static_cast<int>(joints_.size());
  if (!started_) {
    safety_.start(servo_.q(), now_ns);
    started_ = true;
  }
  // A command stream silent beyond the watchdog is over: the next one may start from 1 again.
  if (seq_.have_last && now_ns - last_cmd_ns_ > safety_.params().watchdog_timeout_ns) seq_.have_last = false;
  int accepted = 0;
  for (;;) {
    sockaddr_in from{};
    socklen_t from_len = sizeof from;
    const ssize_t len = ::recvfrom(fd_, buf_.data(), buf_.size(), MSG_DONTWAIT | MSG_TRUNC,
                                   reinterpret_cast<sockaddr*>(&from), &from_len);
    if (len < 0) break;
    rx_.datagrams.fetch_add(1, std::memory_order_relaxed);
    const std::size_t size = static_cast<std::size_t>(len);
    if (size > buf_.size()) {
      countError(rx_, udp::DecodeError::BadLength);
      continue;
    }
    udp::PacketHeader h;
    const udp::DecodeError e = udp::decode({buf_.data(), size}, n, h, a_.data(), b_.data());
    if (e != udp::DecodeError::None) {
      countError(rx_, e);
      continue;
    }
    if (h.type != udp::PacketType::Command) {
      rx_.wrong_type.fetch_add(1, std::memory_order_relaxed);
      continue;
    }
    if (!seq_.accept(h.sequence)) continue;
    controller_port_ = ntohs(from.sin_port);  // states go where the newest command came from
    if (!(h.flags & udp::kFlagHold)) {  // a hold command carries no targets
      for (int j = 0; j < n; ++j) {
        requested_.q_d[j] = a_[j];
        requested_.qd_d[j] = b_[j];
      }
    } else {
      requested_.qd_d.setZero();
    }
    // The peer's watchdog runs on its own clock: a command is fresh when it arrived now.
    requested_.stamp_ns = now_ns;
    last_cmd_ns_ = now_ns;
    if (h.flags & udp::kFlagEStop) safety_.triggerEStop();
    ++accepted;
  }
  publishSeq(rx_, seq_);
  safety_.filter(now_ns, dt, requested_, applied_);
  servo_.step(applied_.q_d, applied_.qd_d, dt);

  if (controller_port_ != 0) {
    Eigen::VectorXd::Map(a_.data(), n) = servo_.q();
    Eigen::VectorXd::Map(b_.data(), n) = servo_.qd();
    udp::PacketHeader h;
    h.type = udp::PacketType::State;
    h.flags = static_cast<std::uint8_t>((safety_.estopLatched() ? udp::kFlagEStop : 0) |
                                        (safety_.mode() == SafetyMode::Hold ? udp::kFlagHold : 0));
    h.sequence = ++tx_seq_;
    h.ack = seq_.last;
    h.stamp_ns = now_ns;
    h.joints = static_cast<std::uint16_t>(n);
    std::array<std::uint8_t, udp::kMaxPacketSize> out{};
    const std::size_t size = udp::encode(h, a_.data(), b_.data(), out);
    const sockaddr_in sa = makeAddr(htonl(INADDR_LOOPBACK), controller_port_);
    ::sendto(fd_, out.data(), size, MSG_DONTWAIT, reinterpret_cast<const sockaddr*>(&sa), sizeof sa);
  }
  return accepted;
}

}  // namespace overstep::control
