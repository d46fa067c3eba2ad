#pragma once
// Generic setpoints (port 7 channel 0) and commander meta commands (port 7 channel 1).
// Source: firmware src/modules/src/crtp_commander_generic.c, crtp_commander.c.
//
// Packet = [type u8][fields], little-endian, packed. The firmware ASSERTs the exact length
// of most types (a wrong length halts the Crazyflie), so every encoder emits exactly:
//   stop 1, position 17, velocity-world 17, hover 17, full-state 29, notify-stop 5 bytes
// of payload (plus the header byte on the air).

#include <cstdint>
#include <string_view>
#include <variant>

#include "base/result.hpp"
#include "crtp/packet.hpp"
#include "crtp/quaternion.hpp"

namespace flockd::crtp {

inline constexpr std::uint8_t kSetpointChannel = 0;
inline constexpr std::uint8_t kMetaCommandChannel = 1;
// First CRTP protocol version with types 8/9/10 (yaw rate used as sent). Older firmware
// zeroes (= stops) on unknown types, so never send 8/10 to it.
inline constexpr int kProtocolSetpointsV2 = 9;

enum class GenericSetpointType : std::uint8_t {
  stop = 0,
  legacy_velocity_world = 1,  // yaw rate negated by the firmware
  legacy_z_distance = 2,
  cppm_emu = 3,
  alt_hold = 4,
  legacy_hover = 5,  // yaw rate negated by the firmware
  full_state = 6,
  position = 7,
  velocity_world = 8,
  z_distance = 9,
  hover = 10,
  manual = 11,
};
std::string_view to_string(GenericSetpointType t);

enum class MetaCommandType : std::uint8_t { notify_setpoints_stop = 0 };
std::string_view to_string(MetaCommandType t);

struct Vec3f {
  float x = 0.0f;
  float y = 0.0f;
  float z = 0.0f;
  bool operator==(const Vec3f&) const = default;
};

struct StopSetpoint {
  bool operator==(const StopSetpoint&) const = default;
};

struct PositionSetpoint {
  Vec3f position;        // m, world frame
  float yaw_deg = 0.0f;  // degrees, absolute
  bool operator==(const PositionSetpoint&) const = default;
};

struct VelocityWorldSetpoint {
  Vec3f velocity;               // m/s, world frame
  float yaw_rate_deg_s = 0.0f;  // deg/s as the Crazyflie applies it
  bool operator==(const VelocityWorldSetpoint&) const = default;
};

struct HoverSetpoint {
  float vx = 0.0f;              // m/s, body frame
  float vy = 0.0f;              // m/s, body frame
  float yaw_rate_deg_s = 0.0f;  // deg/s as the Crazyflie applies it
  float z_distance = 0.0f;      // m, absolute height
  bool operator==(const HoverSetpoint&) const = default;
};

// SI units here; on the wire mm, mm/s, mm/s^2 and mrad/s as int16 (range +-32.767).
struct FullStateSetpoint {
  Vec3f position;       // m
  Vec3f velocity;       // m/s
  Vec3f acceleration;   // m/s^2
  Quaternion attitude;  // unit quaternion, compressed on the wire
  Vec3f angular_rate;   // rad/s (roll, pitch, yaw rates)
  bool operator==(const FullStateSetpoint&) const = default;
};

using GenericSetpoint = std::variant<StopSetpoint, PositionSetpoint, VelocityWorldSetpoint,
                                     HoverSetpoint, FullStateSetpoint>;

struct NotifySetpointsStop {
  std::uint32_t remain_valid_ms = 0;  // ignored by current firmware, kept for the layout
  bool operator==(const NotifySetpointsStop&) const = default;
};

// Encoders. Those taking floats reject NaN/inf; full-state also rejects values outside the
// int16 range and a zero quaternion. Errors name the field.
CrtpPacket encode_stop_setpoint();
Result<CrtpPacket> encode_position_setpoint(const PositionSetpoint& sp);
// protocol_version >= 9: type 8; older: legacy type 1 with the yaw rate negated, so the
// Crazyflie applies sp.yaw_rate_deg_s either way.
Result<CrtpPacket> encode_velocity_world_setpoint(const VelocityWorldSetpoint& sp,
                                                  int protocol_version);
// protocol_version >= 9: type 10; older: legacy type 5 with the yaw rate negated.
Result<CrtpPacket> encode_hover_setpoint(const HoverSetpoint& sp, int protocol_version);
Result<CrtpPacket> encode_full_state_setpoint(const FullStateSetpoint& sp);
Result<CrtpPacket> encode_setpoint(const GenericSetpoint& sp, int protocol_version);
CrtpPacket encode_notify_setpoints_stop(std::uint32_t remain_valid_ms = 0);

// Decoders (the mock Crazyflie's side). Accept types 0, 1, 5, 6, 7, 8, 10 with their exact
// length; legacy 1/5 yield the yaw rate the Crazyflie applies (the negated wire value).
Result<GenericSetpoint> decode_generic_setpoint(const CrtpPacket& p);
Result<NotifySetpointsStop> decode_meta_command(const CrtpPacket& p);

}  // namespace flockd::crtp
