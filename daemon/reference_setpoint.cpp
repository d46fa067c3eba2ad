#include "daemon/reference_setpoint.hpp"

#include "crtp/setpoint_codec.hpp"

namespace flockd::daemon {

namespace {
crtp::Vec3f to_f(const formation::Vec3& v) {
  return {static_cast<float>(v.x()), static_cast<float>(v.y()), static_cast<float>(v.z())};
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
  sp.angular_rate = {0.0f, 0.0f, static_cast<float>(r.yaw_rate)};
  return crtp::encode_full_state_setpoint(sp);
}

}  // namespace flockd::daemon
