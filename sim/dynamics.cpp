#include "sim/dynamics.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "sim/controller/power_distribution.hpp"
#include "sim/seeded_normal.hpp"

namespace flockd::sim {

namespace {

constexpr double pi = 3.14159265358979323846;
// Ground contact: a net upward acceleration below this is numerical noise, not lift-off.
constexpr double liftoff_threshold = 1e-9;  // m/s^2
// Longest time one step() call advances: keeps the nanosecond count far from overflow.
constexpr double max_step_call = 1e6;  // s
constexpr std::int64_t step_ns = 1'000'000;
constexpr std::int64_t ticks_per_noise_draw = 1000 / SimDynamicsParams::noise_rate;
constexpr std::int64_t ticks_per_prediction = 1000 / SimDynamicsParams::predict_rate;

double wrap_angle(double a) {
  a = std::remainder(a, 2.0 * pi);  // [-pi, pi]
  return a <= -pi ? a + 2.0 * pi : a;
}

bool finite(const Eigen::Vector3d& v) {
  return v.allFinite();
}

bool finite(const SimSetpoint& sp) {
  return finite(sp.position) && finite(sp.velocity) && finite(sp.acceleration) &&
         std::isfinite(sp.yaw) && std::isfinite(sp.yaw_rate) && std::isfinite(sp.roll_rate) &&
         std::isfinite(sp.pitch_rate);
}

// World -> body: yaw, then pitch about the new y, then roll about the new x (ZYX Euler).
Eigen::Quaterniond attitude_of(double yaw, const Eigen::Vector2d& tilt) {
  return Eigen::Quaterniond(Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()) *
                            Eigen::AngleAxisd(tilt.y(), Eigen::Vector3d::UnitY()) *
                            Eigen::AngleAxisd(tilt.x(), Eigen::Vector3d::UnitX()));
}

Eigen::Vector3f to_float(const Eigen::Vector3d& v) {
  return v.cast<float>();
}

void check(bool ok, const char* what) {
  if (!ok) throw std::invalid_argument(what);
}

void validate(const SimDynamicsParams& p) {
  check(std::isfinite(p.mass) && p.mass > 0.0, "sim dynamics: mass must be > 0");
  check(p.inertia.allFinite() && (p.inertia.array() > 0.0).all(),
        "sim dynamics: inertia must be > 0");
  check(std::isfinite(p.arm) && p.arm > 0.0, "sim dynamics: arm must be > 0");
  for (const double c : p.thrust_from_pwm) {
    check(std::isfinite(c) && c >= 0.0, "sim dynamics: thrust coefficients must be >= 0");
  }
  check(p.thrust_from_pwm[1] > 0.0 || p.thrust_from_pwm[2] > 0.0,
        "sim dynamics: thrust must grow with PWM");
  check(std::isfinite(p.torque_per_thrust) && p.torque_per_thrust >= 0.0 &&
            std::isfinite(p.torque_offset) && p.torque_offset >= 0.0,
        "sim dynamics: torque coefficients must be >= 0");
  check(std::isfinite(p.motor_time_constant) && p.motor_time_constant >= 0.0,
        "sim dynamics: motor_time_constant must be >= 0");
  check(std::isfinite(p.drag) && p.drag >= 0.0, "sim dynamics: drag must be >= 0");
  check(std::isfinite(p.position_noise_std) && p.position_noise_std >= 0.0 &&
            std::isfinite(p.accel_noise_std) && p.accel_noise_std >= 0.0 &&
            std::isfinite(p.gyro_noise_deg_s) && p.gyro_noise_deg_s >= 0.0,
        "sim dynamics: noise must be >= 0");
  check(
      std::isfinite(p.positioning_rate) && p.positioning_rate > 0.0 && p.positioning_rate <= 1000.0,
      "sim dynamics: positioning_rate must be in (0, 1000] Hz");
  check(p.position_bias.allFinite(), "sim dynamics: position_bias must be finite");
  check(p.thrust_tilt.allFinite() && p.thrust_tilt.cwiseAbs().maxCoeff() < 0.5,
        "sim dynamics: thrust_tilt must be below 0.5 rad");
  for (const double g : p.motor_gain) {
    check(std::isfinite(g) && g > 0.0, "sim dynamics: motor gains must be > 0");
  }
  check(p.wind.allFinite(), "sim dynamics: wind must be finite");
  check(std::isfinite(p.gust_std) && p.gust_std >= 0.0 && std::isfinite(p.gust_time_constant) &&
            p.gust_time_constant > 0.0,
        "sim dynamics: gusts need std >= 0 and a time constant > 0");
}

// A motor's static thrust at a PWM ratio (Foerster 2015); a stopped motor gives none.
double motor_thrust(const SimDynamicsParams& p, std::uint16_t pwm) {
  if (pwm == 0) return 0.0;
  const double x = pwm;
  return p.thrust_from_pwm[0] + x * (p.thrust_from_pwm[1] + x * p.thrust_from_pwm[2]);
}

// An attitude (body -> world) turned by a body rate w (rad/s) held for dt: the exponential map.
Eigen::Quaterniond turned_by(const Eigen::Quaterniond& q, const Eigen::Vector3d& w, double dt) {
  const double angle = w.norm() * dt;
  if (angle <= 0.0) return q;
  return (q * Eigen::Quaterniond(Eigen::AngleAxisd(angle, w.normalized()))).normalized();
}

}  // namespace

