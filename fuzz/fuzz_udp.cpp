// libFuzzer target: UDP datagrams of the hardware link (control/UDP_PROTOCOL.md). decode() must
// accept or reject any bytes without crashing; an accepted packet holds finite values only,
// re-encodes to the same bytes, is refused for any other expected joint count, and the sequence
// tracker never takes a duplicate as new. A custom mutator keeps the CRC right half of the time
// (and turns tiny inputs into valid packets), so the checks behind the CRC are reached.
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <span>

#include "overstep/control/udp_protocol.hpp"

using namespace overstep::control::udp;

extern "C" std::size_t LLVMFuzzerMutate(std::uint8_t* data, std::size_t size, std::size_t max_size);

extern "C" std::size_t LLVMFuzzerCustomMutator(std::uint8_t* data, std::size_t size, std::size_t max_size,
                                               unsigned seed) {
  if (size < 32 && max_size >= 32 + 16 * 24) {
    // A valid packet to start from: 1..24 joints, values from the seed.
    PacketHeader h;
    h.type = seed % 2 ? PacketType::Command : PacketType::State;
    h.sequence = seed;
    h.joints = static_cast<std::uint16_t>(1 + seed % 24);
    std::array<double, kMaxJoints> a{}, b{};
    for (int i = 0; i < h.joints; ++i) a[static_cast<std::size_t>(i)] = 0.01 * i, b[static_cast<std::size_t>(i)] = -0.5 * i;
    return encode(h, a.data(), b.data(), std::span<std::uint8_t>(data, max_size));
  }
  size = LLVMFuzzerMutate(data, size, max_size);
  if ((seed & 1) && size >= 32 && (size - 32) % 16 == 0) putU32(data + size - 4, crc32({data, size - 4}));
  return size;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static std::array<double, kMaxJoints> a, b;
  static std::array<std::uint8_t, 32 + 16 * kMaxJoints> again;
  const std::span<const std::uint8_t> in(data, size);
  PacketHeader h{};
  const DecodeError e = decode(in, 0, h, a.data(), b.data());
  if (toString(e) == nullptr) std::abort();
  if (e != DecodeError::None) return 0;
  if (h.joints < 1 || h.joints > kMaxJoints) std::abort();
  for (int i = 0; i < h.joints; ++i)
    if (!std::isfinite(a[static_cast<std::size_t>(i)]) || !std::isfinite(b[static_cast<std::size_t>(i)])) std::abort();
  const std::size_t n = encode(h, a.data(), b.data(), std::span<std::uint8_t>(again.data(), again.size()));
  if (n != size || std::memcmp(again.data(), data, n) != 0) std::abort();
  PacketHeader h2{};
  if (decode(in, h.joints, h2, a.data(), b.data()) != DecodeError::None) std::abort();
  if (decode(in, h.joints + 1, h2, a.data(), b.data()) != DecodeError::BadJointCount) std::abort();
  SequenceTracker t;
  if (!t.accept(h.sequence) || t.accept(h.sequence)) std::abort();
  return 0;
}
