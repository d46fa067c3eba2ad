#pragma once
// Flight dynamics of a simulated Crazyflie: a rigid-body quadrotor driven by the four
// motor PWMs of the firmware's power distribution, flown by the firmware's own controllers
// (sim/controller/, docs/controllers.md), selected by stabilizer.controller as the
// firmware selects them.
//
// Sources:
//   - Controllers, mixer and selection: crazyflie-firmware 6a4d2d00 (CrazySim sitl-release),
//     see the files in sim/controller/. The stabilizer loop (src/modules/src/stabilizer.c,
//     stabilizerTask): 1 kHz, the controller stepped with the step counter, its rate
//     gating running attitude at 500 Hz and position at 100 Hz; then controlMotors.
//   - Setpoint modes: src/modules/src/crtp_commander_generic.c (positionDecoder,
//     velocityDecoder, fullStateDecoder) and src/modules/src/supervisor.c
//     (supervisorOverrideSetpoint, WarningLevelOut), see to_firmware_setpoint.
//   - Airframe: Crazyflie 2.x, mass 27 g (CF_MASS), inertia diag(1.66e-5, 1.66e-5, 2.93e-5)
//     kg m^2 and arm 46 mm, motor thrust and torque from PWM: J. Foerster, "System
//     identification of the Crazyflie 2.0 nano quadrocopter", BSc thesis, ETH Zurich, 2015
//     (f = 2.130295e-11 pwm^2 + 1.032633e-6 pwm + 5.484560e-4 N per motor, yaw torque
//     0.005964552 f + 1.563383e-5 N m). At hover (0.0662 N per motor) that is PWM 36344,
//     what the firmware's PID_VEL_THRUST_BASE (36000) assumes.
//
// Simplified: motors are a first-order lag on thrust (no rotor speed state); drag is
// linear in velocity, one coefficient for all axes (Foerster identifies rotor drag
// proportional to the rotor speeds; at hover it is of this order), no blade flapping, no
// ground effect, no battery sag: the firmware compensates the supply voltage
// (motors.c, motorsCompensateBatteryVoltage, CONFIG_ENABLE_THRUST_BAT_COMPENSATED default
// y), so a PWM gives the same thrust until the battery is too low to supply it (about 3 V).
// The floor is a contact without bounce or slide: resting there it stays level until the
// thrust lifts it; touching down stops it. The controller flies the estimate of the
// firmware's Kalman filter (sim/kalman_core.hpp, the whole nine-state filter, fed by a
// positioning system) in the firmware's units (state_from_pose: degrees, legacy pitch; the
// gyro with the BMI088's noise through the sensors task's 80 Hz low-pass, in deg/s), as the
// ground sees it. The filter predicts once per 10 ms from the interval's mean gyro and
// accelerometer (that through the sensors task's 30 Hz low-pass), so its estimate is held
// between predictions (the controller runs at 500 Hz on it); its attitude is the gyro
// integrated and corrected by what the positions say, so it learns the frame's asymmetry (a
// thrust axis tilted from the body z axis, thrust_tilt) as a tilt, as the firmware's does.
//
// Deterministic: physics runs in fixed 1 ms ticks whatever slices of time step() is given,
// and every noise comes from a seeded generator.

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <cstdint>
#include <random>
#include <string_view>
#include <utility>
#include <vector>

#include "sim/controller/controller_select.hpp"
#include "sim/controller/firmware_types.hpp"
#include "sim/controller/pid_axis.hpp"
#include "sim/kalman_core.hpp"

