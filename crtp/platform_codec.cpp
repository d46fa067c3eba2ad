#include "crtp/platform_codec.hpp"

#include <array>
#include <string>

#include "crtp/wire.hpp"

namespace flockd::crtp {
namespace {

using wire::PayloadReader;
using wire::PayloadWriter;

std::string text_of(std::span<const std::uint8_t> bytes) {
  std::string s;
  for (std::uint8_t b : bytes) {
    if (b == 0) break;
    s.push_back(static_cast<char>(b));
  }
  return s;
}

Status no_nul(std::string_view text, std::string_view what) {
  if (text.find('\0') == std::string_view::npos) return {};
  return unexpected(std::string(what) + ": text contains a NUL byte");
}

}  // namespace

std::string_view to_string(VersionCommand c) {
  switch (c) {
    case VersionCommand::protocol_version:
      return "protocol_version";
    case VersionCommand::firmware_version:
      return "firmware_version";
    case VersionCommand::device_type:
      return "device_type";
  }
  return "unknown";
}

CrtpPacket encode_version_request(VersionCommand which) {
  PayloadWriter w;
  w.u8(static_cast<std::uint8_t>(which));
  return wire::fixed_packet(Port::platform, kPlatformVersionChannel, w);
}

Result<VersionCommand> decode_version_request(const CrtpPacket& p) {
  constexpr std::string_view what = "version request";
  if (auto st = wire::expect_address(p, Port::platform, kPlatformVersionChannel, what); !st) {
    return unexpected(st.error());
  }
  if (auto st = wire::expect_size(p, 1, what); !st) return unexpected(st.error());
  const std::uint8_t c = p.payload()[0];
  if (c > static_cast<std::uint8_t>(VersionCommand::device_type)) {
    return unexpected("version request: unknown command " + wire::hex_byte(c));
  }
  return static_cast<VersionCommand>(c);
}

CrtpPacket encode_protocol_version_reply(std::int32_t version) {
  PayloadWriter w;
  w.u8(static_cast<std::uint8_t>(VersionCommand::protocol_version));
  w.i32(version);
  return wire::fixed_packet(Port::platform, kPlatformVersionChannel, w);
}

Result<std::int32_t> decode_protocol_version_reply(const CrtpPacket& p) {
  constexpr std::string_view what = "protocol version reply";
  if (auto st = wire::expect_address(p, Port::platform, kPlatformVersionChannel, what); !st) {
    return unexpected(st.error());
  }
  if (p.size() == 0) return unexpected(std::string("protocol version reply: empty"));
  PayloadReader r(p.payload());
  if (const std::uint8_t c = r.u8(); c != 0x00) {
    return unexpected("protocol version reply: command " + wire::hex_byte(c) + ", expected 0x00");
  }
  if (auto st = wire::expect_size(p, 5, what); !st) return unexpected(st.error());
  return r.i32();
}

Result<CrtpPacket> encode_version_text_reply(const VersionTextReply& r) {
  constexpr std::string_view what = "version text reply";
  if (r.command == VersionCommand::protocol_version) {
    return unexpected(std::string("version text reply: protocol_version has no text form"));
  }
  if (r.text.size() > kMaxVersionText) {
    return unexpected("version text reply: " + std::to_string(r.text.size()) +
                      " characters, at most 29");
  }
  if (auto st = no_nul(r.text, what); !st) return unexpected(st.error());
  PayloadWriter w;
  w.u8(static_cast<std::uint8_t>(r.command));
  for (char c : r.text) w.u8(static_cast<std::uint8_t>(c));
  return wire::checked_packet(Port::platform, kPlatformVersionChannel, w, what);
}

Result<VersionTextReply> decode_version_text_reply(const CrtpPacket& p) {
  constexpr std::string_view what = "version text reply";
  if (auto st = wire::expect_address(p, Port::platform, kPlatformVersionChannel, what); !st) {
    return unexpected(st.error());
  }
  if (p.size() == 0) return unexpected(std::string("version text reply: empty"));
  PayloadReader r(p.payload());
  const std::uint8_t c = r.u8();
  if (c != static_cast<std::uint8_t>(VersionCommand::firmware_version) &&
      c != static_cast<std::uint8_t>(VersionCommand::device_type)) {
    return unexpected("version text reply: command " + wire::hex_byte(c) +
                      ", expected 0x01 or 0x02");
  }
  VersionTextReply reply;
  reply.command = static_cast<VersionCommand>(c);
  reply.text = text_of(r.rest());
  return reply;
}

namespace {

// Leading decimal digits of `s` (at most 6) as a number, removed from s.
std::optional<int> take_number(std::string_view& s) {
  std::size_t n = 0;
  int v = 0;
  while (n < s.size() && n < 6 && s[n] >= '0' && s[n] <= '9') v = v * 10 + (s[n++] - '0');
  if (n == 0) return std::nullopt;
  s.remove_prefix(n);
  return v;
}

}  // namespace

std::optional<FirmwareTag> parse_firmware_tag(std::string_view text) {
  FirmwareTag tag;
  std::string_view s = text;
  const auto year = take_number(s);
  if (!year || *year < 2000 || *year > 9999 || s.empty() || s.front() != '.') return std::nullopt;
  s.remove_prefix(1);
  const auto month = take_number(s);
  if (!month || *month < 1 || *month > 12) return std::nullopt;
  tag.year = *year;
  tag.month = *month;
  if (!s.empty() && s.front() == '.') {
    s.remove_prefix(1);
    const auto patch = take_number(s);
    if (!patch) return std::nullopt;
    tag.patch = *patch;
  }
  if (!s.empty() && s.front() == '-') {
    const std::size_t end = s.find(' ');
    tag.pre_release = std::string(s.substr(1, end == std::string_view::npos ? s.npos : end - 1));
    if (tag.pre_release.empty()) return std::nullopt;
    s.remove_prefix(end == std::string_view::npos ? s.size() : end);
  }
  if (s.starts_with(" +")) {
    s.remove_prefix(2);
    const auto after = take_number(s);
    if (!after) return std::nullopt;
    tag.commits_after = *after;
  }
  if (!s.empty()) return std::nullopt;
  return tag;
}

Result<CrtpPacket> encode_echo(std::span<const std::uint8_t> payload) {
  return CrtpPacket::make(Port::link, kLinkEchoChannel, payload);
}

Result<SmallBytes<kMaxPayload>> decode_echo(const CrtpPacket& p) {
  if (auto st = wire::expect_address(p, Port::link, kLinkEchoChannel, "echo"); !st) {
    return unexpected(st.error());
  }
  return *SmallBytes<kMaxPayload>::from(p.payload());  // a packet never exceeds 30 bytes
}

CrtpPacket encode_source_request() {
  PayloadWriter w;
  w.u8(0x00);
  return wire::fixed_packet(Port::link, kLinkSourceChannel, w);
}

Result<CrtpPacket> encode_source_reply(std::string_view text) {
  constexpr std::string_view what = "source reply";
  if (text.size() > kSourceReplySize) {
    return unexpected("source reply: " + std::to_string(text.size()) + " characters, at most 30");
  }
  if (auto st = no_nul(text, what); !st) return unexpected(st.error());
  PayloadWriter w;
  for (char c : text) w.u8(static_cast<std::uint8_t>(c));
  while (w.size() < kSourceReplySize) w.u8(0);
  return wire::checked_packet(Port::link, kLinkSourceChannel, w, what);
}

Result<std::string> decode_source_reply(const CrtpPacket& p) {
  constexpr std::string_view what = "source reply";
  if (auto st = wire::expect_address(p, Port::link, kLinkSourceChannel, what); !st) {
    return unexpected(st.error());
  }
  if (auto st = wire::expect_size(p, kSourceReplySize, what); !st) return unexpected(st.error());
  return text_of(p.payload());
}

Result<CrtpPacket> encode_console(std::string_view text) {
  PayloadWriter w;
  for (char c : text) w.u8(static_cast<std::uint8_t>(c));
  return wire::checked_packet(Port::console, kConsoleChannel, w, "console");
}

Result<std::string> decode_console(const CrtpPacket& p) {
  if (auto st = wire::expect_address(p, Port::console, kConsoleChannel, "console"); !st) {
    return unexpected(st.error());
  }
  const auto bytes = p.payload();
  return std::string(bytes.begin(), bytes.end());
}

WireBytes null_packet_wire() {
  const std::array<std::uint8_t, 1> b = {kNullPacketByte};
  return *WireBytes::from(b);
}

WireBytes safelink_probe_wire(bool enable) {
  const std::array<std::uint8_t, 3> b = {kNullPacketByte, kSafelinkCommand,
                                         static_cast<std::uint8_t>(enable ? 1 : 0)};
  return *WireBytes::from(b);
}

Result<bool> decode_safelink_ack(std::span<const std::uint8_t> ack) {
  if (ack.size() != 3) {
    return unexpected("safelink ack: " + std::to_string(ack.size()) + " bytes, expected 3");
  }
  if (!is_null_header(ack[0]) || ack[1] != kSafelinkCommand || ack[2] > 1) {
    return unexpected("safelink ack: bytes " + wire::hex_byte(ack[0]) + " " +
                      wire::hex_byte(ack[1]) + " " + wire::hex_byte(ack[2]) +
                      " are not a safelink echo");
  }
  return ack[2] == 1;
}

Result<EmptyAck> decode_empty_ack(std::span<const std::uint8_t> ack) {
  if (ack.empty()) return unexpected(std::string("empty ack: no header byte"));
  if (ack.size() > kMaxWireSize) {
    return unexpected("empty ack: " + std::to_string(ack.size()) + " bytes exceeds 31");
  }
  if (!is_null_header(ack[0])) {
    return unexpected("empty ack: header " + wire::hex_byte(ack[0]) + " is not a null packet");
  }
  EmptyAck e;
  e.link_bits = decode_header(ack[0]).link_bits;
  if (ack.size() >= 3 && ack[1] == 0x01) e.rssi_neg_dbm = ack[2];
  return e;
}

}  // namespace flockd::crtp
