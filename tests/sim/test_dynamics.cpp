// The simulated Crazyflie's flight: a rigid body flown by the firmware's controllers.
// Expected values are derived from the firmware's gains and the airframe's identification
// (sim/dynamics.hpp, docs/controllers.md), with the arithmetic beside them.
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <tuple>
#include <vector>

#include "sim/dynamics.hpp"

namespace {

// doctest's Approx allows epsilon * (1 + |value|) by default, which for the small values
// here would accept almost anything: every comparison is relative to the value alone.
doctest::Approx approx(double value) {
  return doctest::Approx(value).scale(0.0);
}

using namespace flockd::sim;
using Kind = SimSetpoint::Kind;
using V3 = Eigen::Vector3d;

constexpr double pi = 3.14159265358979323846;
constexpr double g = SimDynamicsParams::gravity;
constexpr std::uint64_t seed = 42;
constexpr std::uint8_t pid = 1;
constexpr std::uint8_t mellinger = 2;

SimSetpoint position_sp(const V3& p, double yaw = 0.0) {
  SimSetpoint sp;
  sp.kind = Kind::position;
  sp.position = p;
  sp.yaw = yaw;
  return sp;
}

SimSetpoint full_state_sp(const V3& p, const V3& v, const V3& a) {
  SimSetpoint sp;
  sp.kind = Kind::full_state;
  sp.position = p;
  sp.velocity = v;
  sp.acceleration = a;
  return sp;
}

SimSetpoint kind_sp(Kind k) {
  SimSetpoint sp;
  sp.kind = k;
  return sp;
}

// The airframe flown on the true state: the controllers' own equilibria and step
// responses, worked out by hand, are checked on the truth (the estimator has tests of its
// own).
SimDynamicsParams noiseless() {
  SimDynamicsParams p;
  p.estimate_model = SimDynamicsParams::EstimateModel::truth;
  return p;
}

// Takes off from below `at` and hovers there on `controller` until the slow integrator
// tails (PID: PID_POS_Z_KI / KP = 0.25 /s; Mellinger: ki_z / kp_z = 0.04 /s) are small.
SimulatedDynamics hovering(const V3& at, std::uint8_t controller = pid, double seconds = 25.0) {
  SimulatedDynamics d(noiseless(), seed);
  d.reset(V3(at.x(), at.y(), 0.0), 0.0);
  d.set_controller_param(controller);
  d.command(position_sp(at));
  d.step(seconds);
  return d;
}

struct StepResponse {
  double peak = 0.0;         // m, largest x
  double t95 = -1.0;         // s, first time within 5 % of the 1 m
  double settled = 0.0;      // s, last time outside +-5 cm
  double max_z_error = 0.0;  // m
};

StepResponse step_x(std::uint8_t controller) {
  SimulatedDynamics d = hovering(V3(0, 0, 1), controller);
  d.command(position_sp(V3(1, 0, 1)));
  StepResponse r;
  for (int i = 1; i <= 10000; ++i) {
    d.step(0.001);
    const V3& p = d.state().position;
    const double t = i * 0.001;
    r.peak = std::max(r.peak, p.x());
    if (r.t95 < 0.0 && p.x() >= 0.95) r.t95 = t;
    if (std::abs(p.x() - 1.0) > 0.05) r.settled = t;
    r.max_z_error = std::max(r.max_z_error, std::abs(p.z() - 1.0));
  }
  return r;
}

struct Tracking {
  double mean_lag = 0.0;   // along-track: how far behind the reference
  double max_error = 0.0;  // 3-D
};

// A straight line along x at `speed`, streamed at 100 Hz, from a hover at (0, 0, 1);
// errors from t = 4 s to 10 s (past the start's transient).
Tracking track_line(double speed, Kind kind, std::uint8_t controller) {
  SimulatedDynamics d = hovering(V3(0, 0, 1), controller);
  Tracking out;
  int n = 0;
  for (int k = 0; k < 1000; ++k) {
    const double t = k * 0.01;
    SimSetpoint sp = full_state_sp(V3(speed * t, 0, 1), V3(speed, 0, 0), V3::Zero());
    sp.kind = kind;
    d.command(sp);
    d.step(0.01);
    const double now = t + 0.01;
    const V3 error = d.state().position - V3(speed * now, 0, 1);
    if (now >= 4.0 - 1e-9) {
      out.mean_lag += -error.x();
      out.max_error = std::max(out.max_error, error.norm());
      ++n;
    }
  }
  out.mean_lag /= n;
  return out;
}

}  // namespace

TEST_CASE("sim dynamics: every setpoint kind has a name") {
  CHECK(to_string(Kind::none) == "none");
  CHECK(to_string(Kind::stop) == "stop");
  CHECK(to_string(Kind::position) == "position");
  CHECK(to_string(Kind::full_state) == "full_state");
  CHECK(to_string(Kind::velocity) == "velocity");
  CHECK(to_string(Kind::level) == "level");
  CHECK(to_string(SimDynamicsParams::Firmware::in_the_loop) == "in_the_loop");
  CHECK(to_string(SimDynamicsParams::EstimateModel::truth) == "truth");
  CHECK(to_string(SimDynamicsParams::Positioning::external) == "external");
}

