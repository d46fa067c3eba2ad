#pragma once
// Shared helpers for the CRTP codec tests. Expected bytes in the tests are written out by
// hand from the firmware's packed struct layouts (little-endian IEEE-754 floats; e.g.
// 1.0f = 00 00 80 3F), never produced by the encoder under test.

#include <doctest/doctest.h>

#include <cstdint>
#include <initializer_list>
#include <sstream>
#include <string>
#include <string_view>
#include <vector>

#include "crtp/packet.hpp"

namespace flockd::crtp::test {

using Bytes = std::vector<std::uint8_t>;

inline Bytes bytes(std::initializer_list<int> v) {
  Bytes out;
  for (int b : v) out.push_back(static_cast<std::uint8_t>(b));
  return out;
}

// Concatenation: cat(bytes({0x70, 0x07}), f32_one, ...).
template <class... T>
Bytes cat(const T&... parts) {
  Bytes out;
  (out.insert(out.end(), parts.begin(), parts.end()), ...);
  return out;
}

inline Bytes text(std::string_view s, bool nul = false) {
  Bytes out(s.begin(), s.end());
  if (nul) out.push_back(0);
  return out;
}

inline Bytes wire_of(const CrtpPacket& p) {
  const auto w = p.to_wire();
  return Bytes(w.span().begin(), w.span().end());
}

inline std::string hex(const Bytes& b) {
  std::ostringstream os;
  constexpr std::string_view kHex = "0123456789ABCDEF";
  for (std::size_t i = 0; i < b.size(); ++i) {
    if (i) os << ' ';
    os << kHex[b[i] >> 4] << kHex[b[i] & 0xF];
  }
  return os.str();
}

// Header byte + payload -> packet; the wire bytes must be a valid packet.
inline CrtpPacket packet(const Bytes& wire) {
  auto p = decode_packet(wire);
  REQUIRE_MESSAGE(p.has_value(), p.error());
  return *p;
}

// Same port/channel, payload with one byte removed from / added to the end.
inline CrtpPacket shorter(const CrtpPacket& p) {
  auto payload = p.payload();
  return CrtpPacket::make(p.port(), p.channel(), payload.first(payload.size() - 1)).value();
}
inline CrtpPacket longer(const CrtpPacket& p) {
  Bytes payload(p.payload().begin(), p.payload().end());
  payload.push_back(0x00);
  return CrtpPacket::make(p.port(), p.channel(), payload).value();
}
inline CrtpPacket readdressed(const CrtpPacket& p, Port port, std::uint8_t channel) {
  return CrtpPacket::make(port, channel, p.payload()).value();
}

// Little-endian float constants used throughout (IEEE-754 single precision).
inline const Bytes f32_0 = bytes({0x00, 0x00, 0x00, 0x00});
inline const Bytes f32_1 = bytes({0x00, 0x00, 0x80, 0x3F});
inline const Bytes f32_m1 = bytes({0x00, 0x00, 0x80, 0xBF});
inline const Bytes f32_2 = bytes({0x00, 0x00, 0x00, 0x40});
inline const Bytes f32_3 = bytes({0x00, 0x00, 0x40, 0x40});
inline const Bytes f32_4 = bytes({0x00, 0x00, 0x80, 0x40});
inline const Bytes f32_0_5 = bytes({0x00, 0x00, 0x00, 0x3F});
inline const Bytes f32_m0_5 = bytes({0x00, 0x00, 0x00, 0xBF});
inline const Bytes f32_0_25 = bytes({0x00, 0x00, 0x80, 0x3E});
inline const Bytes f32_1_5 = bytes({0x00, 0x00, 0xC0, 0x3F});
inline const Bytes f32_45 = bytes({0x00, 0x00, 0x34, 0x42});
inline const Bytes f32_m45 = bytes({0x00, 0x00, 0x34, 0xC2});
inline const Bytes f32_90 = bytes({0x00, 0x00, 0xB4, 0x42});
inline const Bytes f32_m90 = bytes({0x00, 0x00, 0xB4, 0xC2});

}  // namespace flockd::crtp::test