std::string_view to_string(SimDynamicsParams::Firmware f) {
  switch (f) {
    case SimDynamicsParams::Firmware::modelled:
      return "modelled";
    case SimDynamicsParams::Firmware::in_the_loop:
      return "in_the_loop";
  }
  return "?";
}

std::string_view to_string(SimDynamicsParams::EstimateModel m) {
  switch (m) {
    case SimDynamicsParams::EstimateModel::kalman:
      return "kalman";
    case SimDynamicsParams::EstimateModel::truth:
      return "truth";
  }
  return "?";
}

std::string_view to_string(SimDynamicsParams::Positioning p) {
  switch (p) {
    case SimDynamicsParams::Positioning::onboard:
      return "onboard";
    case SimDynamicsParams::Positioning::external:
      return "external";
  }
  return "?";
}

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

Setpoint to_firmware_setpoint(const SimSetpoint& sp) {
  using Kind = SimSetpoint::Kind;
  Setpoint out;
  switch (sp.kind) {
    case Kind::none:
    case Kind::stop:
      break;  // all modes disabled, thrust 0
    case Kind::position:
      out.mode.x = out.mode.y = out.mode.z = StabMode::absolute;
      out.position = to_float(sp.position);
      out.mode.yaw = StabMode::absolute;
      out.attitude.yaw = degrees(static_cast<float>(sp.yaw));
      break;
    case Kind::full_state:
      out.mode.x = out.mode.y = out.mode.z = StabMode::absolute;
      out.position = to_float(sp.position);
      out.velocity = to_float(sp.velocity);
      out.acceleration = to_float(sp.acceleration);
      out.mode.quat = StabMode::absolute;
      out.attitude_quaternion = Eigen::Quaternionf(
          Eigen::AngleAxisf(static_cast<float>(sp.yaw), Eigen::Vector3f::UnitZ()));
      out.attitude_rate.roll = degrees(static_cast<float>(sp.roll_rate));
      out.attitude_rate.pitch = degrees(static_cast<float>(sp.pitch_rate));
      out.attitude_rate.yaw = degrees(static_cast<float>(sp.yaw_rate));
      break;
    case Kind::velocity:
      out.mode.x = out.mode.y = out.mode.z = StabMode::velocity;
      out.velocity = to_float(sp.velocity);
      out.mode.yaw = StabMode::velocity;
      out.attitude_rate.yaw = degrees(static_cast<float>(sp.yaw_rate));
      break;
    case Kind::level:
      out.mode.z = StabMode::absolute;
      out.position = to_float(sp.position);
      out.mode.roll = out.mode.pitch = StabMode::absolute;
      out.mode.yaw = StabMode::velocity;
      break;
  }
  return out;
}