// Firmware::in_the_loop: no controller here, the PWMs from outside; the IMU reads the body.
TEST_CASE("sim dynamics in the loop: flown on the PWMs it is given, read by its IMU") {
  SimDynamicsParams p;
  p.firmware = SimDynamicsParams::Firmware::in_the_loop;
  p.gust_std = 0.0;
  SimulatedDynamics d(p, 1);
  d.reset(Eigen::Vector3d::Zero(), 0.0);
  // At rest the accelerometer reads +1 g on z, the gyro nothing.
  auto imu = d.imu();
  CHECK(std::abs(imu.acc_g.z() - 1.0) < 1e-12);
  CHECK(imu.acc_g.head<2>().norm() < 1e-12);
  CHECK(imu.gyro.norm() < 1e-12);
  // A setpoint does nothing (no controller runs here) ...
  SimSetpoint sp;
  sp.kind = SimSetpoint::Kind::position;
  sp.position = {0.0, 0.0, 1.0};
  d.command(sp);
  d.step(0.5);
  CHECK(d.state().on_ground);
  CHECK_FALSE(d.state().motors_on);
  // ... full PWM on all four lifts it: thrust 4 f(65535) = 4 x 0.1588 N (Foerster's
  // polynomial) against 0.265 N of weight, 1.40 g up; the IMU feels 2.40 g once the
  // motors' 30 ms lag has passed.
  d.set_motor_pwm({65535, 65535, 65535, 65535});
  d.step(0.3);
  CHECK_FALSE(d.state().on_ground);
  imu = d.imu();
  const double f = 5.484560e-4 + 1.032633e-6 * 65535 + 2.130295e-11 * 65535.0 * 65535.0;
  const double drag = p.drag * d.state().velocity.z() / 9.81;
  CHECK(std::abs(imu.acc_g.z() - (4 * f / (p.mass * 9.81) - drag)) < 0.01);
  // Killed: the PWMs it is given are ignored.
  d.kill();
  d.set_motor_pwm({65535, 65535, 65535, 65535});
  CHECK_FALSE(d.state().motors_on);
}

TEST_CASE("sim dynamics: the airframe is Foerster's Crazyflie 2.0, hover near PWM 36000") {
  const SimDynamicsParams p;
  CHECK(p.mass == 0.027);
  CHECK(p.arm == 0.046);
  // Per motor at hover: m g / 4 = 0.0662 N. Solving the quadratic by hand:
  // pwm = (-1.032633e-6 + sqrt(1.032633e-6^2 + 4 * 2.130295e-11 * (0.0662 - 5.48456e-4)))
  //       / (2 * 2.130295e-11) = 36344: the firmware's PID_VEL_THRUST_BASE 36000 is hover.
  const double f = p.mass * g / 4.0;
  const double c0 = p.thrust_from_pwm[0], c1 = p.thrust_from_pwm[1], c2 = p.thrust_from_pwm[2];
  const double pwm = (-c1 + std::sqrt(c1 * c1 + 4.0 * c2 * (f - c0))) / (2.0 * c2);
  CHECK(pwm == approx(36344).epsilon(1e-3));
}

TEST_CASE("sim dynamics: to_firmware_setpoint sets the modes as crtp_commander_generic.c") {
  Setpoint s = to_firmware_setpoint(position_sp(V3(1, 2, 3), pi / 2));
  CHECK(s.mode.x == StabMode::absolute);
  CHECK(s.mode.z == StabMode::absolute);
  CHECK(s.mode.yaw == StabMode::absolute);
  CHECK(s.mode.quat == StabMode::disable);
  CHECK(s.attitude.yaw == approx(90.0));
  CHECK(s.position == Eigen::Vector3f(1, 2, 3));

  SimSetpoint f = full_state_sp(V3(1, 0, 1), V3(0.5, 0, 0), V3(0, 0.1, 0));
  f.yaw = pi / 2;
  f.yaw_rate = 0.1;
  s = to_firmware_setpoint(f);
  CHECK(s.mode.x == StabMode::absolute);
  CHECK(s.mode.quat == StabMode::absolute);
  CHECK(s.mode.yaw == StabMode::disable);
  CHECK(s.mode.roll == StabMode::disable);
  CHECK(s.velocity.x() == 0.5f);
  CHECK(s.acceleration.y() == 0.1f);
  CHECK(quaternion_yaw_deg(s.attitude_quaternion) == approx(90.0));
  CHECK(s.attitude_rate.yaw == approx(0.1 * 180.0 / pi));

  SimSetpoint v = kind_sp(Kind::velocity);
  v.velocity = V3(0.1, 0.2, 0.3);
  v.yaw_rate = pi;
  s = to_firmware_setpoint(v);
  CHECK(s.mode.x == StabMode::velocity);
  CHECK(s.mode.z == StabMode::velocity);
  CHECK(s.mode.yaw == StabMode::velocity);
  CHECK(s.attitude_rate.yaw == approx(180.0));

  SimSetpoint l = kind_sp(Kind::level);
  l.position = V3(3, 4, 1.5);
  s = to_firmware_setpoint(l);
  CHECK(s.mode.x == StabMode::disable);
  CHECK(s.mode.y == StabMode::disable);
  CHECK(s.mode.z == StabMode::absolute);
  CHECK(s.position.z() == 1.5f);
  CHECK(s.mode.roll == StabMode::absolute);
  CHECK(s.mode.pitch == StabMode::absolute);
  CHECK(s.attitude.roll == 0.0f);
  CHECK(s.attitude.pitch == 0.0f);
  CHECK(s.mode.yaw == StabMode::velocity);
  CHECK(s.attitude_rate.yaw == 0.0f);

  for (Kind k : {Kind::none, Kind::stop}) {
    s = to_firmware_setpoint(kind_sp(k));
    CHECK(s.mode.x == StabMode::disable);
    CHECK(s.mode.z == StabMode::disable);
    CHECK(s.thrust == 0.0f);
  }
}

