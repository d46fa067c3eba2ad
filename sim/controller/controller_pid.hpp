#pragma once
// The firmware's stock PID controller (stabilizer.controller 1, and 0 auto-select), the
// cascade position -> velocity -> attitude -> rate, as the firmware computes it.
//
// Models crazyflie-firmware 6a4d2d00 (CrazySim sitl-release, April 2024):
//   src/modules/src/controller/controller_pid.c         controllerPidInit, controllerPid,
//                                                      capAngle
//   src/modules/src/controller/position_controller_pid.c positionControllerInit,
//                                      positionController, velocityController, ...ResetAllPID
//   src/modules/src/controller/attitude_pid_controller.c attitudeControllerInit,
//                             ...CorrectAttitudePID, ...CorrectRatePID, ...Reset*PID
//   src/platform/interface/platform_defaults_cf2.h (= platform_defaults_sitl.h): gains
//   src/platform/interface/platform_defaults.h: filter switches and cutoffs, YAW_MAX_DELTA
//
// Per 1 kHz stabilizer step:
// - every 2nd step (500 Hz), the desired yaw: integrated from the setpoint's yaw rate in
//   velocity mode (kept within yaw_max_delta of the current yaw if that is not 0), the
//   setpoint's yaw in absolute mode, the quaternion's yaw in quat mode, else kept.
// - every 10th step (100 Hz), the position loop: for each of x and y in absolute mode a
//   position PID in the body-yaw frame gives the velocity setpoint (the setpoint's own
//   velocity is then ignored); other modes take the setpoint's velocity, rotated into the
//   body-yaw frame unless velocity_body. z in absolute mode: a position PID; otherwise the
//   setpoint's z velocity. Then the velocity loop: body-yaw vx, vy PIDs give pitch and roll
//   (degrees, negated, clamped to 20), the vz PID gives thrust = output * 1000 + 36000, at
//   least 20000. The setpoint's acceleration is never read.
// - every 2nd step: z disabled -> thrust from the setpoint; x or y disabled -> roll and
//   pitch from the setpoint; the attitude PIDs (deg -> deg/s; yaw on the wrapped error but
//   its derivative on the unwrapped measurement); roll or pitch in velocity mode take the
//   setpoint's rate instead; the rate PIDs (deg/s -> int16, on gyro x, -gyro y, gyro z);
//   yaw negated.
// - every step: control thrust = the latest thrust; if it is 0, all commands are 0, every
//   PID is reset and the desired yaw jumps to the current yaw.
//
// Simplified: no logging or parameter table; the gains and limits are a plain struct read
// at construction and init(). CONTROLLER_PID_IMPROVED_BARO_Z_HOLD (a Kconfig variant with
// other z gains, off by default) is not modeled.

#include <array>

#include "sim/controller/firmware_types.hpp"
#include "sim/controller/pid_axis.hpp"

namespace flockd::sim {

// Defaults: platform_defaults_cf2.h and the statics of position_controller_pid.c.
struct PidControllerParams {
  // Position (m -> m/s), body-yaw x and y, world z.
  PidGains position_x{2.0f, 0.0f, 0.0f, 0.0f};
  PidGains position_y{2.0f, 0.0f, 0.0f, 0.0f};
  PidGains position_z{2.0f, 0.5f, 0.0f, 0.0f};
  // Velocity (m/s -> deg of tilt for x and y, -> thrust / 1000 for z).
  PidGains velocity_x{25.0f, 1.0f, 0.0f, 0.0f};
  PidGains velocity_y{25.0f, 1.0f, 0.0f, 0.0f};
  PidGains velocity_z{25.0f, 15.0f, 0.0f, 0.0f};
  // Attitude (deg -> deg/s).
  PidGains roll{6.0f, 3.0f, 0.0f, 0.0f};
  PidGains pitch{6.0f, 3.0f, 0.0f, 0.0f};
  PidGains yaw{6.0f, 1.0f, 0.35f, 0.0f};
  float roll_integration_limit = 20.0f;
  float pitch_integration_limit = 20.0f;
  float yaw_integration_limit = 360.0f;
  // Rate (deg/s -> int16 command).
  PidGains roll_rate{250.0f, 500.0f, 2.5f, 0.0f};
  PidGains pitch_rate{250.0f, 500.0f, 2.5f, 0.0f};
  PidGains yaw_rate{120.0f, 16.7f, 0.0f, 0.0f};
  float roll_rate_integration_limit = 33.3f;
  float pitch_rate_integration_limit = 33.3f;
  float yaw_rate_integration_limit = 166.7f;

