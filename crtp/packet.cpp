#include "crtp/packet.hpp"

#include <algorithm>
#include <array>
#include <cassert>
#include <cmath>
#include <cstdlib>
#include <string>

#include "crtp/wire.hpp"

namespace flockd::crtp {

std::string_view to_string(Port p) {
  switch (p) {
    case Port::console:
      return "console";
    case Port::param:
      return "param";
    case Port::setpoint_rpyt:
      return "setpoint_rpyt";
    case Port::mem:
      return "mem";
    case Port::log:
      return "log";
    case Port::localization:
      return "localization";
    case Port::setpoint_generic:
      return "setpoint_generic";
    case Port::setpoint_hl:
      return "setpoint_hl";
    case Port::supervisor:
      return "supervisor";
    case Port::platform:
      return "platform";
    case Port::link:
      return "link";
  }
  return "unassigned";
}

Result<CrtpPacket> CrtpPacket::make(Port port, std::uint8_t channel,
                                    std::span<const std::uint8_t> payload) {
  if (static_cast<std::uint8_t>(port) > 15) {
    return unexpected("crtp packet: port " + std::to_string(static_cast<int>(port)) +
                      " out of range 0..15");
  }
  if (channel > kMaxChannel) {
    return unexpected("crtp packet: channel " + std::to_string(channel) + " out of range 0..3");
  }
  auto bytes = SmallBytes<kMaxPayload>::from(payload);
  if (!bytes) {
    return unexpected("crtp packet: payload of " + std::to_string(payload.size()) +
                      " bytes exceeds 30");
  }
  CrtpPacket p;
  p.port_ = port;
  p.channel_ = channel;
  p.payload_ = *bytes;
  return p;
}

std::uint8_t CrtpPacket::header() const {
  return encode_header(port_, channel_);
}

WireBytes CrtpPacket::to_wire() const {
  std::array<std::uint8_t, kMaxWireSize> buf{};
  buf[0] = header();
  std::copy(payload().begin(), payload().end(), buf.begin() + 1);
  // Cannot fail: payload is at most 30 bytes by construction.
  return *WireBytes::from(std::span<const std::uint8_t>(buf.data(), 1 + size()));
}

std::uint8_t encode_header(Port port, std::uint8_t channel) {
  const auto p = static_cast<std::uint8_t>(port);
  assert(p <= 15 && channel <= kMaxChannel);
  return static_cast<std::uint8_t>(((p & 0x0F) << 4) | (channel & 0x03));
}

CrtpHeader decode_header(std::uint8_t header) {
  CrtpHeader h;
  h.port = static_cast<std::uint8_t>(header >> 4);
  h.link_bits = static_cast<std::uint8_t>((header >> 2) & 0x03);
  h.channel = static_cast<std::uint8_t>(header & 0x03);
  return h;
}

WireBytes with_link_bits(const WireBytes& wire, std::uint8_t up, std::uint8_t down) {
  if (wire.empty()) return wire;
  std::array<std::uint8_t, kMaxWireSize> b{};
  const auto src = wire.span();
  std::copy(src.begin(), src.end(), b.begin());
  b[0] = static_cast<std::uint8_t>((b[0] & 0xF3) | ((up & 1) << 3) | ((down & 1) << 2));
  return *WireBytes::from(std::span<const std::uint8_t>(b.data(), src.size()));
}

Result<CrtpPacket> decode_packet(std::span<const std::uint8_t> wire) {
  if (wire.empty()) return unexpected(std::string("crtp packet: empty, no header byte"));
  if (wire.size() > kMaxWireSize) {
    return unexpected("crtp packet: " + std::to_string(wire.size()) +
                      " bytes exceeds 31 (header + 30)");
  }
  const CrtpHeader h = decode_header(wire[0]);
  return CrtpPacket::make(static_cast<Port>(h.port), h.channel, wire.subspan(1));
}

namespace wire {

CrtpPacket fixed_packet(Port port, std::uint8_t channel, const PayloadWriter& w) {
  if (!w.ok()) std::abort();
  auto p = CrtpPacket::make(port, channel, w.view());
  if (!p) std::abort();
  return std::move(p).value();
}

Result<CrtpPacket> checked_packet(Port port, std::uint8_t channel, const PayloadWriter& w,
                                  std::string_view what) {
  if (!w.ok()) return unexpected(std::string(what) + ": payload exceeds 30 bytes");
  return CrtpPacket::make(port, channel, w.view());
}

namespace {

std::string label(std::string_view what, std::string_view detail) {
  std::string s(what);
  if (!detail.empty()) {
    s += ' ';
    s += detail;
  }
  return s;
}

}  // namespace

Status expect_address(const CrtpPacket& p, Port port, std::uint8_t channel, std::string_view what,
                      std::string_view detail) {
  if (p.port() == port && p.channel() == channel) return {};
  return unexpected(label(what, detail) + ": expected port " +
                    std::to_string(static_cast<int>(port)) + " channel " + std::to_string(channel) +
                    ", got port " + std::to_string(p.port_number()) + " channel " +
                    std::to_string(p.channel()));
}

Status expect_size(const CrtpPacket& p, std::size_t size, std::string_view what,
                   std::string_view detail) {
  if (p.size() == size) return {};
  return unexpected(label(what, detail) + ": " + std::to_string(p.size()) +
                    " payload bytes, expected " + std::to_string(size));
}

Status expect_size_range(const CrtpPacket& p, std::size_t min, std::size_t max,
                         std::string_view what, std::string_view detail) {
  if (p.size() >= min && p.size() <= max) return {};
  return unexpected(label(what, detail) + ": " + std::to_string(p.size()) +
                    " payload bytes, expected " + std::to_string(min) + ".." + std::to_string(max));
}

Status expect_finite(float v, std::string_view what, std::string_view field) {
  if (std::isfinite(v)) return {};
  return unexpected(std::string(what) + ": " + std::string(field) + " is not finite");
}

std::string hex_byte(std::uint8_t v) {
  constexpr std::string_view kHex = "0123456789ABCDEF";
  std::string s = "0x";
  s += kHex[v >> 4];
  s += kHex[v & 0x0F];
  return s;
}

}  // namespace wire
}  // namespace flockd::crtp