TEST_CASE("sim dynamics: rejects non-physical parameters") {
  auto with = [](auto edit) {
    SimDynamicsParams p;
    edit(p);
    return p;
  };
  CHECK_THROWS_AS(SimulatedDynamics(with([](auto& p) { p.mass = 0.0; }), 1), std::invalid_argument);
  CHECK_THROWS_AS(SimulatedDynamics(with([](auto& p) { p.inertia.z() = 0.0; }), 1),
                  std::invalid_argument);
  CHECK_THROWS_AS(SimulatedDynamics(with([](auto& p) { p.arm = -1.0; }), 1), std::invalid_argument);
  CHECK_THROWS_AS(SimulatedDynamics(with([](auto& p) { p.motor_time_constant = -1.0; }), 1),
                  std::invalid_argument);
  CHECK_THROWS_AS(SimulatedDynamics(with([](auto& p) { p.drag = std::nan(""); }), 1),
                  std::invalid_argument);
  CHECK_NOTHROW(SimulatedDynamics(SimDynamicsParams{}, 1));
}

TEST_CASE("sim dynamics: starts at rest on the ground, motors off, until a setpoint") {
  SimulatedDynamics d({}, seed);
  d.reset(V3(1.0, 2.0, 0.0), 0.5);
  for (int i = 0; i < 200; ++i) d.step(0.01);
  const SimVehicleState& st = d.state();
  CHECK(st.position == V3(1.0, 2.0, 0.0));
  CHECK(st.velocity == V3::Zero());
  CHECK(st.yaw == 0.5);
  CHECK(st.on_ground);
  CHECK_FALSE(st.motors_on);
  CHECK(st.thrust == 0.0);
  CHECK(d.setpoint().kind == Kind::none);
  CHECK(d.controller_type() == ControllerType::pid);  // controllerInit(auto-select)
  CHECK(d.time() == approx(2.0));

  // Below the floor is clamped to it; above it, the drone falls.
  d.reset(V3(0, 0, -1.0), 0.0);
  CHECK(d.state().position.z() == 0.0);
  d.reset(V3(0, 0, 0.5), 0.0);
  CHECK_FALSE(d.state().on_ground);
  d.step(1.0);
  CHECK(d.state().on_ground);
  CHECK(d.state().position == V3::Zero());
}

// Hover bound: the controller flies the truth and nothing disturbs it, so what is left
// is the integrators' tail and the quantization of int16 commands and integer PWM. One
// PWM step is 2.6e-6 N (df/dpwm at 36000), 1e-4 m/s^2: nothing a millimetre would show.
// So 2 mm on the PID, where the estimate noise reported on top is 2 mm per axis.
// Mellinger converts force to PWM with mass_thrust 132000 PWM/N, linear: 0.265 N is PWM
// 34963 per motor, which Foerster's motors turn into 4 x 0.0627 = 0.251 N, 14 mN short.
// Its z loop first takes that on its P term, 0.014 / kp_z 1.25 = 11 mm low, and its
// integral then takes it away at ki_z / kp_z = 0.04 /s: 11 mm e^(-0.04 t), 3.4 mm at 30 s,
// 2.3 mm at 40 s. So 4 mm on Mellinger.
TEST_CASE("sim dynamics: hovers at a fixed point on PID and on Mellinger") {
  for (std::uint8_t controller : {pid, mellinger}) {
    CAPTURE(int(controller));
    const V3 target(0.5, -0.3, 1.0);
    SimulatedDynamics d = hovering(target, controller, 30.0);
    CHECK(d.controller_type() == static_cast<ControllerType>(controller));
    double max_error = 0.0;
    double max_speed = 0.0;
    double max_tilt = 0.0;
    for (int i = 0; i < 1000; ++i) {  // 10 s more
      d.command(position_sp(target));
      d.step(0.01);
      max_error = std::max(max_error, (d.state().position - target).norm());
      max_speed = std::max(max_speed, d.state().velocity.norm());
      max_tilt = std::max(max_tilt, d.state().tilt.cwiseAbs().maxCoeff());
    }
    MESSAGE("hover on ", int(controller), ": max error ", max_error, " m, speed ", max_speed,
            " m/s, tilt ", max_tilt, " rad, thrust ", d.state().thrust, " N");
    CHECK(max_error < (controller == pid ? 0.002 : 0.004));
    CHECK(max_speed < 0.005);
    CHECK(max_tilt < 1e-3);
    CHECK(d.state().motors_on);
    CHECK_FALSE(d.state().on_ground);
    // Weight plus the drag of nothing: the four motors carry m g.
    CHECK(d.state().thrust == approx(d.params().mass * g).epsilon(2e-3));
  }
}

