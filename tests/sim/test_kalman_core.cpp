// The firmware's Kalman filter, whole. Every expected value is worked out by hand from
// kalman_core.c's equations (kalmanCoreInit, predictDt, addProcessNoiseDt,
// kalmanCoreScalarUpdate, kalmanCoreFinalize) and its defaults, with the arithmetic beside
// it; none comes from the code under test.
#include <doctest/doctest.h>

#include <Eigen/Geometry>
#include <cmath>

#include "sim/kalman_core.hpp"

namespace {

// doctest's Approx allows epsilon * (1 + |value|) by default, which for the small values
// here would accept almost anything: every comparison is relative to the value alone.
doctest::Approx approx(double value) {
  return doctest::Approx(value).scale(0.0);
}

using flockd::sim::KalmanCore;
using flockd::sim::KalmanCoreParams;
using V3 = Eigen::Vector3d;
using K = KalmanCore;
constexpr double g = 9.81;
constexpr double pi = 3.14159265358979323846;

// The accelerometer of a level drone whose thrust holds it: 9.81 m/s^2 along body z.
const V3 hover(0.0, 0.0, g);

V3 rotation_vector(const Eigen::Quaterniond& q) {
  const Eigen::AngleAxisd a(q);
  return a.angle() * a.axis();
}

TEST_CASE("kalman core: starts at kalman.initialX/Y/Z and initialYaw with the firmware's std") {
  KalmanCoreParams params;
  params.initial = V3(1.0, 2.0, 0.0);
  params.initial_yaw = pi / 2;
  KalmanCore f(params);
  CHECK(f.position() == V3(1.0, 2.0, 0.0));
  CHECK(f.velocity() == V3::Zero());
  // The quaternion at the initial yaw, level: (cos 45 deg, 0, 0, sin 45 deg) ...
  CHECK(f.attitude().w() == approx(std::sqrt(0.5)));
  CHECK(f.attitude().z() == approx(std::sqrt(0.5)));
  // ... but R the identity until the first finalize (kalmanCoreInit says so).
  CHECK(f.rotation() == Eigen::Matrix3d::Identity());
  // stdDevInitialPosition_xy 100 m, _z 1 m, velocity 0.01 m/s, attitude 0.01 rad.
  CHECK(f.covariance()(K::x, K::x) == approx(1e4));
  CHECK(f.covariance()(K::z, K::z) == approx(1.0));
  CHECK(f.covariance()(K::py, K::py) == approx(1e-4));
  CHECK(f.covariance()(K::d2, K::d2) == approx(1e-4));
  CHECK(f.covariance()(K::x, K::px) == 0.0);
  // The first process noise bounds it at MAX_COVARIANCE: 1e4 -> 100 (std 10 m).
  f.add_process_noise(0.001);
  CHECK(f.covariance()(K::x, K::x) == approx(100.0));
  CHECK(f.covariance()(K::z, K::z) == approx(1.0 + 1e-12));  // (1.0 * 0.001^2)^2
}

// On the ground the whole accelerometer counts: level, reading (0.5, 0, 8.81) m/s^2 over
// 10 ms, the body accelerates by (0.5, 0, 8.81 - 9.81): p = a dt^2 / 2 = (2.5e-5, 0, -5e-5) m,
// v = a dt = (0.005, 0, -0.01) m/s. In flight only body z counts: x stays put.
TEST_CASE("kalman core: predicts from the accelerometer, all of it on the ground, z in flight") {
  KalmanCore ground;
  ground.predict(V3(0.5, 0.0, g - 1.0), V3::Zero(), 0.01, false);
  CHECK(ground.position().x() == approx(2.5e-5));
  CHECK(ground.position().z() == approx(-5e-5));
  CHECK(ground.velocity().x() == approx(0.005));
  CHECK(ground.velocity().z() == approx(-0.01));

  KalmanCore flying;
  flying.predict(V3(0.5, 0.0, g - 1.0), V3::Zero(), 0.01, true);
  CHECK(flying.position().x() == 0.0);
  CHECK(flying.velocity().x() == 0.0);
  CHECK(flying.velocity().z() == approx(-0.01));
}

// The covariance through the linearised dynamics at hover, level, from the initial P, over
// 10 ms: P_x,px = dt P_px = 1e-6; the tilt couples into the body velocity through g
// (A[PX][D1] = g R22 dt, A[PY][D0] = -g R22 dt): P_px,d1 = 9.81e-6, P_py,d0 = -9.81e-6; and
// into position only a step later (forward Euler: P_x,d1 = 0 after one).
TEST_CASE("kalman core: the attitude error couples into velocity through g") {
  KalmanCore f;
  f.predict(hover, V3::Zero(), 0.01, true);
  const auto& P = f.covariance();
  CHECK(P(K::x, K::px) == approx(1e-6));
  CHECK(P(K::px, K::d1) == approx(9.81e-6));
  CHECK(P(K::py, K::d0) == approx(-9.81e-6));
  CHECK(P(K::px, K::d0) == 0.0);
  CHECK(P(K::x, K::d1) == 0.0);
  CHECK(f.velocity() == V3::Zero());  // hover: nothing moves
  f.predict(hover, V3::Zero(), 0.01, true);
  // Second step: P_x,d1 = dt P_px,d1 = 0.01 x 9.81e-6.
  CHECK(f.covariance()(K::x, K::d1) == approx(9.81e-8));
}

// Moving at 1 m/s along body x (10 ms on the ground reading 100 m/s^2 gets it there), a yaw
// error would shift the position sideways: A[Y][D2] = (p_x R11 - p_y R10) dt = dt and
// A[Z][D1] = -p_x R22 dt = -dt, so after the next prediction P_y,d2 = dt P_d2 = 1e-6 and
// P_z,d1 = -dt P_d1 = -1e-6: a position innovation at speed moves the attitude estimate.
TEST_CASE("kalman core: at speed the attitude error couples into position") {
  KalmanCore f;
  f.predict(V3(100.0, 0.0, g), V3::Zero(), 0.01, false);
  REQUIRE(f.velocity().x() == approx(1.0));
  f.predict(hover, V3::Zero(), 0.01, true);
  CHECK(f.covariance()(K::y, K::d2) == approx(1e-6));
  CHECK(f.covariance()(K::z, K::d1) == approx(-1e-6));
}

// The velocity state is in the body frame, with the gyro's rotation terms: at 1 m/s along
// body x, turning at 1 rad/s in yaw for 10 ms, p += dt (-w x p) = (1, -0.01, 0): the body
// turned under a velocity that did not. After the finalize R holds the new yaw (0.01 rad) and
// the velocity in the world is R p = (cos 0.01 + 0.01 sin 0.01, sin 0.01 - 0.01 cos 0.01) =
// (1.00005, 0.0000002): still along world x.
TEST_CASE("kalman core: body-frame velocity turns against the gyro, the world's holds") {
  KalmanCore f;
  f.predict(V3(100.0, 0.0, g), V3::Zero(), 0.01, false);
  f.finalize();
  f.predict(hover, V3(0.0, 0.0, 1.0), 0.01, true);
  CHECK(f.state()[K::px] == approx(1.0));
  CHECK(f.state()[K::py] == approx(-0.01));
  CHECK(f.position().x() == approx(0.005 + 0.01));  // the ground step's, then p dt
  CHECK(f.finalize());
  CHECK(rotation_vector(f.attitude()).z() == approx(0.01).epsilon(1e-3));
  CHECK(f.velocity().x() == approx(1.00005).epsilon(1e-6));
  CHECK(std::abs(f.velocity().y()) < 1e-6);
}

// addProcessNoiseDt at 1 kHz: position (q dt^2)^2, velocity (q dt)^2, with
// procNoiseAcc_xy = 0.5 and procNoiseAcc_z = 1: x gets 2.5e-13 and 2.5e-7, z 1e-12 and 1e-6;
// the attitude (measNoiseGyro 0.1 x 0.001)^2 = 1e-8 on each of roll, pitch and yaw.
TEST_CASE("kalman core: process noise as addProcessNoiseDt adds it") {
  KalmanCore f;
  f.add_process_noise(0.001);
  const auto& P = f.covariance();
  CHECK(P(K::px, K::px) == approx(1e-4 + 2.5e-7));
  CHECK(P(K::pz, K::pz) == approx(1e-4 + 1e-6));
  CHECK(P(K::z, K::z) == approx(1.0 + 1e-12));
  CHECK(P(K::d0, K::d0) == approx(1e-4 + 1e-8));
  CHECK(P(K::d2, K::d2) == approx(1e-4 + 1e-8));
}

// A drone pushed 0.1 m/s^2 along x by something the prediction does not see: fed exact
// positions at 100 Hz, the filter explains it as a pitch (about body y), since a tilted
// thrust of g pushes g sin(theta) sideways: all of it would be a / g = 0.0102 rad. But
// kalmanCoreFinalize folds the attitude error into the quaternion only when a component
// exceeds 1e-4 rad, and zeroes it in any case: once each update's share of the tilt is
// below that, the tilt learnt stays where it is, short of a / g, for good. The rest of the
// push the filter carries as a velocity innovation: its velocity stays within 1 % of the
// truth. The truth is integrated here by hand.
TEST_CASE("kalman core: an unexplained push is learnt as a tilt, until the steps get small") {
  KalmanCore f;
  double x = 0.0, v = 0.0;
  const double push = 0.1, dt = 0.01;
  V3 at_10s = V3::Zero();
  for (int i = 0; i < 3000; ++i) {
    for (int k = 0; k < 10; ++k) f.add_process_noise(0.001);
    x += v * dt + 0.5 * push * dt * dt;
    v += push * dt;
    f.predict(hover, V3::Zero(), dt, true);
    f.update_position(V3(x, 0.0, 0.0), 0.01);
    f.finalize();
    if (i == 999) at_10s = rotation_vector(f.attitude());
  }
  const V3 tilt = rotation_vector(f.attitude());
  MESSAGE("the tilt learnt: ", tilt.y(), " rad of ", push / g);
  CHECK(tilt.y() > 0.5 * push / g);
  CHECK(tilt.y() < push / g - 1e-4);
  CHECK(tilt == at_10s);  // frozen: no correction since then was big enough to keep
  CHECK(std::abs(tilt.x()) < 1e-4);
  CHECK(f.velocity().x() == approx(v).epsilon(0.01));
}

// From P = diag(1e4, 1e4, 1, ...), a position measurement of std 0.01 m: K = 1e4 / (1e4 +
// 1e-4) = 1 - 1e-8, x goes to it; P_xx = 1 / (1 / 1e4 + 1 / 1e-4) = 9.9999999e-5. x's update
// bounds the whole covariance, so P_yy is 100 by y's: y = -2 x 100 / (100 + 1e-4) =
// -1.999998. In z, K = 1 / (1 + 1e-4): z = 0.49995. Then 1 s of prediction at rest (on the
// ground, level): P_xx = 1e-4 + dt^2 P_px = 2e-4, P_x,px = dt P_px = 1e-4, and the tilt's
// share of the velocity's, P_px = 1e-4 + (g dt)^2 P_d1 = 1e-4 (1 + 96.2361) = 9.72361e-3. A
// measurement 0.2 m further (R = 1e-4): S = 3e-4, K_x = 2/3, K_px = 1/3: the position moves
// 0.13333 m, the velocity 0.066667 m/s; P_xx = 2e-4 - 4e-8 / 3e-4 = 6.6667e-5.
TEST_CASE("kalman core: a position measurement corrects position and, through P, velocity") {
  KalmanCore f;
  f.update_position(V3(1.0, -2.0, 0.5), 0.01);
  CHECK(f.position().x() == approx(1.0).epsilon(1e-7));
  CHECK(std::abs(f.position().y() - -1.999998) < 1e-9);
  CHECK(f.position().z() == approx(0.49995).epsilon(1e-6));
  CHECK(f.velocity() == V3::Zero());  // P_x,px was 0
  CHECK(f.covariance()(K::x, K::x) == approx(9.9999999e-5).epsilon(1e-6));

  f.predict(hover, V3::Zero(), 1.0, false);
  CHECK(f.covariance()(K::x, K::x) == approx(2e-4).epsilon(1e-6));
  CHECK(f.covariance()(K::x, K::px) == approx(1e-4).epsilon(1e-6));
  CHECK(f.covariance()(K::px, K::px) == approx(9.72361e-3).epsilon(1e-5));
  const double x0 = f.position().x();
  f.update_position(V3(x0 + 0.2, -2.0, 0.5), 0.01);
  CHECK(f.position().x() - x0 == approx(0.133333).epsilon(1e-5));
  CHECK(f.velocity().x() == approx(0.0666667).epsilon(1e-5));
  CHECK(f.covariance()(K::x, K::x) == approx(6.66667e-5).epsilon(1e-5));
}

// kalmanCoreFinalize folds the attitude error into the quaternion and zeroes it; the body
// velocity stays, so the world velocity turns with the correction. At 1 m/s along x, a yaw
// error of 0.1 rad learnt (a direct measurement of d2, std 1e-6: K = 1e-4 / (1e-4 + 1e-12))
// leaves yaw 0.1 rad and the world velocity (cos 0.1, sin 0.1) = (0.995004, 0.0998334).
TEST_CASE("kalman core: finalize folds the attitude error into the attitude") {
  KalmanCore f;
  f.predict(V3(100.0, 0.0, g), V3::Zero(), 0.01, false);
  f.finalize();
  KalmanCore::State h = KalmanCore::State::Zero();
  h[K::d2] = 1.0;
  f.scalar_update(h, 0.1, 1e-6);
  CHECK(f.state()[K::d2] == approx(0.1).epsilon(1e-6));
  CHECK(f.velocity().x() == approx(1.0));  // R not yet turned
  CHECK(f.finalize());
  CHECK(f.state()[K::d2] == 0.0);
  CHECK(rotation_vector(f.attitude()).z() == approx(0.1).epsilon(1e-4));
  CHECK(f.velocity().x() == approx(0.995004).epsilon(1e-5));
  CHECK(f.velocity().y() == approx(0.0998334).epsilon(1e-5));
  CHECK_FALSE(f.finalize());  // nothing new since
}

// On the ground (ROLLPITCH_ZERO_REVERSION 0.001 per prediction) a roll of 0.1 rad decays
// towards the initial attitude: the quaternion (cos 0.05, sin 0.05, 0, 0) blended 0.999 :
// 0.001 with (1, 0, 0, 0) is (0.998751, 0.049929) before normalising: 2 atan2 = 0.099900
// rad; for small angles the vector part shrinks by 0.999 a prediction, so 1000 of them
// (10 s) leave 0.1 x 0.999^1000 = 0.0368 rad. In flight it does not decay.
TEST_CASE("kalman core: on the ground the tilt reverts to level") {
  KalmanCore f;
  f.turn(Eigen::Quaterniond(Eigen::AngleAxisd(0.1, V3::UnitX())));
  KalmanCore flying = f;
  f.predict(hover, V3::Zero(), 0.01, false);
  CHECK(rotation_vector(f.attitude()).x() == approx(0.099900).epsilon(1e-5));
  for (int i = 1; i < 1000; ++i) f.predict(hover, V3::Zero(), 0.01, false);
  CHECK(rotation_vector(f.attitude()).x() == approx(0.0368).epsilon(0.02));
  for (int i = 0; i < 100; ++i) flying.predict(hover, V3::Zero(), 0.01, true);
  CHECK(rotation_vector(flying.attitude()).x() == approx(0.1).epsilon(1e-4));
}

// An exact measurement (std 0) would make P_xx 0: MIN_COVARIANCE keeps it at 1e-6. A long
// prediction blows P up; MAX_COVARIANCE caps it at 100, the cross term stays dt P_px.
TEST_CASE("kalman core: the covariance bounds") {
  KalmanCore f;
  f.update_position(V3(0.3, 0.0, 0.0), 0.0);
  CHECK(f.position().x() == approx(0.3));
  CHECK(f.covariance()(K::x, K::x) == approx(1e-6));
  f.predict(hover, V3::Zero(), 2000.0, false);  // P_px 1e-4 over 2000 s: 400 m^2
  f.add_process_noise(0.001);
  CHECK(f.covariance()(K::x, K::x) == approx(100.0));
  CHECK(f.covariance()(K::x, K::px) == approx(0.2));  // dt P_px = 2000 x 1e-4
}

// kalmanSupervisorIsStateWithinBounds: |position| <= kalman.maxPos (100 m) and |body
// velocity| <= kalman.maxVel (10 m/s) on every axis.
TEST_CASE("kalman core: within bounds up to kalman.maxPos and kalman.maxVel") {
  KalmanCore f;
  CHECK(f.within_bounds());
  f.update_position(V3(99.0, 0.0, 0.0), 0.0);
  CHECK(f.within_bounds());
  f.update_position(V3(101.0, 0.0, 0.0), 0.0);
  CHECK_FALSE(f.within_bounds());
  f.reset();
  f.predict(V3(0.0, -10.5, g), V3::Zero(), 1.0, false);  // vy = -10.5 m/s
  CHECK_FALSE(f.within_bounds());
  f.reset();
  CHECK(f.within_bounds());
}

}  // namespace
