#pragma once
// The values the Crazyflie firmware's controllers read and write, as plain C++ types.
//
// Models (read, not copied) crazyflie-firmware, the CrazySim `sitl-release` branch of
// llanesc/crazyflie-firmware at commit 6a4d2d00 (April 2024, CRTP protocol 7):
//   src/modules/interface/stabilizer_types.h  setpoint_t, state_t, sensorData_t, control_t,
//                                              stab_mode_t, RATE_DO_EXECUTE and the rates
//   src/modules/src/kalman_core/kalman_core.c kalmanCoreExternalizeState (legacy Euler)
//
// Units and conventions are the firmware's, so a number here reads like its log variable:
// angles in degrees, rates in deg/s, thrust in PWM units (0..65535), attitude commands as
// int16. The legacy CF2 convention inverts pitch in the Euler angles (state and setpoint):
// a positive legacy pitch is nose up, so flying towards +x needs a negative pitch. The
// quaternion and the gyro are not inverted. Arithmetic is float, as on the drone.
//
// Simplified: only the fields the PID and Mellinger controllers read or write. No
// timestamps, no force-torque or normalized-force control modes (only the INDI and
// Brescianini controllers, which are not modeled, produce them), no magnetometer or baro.

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cmath>
#include <cstdint>
#include <string_view>

namespace flockd::sim {

// stab_mode_t: how a setpoint axis is to be controlled.
enum class StabMode : std::uint8_t { disable = 0, absolute = 1, velocity = 2 };
std::string_view to_string(StabMode m);

// attitude_t without its timestamp. Degrees (or deg/s as a rate); legacy pitch sign.
struct Attitude {
  float roll = 0.0f;
  float pitch = 0.0f;
  float yaw = 0.0f;
};

// setpoint_t.mode: one mode per axis. All disabled is what an empty setpoint_t holds.
struct SetpointModes {
  StabMode x = StabMode::disable;
  StabMode y = StabMode::disable;
  StabMode z = StabMode::disable;
  StabMode roll = StabMode::disable;
  StabMode pitch = StabMode::disable;
  StabMode yaw = StabMode::disable;
  StabMode quat = StabMode::disable;
};

// setpoint_t: what the commander hands the controller each tick.
struct Setpoint {
  Attitude attitude;       // deg, legacy pitch
  Attitude attitude_rate;  // deg/s, legacy pitch
  Eigen::Quaternionf attitude_quaternion = Eigen::Quaternionf::Identity();
  float thrust = 0.0f;                                     // PWM units, used when z is disabled
  Eigen::Vector3f position = Eigen::Vector3f::Zero();      // world, m
  Eigen::Vector3f velocity = Eigen::Vector3f::Zero();      // m/s, world unless velocity_body
  Eigen::Vector3f acceleration = Eigen::Vector3f::Zero();  // world, m/s^2
  bool velocity_body = false;  // velocity in the body-yaw frame rather than the world's
  SetpointModes mode;
};

// state_t: the estimator's output.
struct State {
  Attitude attitude;  // deg, legacy pitch (see state_from_pose)
  Eigen::Quaternionf attitude_quaternion = Eigen::Quaternionf::Identity();  // body -> world
  Eigen::Vector3f position = Eigen::Vector3f::Zero();                       // world, m
  Eigen::Vector3f velocity = Eigen::Vector3f::Zero();                       // world, m/s
  Eigen::Vector3f acc = Eigen::Vector3f::Zero();  // world, g, gravity removed from z
};

// sensorData_t, the parts the controllers read.
struct SensorData {
  Eigen::Vector3f acc = Eigen::Vector3f::Zero();   // body, g (logged only)
  Eigen::Vector3f gyro = Eigen::Vector3f::Zero();  // body, deg/s, right-handed (not legacy)
};

// control_t in controlModeLegacy: the attitude commands the power distribution mixes.
struct Control {
  std::int16_t roll = 0;
  std::int16_t pitch = 0;
  std::int16_t yaw = 0;
  float thrust = 0.0f;  // PWM units
};

// stabilizerStep_t: counts 1 kHz stabilizer loops. The firmware starts it at 1.
using StabilizerStep = std::uint32_t;

inline constexpr int main_loop_rate = 1000;  // Hz, RATE_MAIN_LOOP
inline constexpr int attitude_rate = 500;    // Hz, ATTITUDE_RATE
inline constexpr int position_rate = 100;    // Hz, POSITION_RATE
inline constexpr float gravity = 9.81f;      // m/s^2, GRAVITY_MAGNITUDE

// RATE_DO_EXECUTE: whether a loop at rate_hz runs on this step. rate_hz must divide 1000.
constexpr bool rate_do_execute(int rate_hz, StabilizerStep step) {
  return step % static_cast<StabilizerStep>(main_loop_rate / rate_hz) == 0;
}

// A state as the Kalman estimator externalizes it from a true pose: Euler angles from the
// quaternion, pitch negated for the legacy convention, in degrees; acc left at zero.
State state_from_pose(const Eigen::Vector3f& position, const Eigen::Vector3f& velocity,
                      const Eigen::Quaternionf& attitude);

// Degrees, as the firmware's radians()/degrees() macros use them.
inline constexpr float pi_f = 3.14159265358979323846f;
constexpr float radians(float deg) {
  return deg * pi_f / 180.0f;
}
constexpr float degrees(float rad) {
  return rad * 180.0f / pi_f;
}

// num.c's constrain, fminf(hi, fmaxf(lo, v)): a NaN comes out as lo.
inline float constrain(float v, float lo, float hi) {
  return std::fmin(hi, std::fmax(lo, v));
}

// math3d.h's clamp, two comparisons: a NaN passes through.
inline float clamp_passing_nan(float v, float lo, float hi) {
  if (v < lo) return lo;
  if (v > hi) return hi;
  return v;
}

// A float command to int16 as the firmware converts it: towards zero, within +-limit
// (attitude_pid_controller.c's saturateSignedInt16 uses 32767, Mellinger 32000). NaN gives
// 0, what the Cortex-M4's float-to-int conversion gives (in C++ it would be undefined).
std::int16_t to_int16_command(float v, float limit);

// controller_pid.c's capAngle: into [-180, 180] by whole turns. Non-finite values pass
// through; far-out values are reduced with fmod first (the firmware's loop would spin).
float cap_angle(float deg);

// Yaw of a quaternion in degrees, as math3d.h's quat2rpy gives it (used by quat setpoints).
float quaternion_yaw_deg(const Eigen::Quaternionf& q);

}  // namespace flockd::sim
