// controller_pid.c, position_controller_pid.c and attitude_pid_controller.c worked by hand
// with the cf2 defaults: position kp 2 (z: ki 0.5), velocity kp 25 ki 1 (z: kp 25 ki 15),
// attitude kp 6 ki 3 (yaw: kp 6 ki 1 kd 0.35), rate kp 250 ki 500 kd 2.5 (yaw: kp 120
// ki 16.7); position loop dt 0.01 s, attitude and rate dt 0.002 s.
#include <doctest/doctest.h>

#include <cmath>

#include "sim/controller/controller_pid.hpp"
#include "tests/sim/controller/fixtures.hpp"

namespace {

using namespace flockd::sim;
using namespace flockd::sim::test;
using V3 = Eigen::Vector3f;
using doctest::Approx;

// Step 10 runs the position loop (10 % 10 == 0) and the attitude loop (10 % 2 == 0).
constexpr StabilizerStep both_loops = 10;

}  // namespace

TEST_CASE("pid: position hold at the setpoint is hover thrust and no attitude command") {
  ControllerPid pid;
  const Control c =
      pid.update(position_setpoint(V3(1, 2, 0.5f)), level_state(V3(1, 2, 0.5f)), {}, both_loops);
  // every error 0: velocity target 0, roll and pitch 0, thrust = 0 * 1000 + base 36000
  CHECK(c.thrust == Approx(36000.0f));
  CHECK(c.roll == 0);
  CHECK(c.pitch == 0);
  CHECK(c.yaw == 0);
  CHECK(pid.velocity_target().norm() == Approx(0.0f));
}

TEST_CASE("pid: an x error goes through the whole cascade") {
  ControllerPid pid;
  const Control c =
      pid.update(position_setpoint(V3(0.1f, 0, 1)), level_state(V3(0, 0, 1)), {}, both_loops);
  // x error 0.1 m, kp 2 -> vx target 0.2 m/s
  CHECK(pid.velocity_target().x() == Approx(0.2f));
  // vx error 0.2: kp 25 -> 5; integral 0.2 * 0.01 = 0.002, ki 1 -> 0.002; pitch = -5.002
  // (negative: nose down towards +x in the legacy convention)
  CHECK(pid.attitude_desired().pitch == Approx(-5.002f));
  CHECK(pid.attitude_desired().roll == Approx(0.0f));
  // pitch error -5.002: kp 6 -> -30.012; integral -5.002 * 0.002 = -0.010004, ki 3 ->
  // -0.030012; pitch rate target -30.042012 deg/s
  CHECK(pid.rate_desired().pitch == Approx(-30.042012f));
  // rate error -30.042012: kp 250 -> -7510.503; integral * 0.002 = -0.060084, ki 500 ->
  // -30.042; D 0 (gyro 0, previous 0): -7540.545, truncated to int16 -7540
  CHECK(c.pitch == -7540);
  CHECK(c.roll == 0);
  CHECK(c.thrust == Approx(36000.0f));
}

TEST_CASE("pid: a y error tilts roll negative (towards +y)") {
  ControllerPid pid;
  pid.update(position_setpoint(V3(0, 0.3f, 1)), level_state(V3(0, 0, 1)), {}, both_loops);
  // 0.3 m * 2 = 0.6 m/s; 25 * 0.6 + 1 * 0.006 = 15.006; roll = -15.006
  CHECK(pid.velocity_target().y() == Approx(0.6f));
  CHECK(pid.attitude_desired().roll == Approx(-15.006f));
}

TEST_CASE("pid: x and y are controlled in the body-yaw frame") {
  ControllerPid pid;
  // yaw 90: world +x is body -y. x error 0.1 -> body y error -0.1 -> vy target -0.2;
  // 25 * -0.2 + 1 * -0.002 = -5.002; roll = +5.002; pitch 0, up to cosf(90 deg) = -4.4e-8
  // (times 0.2 m/s, times ~5 deg)
  pid.update(position_setpoint(V3(0.1f, 0, 1), 90.0f), level_state(V3(0, 0, 1), 90.0f), {},
             both_loops);
  CHECK(std::abs(pid.velocity_target().x()) < 1e-7f);
  CHECK(pid.velocity_target().y() == Approx(-0.2f));
  CHECK(pid.attitude_desired().roll == Approx(5.002f));
  CHECK(std::abs(pid.attitude_desired().pitch) < 1e-6f);
}

