// controller_mellinger.c worked by hand with its defaults: mass 0.027 kg, massThrust
// 132000, kp_xy 0.4 kd_xy 0.2 ki_xy 0.05, kp_z 1.25 kd_z 0.4 ki_z 0.05, kR_xy 70000
// kw_xy 20000, kR_z 60000 kw_z 12000 ki_m_z 500, kd_omega_rp 200; dt 0.002 s; g 9.81.
// Hover force m g = 0.027 * 9.81 = 0.26487 N -> 132000 * 0.26487 = 34962.84.
#include <doctest/doctest.h>

#include "sim/controller/controller_mellinger.hpp"
#include "tests/sim/controller/fixtures.hpp"

namespace {

using namespace flockd::sim;
using namespace flockd::sim::test;
using V3 = Eigen::Vector3f;
using doctest::Approx;

}  // namespace

TEST_CASE("mellinger: hover at the setpoint is m g of thrust and no moment") {
  ControllerMellinger mel;
  const Control c = mel.update(position_setpoint(V3(1, 1, 1)), level_state(V3(1, 1, 1)), {}, 2);
  CHECK(c.thrust == Approx(34962.84f));
  CHECK(c.roll == 0);
  CHECK(c.pitch == 0);
  CHECK(c.yaw == 0);
  CHECK(mel.z_axis_desired().z() == Approx(1.0f));
}

TEST_CASE("mellinger: the x acceleration feed-forward tilts the desired thrust axis") {
  ControllerMellinger mel;
  Setpoint sp = position_setpoint(V3(0, 0, 1));
  sp.acceleration.x() = 1.0f;
  const Control c = mel.update(sp, level_state(V3(0, 0, 1)), {}, 2);
  // F = (0.027 * 1, 0, 0.26487): only F . z_body = 0.26487 is thrust: 34962.84, unchanged
  CHECK(mel.target_thrust().x() == Approx(0.027f).scale(0));
  CHECK(c.thrust == Approx(34962.84f));
  // |F| = sqrt(0.027^2 + 0.26487^2) = 0.2662426; z_d = (0.1014113, 0, 0.9948436)
  CHECK(mel.z_axis_desired().x() == Approx(0.1014113f).scale(0));
  // yaw 0: y_d = z_d x (1, 0, 0) normed = (0, 1, 0); x_d = y_d x z_d = (c, 0, -s).
  // R = I: R_d^T - R_d has (0, 2) = -s - s = -2s: vee y = -0.2028225, negated (legacy)
  // 0.2028225; M_y = -70000 * 0.2028225 = -14197.58 -> pitch -14197: nose down for +x
  CHECK(mel.attitude_error().y() == Approx(0.2028225f));
  CHECK(c.pitch == -14197);
  CHECK(c.roll == 0);
}

TEST_CASE("mellinger: the z acceleration feed-forward adds m a_z of thrust") {
  ControllerMellinger mel;
  Setpoint sp = position_setpoint(V3(0, 0, 1));
  sp.acceleration.z() = 1.0f;
  const Control c = mel.update(sp, level_state(V3(0, 0, 1)), {}, 2);
  // 0.027 * (1 + 9.81) = 0.29187 N; * 132000 = 38526.84
  CHECK(c.thrust == Approx(38526.84f));
  CHECK(c.pitch == 0);
}

TEST_CASE("mellinger: position and velocity errors, and the velocity feed-forward") {
  SUBCASE("position: kp plus the first integral step") {
    ControllerMellinger mel;
    mel.update(position_setpoint(V3(0.1f, 0, 1.2f)), level_state(V3(0, 0, 1)), {}, 2);
    // x: 0.4 * 0.1 + 0.05 * (0.1 * 0.002) = 0.04 + 0.00001 = 0.04001
    CHECK(mel.target_thrust().x() == Approx(0.04001f).scale(0));
    // z: 0.26487 + 1.25 * 0.2 + 0.05 * (0.2 * 0.002) = 0.26487 + 0.25 + 0.00002 = 0.51489
    CHECK(mel.target_thrust().z() == Approx(0.51489f));
  }
  SUBCASE("velocity setpoint: kd * (v_sp - v)") {
    ControllerMellinger mel;
    Setpoint sp = position_setpoint(V3(0, 0, 1));
    sp.velocity = V3(0.5f, 0, 0);
    mel.update(sp, level_state(V3(0, 0, 1)), {}, 2);
    // 0.2 * 0.5 = 0.1 N towards +x
    CHECK(mel.target_thrust().x() == Approx(0.1f).scale(0));
  }
  SUBCASE("the thrust is not clamped here: 132000 * 0.51489 = 67965.48") {
    ControllerMellinger mel;
    const Control c =
        mel.update(position_setpoint(V3(0, 0, 1.2f)), level_state(V3(0, 0, 1)), {}, 2);
    CHECK(c.thrust == Approx(67965.48f));
  }
}

TEST_CASE("mellinger: the position integrals stop at i_range_xy 2 and i_range_z 0.4") {
  ControllerMellinger mel;
  const Setpoint sp = position_setpoint(V3(10, -10, 2));
  const State s = level_state(V3(0, 0, 1));
  for (StabilizerStep step = 2; step <= 1000; step += 2) mel.update(sp, s, {}, step);
  // x: 10 * 0.002 = 0.02 a step, 500 steps -> 10 -> 2; y -> -2; z: 1 * 0.002 * 500 = 1 -> 0.4
  CHECK(mel.position_integral().x() == Approx(2.0f));
  CHECK(mel.position_integral().y() == Approx(-2.0f));
  CHECK(mel.position_integral().z() == Approx(0.4f));
}