// PID, 1 m step in x, by hand from the gains (small angles, rate loop much faster): the
// position loop asks 2 (x_d - x) m/s, at most 1.1 m/s; the velocity loop 25 deg of pitch
// per m/s (at most 20 deg), a = g theta: 4.28 /s; the attitude loop closes on 6 /s. The
// linear loop s^3 + 6 s^2 + 25.7 s + 51.4 has a real pole at -3.1 and a pair at
// -1.46 +- 3.8i (zeta 0.36); the start saturates at 1.1 m/s and the approach begins from
// 0.55 m out at that speed. Integrating that model (Euler, 1 ms, drag 0.1 /s) gives a
// peak of 1.034 m, within 5 % at 1.22 s and staying there. Bands: peak 1.0 to 1.10 (the
// rate loop and the motors add lag), t95 1.0 to 1.6 s, settled (+-5 cm) by 2.5 s.
// Mellinger: F = 0.4 e + 0.2 de/dt (N) on 27 g: omega_n = sqrt(0.4 / 0.027) = 3.85 rad/s,
// zeta = 0.2 / 0.027 / (2 * 3.85) = 0.96: no overshoot to speak of (e^(-pi zeta /
// sqrt(1 - zeta^2)) ~ 2e-5), and 95 % at 4.74 / omega_n = 1.23 s for critical damping. It has
// no tilt limit: the first 0.4 N tilt it by atan(0.4 / 0.265) = 56 deg, where the motors'
// cap bites. Its position integral (ki 0.05) collects the error's area, 2 zeta / omega_n
// = 0.5 m s, worth 0.05 * 0.5 = 0.025 N: the step ends about 0.025 / 0.4 = 6 cm past the
// target, and that pull decays only at ki / kp = 0.125 /s (6.2 cm to 5 cm takes 1.8 s).
// It also arrives sooner than the PD alone would. Bands: peak 1.03 to 1.09 m, t95 0.6 to
// 1.3 s, settled (+-5 cm) by 5 s.
TEST_CASE("sim dynamics: a 1 m step in x on PID and on Mellinger, as the gains say") {
  const StepResponse p = step_x(pid);
  MESSAGE("PID 1 m step: peak ", p.peak, " m, t95 ", p.t95, " s, settled ", p.settled, " s, z ",
          p.max_z_error, " m");
  CHECK(p.peak > 1.0);
  CHECK(p.peak < 1.10);
  CHECK(p.t95 > 1.0);
  CHECK(p.t95 < 1.6);
  CHECK(p.settled < 2.5);
  CHECK(p.max_z_error < 0.05);

  const StepResponse m = step_x(mellinger);
  MESSAGE("Mellinger 1 m step: peak ", m.peak, " m, t95 ", m.t95, " s, settled ", m.settled,
          " s, z ", m.max_z_error, " m");
  CHECK(m.peak > 1.03);
  CHECK(m.peak < 1.09);
  CHECK(m.t95 > 0.6);
  CHECK(m.t95 < 1.3);
  CHECK(m.settled < 5.0);
  CHECK(m.max_z_error < 0.10);
}

// The model's check (issue 11): on the PID in absolute position mode the velocity loop
// is PI, so at constant speed it flies v exactly and the position P loop needs an error
// of v / kp = 0.5 / 2 = 0.25 m to ask for it (the paper measured 0.24 m). Full state on
// the PID is the same: the position PID's output replaces the setpoint velocity. On
// Mellinger the velocity feeds forward: the error only carries drag, m 0.1 0.5 = 1.35 mN,
// 1.35e-3 / 0.4 = 3 mm, which its integral (ki/kp = 0.125 /s) then takes away. The error
// is measured against the reference 10 ms after the setpoint was sent (v 0.01 = 5 mm
// more): PID 0.255 m.
TEST_CASE("sim dynamics: a 0.5 m/s line: PID lags v / kp, Mellinger tracks") {
  const Tracking pos = track_line(0.5, Kind::position, pid);
  const Tracking pid_full = track_line(0.5, Kind::full_state, pid);
  const Tracking mel_full = track_line(0.5, Kind::full_state, mellinger);
  MESSAGE("0.5 m/s: PID position lag ", pos.mean_lag, " m, PID full state lag ", pid_full.mean_lag,
          " m, Mellinger full state lag ", mel_full.mean_lag, " m (max ", mel_full.max_error,
          " m)");
  CHECK(pos.mean_lag == approx(0.255).epsilon(0.02));
  CHECK(pid_full.mean_lag == approx(0.255).epsilon(0.02));
  CHECK(std::abs(mel_full.mean_lag) < 0.01);
  CHECK(mel_full.max_error < 0.02);
}

TEST_CASE("sim dynamics: stabilizer.controller switches at run time") {
  SimulatedDynamics d = hovering(V3(0, 0, 1), pid);
  CHECK(d.controller_type() == ControllerType::pid);
  d.set_controller_param(mellinger);
  d.step(0.002);
  CHECK(d.controller_type() == ControllerType::mellinger);
  d.command(position_sp(V3(0, 0, 1)));
  d.step(5.0);
  CHECK((d.state().position - V3(0, 0, 1)).norm() < 0.01);  // the switch in flight holds
  d.set_controller_param(0);                                // auto-select: PID
  d.step(0.002);
  CHECK(d.controller_type() == ControllerType::pid);
  CHECK(d.controller().param() == 1);
  d.set_controller_param(9);  // beyond the last type: nothing changes
  d.step(0.002);
  CHECK(d.controller_type() == ControllerType::pid);
  d.set_controller_param(3);  // INDI: accepted, not modeled, motors off (it falls)
  d.step(0.002);
  CHECK(d.controller_type() == ControllerType::indi);
  d.step(1.0);
  CHECK_FALSE(d.state().motors_on);
  CHECK(d.state().on_ground);
  d.reset(V3::Zero(), 0.0);  // a boot selects PID again
  CHECK(d.controller_type() == ControllerType::pid);
}

