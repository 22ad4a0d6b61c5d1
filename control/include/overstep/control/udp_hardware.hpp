#pragma once
// `udp` backend: streams JointCommand packets (udp_protocol.hpp) to a joint-controller peer and
// receives its measured state. Non-blocking sockets, preallocated buffers: read()/write() make one
// syscall per datagram and allocate nothing. UdpTestPeer is a robot on the far side (the sim servo
// behind a socket), used by tests and by `overstep walk --hardware udp` on loopback.
#include <array>
#include <atomic>
#include <cstdint>
#include <string>

#include "overstep/control/hardware.hpp"
#include "overstep/control/safety.hpp"
#include "overstep/control/sim_robot.hpp"
#include "overstep/control/udp_protocol.hpp"

namespace overstep::control {

struct UdpEndpoint {
  std::string host = "127.0.0.1";  ///< IPv4 dotted quad
  std::uint16_t port = 0;          ///< 0 on the local side = ephemeral
};

struct UdpParams {
  UdpEndpoint local{"127.0.0.1", 0};
  UdpEndpoint remote{"127.0.0.1", 0};
  /// read() reports Error when no valid state arrived for this long after activation (0 = never).
  std::int64_t state_timeout_ns = 50'000'000;
};

/// Counters of one direction of the stream (monotonic, written by one thread, readable by any).
struct UdpRxCounters {
  std::atomic<std::uint64_t> datagrams{0};
  std::atomic<std::uint64_t> accepted{0};
  std::atomic<std::uint64_t> lost{0};      ///< inferred from sequence gaps
  std::atomic<std::uint64_t> gaps{0};
  std::atomic<std::uint64_t> stale{0};     ///< reordered / duplicate (older sequence) dropped
  std::atomic<std::uint64_t> malformed{0}; ///< rejected by decode()
  std::array<std::atomic<std::uint64_t>, udp::kDecodeErrorCount> by_error{};
  std::atomic<std::uint64_t> wrong_type{0};
  std::atomic<std::uint64_t> timeouts{0};  ///< read() calls that found the stream timed out
};

/// Opens a non-blocking IPv4 UDP socket bound to `local`. Throws std::runtime_error with errno text.
int openUdpSocket(const UdpEndpoint& local);
/// The port a socket is bound to.
std::uint16_t boundPort(int fd);

class UdpHardware final : public HardwareComponent {
 public:
  UdpHardware(std::vector<JointSpec> joints, const UdpParams& params);
  ~UdpHardware() override;

  const char* backendName() const override { return "udp"; }
  /// Local port (valid after configure()).
  std::uint16_t localPort() const { return local_port_; }
  const UdpRxCounters& rx() const { return rx_; }
  std::uint64_t sent() const { return sent_.load(std::memory_order_relaxed); }
  std::uint64_t sendErrors() const { return send_errors_.load(std::memory_order_relaxed); }
  /// Sequence of the last command the peer reported as applied.
  std::uint32_t lastAck() const { return last_ack_; }
  std::uint8_t peerFlags() const { return peer_flags_; }
  /// Flags to put in outgoing command packets (e.g. kFlagEStop while the e-stop is latched).
  void setCommandFlags(std::uint8_t f) { cmd_flags_ = f; }

 protected:
  HardwareStatus onConfigure() override;
  HardwareStatus onActivate() override;
  HardwareStatus onDeactivate() override;
  HardwareStatus onCleanup() override;
  HardwareStatus onRead(std::int64_t now_ns, std::int64_t period_ns, JointState& out) noexcept override;
  HardwareStatus onWrite(std::int64_t now_ns, const JointCommand& cmd) noexcept override;

 private:
  UdpParams params_;
  int fd_ = -1;
  std::uint16_t local_port_ = 0;
  std::uint32_t remote_ip_be_ = 0;    // network byte order, resolved at configure
  std::uint16_t remote_port_ = 0;
  std::array<std::uint8_t, udp::kMaxPacketSize + 64> rx_buf_{};
  std::array<std::uint8_t, udp::kMaxPacketSize> tx_buf_{};
  std::array<double, udp::kMaxJoints> a_{}, b_{};
  udp::SequenceTracker seq_;
  UdpRxCounters rx_;
  std::atomic<std::uint64_t> sent_{0}, send_errors_{0};
  std::uint32_t tx_seq_ = 0;
  std::uint32_t last_ack_ = 0;
  std::uint8_t cmd_flags_ = 0, peer_flags_ = 0;
  std::int64_t last_rx_ns_ = 0, activated_ns_ = 0;
  bool have_state_ = false;
  Eigen::VectorXd q_last_, qd_last_;
};

/// The robot side of the stream for tests: receives command packets, runs them through its own
/// SafetyFilter (watchdog, limits, e-stop flag) and a ServoModel, and answers each poll with a
/// state packet. Step it explicitly (deterministic) with poll(); bound to loopback.
class UdpTestPeer {
 public:
  UdpTestPeer(std::vector<JointSpec> joints, const ServoParams& servo, const SafetyParams& safety,
              const Eigen::VectorXd& q0, std::uint16_t port = 0);
  ~UdpTestPeer();
  UdpTestPeer(const UdpTestPeer&) = delete;
  UdpTestPeer& operator=(const UdpTestPeer&) = delete;

  std::uint16_t port() const { return port_; }
  /// Sets where state packets go (the controller's port).
  void setController(std::uint16_t port) { controller_port_ = port; }
  /// Drains received commands, advances the servo by dt and sends one state packet.
  /// Returns the number of command packets accepted.
  int poll(std::int64_t now_ns, double dt);

  const ServoModel& servo() const { return servo_; }
  const SafetyFilter& safety() const { return safety_; }
  const UdpRxCounters& rx() const { return rx_; }
  std::uint32_t lastAppliedSequence() const { return seq_.last; }

 private:
  std::vector<JointSpec> joints_;
  ServoModel servo_;
  SafetyFilter safety_;
  JointCommand requested_, applied_;
  int fd_ = -1;
  std::uint16_t port_ = 0, controller_port_ = 0;
  std::array<std::uint8_t, udp::kMaxPacketSize + 64> buf_{};
  std::array<double, udp::kMaxJoints> a_{}, b_{};
  udp::SequenceTracker seq_;
  UdpRxCounters rx_;
  std::uint32_t tx_seq_ = 0;
  bool started_ = false;
};

}  // namespace overstep::control
