#include "sim/commander.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <variant>

#include "crtp/setpoint_codec.hpp"

namespace flockd::sim {

using namespace std::chrono_literals;

std::string_view to_string(CommanderPriority p) {
  switch (p) {
    case CommanderPriority::disable:
      return "disable";
    case CommanderPriority::high_level:
      return "high_level";
    case CommanderPriority::crtp:
      return "crtp";
  }
  return "?";
}

std::string_view to_string(DecodedSetpoint::Outcome o) {
  switch (o) {
    case DecodedSetpoint::Outcome::accepted:
      return "accepted";
    case DecodedSetpoint::Outcome::halt:
      return "halt";
    case DecodedSetpoint::Outcome::unsupported:
      return "unsupported";
  }
  return "?";
}

std::string_view to_string(SetpointOverride o) {
  switch (o) {
    case SetpointOverride::none:
      return "none";
    case SetpointOverride::level_out:
      return "level_out";
    case SetpointOverride::null_setpoint:
      return "null_setpoint";
  }
  return "?";
}

namespace {

constexpr double kDeg = 3.14159265358979323846 / 180.0;

Eigen::Vector3d vec(const crtp::Vec3f& v) {
  return {v.x, v.y, v.z};
}

}  // namespace

DecodedSetpoint decode_generic_setpoint(const crtp::CrtpPacket& p, const SimVehicleState& s) {
  DecodedSetpoint d;
  auto sp = crtp::decode_generic_setpoint(p);
  if (!sp) {
    const std::uint8_t type = p.size() > 0 ? p.payload()[0] : 0;
    switch (type) {
      case 0:
      case 1:
      case 5:
      case 6:
      case 7:
      case 8:
      case 10:
        d.outcome = DecodedSetpoint::Outcome::halt;
        return d;
      case 2:
      case 3:
      case 4:
      case 9:
      case 11:
        d.outcome = DecodedSetpoint::Outcome::unsupported;
        return d;
      default:
        // The firmware zero-fills, and an unknown type decodes to the stop setpoint.
        d.setpoint = SimSetpoint{SimSetpoint::Kind::stop};
        return d;
    }
  }
  SimSetpoint& out = d.setpoint;
  if (std::holds_alternative<crtp::StopSetpoint>(*sp)) {
    out.kind = SimSetpoint::Kind::stop;
  } else if (const auto* pos = std::get_if<crtp::PositionSetpoint>(&*sp)) {
    out.kind = SimSetpoint::Kind::position;
    out.position = vec(pos->position);
    out.yaw = pos->yaw_deg * kDeg;
  } else if (const auto* v = std::get_if<crtp::VelocityWorldSetpoint>(&*sp)) {
    out.kind = SimSetpoint::Kind::velocity;
    out.velocity = vec(v->velocity);
    out.yaw_rate = v->yaw_rate_deg_s * kDeg;
  } else if (const auto* h = std::get_if<crtp::HoverSetpoint>(&*sp)) {
    // Body-frame velocity and an absolute height; the height is held by a proportional
    // vertical velocity (the controller takes no mixed setpoint).
    out.kind = SimSetpoint::Kind::velocity;
    const double c = std::cos(s.yaw), sn = std::sin(s.yaw);
    out.velocity = {c * h->vx - sn * h->vy, sn * h->vx + c * h->vy,
                    std::clamp(2.0 * (h->z_distance - s.position.z()), -1.0, 1.0)};
    out.yaw_rate = h->yaw_rate_deg_s * kDeg;
    d.hover_height = static_cast<double>(h->z_distance);
  } else if (const auto* f = std::get_if<crtp::FullStateSetpoint>(&*sp)) {
    out.kind = SimSetpoint::Kind::full_state;
    out.position = vec(f->position);
    out.velocity = vec(f->velocity);
    out.acceleration = vec(f->acceleration);
    const auto& q = f->attitude;
    out.yaw = std::atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z));
    out.roll_rate = f->angular_rate.x;
    out.pitch_rate = f->angular_rate.y;
    out.yaw_rate = f->angular_rate.z;
  }
  return d;
}

void Commander::reset(Nanos t) {
  priority_ = CommanderPriority::disable;
  setpoint_ = SimSetpoint{};
  hover_height_.reset();
  setpoint_time_ = t;
  level_out_ = false;
  level_height_ = 0.0;
}

void Commander::set_crtp_setpoint(const SimSetpoint& sp, Nanos t,
                                  std::optional<double> hover_height) {
  priority_ = CommanderPriority::crtp;
  setpoint_ = sp;
  hover_height_ = hover_height;
  setpoint_time_ = t;
  level_out_ = false;
}

bool Commander::set_high_level_setpoint(const SimSetpoint& sp, Nanos t) {
  if (priority_ > CommanderPriority::high_level) return false;
  setpoint_ = sp;
  hover_height_.reset();
  priority_ = CommanderPriority::high_level;
  setpoint_time_ = t;
  return true;
}

// The height the level-out holds. supervisorOverrideSetpoint "keeps Z as it is": the last
// setpoint's z mode and z value stay. Position, full-state (including the high-level
// planner's) and hover setpoints are absolute in z (crtp_commander_generic.c: modeAbs), so
// the z PIDs go on holding that height. Velocity-world setpoints are modeVelocity in z: the
// firmware would keep flying their vz. The dynamics' level setpoint only holds a height, so
// here the height at the start of the level-out is held: the same as the firmware for
// vz = 0 (the usual case), while with vz != 0 a real drone would go on climbing or sinking
// at vz until the 2 s lock.
double Commander::level_out_height(double height_now) const {
  switch (setpoint_.kind) {
    case SimSetpoint::Kind::position:
    case SimSetpoint::Kind::full_state:
      return setpoint_.position.z();
    default:
      return hover_height_.value_or(height_now);
  }
}

SimSetpoint Commander::controller_setpoint(SetpointOverride o, double height_now) {
  if (o != SetpointOverride::level_out) level_out_ = false;
  if (o == SetpointOverride::null_setpoint) return SimSetpoint{SimSetpoint::Kind::stop};
  if (o == SetpointOverride::none) return setpoint_;
  if (!level_out_) level_height_ = level_out_height(height_now);
  level_out_ = true;
  // supervisor.c, supervisorOverrideSetpoint in WarningLevelOut: x and y disabled, roll
  // and pitch 0, yaw rate 0, z as the last setpoint had it. The controller's level
  // setpoint: levelled, height held, coasting horizontally on drag alone.
  SimSetpoint level;
  level.kind = SimSetpoint::Kind::level;
  level.position = setpoint_.position;  // x and y unused, as in the firmware
  level.position.z() = level_height_;
  return level;
}

}  // namespace flockd::sim
