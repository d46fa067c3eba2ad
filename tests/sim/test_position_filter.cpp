// The translational part of the firmware's Kalman filter. Every expected value is worked
// out by hand from kalman_core.c's equations (predictDt, addProcessNoiseDt,
// kalmanCoreScalarUpdate) and its defaults, with the arithmetic beside it.
#include <doctest/doctest.h>

#include <Eigen/Geometry>
#include <cmath>

#include "sim/position_filter.hpp"

namespace {

using flockd::sim::PositionFilter;
using flockd::sim::PositionFilterParams;
using V3 = Eigen::Vector3d;
using M3 = Eigen::Matrix3d;
constexpr double g = 9.81;

// A prediction with no attitude coupling (no specific force along body z): the
// translational model alone.
void predict(PositionFilter& f, const V3& a, double dt) {
  f.predict(a, M3::Identity(), 0.0, true, dt);
}

TEST_CASE("position filter: starts at kalman.initialX/Y/Z with the firmware's initial std") {
  PositionFilterParams params;
  params.initial = V3(1.0, 2.0, 0.0);
  PositionFilter f(params);
  CHECK(f.position() == V3(1.0, 2.0, 0.0));
  CHECK(f.velocity() == V3::Zero());
  // stdDevInitialPosition_xy 100 m, _z 1 m, stdDevInitialVelocity 0.01 m/s.
  CHECK(f.covariance(0)(0, 0) == doctest::Approx(1e4));
  CHECK(f.covariance(2)(0, 0) == doctest::Approx(1.0));
  CHECK(f.covariance(1)(1, 1) == doctest::Approx(1e-4));
  CHECK(f.covariance(0)(0, 1) == 0.0);
  // The first process noise bounds it at MAX_COVARIANCE: 1e4 -> 100 (std 10 m).
  f.add_process_noise(0.001);
  CHECK(f.covariance(0)(0, 0) == doctest::Approx(100.0));
  CHECK(f.covariance(2)(0, 0) == doctest::Approx(1.0 + 1e-12));  // (1.0 * 0.001^2)^2
}

// predictDt from rest with a = (0.5, 0, -1) m/s^2 over 10 ms: p = a dt^2 / 2 = 2.5e-5 m in
// x, v = a dt = 0.005 m/s; P = A P A' with A = [[1, dt], [0, 1]] and P = diag(1e4, 1e-4):
// P_pp = 1e4 + dt^2 1e-4 = 1e4 + 1e-8, P_pv = dt 1e-4 = 1e-6, P_vv = 1e-4.
TEST_CASE("position filter: predicts with the acceleration, P = A P A'") {
  PositionFilter f;
  predict(f, V3(0.5, 0.0, -1.0), 0.01);
  CHECK(f.position().x() == doctest::Approx(2.5e-5));
  CHECK(f.position().z() == doctest::Approx(-5e-5));
  CHECK(f.velocity().x() == doctest::Approx(0.005));
  CHECK(f.velocity().z() == doctest::Approx(-0.01));
  CHECK(f.covariance(0)(0, 0) == doctest::Approx(1e4 + 1e-8).epsilon(1e-12));
  CHECK(f.covariance(0)(0, 1) == doctest::Approx(1e-6));
  CHECK(f.covariance(0)(1, 0) == doctest::Approx(1e-6));
  CHECK(f.covariance(0)(1, 1) == doctest::Approx(1e-4));
}

// addProcessNoiseDt at 1 kHz: position (q dt^2)^2, velocity (q dt)^2, with
// procNoiseAcc_xy = 0.5 and procNoiseAcc_z = 1: x gets 2.5e-13 and 2.5e-7, z 1e-12 and 1e-6.
TEST_CASE("position filter: process noise as addProcessNoiseDt adds it") {
  PositionFilter f;
  const double vv_before = f.covariance(0)(1, 1);
  f.add_process_noise(0.001);
  CHECK(f.covariance(0)(1, 1) - vv_before == doctest::Approx(2.5e-7));
  CHECK(f.covariance(2)(1, 1) - vv_before == doctest::Approx(1e-6));
  // Roll and pitch: (measNoiseGyro_rollpitch dt)^2 = (0.1 x 0.001)^2 = 1e-8 on 0.01^2.
  CHECK(f.horizontal_covariance()(4, 4) == doctest::Approx(1e-4 + 1e-8));
  CHECK(f.horizontal_covariance()(5, 5) == doctest::Approx(1e-4 + 1e-8));
}

// The attitude error's Jacobian (kalman_core.c predictDt, A[PX][D1] = g dt, A[PY][D0] =
// -g dt at hover, level, yaw 0): over 10 ms from the initial covariance (attitude std 0.01
// rad), P_vx,d1 = dt g 1e-4 = 9.81e-6, P_vy,d0 = -9.81e-6, P_x,d1 = dt^2 / 2 g 1e-4 =
// 4.905e-8, and nothing between vx and d0. Yawed by 90 deg the body axes turn: body x is
// world y, body y is world -x, so P_vx,d0 = +9.81e-6 and P_vy,d1 = +9.81e-6.
TEST_CASE("position filter: the attitude error couples into velocity through g") {
  PositionFilter f;
  f.predict(V3::Zero(), M3::Identity(), g, true, 0.01);
  const auto& P = f.horizontal_covariance();  // x, y, vx, vy, d0, d1
  CHECK(P(2, 5) == doctest::Approx(9.81e-6));
  CHECK(P(3, 4) == doctest::Approx(-9.81e-6));
  CHECK(P(0, 5) == doctest::Approx(4.905e-8));
  CHECK(P(2, 4) == doctest::Approx(0.0));
  CHECK(f.velocity() == V3::Zero());  // no attitude error yet: nothing added

  PositionFilter yawed;
  const M3 yaw90 = Eigen::AngleAxisd(3.14159265358979323846 / 2, V3::UnitZ()).toRotationMatrix();
  yawed.predict(V3::Zero(), yaw90, g, true, 0.01);
  const auto& Q = yawed.horizontal_covariance();
  CHECK(Q(2, 4) == doctest::Approx(9.81e-6));
  CHECK(Q(3, 5) == doctest::Approx(9.81e-6));
  CHECK(Q(2, 5) == doctest::Approx(0.0).epsilon(1e-12));
}

// A drone that is pushed 0.1 m/s^2 along x that the prediction does not explain: fed exact
// positions at 100 Hz, the filter puts it down to a pitch error, d1 -> a / g = 0.0102 rad,
// and its velocity then follows the truth. The truth is integrated here by hand.
TEST_CASE("position filter: an unexplained push is learnt as an attitude error") {
  PositionFilter f;
  double x = 0.0, v = 0.0;
  const double push = 0.1, dt = 0.01;
  for (int i = 0; i < 3000; ++i) {
    for (int k = 0; k < 10; ++k) f.add_process_noise(0.001);
    x += v * dt + 0.5 * push * dt * dt;
    v += push * dt;
    f.predict(V3::Zero(), M3::Identity(), g, true, dt);
    f.update_position(V3(x, 0.0, 0.0), 0.01);
  }
  CHECK(f.attitude_error().y() == doctest::Approx(push / g).epsilon(0.05));
  CHECK(std::abs(f.attitude_error().x()) < 1e-4);
  CHECK(f.velocity().x() == doctest::Approx(v).epsilon(1e-3));
}

// From P = diag(1e4, 1e-4) (x and y; z has 1 m^2), a position measurement of std 0.01 m:
// K = P_pp / (P_pp + R) = 1e4 / (1e4 + 1e-4) = 1 - 1e-8: x goes to the measurement;
// P_pp = 1 / (1 / 1e4 + 1 / 1e-4) = 9.9999999e-5. In z, K = 1 / (1 + 1e-4) = 0.99990001,
// so z = 0.5 K = 0.49995 m. Then a predict over 1 s with no acceleration makes
// P = [[2e-4, 1e-4], [1e-4, 1e-4]] (P_pp + dt^2 P_vv, dt P_vv, P_vv), and a measurement of
// 0.2 m more (R = 1e-4): S = 3e-4, K = (2/3, 1/3): the position moves by 0.2 x 2/3 =
// 0.13333 m (on top of the 1 m it was at) and the velocity by 0.2 x 1/3 = 0.066667 m/s;
// P = P - K S K' = [[6.6667e-5, 3.3333e-5], [3.3333e-5, 6.6667e-5]].
TEST_CASE("position filter: a position measurement corrects position and, through P, velocity") {
  PositionFilter f;
  f.update_position(V3(1.0, -2.0, 0.5), 0.01);
  CHECK(f.position().x() == doctest::Approx(1.0).epsilon(1e-7));
  // x's update bounds the whole covariance (kalmanCoreScalarUpdate): P_yy is 100 by then,
  // K = 100 / (100 + 1e-4) = 1 - 1e-6, y = -1.999998.
  CHECK(std::abs(f.position().y() - -1.999998) < 1e-9);
  CHECK(f.position().z() == doctest::Approx(0.49995).epsilon(1e-6));
  CHECK(f.velocity() == V3::Zero());  // P_pv was 0
  CHECK(f.covariance(0)(0, 0) == doctest::Approx(9.9999999e-5).epsilon(1e-6));

  predict(f, V3::Zero(), 1.0);
  CHECK(f.covariance(0)(0, 0) == doctest::Approx(2e-4).epsilon(1e-6));
  CHECK(f.covariance(0)(0, 1) == doctest::Approx(1e-4).epsilon(1e-6));
  const double x0 = f.position().x();
  f.update_position(V3(x0 + 0.2, -2.0, 0.5), 0.01);
  CHECK(f.position().x() - x0 == doctest::Approx(0.133333).epsilon(1e-5));
  CHECK(f.velocity().x() == doctest::Approx(0.0666667).epsilon(1e-5));
  CHECK(f.covariance(0)(0, 0) == doctest::Approx(6.66667e-5).epsilon(1e-5));
  CHECK(f.covariance(0)(0, 1) == doctest::Approx(3.33333e-5).epsilon(1e-5));
  CHECK(f.covariance(0)(1, 1) == doctest::Approx(6.66667e-5).epsilon(1e-5));
}

// An exact measurement (std 0) would make P_pp 0: MIN_COVARIANCE keeps it at 1e-6.
TEST_CASE("position filter: the covariance bounds of kalmanCoreScalarUpdate") {
  PositionFilter f;
  f.update_position(V3(0.3, 0.0, 0.0), 0.0);
  CHECK(f.position().x() == doctest::Approx(0.3));
  CHECK(f.covariance(0)(0, 0) == doctest::Approx(1e-6));
  predict(f, V3::Zero(), 2000.0);  // P_vv 1e-4 over 2000 s: 400 m^2
  f.add_process_noise(0.001);
  CHECK(f.covariance(0)(0, 0) == doctest::Approx(100.0));
  CHECK(f.covariance(0)(0, 1) == doctest::Approx(0.2));  // dt P_vv = 2000 x 1e-4
}

// kalmanSupervisorIsStateWithinBounds: |position| <= kalman.maxPos (100 m) and |velocity| <=
// kalman.maxVel (10 m/s) on every axis.
TEST_CASE("position filter: within bounds up to kalman.maxPos and kalman.maxVel") {
  PositionFilter f;
  CHECK(f.within_bounds());
  f.update_position(V3(99.0, 0.0, 0.0), 0.0);
  CHECK(f.within_bounds());
  f.update_position(V3(101.0, 0.0, 0.0), 0.0);
  CHECK_FALSE(f.within_bounds());
  f.reset();
  predict(f, V3(0.0, -10.5, 0.0), 1.0);  // vy = -10.5 m/s
  CHECK_FALSE(f.within_bounds());
  f.reset();
  CHECK(f.within_bounds());
}

}  // namespace
