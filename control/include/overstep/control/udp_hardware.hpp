#pragma once
// `udp` backend: streams JointCommand packets (udp_protocol.hpp) to a joint-controller peer and
// receives its measured state, as control/UDP_PROTOCOL.md specifies (start-up, checks, flags,
// watchdog). Non-blocking sockets, preallocated buffers: read()/write() make one syscall per
// datagram and allocate nothing. activate() waits (bounded) for the robot's first valid state.
// UdpTestPeer is a robot on the far side (the sim servo behind a socket) stepped explicitly by
// in-process tests; tests/support/udp_peer.cpp is the stand-alone peer written from the document.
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

/// Default ports (UDP_PROTOCOL.md, "Endpoints"): the robot listens on 50100, the controller on 50101.
inline constexpr std::uint16_t kDefaultRobotPort = 50100;
inline constexpr std::uint16_t kDefaultControllerPort = 50101;

struct UdpParams {
  UdpEndpoint local{"0.0.0.0", kDefaultControllerPort};
  UdpEndpoint remote{"127.0.0.1", kDefaultRobotPort};
  /// The state watchdog: a state stream with no valid packet for this long has timed out (counted
  /// in timeouts; the control stage holds, see ControlStageConfig). A receiver also starts a new
  /// sequence after such a silence (the peer may have restarted).
  std::int64_t state_timeout_ns = 20'000'000;
  /// activate() sends start-up packets and waits this long for the first valid state, then fails.
  std::int64_t activation_timeout_ns = 1'000'000'000;
  /// Interval of the start-up packets while activate() waits.
  std::int64_t hello_interval_ns = 10'000'000;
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
  std::atomic<std::uint64_t> timeouts{0};  ///< times the stream timed out (no valid packet for the timeout)
  std::atomic<std::uint64_t> restarts{0};  ///< new sequences accepted after a timeout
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
  std::uint32_t lastAck() const { return last_ack_.load(std::memory_order_relaxed); }
  /// Commands sent that the robot has not acknowledged yet (sequence of the last sent - ack).
  std::uint32_t ackLag() const { return ack_lag_.load(std::memory_order_relaxed); }
  std::uint8_t peerFlags() const { return peer_flags_.load(std::memory_order_relaxed); }
  /// Flags always added to outgoing command packets (besides the e-stop and hold bits that each
  /// JointCommand carries).
  void setCommandFlags(std::uint8_t f) { cmd_flags_ = f; }
  const UdpParams& params() const { return params_; }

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
  std::atomic<std::uint32_t> last_ack_{0}, ack_lag_{0};
  std::atomic<std::uint8_t> peer_flags_{0};
  std::uint8_t cmd_flags_ = 0;
  std::int64_t last_rx_ns_ = 0;
  bool have_state_ = false, timed_out_ = false, rx_at_activation_ = false;
  std::string error_;  ///< owned text of the last configuration-time error (lastError())
  Eigen::VectorXd q_last_, qd_last_;

  /// Drains the socket; true when a valid state was accepted (q_last_, flags, ack updated).
  bool drain() noexcept;
  HardwareStatus sendCommand(std::int64_t stamp_ns, const double* a, const double* b, std::uint8_t flags) noexcept;
};

/// The robot side of the stream for in-process tests: receives command packets, runs them through
/// its own SafetyFilter (watchdog, limits, e-stop flag) and a ServoModel, and answers each poll
/// with a state packet to the address of the newest accepted command. A command with the hold
/// bit refreshes the watchdog and leaves the target unchanged. Step it explicitly
/// (deterministic) with poll(); bound to loopback.
class UdpTestPeer {
 public:
  UdpTestPeer(std::vector<JointSpec> joints, const ServoParams& servo, const SafetyParams& safety,
              const Eigen::VectorXd& q0, std::uint16_t port = 0);
  ~UdpTestPeer();
  UdpTestPeer(const UdpTestPeer&) = delete;
  UdpTestPeer& operator=(const UdpTestPeer&) = delete;

  std::uint16_t port() const { return port_; }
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
  std::uint16_t port_ = 0, controller_port_ = 0;  // controller: source port of the newest command
  std::array<std::uint8_t, udp::kMaxPacketSize + 64> buf_{};
  std::array<double, udp::kMaxJoints> a_{}, b_{};
  udp::SequenceTracker seq_;
  UdpRxCounters rx_;
  std::uint32_t tx_seq_ = 0;
  std::int64_t last_cmd_ns_ = 0;
  bool started_ = false;
};

}  // namespace overstep::control
