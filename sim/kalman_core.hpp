#pragma once
// The Crazyflie's extended Kalman filter, whole: position (world), velocity (body frame) and
// the attitude error (body frame) as its nine states, the attitude as a quaternion beside
// them, predicted from the accelerometer and the gyro and corrected by position
// measurements (a positioning system onboard, or external positions over the radio).
//
// Models crazyflie-firmware 6a4d2d00 (CrazySim sitl-release):
//   - src/modules/src/kalman_core/kalman_core.c:
//     kalmanCoreDefaultParams (procNoiseAcc_xy 0.5, procNoiseAcc_z 1.0, procNoiseVel =
//     procNoisePos = procNoiseAtt = 0, measNoiseGyro_rollpitch and _yaw 0.1 rad/s; initial
//     std 100 m in x and y, 1 m in z, 0.01 m/s, 0.01 rad);
//     kalmanCoreInit (the state at kalman.initialX/Y/Z, the quaternion at kalman.initialYaw
//     and level, R the identity until the first finalize);
//     predictDt: the dynamics x' = R (I + [d]x) p, p' = f/m e3 - [w]x p - g (I - [d]x) R' e3,
//     d' = w, forward Euler over the prediction's dt with R as the last finalize left it; in
//     flight only the accelerometer's body z axis, on the ground all three; the covariance
//     through the linearised A (its attitude block a second-order rotation by w dt / 2); the
//     quaternion turned by the gyro and, on the ground, reverted towards the initial one by
//     ROLLPITCH_ZERO_REVERSION;
//     addProcessNoiseDt, kalmanCoreScalarUpdate (Joseph form, then symmetry and the bounds
//     MAX_COVARIANCE 100, MIN_COVARIANCE 1e-6), kalmanCoreFinalize (the attitude error
//     folded into the quaternion when any component is above 1e-4 rad, the covariance turned
//     with it, R from the quaternion, the error reset to zero), kalmanCoreExternalizeState
//     (the velocity turned into the world with R);
//   - src/modules/src/kalman_core/mm_position.c (kalmanCoreUpdateWithPosition): one scalar
//     update per axis with the measurement's std;
//   - src/modules/src/kalman_supervisor.c (kalmanSupervisorIsStateWithinBounds: kalman.maxPos
//     100 m on the position, kalman.maxVel 10 m/s on the body-frame velocity).
//
// Simplified: double precision (the firmware computes in float); no pose (attitude)
// measurement (mm_pose.c), no barometer, flow or ranging updates.

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace flockd::sim {

struct KalmanCoreParams {
  double proc_noise_acc_xy = 0.5;                     // procNoiseAcc_xy
  double proc_noise_acc_z = 1.0;                      // procNoiseAcc_z
  double std_initial_xy = 100.0;                      // stdDevInitialPosition_xy, m
  double std_initial_z = 1.0;                         // stdDevInitialPosition_z, m
  double std_initial_velocity = 0.01;                 // stdDevInitialVelocity, m/s
  double std_initial_rollpitch = 0.01;                // stdDevInitialAttitude_rollpitch, rad
  double std_initial_yaw = 0.01;                      // stdDevInitialAttitude_yaw, rad
  double gyro_noise_rollpitch = 0.1;                  // measNoiseGyro_rollpitch, rad/s
  double gyro_noise_yaw = 0.1;                        // measNoiseGyro_yaw, rad/s
  double rollpitch_reversion = 0.001;                 // ROLLPITCH_ZERO_REVERSION, per prediction
  Eigen::Vector3d initial = Eigen::Vector3d::Zero();  // kalman.initialX/Y/Z, m
  double initial_yaw = 0.0;                           // kalman.initialYaw, rad
  double max_position = 100.0;                        // kalman.maxPos, m
  double max_velocity = 10.0;                         // kalman.maxVel, m/s
  static constexpr double max_covariance = 100.0;     // MAX_COVARIANCE
  static constexpr double min_covariance = 1e-6;      // MIN_COVARIANCE
};

class KalmanCore {
 public:
  static constexpr int kDim = 9;
  using State = Eigen::Matrix<double, kDim, 1>;
  using Covariance = Eigen::Matrix<double, kDim, kDim>;
  // The states' order, as kalmanCoreStateIdx_t: position, body velocity, attitude error.
  enum Index : int { x = 0, y, z, px, py, pz, d0, d1, d2 };

  explicit KalmanCore(KalmanCoreParams params = {});

  // kalmanCoreInit.
  void reset();
  // kalman.initialX/Y/Z and initialYaw: where the next reset() starts.
  void set_initial(const Eigen::Vector3d& position, double yaw) {
    params_.initial = position;
    params_.initial_yaw = yaw;
  }
  // predictDt over `dt` s. `accelerometer`: the interval's mean specific force (body frame,
  // m/s^2, what the accelerometer reads: 9.81 up at rest); `gyro`: its mean angular rate
  // (body frame, rad/s). `flying`: only the accelerometer's z axis counts.
  void predict(const Eigen::Vector3d& accelerometer, const Eigen::Vector3d& gyro, double dt,
               bool flying);
  // addProcessNoiseDt.
  void add_process_noise(double dt);
  // kalmanCoreScalarUpdate: a measurement h' S with `error` = measured - h' S.
  void scalar_update(const State& h, double error, double std_dev);
  // kalmanCoreUpdateWithPosition: three scalar updates with std `std_dev` (m).
  void update_position(const Eigen::Vector3d& measured, double std_dev);
  // kalmanCoreFinalize; false when nothing changed since the last one.
  bool finalize();
  // kalmanSupervisorIsStateWithinBounds; the estimator resets the filter when not.
  bool within_bounds() const;
  // A jump of the body's attitude the gyro would have measured as a turn (a touch-down, a
  // knock-over: the simulated airframe's, not the filter's): the quaternion turns by it.
  void turn(const Eigen::Quaterniond& body_turn);

  // kalmanCoreExternalizeState.
  Eigen::Vector3d position() const { return S_.head<3>(); }
  Eigen::Vector3d velocity() const { return R_ * S_.segment<3>(px); }  // world
  Eigen::Quaterniond attitude() const { return q_; }                   // body -> world

  const State& state() const { return S_; }
  const Covariance& covariance() const { return P_; }
  const Eigen::Matrix3d& rotation() const { return R_; }
  const KalmanCoreParams& params() const { return params_; }

 private:
  // Symmetric, entries at most MAX_COVARIANCE (a NaN too), diagonal at least MIN_COVARIANCE.
  void bound();

  KalmanCoreParams params_;
  State S_ = State::Zero();
  Covariance P_ = Covariance::Zero();
  Eigen::Quaterniond q_ = Eigen::Quaterniond::Identity();
  Eigen::Quaterniond initial_q_ = Eigen::Quaterniond::Identity();
  Eigen::Matrix3d R_ = Eigen::Matrix3d::Identity();
  bool updated_ = false;
};

}  // namespace flockd::sim