// Free fall once the motors stop: the thrust decays with the motor lag tau = 0.03 s, so
// it carries m g e^(-t / tau) for a moment: the fall lags free fall by g tau (t - tau) +
// ..., 8 cm at 0.3 s: from 1 m at rest z(0.3) = 1 - 0.5 g 0.09 + 0.0795 = 0.64 m.
TEST_CASE("sim dynamics: stop and none cut the motors; it falls and stays on the floor") {
  for (Kind k : {Kind::stop, Kind::none}) {
    for (std::uint8_t controller : {pid, mellinger}) {
      CAPTURE(to_string(k));
      CAPTURE(int(controller));
      SimulatedDynamics d = hovering(V3(0, 0, 1), controller, 10.0);
      // From where the hover left it (it flies its noisy estimate: a centimetre or so off).
      const double z0 = d.state().position.z(), vz0 = d.state().velocity.z();
      d.command(kind_sp(k));
      d.step(0.3);
      CHECK_FALSE(d.state().motors_on);
      const double tau = d.params().motor_time_constant;
      const double expected = z0 + vz0 * 0.3 - 0.5 * g * 0.09 + g * tau * (0.3 - tau);
      // The drag (0.1 / s) holds the fall back by about k g t^3 / 6 = 4 mm, which the
      // formula leaves out: within 6 mm, above it.
      const double z = d.state().position.z();
      CHECK(z - expected > 0.0);
      CHECK(z - expected < 0.006);
      d.step(1.0);
      CHECK(d.state().on_ground);
      CHECK(d.state().position.z() == 0.0);
      CHECK(d.state().velocity == V3::Zero());
      CHECK(d.state().thrust < 1e-9);
    }
  }
}

TEST_CASE("sim dynamics: a setpoint on the floor keeps it resting there") {
  SimulatedDynamics d({}, seed);
  d.reset(V3::Zero(), 0.0);
  d.command(position_sp(V3(0, 0, -0.05)));
  d.step(5.0);
  CHECK(d.state().on_ground);
  CHECK(d.state().position == V3::Zero());
  CHECK(d.state().motors_on);  // thrust_min 20000: the PID keeps them turning
}

TEST_CASE("sim dynamics: kill drops it whatever is commanded, until reset") {
  SimulatedDynamics d = hovering(V3(0, 0, 1), pid, 10.0);
  d.kill();
  CHECK(d.state().killed);
  CHECK_FALSE(d.state().motors_on);
  d.command(position_sp(V3(0, 0, 1)));
  d.step(2.0);
  CHECK(d.state().on_ground);
  CHECK_FALSE(d.state().motors_on);
  CHECK(d.setpoint().kind == Kind::none);
  d.reset(V3::Zero(), 0.0);
  CHECK_FALSE(d.state().killed);
  d.command(position_sp(V3(0, 0, 1)));
  d.step(10.0);
  CHECK(d.state().position.z() == approx(1.0).epsilon(0.02));
}

// Velocity world: the PID's velocity loop is PI, so it flies the commanded velocity; a
// yaw-rate setpoint moves the desired yaw at that rate and the yaw follows.
TEST_CASE("sim dynamics: velocity setpoints fly the commanded velocity and yaw rate") {
  SimulatedDynamics d = hovering(V3(0, 0, 1), pid, 10.0);
  SimSetpoint v = kind_sp(Kind::velocity);
  v.velocity = V3(0.3, -0.2, 0.1);
  v.yaw_rate = 0.5;
  d.command(v);
  d.step(4.0);
  MESSAGE("velocity: ", d.state().velocity.transpose(), ", yaw rate ", d.state().yaw_rate);
  CHECK((d.state().velocity - v.velocity).norm() < 0.02);
  CHECK(d.state().yaw_rate == approx(0.5).epsilon(0.05));
}

// The level-out: roll and pitch to 0 on the attitude loop (kp 6 /s over the fast rate
// loop: the tilt decays as e^(-6 t)), height held by the z loops, and then it coasts on
// drag alone: v(t) = v1 e^(-0.1 t) once level.
TEST_CASE("sim dynamics: level levels, holds z and coasts on drag alone") {
  for (std::uint8_t controller : {pid, mellinger}) {
    CAPTURE(int(controller));
    SimulatedDynamics d = hovering(V3(0, 0, 1), controller, 10.0);
    SimSetpoint v = kind_sp(Kind::velocity);
    v.velocity = V3(0.5, 0, 0);
    d.command(v);
    d.set_controller_param(pid);  // accelerate on the PID's velocity mode
    d.step(4.0);
    d.set_controller_param(controller);
    SimSetpoint level = kind_sp(Kind::level);
    level.position = V3(0, 0, 1);
    d.command(level);
    d.step(1.0);  // levelled: e^(-6) of the tilt left
    const double v1 = d.state().velocity.x();
    CHECK(d.state().tilt.cwiseAbs().maxCoeff() < 0.01);
    d.step(2.0);
    const double drag = d.params().drag;
    MESSAGE("level on ", int(controller), ": v1 ", v1, " m/s, after 2 s ", d.state().velocity.x(),
            " m/s (drag alone ", v1 * std::exp(-2.0 * drag), "), z ", d.state().position.z());
    CHECK(v1 > 0.3);
    CHECK(d.state().velocity.x() == approx(v1 * std::exp(-2.0 * drag)).epsilon(0.05));
    CHECK(std::abs(d.state().position.z() - 1.0) < 0.03);
    CHECK(d.state().tilt.cwiseAbs().maxCoeff() < 0.01);
  }
}

