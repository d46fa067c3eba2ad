#include "sim/controller/controller_pid.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

namespace flockd::sim {

namespace {

constexpr float attitude_dt = 1.0f / static_cast<float>(attitude_rate);  // 0.002 s
constexpr float position_dt = 1.0f / static_cast<float>(position_rate);  // 0.01 s
constexpr float uint16_max = static_cast<float>(std::numeric_limits<std::uint16_t>::max());
// UINT16_MAX / 2 in integer arithmetic, as the firmware writes the vz PID's limit.
constexpr float half_thrust_range =
    static_cast<float>(std::numeric_limits<std::uint16_t>::max() / 2);
constexpr float int16_command_limit =
    32767.0f;  // saturateSignedInt16 (not INT16_MIN: negated later)

PidConfig loop_config(const PidGains& gains, float dt, int rate_hz, bool filter, float cutoff) {
  PidConfig c;
  c.gains = gains;
  c.dt = dt;
  c.derivative_filter = filter;
  c.sample_rate_hz = static_cast<float>(rate_hz);
  c.cutoff_hz = cutoff;
  return c;
}

using Axes = std::array<PidAxis, 3>;

// The x, y and z PIDs of a 100 Hz loop: default integral limit (the output limit is set
// before every use), starting from the given desired values.
Axes hundred_hz_loop(const PidGains& x, const PidGains& y, const PidGains& z, bool xy_filter,
                     float xy_cutoff, bool z_filter, float z_cutoff,
                     const Eigen::Vector3f& desired) {
  const auto axis = [&](const PidGains& g, bool filter, float cutoff, float d) {
    return PidAxis(loop_config(g, position_dt, position_rate, filter, cutoff), d);
  };
  return {axis(x, xy_filter, xy_cutoff, desired.x()), axis(y, xy_filter, xy_cutoff, desired.y()),
          axis(z, z_filter, z_cutoff, desired.z())};
}

Axes position_loop(const PidControllerParams& p, const Eigen::Vector3f& desired) {
  return hundred_hz_loop(p.position_x, p.position_y, p.position_z, p.position_xy_filter,
                         p.position_xy_cutoff, p.position_z_filter, p.position_z_cutoff, desired);
}

Axes velocity_loop(const PidControllerParams& p, const Eigen::Vector3f& desired) {
  return hundred_hz_loop(p.velocity_x, p.velocity_y, p.velocity_z, p.velocity_xy_filter,
                         p.velocity_xy_cutoff, p.velocity_z_filter, p.velocity_z_cutoff, desired);
}

Eigen::Vector3f desired_of(const Axes& axes) {
  return {axes[0].desired(), axes[1].desired(), axes[2].desired()};
}

// A PID of the 500 Hz attitude or rate loop, with its integral limit.
PidAxis attitude_axis(const PidGains& gains, float integration_limit, bool filter, float cutoff) {
  PidConfig c = loop_config(gains, attitude_dt, attitude_rate, filter, cutoff);
  c.integral_limit = integration_limit;
  return PidAxis(c);
}

// runPid in position_controller_pid.c.
float run_pid(PidAxis& pid, float measured, float setpoint) {
  pid.set_desired(setpoint);
  return pid.update(measured, true);
}

}  // namespace

ControllerPid::ControllerPid(const PidControllerParams& params)
    : params_(params),
      position_(position_loop(params, Eigen::Vector3f::Zero())),
      velocity_(velocity_loop(params, Eigen::Vector3f::Zero())),
      attitude_{attitude_axis(params.roll, params.roll_integration_limit, params.attitude_filter,
                              params.attitude_cutoff),
                attitude_axis(params.pitch, params.pitch_integration_limit, params.attitude_filter,
                              params.attitude_cutoff),
                attitude_axis(params.yaw, params.yaw_integration_limit, params.attitude_filter,
                              params.attitude_cutoff)},
      rate_{attitude_axis(params.roll_rate, params.roll_rate_integration_limit, params.rate_filter,
                          params.roll_rate_cutoff),
            attitude_axis(params.pitch_rate, params.pitch_rate_integration_limit,
                          params.rate_filter, params.pitch_rate_cutoff),
            attitude_axis(params.yaw_rate, params.yaw_rate_integration_limit, params.rate_filter,
                          params.yaw_rate_cutoff)} {}

void ControllerPid::init() {
  // pidInit keeps the last setpoint as the desired value; the rest starts afresh.
  position_ = position_loop(params_, desired_of(position_));
  velocity_ = velocity_loop(params_, desired_of(velocity_));
}

Eigen::Vector3f ControllerPid::velocity_target() const {
  return desired_of(velocity_);
}

void ControllerPid::reset_all() {
  for (PidAxis* axis :
       {&attitude_[0], &attitude_[1], &attitude_[2], &rate_[0], &rate_[1], &rate_[2], &position_[0],
        &position_[1], &position_[2], &velocity_[0], &velocity_[1], &velocity_[2]}) {
    axis->reset();
  }
}

void ControllerPid::position_controller(const Setpoint& sp, const State& state) {
  const PidControllerParams& p = params_;
  position_[0].set_output_limit(p.x_vel_max * p.vel_max_overhead);
  position_[1].set_output_limit(p.y_vel_max * p.vel_max_overhead);
  // The firmware keeps z's limit at 0.5 m/s or more (ROS's landing detector needs it).
  position_[2].set_output_limit(std::fmax(p.z_vel_max, 0.5f) * p.vel_max_overhead);

  const float yaw = radians(state.attitude.yaw);
  const float c = std::cos(yaw);
  const float s = std::sin(yaw);
  // x and y are controlled in the body-yaw frame: world positions rotated by -yaw.
  const float setpoint_body_x = sp.position.x() * c + sp.position.y() * s;
  const float setpoint_body_y = -sp.position.x() * s + sp.position.y() * c;
  const float state_body_x = state.position.x() * c + state.position.y() * s;
  const float state_body_y = -state.position.x() * s + state.position.y() * c;

  Eigen::Vector3f velocity_setpoint = sp.velocity;
  const float vx = sp.velocity.x();
  const float vy = sp.velocity.y();
  if (sp.mode.x == StabMode::absolute) {
    velocity_setpoint.x() = run_pid(position_[0], state_body_x, setpoint_body_x);
  } else if (!sp.velocity_body) {
    velocity_setpoint.x() = vx * c + vy * s;
  }
  if (sp.mode.y == StabMode::absolute) {
    velocity_setpoint.y() = run_pid(position_[1], state_body_y, setpoint_body_y);
  } else if (!sp.velocity_body) {
    velocity_setpoint.y() = vy * c - vx * s;
  }
  if (sp.mode.z == StabMode::absolute) {
    velocity_setpoint.z() = run_pid(position_[2], state.position.z(), sp.position.z());
  }
  velocity_controller(velocity_setpoint, state);
}

void ControllerPid::velocity_controller(const Eigen::Vector3f& velocity_setpoint,
                                        const State& state) {
  const PidControllerParams& p = params_;
  velocity_[0].set_output_limit(p.pitch_limit * p.rp_limit_overhead);
  velocity_[1].set_output_limit(p.roll_limit * p.rp_limit_overhead);
  velocity_[2].set_output_limit(half_thrust_range / p.thrust_scale);  // the whole thrust range

  const float yaw = radians(state.attitude.yaw);
  const float c = std::cos(yaw);
  const float s = std::sin(yaw);
  const float body_vx = state.velocity.x() * c + state.velocity.y() * s;
  const float body_vy = -state.velocity.x() * s + state.velocity.y() * c;

  // Legacy signs: +x needs a negative (nose-down) pitch, +y a negative roll.
  attitude_desired_.pitch = -run_pid(velocity_[0], body_vx, velocity_setpoint.x());
  attitude_desired_.roll = -run_pid(velocity_[1], body_vy, velocity_setpoint.y());
  attitude_desired_.roll = constrain(attitude_desired_.roll, -p.roll_limit, p.roll_limit);
  attitude_desired_.pitch = constrain(attitude_desired_.pitch, -p.pitch_limit, p.pitch_limit);

  const float thrust_raw = run_pid(velocity_[2], state.velocity.z(), velocity_setpoint.z());
  float thrust = thrust_raw * p.thrust_scale + static_cast<float>(p.thrust_base);
  if (thrust < static_cast<float>(p.thrust_min)) thrust = static_cast<float>(p.thrust_min);
  actuator_thrust_ = constrain(thrust, 0.0f, uint16_max);
}

Control ControllerPid::update(const Setpoint& sp, const State& state, const SensorData& sensors,
                              StabilizerStep step) {
  const bool attitude_step = rate_do_execute(attitude_rate, step);
  if (attitude_step) {
    if (sp.mode.yaw == StabMode::velocity) {
      // A yaw-rate setpoint moves the desired yaw; it is not a rate command.
      attitude_desired_.yaw = cap_angle(attitude_desired_.yaw + sp.attitude_rate.yaw * attitude_dt);
      const float max_delta = params_.yaw_max_delta;
      if (max_delta != 0.0f) {
        const float delta = cap_angle(attitude_desired_.yaw - state.attitude.yaw);
        if (delta > max_delta) {
          attitude_desired_.yaw = state.attitude.yaw + max_delta;
        } else if (delta < -max_delta) {
          attitude_desired_.yaw = state.attitude.yaw - max_delta;
        }
      }
    } else if (sp.mode.yaw == StabMode::absolute) {
      attitude_desired_.yaw = sp.attitude.yaw;
    } else if (sp.mode.quat == StabMode::absolute) {
      attitude_desired_.yaw = quaternion_yaw_deg(sp.attitude_quaternion);
    }
    attitude_desired_.yaw = cap_angle(attitude_desired_.yaw);
  }

  if (rate_do_execute(position_rate, step)) position_controller(sp, state);

  if (attitude_step) {
    // Manual axes override what the position loop produced.
    if (sp.mode.z == StabMode::disable) actuator_thrust_ = sp.thrust;
    if (sp.mode.x == StabMode::disable || sp.mode.y == StabMode::disable) {
      attitude_desired_.roll = sp.attitude.roll;
      attitude_desired_.pitch = sp.attitude.pitch;
    }

    attitude_[0].set_desired(attitude_desired_.roll);
    rate_desired_.roll = attitude_[0].update(state.attitude.roll);
    attitude_[1].set_desired(attitude_desired_.pitch);
    rate_desired_.pitch = attitude_[1].update(state.attitude.pitch);
    // Yaw: the error is wrapped once into [-180, 180], but the PID's derivative still sees
    // the raw yaw, so a measurement crossing +-180 kicks it for one step (firmware as is).
    float yaw_error = attitude_desired_.yaw - state.attitude.yaw;
    if (yaw_error > 180.0f) {
      yaw_error -= 360.0f;
    } else if (yaw_error < -180.0f) {
      yaw_error += 360.0f;
    }
    attitude_[2].set_error(yaw_error);
    rate_desired_.yaw = attitude_[2].update(state.attitude.yaw, false);

    // Rate mode: the setpoint's rate replaces the attitude loop, whose PID is reset so it
    // does not wind up while unused.
    if (sp.mode.roll == StabMode::velocity) {
      rate_desired_.roll = sp.attitude_rate.roll;
      attitude_[0].reset();
    }
    if (sp.mode.pitch == StabMode::velocity) {
      rate_desired_.pitch = sp.attitude_rate.pitch;
      attitude_[1].reset();
    }

    // The gyro is right-handed; the legacy pitch rate is its negative.
    rate_[0].set_desired(rate_desired_.roll);
    control_.roll = to_int16_command(rate_[0].update(sensors.gyro.x()), int16_command_limit);
    rate_[1].set_desired(rate_desired_.pitch);
    control_.pitch = to_int16_command(rate_[1].update(-sensors.gyro.y()), int16_command_limit);
    rate_[2].set_desired(rate_desired_.yaw);
    const std::int16_t yaw_out =
        to_int16_command(rate_[2].update(sensors.gyro.z()), int16_command_limit);
    control_.yaw = static_cast<std::int16_t>(-yaw_out);
  }

  control_.thrust = actuator_thrust_;
  if (control_.thrust == 0.0f) {
    // Motors off: nothing may accumulate, and yaw restarts from where the drone points.
    control_ = Control{};
    reset_all();
    attitude_desired_.yaw = state.attitude.yaw;
  }
  return control_;
}

}  // namespace flockd::sim
