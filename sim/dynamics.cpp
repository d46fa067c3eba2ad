#include "sim/dynamics.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace flockd::sim {

namespace {

constexpr double pi = 3.14159265358979323846;
// Ground contact: a net upward acceleration below this is numerical noise, not lift-off.
constexpr double liftoff_threshold = 1e-9;  // m/s^2
// Longest time one step() call advances: keeps the nanosecond count far from overflow.
constexpr double max_step_call = 1e6;  // s

double wrap_angle(double a) {
  a = std::remainder(a, 2.0 * pi);  // [-pi, pi]
  return a <= -pi ? a + 2.0 * pi : a;
}

bool finite(const Eigen::Vector3d& v) {
  return v.allFinite();
}

bool finite(const SimSetpoint& sp) {
  return finite(sp.position) && finite(sp.velocity) && finite(sp.acceleration) &&
         std::isfinite(sp.yaw) && std::isfinite(sp.yaw_rate);
}

// Uniform in [0, 1) with 53 random bits: fixed by the standard, unlike the distributions.
double uniform01(std::mt19937_64& rng) {
  return static_cast<double>(rng() >> 11) * 0x1p-53;
}

// Box-Muller: two independent standard normals, bit-identical on every standard library.
std::pair<double, double> normal_pair(std::mt19937_64& rng) {
  const double u1 = 1.0 - uniform01(rng);  // (0, 1]: log is finite
  const double u2 = uniform01(rng);
  const double r = std::sqrt(-2.0 * std::log(u1));
  return {r * std::cos(2.0 * pi * u2), r * std::sin(2.0 * pi * u2)};
}

// World -> body: yaw, then pitch about the new y, then roll about the new x (ZYX Euler).
Eigen::Quaterniond attitude_of(double yaw, const Eigen::Vector2d& tilt) {
  return Eigen::Quaterniond(Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()) *
                            Eigen::AngleAxisd(tilt.y(), Eigen::Vector3d::UnitY()) *
                            Eigen::AngleAxisd(tilt.x(), Eigen::Vector3d::UnitX()));
}

void check(bool ok, const char* what) {
  if (!ok) throw std::invalid_argument(what);
}

void validate(const SimDynamicsParams& p) {
  check(std::isfinite(p.mass) && p.mass > 0.0, "sim dynamics: mass must be > 0");
  check(std::isfinite(p.max_thrust_to_weight) && p.max_thrust_to_weight > 0.0,
        "sim dynamics: max_thrust_to_weight must be > 0");
  check(std::isfinite(p.min_thrust_to_weight) && p.min_thrust_to_weight >= 0.0 &&
            p.min_thrust_to_weight <= p.max_thrust_to_weight,
        "sim dynamics: min_thrust_to_weight must be in [0, max_thrust_to_weight]");
  check(std::isfinite(p.max_tilt) && p.max_tilt > 0.0 && p.max_tilt < pi / 2.0,
        "sim dynamics: max_tilt must be in (0, pi/2)");
  check(std::isfinite(p.drag) && p.drag >= 0.0, "sim dynamics: drag must be >= 0");
  for (const SimPidGains* g : {&p.position_xy, &p.position_z, &p.velocity_xy, &p.velocity_z}) {
    check(std::isfinite(g->kp) && std::isfinite(g->ki) && std::isfinite(g->kd) && g->kp >= 0.0 &&
              g->ki >= 0.0 && g->kd >= 0.0,
          "sim dynamics: PID gains must be finite and >= 0");
  }
  check(std::isfinite(p.max_velocity_xy) && p.max_velocity_xy > 0.0 &&
            std::isfinite(p.max_velocity_z) && p.max_velocity_z > 0.0,
        "sim dynamics: velocity limits must be > 0");
  check(std::isfinite(p.attitude_time_constant) && p.attitude_time_constant >= 0.0 &&
            std::isfinite(p.yaw_time_constant) && p.yaw_time_constant > 0.0,
        "sim dynamics: time constants must be >= 0 (yaw: > 0)");
  check(std::isfinite(p.max_yaw_rate) && p.max_yaw_rate > 0.0,
        "sim dynamics: max_yaw_rate must be > 0");
  check(std::isfinite(p.physics_step) && p.physics_step >= 1e-6 && p.physics_step <= 0.01,
        "sim dynamics: physics_step must be in [1 us, 10 ms]");
  check(std::isfinite(p.position_loop_rate) && p.position_loop_rate > 0.0 &&
            p.position_loop_rate * p.physics_step <= 1.0,
        "sim dynamics: position_loop_rate must be > 0 and at most 1 / physics_step");
  check(std::isfinite(p.position_noise_std) && p.position_noise_std >= 0.0,
        "sim dynamics: position_noise_std must be >= 0");
}