TEST_CASE("sim dynamics: a non-finite setpoint is ignored") {
  SimulatedDynamics d = hovering(V3(0, 0, 1));
  SimSetpoint bad = position_sp(V3(std::nan(""), 0, 1));
  d.command(bad);
  d.step(1.0);
  CHECK(d.setpoint().kind == Kind::position);
  CHECK((d.state().position - V3(0, 0, 1)).norm() < 0.005);
  CHECK(d.state().position.allFinite());
}

TEST_CASE("sim dynamics: knocked over, it stays on the floor at its roll") {
  SimulatedDynamics d = hovering(V3(0, 0, 1), pid, 5.0);
  d.knock_over(pi / 2);
  d.step(1.0);
  CHECK(d.state().knocked_over);
  CHECK(d.state().position.z() == 0.0);
  CHECK(d.state().tilt.x() == approx(pi / 2));
  d.knock_over(0.0);
  CHECK_FALSE(d.state().knocked_over);
}

// The estimate is the firmware's filter (sim/kalman_core.hpp) on the onboard
// positioning: it starts at kalman.initialX/Y/Z = 0 with 10 m of std (100 m, bounded at
// MAX_COVARIANCE = 100 m^2 by the first process noise), so the first measurement (after
// 10 ms at 100 Hz) puts it where the drone is, to the measurement's noise: K = 100 / (100 +
// 0.002^2) = 1 - 4e-8. At rest it then averages the measurements: its error is smaller
// than their 2 mm, and it is seeded.
TEST_CASE("sim dynamics: the estimate converges at the first measurement and filters the noise") {
  auto samples = [](std::uint64_t s) {
    SimulatedDynamics d({}, s);
    d.reset(V3(2.0, -1.0, 0.0), 0.0);
    CHECK(d.estimate() == V3::Zero());  // kalman.initialX/Y/Z
    d.step(0.010);
    CHECK((d.estimate() - V3(2.0, -1.0, 0.0)).norm() < 0.01);
    std::vector<V3> out;
    for (int i = 0; i < 3000; ++i) {
      d.step(0.01);
      out.push_back(d.estimate() - d.state().position);
      REQUIRE(d.estimate() == d.estimate());  // a read does not draw
    }
    return out;
  };
  const std::vector<V3> a = samples(7);
  V3 mean = V3::Zero();
  for (const V3& e : a) mean += e;
  mean /= static_cast<double>(a.size());
  V3 var = V3::Zero();
  for (const V3& e : a) var += (e - mean).cwiseAbs2();
  var /= static_cast<double>(a.size());
  const double measurement_std = SimDynamicsParams{}.position_noise_std;
  for (int axis = 0; axis < 3; ++axis) {
    CAPTURE(axis);
    MESSAGE("estimate error std ", std::sqrt(var[axis]), " m");
    CHECK(std::sqrt(var[axis]) < measurement_std);
    CHECK(std::sqrt(var[axis]) > 0.1 * measurement_std);
    CHECK(std::abs(mean[axis]) < 0.0005);
  }
  CHECK(samples(7) == a);
  CHECK(samples(8) != a);
}

// positioning: external and no pose received: the estimate stays where the filter began
// (kalman.initialX/Y/Z = 0), whatever the drone's true position; the first pose puts it
// there; a pose beyond kalman.maxPos (100 m) resets the filter (kalman_supervisor.c).
TEST_CASE("sim dynamics: external positioning is corrected only by the poses it is given") {
  SimDynamicsParams p;
  p.positioning = SimDynamicsParams::Positioning::external;
  SimulatedDynamics d(p, seed);
  d.reset(V3(3.0, 1.0, 0.0), 0.0);
  d.step(1.0);
  CHECK(d.estimate().head<2>().norm() < 0.01);  // at 0, 3.2 m from the drone
  d.fuse_external_position(V3(3.0, 1.0, 0.0), 0.01);
  d.step(0.001);
  CHECK((d.estimate() - V3(3.0, 1.0, 0.0)).norm() < 0.001);
  CHECK(d.estimator_resets() == 0);
  // With P_pp about R after the first pose, K is about 1/2: 250 m puts it near 126 m.
  d.fuse_external_position(V3(250.0, 1.0, 0.0), 0.01);
  d.step(0.001);
  CHECK(d.estimator_resets() == 1);
  CHECK(d.estimate().head<2>().norm() < 0.01);  // back to kalman.initialX/Y
}

