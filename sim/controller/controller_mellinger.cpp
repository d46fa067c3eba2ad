#include "sim/controller/controller_mellinger.hpp"

#include <cmath>

namespace flockd::sim {

namespace {

constexpr float dt = 1.0f / static_cast<float>(attitude_rate);  // 0.002 s
constexpr float command_limit = 32000.0f;

// math3d.h's vnormalize divides by the norm: a zero vector gives NaN, unlike Eigen's
// normalized(), which would hand it back unchanged.
Eigen::Vector3f divide_by_norm(const Eigen::Vector3f& v) {
  return v / v.norm();
}

}  // namespace

void ControllerMellinger::reset() {
  i_error_.setZero();
  i_error_m_.setZero();
}

Control ControllerMellinger::update(const Setpoint& sp, const State& state,
                                    const SensorData& sensors, StabilizerStep step) {
  if (!rate_do_execute(attitude_rate, step)) return control_;
  const MellingerParams& p = params_;

  const Eigen::Vector3f r_error = sp.position - state.position;
  const Eigen::Vector3f v_error = sp.velocity - state.velocity;

  // Integrals of the position error, each within its range, in every mode.
  const Eigen::Vector3f range(p.i_range_xy, p.i_range_xy, p.i_range_z);
  for (int i = 0; i < 3; ++i) {
    i_error_[i] = clamp_passing_nan(i_error_[i] + r_error[i] * dt, -range[i], range[i]);
  }

  Eigen::Vector3f target;
  if (sp.mode.x == StabMode::absolute) {
    // Force in newtons: feed-forward of the setpoint's acceleration plus PID.
    target.x() = p.mass * sp.acceleration.x() + p.kp_xy * r_error.x() + p.kd_xy * v_error.x() +
                 p.ki_xy * i_error_.x();
    target.y() = p.mass * sp.acceleration.y() + p.kp_xy * r_error.y() + p.kd_xy * v_error.y() +
                 p.ki_xy * i_error_.y();
    target.z() = p.mass * (sp.acceleration.z() + gravity) + p.kp_z * r_error.z() +
                 p.kd_z * v_error.z() + p.ki_z * i_error_.z();
  } else {
    // Attitude mode: a direction from the setpoint's roll and pitch (legacy signs).
    target.x() = -std::sin(radians(sp.attitude.pitch));
    target.y() = -std::sin(radians(sp.attitude.roll));
    // A level-out keeps z absolute: hold height, but without the acceleration feed-forward.
    target.z() = sp.mode.z == StabMode::absolute ? p.mass * gravity + p.kp_z * r_error.z() +
                                                       p.kd_z * v_error.z() + p.ki_z * i_error_.z()
                                                 : 1.0f;
  }

  float desired_yaw = 0.0f;  // deg
  if (sp.mode.yaw == StabMode::velocity) {
    desired_yaw = state.attitude.yaw + sp.attitude_rate.yaw * dt;
  } else if (sp.mode.yaw == StabMode::absolute) {
    desired_yaw = sp.attitude.yaw;
  } else if (sp.mode.quat == StabMode::absolute) {
    desired_yaw = quaternion_yaw_deg(sp.attitude_quaternion);
  }

  const Eigen::Matrix3f r = state.attitude_quaternion.toRotationMatrix();
  const Eigen::Vector3f z_axis = r.col(2);

  if (sp.mode.x != StabMode::absolute) {
    // Attitude mode's direction is relative to the current heading: rotate it by yaw.
    Eigen::Vector3f x_yaw = r.col(0);
    x_yaw.z() = 0.0f;
    x_yaw = divide_by_norm(x_yaw);
    const Eigen::Vector3f y_yaw = Eigen::Vector3f::UnitZ().cross(x_yaw);
    Eigen::Matrix3f r_yaw;
    r_yaw.col(0) = x_yaw;
    r_yaw.col(1) = y_yaw;
    r_yaw.col(2) = Eigen::Vector3f::UnitZ();
    target = r_yaw * target;
  }
  target_thrust_ = target;

  // Only the part of the force along the current body z is thrust.
  const float current_thrust = target.dot(z_axis);

  z_axis_desired_ = divide_by_norm(target);
  const Eigen::Vector3f x_c(std::cos(radians(desired_yaw)), std::sin(radians(desired_yaw)), 0.0f);
  const Eigen::Vector3f y_axis_desired = divide_by_norm(z_axis_desired_.cross(x_c));
  const Eigen::Vector3f x_axis_desired = y_axis_desired.cross(z_axis_desired_);

  // e_R = vee(R_d^T R - R^T R_d): what the firmware's expanded expression computes (equal
  // up to float rounding). Then y is negated for the legacy pitch sign.
  Eigen::Matrix3f r_des;
  r_des.col(0) = x_axis_desired;
  r_des.col(1) = y_axis_desired;
  r_des.col(2) = z_axis_desired_;
  const Eigen::Matrix3f e_rm = r_des.transpose() * r - r.transpose() * r_des;
  e_r_ = Eigen::Vector3f(e_rm(2, 1), -e_rm(0, 2), e_rm(1, 0));

  // Rates in rad/s, pitch legacy (the gyro's y negated).
  const float omega_roll = radians(sensors.gyro.x());
  const float omega_pitch = -radians(sensors.gyro.y());
  const float omega_yaw = radians(sensors.gyro.z());
  const float sp_roll_rate = radians(sp.attitude_rate.roll);
  const float sp_pitch_rate = radians(sp.attitude_rate.pitch);
  const Eigen::Vector3f e_w(sp_roll_rate - omega_roll, -sp_pitch_rate - omega_pitch,
                            radians(sp.attitude_rate.yaw) - omega_yaw);
  float err_d_roll = 0.0f;
  float err_d_pitch = 0.0f;
  if (!std::isnan(prev_omega_roll_)) {
    err_d_roll =
        ((sp_roll_rate - prev_setpoint_omega_roll_) - (omega_roll - prev_omega_roll_)) / dt;
    err_d_pitch =
        (-(sp_pitch_rate - prev_setpoint_omega_pitch_) - (omega_pitch - prev_omega_pitch_)) / dt;
  }
  prev_omega_roll_ = omega_roll;
  prev_omega_pitch_ = omega_pitch;
  prev_setpoint_omega_roll_ = sp_roll_rate;
  prev_setpoint_omega_pitch_ = sp_pitch_rate;

  const Eigen::Vector3f range_m(p.i_range_m_xy, p.i_range_m_xy, p.i_range_m_z);
  for (int i = 0; i < 3; ++i) {
    i_error_m_[i] = clamp_passing_nan(i_error_m_[i] - e_r_[i] * dt, -range_m[i], range_m[i]);
  }

  const float m_x = -p.kR_xy * e_r_.x() + p.kw_xy * e_w.x() + p.ki_m_xy * i_error_m_.x() +
                    p.kd_omega_rp * err_d_roll;
  const float m_y = -p.kR_xy * e_r_.y() + p.kw_xy * e_w.y() + p.ki_m_xy * i_error_m_.y() +
                    p.kd_omega_rp * err_d_pitch;
  const float m_z = -p.kR_z * e_r_.z() + p.kw_z * e_w.z() + p.ki_m_z * i_error_m_.z();

  control_.thrust = sp.mode.z == StabMode::disable ? sp.thrust : p.mass_thrust * current_thrust;
  if (control_.thrust > 0.0f) {
    control_.roll = to_int16_command(m_x, command_limit);
    control_.pitch = to_int16_command(m_y, command_limit);
    control_.yaw = to_int16_command(-m_z, command_limit);
  } else {
    // The thrust itself is left as computed, even negative; the mixer floors the motors.
    control_.roll = 0;
    control_.pitch = 0;
    control_.yaw = 0;
    reset();
  }
  return control_;
}

}  // namespace flockd::sim
