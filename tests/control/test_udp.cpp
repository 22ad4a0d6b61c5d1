// The UDP joint stream: packet codec (byte order, CRC, every malformed case), sequence tracking
// (lost, reordered, duplicate), and a round trip UdpHardware <-> UdpTestPeer on 127.0.0.1.
#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <thread>
#include <cstring>
#include <vector>

#include "overstep/control/udp_hardware.hpp"
#include "overstep/control/udp_protocol.hpp"
#include "support/alloc_counter.hpp"

using namespace overstep::control;
namespace udp = overstep::control::udp;

namespace {
constexpr std::int64_t kMs = 1'000'000;

std::vector<JointSpec> joints(int n) {
  std::vector<JointSpec> j;
  for (int i = 0; i < n; ++i) j.push_back({"j" + std::to_string(i), -2.0, 2.0, 3.0});
  return j;
}

std::vector<std::uint8_t> makePacket(udp::PacketType type, std::uint32_t seq, int n, double base = 0.25) {
  std::vector<double> a(n), b(n);
  for (int i = 0; i < n; ++i) {
    a[i] = base + 0.01 * i;
    b[i] = -0.5 * i;
  }
  udp::PacketHeader h;
  h.type = type;
  h.sequence = seq;
  h.stamp_ns = 123456789012345;
  h.joints = static_cast<std::uint16_t>(n);
  std::vector<std::uint8_t> buf(udp::packetSize(n));
  EXPECT_EQ(udp::encode(h, a.data(), b.data(), buf), buf.size());
  return buf;
}

void fixCrc(std::vector<std::uint8_t>& p) {
  udp::putU32(p.data() + p.size() - 4, udp::crc32({p.data(), p.size() - 4}));
}

// Sends raw bytes to a loopback port.
class RawSender {
 public:
  RawSender() : fd_(openUdpSocket({"127.0.0.1", 0})) {}
  ~RawSender() { ::close(fd_); }
  void send(const std::vector<std::uint8_t>& bytes, std::uint16_t port) {
    sockaddr_in sa{};
    sa.sin_family = AF_INET;
    sa.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    sa.sin_port = htons(port);
    ASSERT_EQ(::sendto(fd_, bytes.data(), bytes.size(), 0, reinterpret_cast<sockaddr*>(&sa), sizeof sa),
              static_cast<ssize_t>(bytes.size()));
  }
  std::uint16_t port() const { return boundPort(fd_); }
  int fd() const { return fd_; }

 private:
  int fd_;
};
}  // namespace

TEST(UdpProtocol, LittleEndianLayoutIsExplicit) {
  std::uint8_t b[8];
  udp::putU32(b, 0x11223344u);
  EXPECT_EQ(b[0], 0x44);
  EXPECT_EQ(b[3], 0x11);
  udp::putF64(b, 1.0);  // 0x3FF0000000000000
  EXPECT_EQ(b[7], 0x3F);
  EXPECT_EQ(b[6], 0xF0);
  EXPECT_EQ(b[0], 0x00);
  EXPECT_EQ(udp::getF64(b), 1.0);
  udp::putU16(b, 0xBEEF);
  EXPECT_EQ(udp::getU16(b), 0xBEEF);

  const auto p = makePacket(udp::PacketType::Command, 0x01020304u, 2);
  ASSERT_EQ(p.size(), 32u + 32u);
  EXPECT_EQ(std::memcmp(p.data(), "OSJS", 4), 0);
  EXPECT_EQ(p[4], 1);  // version 1, LE
  EXPECT_EQ(p[5], 0);
  EXPECT_EQ(p[6], 1);  // command
  EXPECT_EQ(p[8], 0x04);
  EXPECT_EQ(p[11], 0x01);
  EXPECT_EQ(p[24], 2);
  EXPECT_EQ(udp::getF64(p.data() + 28), 0.25);
  EXPECT_EQ(udp::getF64(p.data() + 44), 0.26);
  EXPECT_EQ(udp::getF64(p.data() + 52), -0.5);
}

