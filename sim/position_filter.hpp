#pragma once
// The translational part of the Crazyflie's extended Kalman filter: position and velocity
// per world axis, predicted from the accelerometer and corrected by position measurements
// (a positioning system onboard, or external poses over the radio).
//
// Models crazyflie-firmware 6a4d2d00 (CrazySim sitl-release):
//   - src/modules/src/kalman_core/kalman_core.c: kalmanCoreDefaultParams (process noise
//     procNoiseAcc_xy 0.5, procNoiseAcc_z 1.0, procNoiseVel = procNoisePos = 0; initial std
//     100 m in x and y, 1 m in z, 0.01 m/s), kalmanCoreInit (the state starts at
//     kalman.initialX/Y/Z, default 0), predictDt (position and velocity from the
//     accelerometer), addProcessNoiseDt (added every estimator loop, 1 kHz, with its own
//     dt: the noise added per second depends on the loop rate, as it does on the drone),
//     kalmanCoreScalarUpdate (Joseph form, then symmetry and the bounds MAX_COVARIANCE 100,
//     MIN_COVARIANCE 1e-6 on the diagonal);
//   - src/modules/src/kalman_core/mm_position.c (kalmanCoreUpdateWithPosition): one scalar
//     update per axis with the measurement's std;
//   - src/modules/src/kalman_supervisor.c (kalmanSupervisorIsStateWithinBounds, kalman.maxPos
//     100 m, kalman.maxVel 10 m/s) and estimator_kalman.c: a state out of bounds resets the
//     filter to its initial state.
//
//   - the roll and pitch error states D0, D1 (body frame): the prediction's acceleration is
//     the accelerometer's along the estimated body z axis, so a position that runs off the
//     prediction tilts the attitude estimate (A[PX][D1] = g dt, A[PY][D0] = -g dt in the
//     body frame); initial std stdDevInitialAttitude_rollpitch 0.01 rad, process noise
//     measNoiseGyro_rollpitch 0.1 rad/s times dt; on the ground (not flying) the attitude
//     reverts to level by ROLLPITCH_ZERO_REVERSION 0.001 a prediction.
//
// Simplified: "flying" (which prediction applies, the reversion) is the drone off the
// floor, not supervisorIsFlying with its 2 s hysteresis; the attitude this filter predicts
// with is the airframe's integrated gyro (sim/dynamics.hpp: the filtered gyro's mean over
// each 10 ms prediction, as kalmanCorePredict integrates it), turned by the filter's roll
// and pitch error (what a frame asymmetry or a mis-mounted IMU makes it learn); no yaw error
// state, so the integrated gyro's own drift in yaw (its white noise: about 0.01 deg/sqrt(s))
// is never corrected, and in roll and pitch only as far as that error state reaches.
// Position and velocity in world axes rather than the firmware's body-frame velocity (the same
// translational model for a known attitude). x, y and the two attitude errors are one 6-state
// filter (yaw couples them); z is a 2-state filter of its own (the attitude error's effect on it is
// second order).

#include <Eigen/Core>
#include <array>
#include <cstdint>

namespace flockd::sim {

struct PositionFilterParams {
  double proc_noise_acc_xy = 0.5;                     // procNoiseAcc_xy
  double proc_noise_acc_z = 1.0;                      // procNoiseAcc_z
  double std_initial_xy = 100.0;                      // stdDevInitialPosition_xy, m
  double std_initial_z = 1.0;                         // stdDevInitialPosition_z, m
  double std_initial_velocity = 0.01;                 // stdDevInitialVelocity, m/s
  double std_initial_attitude = 0.01;                 // stdDevInitialAttitude_rollpitch, rad
  double gyro_noise = 0.1;                            // measNoiseGyro_rollpitch, rad/s
  double rollpitch_reversion = 0.001;                 // ROLLPITCH_ZERO_REVERSION, per prediction
  Eigen::Vector3d initial = Eigen::Vector3d::Zero();  // kalman.initialX/Y/Z, m
  double max_position = 100.0;                        // kalman.maxPos, m
  double max_velocity = 10.0;                         // kalman.maxVel, m/s
  static constexpr double max_covariance = 100.0;     // MAX_COVARIANCE
  static constexpr double min_covariance = 1e-6;      // MIN_COVARIANCE
};

class PositionFilter {
 public:
  explicit PositionFilter(PositionFilterParams params = {});

  // kalmanCoreInit: the initial state and covariance.
  void reset();
  // predictDt. `acceleration`: world, m/s^2, gravity removed, as the accelerometer gives it
  // along the true attitude (in flight: its body z axis only, `specific_force_z` m/s^2);
  // the filter adds what its attitude error makes of it, specific_force_z R (d1, -d0, 0).
  // `attitude`: body -> world. Per axis p += v dt + a dt^2 / 2, v += a dt, P = A P A'.
  // Not flying, the attitude error reverts towards level.
  void predict(const Eigen::Vector3d& acceleration, const Eigen::Matrix3d& attitude,
               double specific_force_z, bool flying, double dt);
  // addProcessNoiseDt: P_pp += (q dt^2)^2, P_vv += (q dt)^2, P_dd += (gyro_noise dt)^2.
  void add_process_noise(double dt);
  // kalmanCoreUpdateWithPosition: three scalar updates with std `std_dev` (m).
  void update_position(const Eigen::Vector3d& measured, double std_dev);
  // kalmanSupervisorIsStateWithinBounds; the estimator resets the filter when not.
  bool within_bounds() const;

  Eigen::Vector3d position() const;
  Eigen::Vector3d velocity() const;
  // The roll and pitch error (rad, about body x and y): the attitude estimate is the true
  // attitude turned by it.
  Eigen::Vector2d attitude_error() const { return horizontal_.x.tail<2>(); }
  // Axis 0..2: [[P_pp, P_pv], [P_pv, P_vv]].
  Eigen::Matrix2d covariance(int axis) const;
  // The horizontal filter's covariance, states (x, y, vx, vy, d0, d1).
  const Eigen::Matrix<double, 6, 6>& horizontal_covariance() const { return horizontal_.P; }
  const PositionFilterParams& params() const { return params_; }

 private:
  template <int N>
  struct Block {
    Eigen::Matrix<double, N, 1> x = Eigen::Matrix<double, N, 1>::Zero();
    Eigen::Matrix<double, N, N> P = Eigen::Matrix<double, N, N>::Zero();
  };
  template <int N>
  static void bound(Eigen::Matrix<double, N, N>& P);
  template <int N>
  static void scalar_update(Block<N>& b, int index, double measured, double R);

  PositionFilterParams params_;
  Block<6> horizontal_;  // x, y, vx, vy, d0, d1
  Block<2> vertical_;    // z, vz
};

}  // namespace flockd::sim