TEST_CASE("pid: the position loop's velocity is clamped to 1.1 m/s, the tilt to 20 degrees") {
  ControllerPid pid;
  pid.update(position_setpoint(V3(1, 0, 1)), level_state(V3(0, 0, 1)), {}, both_loops);
  // 1 m * 2 = 2 m/s -> xVelMax 1 * overhead 1.1 = 1.1 m/s
  CHECK(pid.velocity_target().x() == Approx(1.1f));
  // 25 * 1.1 + 1 * 0.011 = 27.511 -> the PID's limit 20 * 1.1 = 22 -> pitch -22 -> the
  // pitch limit 20
  CHECK(pid.attitude_desired().pitch == Approx(-20.0f));
  CHECK(pid.velocity_pid(0).integral() == Approx(0.011f).scale(0));
}

TEST_CASE("pid: z velocity is clamped to 1.1 m/s too") {
  ControllerPid pid;
  pid.update(position_setpoint(V3(0, 0, 3)), level_state(V3(0, 0, 1)), {}, both_loops);
  // z error 2: kp 2 -> 4; integral 0.02, ki 0.5 -> 0.01: 4.01 -> max(1, 0.5) * 1.1 = 1.1
  CHECK(pid.velocity_target().z() == Approx(1.1f));
}

TEST_CASE("pid: velocity mode flies the setpoint's velocity, rotated into the body-yaw frame") {
  SUBCASE("yaw 0") {
    ControllerPid pid;
    pid.update(velocity_setpoint(V3(0.4f, 0, 0)), level_state(V3(0, 0, 1)), {}, both_loops);
    // vx 0.4: 25 * 0.4 + 1 * 0.004 = 10.004; pitch -10.004
    CHECK(pid.attitude_desired().pitch == Approx(-10.004f));
  }
  SUBCASE("yaw 90: world +x is body -y") {
    ControllerPid pid;
    pid.update(velocity_setpoint(V3(0.4f, 0, 0)), level_state(V3(0, 0, 1), 90.0f), {}, both_loops);
    // body vy = 0 * cos 90 - 0.4 * sin 90 = -0.4: 25 * -0.4 - 0.004 = -10.004; roll +10.004
    CHECK(pid.velocity_target().y() == Approx(-0.4f));
    CHECK(pid.attitude_desired().roll == Approx(10.004f));
    // 0, up to cosf(90 deg) = -4.4e-8 times ~10 deg
    CHECK(std::abs(pid.attitude_desired().pitch) < 1e-6f);
  }
  SUBCASE("velocity_body: taken as it is") {
    ControllerPid pid;
    Setpoint sp = velocity_setpoint(V3(0.4f, 0, 0));
    sp.velocity_body = true;
    pid.update(sp, level_state(V3(0, 0, 1), 90.0f), {}, both_loops);
    CHECK(pid.velocity_target().x() == Approx(0.4f));
    CHECK(pid.attitude_desired().pitch == Approx(-10.004f));
  }
}

TEST_CASE("pid: velocity mode's tilt is clamped at 20 degrees") {
  ControllerPid pid;
  pid.update(velocity_setpoint(V3(0, 2, 0)), level_state(V3(0, 0, 1)), {}, both_loops);
  // 25 * 2 + 1 * 0.02 = 50.02 -> 22 -> roll -22 -> -20
  CHECK(pid.attitude_desired().roll == Approx(-20.0f));
}

