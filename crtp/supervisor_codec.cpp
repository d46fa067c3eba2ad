#include "crtp/supervisor_codec.hpp"

#include <string>
#include <utility>

#include "crtp/wire.hpp"

namespace flockd::crtp {
namespace {

using wire::PayloadReader;
using wire::PayloadWriter;

bool uses_supervisor_port(int protocol_version) {
  return protocol_version >= kProtocolSupervisorPort;
}

CrtpPacket command_packet(Port port, std::uint8_t channel, std::uint8_t cmd) {
  PayloadWriter w;
  w.u8(cmd);
  return wire::fixed_packet(port, channel, w);
}

CrtpPacket three_byte_packet(Port port, std::uint8_t channel, std::uint8_t b0, bool b1, bool b2) {
  PayloadWriter w;
  w.u8(b0);
  w.boolean(b1);
  w.boolean(b2);
  return wire::fixed_packet(port, channel, w);
}

constexpr auto u8(SupervisorCommand c) {
  return static_cast<std::uint8_t>(c);
}

// Shared by the arm and recovery reply decoders: [code, a, b] on 9:1 (code = cmd|0x80) or
// on 13:0 (code = cmd).
Result<std::pair<bool, bool>> decode_pair_reply(const CrtpPacket& p, SupervisorCommand cmd,
                                                std::string_view what) {
  std::uint8_t expected_code = 0;
  if (p.port() == Port::supervisor && p.channel() == kSupervisorCommandChannel) {
    expected_code = static_cast<std::uint8_t>(u8(cmd) | kSupervisorResponseBit);
  } else if (p.port() == Port::platform && p.channel() == kPlatformCommandChannel) {
    expected_code = u8(cmd);
  } else {
    return unexpected(std::string(what) +
                      ": expected port 9 channel 1 or port 13 channel 0, got port " +
                      std::to_string(p.port_number()) + " channel " + std::to_string(p.channel()));
  }
  if (auto st = wire::expect_size(p, 3, what); !st) return unexpected(st.error());
  PayloadReader r(p.payload());
  const std::uint8_t code = r.u8();
  if (code != expected_code) {
    return unexpected(std::string(what) + ": response code " + wire::hex_byte(code) +
                      ", expected " + wire::hex_byte(expected_code));
  }
  const bool a = r.boolean();
  const bool b = r.boolean();
  return std::make_pair(a, b);
}

}  // namespace

std::string_view to_string(SupervisorCommand c) {
  switch (c) {
    case SupervisorCommand::arm:
      return "arm";
    case SupervisorCommand::crash_recovery:
      return "crash_recovery";
    case SupervisorCommand::emergency_stop:
      return "emergency_stop";
    case SupervisorCommand::emergency_stop_watchdog:
      return "emergency_stop_watchdog";
  }
  return "unknown";
}

std::string_view to_string(SupervisorInfo i) {
  switch (i) {
    case SupervisorInfo::can_be_armed:
      return "can_be_armed";
    case SupervisorInfo::is_armed:
      return "is_armed";
    case SupervisorInfo::is_auto_armed:
      return "is_auto_armed";
    case SupervisorInfo::can_fly:
      return "can_fly";
    case SupervisorInfo::is_flying:
      return "is_flying";
    case SupervisorInfo::is_tumbled:
      return "is_tumbled";
    case SupervisorInfo::is_locked:
      return "is_locked";
    case SupervisorInfo::is_crashed:
      return "is_crashed";
    case SupervisorInfo::hl_control_active:
      return "hl_control_active";
    case SupervisorInfo::hl_traj_finished:
      return "hl_traj_finished";
    case SupervisorInfo::hl_control_disabled:
      return "hl_control_disabled";
    case SupervisorInfo::state_bitfield:
      return "state_bitfield";
  }
  return "unknown";
}

bool supervisor_state_bit(std::uint16_t bitfield, SupervisorInfo which) {
  const auto n = static_cast<unsigned>(which);
  if (n < 0x01 || n > 0x0B) return false;
  return ((bitfield >> (n - 1)) & 1u) != 0;
}

CrtpPacket encode_arm(bool arm, int protocol_version) {
  PayloadWriter w;
  w.u8(u8(SupervisorCommand::arm));
  w.boolean(arm);
  if (uses_supervisor_port(protocol_version)) {
    return wire::fixed_packet(Port::supervisor, kSupervisorCommandChannel, w);
  }
  return wire::fixed_packet(Port::platform, kPlatformCommandChannel, w);
}

CrtpPacket encode_crash_recovery(int protocol_version) {
  if (uses_supervisor_port(protocol_version)) {
    return command_packet(Port::supervisor, kSupervisorCommandChannel,
                          u8(SupervisorCommand::crash_recovery));
  }
  return command_packet(Port::platform, kPlatformCommandChannel,
                        u8(SupervisorCommand::crash_recovery));
}

// The localization generic types 3 and 4 share the supervisor command values.
CrtpPacket encode_emergency_stop(int protocol_version) {
  if (uses_supervisor_port(protocol_version)) {
    return command_packet(Port::supervisor, kSupervisorCommandChannel,
                          u8(SupervisorCommand::emergency_stop));
  }
  return command_packet(Port::localization, kLocalizationGenericChannel,
                        u8(SupervisorCommand::emergency_stop));
}

CrtpPacket encode_emergency_stop_watchdog(int protocol_version) {
  if (uses_supervisor_port(protocol_version)) {
    return command_packet(Port::supervisor, kSupervisorCommandChannel,
                          u8(SupervisorCommand::emergency_stop_watchdog));
  }
  return command_packet(Port::localization, kLocalizationGenericChannel,
                        u8(SupervisorCommand::emergency_stop_watchdog));
}

CrtpPacket encode_supervisor_info_request(SupervisorInfo which) {
  return command_packet(Port::supervisor, kSupervisorInfoChannel, static_cast<std::uint8_t>(which));
}

Result<SupervisorRequest> decode_supervisor_request(const CrtpPacket& p) {
  constexpr std::string_view what = "supervisor request";
  const bool on_supervisor =
      p.port() == Port::supervisor && p.channel() == kSupervisorCommandChannel;
  const bool on_platform = p.port() == Port::platform && p.channel() == kPlatformCommandChannel;
  const bool on_localization =
      p.port() == Port::localization && p.channel() == kLocalizationGenericChannel;
  if (!on_supervisor && !on_platform && !on_localization) {
    return unexpected(
        "supervisor request: expected port 9 channel 1, 13 channel 0 or 6 channel "
        "1, got port " +
        std::to_string(p.port_number()) + " channel " + std::to_string(p.channel()));
  }
  if (p.size() == 0) return unexpected(std::string("supervisor request: empty, no command byte"));
  PayloadReader r(p.payload());
  const std::uint8_t cmd = r.u8();
  SupervisorRequest req;
  req.legacy = !on_supervisor;
  const bool arm_family =
      cmd == u8(SupervisorCommand::arm) || cmd == u8(SupervisorCommand::crash_recovery);
  const bool stop_family = cmd == u8(SupervisorCommand::emergency_stop) ||
                           cmd == u8(SupervisorCommand::emergency_stop_watchdog);
  // The legacy ports each carry only half of the commands.
  if (!(arm_family || stop_family) || (on_platform && !arm_family) ||
      (on_localization && !stop_family)) {
    return unexpected("supervisor request: command " + wire::hex_byte(cmd) + " not valid on port " +
                      std::to_string(p.port_number()) + " channel " + std::to_string(p.channel()));
  }
  req.command = static_cast<SupervisorCommand>(cmd);
  const std::size_t size = req.command == SupervisorCommand::arm ? 2 : 1;
  if (auto st = wire::expect_size(p, size, what, to_string(req.command)); !st) {
    return unexpected(st.error());
  }
  if (req.command == SupervisorCommand::arm) req.arm = r.boolean();
  return req;
}

Result<SupervisorInfo> decode_supervisor_info_request(const CrtpPacket& p) {
  constexpr std::string_view what = "supervisor info request";
  if (auto st = wire::expect_address(p, Port::supervisor, kSupervisorInfoChannel, what); !st) {
    return unexpected(st.error());
  }
  if (auto st = wire::expect_size(p, 1, what); !st) return unexpected(st.error());
  const std::uint8_t q = p.payload()[0];
  if (q < 0x01 || q > 0x0C) {
    return unexpected("supervisor info request: unknown query " + wire::hex_byte(q));
  }
  return static_cast<SupervisorInfo>(q);
}

CrtpPacket encode_arm_reply(const ArmReply& r, int protocol_version) {
  if (uses_supervisor_port(protocol_version)) {
    return three_byte_packet(Port::supervisor, kSupervisorCommandChannel,
                             u8(SupervisorCommand::arm) | kSupervisorResponseBit, r.success,
                             r.is_armed);
  }
  return three_byte_packet(Port::platform, kPlatformCommandChannel, u8(SupervisorCommand::arm),
                           r.success, r.is_armed);
}

CrtpPacket encode_crash_recovery_reply(const CrashRecoveryReply& r, int protocol_version) {
  if (uses_supervisor_port(protocol_version)) {
    return three_byte_packet(Port::supervisor, kSupervisorCommandChannel,
                             u8(SupervisorCommand::crash_recovery) | kSupervisorResponseBit,
                             r.success, r.recovered);
  }
  return three_byte_packet(Port::platform, kPlatformCommandChannel,
                           u8(SupervisorCommand::crash_recovery), r.success, r.recovered);
}

CrtpPacket encode_supervisor_info_reply(const SupervisorInfoReply& r) {
  PayloadWriter w;
  w.u8(static_cast<std::uint8_t>(static_cast<std::uint8_t>(r.query) | kSupervisorResponseBit));
  if (r.query == SupervisorInfo::state_bitfield) {
    w.u16(r.value);
  } else {
    w.boolean(r.value != 0);
  }
  return wire::fixed_packet(Port::supervisor, kSupervisorInfoChannel, w);
}

Result<ArmReply> decode_arm_reply(const CrtpPacket& p) {
  auto pair = decode_pair_reply(p, SupervisorCommand::arm, "arm reply");
  if (!pair) return unexpected(pair.error());
  return ArmReply{pair->first, pair->second};
}

Result<CrashRecoveryReply> decode_crash_recovery_reply(const CrtpPacket& p) {
  auto pair = decode_pair_reply(p, SupervisorCommand::crash_recovery, "crash recovery reply");
  if (!pair) return unexpected(pair.error());
  return CrashRecoveryReply{pair->first, pair->second};
}

Result<SupervisorInfoReply> decode_supervisor_info_reply(const CrtpPacket& p) {
  constexpr std::string_view what = "supervisor info reply";
  if (auto st = wire::expect_address(p, Port::supervisor, kSupervisorInfoChannel, what); !st) {
    return unexpected(st.error());
  }
  if (p.size() == 0) return unexpected(std::string("supervisor info reply: empty"));
  PayloadReader r(p.payload());
  const std::uint8_t code = r.u8();
  if ((code & kSupervisorResponseBit) == 0) {
    return unexpected("supervisor info reply: code " + wire::hex_byte(code) +
                      " lacks the response bit 0x80");
  }
  const std::uint8_t q = code & 0x7F;
  if (q < 0x01 || q > 0x0C) {
    return unexpected("supervisor info reply: unknown query " + wire::hex_byte(q));
  }
  SupervisorInfoReply reply;
  reply.query = static_cast<SupervisorInfo>(q);
  if (reply.query == SupervisorInfo::state_bitfield) {
    if (auto st = wire::expect_size(p, 3, "supervisor info reply state_bitfield"); !st) {
      return unexpected(st.error());
    }
    reply.value = r.u16();
  } else {
    if (auto st = wire::expect_size(p, 2, what); !st) return unexpected(st.error());
    const std::uint8_t v = r.u8();
    if (v > 1) {
      return unexpected("supervisor info reply: flag value " + std::to_string(v) +
                        " is not 0 or 1");
    }
    reply.value = v;
  }
  return reply;
}

}  // namespace flockd::crtp
