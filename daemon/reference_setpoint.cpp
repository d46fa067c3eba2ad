#include "daemon/reference_setpoint.hpp"

#include <algorithm>

#include "crtp/setpoint_codec.hpp"
#include "formation/body_rates.hpp"
#include "formation/se3.hpp"

namespace flockd::daemon {

namespace {
crtp::Vec3f to_f(const formation::Vec3& v) {
  return {static_cast<float>(v.x()), static_cast<float>(v.y()), static_cast<float>(v.z())};
}

// The packet's rates are int16 milliradians per second.
float rate_field(double r) {
  return static_cast<float>(std::clamp(r, -32.0, 32.0));
}
}  // namespace

Result<crtp::CrtpPacket> encode_reference(const formation::Reference& r,
                                          config::SetpointKind kind) {
  if (kind == config::SetpointKind::position) {
    return crtp::encode_position_setpoint(
        {to_f(r.position), static_cast<float>(formation::rad2deg(r.yaw))});
  }
  const formation::Quat q(Eigen::AngleAxisd(r.yaw, formation::Vec3::UnitZ()));
  crtp::FullStateSetpoint sp;
  sp.position = to_f(r.position);
  sp.velocity = to_f(r.velocity);
  sp.acceleration = to_f(r.acceleration);
  sp.attitude = {static_cast<float>(q.x()), static_cast<float>(q.y()), static_cast<float>(q.z()),
                 static_cast<float>(q.w())};
  // The Mellinger's rate error uses them (controller_mellinger.c): without them it damps
  // the very tilting a reshape's jerk asks for, and the drone trails.
  const formation::BodyRates w = formation::body_rates(r.acceleration, r.jerk, r.yaw, r.yaw_rate);
  sp.angular_rate = {rate_field(w.roll), rate_field(w.pitch), rate_field(w.yaw)};
  return crtp::encode_full_state_setpoint(sp);
}

formation::Reference lead_reference(const formation::Reference& r, double dt) {
  formation::Reference out = r;
  out.position += r.velocity * dt + r.acceleration * (dt * dt / 2) + r.jerk * (dt * dt * dt / 6);
  out.velocity += r.acceleration * dt + r.jerk * (dt * dt / 2);
  out.acceleration += r.jerk * dt;
  out.yaw = formation::wrap_angle(r.yaw + r.yaw_rate * dt);
  return out;
}

Result<crtp::CrtpPacket> encode_streamed(const formation::Reference& r,
                                         const config::StreamConfig& stream) {
  const double lead = stream.lookahead_s;
  return encode_reference(lead > 0.0 ? lead_reference(r, lead) : r, stream.setpoint);
}

}  // namespace flockd::daemon