TEST_CASE("pid: in absolute mode the setpoint's velocity and acceleration are ignored") {
  ControllerPid plain;
  ControllerPid fed;
  const State s = level_state(V3(0.5f, -0.5f, 1));
  Setpoint sp = position_setpoint(V3(0.5f, -0.5f, 1));
  const Control c0 = plain.update(sp, s, {}, both_loops);
  sp.velocity = V3(0.5f, -0.3f, 0.2f);
  sp.acceleration = V3(3, 2, 5);
  const Control c1 = fed.update(sp, s, {}, both_loops);
  // The position PIDs overwrite x, y and z velocity; kff is 0 and nothing reads the
  // acceleration: velocity target 0, level, hover thrust, exactly as without them.
  CHECK(fed.velocity_target().norm() == Approx(0.0f));
  CHECK(c1.thrust == Approx(36000.0f));
  CHECK(c1.thrust == c0.thrust);
  CHECK(c1.roll == c0.roll);
  CHECK(c1.pitch == c0.pitch);
  CHECK(fed.attitude_desired().pitch == 0.0f);
}

TEST_CASE("pid: the acceleration is ignored in velocity mode as well") {
  ControllerPid pid;
  Setpoint sp = velocity_setpoint(V3(0, 0, 0));
  sp.acceleration = V3(5, 5, 5);
  const Control c = pid.update(sp, level_state(V3(0, 0, 1)), {}, both_loops);
  CHECK(c.thrust == Approx(36000.0f));
  CHECK(pid.attitude_desired().roll == 0.0f);
  CHECK(pid.attitude_desired().pitch == 0.0f);
}

TEST_CASE("pid: z velocity with x and y absolute (modes are per axis)") {
  ControllerPid pid;
  Setpoint sp = position_setpoint(V3(0, 0, 1));
  sp.mode.z = StabMode::velocity;
  sp.velocity.z() = 0.2f;
  const Control c = pid.update(sp, level_state(V3(0, 0, 1)), {}, both_loops);
  // vz error 0.2: 25 * 0.2 = 5; integral 0.002, ki 15 -> 0.03: 5.03 * 1000 + 36000
  CHECK(c.thrust == Approx(41030.0f));
}

TEST_CASE("pid: thrust floor 20000 and ceiling 65535") {
  ControllerPid pid;
  const State at_1m = level_state(V3(0, 0, 1));
  SUBCASE("sinking: at least thrustMin") {
    // z error -1: -2 - 0.005 -> -1.1 m/s; 25 * -1.1 + 15 * -0.011 = -27.665;
    // -27665 + 36000 = 8335 -> 20000
    CHECK(pid.update(position_setpoint(V3(0, 0, 0)), at_1m, {}, both_loops).thrust ==
          Approx(20000.0f));
  }
  SUBCASE("climbing hard: the vz PID's limit 32767 / 1000, then UINT16_MAX") {
    // 25 * 2 + 15 * 0.02 = 50.3 -> 32.767; 32767 + 36000 = 68767 -> 65535
    CHECK(pid.update(velocity_setpoint(V3(0, 0, 2)), at_1m, {}, both_loops).thrust ==
          Approx(65535.0f));
    CHECK(pid.velocity_pid(2).integral() == Approx(0.02f).scale(0));
  }
  SUBCASE("climbing from the position loop: 1.1 m/s is within range") {
    // 1.1 m/s: 25 * 1.1 + 15 * 0.011 = 27.665 -> 27665 + 36000 = 63665
    CHECK(pid.update(position_setpoint(V3(0, 0, 2)), at_1m, {}, both_loops).thrust ==
          Approx(63665.0f));
  }
}

TEST_CASE("pid: the position loop runs every 10th step, the attitude loop every 2nd") {
  ControllerPid pid;
  const Setpoint sp = position_setpoint(V3(0.1f, 0, 1));
  const State at_setpoint = level_state(V3(0.1f, 0, 1));
  const State behind = level_state(V3(0, 0, 1));
  pid.update(sp, at_setpoint, {}, 10);
  for (StabilizerStep step = 11; step < 20; ++step) {
    pid.update(sp, behind, {}, step);
    // The 0.1 m error is not seen until step 20: still level, velocity target 0.
    CHECK(pid.velocity_target().x() == 0.0f);
    CHECK(pid.attitude_desired().pitch == 0.0f);
  }
  pid.update(sp, behind, {}, 20);
  // As in the cascade case: 0.2 m/s, pitch -5.002 (the vx integral starts at step 20)
  CHECK(pid.velocity_target().x() == Approx(0.2f));
  CHECK(pid.attitude_desired().pitch == Approx(-5.002f));
}