SimulatedDynamics::SimulatedDynamics(SimDynamicsParams params, std::uint64_t seed)
    : params_(params),
      rng_(seed),
      controller_(params_.controller),
      filter_(params_.filter),
      gust_rng_(seed ^ 0x9e3779b97f4a7c15ULL),
      gyro_rng_(seed ^ 0x5851f42d4c957f2dULL) {
  validate(params_);
  thrust_axis_ = Eigen::AngleAxisd(params_.thrust_tilt.y(), Eigen::Vector3d::UnitY()) *
                 Eigen::AngleAxisd(params_.thrust_tilt.x(), Eigen::Vector3d::UnitX()) *
                 Eigen::Vector3d::UnitZ();
  reset(Eigen::Vector3d::Zero(), 0.0);
  // Gusts already blowing: a draw from the process's stationary distribution.
  if (params_.gust_std > 0.0) gust_ = draw_gust();
}

void SimulatedDynamics::reset(const Eigen::Vector3d& position, double yaw) {
  state_ = SimVehicleState{};
  state_.position = finite(position) ? position : Eigen::Vector3d::Zero();
  state_.position.z() = std::max(0.0, state_.position.z());
  state_.yaw = std::isfinite(yaw) ? wrap_angle(yaw) : 0.0;
  state_.attitude = attitude_of(state_.yaw, state_.tilt);
  state_.on_ground = state_.position.z() == 0.0;
  setpoint_ = SimSetpoint{};
  firmware_setpoint_ = to_firmware_setpoint(setpoint_);
  controller_ = Controller(params_.controller);  // a boot: stabilizerInit
  stabilizer_step_ = 1;
  filter_.reset();  // estimatorKalmanInit: from kalman.initialX/Y/Z, not from where it is
  reset_requested_ = false;
  // sensorsBmi088Bmp3xx / sensors_sitl.c: lpf2pInit(1000 Hz, GYRO_LPF_CUTOFF_FREQ 80).
  for (auto& f : gyro_lpf_) f = LowPass2(1000.0f, 80.0f);
  // sensors_bmi088_bmp3xx.c / sensors_sitl.c: lpf2pInit(1000 Hz, ACCEL_LPF_CUTOFF_FREQ 30).
  // The sensors task runs from power-on and the estimator only after the system starts
  // (kalmanTask: systemWaitStart), so its low-pass has settled on the drone at rest.
  const Eigen::Vector3d at_rest =
      state_.attitude.conjugate() * (SimDynamicsParams::gravity * Eigen::Vector3d::UnitZ());
  for (std::size_t i = 0; i < acc_lpf_.size(); ++i) {
    acc_lpf_[i] = LowPass2(1000.0f, 30.0f);
    for (int k = 0; k < 500; ++k)
      acc_lpf_[i].apply(static_cast<float>(at_rest[static_cast<int>(i)]));
  }
  accelerometer_sum_.setZero();
  gyro_sum_.setZero();
  accelerometer_samples_ = 0;
  external_.clear();
}

Eigen::Quaterniond SimulatedDynamics::attitude_estimate() const {
  if (params_.estimate_model == SimDynamicsParams::EstimateModel::truth) return state_.attitude;
  return filter_.attitude();
}

Eigen::Vector3d SimulatedDynamics::attitude_estimate_error() const {
  const Eigen::AngleAxisd turn(state_.attitude.conjugate() * attitude_estimate());
  return turn.angle() * turn.axis();
}

Eigen::Vector3d SimulatedDynamics::estimate() const {
  return params_.estimate_model == SimDynamicsParams::EstimateModel::truth ? state_.position
                                                                           : filter_.position();
}

Eigen::Vector3d SimulatedDynamics::velocity_estimate() const {
  return params_.estimate_model == SimDynamicsParams::EstimateModel::truth ? state_.velocity
                                                                           : filter_.velocity();
}

void SimulatedDynamics::fuse_external_position(const Eigen::Vector3d& position, double std_dev) {
  // The firmware queues measurements (estimatorEnqueue, a queue of 20); more than a loop's
  // worth is not something a radio delivers.
  if (!position.allFinite() || !std::isfinite(std_dev) || std_dev < 0.0) return;
  if (external_.size() < 20) external_.emplace_back(position, std_dev);
}

