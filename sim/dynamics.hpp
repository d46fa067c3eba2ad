#pragma once
// Flight dynamics of a simulated Crazyflie: a point mass with thrust and tilt limits, flown
// by a model of the firmware's default cascaded PID position controller
// (src/modules/src/controller/position_controller_pid.c in bitcraze/crazyflie-firmware,
// gains from src/platform/interface/platform_defaults_cf2.h). Good enough for the ground
// station to see what it sees from a real drone: position-only setpoints lag by v / kp
// (0.25 m at 0.5 m/s), full-state setpoints with feed-forward track within centimetres,
// and a stop or a kill drops the drone to the floor.
//
// The level setpoint models what the firmware's supervisor hands that controller when the
// setpoints stop (src/modules/src/supervisor.c, supervisorOverrideSetpoint, state
// WarningLevelOut): x and y modeDisable, roll and pitch absolute 0, yaw in velocity mode at
// rate 0, z left as the last setpoint had it. src/modules/src/controller/controller_pid.c
// then takes roll and pitch from the setpoint (0) instead of the velocity loop, freezes its
// desired yaw (a rate of 0 adds nothing to it), and keeps the thrust of
// position_controller_pid.c's z loops. So the drone levels, holds its height and yaw, and
// coasts horizontally, slowed by drag alone. There the firmware's velocity x/y PIDs go on
// integrating, unused; here their integrators are held.
//
// Not the firmware line by line: the velocity loop outputs an acceleration (the firmware's
// degrees and PWM units converted at hover, see SimDynamicsParams), the attitude loop is a
// first-order lag, the thrust is tilt-compensated, and the integrators have anti-windup
// (bounded, held while their loop saturates or the drone rests on the floor) where the
// firmware's effectively have none. Full-state velocity and acceleration are fed forward
// as the issue asks; the stock PID controller would ignore them (Mellinger and Lee use
// them), so on a real drone this tracking needs one of those controllers.
//
// Deterministic: physics runs in fixed ticks (1 ms by default) whatever slices of time
// step() is given, and the estimate noise comes from a seeded generator.

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <random>
#include <string_view>

namespace flockd::sim {

// What the commander hands the controller.
struct SimSetpoint {
  // none: no setpoint (or timed out); stop: the stop setpoint. Both cut the motors.
  // level: roll and pitch 0, yaw held (rate 0), z held at position.z() by the position-z
  // and velocity-z loops exactly as for a position setpoint; x and y are not controlled
  // (the supervisor's level-out, see above). Its velocity, acceleration, yaw and yaw_rate
  // are not used.
  enum class Kind { none, stop, position, full_state, velocity, level };
  Kind kind = Kind::none;
  Eigen::Vector3d position = Eigen::Vector3d::Zero();      // world, m
  Eigen::Vector3d velocity = Eigen::Vector3d::Zero();      // world, m/s
  Eigen::Vector3d acceleration = Eigen::Vector3d::Zero();  // world, m/s^2
  double yaw = 0.0;                                        // rad (position, full_state)
  double yaw_rate = 0.0;  // rad/s (velocity: the command; full_state: feed-forward)
};
std::string_view to_string(SimSetpoint::Kind k);

// Gains of one PID axis, in the units of the loop they sit in (see SimDynamicsParams).
struct SimPidGains {
  double kp = 0.0;
  double ki = 0.0;
  double kd = 0.0;  // on the measurement (no kick on setpoint steps)
};

// Defaults: a Crazyflie 2.1 (27 g) with the firmware's PID defaults for the cf2 platform.
struct SimDynamicsParams {
  static constexpr double gravity = 9.81;  // m/s^2, as the firmware's GRAVITY_MAGNITUDE
  static constexpr double deg = 3.14159265358979323846 / 180.0;
  // The firmware's hover thrust (PID_VEL_THRUST_BASE, PWM units): converts its z velocity
  // gains from PWM to m/s^2, assuming thrust linear in PWM (what battery compensation aims
  // at).
  static constexpr double firmware_thrust_base = 36000.0;

  double mass = 0.027;  // kg, Crazyflie 2.1 with battery
  // 4 x THRUST_MAX (0.1125 N per motor, platform_defaults_cf2.h) over the weight: 1.70.
  double max_thrust_to_weight = 4.0 * 0.1125 / (0.027 * gravity);
  // PID_VEL_THRUST_MIN / PID_VEL_THRUST_BASE = 20000 / 36000: the firmware never commands
  // less while flying, which bounds how fast it can sink.
  double min_thrust_to_weight = 20000.0 / firmware_thrust_base;
  // PID_VEL_ROLL_MAX / PID_VEL_PITCH_MAX: the velocity loop clamps roll and pitch each to
  // 20 degrees (so the total tilt reaches ~27 degrees on a diagonal).
  double max_tilt = 20.0 * deg;  // rad, per axis
  // Linear drag as acceleration per velocity (1/s); rotor drag of a Crazyflie is of this
  // order (Foerster 2015). Not identified here: it gives the velocity integrators the
  // steady load they see in flight.
  double drag = 0.1;

