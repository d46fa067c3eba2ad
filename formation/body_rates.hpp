#pragma once
// The body rates a multirotor flying a reference must have: differential flatness
// (Mellinger & Kumar, ICRA 2011), in the convention of the firmware's own trajectory
// planner (src/modules/src/pptraj.c, poly4d_eval), so a streamed full-state setpoint feeds
// the controller what an onboard trajectory would:
//   z_b = (a + g z) / |a + g z|,  y_b = z_b x x_c / |z_b x x_c|, x_c = (cos yaw, sin yaw, 0),
//   x_b = y_b x z_b,  h = (j - (j . z_b) z_b) / |a + g z|,
//   rates = (-h . y_b, h . x_b, z_b.z yaw_rate).

#include "formation/se3.hpp"

namespace flockd::formation {

struct BodyRates {
  double roll = 0.0;   // rad/s, about the body x axis
  double pitch = 0.0;  // rad/s, about the body y axis (right-handed, not the legacy sign)
  double yaw = 0.0;    // rad/s, about the body z axis
};

// Zero roll and pitch rates where the thrust would vanish (|a + g z| below 1 m/s^2: a
// free fall has no attitude to follow) or the inputs are not finite.
BodyRates body_rates(const Vec3& acceleration, const Vec3& jerk, double yaw, double yaw_rate);

}  // namespace flockd::formation