TEST_CASE("pid: odd steps leave roll, pitch and yaw commands as they were") {
  ControllerPid pid;
  const Setpoint sp = position_setpoint(V3(0.1f, 0, 1));
  const State s = level_state(V3(0, 0, 1));
  const Control c10 = pid.update(sp, s, {}, 10);
  SensorData spinning;
  spinning.gyro = V3(100, -100, 50);
  const Control c11 = pid.update(sp, s, spinning, 11);
  CHECK(c11.pitch == c10.pitch);
  CHECK(c11.roll == c10.roll);
  CHECK(c11.yaw == c10.yaw);
  CHECK(c11.thrust == c10.thrust);
  // Step 12 is an attitude step: the gyro now counts.
  const Control c12 = pid.update(sp, s, spinning, 12);
  CHECK(c12.roll != c10.roll);
}

TEST_CASE("pid: the rate loop sees the legacy pitch rate, -gyro.y") {
  ControllerPid pid;
  Setpoint sp = attitude_setpoint(0, 0, 30000);
  sp.mode.pitch = StabMode::velocity;
  sp.attitude_rate.pitch = 10.0f;
  SensorData sensors;
  sensors.gyro.y() = 4.0f;
  pid.update(sp, level_state(V3(0, 0, 1)), sensors, 2);
  // rate mode: the pitch rate target is the setpoint's 10; measured -4: error 14
  CHECK(pid.rate_desired().pitch == Approx(10.0f));
  CHECK(pid.rate_pid(1).error() == Approx(14.0f));
  // and the pitch attitude PID is held reset
  CHECK(pid.attitude_pid(1).integral() == 0.0f);
}

TEST_CASE("pid: manual roll and pitch with x or y disabled, thrust with z disabled") {
  ControllerPid pid;
  const Setpoint sp = attitude_setpoint(3.0f, -4.0f, 30000);
  const Control c = pid.update(sp, level_state(V3(0, 0, 1)), {}, both_loops);
  CHECK(pid.attitude_desired().roll == 3.0f);
  CHECK(pid.attitude_desired().pitch == -4.0f);
  CHECK(c.thrust == 30000.0f);
  // roll error 3: 6 * 3 + 3 * 0.006 = 18.018 deg/s
  CHECK(pid.rate_desired().roll == Approx(18.018f));
}

// The yaw cases start at step 10: before the position loop's first thrust, every step
// resets the PIDs and sets the desired yaw to the current one.
TEST_CASE("pid: yaw error is wrapped the short way round") {
  ControllerPid pid;
  const Setpoint sp = position_setpoint(V3(0, 0, 1), 170.0f);
  const State s = level_state(V3(0, 0, 1), -170.0f);
  pid.update(sp, s, {}, 10);
  // First attitude step: the derivative sees -(-170 - 0) / 0.002 = 85000, kd 0.35 ->
  // 29750 (pidReset leaves the previous measurement at 0: the firmware kicks once).
  // error 170 - -170 = 340 -> -20: P -120, I 1 * -0.04: 29750 - 120 - 0.04 = 29629.96
  CHECK(pid.rate_desired().yaw == Approx(29629.96f));
  pid.update(sp, s, {}, 12);
  // error -20 again: P -120, integral -0.08 -> I -0.08, D 0: -120.08 deg/s
  CHECK(pid.rate_desired().yaw == Approx(-120.08f));
  CHECK(pid.attitude_pid(2).error() == Approx(-20.0f));
}