namespace flockd::sim {

// The BMI088's white noise per 1 kHz sample: its densities (gyro 0.014 deg/s/sqrt(Hz),
// accelerometer 175 ug/sqrt(Hz)) over a 500 Hz band.
inline constexpr double kBmi088GyroNoiseDegS = 0.31;
inline constexpr double kBmi088AccNoiseG = 0.0039;

// What the commander hands the controller.
struct SimSetpoint {
  // none: no setpoint (or timed out); stop: the stop setpoint. Both cut the motors.
  // level: the supervisor's level-out: roll and pitch 0, yaw rate 0, z held at
  // position.z() as the last setpoint had it; x and y disabled (see to_firmware_setpoint).
  enum class Kind { none, stop, position, full_state, velocity, level };
  Kind kind = Kind::none;
  Eigen::Vector3d position = Eigen::Vector3d::Zero();      // world, m
  Eigen::Vector3d velocity = Eigen::Vector3d::Zero();      // world, m/s
  Eigen::Vector3d acceleration = Eigen::Vector3d::Zero();  // world, m/s^2
  double yaw = 0.0;                                        // rad (position, full_state)
  double yaw_rate = 0.0;  // rad/s (velocity: the command; full_state: feed-forward)
  // full_state: the packet's roll and pitch rates (rad/s), feed-forward the Mellinger uses.
  double roll_rate = 0.0;
  double pitch_rate = 0.0;
};
std::string_view to_string(SimSetpoint::Kind k);

// The firmware's setpoint_t for a commander setpoint, modes as crtp_commander_generic.c
// decodes them:
//   position:   x, y, z absolute; yaw absolute (attitude.yaw).
//   full_state: x, y, z absolute with position, velocity and acceleration; quat absolute
//               (a yaw-only quaternion: the commander keeps only the yaw) and the rates;
//               roll, pitch and yaw modeDisable.
//   velocity:   x, y, z velocity (world); yaw velocity at yaw_rate.
//   level:      x, y disabled, roll and pitch absolute 0, yaw velocity at 0, z absolute at
//               position.z(); x and y keep the last setpoint's (unused by the PID).
//   none, stop: everything disabled, thrust 0: both controllers command zero.
Setpoint to_firmware_setpoint(const SimSetpoint& sp);

// Defaults: a Crazyflie 2.x, Foerster 2015 (see the header), the firmware's controllers.
struct SimDynamicsParams {
  static constexpr double gravity = 9.81;  // m/s^2, as the firmware's GRAVITY_MAGNITUDE
  // The firmware's main loop, RATE_MAIN_LOOP: the controllers' rate gating assumes it.
  static constexpr double physics_step = 0.001;  // s
  // The gusts are drawn at the position loop's rate (POSITION_RATE).
  static constexpr int noise_rate = position_rate;  // Hz
  // The Kalman filter's prediction (estimator_kalman.c PREDICT_RATE); the accelerometer is
  // averaged over each prediction interval (the accSubSampler).
  static constexpr int predict_rate = 100;  // Hz

  double mass = 0.027;                                 // kg, CF_MASS
  Eigen::Vector3d inertia{1.66e-5, 1.66e-5, 2.93e-5};  // kg m^2, body diagonal
  double arm = 0.046;                                  // m, centre to motor
  std::array<double, 3> thrust_from_pwm{5.484560e-4, 1.032633e-6, 2.130295e-11};  // N: c0..c2
  double torque_per_thrust = 0.005964552;  // m: a motor's yaw reaction torque per newton
  double torque_offset = 1.563383e-5;      // N m, while the motor turns
  // Motor thrust follows its PWM with this time constant (Crazyflie motors and
  // propellers: 20 to 50 ms are reported).
  double motor_time_constant = 0.03;  // s
  // Linear drag as acceleration per velocity (1/s), not identified: the order of rotor
  // drag at hover.
  double drag = 0.1;

  ControllerConfig controller;  // gains of the firmware's controllers (defaults: cf2)

  // modelled: the controllers and the filter here fly it. in_the_loop: the real firmware
  // runs elsewhere (sim/sitl_firmware.hpp) on this body's IMU (imu()) and commands its
  // motors (set_motor_pwm); no controller and no estimator run here.
  enum class Firmware { modelled, in_the_loop };
  Firmware firmware = Firmware::modelled;

  // The state estimate (what the controller flies and what is reported to the ground).
  // kalman: the firmware's filter on the accelerometer, corrected by the positioning
  // system; truth: the true state, exactly (for tests of physics and controllers).
  enum class EstimateModel { kalman, truth };
  EstimateModel estimate_model = EstimateModel::kalman;
  // onboard: a Lighthouse- or Loco-like system measures the position on the drone,
  // positioning_rate times a second, as truth + position_bias + white noise of
  // position_noise_std, fused with that std. external: only the positions handed to
  // fuse_external_position (poses received over the radio) correct the filter; without
  // them it predicts on the accelerometer alone and drifts.
  enum class Positioning { onboard, external };
  Positioning positioning = Positioning::onboard;
  double position_noise_std = 0.002;                        // m
  double positioning_rate = 100.0;                          // Hz, (0, 1000]
  Eigen::Vector3d position_bias = Eigen::Vector3d::Zero();  // m, this drone's offset
  // The accelerometer the prediction uses: white noise on each 100 Hz average (BMI088:
  // 175 ug/sqrt(Hz) over its bandwidth, averaged over 10 samples, about 0.007 m/s^2;
  // rounded up for the motors' vibration, which is not identified).
  double accel_noise_std = 0.02;  // m/s^2
  KalmanCoreParams filter;        // the firmware's defaults

