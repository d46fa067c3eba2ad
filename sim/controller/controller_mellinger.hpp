#pragma once
// The firmware's Mellinger controller (stabilizer.controller 2): geometric tracking on
// SO(3) after Mellinger and Kumar (ICRA 2011), with the firmware's integral terms.
//
// Models crazyflie-firmware 6a4d2d00 (CrazySim sitl-release, April 2024):
//   src/modules/src/controller/controller_mellinger.c  controllerMellingerInit, ...Reset,
//                                                      controllerMellinger (and its gains)
//   src/modules/interface/math3d.h                     quat2rotmat, quat2rpy, vector ops
//
// At 500 Hz (every 2nd step; other steps leave the control as it was), dt 2 ms:
// - position mode (x absolute): F = m a_sp + Kp e_p + Kd e_v + Ki int(e_p), with
//   m g added on z: the setpoint's position, velocity and acceleration all feed forward.
//   Otherwise (attitude mode) F = (-sin pitch_sp, -sin roll_sp, F_z) in the yaw frame,
//   F_z the z PD+I around m g if z is absolute, else 1.
//   The position integrals are clamped to +-i_range_xy (m s) and +-i_range_z.
// - thrust = mass_thrust * F . z_body (PWM units), or the setpoint's if z is disabled.
// - desired yaw: the setpoint's (absolute), current + rate * dt (velocity), or the
//   quaternion's; desired axes z_d = F / |F|, y_d = z_d x (cos yaw, sin yaw, 0) normed,
//   x_d = y_d x z_d.
// - e_R = vee(R_d^T R - R^T R_d) (no 1/2), its y negated for the legacy pitch sign; e_w the
//   rate error in rad/s (setpoint rates in deg/s, gyro in deg/s, pitch legacy); moments
//   M = -kR e_R + kw e_w + ki_m int(-e_R) + kd_omega d(e_w)/dt (the last for roll, pitch);
//   commands roll = M_x, pitch = M_y, yaw = -M_z, each within +-32000.
// - thrust <= 0: commands 0 and the integrals reset.
//
// Simplified: no logging or parameter table. The rate-derivative memory starts at 0 as in
// the firmware (its NaN check never fires), so the first step after start sees a step.

#include "sim/controller/firmware_types.hpp"

namespace flockd::sim {

// Defaults: the firmware's g_self initializer (ctrlMel parameter group).
struct MellingerParams {
  float mass = 0.027f;            // kg, CF_MASS
  float mass_thrust = 132000.0f;  // PWM units per newton
  // Position, x and y.
  float kp_xy = 0.4f;
  float kd_xy = 0.2f;
  float ki_xy = 0.05f;
  float i_range_xy = 2.0f;
  // Position, z.
  float kp_z = 1.25f;
  float kd_z = 0.4f;
  float ki_z = 0.05f;
  float i_range_z = 0.4f;
  // Attitude, roll and pitch.
  float kR_xy = 70000.0f;
  float kw_xy = 20000.0f;
  float ki_m_xy = 0.0f;
  float i_range_m_xy = 1.0f;
  // Attitude, yaw.
  float kR_z = 60000.0f;
  float kw_z = 12000.0f;
  float ki_m_z = 500.0f;
  float i_range_m_z = 1500.0f;
  // Roll and pitch rate derivative.
  float kd_omega_rp = 200.0f;
};

class ControllerMellinger {
 public:
  explicit ControllerMellinger(const MellingerParams& params = {}) : params_(params) {}

  // controllerMellingerInit: the six integrals to 0 (the rate memory stays).
  void init() { reset(); }

  // controllerMellinger for one 1 kHz step; the control persists between calls.
  Control update(const Setpoint& setpoint, const State& state, const SensorData& sensors,
                 StabilizerStep step);

  const MellingerParams& params() const { return params_; }
  const Control& control() const { return control_; }
  // Log variables: ctrlMel.zdx/zdy/zdz and i_err_x/y/z; plus the position-mode force (N)
  // and the attitude error of the last attitude step.
  const Eigen::Vector3f& z_axis_desired() const { return z_axis_desired_; }
  const Eigen::Vector3f& position_integral() const { return i_error_; }
  const Eigen::Vector3f& moment_integral() const { return i_error_m_; }
  const Eigen::Vector3f& target_thrust() const { return target_thrust_; }
  const Eigen::Vector3f& attitude_error() const { return e_r_; }

 private:
  void reset();

  MellingerParams params_;
  Control control_;
  Eigen::Vector3f i_error_ = Eigen::Vector3f::Zero();    // m s
  Eigen::Vector3f i_error_m_ = Eigen::Vector3f::Zero();  // of -e_R, s
  float prev_omega_roll_ = 0.0f;                         // rad/s
  float prev_omega_pitch_ = 0.0f;
  float prev_setpoint_omega_roll_ = 0.0f;
  float prev_setpoint_omega_pitch_ = 0.0f;
  Eigen::Vector3f z_axis_desired_ = Eigen::Vector3f::Zero();
  Eigen::Vector3f target_thrust_ = Eigen::Vector3f::Zero();
  Eigen::Vector3f e_r_ = Eigen::Vector3f::Zero();
};

}  // namespace flockd::sim