// Integrator with its contribution ki * integral held within +-limit (anti-windup: the
// firmware's own limit, 5000, never binds, so a saturated loop would wind up for seconds).
double integrate_clamped(double integral, double error, double dt, double ki, double limit) {
  integral += error * dt;
  if (ki > 0.0) integral = std::clamp(integral, -limit / ki, limit / ki);
  return integral;
}

}  // namespace

std::string_view to_string(SimSetpoint::Kind k) {
  switch (k) {
    case SimSetpoint::Kind::none:
      return "none";
    case SimSetpoint::Kind::stop:
      return "stop";
    case SimSetpoint::Kind::position:
      return "position";
    case SimSetpoint::Kind::full_state:
      return "full_state";
    case SimSetpoint::Kind::velocity:
      return "velocity";
    case SimSetpoint::Kind::level:
      return "level";
  }
  return "unknown";
}

SimulatedDynamics::SimulatedDynamics(SimDynamicsParams params, std::uint64_t seed)
    : params_(params), rng_(seed) {
  validate(params_);
  step_ns_ = std::llround(params_.physics_step * 1e9);
  ticks_per_control_ = std::max<std::int64_t>(
      1, std::llround(1.0 / (params_.position_loop_rate * params_.physics_step)));
  reset(Eigen::Vector3d::Zero(), 0.0);
  draw_noise();
}

void SimulatedDynamics::reset(const Eigen::Vector3d& position, double yaw) {
  state_ = SimVehicleState{};
  state_.position = finite(position) ? position : Eigen::Vector3d::Zero();
  state_.position.z() = std::max(0.0, state_.position.z());
  state_.yaw = std::isfinite(yaw) ? wrap_angle(yaw) : 0.0;
  state_.attitude = attitude_of(state_.yaw, state_.tilt);
  state_.on_ground = state_.position.z() == 0.0;
  setpoint_ = SimSetpoint{};
  clear_controller();
}

void SimulatedDynamics::command(const SimSetpoint& sp) {
  // A non-finite setpoint would poison the integrators for good: keep the previous one.
  if (state_.killed || !finite(sp)) return;
  setpoint_ = sp;
}

void SimulatedDynamics::kill() {
  state_.killed = true;
  state_.motors_on = false;
  state_.thrust = 0.0;
  setpoint_ = SimSetpoint{};
  clear_controller();
}

void SimulatedDynamics::knock_over(double roll) {
  if (!std::isfinite(roll)) return;
  state_.knocked_over = roll != 0.0;
  state_.position.z() = 0.0;
  state_.velocity.setZero();
  state_.acceleration.setZero();
  state_.yaw_rate = 0.0;
  state_.on_ground = true;
  state_.tilt = Eigen::Vector2d(roll, 0.0);
  state_.attitude = attitude_of(state_.yaw, state_.tilt);
}

double SimulatedDynamics::time() const {
  return static_cast<double>(ticks_) * static_cast<double>(step_ns_) * 1e-9;
}

void SimulatedDynamics::step(double dt) {
  if (!std::isfinite(dt) || dt <= 0.0) return;
  pending_ns_ += std::llround(std::min(dt, max_step_call) * 1e9);
  while (pending_ns_ >= step_ns_) {
    pending_ns_ -= step_ns_;
    tick();
  }
}

void SimulatedDynamics::clear_controller() {
  position_mode_active_ = false;
  position_integral_.setZero();
  velocity_integral_.setZero();
  have_previous_ = false;
  tilt_command_.setZero();
  thrust_command_ = 0.0;
  yaw_target_ = state_.yaw;
  yaw_rate_command_ = 0.0;
  yaw_holds_target_ = true;
}

void SimulatedDynamics::draw_noise() {
  const auto [a, b] = normal_pair(rng_);
  const auto [c, unused] = normal_pair(rng_);
  (void)unused;
  noise_ = params_.position_noise_std * Eigen::Vector3d(a, b, c);
}

void SimulatedDynamics::tick() {
  if (ticks_ % ticks_per_control_ == 0) {
    run_controller();
    draw_noise();
  }
  integrate();
  ++ticks_;
}

