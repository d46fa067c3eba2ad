#include "sim/position_filter.hpp"

#include <cmath>

namespace flockd::sim {

namespace {
// Indices in the horizontal block.
constexpr int px = 0, vx = 2, d0 = 4;
}  // namespace

PositionFilter::PositionFilter(PositionFilterParams params) : params_(params) {
  reset();
}

void PositionFilter::reset() {
  const double sp = params_.std_initial_xy, sv = params_.std_initial_velocity;
  const double sd = params_.std_initial_attitude, sz = params_.std_initial_z;
  horizontal_.x << params_.initial.x(), params_.initial.y(), 0.0, 0.0, 0.0, 0.0;
  horizontal_.P =
      (Eigen::Matrix<double, 6, 1>() << sp * sp, sp * sp, sv * sv, sv * sv, sd * sd, sd * sd)
          .finished()
          .asDiagonal();
  vertical_.x << params_.initial.z(), 0.0;
  vertical_.P = Eigen::Vector2d(sz * sz, sv * sv).asDiagonal();
}

// Symmetric, entries at most MAX_COVARIANCE (a NaN too), diagonal at least MIN_COVARIANCE:
// what kalmanCoreScalarUpdate and addProcessNoiseDt enforce after each step.
template <int N>
void PositionFilter::bound(Eigen::Matrix<double, N, N>& P) {
  for (int i = 0; i < N; ++i) {
    for (int j = i; j < N; ++j) {
      double p = 0.5 * P(i, j) + 0.5 * P(j, i);
      if (std::isnan(p) || p > PositionFilterParams::max_covariance) {
        p = PositionFilterParams::max_covariance;
      } else if (i == j && p < PositionFilterParams::min_covariance) {
        p = PositionFilterParams::min_covariance;
      }
      P(i, j) = P(j, i) = p;
    }
  }
}

// kalmanCoreScalarUpdate with H selecting one state: K = P H' / (H P H' + R), Joseph form.
template <int N>
void PositionFilter::scalar_update(Block<N>& b, int index, double measured, double R) {
  using Vec = Eigen::Matrix<double, N, 1>;
  using Mat = Eigen::Matrix<double, N, N>;
  const Vec PHt = b.P.col(index);
  const Vec K = PHt / (PHt[index] + R);
  b.x += K * (measured - b.x[index]);
  Mat M = -Mat::Identity();
  M.col(index) += K;  // KH - I
  b.P = M * b.P * M.transpose() + K * R * K.transpose();
  bound(b.P);
}

void PositionFilter::predict(const Eigen::Vector3d& acceleration, const Eigen::Matrix3d& attitude,
                             double specific_force_z, bool flying, double dt) {
  // The horizontal acceleration the attitude error adds: f_z R (d1, -d0, 0), and its
  // Jacobian G = d a / d (d0, d1) = f_z [-R(:, 1), R(:, 0)] (x and y rows).
  Eigen::Matrix2d G;
  G.col(0) = -specific_force_z * attitude.block<2, 1>(0, 1);
  G.col(1) = specific_force_z * attitude.block<2, 1>(0, 0);
  const Eigen::Vector2d d = attitude_error();
  const Eigen::Vector2d a = acceleration.head<2>() + G * d;

  Block<6>& h = horizontal_;
  h.x.segment<2>(px) += h.x.segment<2>(vx) * dt + 0.5 * a * dt * dt;
  h.x.segment<2>(vx) += a * dt;
  Eigen::Matrix<double, 6, 6> A = Eigen::Matrix<double, 6, 6>::Identity();
  A.block<2, 2>(px, vx) = dt * Eigen::Matrix2d::Identity();
  A.block<2, 2>(px, d0) = 0.5 * dt * dt * G;
  A.block<2, 2>(vx, d0) = dt * G;
  h.P = A * h.P * A.transpose();
  if (!flying) h.x.segment<2>(d0) *= 1.0 - params_.rollpitch_reversion;

  Block<2>& v = vertical_;
  const double az = acceleration.z();
  v.x = Eigen::Vector2d(v.x[0] + v.x[1] * dt + 0.5 * az * dt * dt, v.x[1] + az * dt);
  Eigen::Matrix2d Az;
  Az << 1.0, dt, 0.0, 1.0;
  v.P = Az * v.P * Az.transpose();
}

void PositionFilter::add_process_noise(double dt) {
  const double qxy = params_.proc_noise_acc_xy, qz = params_.proc_noise_acc_z;
  const double qd = params_.gyro_noise * dt;
  Block<6>& h = horizontal_;
  for (int i = 0; i < 2; ++i) {
    h.P(px + i, px + i) += std::pow(qxy * dt * dt, 2);
    h.P(vx + i, vx + i) += std::pow(qxy * dt, 2);
    h.P(d0 + i, d0 + i) += qd * qd;
  }
  bound(h.P);
  vertical_.P(0, 0) += std::pow(qz * dt * dt, 2);
  vertical_.P(1, 1) += std::pow(qz * dt, 2);
  bound(vertical_.P);
}

void PositionFilter::update_position(const Eigen::Vector3d& measured, double std_dev) {
  const double R = std_dev * std_dev;
  scalar_update(horizontal_, px, measured.x(), R);
  scalar_update(horizontal_, px + 1, measured.y(), R);
  scalar_update(vertical_, 0, measured.z(), R);
}

bool PositionFilter::within_bounds() const {
  const Eigen::Vector3d p = position(), v = velocity();
  for (int i = 0; i < 3; ++i) {
    if (params_.max_position > 0.0 && std::abs(p[i]) > params_.max_position) return false;
    if (params_.max_velocity > 0.0 && std::abs(v[i]) > params_.max_velocity) return false;
  }
  return true;
}

Eigen::Vector3d PositionFilter::position() const {
  return {horizontal_.x[px], horizontal_.x[px + 1], vertical_.x[0]};
}

Eigen::Vector3d PositionFilter::velocity() const {
  return {horizontal_.x[vx], horizontal_.x[vx + 1], vertical_.x[1]};
}

Eigen::Matrix2d PositionFilter::covariance(int axis) const {
  if (axis == 2) return vertical_.P;
  Eigen::Matrix2d c;
  c << horizontal_.P(px + axis, px + axis), horizontal_.P(px + axis, vx + axis),
      horizontal_.P(vx + axis, px + axis), horizontal_.P(vx + axis, vx + axis);
  return c;
}

}  // namespace flockd::sim
