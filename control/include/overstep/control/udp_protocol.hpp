#pragma once
// The overstep joint-stream wire format (version 1). Specified in control/UDP_PROTOCOL.md.
// Every field is written and read byte by byte in little-endian order, independent of the host:
// no packed structs, no memcpy of host integers. Encoding and decoding allocate nothing.
//
//   offset size  field
//    0     4     magic "OSJS" (0x4F 0x53 0x4A 0x53)
//    4     2     version (u16) = 1
//    6     1     type (u8): 1 = command (controller -> robot), 2 = state (robot -> controller)
//    7     1     flags (u8): bit0 e-stop, bit1 hold (watchdog), others 0
//    8     4     sequence (u32), +1 per packet of this type from this sender, wraps
//   12     4     ack (u32): state packets: sequence of the newest command accepted; command: 0
//   16     8     timestamp (i64, ns, sender's steady clock)
//   24     2     joint count n (u16), 1..kMaxJoints
//   26     2     reserved (u16) = 0
//   28  16*n     per joint: a (f64 IEEE-754) then b (f64): command: q_d, qd_d; state: q, qd
//   28+16n 4     CRC-32 (IEEE 802.3, reflected, poly 0xEDB88320) of bytes [0, 28+16n)
//   total  32 + 16 n bytes
#include <array>
#include <cstddef>
#include <cstdint>
#include <span>

namespace overstep::control::udp {

inline constexpr std::array<std::uint8_t, 4> kMagic{0x4F, 0x53, 0x4A, 0x53};  // "OSJS"
inline constexpr std::uint16_t kVersion = 1;
inline constexpr std::size_t kHeaderSize = 28;
inline constexpr std::size_t kTrailerSize = 4;
inline constexpr std::size_t kBytesPerJoint = 16;
inline constexpr int kMaxJoints = 64;
inline constexpr std::size_t kMaxPacketSize = kHeaderSize + kBytesPerJoint * kMaxJoints + kTrailerSize;

constexpr std::size_t packetSize(int joints) {
  return kHeaderSize + kBytesPerJoint * static_cast<std::size_t>(joints) + kTrailerSize;
}

enum class PacketType : std::uint8_t { Command = 1, State = 2 };
inline constexpr std::uint8_t kFlagEStop = 0x01;
inline constexpr std::uint8_t kFlagHold = 0x02;
inline constexpr std::uint8_t kKnownFlags = kFlagEStop | kFlagHold;

struct PacketHeader {
  PacketType type = PacketType::Command;
  std::uint8_t flags = 0;
  std::uint32_t sequence = 0;
  std::uint32_t ack = 0;
  std::int64_t stamp_ns = 0;
  std::uint16_t joints = 0;
};

enum class DecodeError : std::uint8_t {
  None = 0,
  TooShort,       ///< fewer bytes than a header + trailer
  BadMagic,
  BadVersion,
  BadType,
  BadFlags,       ///< unknown flag bits set
  BadJointCount,  ///< 0, > kMaxJoints, or not what the receiver expects
  BadLength,      ///< datagram length != 32 + 16 n
  BadReserved,
  BadCrc,
  NonFinite,      ///< a NaN or infinity in the payload
};
inline constexpr int kDecodeErrorCount = 11;
const char* toString(DecodeError e);

/// CRC-32 (IEEE) of `data`, table-driven, no allocation.
std::uint32_t crc32(std::span<const std::uint8_t> data) noexcept;

/// Writes a packet into `out` (must hold packetSize(h.joints) bytes). a[i], b[i] are the two
/// per-joint values. Returns the number of bytes written, 0 when the arguments are invalid.
std::size_t encode(const PacketHeader& h, const double* a, const double* b,
                   std::span<std::uint8_t> out) noexcept;

/// Parses and validates a datagram. `expected_joints` > 0 makes a different joint count an
/// error. On success fills `h` and the first h.joints entries of a and b (each must have room
/// for kMaxJoints, or expected_joints when > 0).
DecodeError decode(std::span<const std::uint8_t> in, int expected_joints, PacketHeader& h,
                   double* a, double* b) noexcept;

/// Little-endian primitives (exposed for tests and for writers of other peers).
void putU16(std::uint8_t* p, std::uint16_t v) noexcept;
void putU32(std::uint8_t* p, std::uint32_t v) noexcept;
void putU64(std::uint8_t* p, std::uint64_t v) noexcept;
void putF64(std::uint8_t* p, double v) noexcept;
std::uint16_t getU16(const std::uint8_t* p) noexcept;
std::uint32_t getU32(const std::uint8_t* p) noexcept;
std::uint64_t getU64(const std::uint8_t* p) noexcept;
double getF64(const std::uint8_t* p) noexcept;

/// Receiver-side sequence bookkeeping with 32-bit wrap-around (RFC 1982 serial arithmetic).
struct SequenceTracker {
  bool have_last = false;
  std::uint32_t last = 0;
  std::uint64_t accepted = 0;
  std::uint64_t lost = 0;        ///< packets skipped by sequence gaps (inferred lost)
  std::uint64_t gaps = 0;        ///< number of gap events
  std::uint64_t stale = 0;       ///< duplicate or older than the newest accepted (reordered)
  /// True when `seq` is newer than everything accepted so far (accepts and accounts it).
  bool accept(std::uint32_t seq) noexcept;
};

}  // namespace overstep::control::udp