TEST_CASE("pid: a yaw measurement crossing 180 kicks the yaw derivative (firmware as is)") {
  ControllerPid pid;
  const Setpoint sp = position_setpoint(V3(0, 0, 1), 180.0f);
  pid.update(sp, level_state(V3(0, 0, 1), 179.0f), {}, 10);
  pid.update(sp, level_state(V3(0, 0, 1), 179.0f), {}, 12);
  // error 1 twice: integral 0.004; D 0 on the second step: 6 + 0.004
  CHECK(pid.rate_desired().yaw == Approx(6.004f));
  pid.update(sp, level_state(V3(0, 0, 1), -179.0f), {}, 14);
  // error 180 - -179 = 359 -> -1: P -6; integral 0.004 - 0.002 = 0.002 -> I 0.002;
  // D: -(-179 - 179) / 0.002 = 179000, kd 0.35 -> 62650: -6 + 62650 + 0.002 = 62644.002
  CHECK(pid.rate_desired().yaw == Approx(62644.002f));
}

TEST_CASE("pid: a yaw rate moves the desired yaw, wrapped to [-180, 180]") {
  ControllerPid pid;
  const State s = level_state(V3(0, 0, 1), 179.9f);
  pid.update(position_setpoint(V3(0, 0, 1), 179.9f), s, {}, 10);
  CHECK(pid.attitude_desired().yaw == Approx(179.9f));
  Setpoint sp = position_setpoint(V3(0, 0, 1));
  sp.mode.yaw = StabMode::velocity;
  sp.attitude_rate.yaw = 100.0f;
  pid.update(sp, s, {}, 12);
  // 179.9 + 100 * 0.002 = 180.1 -> -179.9
  CHECK(pid.attitude_desired().yaw == Approx(-179.9f));
  pid.update(sp, s, {}, 13);  // not an attitude step: unchanged
  CHECK(pid.attitude_desired().yaw == Approx(-179.9f));
}

TEST_CASE("pid: yaw_max_delta keeps the rate-driven yaw near the current yaw") {
  PidControllerParams params;
  params.yaw_max_delta = 10.0f;
  ControllerPid pid(params);
  Setpoint sp = position_setpoint(V3(0, 0, 1));
  sp.mode.yaw = StabMode::velocity;
  sp.attitude_rate.yaw = 10000.0f;
  pid.update(sp, level_state(V3(0, 0, 1), 30.0f), {}, 10);
  // 0 + 10000 * 0.002 = 20; 20 - 30 = -10, not past -10: kept
  CHECK(pid.attitude_desired().yaw == Approx(20.0f));
  pid.update(sp, level_state(V3(0, 0, 1), 30.0f), {}, 12);
  // 20 + 20 = 40; 40 - 30 = 10, not past: kept; once more: 60 - 30 = 30 > 10 -> 30 + 10
  CHECK(pid.attitude_desired().yaw == Approx(40.0f));
  pid.update(sp, level_state(V3(0, 0, 1), 30.0f), {}, 14);
  CHECK(pid.attitude_desired().yaw == Approx(40.0f));
}

TEST_CASE("pid: the attitude and rate integrals stop at their limits; commands saturate") {
  ControllerPid pid;
  const Setpoint sp = attitude_setpoint(10.0f, 0.0f, 30000);
  const State s = level_state(V3(0, 0, 1));
  Control c;
  for (StabilizerStep step = 2; step <= 4000; step += 2) c = pid.update(sp, s, {}, step);
  // roll error 10 for 2000 steps: 10 * 0.002 * 2000 = 40 -> PID_ROLL_INTEGRATION_LIMIT 20
  CHECK(pid.attitude_pid(0).integral() == Approx(20.0f));
  // rate target 6 * 10 + 3 * 20 = 120 deg/s
  CHECK(pid.rate_desired().roll == Approx(120.0f));
  // rate integral -> PID_ROLL_RATE_INTEGRATION_LIMIT 33.3; 250 * 120 + 500 * 33.3 = 46650
  // -> int16 saturation 32767
  CHECK(pid.rate_pid(0).integral() == Approx(33.3f));
  CHECK(c.roll == 32767);
}