  // The real world's spread (all defaults: none; daemon/mock_swarm.cpp draws them per
  // drone and per run from simulation.*):
  // - each motor's thrust at a PWM times its gain (motor and propeller variation);
  std::array<double, 4> motor_gain{1.0, 1.0, 1.0, 1.0};
  // - the air: a steady wind plus gusts, a first-order Gauss-Markov process per axis
  //   (std gust_std horizontally, half of it vertically, correlation time gust_time_constant),
  //   acting through the drag on the drone's velocity relative to the air.
  Eigen::Vector3d wind = Eigen::Vector3d::Zero();  // m/s, world
  double gust_std = 0.0;                           // m/s
  double gust_time_constant = 2.0;                 // s
  // - the frame: the thrust axis tilted from the body z axis, about body x then y (rad).
  //   Level on its IMU, the drone is pushed sideways by g times the tilt; the position
  //   loop's integrators take it out, the filter's prediction does not know it.
  Eigen::Vector2d thrust_tilt = Eigen::Vector2d::Zero();
  // - the gyro's white noise (deg/s per 1 kHz sample), as sim/sitl_firmware.hpp feeds the
  //   real firmware.
  double gyro_noise_deg_s = kBmi088GyroNoiseDegS;
};

std::string_view to_string(SimDynamicsParams::Firmware f);
std::string_view to_string(SimDynamicsParams::EstimateModel m);
std::string_view to_string(SimDynamicsParams::Positioning p);

struct SimVehicleState {
  Eigen::Vector3d position = Eigen::Vector3d::Zero();      // world, m
  Eigen::Vector3d velocity = Eigen::Vector3d::Zero();      // world, m/s
  Eigen::Vector3d acceleration = Eigen::Vector3d::Zero();  // world, m/s^2 (0 on the ground)
  double yaw = 0.0;                                        // rad, in (-pi, pi]
  double yaw_rate = 0.0;                                   // rad/s, world z
  // Roll and pitch (rad), ZYX Euler angles after yaw, right-handed: positive pitch tilts
  // the thrust towards the yaw frame's +x, positive roll towards its -y.
  Eigen::Vector2d tilt = Eigen::Vector2d::Zero();
  Eigen::Quaterniond attitude = Eigen::Quaterniond::Identity();  // body -> world
  Eigen::Vector3d angular_velocity = Eigen::Vector3d::Zero();    // body, rad/s
  std::array<double, 4> motor_thrust{};                          // N, M1..M4
  std::array<std::uint16_t, 4> motor_pwm{};                      // M1..M4, as commanded
  double thrust = 0.0;          // N, the four motors along the body z axis
  double thrust_command = 0.0;  // PWM units, the controller's control.thrust (>= 0)
  bool motors_on = false;       // some motor is commanded above 0
  bool on_ground = true;
  bool killed = false;        // kill() latched until reset()
  bool knocked_over = false;  // lying on the floor at its tilt, see knock_over()
};

class SimulatedDynamics {
 public:
  // Throws std::invalid_argument on non-physical parameters (a start-up error).
  SimulatedDynamics(SimDynamicsParams params, std::uint64_t seed);

  // At rest, motors off, no setpoint, the controllers as after boot (PID selected, until
  // set_controller_param says otherwise); z is clamped to >= 0 and the drone is on the
  // ground when z == 0 (above it, it falls). The noise sequence goes on.
  void reset(const Eigen::Vector3d& position, double yaw);
  // Latest setpoint wins; read by the controller at its next tick. Ignored once killed.
  void command(const SimSetpoint& sp);
  // Advances physics and controller by dt seconds in whole 1 ms steps; a remainder shorter
  // than a step is carried over to the next call, so the result does not depend on how
  // time is sliced. dt <= 0 or not finite: nothing happens; at most 1e6 s a call.
  void step(double dt);

  // The stabilizer.controller parameter as the param table holds it; applied at the next
  // tick as the firmware's stabilizer loop applies it (controller_select.hpp).
  void set_controller_param(std::uint8_t value) { controller_.set_param(value); }
  ControllerType controller_type() const { return controller_.type(); }
  const Controller& controller() const { return controller_; }

  const SimVehicleState& state() const { return state_; }
  const SimDynamicsParams& params() const { return params_; }
  const SimSetpoint& setpoint() const { return setpoint_; }
  double time() const;  // s simulated since construction (whole physics steps)