void SimulatedDynamics::run_controller() {
  using Kind = SimSetpoint::Kind;
  const SimDynamicsParams& p = params_;
  const double dt = static_cast<double>(ticks_per_control_ * step_ns_) * 1e-9;
  const Kind kind = state_.killed ? Kind::none : setpoint_.kind;

  if (kind == Kind::none || kind == Kind::stop) {
    // The firmware resets its PIDs whenever the thrust is zero.
    state_.motors_on = false;
    clear_controller();
    return;
  }
  state_.motors_on = true;

  const Eigen::Vector3d& pos = state_.position;
  const Eigen::Vector3d& vel = state_.velocity;
  const Eigen::Vector3d pos_rate =
      have_previous_ ? Eigen::Vector3d((pos - previous_position_) / dt) : Eigen::Vector3d::Zero();
  const Eigen::Vector3d vel_rate =
      have_previous_ ? Eigen::Vector3d((vel - previous_velocity_) / dt) : Eigen::Vector3d::Zero();
  previous_position_ = pos;
  previous_velocity_ = vel;
  have_previous_ = true;

  // Resting on the floor is no error to integrate (a landing setpoint a little below the
  // floor would otherwise wind the integrators up for good).
  const bool integrating = !state_.on_ground;

  // Level-out (supervisorOverrideSetpoint): x and y are modeDisable, so their position
  // PIDs do not run and controller_pid.c replaces the velocity loop's roll and pitch by the
  // setpoint's 0; z keeps the position mode of the setpoint it replaced.
  const bool level = kind == Kind::level;
  const int first_position_axis = level ? 2 : 0;

  // Position loop -> velocity command.
  Eigen::Vector3d velocity_command = Eigen::Vector3d::Zero();
  if (kind == Kind::position || kind == Kind::full_state || level) {
    if (!position_mode_active_) {
      position_integral_.setZero();
      position_mode_active_ = true;
    }
    const Eigen::Vector3d error = setpoint_.position - pos;
    for (int i = first_position_axis; i < 3; ++i) {
      const SimPidGains& g = i < 2 ? p.position_xy : p.position_z;
      const double limit = i < 2 ? p.max_velocity_xy : p.max_velocity_z;
      const double unsaturated = g.kp * error[i] - g.kd * pos_rate[i];
      if (integrating && (std::abs(unsaturated) < limit || unsaturated * error[i] < 0.0)) {
        position_integral_[i] = integrate_clamped(position_integral_[i], error[i], dt, g.ki, limit);
      }
      const double out = unsaturated + g.ki * position_integral_[i];
      velocity_command[i] = std::clamp(out, -limit, limit);
    }
    // Feed-forward after the limit, so a full-state trajectory may fly faster than 1 m/s.
    // (The stock PID controller ignores the full-state velocity; Mellinger and Lee use it.)
    if (kind == Kind::full_state) velocity_command += setpoint_.velocity;
    if (level) {
      // Yaw in velocity mode at rate 0: the firmware's desired yaw stays where it was, the
      // last absolute yaw, or where the rate had taken it (about the current yaw).
      if (!yaw_holds_target_) yaw_target_ = state_.yaw;
      yaw_rate_command_ = 0.0;
    } else {
      yaw_target_ = wrap_angle(setpoint_.yaw);
      yaw_rate_command_ = kind == Kind::full_state ? setpoint_.yaw_rate : 0.0;
    }
    yaw_holds_target_ = true;
  } else {  // velocity
    position_mode_active_ = false;
    velocity_command = setpoint_.velocity;
    yaw_holds_target_ = false;
    yaw_rate_command_ = setpoint_.yaw_rate;
  }

  // Velocity loop -> acceleration command.
  const double max_horizontal_accel = SimDynamicsParams::gravity * std::tan(p.max_tilt);
  const Eigen::Vector3d velocity_error = velocity_command - vel;
  const Eigen::Vector3d integral_before = velocity_integral_;
  Eigen::Vector3d accel_command;
  for (int i = 0; i < 3; ++i) {
    if (level && i < 2) {
      // Roll and pitch commanded to 0: no horizontal force, so the tilt command below is 0.
      // The xy integrators are held, so they neither act nor wind up. (The firmware's
      // velocity x/y PIDs keep running on the setpoint's velocity and only their output is
      // overwritten, so a real drone resumes with whatever they accumulated.)
      accel_command[i] = 0.0;
      continue;
    }
    const SimPidGains& g = i < 2 ? p.velocity_xy : p.velocity_z;
    const double limit = i < 2 ? max_horizontal_accel : SimDynamicsParams::gravity;
    if (integrating) {
      velocity_integral_[i] =
          integrate_clamped(velocity_integral_[i], velocity_error[i], dt, g.ki, limit);
    }
    accel_command[i] = g.kp * velocity_error[i] + g.ki * velocity_integral_[i] - g.kd * vel_rate[i];
  }
  if (kind == Kind::full_state) accel_command += setpoint_.acceleration;

  // Acceleration -> thrust vector, expressed in the yaw frame (the firmware's body-yaw
  // aligned axes), then roll and pitch each within the limit. The thrust keeps the
  // vertical component: height comes before horizontal acceleration, as in the firmware.
  const Eigen::Vector3d force =
      p.mass * (accel_command + SimDynamicsParams::gravity * Eigen::Vector3d::UnitZ());
  const double c = std::cos(state_.yaw);
  const double s = std::sin(state_.yaw);
  const double fx = c * force.x() + s * force.y();
  const double fy = -s * force.x() + c * force.y();
  const double weight = p.mass * SimDynamicsParams::gravity;
  const double fz = std::max(force.z(), 1e-3 * weight);  // never command upside down
  const double raw_pitch = std::atan2(fx, fz);
  const double raw_roll = std::atan2(-fy, std::hypot(fx, fz));
  const double pitch = std::clamp(raw_pitch, -p.max_tilt, p.max_tilt);
  const double roll = std::clamp(raw_roll, -p.max_tilt, p.max_tilt);
  const double raw_thrust = fz / (std::cos(roll) * std::cos(pitch));
  const double thrust =
      std::clamp(raw_thrust, p.min_thrust_to_weight * weight, p.max_thrust_to_weight * weight);
  tilt_command_ = Eigen::Vector2d(roll, pitch);
  thrust_command_ = thrust;

  // Conditional integration: a saturated axis does not integrate, or a long saturation
  // (a push beyond the tilt limit, a climb at full thrust) winds the integrator up and it
  // takes tens of seconds to unwind at these small ki.
  if (pitch != raw_pitch || roll != raw_roll) {
    velocity_integral_.head<2>() = integral_before.head<2>();
  }
  if (thrust != raw_thrust || force.z() != fz) velocity_integral_.z() = integral_before.z();
}