TEST(UdpProtocol, Crc32MatchesTheStandardCheckValue) {
  const char* s = "123456789";
  EXPECT_EQ(udp::crc32({reinterpret_cast<const std::uint8_t*>(s), 9}), 0xCBF43926u);
}

TEST(UdpProtocol, RoundTrip) {
  const auto p = makePacket(udp::PacketType::State, 77, 24);
  udp::PacketHeader h;
  double a[udp::kMaxJoints], b[udp::kMaxJoints];
  ASSERT_EQ(udp::decode(p, 24, h, a, b), udp::DecodeError::None);
  EXPECT_EQ(h.type, udp::PacketType::State);
  EXPECT_EQ(h.sequence, 77u);
  EXPECT_EQ(h.stamp_ns, 123456789012345);
  EXPECT_EQ(h.joints, 24);
  for (int i = 0; i < 24; ++i) {
    EXPECT_EQ(a[i], 0.25 + 0.01 * i);
    EXPECT_EQ(b[i], -0.5 * i);
  }
  // Negative timestamps survive too.
  udp::PacketHeader neg;
  neg.stamp_ns = -5;
  neg.joints = 1;
  double x = 1.0, y = 2.0;
  std::uint8_t buf[udp::packetSize(1)];
  ASSERT_EQ(udp::encode(neg, &x, &y, buf), sizeof buf);
  ASSERT_EQ(udp::decode({buf, sizeof buf}, 1, h, a, b), udp::DecodeError::None);
  EXPECT_EQ(h.stamp_ns, -5);
}

TEST(UdpProtocol, RejectsEveryKindOfMalformedPacket) {
  udp::PacketHeader h;
  double a[udp::kMaxJoints], b[udp::kMaxJoints];
  const auto good = makePacket(udp::PacketType::Command, 1, 3);
  auto expectError = [&](std::vector<std::uint8_t> p, udp::DecodeError e, bool fix_crc) {
    if (fix_crc) fixCrc(p);
    a[0] = -99.0;
    EXPECT_EQ(udp::decode(p, 3, h, a, b), e) << udp::toString(e);
    EXPECT_EQ(a[0], -99.0) << "outputs untouched on rejection";
  };
  expectError({good.begin(), good.begin() + 20}, udp::DecodeError::TooShort, false);
  auto p = good;
  p[0] = 'X';
  expectError(p, udp::DecodeError::BadMagic, true);
  p = good;
  p[4] = 2;
  expectError(p, udp::DecodeError::BadVersion, true);
  p = good;
  p[6] = 9;
  expectError(p, udp::DecodeError::BadType, true);
  p = good;
  p[7] = 0x80;
  expectError(p, udp::DecodeError::BadFlags, true);
  p = good;
  p[24] = 4;  // claims 4 joints; receiver expects 3
  expectError(p, udp::DecodeError::BadJointCount, true);
  p = good;
  p[24] = 0;
  expectError(p, udp::DecodeError::BadJointCount, true);
  p = good;
  p.push_back(0);  // one byte too long
  expectError(p, udp::DecodeError::BadLength, false);
  p = good;
  p.pop_back();
  expectError(p, udp::DecodeError::BadLength, false);
  p = good;
  p[26] = 1;
  expectError(p, udp::DecodeError::BadReserved, true);
  p = good;
  p[30] ^= 0x01;  // a flipped bit in the payload
  expectError(p, udp::DecodeError::BadCrc, false);
  p = good;
  udp::putF64(p.data() + 28, NAN);
  expectError(p, udp::DecodeError::NonFinite, true);
  p = good;
  udp::putF64(p.data() + 36, INFINITY);
  expectError(p, udp::DecodeError::NonFinite, true);
  // A receiver that does not fix the joint count still bounds it.
  p = good;
  udp::putU16(p.data() + 24, 1000);
  fixCrc(p);
  EXPECT_EQ(udp::decode(p, 0, h, a, b), udp::DecodeError::BadJointCount);
  // Random garbage never decodes (CRC) and never crashes.
  std::uint32_t x = 12345;
  for (int trial = 0; trial < 2000; ++trial) {
    std::vector<std::uint8_t> g(static_cast<std::size_t>(trial % 120));
    for (auto& c : g) {
      x = x * 1664525u + 1013904223u;
      c = static_cast<std::uint8_t>(x >> 24);
    }
    if (g.size() >= 4) std::memcpy(g.data(), "OSJS", 4);
    EXPECT_NE(udp::decode(g, 0, h, a, b), udp::DecodeError::None);
  }
}

