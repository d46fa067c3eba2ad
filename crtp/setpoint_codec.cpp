#include "crtp/setpoint_codec.hpp"

#include <cmath>
#include <initializer_list>
#include <string>
#include <utility>

#include "crtp/wire.hpp"

namespace flockd::crtp {
namespace {

using wire::expect_finite;
using wire::PayloadReader;
using wire::PayloadWriter;

constexpr std::size_t kFourFloatsSize = 1 + 4 * 4;             // type + 4 x f32
constexpr std::size_t kFullStateSize = 1 + 9 * 2 + 4 + 3 * 2;  // 29
constexpr std::size_t kNotifyStopSize = 1 + 4;

Status finite_all(std::string_view what,
                  std::initializer_list<std::pair<std::string_view, float>> fields) {
  for (const auto& [name, v] : fields) {
    if (auto st = expect_finite(v, what, name); !st) return st;
  }
  return {};
}

// value * scale rounded to the nearest int16; error when outside the int16 range.
Result<std::int16_t> to_fixed(float value, double scale, std::string_view field) {
  if (!std::isfinite(value)) {
    return unexpected("full-state setpoint: " + std::string(field) + " is not finite");
  }
  const double scaled = std::round(static_cast<double>(value) * scale);
  if (scaled < -32768.0 || scaled > 32767.0) {
    return unexpected("full-state setpoint: " + std::string(field) + " = " + std::to_string(value) +
                      " out of the int16 range after scaling by " +
                      std::to_string(static_cast<int>(scale)));
  }
  return static_cast<std::int16_t>(scaled);
}

CrtpPacket four_floats(GenericSetpointType type, float a, float b, float c, float d) {
  PayloadWriter w;
  w.u8(static_cast<std::uint8_t>(type));
  w.f32(a);
  w.f32(b);
  w.f32(c);
  w.f32(d);
  return wire::fixed_packet(Port::setpoint_generic, kSetpointChannel, w);
}

}  // namespace

std::string_view to_string(GenericSetpointType t) {
  switch (t) {
    case GenericSetpointType::stop:
      return "stop";
    case GenericSetpointType::legacy_velocity_world:
      return "legacy_velocity_world";
    case GenericSetpointType::legacy_z_distance:
      return "legacy_z_distance";
    case GenericSetpointType::cppm_emu:
      return "cppm_emu";
    case GenericSetpointType::alt_hold:
      return "alt_hold";
    case GenericSetpointType::legacy_hover:
      return "legacy_hover";
    case GenericSetpointType::full_state:
      return "full_state";
    case GenericSetpointType::position:
      return "position";
    case GenericSetpointType::velocity_world:
      return "velocity_world";
    case GenericSetpointType::z_distance:
      return "z_distance";
    case GenericSetpointType::hover:
      return "hover";
    case GenericSetpointType::manual:
      return "manual";
  }
  return "unknown";
}

std::string_view to_string(MetaCommandType t) {
  switch (t) {
    case MetaCommandType::notify_setpoints_stop:
      return "notify_setpoints_stop";
  }
  return "unknown";
}

CrtpPacket encode_stop_setpoint() {
  PayloadWriter w;
  w.u8(static_cast<std::uint8_t>(GenericSetpointType::stop));
  return wire::fixed_packet(Port::setpoint_generic, kSetpointChannel, w);
}

Result<CrtpPacket> encode_position_setpoint(const PositionSetpoint& sp) {
  if (auto st = finite_all(
          "position setpoint",
          {{"x", sp.position.x}, {"y", sp.position.y}, {"z", sp.position.z}, {"yaw", sp.yaw_deg}});
      !st) {
    return unexpected(st.error());
  }
  return four_floats(GenericSetpointType::position, sp.position.x, sp.position.y, sp.position.z,
                     sp.yaw_deg);
}

Result<CrtpPacket> encode_velocity_world_setpoint(const VelocityWorldSetpoint& sp,
                                                  int protocol_version) {
  if (auto st = finite_all("velocity-world setpoint", {{"vx", sp.velocity.x},
                                                       {"vy", sp.velocity.y},
                                                       {"vz", sp.velocity.z},
                                                       {"yaw rate", sp.yaw_rate_deg_s}});
      !st) {
    return unexpected(st.error());
  }
  if (protocol_version >= kProtocolSetpointsV2) {
    return four_floats(GenericSetpointType::velocity_world, sp.velocity.x, sp.velocity.y,
                       sp.velocity.z, sp.yaw_rate_deg_s);
  }
  return four_floats(GenericSetpointType::legacy_velocity_world, sp.velocity.x, sp.velocity.y,
                     sp.velocity.z, -sp.yaw_rate_deg_s);
}

Result<CrtpPacket> encode_hover_setpoint(const HoverSetpoint& sp, int protocol_version) {
  if (auto st = finite_all("hover setpoint", {{"vx", sp.vx},
                                              {"vy", sp.vy},
                                              {"yaw rate", sp.yaw_rate_deg_s},
                                              {"z distance", sp.z_distance}});
      !st) {
    return unexpected(st.error());
  }
  if (protocol_version >= kProtocolSetpointsV2) {
    return four_floats(GenericSetpointType::hover, sp.vx, sp.vy, sp.yaw_rate_deg_s, sp.z_distance);
  }
  return four_floats(GenericSetpointType::legacy_hover, sp.vx, sp.vy, -sp.yaw_rate_deg_s,
                     sp.z_distance);
}

Result<CrtpPacket> encode_full_state_setpoint(const FullStateSetpoint& sp) {
  const Quaternion& q = sp.attitude;
  if (auto st =
          finite_all("full-state setpoint", {{"qx", q.x}, {"qy", q.y}, {"qz", q.z}, {"qw", q.w}});
      !st) {
    return unexpected(st.error());
  }
  if (q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w < 1e-6f) {
    return unexpected(std::string("full-state setpoint: attitude quaternion is zero"));
  }
  struct Field {
    float value;
    double scale;
    std::string_view name;
  };
  // Order of the firmware's fullStatePacket_s: position, velocity, acceleration (then the
  // quaternion, then the rates).
  const Field fields[] = {
      {sp.position.x, 1000.0, "x"},      {sp.position.y, 1000.0, "y"},
      {sp.position.z, 1000.0, "z"},      {sp.velocity.x, 1000.0, "vx"},
      {sp.velocity.y, 1000.0, "vy"},     {sp.velocity.z, 1000.0, "vz"},
      {sp.acceleration.x, 1000.0, "ax"}, {sp.acceleration.y, 1000.0, "ay"},
      {sp.acceleration.z, 1000.0, "az"},
  };
  const Field rates[] = {
      {sp.angular_rate.x, 1000.0, "roll rate"},
      {sp.angular_rate.y, 1000.0, "pitch rate"},
      {sp.angular_rate.z, 1000.0, "yaw rate"},
  };
  PayloadWriter w;
  w.u8(static_cast<std::uint8_t>(GenericSetpointType::full_state));
  for (const Field& f : fields) {
    auto v = to_fixed(f.value, f.scale, f.name);
    if (!v) return unexpected(v.error());
    w.i16(*v);
  }
  w.u32(quat_compress(q));
  for (const Field& f : rates) {
    auto v = to_fixed(f.value, f.scale, f.name);
    if (!v) return unexpected(v.error());
    w.i16(*v);
  }
  return wire::fixed_packet(Port::setpoint_generic, kSetpointChannel, w);
}

Result<CrtpPacket> encode_setpoint(const GenericSetpoint& sp, int protocol_version) {
  struct Visitor {
    int version;
    Result<CrtpPacket> operator()(const StopSetpoint&) const { return encode_stop_setpoint(); }
    Result<CrtpPacket> operator()(const PositionSetpoint& s) const {
      return encode_position_setpoint(s);
    }
    Result<CrtpPacket> operator()(const VelocityWorldSetpoint& s) const {
      return encode_velocity_world_setpoint(s, version);
    }
    Result<CrtpPacket> operator()(const HoverSetpoint& s) const {
      return encode_hover_setpoint(s, version);
    }
    Result<CrtpPacket> operator()(const FullStateSetpoint& s) const {
      return encode_full_state_setpoint(s);
    }
  };
  return std::visit(Visitor{protocol_version}, sp);
}

CrtpPacket encode_notify_setpoints_stop(std::uint32_t remain_valid_ms) {
  PayloadWriter w;
  w.u8(static_cast<std::uint8_t>(MetaCommandType::notify_setpoints_stop));
  w.u32(remain_valid_ms);
  return wire::fixed_packet(Port::setpoint_generic, kMetaCommandChannel, w);
}

Result<GenericSetpoint> decode_generic_setpoint(const CrtpPacket& p) {
  constexpr std::string_view what = "generic setpoint";
  if (auto st = wire::expect_address(p, Port::setpoint_generic, kSetpointChannel, what); !st) {
    return unexpected(st.error());
  }
  if (p.size() == 0) return unexpected(std::string("generic setpoint: empty, no type byte"));
  PayloadReader r(p.payload());
  const auto type = static_cast<GenericSetpointType>(r.u8());
  auto sized = [&p](GenericSetpointType t, std::size_t n) -> Status {
    return wire::expect_size(p, n, "generic setpoint", to_string(t));
  };
  switch (type) {
    case GenericSetpointType::stop: {
      if (auto st = sized(type, 1); !st) return unexpected(st.error());
      return GenericSetpoint(StopSetpoint{});
    }
    case GenericSetpointType::position: {
      if (auto st = sized(type, kFourFloatsSize); !st) return unexpected(st.error());
      PositionSetpoint sp;
      sp.position.x = r.f32();
      sp.position.y = r.f32();
      sp.position.z = r.f32();
      sp.yaw_deg = r.f32();
      return GenericSetpoint(sp);
    }
    case GenericSetpointType::velocity_world:
    case GenericSetpointType::legacy_velocity_world: {
      if (auto st = sized(type, kFourFloatsSize); !st) return unexpected(st.error());
      VelocityWorldSetpoint sp;
      sp.velocity.x = r.f32();
      sp.velocity.y = r.f32();
      sp.velocity.z = r.f32();
      const float rate = r.f32();
      sp.yaw_rate_deg_s = type == GenericSetpointType::legacy_velocity_world ? -rate : rate;
      return GenericSetpoint(sp);
    }
    case GenericSetpointType::hover:
    case GenericSetpointType::legacy_hover: {
      if (auto st = sized(type, kFourFloatsSize); !st) return unexpected(st.error());
      HoverSetpoint sp;
      sp.vx = r.f32();
      sp.vy = r.f32();
      const float rate = r.f32();
      sp.yaw_rate_deg_s = type == GenericSetpointType::legacy_hover ? -rate : rate;
      sp.z_distance = r.f32();
      return GenericSetpoint(sp);
    }
    case GenericSetpointType::full_state: {
      if (auto st = sized(type, kFullStateSize); !st) return unexpected(st.error());
      FullStateSetpoint sp;
      auto milli = [&r] { return static_cast<float>(r.i16()) / 1000.0f; };
      sp.position = {milli(), milli(), milli()};
      sp.velocity = {milli(), milli(), milli()};
      sp.acceleration = {milli(), milli(), milli()};
      sp.attitude = quat_decompress(r.u32());
      sp.angular_rate = {milli(), milli(), milli()};
      return GenericSetpoint(sp);
    }
    case GenericSetpointType::legacy_z_distance:
    case GenericSetpointType::cppm_emu:
    case GenericSetpointType::alt_hold:
    case GenericSetpointType::z_distance:
    case GenericSetpointType::manual:
      return unexpected("generic setpoint: type " + std::string(to_string(type)) +
                        " not supported by this codec");
  }
  return unexpected("generic setpoint: unknown type " +
                    wire::hex_byte(static_cast<std::uint8_t>(type)));
}

Result<NotifySetpointsStop> decode_meta_command(const CrtpPacket& p) {
  constexpr std::string_view what = "meta command";
  if (auto st = wire::expect_address(p, Port::setpoint_generic, kMetaCommandChannel, what); !st) {
    return unexpected(st.error());
  }
  if (p.size() == 0) return unexpected(std::string("meta command: empty, no type byte"));
  PayloadReader r(p.payload());
  const std::uint8_t type = r.u8();
  if (type != static_cast<std::uint8_t>(MetaCommandType::notify_setpoints_stop)) {
    return unexpected("meta command: unknown type " + wire::hex_byte(type));
  }
  if (auto st = wire::expect_size(p, kNotifyStopSize, "meta command notify_setpoints_stop"); !st) {
    return unexpected(st.error());
  }
  return NotifySetpointsStop{r.u32()};
}

}  // namespace flockd::crtp
