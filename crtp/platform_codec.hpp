#pragma once
// Platform (port 13), link service (port 15), console (port 0), and the link-level null
// packet and safelink probe that the nRF51 radio chip answers itself.
// Sources: firmware src/modules/src/platformservice.c, crtpservice.c, console.c,
// src/modules/interface/crtp.h, docs/functional-areas/crtp/crtp_link.md; cflib
// cflib/crazyflie/platformservice.py, cflib/crtp/radiodriver.py; crazyflie2-nrf-firmware
// src/esb.c, src/main.c.
//
//   13:1 [0x00]            -> [0x00, protocol version i32]           (5 bytes)
//   13:1 [0x01] / [0x02]   -> [cmd, firmware tag / device type text] (<= 29 chars, no NUL)
//   15:0 echo: any payload, answered with the same packet
//   15:1 source: any payload -> 30 bytes "Bitcraze Crazyflie" + NUL padding
//   0:0 console: printf text, no terminator
//   null packet: the single byte 0xFF (port 15 channel 3, both link bits set)
//   safelink: FF 05 01 enables (FF 05 00 disables); the nRF51 echoes the three bytes

#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>

#include "base/result.hpp"
#include "crtp/packet.hpp"

namespace flockd::crtp {

inline constexpr std::uint8_t kPlatformCommandChannel = 0;
inline constexpr std::uint8_t kPlatformVersionChannel = 1;
inline constexpr std::uint8_t kPlatformAppChannel = 2;
inline constexpr std::uint8_t kLinkEchoChannel = 0;
inline constexpr std::uint8_t kLinkSourceChannel = 1;
inline constexpr std::uint8_t kLinkSinkChannel = 2;
inline constexpr std::uint8_t kLinkNullChannel = 3;
inline constexpr std::uint8_t kConsoleChannel = 0;
inline constexpr std::string_view kSourceMagic = "Bitcraze Crazyflie";
inline constexpr std::size_t kSourceReplySize = 30;
inline constexpr std::size_t kMaxVersionText = kMaxPayload - 1;  // 29

enum class VersionCommand : std::uint8_t {
  protocol_version = 0x00,
  firmware_version = 0x01,
  device_type = 0x02,
};
std::string_view to_string(VersionCommand c);

// 13:1 requests.
CrtpPacket encode_version_request(VersionCommand which);
Result<VersionCommand> decode_version_request(const CrtpPacket& p);

// 13:1 replies.
CrtpPacket encode_protocol_version_reply(std::int32_t version);
Result<std::int32_t> decode_protocol_version_reply(const CrtpPacket& p);

struct VersionTextReply {
  VersionCommand command = VersionCommand::firmware_version;  // firmware_version/device_type
  std::string text;                                           // e.g. "2025.12" or "CF2.1"
  bool operator==(const VersionTextReply&) const = default;
};
Result<CrtpPacket> encode_version_text_reply(const VersionTextReply& r);  // text <= 29 chars
// The text ends at the packet end (or at a NUL, if any).
Result<VersionTextReply> decode_version_text_reply(const CrtpPacket& p);

// The firmware tag (13:1 [0x01]) as the firmware's tools/make/versionTemplate.py builds it:
// `git describe --tags` of the build, e.g. "2026.08", "2025.12.1", "2026.08-rc1", with
// " +N" when the build is N commits past that tag ("2026.04 +12"); "NA" without git.
// Release tags are YEAR.MONTH[.PATCH] ("2013.4" and "2015.08" both occur).
struct FirmwareTag {
  int year = 0;
  int month = 0;
  int patch = 0;
  std::string pre_release;  // "rc1", "beta1"; empty for a release
  int commits_after = 0;    // the N of " +N"
  bool operator==(const FirmwareTag&) const = default;
};
// Nothing for a tag that is not a release's (a branch build, "NA", a fork's own names).
std::optional<FirmwareTag> parse_firmware_tag(std::string_view text);

// 15:0 echo (request and reply are the same packet).
Result<CrtpPacket> encode_echo(std::span<const std::uint8_t> payload);  // <= 30 bytes
Result<SmallBytes<kMaxPayload>> decode_echo(const CrtpPacket& p);

// 15:1 source. The request payload is ignored by the firmware; cflib sends [0x00].
CrtpPacket encode_source_request();
Result<CrtpPacket> encode_source_reply(std::string_view text);  // NUL-padded to 30 bytes
// The text up to the first NUL. Requires the full 30-byte reply.
Result<std::string> decode_source_reply(const CrtpPacket& p);
inline bool is_crazyflie_source(std::string_view text) {
  return text.substr(0, kSourceMagic.size()) == kSourceMagic;
}

// 0:0 console text.
Result<CrtpPacket> encode_console(std::string_view text);  // <= 30 bytes
Result<std::string> decode_console(const CrtpPacket& p);

// Raw radio payloads handled by the nRF51, below CRTP.
inline constexpr std::uint8_t kNullPacketByte = 0xFF;
inline constexpr std::uint8_t kSafelinkCommand = 0x05;
WireBytes null_packet_wire();                // {0xFF}
WireBytes safelink_probe_wire(bool enable);  // {0xFF, 0x05, 0x01 or 0x00}
// The ack payload answering a safelink probe: 3 bytes, null header (link bits ignored),
// 0x05, then 0 or 1. Returns the state the Crazyflie confirmed.
Result<bool> decode_safelink_ack(std::span<const std::uint8_t> ack);

// An empty ack (null header). nRF51 builds with RSSI_ACK_PACKET append [0x01, rssi] where
// rssi is the uplink signal as a positive -dBm number.
struct EmptyAck {
  std::uint8_t link_bits = 0;
  std::optional<std::uint8_t> rssi_neg_dbm;
  bool operator==(const EmptyAck&) const = default;
};
Result<EmptyAck> decode_empty_ack(std::span<const std::uint8_t> ack);

}  // namespace flockd::crtp
