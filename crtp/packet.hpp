#pragma once
// CRTP packet value type: port, channel and up to 30 payload bytes, plus the header byte.
//
// Header byte (firmware crtp.h): bits 7..4 port, bits 3..2 link bits (the radio layer's
// safelink sequence bits; zero here, the link layer sets them), bits 1..0 channel.

#include <algorithm>
#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <string_view>

#include "base/result.hpp"

namespace flockd::crtp {

inline constexpr std::size_t kMaxPayload = 30;                // firmware CRTP_MAX_DATA_SIZE
inline constexpr std::size_t kMaxWireSize = 1 + kMaxPayload;  // header + payload
inline constexpr std::uint8_t kMaxChannel = 3;

// Named ports; a decoded packet may carry any value 0..15 (unnamed ones print "unassigned").
enum class Port : std::uint8_t {
  console = 0,
  param = 2,
  setpoint_rpyt = 3,
  mem = 4,
  log = 5,
  localization = 6,
  setpoint_generic = 7,
  setpoint_hl = 8,
  supervisor = 9,
  platform = 13,
  link = 15,
};
std::string_view to_string(Port p);

// A byte string of at most N bytes stored inline (no allocation on the hot path).
template <std::size_t N>
class SmallBytes {
 public:
  SmallBytes() = default;
  // nullopt if `bytes` is longer than N.
  static std::optional<SmallBytes> from(std::span<const std::uint8_t> bytes) {
    if (bytes.size() > N) return std::nullopt;
    SmallBytes b;
    std::copy(bytes.begin(), bytes.end(), b.data_.begin());
    b.size_ = bytes.size();
    return b;
  }
  std::span<const std::uint8_t> span() const { return {data_.data(), size_}; }
  std::size_t size() const { return size_; }
  bool empty() const { return size_ == 0; }
  std::uint8_t operator[](std::size_t i) const { return data_[i]; }
  static constexpr std::size_t capacity() { return N; }
  bool operator==(const SmallBytes& o) const {
    return std::equal(span().begin(), span().end(), o.span().begin(), o.span().end());
  }

 private:
  std::array<std::uint8_t, N> data_{};
  std::size_t size_ = 0;
};

using WireBytes = SmallBytes<kMaxWireSize>;

class CrtpPacket {
 public:
  CrtpPacket() = default;  // port 0 (console), channel 0, no payload

  // Fails if the channel is above 3, the port number above 15 or the payload above 30 bytes.
  static Result<CrtpPacket> make(Port port, std::uint8_t channel,
                                 std::span<const std::uint8_t> payload);

  Port port() const { return port_; }
  std::uint8_t port_number() const { return static_cast<std::uint8_t>(port_); }
  std::uint8_t channel() const { return channel_; }
  std::span<const std::uint8_t> payload() const { return payload_.span(); }
  std::size_t size() const { return payload_.size(); }  // payload bytes, header excluded

  std::uint8_t header() const;  // link bits zero
  WireBytes to_wire() const;    // header byte followed by the payload

  bool operator==(const CrtpPacket& o) const = default;

 private:
  Port port_ = Port::console;
  std::uint8_t channel_ = 0;
  SmallBytes<kMaxPayload> payload_;
};

struct CrtpHeader {
  std::uint8_t port = 0;       // 0..15
  std::uint8_t channel = 0;    // 0..3
  std::uint8_t link_bits = 0;  // 0..3: bit 1 = uplink toggle, bit 0 = downlink toggle
  bool operator==(const CrtpHeader&) const = default;
};

// port and channel must be in range (checked by assert); link bits are zero.
std::uint8_t encode_header(Port port, std::uint8_t channel);
CrtpHeader decode_header(std::uint8_t header);

// Header + payload as carried by the radio; link bits are dropped. Rejects an empty buffer
// and more than 30 payload bytes. A null packet (see is_null_header) decodes like any other
// port 15 channel 3 packet; callers normally drop it first.
Result<CrtpPacket> decode_packet(std::span<const std::uint8_t> wire);

// `wire` with its header's link bits set (safelink's sequence bits: bit 3 the uplink's, bit
// 2 the downlink's); an empty one as it is.
WireBytes with_link_bits(const WireBytes& wire, std::uint8_t up, std::uint8_t down);

// Port 15 channel 3 with any link bits: the link-level "null" packet (polls, empty acks).
inline bool is_null_header(std::uint8_t header) {
  return (header & 0xF3) == 0xF3;
}

}  // namespace flockd::crtp