// A drone with positioning: external and its thrust axis tilted 0.01 rad about body y,
// standing at `at` (in the air: falling until the motors catch it), asked to hold
// (0, 0, 1) on `controller`.
SimulatedDynamics tilted_frame(std::uint8_t controller, const V3& at) {
  SimDynamicsParams p;
  p.positioning = SimDynamicsParams::Positioning::external;
  p.thrust_tilt = Eigen::Vector2d(0.0, 0.01);
  SimulatedDynamics d(p, seed);
  d.reset(at, 0.0);
  d.set_controller_param(controller);
  d.command(position_sp(V3(0, 0, 1.0)));
  return d;
}

// A frame whose thrust axis is tilted by mu = 0.01 rad about body y pushes the drone
// towards +x with g sin(mu) = 0.0981 m/s^2 when it is level on its IMU. The filter's
// prediction takes the accelerometer along its estimated body z axis only (kalman_core.c
// predictDt), so the push is lost to it: told where the drone is once and then flown
// without poses, truth minus estimate grows as e'' = g mu - drag e', e(t) = (g mu / drag)
// (t - (1 - e^{-drag t}) / drag) = 0.981 (2 - 1.81269) = 0.184 m after 2 s (drag-free:
// g mu t^2 / 2 = 0.196 m), while the drone believes it holds its point.
TEST_CASE("sim dynamics: without poses the filter drifts as the firmware's does on its IMU") {
  for (const std::uint8_t controller : {pid, mellinger}) {
    CAPTURE(static_cast<int>(controller));
    SimulatedDynamics d = tilted_frame(controller, V3(0, 0, 1.0));
    d.fuse_external_position(V3(0, 0, 1.0), 0.01);
    d.step(2.0);
    const V3 error = d.state().position - d.estimate();
    MESSAGE("truth - estimate after 2 s without poses: ", error.transpose(), " m");
    CHECK(error.x() == approx(0.184).epsilon(0.03));  // +-0.035 m
    CHECK(std::abs(error.y()) < 0.02);
    CHECK((d.estimate() - V3(0, 0, 1.0)).head<2>().norm() < 0.03);
  }
}

// The same frame fed poses at 100 Hz: the filter learns the push as a pitch error (the
// attitude estimate tilted as the thrust axis is), the controller levels the estimate, so
// the thrust is nearly vertical and the drone holds its point. It learns most of mu, not
// all: kalmanCoreFinalize drops every attitude correction below 1e-4 rad
// (test_kalman_core.cpp), so the learning stops short. When the poses stop, what is left
// unlearnt, mu - theta, pushes the drone off unseen by g (mu - theta) t^2 / 2 (drag-free;
// the drag of 0.1 / s takes a few per cent off in 2 s), still far less than the 0.18 m of
// the frame flown without having learnt anything (above).
TEST_CASE("sim dynamics: fed poses, the filter learns the frame's tilt, as the firmware's does") {
  for (const std::uint8_t controller : {pid, mellinger}) {
    CAPTURE(static_cast<int>(controller));
    SimulatedDynamics d = tilted_frame(controller, V3::Zero());
    for (int i = 0; i < 2000; ++i) {  // 20 s of exact poses at 100 Hz
      d.fuse_external_position(d.state().position, 0.01);
      d.step(0.01);
    }
    const double theta = d.attitude_estimate_error().y();
    MESSAGE("the tilt learnt: ", theta, " rad of 0.01");
    CHECK(theta > 0.5 * 0.01);
    CHECK(theta < 0.01);
    CHECK((d.state().position - V3(0, 0, 1.0)).norm() < 0.01);
    const V3 held = d.state().position;
    d.step(2.0);
    const double drift = (d.state().position - held).head<2>().norm();
    const double unlearnt = 0.5 * g * (0.01 - theta) * 4.0;
    MESSAGE("drift after 2 s without poses: ", drift, " m; g (mu - theta) t^2 / 2 = ", unlearnt);
    CHECK(drift == approx(unlearnt).epsilon(0.25));
    CHECK(drift < 0.1);
  }
}

// The controllers fly the estimate: with the default onboard positioning (2 mm of white
// noise at 100 Hz, through the filter, on a noisy accelerometer) the drone hovers within a
// centimetre and its tilt jitters by a few milliradians, on either controller.
TEST_CASE("sim dynamics: flying the noisy estimate, it hovers within a centimetre") {
  for (const std::uint8_t controller : {pid, mellinger}) {
    CAPTURE(static_cast<int>(controller));
    SimDynamicsParams p;
    SimulatedDynamics d(p, seed);
    d.reset(V3(0, 0, 0), 0.0);
    d.set_controller_param(controller);
    d.command(position_sp(V3(0, 0, 1.0)));
    d.step(20.0);
    double worst = 0.0, tilt = 0.0;
    for (int i = 0; i < 5000; ++i) {
      d.step(0.001);
      worst = std::max(worst, (d.state().position - V3(0, 0, 1.0)).norm());
      tilt = std::max(tilt, d.state().tilt.norm());
    }
    MESSAGE("noisy hover: ", worst, " m, tilt ", tilt, " rad");
    CHECK(worst < 0.01);
    CHECK(tilt > 1e-4);  // the noise is flown: a noiseless hover is still to 1e-6
    CHECK(tilt < 0.02);
  }
}