void SimulatedDynamics::command(const SimSetpoint& sp) {
  // A non-finite setpoint would poison the integrators for good: keep the previous one.
  if (state_.killed || !finite(sp)) return;
  setpoint_ = sp;
  firmware_setpoint_ = to_firmware_setpoint(sp);
}

void SimulatedDynamics::kill() {
  state_.killed = true;
  state_.motors_on = false;
  state_.motor_thrust = {};
  state_.motor_pwm = {};
  state_.thrust = 0.0;
  state_.thrust_command = 0.0;
  setpoint_ = SimSetpoint{};
  firmware_setpoint_ = to_firmware_setpoint(setpoint_);
}

void SimulatedDynamics::knock_over(double roll) {
  if (!std::isfinite(roll)) return;
  state_.knocked_over = roll != 0.0;
  state_.position.z() = 0.0;
  state_.velocity.setZero();
  state_.acceleration.setZero();
  state_.angular_velocity.setZero();
  state_.yaw_rate = 0.0;
  state_.on_ground = true;
  state_.tilt = Eigen::Vector2d(roll, 0.0);
  turn_to(attitude_of(state_.yaw, state_.tilt));
}

void SimulatedDynamics::turn_to(const Eigen::Quaterniond& attitude) {
  filter_.turn(state_.attitude.conjugate() * attitude);
  state_.attitude = attitude;
}

double SimulatedDynamics::time() const {
  return static_cast<double>(ticks_) * static_cast<double>(step_ns) * 1e-9;
}

void SimulatedDynamics::step(double dt) {
  if (!std::isfinite(dt) || dt <= 0.0) return;
  pending_ns_ += std::llround(std::min(dt, max_step_call) * 1e9);
  while (pending_ns_ >= step_ns) {
    pending_ns_ -= step_ns;
    tick();
  }
}

void SimulatedDynamics::step_gusts() {
  if (params_.gust_std <= 0.0) return;
  // Exact discretisation of the Gauss-Markov process over one period.
  constexpr double period = 1.0 / SimDynamicsParams::noise_rate;
  const double keep = std::exp(-period / params_.gust_time_constant);
  const double drive = std::sqrt(1.0 - keep * keep);
  gust_ = keep * gust_ + drive * draw_gust();
}

void SimulatedDynamics::read_accelerometer() {
  const Eigen::Vector3d specific_force =
      state_.attitude.conjugate() *
      (state_.acceleration + SimDynamicsParams::gravity * Eigen::Vector3d::UnitZ());
  for (int i = 0; i < 3; ++i) {
    accelerometer_sum_[i] +=
        acc_lpf_[static_cast<std::size_t>(i)].apply(static_cast<float>(specific_force[i]));
  }
  ++accelerometer_samples_;
}

// One estimator loop (estimator_kalman.c kalmanTask, 1 kHz): the prediction when due (the
// interval's mean filtered accelerometer and gyro, as the sub-samplers give them), the
// process noise, the queued measurements, the finalize, then the bounds.
void SimulatedDynamics::run_estimator() {
  if (params_.estimate_model == SimDynamicsParams::EstimateModel::truth) return;
  if (reset_requested_) {
    reset_requested_ = false;
    filter_.reset();
    accelerometer_sum_.setZero();
    gyro_sum_.setZero();
    accelerometer_samples_ = 0;
  }
  read_accelerometer();
  gyro_sum_ += gyro_deg_s_.cast<double>() * (pi / 180.0);
  if ((ticks_ + 1) % ticks_per_prediction == 0) {
    const double n = accelerometer_samples_;
    const Eigen::Vector3d noise = params_.accel_noise_std * normal3(rng_);
    const double dt = static_cast<double>(ticks_per_prediction) * SimDynamicsParams::physics_step;
    // "Flying" is off the floor here, not supervisorIsFlying's 2 s hysteresis.
    const bool flying = !state_.on_ground && !state_.knocked_over;
    filter_.predict(accelerometer_sum_ / n + noise, gyro_sum_ / n, dt, flying);
    accelerometer_sum_.setZero();
    gyro_sum_.setZero();
    accelerometer_samples_ = 0;
  }
  filter_.add_process_noise(SimDynamicsParams::physics_step);
  if (params_.positioning == SimDynamicsParams::Positioning::onboard) {
    // The measurement's phase: every 1000 / rate ticks, whole ticks (a 300 Hz system
    // measures at 3.33 ms on average: 3 or 4 ticks apart).
    const double per_tick = params_.positioning_rate * SimDynamicsParams::physics_step;
    if (std::floor((ticks_ + 1) * per_tick) > std::floor(ticks_ * per_tick)) {
      const Eigen::Vector3d measured =
          state_.position + params_.position_bias + params_.position_noise_std * normal3(rng_);
      filter_.update_position(measured, params_.position_noise_std);
    }
  }
  for (const auto& [position, std_dev] : external_) filter_.update_position(position, std_dev);
  external_.clear();
  filter_.finalize();
  if (!filter_.within_bounds()) {
    filter_.reset();  // resetEstimation: back to kalman.initialX/Y/Z
    ++estimator_resets_;
  }
}

