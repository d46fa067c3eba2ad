#pragma once
// High-level commander (port 8 channel 0). Packet = [command u8][packed struct].
// Source: firmware src/modules/src/crtp_commander_high_level.c (structs data_takeoff_2,
// data_land_2, data_stop, data_go_to_2, data_start_trajectory_2, data_define_trajectory);
// cflib cflib/crazyflie/high_level_commander.py.
//
// Payload sizes: takeoff_2/land_2 15, stop 2, go_to_2 24, start_trajectory_2 10,
// start_trajectory (the legacy form, 5) 9, define_trajectory 9. Yaw is in radians. Every command is
// answered with a 4-byte reply.

#include <cstdint>
#include <string_view>
#include <variant>

#include "base/result.hpp"
#include "crtp/packet.hpp"

namespace flockd::crtp {

inline constexpr std::uint8_t kHighLevelChannel = 0;
inline constexpr std::uint8_t kAllGroups = 0;  // group mask 0 addresses every Crazyflie
inline constexpr std::uint8_t kTrajectoryLocationMem = 1;
// First protocol versions that understand go_to_2 and start_trajectory_2.
inline constexpr int kProtocolGoTo2 = 8;
inline constexpr int kProtocolStartTrajectory2 = 10;

enum class HlCommandId : std::uint8_t {
  set_group_mask = 0,  // deprecated
  takeoff = 1,         // deprecated
  land = 2,            // deprecated
  stop = 3,
  go_to = 4,             // deprecated
  start_trajectory = 5,  // deprecated
  define_trajectory = 6,
  takeoff_2 = 7,
  land_2 = 8,
  takeoff_with_velocity = 9,
  land_with_velocity = 10,
  spiral = 11,
  go_to_2 = 12,
  start_trajectory_2 = 13,
};
std::string_view to_string(HlCommandId c);

enum class TrajectoryType : std::uint8_t { poly4d = 0, poly4d_compressed = 1 };
std::string_view to_string(TrajectoryType t);

struct HlTakeoff {
  std::uint8_t group_mask = kAllGroups;
  float height_m = 0.0f;  // absolute
  float yaw_rad = 0.0f;
  bool use_current_yaw = false;  // if set, yaw_rad is ignored
  float duration_s = 0.0f;
  bool operator==(const HlTakeoff&) const = default;
};

struct HlLand {
  std::uint8_t group_mask = kAllGroups;
  float height_m = 0.0f;  // absolute
  float yaw_rad = 0.0f;
  bool use_current_yaw = false;
  float duration_s = 0.0f;
  bool operator==(const HlLand&) const = default;
};

struct HlStop {
  std::uint8_t group_mask = kAllGroups;
  bool operator==(const HlStop&) const = default;
};

struct HlGoTo {
  std::uint8_t group_mask = kAllGroups;
  bool relative = false;  // position and yaw relative to the current setpoint
  bool linear = false;    // straight line instead of the smooth polynomial
  float x = 0.0f;         // m
  float y = 0.0f;
  float z = 0.0f;
  float yaw_rad = 0.0f;
  float duration_s = 0.0f;
  bool operator==(const HlGoTo&) const = default;
};

struct HlStartTrajectory {
  std::uint8_t group_mask = kAllGroups;
  bool relative_position = false;
  bool relative_yaw = false;
  bool reversed = false;
  std::uint8_t trajectory_id = 0;
  float timescale = 1.0f;  // >1 slower, <1 faster
  // The deprecated command 5 (data_start_trajectory: no relative yaw), which firmware
  // before protocol 10 needs; today's still handles it.
  bool legacy_form = false;
  bool operator==(const HlStartTrajectory&) const = default;
};

struct HlDefineTrajectory {
  std::uint8_t trajectory_id = 0;
  TrajectoryType type = TrajectoryType::poly4d;
  std::uint32_t offset = 0;  // byte offset in trajectory memory
  std::uint8_t n_pieces = 0;
  bool operator==(const HlDefineTrajectory&) const = default;
};

using HlCommand =
    std::variant<HlTakeoff, HlLand, HlStop, HlGoTo, HlStartTrajectory, HlDefineTrajectory>;

// The firmware answers every command on 8:0 with the first three request payload bytes,
// byte 3 replaced by the result (0 ok, else an errno: EBUSY when the supervisor blocks the
// high-level commander, ENOEXEC for an unknown command). byte1/byte2 are echoes.
struct HlReply {
  std::uint8_t command = 0;  // raw: unknown commands are echoed too
  std::uint8_t byte1 = 0;    // usually the group mask
  std::uint8_t byte2 = 0;
  std::uint8_t result = 0;
  bool operator==(const HlReply&) const = default;
};

// Encoders reject NaN/inf, and durations / timescale that are not > 0.
Result<CrtpPacket> encode_hl_takeoff(const HlTakeoff& c);
Result<CrtpPacket> encode_hl_land(const HlLand& c);
CrtpPacket encode_hl_stop(const HlStop& c);
Result<CrtpPacket> encode_hl_go_to(const HlGoTo& c);
Result<CrtpPacket> encode_hl_start_trajectory(const HlStartTrajectory& c);
CrtpPacket encode_hl_define_trajectory(const HlDefineTrajectory& c);
Result<CrtpPacket> encode_hl_command(const HlCommand& c);
CrtpPacket encode_hl_reply(const HlReply& r);

// Decoders: exact length per command; other commands (deprecated or unsupported) are errors.
Result<HlCommand> decode_hl_command(const CrtpPacket& p);
Result<HlReply> decode_hl_reply(const CrtpPacket& p);

}  // namespace flockd::crtp