TEST(UdpProtocol, EncodeRejectsInvalidArguments) {
  udp::PacketHeader h;
  double v[2] = {0, 0};
  std::uint8_t buf[udp::kMaxPacketSize];
  h.joints = 0;
  EXPECT_EQ(udp::encode(h, v, v, buf), 0u);
  h.joints = 2;
  EXPECT_EQ(udp::encode(h, v, v, {buf, 10}), 0u);  // too small
  h.flags = 0x40;
  EXPECT_EQ(udp::encode(h, v, v, buf), 0u);
}

TEST(UdpProtocol, SequenceTrackerCountsLossReorderAndWrap) {
  udp::SequenceTracker t;
  EXPECT_TRUE(t.accept(10));
  EXPECT_TRUE(t.accept(11));
  EXPECT_TRUE(t.accept(14));  // 12, 13 lost
  EXPECT_EQ(t.lost, 2u);
  EXPECT_EQ(t.gaps, 1u);
  EXPECT_FALSE(t.accept(13));  // arrives late: reordered, dropped as stale
  EXPECT_FALSE(t.accept(14));  // duplicate
  EXPECT_EQ(t.stale, 2u);
  udp::SequenceTracker w;
  EXPECT_TRUE(w.accept(0xFFFFFFFEu));
  EXPECT_TRUE(w.accept(0xFFFFFFFFu));
  EXPECT_TRUE(w.accept(0u));  // wraps
  EXPECT_TRUE(w.accept(1u));
  EXPECT_EQ(w.lost, 0u);
  EXPECT_FALSE(w.accept(0xFFFFFFFFu));
}

// Loopback parameters for the tests: ephemeral local port on 127.0.0.1.
UdpParams loopback(std::uint16_t robot_port) {
  UdpParams up;
  up.local = {"127.0.0.1", 0};
  up.remote = {"127.0.0.1", robot_port};
  up.activation_timeout_ns = 5'000'000'000;  // generous: the machine is loaded
  up.hello_interval_ns = 2 * kMs;
  return up;
}

// Activates `hw` while `peer` is polled on another thread (activation waits for the first state).
HardwareStatus activateWith(UdpHardware& hw, UdpTestPeer& peer) {
  std::atomic<bool> done{false};
  std::thread t([&] {
    std::int64_t k = 0;
    while (!done.load()) {
      peer.poll(++k * kMs, 1e-3);
      usleep(500);
    }
  });
  const HardwareStatus s = hw.activate();
  done = true;
  t.join();
  return s;
}