void SimulatedDynamics::integrate() {
  const SimDynamicsParams& p = params_;
  const double dt = static_cast<double>(step_ns_) * 1e-9;
  SimVehicleState& st = state_;

  // Yaw: a first-order lag towards the target (plus feed-forward), or the commanded rate.
  double yaw_rate = 0.0;
  if (st.motors_on) {
    yaw_rate = yaw_rate_command_;
    if (yaw_holds_target_) yaw_rate += wrap_angle(yaw_target_ - st.yaw) / p.yaw_time_constant;
    yaw_rate = std::clamp(yaw_rate, -p.max_yaw_rate, p.max_yaw_rate);
  }

  // Attitude loop as a first-order lag (exact discretisation: stable for any step).
  const Eigen::Vector2d tilt_target = st.motors_on ? tilt_command_ : Eigen::Vector2d::Zero();
  const double blend =
      p.attitude_time_constant > 0.0 ? 1.0 - std::exp(-dt / p.attitude_time_constant) : 1.0;
  st.thrust = st.motors_on ? thrust_command_ : 0.0;
  if (st.knocked_over) return;  // pinned to the floor at its tilt (knock_over)

  if (st.on_ground) {
    // Resting on the floor: only a net upward force lifts it off.
    const Eigen::Vector2d tilt = st.tilt + blend * (tilt_target - st.tilt);
    const Eigen::Vector3d up = attitude_of(st.yaw, tilt) * Eigen::Vector3d::UnitZ();
    const double lift = st.thrust / p.mass * up.z() - SimDynamicsParams::gravity;
    if (lift <= liftoff_threshold) {
      st.tilt = tilt;
      st.velocity.setZero();
      st.acceleration.setZero();
      st.yaw_rate = 0.0;
      st.attitude = attitude_of(st.yaw, st.tilt);
      return;
    }
    st.on_ground = false;
  }

  st.yaw_rate = yaw_rate;
  st.yaw = wrap_angle(st.yaw + yaw_rate * dt);
  st.tilt += blend * (tilt_target - st.tilt);
  st.attitude = attitude_of(st.yaw, st.tilt);

  const Eigen::Vector3d body_z = st.attitude * Eigen::Vector3d::UnitZ();
  st.acceleration = st.thrust / p.mass * body_z -
                    SimDynamicsParams::gravity * Eigen::Vector3d::UnitZ() - p.drag * st.velocity;
  // Semi-implicit Euler: velocity first, then position with the new velocity.
  st.velocity += st.acceleration * dt;
  st.position += st.velocity * dt;

  if (st.position.z() <= 0.0) {
    // Touch-down (or a crash): no bounce, no slide.
    st.position.z() = 0.0;
    st.velocity.setZero();
    st.acceleration.setZero();
    st.yaw_rate = 0.0;
    st.on_ground = true;
  }
}

}  // namespace flockd::sim
