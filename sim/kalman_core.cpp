#include "sim/kalman_core.hpp"

#include <cmath>

namespace flockd::sim {

namespace {

constexpr double kGravity = 9.81;  // GRAVITY_MAGNITUDE
constexpr double kEps = 1e-6;      // EPS: no division by a zero angle or norm

Eigen::Matrix3d cross_matrix(const Eigen::Vector3d& v) {
  Eigen::Matrix3d m;
  m << 0.0, -v.z(), v.y(), v.z(), 0.0, -v.x(), -v.y(), v.x(), 0.0;
  return m;
}

// The attitude error's covariance turned by a small rotation e (Rodrigues parameters, half
// the angle): the second-order approximation of exp(-[e]x) that predictDt and
// kalmanCoreFinalize write out entry by entry, I - [e]x + [e]x^2 / 2.
Eigen::Matrix3d attitude_turn(const Eigen::Vector3d& e) {
  const Eigen::Matrix3d c = cross_matrix(e);
  return Eigen::Matrix3d::Identity() - c + 0.5 * c * c;
}

// q turned by the rotation vector v in the body frame (q * dq), with the firmware's EPS.
Eigen::Quaterniond turned(const Eigen::Quaterniond& q, const Eigen::Vector3d& v) {
  const double angle = v.norm() + kEps;
  const double s = std::sin(angle / 2.0);
  const Eigen::Quaterniond dq(std::cos(angle / 2.0), s * v.x() / angle, s * v.y() / angle,
                              s * v.z() / angle);
  return q * dq;
}

Eigen::Quaterniond normalized_eps(const Eigen::Quaterniond& q) {
  Eigen::Quaterniond n;
  n.coeffs() = q.coeffs() / (q.coeffs().norm() + kEps);
  return n;
}

}  // namespace

KalmanCore::KalmanCore(KalmanCoreParams params) : params_(params) {
  reset();
}

void KalmanCore::reset() {
  S_.setZero();
  S_.head<3>() = params_.initial;
  initial_q_ = Eigen::Quaterniond(std::cos(params_.initial_yaw / 2.0), 0.0, 0.0,
                                  std::sin(params_.initial_yaw / 2.0));
  q_ = initial_q_;
  R_.setIdentity();  // as kalmanCoreInit: the first finalize sets it from q
  const double sp = params_.std_initial_xy, sz = params_.std_initial_z;
  const double sv = params_.std_initial_velocity;
  const double sr = params_.std_initial_rollpitch, sy = params_.std_initial_yaw;
  P_ = (State() << sp * sp, sp * sp, sz * sz, sv * sv, sv * sv, sv * sv, sr * sr, sr * sr, sy * sy)
           .finished()
           .asDiagonal();
  updated_ = false;
}

void KalmanCore::bound() {
  // On the raw column-major array: this runs after every update of every simulated drone,
  // and the checked accessors cost more than the arithmetic in unoptimised builds.
  double* P = P_.data();
  for (int i = 0; i < kDim; ++i) {
    for (int j = i; j < kDim; ++j) {
      double p = 0.5 * P[j * kDim + i] + 0.5 * P[i * kDim + j];
      if (std::isnan(p) || p > KalmanCoreParams::max_covariance) {
        p = KalmanCoreParams::max_covariance;
      } else if (i == j && p < KalmanCoreParams::min_covariance) {
        p = KalmanCoreParams::min_covariance;
      }
      P[j * kDim + i] = P[i * kDim + j] = p;
    }
  }
}

void KalmanCore::predict(const Eigen::Vector3d& accelerometer, const Eigen::Vector3d& gyro,
                         double dt, bool flying) {
  const Eigen::Vector3d p = S_.segment<3>(px);
  const Eigen::Vector3d r = R_.row(2).transpose();  // R' e3: "up" in the body frame

  // The linearised dynamics, A = d(next state) / d(state).
  Covariance A = Covariance::Identity();
  A.block<3, 3>(x, px) = R_ * dt;
  A.block<3, 3>(x, d0) = -R_ * cross_matrix(p) * dt;                              // R [d]x p
  A.block<3, 3>(px, px) = Eigen::Matrix3d::Identity() - cross_matrix(gyro) * dt;  // -[w]x p
  A.block<3, 3>(px, d0) = -kGravity * cross_matrix(r) * dt;                       // g [d]x R' e3
  A.block<3, 3>(d0, d0) = attitude_turn(gyro * dt / 2.0);
  // Coefficient-wise products: for 9 x 9, Eigen's blocked matrix product spends more time
  // packing than multiplying.
  const Covariance AP = A.lazyProduct(P_);
  P_ = AP.lazyProduct(A.transpose());

  // The state, forward Euler with this R; in flight the thrust is along body z only.
  const Eigen::Vector3d acc = flying ? Eigen::Vector3d(0.0, 0.0, accelerometer.z()) : accelerometer;
  const Eigen::Vector3d body_step = p * dt + acc * (dt * dt / 2.0);
  S_.head<3>() += R_ * body_step - Eigen::Vector3d(0.0, 0.0, kGravity * dt * dt / 2.0);
  S_.segment<3>(px) = p + dt * (acc - gyro.cross(p) - kGravity * r);

  Eigen::Quaterniond q = turned(q_, gyro * dt);
  if (!flying) {
    const double rev = params_.rollpitch_reversion;
    q.coeffs() = (1.0 - rev) * q.coeffs() + rev * initial_q_.coeffs();
  }
  q_ = normalized_eps(q);
  updated_ = true;
}

void KalmanCore::add_process_noise(double dt) {
  if (dt <= 0.0) return;
  const double qxy = params_.proc_noise_acc_xy, qz = params_.proc_noise_acc_z;
  const double pos_xy = qxy * dt * dt, pos_z = qz * dt * dt;
  const double rp = params_.gyro_noise_rollpitch * dt, yaw = params_.gyro_noise_yaw * dt;
  const State add =
      (State() << pos_xy * pos_xy, pos_xy * pos_xy, pos_z * pos_z, qxy * dt * qxy * dt,
       qxy * dt * qxy * dt, qz * dt * qz * dt, rp * rp, rp * rp, yaw * yaw)
          .finished();
  P_.diagonal() += add;
  bound();
}

void KalmanCore::scalar_update(const State& h, double error, double std_dev) {
  const double R = std_dev * std_dev;
  const State PHt = P_ * h;
  const double hphr = R + h.dot(PHt);
  const State K = PHt / hphr;
  S_ += K * error;
  // The firmware's Joseph form (KH - I) P (KH - I)' + K R K', expanded for a scalar
  // measurement with this gain K = P h / (h' P h + R): it is P - K (P h)', one outer
  // product instead of two 9 x 9 matrix products (equal up to rounding; bound() restores
  // the symmetry the Joseph form would keep).
  P_.noalias() -= K * PHt.transpose();
  bound();
  updated_ = true;
}

void KalmanCore::update_position(const Eigen::Vector3d& measured, double std_dev) {
  for (int i = 0; i < 3; ++i) {
    State h = State::Zero();
    h[x + i] = 1.0;
    scalar_update(h, measured[i] - S_[x + i], std_dev);
  }
}

bool KalmanCore::finalize() {
  if (!updated_) return false;
  const Eigen::Vector3d v = S_.segment<3>(d0);
  const double largest = v.cwiseAbs().maxCoeff();
  if (largest > 0.1e-3 && largest < 10.0) {
    q_ = normalized_eps(turned(q_, v));
    // P = A P A' with A the identity but for its attitude block T: only the attitude rows
    // and columns change.
    const Eigen::Matrix3d T = attitude_turn(v / 2.0);
    P_.block<3, 3>(d0, d0) = T * P_.block<3, 3>(d0, d0) * T.transpose();
    P_.block<6, 3>(0, d0) = P_.block<6, 3>(0, d0) * T.transpose();
    P_.block<3, 6>(d0, 0) = T * P_.block<3, 6>(d0, 0);
  }
  R_ = q_.toRotationMatrix();
  S_.segment<3>(d0).setZero();
  bound();
  updated_ = false;
  return true;
}

bool KalmanCore::within_bounds() const {
  for (int i = 0; i < 3; ++i) {
    if (params_.max_position > 0.0 && std::abs(S_[x + i]) > params_.max_position) return false;
    if (params_.max_velocity > 0.0 && std::abs(S_[px + i]) > params_.max_velocity) return false;
  }
  return true;
}

void KalmanCore::turn(const Eigen::Quaterniond& body_turn) {
  q_ = (q_ * body_turn).normalized();
  R_ = q_.toRotationMatrix();
}

}  // namespace flockd::sim