Eigen::Vector3d SimulatedDynamics::draw_gust() {
  return params_.gust_std * normal3(gust_rng_).cwiseProduct(Eigen::Vector3d(1.0, 1.0, 0.5));
}

void SimulatedDynamics::tick() {
  const bool modelled = params_.firmware == SimDynamicsParams::Firmware::modelled;
  if (modelled) {
    read_gyro();
    run_controller();
  }
  if (ticks_ % ticks_per_noise_draw == 0) step_gusts();
  integrate();
  if (modelled) run_estimator();
  ++ticks_;
}

void SimulatedDynamics::set_motor_pwm(const std::array<std::uint16_t, 4>& pwm) {
  if (params_.firmware != SimDynamicsParams::Firmware::in_the_loop || state_.killed) return;
  state_.motor_pwm = pwm;
  state_.motors_on = std::any_of(pwm.begin(), pwm.end(), [](std::uint16_t m) { return m > 0; });
}

SimulatedDynamics::ImuReading SimulatedDynamics::imu() const {
  const Eigen::Vector3d specific_force =
      state_.acceleration + SimDynamicsParams::gravity * Eigen::Vector3d::UnitZ();
  return {state_.attitude.conjugate() * specific_force / SimDynamicsParams::gravity,
          state_.angular_velocity};
}

// The sensors task: the gyro with the BMI088's noise through the 80 Hz low-pass, what the
// controller and the estimator both read.
void SimulatedDynamics::read_gyro() {
  const Eigen::Vector3d gyro =
      state_.angular_velocity * (180.0 / pi) + params_.gyro_noise_deg_s * normal3(gyro_rng_);
  for (int i = 0; i < 3; ++i) {
    gyro_deg_s_[i] = gyro_lpf_[static_cast<std::size_t>(i)].apply(static_cast<float>(gyro[i]));
  }
}

// stabilizerTask's body: the state (here the truth, in the firmware's units), the
// controller, then powerDistribution and the motors.
void SimulatedDynamics::run_controller() {
  SimVehicleState& st = state_;
  // The estimate, not the truth: what a Crazyflie's controller has to go on.
  const State state = state_from_pose(to_float(estimate()), to_float(velocity_estimate()),
                                      attitude_estimate().cast<float>());
  SensorData sensors;
  sensors.gyro = gyro_deg_s_;
  const Setpoint& sp = st.killed ? Setpoint{} : firmware_setpoint_;
  const Control control = controller_.update(sp, state, sensors, stabilizer_step_++);
  const MotorPwm motors = power_distribution(control);
  st.motor_pwm = st.killed ? std::array<std::uint16_t, 4>{} : motors.pwm;
  st.thrust_command = std::max(0.0f, control.thrust);
  st.motors_on =
      std::any_of(st.motor_pwm.begin(), st.motor_pwm.end(), [](std::uint16_t m) { return m > 0; });
}

