#pragma once
// External position / pose for the on-board estimator (port 6).
// Source: firmware src/modules/src/crtp_localization_service.c (struct CrtpExtPosition,
// CrtpExtPose, extPositionPackedItem, extPosePackedItem); cflib
// cflib/crazyflie/localization.py.
//
//   6:0 ext position        x, y, z f32 (m)                         12 bytes
//   6:1 type 8 ext pose     [8] x, y, z, qx, qy, qz, qw f32          29 bytes
//   6:2 packed positions    n x [id u8, x, y, z i16 mm], n = 1..4    7n bytes
//   6:1 type 9 packed poses [9] n x [id u8, x, y, z i16 mm, quat u32] 1 + 11n, n = 1..2
// Packed messages are for broadcast: each Crazyflie takes the item whose id equals the last
// byte of its radio address and passes the others to peer localization.

#include <cstdint>
#include <span>
#include <string_view>
#include <variant>
#include <vector>

#include "base/result.hpp"
#include "crtp/packet.hpp"
#include "crtp/quaternion.hpp"
#include "crtp/setpoint_codec.hpp"  // Vec3f

namespace flockd::crtp {

inline constexpr std::uint8_t kExtPositionChannel = 0;
inline constexpr std::uint8_t kLocalizationGenericChannel = 1;
inline constexpr std::uint8_t kExtPositionPackedChannel = 2;
inline constexpr std::size_t kMaxPackedPositions = 4;
inline constexpr std::size_t kMaxPackedPoses = 2;

enum class LocalizationType : std::uint8_t {
  range_stream_report = 0,
  range_stream_report_fp16 = 1,
  lps_short_lpp_packet = 2,
  emergency_stop = 3,           // deprecated, see supervisor_codec
  emergency_stop_watchdog = 4,  // deprecated, see supervisor_codec
  comm_gnss_nmea = 6,
  comm_gnss_proprietary = 7,
  ext_pose = 8,
  ext_pose_packed = 9,
  lh_angle_stream = 10,
  lh_persist_data = 11,
  lh_matched_angle_stream = 12,
};
std::string_view to_string(LocalizationType t);

struct ExtPosition {
  Vec3f position;  // m
  bool operator==(const ExtPosition&) const = default;
};

struct ExtPose {
  Vec3f position;       // m
  Quaternion attitude;  // sent as four floats, not normalised by the codec
  bool operator==(const ExtPose&) const = default;
};

struct PackedPosition {
  std::uint8_t id = 0;  // last byte of the target's radio address
  Vec3f position;       // m; mm resolution on the wire, +-32.767 m
  bool operator==(const PackedPosition&) const = default;
};

struct PackedPose {
  std::uint8_t id = 0;
  Vec3f position;       // m; mm resolution on the wire
  Quaternion attitude;  // compressed on the wire
  bool operator==(const PackedPose&) const = default;
};

// Last byte of a radio address: the id used in packed items.
inline std::uint8_t packed_id(std::uint64_t radio_address) {
  return static_cast<std::uint8_t>(radio_address & 0xFF);
}

// Encoders reject NaN/inf and, for packed items, positions outside +-32.767 m, zero
// quaternions and item counts of 0 or above the maximum.
Result<CrtpPacket> encode_ext_position(const ExtPosition& m);
Result<CrtpPacket> encode_ext_pose(const ExtPose& m);
Result<CrtpPacket> encode_packed_positions(std::span<const PackedPosition> items);
Result<CrtpPacket> encode_packed_poses(std::span<const PackedPose> items);

using LocalizationMessage =
    std::variant<ExtPosition, ExtPose, std::vector<PackedPosition>, std::vector<PackedPose>>;

// Decodes the four messages above (exact lengths; packed counts from the length). Other
// channel-1 types, including the deprecated emergency stops (use
// decode_supervisor_request), are errors.
Result<LocalizationMessage> decode_localization(const CrtpPacket& p);

}  // namespace flockd::crtp
