#include "crtp/high_level_codec.hpp"

#include <initializer_list>
#include <string>
#include <utility>

#include "crtp/wire.hpp"

namespace flockd::crtp {
namespace {

using wire::expect_finite;
using wire::PayloadReader;
using wire::PayloadWriter;

constexpr std::size_t kTakeoffLandSize = 1 + 1 + 4 + 4 + 1 + 4;  // 15
constexpr std::size_t kStopSize = 1 + 1;
constexpr std::size_t kGoToSize = 1 + 1 + 1 + 1 + 5 * 4;                   // 24
constexpr std::size_t kStartTrajectorySize = 1 + 1 + 1 + 1 + 1 + 1 + 4;    // 10
constexpr std::size_t kStartTrajectoryLegacySize = 1 + 1 + 1 + 1 + 1 + 4;  // 9
constexpr std::size_t kDefineTrajectorySize = 1 + 1 + 1 + 1 + 4 + 1;       // 9
constexpr std::size_t kReplySize = 4;

Status check_floats(std::string_view what,
                    std::initializer_list<std::pair<std::string_view, float>> fields) {
  for (const auto& [name, v] : fields) {
    if (auto st = expect_finite(v, what, name); !st) return st;
  }
  return {};
}

Status check_positive(std::string_view what, std::string_view field, float v) {
  if (v > 0.0f) return {};
  return unexpected(std::string(what) + ": " + std::string(field) + " must be > 0, got " +
                    std::to_string(v));
}

// takeoff_2 and land_2 share data_takeoff_2's layout.
Result<CrtpPacket> encode_vertical(HlCommandId id, std::string_view what, std::uint8_t mask,
                                   float height, float yaw, bool use_current_yaw, float duration) {
  if (auto st = check_floats(what, {{"height", height}, {"yaw", yaw}, {"duration", duration}});
      !st) {
    return unexpected(st.error());
  }
  if (auto st = check_positive(what, "duration", duration); !st) return unexpected(st.error());
  PayloadWriter w;
  w.u8(static_cast<std::uint8_t>(id));
  w.u8(mask);
  w.f32(height);
  w.f32(yaw);
  w.boolean(use_current_yaw);
  w.f32(duration);
  return wire::fixed_packet(Port::setpoint_hl, kHighLevelChannel, w);
}

}  // namespace

std::string_view to_string(HlCommandId c) {
  switch (c) {
    case HlCommandId::set_group_mask:
      return "set_group_mask";
    case HlCommandId::takeoff:
      return "takeoff";
    case HlCommandId::land:
      return "land";
    case HlCommandId::stop:
      return "stop";
    case HlCommandId::go_to:
      return "go_to";
    case HlCommandId::start_trajectory:
      return "start_trajectory";
    case HlCommandId::define_trajectory:
      return "define_trajectory";
    case HlCommandId::takeoff_2:
      return "takeoff_2";
    case HlCommandId::land_2:
      return "land_2";
    case HlCommandId::takeoff_with_velocity:
      return "takeoff_with_velocity";
    case HlCommandId::land_with_velocity:
      return "land_with_velocity";
    case HlCommandId::spiral:
      return "spiral";
    case HlCommandId::go_to_2:
      return "go_to_2";
    case HlCommandId::start_trajectory_2:
      return "start_trajectory_2";
  }
  return "unknown";
}

std::string_view to_string(TrajectoryType t) {
  switch (t) {
    case TrajectoryType::poly4d:
      return "poly4d";
    case TrajectoryType::poly4d_compressed:
      return "poly4d_compressed";
  }
  return "unknown";
}

Result<CrtpPacket> encode_hl_takeoff(const HlTakeoff& c) {
  return encode_vertical(HlCommandId::takeoff_2, "hl takeoff", c.group_mask, c.height_m, c.yaw_rad,
                         c.use_current_yaw, c.duration_s);
}

Result<CrtpPacket> encode_hl_land(const HlLand& c) {
  return encode_vertical(HlCommandId::land_2, "hl land", c.group_mask, c.height_m, c.yaw_rad,
                         c.use_current_yaw, c.duration_s);
}

CrtpPacket encode_hl_stop(const HlStop& c) {
  PayloadWriter w;
  w.u8(static_cast<std::uint8_t>(HlCommandId::stop));
  w.u8(c.group_mask);
  return wire::fixed_packet(Port::setpoint_hl, kHighLevelChannel, w);
}

Result<CrtpPacket> encode_hl_go_to(const HlGoTo& c) {
  constexpr std::string_view what = "hl go_to";
  if (auto st = check_floats(
          what,
          {{"x", c.x}, {"y", c.y}, {"z", c.z}, {"yaw", c.yaw_rad}, {"duration", c.duration_s}});
      !st) {
    return unexpected(st.error());
  }
  if (auto st = check_positive(what, "duration", c.duration_s); !st) {
    return unexpected(st.error());
  }
  PayloadWriter w;
  w.u8(static_cast<std::uint8_t>(HlCommandId::go_to_2));
  w.u8(c.group_mask);
  w.boolean(c.relative);
  w.boolean(c.linear);
  w.f32(c.x);
  w.f32(c.y);
  w.f32(c.z);
  w.f32(c.yaw_rad);
  w.f32(c.duration_s);
  return wire::fixed_packet(Port::setpoint_hl, kHighLevelChannel, w);
}

Result<CrtpPacket> encode_hl_start_trajectory(const HlStartTrajectory& c) {
  constexpr std::string_view what = "hl start_trajectory";
  if (auto st = expect_finite(c.timescale, what, "timescale"); !st) {
    return unexpected(st.error());
  }
  if (auto st = check_positive(what, "timescale", c.timescale); !st) {
    return unexpected(st.error());
  }
  PayloadWriter w;
  if (c.legacy_form) {
    if (c.relative_yaw) {
      return unexpected(std::string(what) + ": the legacy form has no relative yaw");
    }
    w.u8(static_cast<std::uint8_t>(HlCommandId::start_trajectory));
    w.u8(c.group_mask);
    w.boolean(c.relative_position);
    w.boolean(c.reversed);
    w.u8(c.trajectory_id);
    w.f32(c.timescale);
    return wire::fixed_packet(Port::setpoint_hl, kHighLevelChannel, w);
  }
  w.u8(static_cast<std::uint8_t>(HlCommandId::start_trajectory_2));
  w.u8(c.group_mask);
  w.boolean(c.relative_position);
  w.boolean(c.relative_yaw);
  w.boolean(c.reversed);
  w.u8(c.trajectory_id);
  w.f32(c.timescale);
  return wire::fixed_packet(Port::setpoint_hl, kHighLevelChannel, w);
}

CrtpPacket encode_hl_define_trajectory(const HlDefineTrajectory& c) {
  PayloadWriter w;
  w.u8(static_cast<std::uint8_t>(HlCommandId::define_trajectory));
  w.u8(c.trajectory_id);
  w.u8(kTrajectoryLocationMem);
  w.u8(static_cast<std::uint8_t>(c.type));
  w.u32(c.offset);
  w.u8(c.n_pieces);
  return wire::fixed_packet(Port::setpoint_hl, kHighLevelChannel, w);
}

Result<CrtpPacket> encode_hl_command(const HlCommand& c) {
  struct Visitor {
    Result<CrtpPacket> operator()(const HlTakeoff& x) const { return encode_hl_takeoff(x); }
    Result<CrtpPacket> operator()(const HlLand& x) const { return encode_hl_land(x); }
    Result<CrtpPacket> operator()(const HlStop& x) const { return encode_hl_stop(x); }
    Result<CrtpPacket> operator()(const HlGoTo& x) const { return encode_hl_go_to(x); }
    Result<CrtpPacket> operator()(const HlStartTrajectory& x) const {
      return encode_hl_start_trajectory(x);
    }
    Result<CrtpPacket> operator()(const HlDefineTrajectory& x) const {
      return encode_hl_define_trajectory(x);
    }
  };
  return std::visit(Visitor{}, c);
}

CrtpPacket encode_hl_reply(const HlReply& r) {
  PayloadWriter w;
  w.u8(r.command);
  w.u8(r.byte1);
  w.u8(r.byte2);
  w.u8(r.result);
  return wire::fixed_packet(Port::setpoint_hl, kHighLevelChannel, w);
}

Result<HlCommand> decode_hl_command(const CrtpPacket& p) {
  if (auto st = wire::expect_address(p, Port::setpoint_hl, kHighLevelChannel, "hl command"); !st) {
    return unexpected(st.error());
  }
  if (p.size() == 0) return unexpected(std::string("hl command: empty, no command byte"));
  PayloadReader r(p.payload());
  const auto id = static_cast<HlCommandId>(r.u8());
  auto sized = [&p, id](std::size_t n) {
    return wire::expect_size(p, n, "hl command", to_string(id));
  };
  switch (id) {
    case HlCommandId::takeoff_2:
    case HlCommandId::land_2: {
      if (auto st = sized(kTakeoffLandSize); !st) return unexpected(st.error());
      const std::uint8_t mask = r.u8();
      const float height = r.f32();
      const float yaw = r.f32();
      const bool use_current = r.boolean();
      const float duration = r.f32();
      if (id == HlCommandId::takeoff_2) {
        return HlCommand(HlTakeoff{mask, height, yaw, use_current, duration});
      }
      return HlCommand(HlLand{mask, height, yaw, use_current, duration});
    }
    case HlCommandId::stop: {
      if (auto st = sized(kStopSize); !st) return unexpected(st.error());
      return HlCommand(HlStop{r.u8()});
    }
    case HlCommandId::go_to_2: {
      if (auto st = sized(kGoToSize); !st) return unexpected(st.error());
      HlGoTo c;
      c.group_mask = r.u8();
      c.relative = r.boolean();
      c.linear = r.boolean();
      c.x = r.f32();
      c.y = r.f32();
      c.z = r.f32();
      c.yaw_rad = r.f32();
      c.duration_s = r.f32();
      return HlCommand(c);
    }
    case HlCommandId::start_trajectory_2: {
      if (auto st = sized(kStartTrajectorySize); !st) return unexpected(st.error());
      HlStartTrajectory c;
      c.group_mask = r.u8();
      c.relative_position = r.boolean();
      c.relative_yaw = r.boolean();
      c.reversed = r.boolean();
      c.trajectory_id = r.u8();
      c.timescale = r.f32();
      return HlCommand(c);
    }
    case HlCommandId::start_trajectory: {
      if (auto st = sized(kStartTrajectoryLegacySize); !st) return unexpected(st.error());
      HlStartTrajectory c;
      c.legacy_form = true;
      c.group_mask = r.u8();
      c.relative_position = r.boolean();
      c.reversed = r.boolean();
      c.trajectory_id = r.u8();
      c.timescale = r.f32();
      return HlCommand(c);
    }
    case HlCommandId::define_trajectory: {
      if (auto st = sized(kDefineTrajectorySize); !st) return unexpected(st.error());
      HlDefineTrajectory c;
      c.trajectory_id = r.u8();
      const std::uint8_t location = r.u8();
      if (location != kTrajectoryLocationMem) {
        return unexpected("hl command define_trajectory: unknown location " +
                          std::to_string(location));
      }
      const std::uint8_t type = r.u8();
      if (type > static_cast<std::uint8_t>(TrajectoryType::poly4d_compressed)) {
        return unexpected("hl command define_trajectory: unknown trajectory type " +
                          std::to_string(type));
      }
      c.type = static_cast<TrajectoryType>(type);
      c.offset = r.u32();
      c.n_pieces = r.u8();
      return HlCommand(c);
    }
    case HlCommandId::set_group_mask:
    case HlCommandId::takeoff:
    case HlCommandId::land:
    case HlCommandId::go_to:
    case HlCommandId::takeoff_with_velocity:
    case HlCommandId::land_with_velocity:
    case HlCommandId::spiral:
      return unexpected("hl command: " + std::string(to_string(id)) +
                        " not supported by this codec");
  }
  return unexpected("hl command: unknown command " + wire::hex_byte(static_cast<std::uint8_t>(id)));
}

Result<HlReply> decode_hl_reply(const CrtpPacket& p) {
  constexpr std::string_view what = "hl reply";
  if (auto st = wire::expect_address(p, Port::setpoint_hl, kHighLevelChannel, what); !st) {
    return unexpected(st.error());
  }
  if (auto st = wire::expect_size(p, kReplySize, what); !st) return unexpected(st.error());
  PayloadReader r(p.payload());
  HlReply reply;
  reply.command = r.u8();
  reply.byte1 = r.u8();
  reply.byte2 = r.u8();
  reply.result = r.u8();
  return reply;
}

}  // namespace flockd::crtp
