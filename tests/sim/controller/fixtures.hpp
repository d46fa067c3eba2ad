#pragma once
// Setpoints and states the controller tests share. Expected values in the tests are worked
// out by hand from the firmware's equations (the arithmetic is beside each), never by
// running the code under test.

#include "sim/controller/firmware_types.hpp"

namespace flockd::sim::test {

// x, y and z in one mode, yaw in another; everything else as an empty setpoint_t.
inline Setpoint setpoint_in_modes(StabMode xyz, StabMode yaw) {
  Setpoint sp;
  sp.mode.x = sp.mode.y = sp.mode.z = xyz;
  sp.mode.yaw = yaw;
  return sp;
}

// What cflib's position setpoint (and the high-level commander) hands the controller:
// x, y, z and yaw absolute.
inline Setpoint position_setpoint(const Eigen::Vector3f& position, float yaw_deg = 0.0f) {
  Setpoint sp = setpoint_in_modes(StabMode::absolute, StabMode::absolute);
  sp.position = position;
  sp.attitude.yaw = yaw_deg;
  return sp;
}

// cflib's velocity-world setpoint: x, y, z velocity, yaw rate.
inline Setpoint velocity_setpoint(const Eigen::Vector3f& velocity, float yaw_rate_deg = 0.0f) {
  Setpoint sp = setpoint_in_modes(StabMode::velocity, StabMode::velocity);
  sp.velocity = velocity;
  sp.attitude_rate.yaw = yaw_rate_deg;
  return sp;
}

// Manual flight: roll, pitch (deg, legacy) and yaw rate absolute/velocity, thrust direct.
inline Setpoint attitude_setpoint(float roll, float pitch, float thrust) {
  Setpoint sp;
  sp.attitude.roll = roll;
  sp.attitude.pitch = pitch;
  sp.thrust = thrust;
  sp.mode.roll = sp.mode.pitch = StabMode::absolute;
  sp.mode.yaw = StabMode::velocity;
  return sp;
}

// Level, at rest, at a position, with a yaw (deg) about z.
inline State level_state(const Eigen::Vector3f& position, float yaw_deg = 0.0f) {
  State s;
  s.position = position;
  s.attitude.yaw = yaw_deg;
  s.attitude_quaternion =
      Eigen::Quaternionf(Eigen::AngleAxisf(radians(yaw_deg), Eigen::Vector3f::UnitZ()));
  return s;
}

}  // namespace flockd::sim::test
