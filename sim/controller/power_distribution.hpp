#pragma once
// Legacy control (thrust, roll, pitch, yaw commands) to four motor PWM ratios, mixed and
// capped as the Crazyflie firmware does.
//
// Models crazyflie-firmware 6a4d2d00 (CrazySim sitl-release, April 2024):
//   src/modules/src/power_distribution_quadrotor.c  powerDistributionLegacy,
//                                                    powerDistributionCap, capMinThrust
//   (power_distribution_sitl.c mixes and caps identically)
//   src/modules/src/stabilizer.c                     controlMotors
//
// The X mix, motors M1 front right, M2 back right, M3 back left, M4 front left (seen from
// above, x forward), with r = roll / 2 and p = pitch / 2 truncated to integers:
//   m1 = T - r + p + yaw   m2 = T - r - p - yaw   m3 = T + r - p + yaw   m4 = T + r + p - yaw
// Capping: if any motor exceeds 65535, all four drop by the excess (attitude authority
// is kept at the expense of thrust); then each is at least the idle thrust (0 by default).
//
// Simplified: no battery-voltage compensation (the firmware's SITL build skips it too);
// the force-torque and normalized-force mixes (used only by INDI and Brescianini) are not
// modeled. Float-to-integer conversions saturate as on the Cortex-M4 (NaN gives 0).

#include <array>
#include <cstdint>

#include "sim/controller/firmware_types.hpp"

namespace flockd::sim {

// motors_thrust_pwm_t plus powerDistributionCap's return value.
struct MotorPwm {
  std::array<std::uint16_t, 4> pwm{};  // m1..m4, PWM ratio 0..65535
  bool capped = false;                 // some motor asked for more than 65535
};

// powerDistributionLegacy: motors_thrust_uncapped_t.
std::array<std::int32_t, 4> mix_legacy(const Control& control);

// powerDistributionCap. idle_thrust is the powerDist.idleThrust parameter (uint32 in the
// firmware, converted to uint16 as it is there).
MotorPwm cap_motors(const std::array<std::int32_t, 4>& uncapped, std::uint32_t idle_thrust = 0);

// Both, as controlMotors runs them.
inline MotorPwm power_distribution(const Control& control, std::uint32_t idle_thrust = 0) {
  return cap_motors(mix_legacy(control), idle_thrust);
}

}  // namespace flockd::sim