  // Limits of the position controller (posCtlPid group).
  float roll_limit = 20.0f;         // deg, rLimit (PID_VEL_ROLL_MAX)
  float pitch_limit = 20.0f;        // deg, pLimit
  float rp_limit_overhead = 1.10f;  // the vx/vy PIDs' own output limit is 22 deg
  float x_vel_max = 1.0f;           // m/s, PID_POS_VEL_X_MAX
  float y_vel_max = 1.0f;
  float z_vel_max = 1.0f;
  float vel_max_overhead = 1.10f;     // position PIDs' output limit: 1.1 m/s
  std::uint16_t thrust_base = 36000;  // PWM units, PID_VEL_THRUST_BASE
  std::uint16_t thrust_min = 20000;   // PID_VEL_THRUST_MIN
  float thrust_scale = 1000.0f;       // vz PID output to PWM units

  // Derivative filters (platform_defaults.h). The position and velocity gains have no D,
  // so these change nothing by default; they are here because the firmware runs them.
  bool position_xy_filter = true;
  float position_xy_cutoff = 20.0f;  // Hz
  bool position_z_filter = true;
  float position_z_cutoff = 20.0f;
  bool velocity_xy_filter = true;
  float velocity_xy_cutoff = 20.0f;
  bool velocity_z_filter = true;
  float velocity_z_cutoff = 20.0f;
  bool attitude_filter = false;
  float attitude_cutoff = 15.0f;
  bool rate_filter = false;
  float roll_rate_cutoff = 30.0f;
  float pitch_rate_cutoff = 30.0f;
  float yaw_rate_cutoff = 30.0f;

  float yaw_max_delta = 0.0f;  // deg; 0: the yaw-rate setpoint may run away from the yaw
};

class ControllerPid {
 public:
  // Throws std::invalid_argument on a filter cutoff the firmware's filter cannot take.
  explicit ControllerPid(const PidControllerParams& params = {});

  // controllerPidInit, as stabilizer.controller selecting PID again runs it: the position
  // and velocity PIDs start afresh (gains re-read); the attitude and rate PIDs, the
  // desired attitude and the thrust are kept (the firmware initializes those only once).
  void init();

  // controllerPid for one 1 kHz step. The control output persists between calls as the
  // firmware's control_t does: roll, pitch and yaw change only on attitude steps.
  Control update(const Setpoint& setpoint, const State& state, const SensorData& sensors,
                 StabilizerStep step);

  const PidControllerParams& params() const { return params_; }
  // The firmware's log variables: controller.roll/pitch/yaw, rollRate..., actuatorThrust,
  // posCtl.targetVX/VY/VZ (the velocity setpoint, body-yaw frame for x and y).
  const Attitude& attitude_desired() const { return attitude_desired_; }
  const Attitude& rate_desired() const { return rate_desired_; }
  float actuator_thrust() const { return actuator_thrust_; }
  Eigen::Vector3f velocity_target() const;
  const Control& control() const { return control_; }

  // The PIDs, for inspection.
  const PidAxis& position_pid(std::size_t axis) const { return position_.at(axis); }
  const PidAxis& velocity_pid(std::size_t axis) const { return velocity_.at(axis); }
  const PidAxis& attitude_pid(std::size_t axis) const { return attitude_.at(axis); }
  const PidAxis& rate_pid(std::size_t axis) const { return rate_.at(axis); }

 private:
  void position_controller(const Setpoint& sp, const State& state);
  void velocity_controller(const Eigen::Vector3f& velocity_setpoint, const State& state);
  void reset_all();

  PidControllerParams params_;
  // Index 0, 1, 2: x, y, z (position, velocity) or roll, pitch, yaw (attitude, rate).
  std::array<PidAxis, 3> position_;
  std::array<PidAxis, 3> velocity_;
  std::array<PidAxis, 3> attitude_;
  std::array<PidAxis, 3> rate_;
  Attitude attitude_desired_;
  Attitude rate_desired_;
  float actuator_thrust_ = 0.0f;
  Control control_;
};

}  // namespace flockd::sim
