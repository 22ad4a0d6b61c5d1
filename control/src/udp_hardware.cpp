#include "overstep/control/udp_hardware.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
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
  if (params.state_timeout_ns < 0) throw std::invalid_argument("udp: state_timeout_ns must be >= 0");
  q_last_.setZero(numJoints());
  qd_last_.setZero(numJoints());
}

UdpHardware::~UdpHardware() {
  if (fd_ >= 0) ::close(fd_);
}

HardwareStatus UdpHardware::onConfigure() {
  try {
    fd_ = openUdpSocket(params_.local);
  } catch (const std::exception&) {
    return fail("udp: cannot open/bind the local socket");
  }
  local_port_ = boundPort(fd_);
  return HardwareStatus::Ok;
}

HardwareStatus UdpHardware::onActivate() {
  // Discard anything queued while inactive: it is old.
  while (::recv(fd_, rx_buf_.data(), rx_buf_.size(), MSG_DONTWAIT) >= 0) {
  }
  seq_ = {};
  have_state_ = false;
  activated_ns_ = 0;
  return HardwareStatus::Ok;
}

HardwareStatus UdpHardware::onDeactivate() { return HardwareStatus::Ok; }

HardwareStatus UdpHardware::onCleanup() {
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
  local_port_ = 0;
  return HardwareStatus::Ok;
}

HardwareStatus UdpHardware::onRead(std::int64_t now_ns, std::int64_t, JointState& out) noexcept {
  if (activated_ns_ == 0) activated_ns_ = now_ns;
  bool got = false;
  const int n = numJoints();
  for (;;) {
    const ssize_t len = ::recv(fd_, rx_buf_.data(), rx_buf_.size(), MSG_DONTWAIT | MSG_TRUNC);
    if (len < 0) break;  // EAGAIN: drained (other errors: treat as drained, counted by timeout)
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
    if (!seq_.accept(h.sequence)) continue;  // reordered / duplicate: older than what we have
    for (int j = 0; j < n; ++j) {
      q_last_[j] = a_[j];
      qd_last_[j] = b_[j];
    }
    last_ack_ = h.ack;
    peer_flags_ = h.flags;
    got = true;
  }
  publishSeq(rx_, seq_);
  if (got) {
    last_rx_ns_ = now_ns;
    have_state_ = true;
  }
  out.q = q_last_;
  out.qd = qd_last_;
  out.stamp_ns = last_rx_ns_;
  out.fresh = got;
  if (params_.state_timeout_ns > 0) {
    const std::int64_t since = have_state_ ? now_ns - last_rx_ns_ : now_ns - activated_ns_;
    if (since > params_.state_timeout_ns) {
      rx_.timeouts.fetch_add(1, std::memory_order_relaxed);
      return fail(have_state_ ? "udp: state stream timed out" : "udp: no state received from the peer");
    }
  }
  return HardwareStatus::Ok;
}

HardwareStatus UdpHardware::onWrite(std::int64_t now_ns, const JointCommand& cmd) noexcept {
  const int n = numJoints();
  for (int j = 0; j < n; ++j) {
    a_[j] = cmd.q_d[j];
    b_[j] = cmd.qd_d[j];
  }
  udp::PacketHeader h;
  h.type = udp::PacketType::Command;
  h.flags = cmd_flags_;
  h.sequence = ++tx_seq_;
  h.ack = 0;
  h.stamp_ns = now_ns;
  h.joints = static_cast<std::uint16_t>(n);
  const std::size_t size = udp::encode(h, a_.data(), b_.data(), tx_buf_);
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
  int accepted = 0;
  for (;;) {
    const ssize_t len = ::recv(fd_, buf_.data(), buf_.size(), MSG_DONTWAIT | MSG_TRUNC);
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
    for (int j = 0; j < n; ++j) {
      requested_.q_d[j] = a_[j];
      requested_.qd_d[j] = b_[j];
    }
    // The peer's watchdog runs on its own clock: a command is fresh when it arrived now.
    requested_.stamp_ns = now_ns;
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
