#include "overstep/control/udp_protocol.hpp"

#include <bit>
#include <cmath>

namespace overstep::control::udp {

const char* toString(DecodeError e) {
  switch (e) {
    case DecodeError::None: return "none";
    case DecodeError::TooShort: return "too_short";
    case DecodeError::BadMagic: return "bad_magic";
    case DecodeError::BadVersion: return "bad_version";
    case DecodeError::BadType: return "bad_type";
    case DecodeError::BadFlags: return "bad_flags";
    case DecodeError::BadJointCount: return "bad_joint_count";
    case DecodeError::BadLength: return "bad_length";
    case DecodeError::BadReserved: return "bad_reserved";
    case DecodeError::BadCrc: return "bad_crc";
    case DecodeError::NonFinite: return "non_finite";
  }
  return "?";
}

namespace {
constexpr std::array<std::uint32_t, 256> makeCrcTable() {
  std::array<std::uint32_t, 256> t{};
  for (std::uint32_t i = 0; i < 256; ++i) {
    std::uint32_t c = i;
    for (int k = 0; k < 8; ++k) c = (c & 1u) ? (0xEDB88320u ^ (c >> 1)) : (c >> 1);
    t[i] = c;
  }
  return t;
}
constexpr std::array<std::uint32_t, 256> kCrcTable = makeCrcTable();
}  // namespace

std::uint32_t crc32(std::span<const std::uint8_t> data) noexcept {
  std::uint32_t c = 0xFFFFFFFFu;
  for (std::uint8_t byte : data) c = kCrcTable[(c ^ byte) & 0xFFu] ^ (c >> 8);
  return c ^ 0xFFFFFFFFu;
}

void putU16(std::uint8_t* p, std::uint16_t v) noexcept {
  p[0] = static_cast<std::uint8_t>(v & 0xFFu);
  p[1] = static_cast<std::uint8_t>(v >> 8);
}
void putU32(std::uint8_t* p, std::uint32_t v) noexcept {
  for (int i = 0; i < 4; ++i) p[i] = static_cast<std::uint8_t>((v >> (8 * i)) & 0xFFu);
}
void putU64(std::uint8_t* p, std::uint64_t v) noexcept {
  for (int i = 0; i < 8; ++i) p[i] = static_cast<std::uint8_t>((v >> (8 * i)) & 0xFFu);
}
void putF64(std::uint8_t* p, double v) noexcept { putU64(p, std::bit_cast<std::uint64_t>(v)); }

std::uint16_t getU16(const std::uint8_t* p) noexcept {
  return static_cast<std::uint16_t>(p[0] | (static_cast<std::uint16_t>(p[1]) << 8));
}
std::uint32_t getU32(const std::uint8_t* p) noexcept {
  std::uint32_t v = 0;
  for (int i = 0; i < 4; ++i) v |= static_cast<std::uint32_t>(p[i]) << (8 * i);
  return v;
}
std::uint64_t getU64(const std::uint8_t* p) noexcept {
  std::uint64_t v = 0;
  for (int i = 0; i < 8; ++i) v |= static_cast<std::uint64_t>(p[i]) << (8 * i);
  return v;
}
double getF64(const std::uint8_t* p) noexcept { return std::bit_cast<double>(getU64(p)); }

std::size_t encode(const PacketHeader& h, const double* a, const double* b, std::span<std::uint8_t> out) noexcept {
  if (h.joints < 1 || h.joints > kMaxJoints) return 0;
  if (h.type != PacketType::Command && h.type != PacketType::State) return 0;
  if ((h.flags & ~kKnownFlags) != 0) return 0;
  const std::size_t size = packetSize(h.joints);
  if (out.size() < size) return 0;
  std::uint8_t* p = out.data();
  for (std::size_t i = 0; i < 4; ++i) p[i] = kMagic[i];
  putU16(p + 4, kVersion);
  p[6] = static_cast<std::uint8_t>(h.type);
  p[7] = h.flags;
  putU32(p + 8, h.sequence);
  putU32(p + 12, h.ack);
  putU64(p + 16, static_cast<std::uint64_t>(h.stamp_ns));
  putU16(p + 24, h.joints);
  putU16(p + 26, 0);
  std::uint8_t* q = p + kHeaderSize;
  for (int j = 0; j < h.joints; ++j, q += kBytesPerJoint) {
    putF64(q, a[j]);
    putF64(q + 8, b[j]);
  }
  putU32(q, crc32({p, size - kTrailerSize}));
  return size;
}

DecodeError decode(std::span<const std::uint8_t> in, int expected_joints, PacketHeader& h, double* a,
                   double* b) noexcept {
  if (in.size() < kHeaderSize + kTrailerSize) return DecodeError::TooShort;
  const std::uint8_t* p = in.data();
  for (std::size_t i = 0; i < 4; ++i)
    if (p[i] != kMagic[i]) return DecodeError::BadMagic;
  if (getU16(p + 4) != kVersion) return DecodeError::BadVersion;
  const std::uint8_t type = p[6];
  if (type != static_cast<std::uint8_t>(PacketType::Command) && type != static_cast<std::uint8_t>(PacketType::State))
    return DecodeError::BadType;
  const std::uint8_t flags = p[7];
  if ((flags & ~kKnownFlags) != 0) return DecodeError::BadFlags;
  const std::uint16_t n = getU16(p + 24);
  if (n < 1 || n > kMaxJoints || (expected_joints > 0 && n != expected_joints)) return DecodeError::BadJointCount;
  if (in.size() != packetSize(n)) return DecodeError::BadLength;
  if (getU16(p + 26) != 0) return DecodeError::BadReserved;
  const std::size_t body = packetSize(n) - kTrailerSize;
  if (getU32(p + body) != crc32({p, body})) return DecodeError::BadCrc;
  const std::uint8_t* q = p + kHeaderSize;
  for (int j = 0; j < n; ++j, q += kBytesPerJoint) {
    const double va = getF64(q), vb = getF64(q + 8);
    if (!std::isfinite(va) || !std::isfinite(vb)) return DecodeError::NonFinite;
  }
  // Validated: now fill the outputs (a rejected packet leaves them untouched).
  q = p + kHeaderSize;
  for (int j = 0; j < n; ++j, q += kBytesPerJoint) {
    a[j] = getF64(q);
    b[j] = getF64(q + 8);
  }
  h.type = static_cast<PacketType>(type);
  h.flags = flags;
  h.sequence = getU32(p + 8);
  h.ack = getU32(p + 12);
  h.stamp_ns = static_cast<std::int64_t>(getU64(p + 16));
  h.joints = n;
  return DecodeError::None;
}

bool SequenceTracker::accept(std::uint32_t seq) noexcept {
  if (!have_last) {
    have_last = true;
    last = seq;
    ++accepted;
    return true;
  }
  const auto diff = static_cast<std::int32_t>(seq - last);  // serial-number arithmetic
  if (diff <= 0) {
    ++stale;
    return false;
  }
  if (diff > 1) {
    ++gaps;
    lost += static_cast<std::uint64_t>(diff - 1);
  }
  last = seq;
  ++accepted;
  return true;
}

}  // namespace overstep::control::udp