TEST(UdpHardwareTest, RoundTripWithTestPeerOnLoopback) {
  const int n = 24;
  Eigen::VectorXd q0 = Eigen::VectorXd::Constant(n, 0.1);
  ServoParams servo;
  SafetyParams safety;
  safety.watchdog_timeout_ns = 1'000 * kMs;  // the peer is stepped with simulated times below
  UdpTestPeer peer(joints(n), servo, safety, q0);
  UdpHardware hw(joints(n), loopback(peer.port()));
  ASSERT_EQ(hw.configure(), HardwareStatus::Ok);
  ASSERT_NE(hw.localPort(), 0);
  ASSERT_EQ(activateWith(hw, peer), HardwareStatus::Ok);
  const std::uint64_t hellos = hw.sent();
  EXPECT_GE(hellos, 1u);

  JointCommand cmd;
  cmd.resize(n);
  JointState st;
  st.resize(n);
  // The first read after activation reports the state that activation received: the measured
  // posture, not zeros.
  ASSERT_EQ(hw.read(0, kMs, st), HardwareStatus::Ok);
  EXPECT_NEAR(st.q[0], 0.1, 1e-9);
  int fresh = 0;
  for (int k = 1; k <= 400; ++k) {
    const std::int64_t now = k * kMs;
    cmd.q_d = q0 + Eigen::VectorXd::Constant(n, 0.2 * std::min(1.0, k / 200.0));
    cmd.stamp_ns = now;
    ASSERT_EQ(hw.write(now, cmd), HardwareStatus::Ok);
    // Loopback delivery is immediate in practice; poll a few times to be robust.
    int got = 0;
    for (int tries = 0; tries < 100 && got == 0; ++tries) {
      got = peer.poll(1'000'000 * kMs + now, 1e-3);
      if (got == 0) usleep(50);
    }
    ASSERT_EQ(got, 1);
    for (int tries = 0; tries < 100; ++tries) {
      ASSERT_EQ(hw.read(now, kMs, st), HardwareStatus::Ok);
      if (st.fresh) break;
      usleep(50);
    }
    fresh += st.fresh ? 1 : 0;
  }
  EXPECT_EQ(fresh, 400);
  EXPECT_NEAR(st.q[0], 0.3, 1e-3);
  EXPECT_EQ(hw.lastAck(), hellos + 400u);  // the ack is the sequence of the newest command applied
  EXPECT_EQ(hw.ackLag(), 0u);
  EXPECT_EQ(hw.rx().malformed.load(), 0u);
  EXPECT_EQ(hw.sent(), hellos + 400u);
  EXPECT_EQ(hw.deactivate(), HardwareStatus::Ok);
  EXPECT_EQ(hw.cleanup(), HardwareStatus::Ok);
}

// A fake robot that sends raw state packets: the first (sequence 1) repeatedly until `stop`.
class Announcer {
 public:
  Announcer(RawSender& s, int n, std::uint16_t port)
      : t_([&s, n, port, this] {
          const auto p = makePacket(udp::PacketType::State, 1, n, 0.05);
          while (!stop_.load()) {
            s.send(p, port);
            usleep(1000);
          }
        }) {}
  ~Announcer() { stop(); }
  void stop() {
    stop_ = true;
    if (t_.joinable()) t_.join();
  }

 private:
  std::atomic<bool> stop_{false};
  std::thread t_;
};

TEST(UdpHardwareTest, CountsMalformedReorderedAndLostStatePackets) {
  const int n = 3;
  RawSender fake_robot;
  UdpHardware hw(joints(n), loopback(fake_robot.port()));
  ASSERT_EQ(hw.configure(), HardwareStatus::Ok);
  const std::uint16_t port = hw.localPort();
  {
    Announcer a(fake_robot, n, port);
    ASSERT_EQ(hw.activate(), HardwareStatus::Ok);
  }
  usleep(3000);
  JointState st;
  st.resize(n);
  ASSERT_EQ(hw.read(1 * kMs, kMs, st), HardwareStatus::Ok);  // drains the announcer's duplicates
  const std::uint64_t d0 = hw.rx().datagrams.load(), s0 = hw.rx().stale.load();

  fake_robot.send(makePacket(udp::PacketType::State, 2, n, 0.20), port);
  fake_robot.send(makePacket(udp::PacketType::State, 5, n, 0.50), port);  // 3, 4 lost
  fake_robot.send(makePacket(udp::PacketType::State, 4, n, 0.40), port);  // late: reordered
  fake_robot.send(makePacket(udp::PacketType::State, 5, n, 0.50), port);  // duplicate
  auto bad = makePacket(udp::PacketType::State, 6, n, 0.6);
  bad[40] ^= 0xFF;
  fake_robot.send(bad, port);                                               // corrupted
  fake_robot.send({1, 2, 3}, port);                                         // runt
  fake_robot.send(makePacket(udp::PacketType::State, 7, n + 1, 0.7), port); // wrong joint count
  fake_robot.send(makePacket(udp::PacketType::Command, 8, n, 0.8), port);   // wrong direction
  usleep(2000);

  ASSERT_EQ(hw.read(2 * kMs, kMs, st), HardwareStatus::Ok);
  EXPECT_TRUE(st.fresh);
  EXPECT_DOUBLE_EQ(st.q[0], 0.50);  // the newest valid packet wins, not the last one to arrive
  EXPECT_EQ(hw.rx().datagrams.load() - d0, 8u);
  EXPECT_EQ(hw.rx().accepted.load(), 3u);
  EXPECT_EQ(hw.rx().lost.load(), 2u);
  EXPECT_EQ(hw.rx().gaps.load(), 1u);
  EXPECT_EQ(hw.rx().stale.load() - s0, 2u);
  EXPECT_EQ(hw.rx().malformed.load(), 3u);
  EXPECT_EQ(hw.rx().by_error[static_cast<int>(udp::DecodeError::BadCrc)].load(), 1u);
  EXPECT_EQ(hw.rx().by_error[static_cast<int>(udp::DecodeError::TooShort)].load(), 1u);
  EXPECT_EQ(hw.rx().by_error[static_cast<int>(udp::DecodeError::BadJointCount)].load(), 1u);
  EXPECT_EQ(hw.rx().wrong_type.load(), 1u);
  // Nothing new: the last value is reported as not fresh.
  ASSERT_EQ(hw.read(3 * kMs, kMs, st), HardwareStatus::Ok);
  EXPECT_FALSE(st.fresh);
  EXPECT_DOUBLE_EQ(st.q[0], 0.50);
}

