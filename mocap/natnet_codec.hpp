#pragma once
// OptiTrack NatNet, the messages flockd reads and (for the mock mocap and tests) writes, as
// NaturalPoint's public packet description gives them (docs/mocap.md, "NatNet"). Every
// message: u16 message id, u16 payload bytes, the payload; little-endian.
//
// Read here, for NatNet 3.0 to 4.x (Motive 2.x to 3.x and later):
//   server info (1)   name[256], app version u8[4], NatNet version u8[4], then (3.0 on)
//                     high-resolution clock Hz u64, data port u16, multicast u8, group u8[4]
//   model def (5)     i32 datasets, each: i32 type, (4.1 on) i32 bytes; type 1 a rigid body:
//                     name (NUL-terminated), i32 id, i32 parent, f32 x, y, z offset, i32 n
//                     markers, n x 12 bytes positions, n x 4 active labels, (4.0 on) n names.
//                     Marker sets (0) and skeletons (2) are skipped; other types only from
//                     4.1 on (by their byte count), else the list ends there.
//   frame (7)         i32 frame number; marker sets, other markers, rigid bodies, skeletons,
//                     (4.1 on) assets, labeled markers, force plates, devices: each an i32
//                     count, (4.1 on) an i32 byte count, the items; a rigid body is i32 id,
//                     f32 x, y, z, qx, qy, qz, qw, f32 mean error, i16 params (bit 0:
//                     tracked); "other markers" f32 x, y, z (unlabelled points, deprecated
//                     since 3.0 but still sent by older servers); a labeled marker is i32 id
//                     (model id << 16 | marker id; model 0: no asset), f32 x, y, z, f32
//                     size, i16 params (bit 0 occluded, bit 4 unlabelled), f32 residual;
//                     then u32 timecode, u32 subframe, f64 timestamp, u64 mid-
//                     exposure, u64 data received, u64 transmit (clock ticks), (4.1 on) u32
//                     precision seconds, u32 fraction, i16 params (bit 1: models changed),
//                     i32 end of data.
// Decoding is total: any input gives a value or an error, never a crash.

#include <array>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "base/result.hpp"
#include "mocap/plain_codec.hpp"  // PlainDecodeError: the kinds malformed input is counted by

namespace flockd::mocap {

enum class NatNetMessage : std::uint16_t {
  connect = 0,
  server_info = 1,
  request = 2,
  response = 3,
  request_model_def = 4,
  model_def = 5,
  request_frame = 6,
  frame = 7,
  message_string = 8,
  disconnect = 9,
  keep_alive = 10,
  unrecognized_request = 100,
};
std::string_view to_string(NatNetMessage m);

inline constexpr std::uint16_t kNatNetCommandPort = 1510;
inline constexpr std::uint16_t kNatNetDataPort = 1511;

struct NatNetVersion {
  int major = 0, minor = 0;
  bool at_least(int ma, int mi) const { return major > ma || (major == ma && minor >= mi); }
};

struct NatNetServerInfo {
  std::string app_name;  // "Motive"
  std::array<std::uint8_t, 4> app_version{};
  std::array<std::uint8_t, 4> natnet_version{};
  std::uint64_t clock_hz = 0;  // 0: not given (before NatNet 3.0)
  std::uint16_t data_port = kNatNetDataPort;
  bool multicast = true;
  std::array<std::uint8_t, 4> multicast_group{239, 255, 42, 99};
  NatNetVersion version() const { return {natnet_version[0], natnet_version[1]}; }
};

struct NatNetRigidBodyDef {
  std::int32_t id = 0;
  std::string name;
};

struct NatNetRigidBody {
  std::int32_t id = 0;
  std::array<float, 3> position{};
  std::array<float, 4> quaternion{0, 0, 0, 1};  // x, y, z, w
  float mean_error = 0;
  bool tracked = false;
};

struct NatNetMarker {
  std::int32_t id = 0;  // model id << 16 | marker id
  std::array<float, 3> position{};
  float size = 0;
  std::uint16_t params = 0;
  float residual = 0;
  static constexpr std::uint16_t kOccluded = 0x01, kUnlabeled = 0x10;
  std::uint16_t model_id() const {
    return static_cast<std::uint16_t>(static_cast<std::uint32_t>(id) >> 16);
  }
  bool occluded() const { return (params & kOccluded) != 0; }
  bool unlabeled() const { return (params & kUnlabeled) != 0; }
};

struct NatNetFrame {
  std::int32_t frame_number = 0;
  std::vector<std::array<float, 3>> other_markers;  // the deprecated unlabelled list
  std::vector<NatNetRigidBody> bodies;
  std::vector<NatNetMarker> labeled_markers;
  double timestamp_s = 0;                                           // Motive's, since its start
  std::uint64_t mid_exposure = 0, data_received = 0, transmit = 0;  // clock ticks
  bool models_changed = false;
};

// One message: its id and payload, after the header (payload bytes as the header says;
// bytes after them are trailing).
struct NatNetPacket {
  std::uint16_t id = 0;
  std::span<const std::uint8_t> payload;
};
Result<NatNetPacket, PlainDecodeError> decode_natnet_packet(std::span<const std::uint8_t> d);
std::vector<std::uint8_t> encode_natnet_packet(NatNetMessage id,
                                               std::span<const std::uint8_t> payload = {});

Result<NatNetServerInfo, PlainDecodeError> decode_server_info(std::span<const std::uint8_t> p);
std::vector<std::uint8_t> encode_server_info(const NatNetServerInfo& info);

// The rigid bodies of a model definition, in order.
Result<std::vector<NatNetRigidBodyDef>, PlainDecodeError> decode_model_def(
    std::span<const std::uint8_t> p, NatNetVersion v);
std::vector<std::uint8_t> encode_model_def(const std::vector<NatNetRigidBodyDef>& bodies,
                                           NatNetVersion v);

// Versions before 3.0 are refused (bad_version).
Result<NatNetFrame, PlainDecodeError> decode_frame(std::span<const std::uint8_t> p,
                                                   NatNetVersion v);
// Other markers, rigid bodies and labeled markers (every other section empty).
std::vector<std::uint8_t> encode_frame(const NatNetFrame& f, NatNetVersion v);

}  // namespace flockd::mocap