  // The estimate (stateEstimate.x/y/z and vx/vy/vz): what the controller flies and what
  // a log of it says. Deterministic from the seed and the positions fused.
  Eigen::Vector3d estimate() const;
  Eigen::Vector3d velocity_estimate() const;
  // The attitude estimate (the filter's quaternion).
  Eigen::Quaterniond attitude_estimate() const;
  // How far the attitude estimate is turned from the truth: the rotation vector of
  // truth^-1 * estimate (body frame, rad).
  Eigen::Vector3d attitude_estimate_error() const;
  const KalmanCore& filter() const { return filter_; }
  // estimator_kalman.c: kalman.initialX/Y/Z/Yaw, for the next init; resetEstimation: the
  // Kalman task's init from them (estimatorKalmanInit), at the top of its next loop (1 kHz),
  // its accelerometer and gyro sums started afresh.
  void set_estimator_initial(const Eigen::Vector3d& position, double yaw) {
    filter_.set_initial(position, yaw);
  }
  void reset_estimation() { reset_requested_ = true; }
  // An external position (extPositionHandler, extPoseHandler, the packed forms), fused at
  // the next estimator loop with std `std_dev` (locSrv.extPosStdDev) as the firmware fuses
  // it: as of now, whatever its age.
  void fuse_external_position(const Eigen::Vector3d& position, double std_dev);
  // How often the filter left kalman.maxPos / maxVel and was reset since construction.
  std::uint32_t estimator_resets() const { return estimator_resets_; }
  // The air's velocity where the drone is (steady wind plus the gust now).
  Eigen::Vector3d air_velocity() const { return params_.wind + gust_; }

  // in_the_loop: the PWMs the firmware's power distribution sent (M1..M4), flown from the
  // next step on; ignored once killed or with the modelled firmware.
  void set_motor_pwm(const std::array<std::uint16_t, 4>& pwm);
  // What the IMU measures now: the specific force along the body axes (g, +1 on z at rest)
  // and the body rates (rad/s).
  struct ImuReading {
    Eigen::Vector3d acc_g = Eigen::Vector3d::Zero();
    Eigen::Vector3d gyro = Eigen::Vector3d::Zero();
  };
  ImuReading imu() const;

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
  void read_gyro();
  // A jump of the body's attitude the physics does not integrate (touch-down, knocked
  // over): the gyro would have measured the turn, so the filter's attitude turns by it too.
  void turn_to(const Eigen::Quaterniond& attitude);
  void run_controller();
  void integrate();
  void rest_on_ground();
  void update_derived();
  void step_gusts();
  void run_estimator();
  // The sensors task's accelerometer: the body's specific force (m/s^2, body frame) through
  // the 30 Hz two-pole low-pass, added to the prediction interval's sum.
  void read_accelerometer();
  // One gust sample at the process's stationary size (std gust_std, half vertically).
  Eigen::Vector3d draw_gust();

  SimDynamicsParams params_;
  std::mt19937_64 rng_;
  SimVehicleState state_;
  SimSetpoint setpoint_;
  Setpoint firmware_setpoint_;
  Controller controller_;
  KalmanCore filter_;
  bool reset_requested_ = false;  // resetEstimation, taken at the next estimator loop
  // The filtered accelerometer (body frame, m/s^2) summed over the prediction interval.
  Eigen::Vector3d accelerometer_sum_ = Eigen::Vector3d::Zero();
  int accelerometer_samples_ = 0;
  std::array<LowPass2, 3> acc_lpf_;
  std::vector<std::pair<Eigen::Vector3d, double>> external_;  // fused at the next loop
  std::uint32_t estimator_resets_ = 0;
  Eigen::Vector3d thrust_axis_ = Eigen::Vector3d::UnitZ();  // body frame
  Eigen::Vector3d gust_ = Eigen::Vector3d::Zero();
  // The gusts draw from their own generator, so turning them on leaves the noise sequence
  // (and every run without gusts) as it was.
  std::mt19937_64 gust_rng_;
  // The gyro as the controller reads it: BMI088 noise, then the sensors task's 2-pole
  // low-pass (80 Hz at 1 kHz); its own generator for the same reason as the gusts'.
  std::mt19937_64 gyro_rng_;
  std::array<LowPass2, 3> gyro_lpf_;
  Eigen::Vector3f gyro_deg_s_ = Eigen::Vector3f::Zero();  // this tick's, filtered
  Eigen::Vector3d gyro_sum_ = Eigen::Vector3d::Zero();    // rad/s, over the prediction interval

  // Time in whole physics steps, and what step() has not yet turned into one.
  std::int64_t ticks_ = 0;
  std::int64_t pending_ns_ = 0;
  // The firmware's stabilizerStep: counts 1 kHz loops from 1 at boot (reset()).
  StabilizerStep stabilizer_step_ = 1;
};

}  // namespace flockd::sim