TEST(UdpHardwareTest, ActivationFailsWithAClearErrorWhenNoRobotAnswers) {
  RawSender silent;  // a socket that never answers
  UdpParams up = loopback(silent.port());
  up.activation_timeout_ns = 50 * kMs;
  UdpHardware hw(joints(2), up);
  ASSERT_EQ(hw.configure(), HardwareStatus::Ok);
  EXPECT_EQ(hw.activate(), HardwareStatus::Error);
  EXPECT_EQ(hw.state(), LifecycleState::Inactive);
  const std::string err = hw.lastError();
  EXPECT_NE(err.find("no valid state from the robot at 127.0.0.1:" + std::to_string(silent.port())), std::string::npos)
      << err;
  EXPECT_GE(hw.sent(), 1u);  // it asked (hold-bit start-up packets)
}

TEST(UdpHardwareTest, StateTimeoutIsCountedAndANewSequenceIsAcceptedAfterIt) {
  const int n = 2;
  RawSender robot;
  UdpParams up = loopback(robot.port());
  up.state_timeout_ns = 5 * kMs;
  UdpHardware hw(joints(n), up);
  hw.configure();
  {
    Announcer a(robot, n, hw.localPort());
    ASSERT_EQ(hw.activate(), HardwareStatus::Ok);
  }
  usleep(3000);
  JointState st;
  st.resize(n);
  EXPECT_EQ(hw.read(100 * kMs, kMs, st), HardwareStatus::Ok);
  EXPECT_EQ(st.stamp_ns, 100 * kMs);  // the activation's state counts as received now
  robot.send(makePacket(udp::PacketType::State, 50, n, 0.3), hw.localPort());
  usleep(2000);
  EXPECT_EQ(hw.read(103 * kMs, kMs, st), HardwareStatus::Ok);
  EXPECT_EQ(st.stamp_ns, 103 * kMs);
  EXPECT_EQ(hw.read(109 * kMs, kMs, st), HardwareStatus::Ok);
  EXPECT_FALSE(st.fresh);
  EXPECT_EQ(st.stamp_ns, 103 * kMs);  // stale: the stage sees its age
  EXPECT_EQ(hw.rx().timeouts.load(), 1u);
  EXPECT_EQ(hw.read(120 * kMs, kMs, st), HardwareStatus::Ok);
  EXPECT_EQ(hw.rx().timeouts.load(), 1u);  // one silence, one timeout
  // The robot restarted: its sequence begins at 1 again and is accepted after the timeout.
  robot.send(makePacket(udp::PacketType::State, 1, n, 0.4), hw.localPort());
  usleep(2000);
  EXPECT_EQ(hw.read(121 * kMs, kMs, st), HardwareStatus::Ok);
  EXPECT_TRUE(st.fresh);
  EXPECT_DOUBLE_EQ(st.q[0], 0.4);
  EXPECT_EQ(hw.rx().restarts.load(), 1u);
}