void SimulatedDynamics::integrate() {
  const SimDynamicsParams& p = params_;
  constexpr double dt = SimDynamicsParams::physics_step;
  SimVehicleState& st = state_;

  // Motors: a first-order lag towards the static thrust of their PWM (exact discretisation).
  const double blend =
      p.motor_time_constant > 0.0 ? 1.0 - std::exp(-dt / p.motor_time_constant) : 1.0;
  for (std::size_t i = 0; i < 4; ++i) {
    st.motor_thrust[i] +=
        blend * (p.motor_gain[i] * motor_thrust(p, st.motor_pwm[i]) - st.motor_thrust[i]);
  }
  const auto& f = st.motor_thrust;
  st.thrust = f[0] + f[1] + f[2] + f[3];
  if (st.knocked_over) return;  // pinned to the floor at its tilt (knock_over)

  // Torques in the body frame. X configuration, M1 front right, then clockwise seen from
  // above; each motor at (+-a, +-a) with a = arm / sqrt(2). M1 and M3 turn counter-
  // clockwise, so their reaction torque is clockwise (negative z); M2 and M4 the reverse.
  const double a = p.arm / std::sqrt(2.0);
  const auto reaction = [&](double fi) {
    return fi > 0.0 ? p.torque_per_thrust * fi + p.torque_offset : 0.0;
  };
  const Eigen::Vector3d torque(a * (-f[0] - f[1] + f[2] + f[3]), a * (-f[0] + f[1] + f[2] - f[3]),
                               -reaction(f[0]) + reaction(f[1]) - reaction(f[2]) + reaction(f[3]));

  if (st.on_ground) {
    // Resting on the floor, level: only a net upward force lifts it off.
    const double lift = st.thrust / p.mass - SimDynamicsParams::gravity;
    if (lift <= liftoff_threshold) {
      rest_on_ground();
      return;
    }
    st.on_ground = false;
  }

  // Euler's rotation equation, then the attitude by the body rate (exponential map).
  const Eigen::Vector3d& J = p.inertia;
  Eigen::Vector3d& w = st.angular_velocity;
  const Eigen::Vector3d gyroscopic = w.cross(J.cwiseProduct(w));
  w += (torque - gyroscopic).cwiseQuotient(J) * dt;
  st.attitude = turned_by(st.attitude, w, dt);

  const Eigen::Vector3d thrust_axis = st.attitude * thrust_axis_;
  st.acceleration = st.thrust / p.mass * thrust_axis -
                    SimDynamicsParams::gravity * Eigen::Vector3d::UnitZ() -
                    p.drag * (st.velocity - air_velocity());
  // Semi-implicit Euler: velocity first, then position with the new velocity.
  st.velocity += st.acceleration * dt;
  st.position += st.velocity * dt;

  if (st.position.z() <= 0.0) {
    // Touch-down (or a crash): no bounce, no slide.
    st.position.z() = 0.0;
    update_derived();
    st.on_ground = true;
    rest_on_ground();
    return;
  }
  update_derived();
}

void SimulatedDynamics::rest_on_ground() {
  SimVehicleState& st = state_;
  st.velocity.setZero();
  st.acceleration.setZero();
  st.angular_velocity.setZero();
  st.yaw_rate = 0.0;
  st.tilt.setZero();
  turn_to(attitude_of(st.yaw, st.tilt));
}

// Yaw, tilt and yaw rate from the attitude (ZYX Euler, right-handed).
void SimulatedDynamics::update_derived() {
  SimVehicleState& st = state_;
  const Eigen::Quaterniond& q = st.attitude;
  st.yaw = std::atan2(2.0 * (q.w() * q.z() + q.x() * q.y()),
                      1.0 - 2.0 * (q.y() * q.y() + q.z() * q.z()));
  const double pitch = std::asin(std::clamp(2.0 * (q.w() * q.y() - q.x() * q.z()), -1.0, 1.0));
  const double roll = std::atan2(2.0 * (q.w() * q.x() + q.y() * q.z()),
                                 1.0 - 2.0 * (q.x() * q.x() + q.y() * q.y()));
  st.tilt = Eigen::Vector2d(roll, pitch);
  st.yaw_rate = (st.attitude * st.angular_velocity).z();
}

}  // namespace flockd::sim