// Killed high up in a steady 2 m/s wind along x: nothing but gravity and the drag on the
// velocity relative to the air act, so horizontally dv/dt = drag (w - v), v(t) = w (1 -
// e^{-drag t}): with drag 0.1 /s, after 1 s v = 2 (1 - e^-0.1) = 0.19033 m/s, and it has
// drifted w (t - (1 - e^{-drag t}) / drag) = 2 (1 - 0.951626) = 0.09675 m.
TEST_CASE("sim dynamics: a steady wind pushes through the drag, as dv/dt = drag (w - v)") {
  SimDynamicsParams p;
  p.wind = V3(2.0, 0.0, 0.0);
  p.position_noise_std = 0.0;
  SimulatedDynamics d(p, seed);
  d.reset(V3(0, 0, 50), 0.0);
  d.kill();
  d.step(1.0);
  CHECK(d.state().velocity.x() == approx(0.19033).epsilon(0.002));
  CHECK(d.state().position.x() == approx(0.09675).epsilon(0.005));
  CHECK(std::abs(d.state().velocity.y()) < 1e-12);
  CHECK(d.air_velocity() == p.wind);  // no gusts asked for: none
}

// The gusts are a first-order Gauss-Markov process: stationary std gust_std per
// horizontal axis (half of it vertically), autocorrelation e^{-lag / T}: at lag T, e^-1 =
// 0.368. 2000 s at T = 2 s are ~1000 correlation times: the std is known to ~2-3 %,
// the autocorrelation to ~0.03.
TEST_CASE("sim dynamics: gusts have the configured size and correlation time, and are seeded") {
  SimDynamicsParams p;
  p.gust_std = 0.3;
  p.gust_time_constant = 2.0;
  auto gusts = [&](std::uint64_t s) {
    SimulatedDynamics d(p, s);
    d.reset(V3::Zero(), 0.0);  // on the ground, motors off: the air is all that moves
    std::vector<V3> out;
    for (int i = 0; i < 20000; ++i) {
      d.step(0.1);
      out.push_back(d.air_velocity());
    }
    return out;
  };
  const std::vector<V3> a = gusts(3);
  V3 mean = V3::Zero(), var = V3::Zero();
  for (const V3& w : a) mean += w;
  mean /= static_cast<double>(a.size());
  for (const V3& w : a) var += (w - mean).cwiseAbs2();
  var /= static_cast<double>(a.size());
  CHECK(std::sqrt(var.x()) == approx(0.3).epsilon(0.08));
  CHECK(std::sqrt(var.y()) == approx(0.3).epsilon(0.08));
  CHECK(std::sqrt(var.z()) == approx(0.15).epsilon(0.08));
  double lag_t = 0.0;  // lag 2 s = 20 samples of 0.1 s
  for (std::size_t i = 20; i < a.size(); ++i) {
    lag_t += (a[i].x() - mean.x()) * (a[i - 20].x() - mean.x());
  }
  lag_t /= var.x() * static_cast<double>(a.size() - 20);
  CHECK(lag_t == approx(std::exp(-1.0)).epsilon(0.15));
  CHECK(gusts(3) == a);
  CHECK(gusts(4) != a);
}

// A drone 5 % heavier with motors 5 % apart still hovers where it is told, on either
// controller: the firmware believes 27 g and equal motors, and its integrators take up
// the difference (PID: the z and attitude-rate integrators; Mellinger: i_range_z and the
// moment integrators). The heavier one needs 5 % more thrust: its thrust command says so.
TEST_CASE("sim dynamics: a heavier drone with unequal motors hovers on PID and Mellinger") {
  for (const std::uint8_t controller : {pid, mellinger}) {
    CAPTURE(static_cast<int>(controller));
    SimDynamicsParams p;
    p.mass = 0.027 * 1.05;
    p.motor_gain = {0.95, 1.05, 0.97, 1.03};
    SimulatedDynamics d(p, seed);
    d.reset(V3(0, 0, 0), 0.0);
    d.set_controller_param(controller);
    // Straight up first, as flockd takes off (the simulated floor holds a drone level, so a
    // point aside commanded from the ground winds the attitude integrators up).
    d.command(position_sp(V3(0, 0, 1.0)));
    d.step(10.0);
    d.command(position_sp(V3(0.5, -0.5, 1.0)));
    d.step(20.0);
    CHECK((d.state().position - V3(0.5, -0.5, 1.0)).norm() < 0.03);
    CHECK(d.state().thrust == approx(0.027 * 1.05 * g).epsilon(0.01));
  }
}

// A steady 1 m/s wind on a hovering drone: it holds its point (the integrators take up the
// drag force, drag w m = 0.1 x 1 x 27 g = 2.7 mN, 1 % of its weight), leaning into the wind.
TEST_CASE("sim dynamics: hovering in a steady wind, it holds its point and leans into it") {
  for (const std::uint8_t controller : {pid, mellinger}) {
    CAPTURE(static_cast<int>(controller));
    SimDynamicsParams p;
    p.wind = V3(1.0, 0.0, 0.0);
    SimulatedDynamics d(p, seed);
    d.reset(V3(0, 0, 0), 0.0);
    d.set_controller_param(controller);
    d.command(position_sp(V3(0, 0, 1.0)));
    d.step(40.0);
    CHECK((d.state().position - V3(0, 0, 1.0)).norm() < 0.03);
    // Tilted against the wind (towards -x, pitch < 0 here) by about atan(drag w / g) =
    // atan(0.1 / 9.81) = 0.58 deg.
    CHECK(d.state().tilt.y() * 180.0 / pi == approx(-0.58).epsilon(0.3));
  }
}