TEST(UdpHardwareTest, CommandFlagsCarryTheControllerEStopAndHold) {
  const int n = 2;
  SafetyParams safety;
  safety.watchdog_timeout_ns = 5 * kMs;
  UdpTestPeer peer(joints(n), {}, safety, Eigen::VectorXd::Zero(n));
  UdpHardware hw(joints(n), loopback(peer.port()));
  hw.configure();
  ASSERT_EQ(activateWith(hw, peer), HardwareStatus::Ok);
  const std::int64_t t0 = 1'000'000 * kMs;
  JointCommand cmd;
  cmd.resize(n);
  cmd.q_d.setConstant(0.05);
  hw.write(1 * kMs, cmd);
  usleep(1000);
  ASSERT_EQ(peer.poll(t0 + 1 * kMs, 1e-3), 1);
  EXPECT_EQ(peer.safety().mode(), SafetyMode::Tracking);
  for (int k = 2; k < 10; ++k) peer.poll(t0 + k * kMs, 1e-3);  // no commands for 8 ms
  EXPECT_EQ(peer.safety().mode(), SafetyMode::Hold);
  EXPECT_EQ(peer.safety().counters().watchdog_trips, 1u);
  // A hold command keeps the robot alive without new targets.
  JointCommand far = cmd;
  far.q_d.setConstant(1.5);
  far.hold = true;
  hw.write(10 * kMs, far);
  usleep(1000);
  peer.poll(t0 + 10 * kMs, 1e-3);
  EXPECT_LT(peer.servo().q()[0], 0.2);
  // The controller's e-stop rides on the command: latches on the robot, later commands without
  // the bit don't clear it.
  JointCommand stop = cmd;
  stop.estop = true;
  hw.write(11 * kMs, stop);
  usleep(1000);
  peer.poll(t0 + 11 * kMs, 1e-3);
  EXPECT_TRUE(peer.safety().estopLatched());
  for (int k = 12; k < 20; ++k) {
    hw.write(k * kMs, cmd);
    usleep(200);
    peer.poll(t0 + k * kMs, 1e-3);
  }
  EXPECT_EQ(peer.safety().mode(), SafetyMode::EStop);
  usleep(1000);
  JointState st;
  st.resize(n);
  hw.read(20 * kMs, kMs, st);
  EXPECT_TRUE(hw.peerFlags() & udp::kFlagEStop);
  EXPECT_TRUE(st.estop);  // the robot's e-stop reaches the controller in the state
}

TEST(UdpHardwareTest, BadConfigurationThrows) {
  UdpParams up;
  up.remote.port = 0;
  EXPECT_THROW(UdpHardware(joints(2), up), std::invalid_argument);
  up.remote.port = 9;
  up.remote.host = "not-an-ip";
  EXPECT_THROW(UdpHardware(joints(2), up), std::invalid_argument);
  EXPECT_THROW(UdpHardware(joints(udp::kMaxJoints + 1), loopback(9)), std::invalid_argument);
  UdpParams w = loopback(9);
  w.state_timeout_ns = 0;
  EXPECT_THROW(UdpHardware(joints(2), w), std::invalid_argument);
}

TEST(UdpHardwareTest, ReadWriteAllocateNothing) {
  const int n = 24;
  UdpTestPeer peer(joints(n), {}, {}, Eigen::VectorXd::Zero(n));
  UdpHardware hw(joints(n), loopback(peer.port()));
  hw.configure();
  ASSERT_EQ(activateWith(hw, peer), HardwareStatus::Ok);
  JointCommand cmd;
  cmd.resize(n);
  JointState st;
  st.resize(n);
  overstep::test::AllocationCounter counter;
  for (int k = 1; k < 50; ++k) {
    hw.write(k * kMs, cmd);
    peer.poll(k * kMs, 1e-3);
    hw.read(k * kMs, kMs, st);
  }
  EXPECT_EQ(counter.count(), 0u);
}
