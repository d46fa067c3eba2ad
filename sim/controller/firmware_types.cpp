#include "sim/controller/firmware_types.hpp"

#include <algorithm>
#include <cmath>

namespace flockd::sim {

std::string_view to_string(StabMode m) {
  switch (m) {
    case StabMode::disable:
      return "disable";
    case StabMode::absolute:
      return "absolute";
    case StabMode::velocity:
      return "velocity";
  }
  return "unknown";
}

State state_from_pose(const Eigen::Vector3f& position, const Eigen::Vector3f& velocity,
                      const Eigen::Quaternionf& attitude) {
  const float w = attitude.w();
  const float x = attitude.x();
  const float y = attitude.y();
  const float z = attitude.z();
  const float yaw = std::atan2(2.0f * (x * y + w * z), w * w + x * x - y * y - z * z);
  // Clamped: rounding can push a unit quaternion's sine a hair past 1 (asin would be NaN).
  const float pitch = std::asin(std::clamp(-2.0f * (x * z - w * y), -1.0f, 1.0f));
  const float roll = std::atan2(2.0f * (y * z + w * x), w * w - x * x - y * y + z * z);
  State s;
  s.attitude = {degrees(roll), -degrees(pitch), degrees(yaw)};
  s.attitude_quaternion = attitude;
  s.position = position;
  s.velocity = velocity;
  return s;
}

std::int16_t to_int16_command(float v, float limit) {
  if (std::isnan(v)) return 0;
  if (v > limit) return static_cast<std::int16_t>(limit);
  if (v < -limit) return static_cast<std::int16_t>(-limit);
  return static_cast<std::int16_t>(v);
}

float cap_angle(float deg) {
  if (!std::isfinite(deg)) return deg;
  // Beyond this, subtracting 360 in float may not change the value at all.
  if (std::abs(deg) > 1e5f) deg = std::fmod(deg, 360.0f);
  while (deg > 180.0f) deg -= 360.0f;
  while (deg < -180.0f) deg += 360.0f;
  return deg;
}

float quaternion_yaw_deg(const Eigen::Quaternionf& q) {
  const float yaw = std::atan2(2.0f * (q.w() * q.z() + q.x() * q.y()),
                               1.0f - 2.0f * (q.y() * q.y() + q.z() * q.z()));
  return degrees(yaw);
}

}  // namespace flockd::sim
