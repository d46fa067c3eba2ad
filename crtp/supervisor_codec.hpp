#pragma once
// Arming, crash recovery and emergency stop, in the form the drone's CRTP protocol version
// understands:
//   protocol >= 12: supervisor port 9 channel 1, [cmd] (arm: [0x01, arm]); replies [cmd|0x80,..]
//   protocol <  12: arm / recover on platform 13:0 [0x01, arm] / [0x02];
//                   emergency stop / watchdog on localization 6:1 [0x03] / [0x04]
// plus the supervisor state queries on 9:0.
// Sources: firmware src/modules/src/crtp_supervisor.c, docs/functional-areas/crtp/
// crtp_supervisor.md, crtp_localization_service.c, platformservice.c; cflib
// cflib/crazyflie/supervisor.py, localization.py.

#include <cstdint>
#include <string_view>

#include "base/result.hpp"
#include "crtp/localization_codec.hpp"  // kLocalizationGenericChannel
#include "crtp/packet.hpp"
#include "crtp/platform_codec.hpp"  // kPlatformCommandChannel

namespace flockd::crtp {

inline constexpr std::uint8_t kSupervisorInfoChannel = 0;
inline constexpr std::uint8_t kSupervisorCommandChannel = 1;
inline constexpr int kProtocolSupervisorPort = 12;  // first version with port 9
inline constexpr std::uint8_t kSupervisorResponseBit = 0x80;

enum class SupervisorCommand : std::uint8_t {
  arm = 0x01,  // also disarm
  crash_recovery = 0x02,
  emergency_stop = 0x03,           // latching until reboot; no reply
  emergency_stop_watchdog = 0x04,  // keep-alive, at least once per second once started
};
std::string_view to_string(SupervisorCommand c);

// 9:0 queries. 0x01..0x0B answer one byte 0/1; state_bitfield answers a u16 where bit n-1
// is query n (bit 0 can_be_armed ... bit 10 hl_control_disabled).
enum class SupervisorInfo : std::uint8_t {
  can_be_armed = 0x01,
  is_armed = 0x02,
  is_auto_armed = 0x03,
  can_fly = 0x04,
  is_flying = 0x05,
  is_tumbled = 0x06,
  is_locked = 0x07,
  is_crashed = 0x08,
  hl_control_active = 0x09,
  hl_traj_finished = 0x0A,
  hl_control_disabled = 0x0B,
  state_bitfield = 0x0C,
};
std::string_view to_string(SupervisorInfo i);

// Which flag of a state bitfield the query `which` (0x01..0x0B) reads.
bool supervisor_state_bit(std::uint16_t bitfield, SupervisorInfo which);

// Uplink, version-aware.
CrtpPacket encode_arm(bool arm, int protocol_version);
CrtpPacket encode_crash_recovery(int protocol_version);
CrtpPacket encode_emergency_stop(int protocol_version);
CrtpPacket encode_emergency_stop_watchdog(int protocol_version);
CrtpPacket encode_supervisor_info_request(SupervisorInfo which);  // protocol >= 12

struct SupervisorRequest {
  SupervisorCommand command = SupervisorCommand::emergency_stop;
  bool arm = false;     // only for SupervisorCommand::arm
  bool legacy = false;  // came on the pre-12 port (13:0 or 6:1)
  bool operator==(const SupervisorRequest&) const = default;
};
// Accepts any of the forms above (9:1, 13:0 commands 1/2, 6:1 types 3/4), exact lengths.
Result<SupervisorRequest> decode_supervisor_request(const CrtpPacket& p);
Result<SupervisorInfo> decode_supervisor_info_request(const CrtpPacket& p);

// Downlink replies. Arm: 9:1 [0x81, success, is_armed] or legacy 13:0 [0x01, success,
// is_armed]. Recovery: 9:1 [0x82, success, recovered] or legacy 13:0 [0x02, success,
// recovered].
struct ArmReply {
  bool success = false;
  bool is_armed = false;
  bool operator==(const ArmReply&) const = default;
};
struct CrashRecoveryReply {
  bool success = false;
  bool recovered = false;
  bool operator==(const CrashRecoveryReply&) const = default;
};
struct SupervisorInfoReply {
  SupervisorInfo query = SupervisorInfo::state_bitfield;
  std::uint16_t value = 0;  // 0/1 for single flags, the bitfield for state_bitfield
  bool operator==(const SupervisorInfoReply&) const = default;
};

CrtpPacket encode_arm_reply(const ArmReply& r, int protocol_version);
CrtpPacket encode_crash_recovery_reply(const CrashRecoveryReply& r, int protocol_version);
CrtpPacket encode_supervisor_info_reply(const SupervisorInfoReply& r);
Result<ArmReply> decode_arm_reply(const CrtpPacket& p);                       // either form
Result<CrashRecoveryReply> decode_crash_recovery_reply(const CrtpPacket& p);  // either form
Result<SupervisorInfoReply> decode_supervisor_info_reply(const CrtpPacket& p);

}  // namespace flockd::crtp