  // Position loop (PID_POS_*): position error (m) -> velocity command (m/s).
  SimPidGains position_xy{2.0, 0.0, 0.0};
  SimPidGains position_z{2.0, 0.5, 0.0};
  // PID_POS_VEL_{X,Y,Z}_MAX = 1 m/s, times the firmware's velMaxOverhead 1.1.
  double max_velocity_xy = 1.1;  // m/s, per axis
  double max_velocity_z = 1.1;   // m/s
  // Velocity loop: velocity error (m/s) -> acceleration command (m/s^2). The firmware's xy
  // loop outputs degrees of tilt (PID_VEL_X_KP 25, KI 1): at small angles a = g * angle.
  // Its z loop outputs PWM / 1000 (PID_VEL_Z_KP 25, KI 15): 1000 PWM = g / 36 at hover.
  SimPidGains velocity_xy{gravity * 25.0 * deg, gravity * 1.0 * deg, 0.0};
  SimPidGains velocity_z{gravity * 25.0 * 1000.0 / firmware_thrust_base,
                         gravity * 15.0 * 1000.0 / firmware_thrust_base, 0.0};

  // Attitude loop as a first-order lag: the firmware's angle gain (PID_ROLL_KP 6, deg/s
  // per deg) over a much faster rate loop gives a time constant of about 1/6 s.
  double attitude_time_constant = 1.0 / 6.0;  // s
  // Yaw follows its setpoint with a first-order lag (PID_YAW_KP 6) and a rate limit.
  double yaw_time_constant = 1.0 / 6.0;  // s
  double max_yaw_rate = 360.0 * deg;     // rad/s

  double position_loop_rate = 100.0;  // Hz (firmware POSITION_RATE)
  double physics_step = 0.001;        // s (firmware main loop 1 kHz, attitude 500 Hz)

  // On the *estimate* reported to the ground, per axis, white at the position loop rate;
  // the controller flies the true state.
  double position_noise_std = 0.002;  // m
};

struct SimVehicleState {
  Eigen::Vector3d position = Eigen::Vector3d::Zero();      // world, m
  Eigen::Vector3d velocity = Eigen::Vector3d::Zero();      // world, m/s
  Eigen::Vector3d acceleration = Eigen::Vector3d::Zero();  // world, m/s^2 (0 on the ground)
  double yaw = 0.0;                                        // rad, in (-pi, pi]
  double yaw_rate = 0.0;                                   // rad/s
  // Roll and pitch (rad), ZYX Euler angles after yaw: positive pitch tilts the thrust
  // towards the yaw frame's +x, positive roll towards its -y. Each within max_tilt, unless
  // knocked over.
  Eigen::Vector2d tilt = Eigen::Vector2d::Zero();
  Eigen::Quaterniond attitude = Eigen::Quaterniond::Identity();  // the same, as a rotation
  double thrust = 0.0;  // N, along the body z axis; 0 with the motors off
  bool motors_on = false;
  bool on_ground = true;
  bool killed = false;        // kill() latched until reset()
  bool knocked_over = false;  // lying on the floor at its tilt, see knock_over()
};

class SimulatedDynamics {
 public:
  // Throws std::invalid_argument on non-physical parameters (a start-up error).
  SimulatedDynamics(SimDynamicsParams params, std::uint64_t seed);

  // At rest, motors off, no setpoint, integrators cleared; z is clamped to >= 0 and the
  // drone is on the ground when z == 0 (above it, it falls). The noise sequence goes on.
  void reset(const Eigen::Vector3d& position, double yaw);
  // Latest setpoint wins; read by the controller at its next tick. Ignored once killed.
  void command(const SimSetpoint& sp);
  // Advances physics and controller by dt seconds in whole physics steps; a remainder
  // shorter than a step is carried over to the next call, so the result does not depend
  // on how time is sliced. dt <= 0 or not finite: nothing happens; at most 1e6 s a call.
  void step(double dt);

  const SimVehicleState& state() const { return state_; }
  const SimDynamicsParams& params() const { return params_; }
  const SimSetpoint& setpoint() const { return setpoint_; }
  double time() const;  // s simulated since construction (whole physics steps)

  // Position plus noise, as a log of stateEstimate.x/y/z would say. A new noise sample is
  // drawn at each position loop tick; deterministic from the seed.
  Eigen::Vector3d estimate() const { return state_.position + noise_; }

  // Motors off now (emergency stop, crash): falls under gravity to z = 0 and stays there,
  // whatever is commanded, until reset().
  void kill();

  // A collision leaves it lying on the floor, rolled by `roll` (pi/2 on its side, pi upside
  // down), where it stays whatever the motors do: the propellers push it against the floor.
  // The controller runs on (the supervisor's tumble check is what stops the motors). A roll
  // of 0 sets it back upright, at rest.
  void knock_over(double roll);

 private:
  void tick();
  void run_controller();
  void integrate();
  void clear_controller();
  void draw_noise();

  SimDynamicsParams params_;
  std::mt19937_64 rng_;
  SimVehicleState state_;
  SimSetpoint setpoint_;
  Eigen::Vector3d noise_ = Eigen::Vector3d::Zero();

  // Controller state.
  bool position_mode_active_ = false;  // position integrators are live
  Eigen::Vector3d position_integral_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d velocity_integral_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d previous_position_ = Eigen::Vector3d::Zero();
  Eigen::Vector3d previous_velocity_ = Eigen::Vector3d::Zero();
  bool have_previous_ = false;
  Eigen::Vector2d tilt_command_ = Eigen::Vector2d::Zero();
  double thrust_command_ = 0.0;    // N
  double yaw_target_ = 0.0;        // rad
  double yaw_rate_command_ = 0.0;  // rad/s: the velocity setpoint's, or feed-forward
  bool yaw_holds_target_ = true;   // false: yaw follows the rate alone

  // Time in whole physics steps, and what step() has not yet turned into one.
  std::int64_t step_ns_ = 0;
  std::int64_t ticks_ = 0;
  std::int64_t pending_ns_ = 0;
  std::int64_t ticks_per_control_ = 10;
};

}  // namespace flockd::sim
