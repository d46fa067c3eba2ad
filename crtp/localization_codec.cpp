#include "crtp/localization_codec.hpp"

#include <cmath>
#include <string>
#include <utility>

#include "crtp/wire.hpp"

namespace flockd::crtp {
namespace {

using wire::expect_finite;
using wire::PayloadReader;
using wire::PayloadWriter;

constexpr std::size_t kExtPositionSize = 3 * 4;
constexpr std::size_t kExtPoseSize = 1 + 7 * 4;
constexpr std::size_t kPackedPositionItem = 1 + 3 * 2;  // 7
constexpr std::size_t kPackedPoseItem = 1 + 3 * 2 + 4;  // 11

Status check_vec(const Vec3f& v, std::string_view what) {
  if (auto st = expect_finite(v.x, what, "x"); !st) return st;
  if (auto st = expect_finite(v.y, what, "y"); !st) return st;
  return expect_finite(v.z, what, "z");
}

Status check_quat(const Quaternion& q, std::string_view what) {
  if (auto st = expect_finite(q.x, what, "qx"); !st) return st;
  if (auto st = expect_finite(q.y, what, "qy"); !st) return st;
  if (auto st = expect_finite(q.z, what, "qz"); !st) return st;
  return expect_finite(q.w, what, "qw");
}

Result<std::int16_t> to_mm(float m, std::string_view what, std::string_view field) {
  const double mm = std::round(static_cast<double>(m) * 1000.0);
  if (mm < -32768.0 || mm > 32767.0) {
    return unexpected(std::string(what) + ": " + std::string(field) + " = " + std::to_string(m) +
                      " m out of range +-32.767 m");
  }
  return static_cast<std::int16_t>(mm);
}

Status write_mm(PayloadWriter& w, const Vec3f& v, std::string_view what) {
  for (auto [value, name] : {std::pair{v.x, "x"}, std::pair{v.y, "y"}, std::pair{v.z, "z"}}) {
    auto mm = to_mm(value, what, name);
    if (!mm) return unexpected(mm.error());
    w.i16(*mm);
  }
  return {};
}

Vec3f read_mm(PayloadReader& r) {
  Vec3f v;
  v.x = static_cast<float>(r.i16()) / 1000.0f;
  v.y = static_cast<float>(r.i16()) / 1000.0f;
  v.z = static_cast<float>(r.i16()) / 1000.0f;
  return v;
}

}  // namespace

std::string_view to_string(LocalizationType t) {
  switch (t) {
    case LocalizationType::range_stream_report:
      return "range_stream_report";
    case LocalizationType::range_stream_report_fp16:
      return "range_stream_report_fp16";
    case LocalizationType::lps_short_lpp_packet:
      return "lps_short_lpp_packet";
    case LocalizationType::emergency_stop:
      return "emergency_stop";
    case LocalizationType::emergency_stop_watchdog:
      return "emergency_stop_watchdog";
    case LocalizationType::comm_gnss_nmea:
      return "comm_gnss_nmea";
    case LocalizationType::comm_gnss_proprietary:
      return "comm_gnss_proprietary";
    case LocalizationType::ext_pose:
      return "ext_pose";
    case LocalizationType::ext_pose_packed:
      return "ext_pose_packed";
    case LocalizationType::lh_angle_stream:
      return "lh_angle_stream";
    case LocalizationType::lh_persist_data:
      return "lh_persist_data";
    case LocalizationType::lh_matched_angle_stream:
      return "lh_matched_angle_stream";
  }
  return "unknown";
}

Result<CrtpPacket> encode_ext_position(const ExtPosition& m) {
  if (auto st = check_vec(m.position, "ext position"); !st) return unexpected(st.error());
  PayloadWriter w;
  w.f32(m.position.x);
  w.f32(m.position.y);
  w.f32(m.position.z);
  return wire::fixed_packet(Port::localization, kExtPositionChannel, w);
}

Result<CrtpPacket> encode_ext_pose(const ExtPose& m) {
  constexpr std::string_view what = "ext pose";
  if (auto st = check_vec(m.position, what); !st) return unexpected(st.error());
  if (auto st = check_quat(m.attitude, what); !st) return unexpected(st.error());
  PayloadWriter w;
  w.u8(static_cast<std::uint8_t>(LocalizationType::ext_pose));
  w.f32(m.position.x);
  w.f32(m.position.y);
  w.f32(m.position.z);
  w.f32(m.attitude.x);
  w.f32(m.attitude.y);
  w.f32(m.attitude.z);
  w.f32(m.attitude.w);
  return wire::fixed_packet(Port::localization, kLocalizationGenericChannel, w);
}

Result<CrtpPacket> encode_packed_positions(std::span<const PackedPosition> items) {
  constexpr std::string_view what = "packed positions";
  if (items.empty() || items.size() > kMaxPackedPositions) {
    return unexpected("packed positions: " + std::to_string(items.size()) +
                      " items, expected 1..4");
  }
  PayloadWriter w;
  for (const PackedPosition& item : items) {
    if (auto st = check_vec(item.position, what); !st) return unexpected(st.error());
    w.u8(item.id);
    if (auto st = write_mm(w, item.position, what); !st) return unexpected(st.error());
  }
  return wire::fixed_packet(Port::localization, kExtPositionPackedChannel, w);
}

Result<CrtpPacket> encode_packed_poses(std::span<const PackedPose> items) {
  constexpr std::string_view what = "packed poses";
  if (items.empty() || items.size() > kMaxPackedPoses) {
    return unexpected("packed poses: " + std::to_string(items.size()) + " items, expected 1..2");
  }
  PayloadWriter w;
  w.u8(static_cast<std::uint8_t>(LocalizationType::ext_pose_packed));
  for (const PackedPose& item : items) {
    if (auto st = check_vec(item.position, what); !st) return unexpected(st.error());
    if (auto st = check_quat(item.attitude, what); !st) return unexpected(st.error());
    const Quaternion& q = item.attitude;
    if (q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w < 1e-6f) {
      return unexpected(std::string("packed poses: attitude quaternion is zero"));
    }
    w.u8(item.id);
    if (auto st = write_mm(w, item.position, what); !st) return unexpected(st.error());
    w.u32(quat_compress(q));
  }
  return wire::fixed_packet(Port::localization, kLocalizationGenericChannel, w);
}

Result<LocalizationMessage> decode_localization(const CrtpPacket& p) {
  if (p.port() != Port::localization) {
    return unexpected("localization: expected port 6, got port " + std::to_string(p.port_number()));
  }
  PayloadReader r(p.payload());
  switch (p.channel()) {
    case kExtPositionChannel: {
      if (auto st = wire::expect_size(p, kExtPositionSize, "ext position"); !st) {
        return unexpected(st.error());
      }
      ExtPosition m;
      m.position.x = r.f32();
      m.position.y = r.f32();
      m.position.z = r.f32();
      return LocalizationMessage(m);
    }
    case kExtPositionPackedChannel: {
      if (p.size() == 0 || p.size() % kPackedPositionItem != 0 ||
          p.size() / kPackedPositionItem > kMaxPackedPositions) {
        return unexpected("packed positions: " + std::to_string(p.size()) +
                          " payload bytes, expected 7, 14, 21 or 28");
      }
      std::vector<PackedPosition> items(p.size() / kPackedPositionItem);
      for (PackedPosition& item : items) {
        item.id = r.u8();
        item.position = read_mm(r);
      }
      return LocalizationMessage(std::move(items));
    }
    case kLocalizationGenericChannel: {
      if (p.size() == 0) return unexpected(std::string("localization generic: empty, no type"));
      const auto type = static_cast<LocalizationType>(r.u8());
      if (type == LocalizationType::ext_pose) {
        if (auto st = wire::expect_size(p, kExtPoseSize, "ext pose"); !st) {
          return unexpected(st.error());
        }
        ExtPose m;
        m.position.x = r.f32();
        m.position.y = r.f32();
        m.position.z = r.f32();
        m.attitude.x = r.f32();
        m.attitude.y = r.f32();
        m.attitude.z = r.f32();
        m.attitude.w = r.f32();
        return LocalizationMessage(m);
      }
      if (type == LocalizationType::ext_pose_packed) {
        const std::size_t body = p.size() - 1;
        if (body == 0 || body % kPackedPoseItem != 0 || body / kPackedPoseItem > kMaxPackedPoses) {
          return unexpected("packed poses: " + std::to_string(p.size()) +
                            " payload bytes, expected 12 or 23");
        }
        std::vector<PackedPose> items(body / kPackedPoseItem);
        for (PackedPose& item : items) {
          item.id = r.u8();
          item.position = read_mm(r);
          item.attitude = quat_decompress(r.u32());
        }
        return LocalizationMessage(std::move(items));
      }
      return unexpected("localization generic: type " +
                        wire::hex_byte(static_cast<std::uint8_t>(type)) + " (" +
                        std::string(to_string(type)) + ") not decoded by this codec");
    }
    default:
      return unexpected("localization: unknown channel " + std::to_string(p.channel()));
  }
}

}  // namespace flockd::crtp