TEST_CASE("mellinger: yaw error from the desired frame") {
  ControllerMellinger mel;
  const Control c =
      mel.update(position_setpoint(V3(0, 0, 1), 10.0f), level_state(V3(0, 0, 1)), {}, 2);
  // z_d = z; x_c = (cos 10, sin 10, 0): R_d = Rz(10). R_d^T - R_d has (1, 0) = -2 sin 10
  // = -0.3472964: e_R z. M_z = -60000 * -0.3472964 + 500 * (0.3472964 * 0.002)
  // = 20837.78 + 0.347 = 20838.13; yaw command = -M_z -> -20838
  CHECK(mel.attitude_error().z() == Approx(-0.3472964f));
  CHECK(c.yaw == -20838);
}

TEST_CASE("mellinger: large moments are clamped to 32000") {
  ControllerMellinger mel;
  const Control c =
      mel.update(position_setpoint(V3(0, 0, 1), 90.0f), level_state(V3(0, 0, 1)), {}, 2);
  // yaw 90: e_R z = -2; M_z = 120000 + 500 * 0.004 = 120002 -> -32000
  CHECK(c.yaw == -32000);
}

TEST_CASE("mellinger: rate damping and the rate derivative, which remembers the last rate") {
  ControllerMellinger mel;
  SensorData rolling;
  rolling.gyro.x() = 10.0f;
  const Setpoint sp = position_setpoint(V3(0, 0, 1));
  const State s = level_state(V3(0, 0, 1));
  Control c = mel.update(sp, s, rolling, 2);
  // e_w x = 0 - radians(10) = -0.1745329: kw 20000 -> -3490.659; derivative from the
  // initial 0: (0 - 0.1745329) / 0.002 = -87.26646, kd_omega 200 -> -17453.29;
  // M_x = -20943.95 -> -20943
  CHECK(c.roll == -20943);
  c = mel.update(sp, s, rolling, 4);
  // same rate again: derivative 0, M_x = -3490.659 -> -3490
  CHECK(c.roll == -3490);
}

TEST_CASE("mellinger: the gyro's y is negated for the legacy pitch") {
  ControllerMellinger mel;
  SensorData pitching;
  pitching.gyro.y() = 10.0f;
  const Control c1 =
      mel.update(position_setpoint(V3(0, 0, 1)), level_state(V3(0, 0, 1)), pitching, 2);
  // measured legacy pitch rate -radians(10) = -0.1745329; e_w y = 0 + 0.1745329:
  // 20000 * 0.1745329 = 3490.659; derivative (0 - -0.1745329) / 0.002 = 87.26646, * 200 =
  // 17453.29: M_y = 20943.95 -> 20943
  CHECK(c1.pitch == 20943);
}

TEST_CASE("mellinger: runs every 2nd step; odd steps keep the control") {
  ControllerMellinger mel;
  const Control c2 = mel.update(position_setpoint(V3(0, 0, 1)), level_state(V3(0, 0, 1)), {}, 2);
  const Control c3 = mel.update(position_setpoint(V3(5, 5, 5)), level_state(V3(0, 0, 1)), {}, 3);
  CHECK(c3.thrust == c2.thrust);
  CHECK(c3.pitch == c2.pitch);
  CHECK(mel.position_integral().norm() == 0.0f);  // no integration on an odd step
}

TEST_CASE("mellinger: attitude mode (x not absolute) holds z without acceleration feed-forward") {
  ControllerMellinger mel;
  Setpoint sp = attitude_setpoint(0.0f, -5.0f, 0.0f);
  sp.mode.z = StabMode::absolute;  // the level-out: x, y disabled, z kept
  sp.position.z() = 1.0f;
  sp.acceleration.z() = 5.0f;
  const Control c = mel.update(sp, level_state(V3(0, 0, 1)), {}, 2);
  // F = (-sin(-5 deg), -sin 0, m g) = (0.0871557, 0, 0.26487); the 5 m/s^2 is ignored
  CHECK(mel.target_thrust().x() == Approx(0.0871557f).scale(0));
  CHECK(c.thrust == Approx(34962.84f));
}

TEST_CASE("mellinger: z disabled takes the setpoint's thrust; 0 resets the integrals") {
  ControllerMellinger mel;
  mel.update(position_setpoint(V3(1, 1, 2)), level_state(V3(0, 0, 1)), {}, 2);
  CHECK(mel.position_integral().norm() > 0.0f);
  Setpoint sp = attitude_setpoint(0, 0, 25000);
  Control c = mel.update(sp, level_state(V3(0, 0, 1)), {}, 4);
  CHECK(c.thrust == 25000.0f);
  sp.thrust = 0.0f;
  c = mel.update(sp, level_state(V3(0, 0, 1)), {}, 6);
  CHECK(c.thrust == 0.0f);
  CHECK(c.roll == 0);
  CHECK(c.pitch == 0);
  CHECK(c.yaw == 0);
  CHECK(mel.position_integral().norm() == 0.0f);
  CHECK(mel.moment_integral().norm() == 0.0f);
}