TEST_CASE("pid: zero thrust zeroes the commands, resets every PID and the desired yaw") {
  ControllerPid pid;
  pid.update(position_setpoint(V3(0.3f, 0, 2), 45.0f), level_state(V3(0, 0, 1)), {}, 10);
  CHECK(pid.velocity_pid(0).integral() != 0.0f);
  const Control c =
      pid.update(attitude_setpoint(5, 5, 0), level_state(V3(0, 0, 1), -60.0f), {}, 12);
  CHECK(c.thrust == 0.0f);
  CHECK(c.roll == 0);
  CHECK(c.pitch == 0);
  CHECK(c.yaw == 0);
  CHECK(pid.velocity_pid(0).integral() == 0.0f);
  CHECK(pid.position_pid(2).integral() == 0.0f);
  CHECK(pid.rate_pid(0).integral() == 0.0f);
  CHECK(pid.attitude_desired().yaw == -60.0f);
}

TEST_CASE("pid: before the first position step the thrust is 0, so nothing runs") {
  ControllerPid pid;
  // The firmware starts at step 1; steps 1 to 9 have no thrust yet.
  const Control c = pid.update(position_setpoint(V3(0, 0, 1)), level_state(V3(0, 0, 0)), {}, 2);
  CHECK(c.thrust == 0.0f);
  CHECK(c.pitch == 0);
}

TEST_CASE("pid: init restarts the position and velocity PIDs, not the attitude ones") {
  ControllerPid pid;
  State sinking = level_state(V3(0, 0, 1));
  sinking.velocity.z() = -0.1f;
  pid.update(attitude_setpoint(10, 0, 30000), sinking, {}, 10);
  // vz error 0 - -0.1 = 0.1 for one position step: 0.001
  CHECK(pid.velocity_pid(2).integral() == Approx(0.001f).scale(0));
  CHECK(pid.attitude_pid(0).integral() != 0.0f);
  pid.init();
  CHECK(pid.velocity_pid(2).integral() == 0.0f);
  // roll error 10 for one step: 0.02
  CHECK(pid.attitude_pid(0).integral() == Approx(0.02f).scale(0));
}

TEST_CASE("pid: a quaternion setpoint's yaw, when yaw itself is disabled") {
  ControllerPid pid;
  Setpoint sp = position_setpoint(V3(0, 0, 1));
  sp.mode.yaw = StabMode::disable;
  sp.mode.quat = StabMode::absolute;
  sp.attitude_quaternion = Eigen::Quaternionf(Eigen::AngleAxisf(radians(30.0f), V3::UnitZ()));
  pid.update(sp, level_state(V3(0, 0, 1)), {}, both_loops);
  // q = (cos 15, 0, 0, sin 15): atan2(2 cos 15 sin 15, 1 - 2 sin^2 15) = atan2(sin 30, cos 30)
  CHECK(pid.attitude_desired().yaw == Approx(30.0f));
}

TEST_CASE("firmware types: the estimator's legacy Euler angles and capAngle") {
  // +10 degrees about y (right-handed: nose down) is a legacy pitch of -10:
  // q = (cos 5, 0, sin 5, 0); asin(-2 (x z - w y)) = asin(2 cos 5 sin 5) = 10 -> -10
  const State s = state_from_pose(
      V3::Zero(), V3::Zero(), Eigen::Quaternionf(Eigen::AngleAxisf(radians(10.0f), V3::UnitY())));
  CHECK(s.attitude.pitch == Approx(-10.0f));
  CHECK(s.attitude.roll == Approx(0.0f));
  // +10 about x (right side down) is a roll of +10, not inverted
  const State r = state_from_pose(
      V3::Zero(), V3::Zero(), Eigen::Quaternionf(Eigen::AngleAxisf(radians(10.0f), V3::UnitX())));
  CHECK(r.attitude.roll == Approx(10.0f));
  // whole turns off until within [-180, 180]; the ends stay
  CHECK(cap_angle(540.0f) == Approx(180.0f));
  CHECK(cap_angle(-540.0f) == Approx(-180.0f));
  CHECK(cap_angle(190.0f) == Approx(-170.0f));
  CHECK(cap_angle(1.0e7f) == Approx(-80.0f));  // 1e7 = 27777 * 360 + 280 -> 280 - 360
}
