#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <vector>

#include "sim/dynamics.hpp"

namespace {

using namespace flockd::sim;
using Kind = SimSetpoint::Kind;
using V3 = Eigen::Vector3d;

constexpr double pi = 3.14159265358979323846;
constexpr double g = SimDynamicsParams::gravity;
constexpr std::uint64_t seed = 42;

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

// Takes off from the origin and hovers at `at` until the z integrator's slow tail (the
// firmware's PID_POS_Z_KI / KP = 0.25 /s) is under a millimetre.
SimulatedDynamics hovering(const V3& at, SimDynamicsParams params = {}, std::uint64_t s = seed) {
  SimulatedDynamics d(params, s);
  d.reset(V3(at.x(), at.y(), 0.0), 0.0);
  d.command(position_sp(at));
  d.step(25.0);
  return d;
}

double max_abs_tilt(const SimVehicleState& st) {
  return st.tilt.cwiseAbs().maxCoeff();
}

struct Tracking {
  double rms = 0.0;       // 3-D error, after the transient
  double mean_lag = 0.0;  // along-track: how far behind the reference
  double max_error = 0.0;
};

// A straight line along x at `speed`, streamed at 100 Hz as a ground station would, from
// a hover at (0, 0, 1). Errors are measured from t = 4 s to 10 s.
Tracking track_line(double speed, Kind kind) {
  SimulatedDynamics d = hovering(V3(0, 0, 1));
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
      out.rms += error.squaredNorm();
      out.mean_lag += -error.x();
      out.max_error = std::max(out.max_error, error.norm());
      ++n;
    }
  }
  out.rms = std::sqrt(out.rms / n);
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
}

TEST_CASE("sim dynamics: defaults are the firmware's cf2 PID gains, converted") {
  const SimDynamicsParams p;
  CHECK(p.position_xy.kp == 2.0);
  CHECK(p.position_z.kp == 2.0);
  CHECK(p.position_z.ki == 0.5);
  // 25 deg of tilt per m/s -> 9.81 * 25 * pi / 180 m/s^2 per m/s.
  CHECK(p.velocity_xy.kp == doctest::Approx(4.2804).epsilon(1e-4));
  CHECK(p.velocity_xy.ki == doctest::Approx(0.17122).epsilon(1e-4));
  // 25000 PWM per m/s over a hover thrust of 36000 PWM.
  CHECK(p.velocity_z.kp == doctest::Approx(6.8125).epsilon(1e-4));
  CHECK(p.velocity_z.ki == doctest::Approx(4.0875).epsilon(1e-4));
  CHECK(p.max_tilt == doctest::Approx(20.0 * pi / 180.0));
  CHECK(p.max_thrust_to_weight == doctest::Approx(1.6989).epsilon(1e-4));
  CHECK(p.min_thrust_to_weight == doctest::Approx(0.5556).epsilon(1e-4));
  CHECK(p.max_velocity_xy == 1.1);
}

TEST_CASE("sim dynamics: rejects non-physical parameters") {
  auto with = [](auto edit) {
    SimDynamicsParams p;
    edit(p);
    return p;
  };
  CHECK_THROWS_AS(SimulatedDynamics(with([](auto& p) { p.mass = 0.0; }), 1), std::invalid_argument);
  CHECK_THROWS_AS(SimulatedDynamics(with([](auto& p) { p.max_tilt = pi / 2; }), 1),
                  std::invalid_argument);
  CHECK_THROWS_AS(SimulatedDynamics(with([](auto& p) { p.min_thrust_to_weight = 2.0; }), 1),
                  std::invalid_argument);
  CHECK_THROWS_AS(SimulatedDynamics(with([](auto& p) { p.position_xy.kp = -1.0; }), 1),
                  std::invalid_argument);
  CHECK_THROWS_AS(SimulatedDynamics(with([](auto& p) { p.physics_step = 0.0; }), 1),
                  std::invalid_argument);
  CHECK_THROWS_AS(SimulatedDynamics(with([](auto& p) { p.position_loop_rate = 2000.0; }), 1),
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
  CHECK(d.time() == doctest::Approx(2.0));

  // Below the floor is clamped to it; above it, the drone falls.
  d.reset(V3(0, 0, -1.0), 0.0);
  CHECK(d.state().position.z() == 0.0);
  d.reset(V3(0, 0, 0.5), 0.0);
  CHECK_FALSE(d.state().on_ground);
  d.step(1.0);
  CHECK(d.state().on_ground);
  CHECK(d.state().position == V3::Zero());
}

TEST_CASE("sim dynamics: hovers at a fixed point without drift") {
  const V3 target(0.5, -0.3, 1.0);
  SimulatedDynamics d({}, seed);
  d.reset(V3(0.5, -0.3, 0.0), 0.0);
  d.command(position_sp(target));
  d.step(12.0);
  CHECK((d.state().position - target).norm() < 0.01);

  const V3 at_12s = d.state().position;
  double max_error = 0.0;
  double max_speed = 0.0;
  for (int i = 0; i < 1000; ++i) {  // 10 s more
    d.command(position_sp(target));
    d.step(0.01);
    max_error = std::max(max_error, (d.state().position - target).norm());
    max_speed = std::max(max_speed, d.state().velocity.norm());
  }
  CHECK(max_error < 0.01);
  CHECK(max_speed < 0.005);
  // Converging, never drifting away.
  CHECK((d.state().position - target).norm() < (at_12s - target).norm());
  CHECK((d.state().position - target).norm() < 0.002);
  CHECK(d.state().motors_on);
  CHECK_FALSE(d.state().on_ground);
  const double weight = d.params().mass * g;
  CHECK(d.state().thrust == doctest::Approx(weight).epsilon(1e-3));
  CHECK(max_abs_tilt(d.state()) < 1e-3);
}

TEST_CASE("sim dynamics: a 1 m step settles with bounded overshoot") {
  SimulatedDynamics d = hovering(V3(0, 0, 1));
  d.command(position_sp(V3(1, 0, 1)));
  double peak = 0.0;
  double t95 = -1.0;
  double max_z_error = 0.0;
  for (int i = 1; i <= 10000; ++i) {  // 10 s in 1 ms steps
    d.step(0.001);
    const V3& p = d.state().position;
    peak = std::max(peak, p.x());
    max_z_error = std::max(max_z_error, std::abs(p.z() - 1.0));
    if (t95 < 0.0 && p.x() >= 0.95) t95 = i * 0.001;
    if (i == 5000) CHECK(std::abs(p.x() - 1.0) < 0.02);
  }
  MESSAGE("1 m step: overshoot " << peak - 1.0 << " m, 95 % at " << t95 << " s");
  // Velocity-limited (1.1 m/s) approach, lightly underdamped: ~4 cm overshoot.
  CHECK(peak - 1.0 > 0.01);
  CHECK(peak - 1.0 < 0.10);
  CHECK(t95 > 0.9);  // not faster than the velocity limit allows
  CHECK(t95 < 2.0);
  CHECK(max_z_error < 0.02);
  CHECK((d.state().position - V3(1, 0, 1)).norm() < 0.005);
  CHECK(d.state().velocity.norm() < 0.005);
}

TEST_CASE("sim dynamics: position-only setpoints lag, full-state ones track") {
  const double kp = SimDynamicsParams{}.position_xy.kp;
  for (double speed : {0.5, 1.0}) {
    CAPTURE(speed);
    const Tracking pos = track_line(speed, Kind::position);
    const Tracking fs = track_line(speed, Kind::full_state);
    MESSAGE("line at " << speed << " m/s: position-only lag " << pos.mean_lag << " m (rms "
                       << pos.rms << "), full-state rms " << fs.rms << " m (max " << fs.max_error
                       << ")");
    // Steady state of a P position loop over a velocity loop with an integrator: the
    // drone flies at the reference speed speed / kp behind it (plus a little for drag).
    CHECK(pos.mean_lag == doctest::Approx(speed / kp).epsilon(0.03));
    CHECK(fs.rms < 0.05);
    CHECK(fs.max_error < 0.05);
    CHECK(pos.mean_lag > 3.0 * fs.rms);
  }
  // At 2 m/s position-only setpoints outrun the 1.1 m/s velocity limit: the lag grows
  // without bound, while feed-forward still tracks.
  const Tracking pos2 = track_line(2.0, Kind::position);
  const Tracking fs2 = track_line(2.0, Kind::full_state);
  MESSAGE("line at 2 m/s: position-only lag " << pos2.mean_lag << " m (max " << pos2.max_error
                                              << "), full-state rms " << fs2.rms << " m");
  CHECK(pos2.max_error > 8.0);  // (2 - 1.1) m/s for ~10 s
  CHECK(fs2.rms < 0.05);
}

TEST_CASE("sim dynamics: acceleration feed-forward matters on a circle") {
  // Radius 1 m at 1 m/s: the centripetal 1 m/s^2 is what the feed-forward supplies.
  auto fly = [](bool with_accel, Kind kind) {
    SimulatedDynamics d = hovering(V3(1, 0, 1));
    double sum = 0.0;
    int n = 0;
    for (int k = 0; k < 1500; ++k) {
      const double t = k * 0.01;
      auto ref = [](double s) { return V3(std::cos(s), std::sin(s), 1.0); };
      SimSetpoint sp = full_state_sp(ref(t), V3(-std::sin(t), std::cos(t), 0),
                                     with_accel ? V3(-std::cos(t), -std::sin(t), 0) : V3::Zero());
      sp.kind = kind;
      d.command(sp);
      d.step(0.01);
      if (t >= 5.0) {
        sum += (d.state().position - ref(t + 0.01)).squaredNorm();
        ++n;
      }
    }
    return std::sqrt(sum / n);
  };
  const double full = fly(true, Kind::full_state);
  const double no_accel = fly(false, Kind::full_state);
  const double position_only = fly(true, Kind::position);
  MESSAGE("circle r = 1 m at 1 m/s: rms full-state "
          << full << ", without acceleration " << no_accel << ", position-only " << position_only);
  CHECK(full < 0.05);
  CHECK(no_accel > 1.5 * full);
  CHECK(position_only > 0.3);
}

TEST_CASE("sim dynamics: thrust and tilt limits hold at every step of aggressive moves") {
  SimulatedDynamics d = hovering(V3(0, 0, 1));
  const SimDynamicsParams& p = d.params();
  const double weight = p.mass * g;
  double max_tilt = 0.0;
  double max_thrust = 0.0;
  double min_thrust = 1e9;
  double max_speed_xy = 0.0;
  auto fly = [&](const SimSetpoint& sp, int steps, bool check_speed) {
    d.command(sp);
    for (int i = 0; i < steps; ++i) {
      d.step(0.001);
      const SimVehicleState& st = d.state();
      REQUIRE(st.motors_on);
      max_tilt = std::max(max_tilt, max_abs_tilt(st));
      max_thrust = std::max(max_thrust, st.thrust);
      min_thrust = std::min(min_thrust, st.thrust);
      if (check_speed) {
        max_speed_xy = std::max(max_speed_xy, st.velocity.head<2>().cwiseAbs().maxCoeff());
      }
    }
  };
  // Steps at the velocity limit (thrust saturates both ways) ...
  for (const V3& target : {V3(3, 3, 2.5), V3(-3, 0, 0.3), V3(0, 0, 1)}) {
    fly(position_sp(target), 5000, true);
  }
  // ... and an acceleration demand beyond the tilt limit, held long enough for the
  // attitude lag to reach it.
  fly(full_state_sp(V3(0, 0, 1), V3::Zero(), V3(-40, 30, 0)), 1000, false);
  fly(position_sp(V3(0, 0, 1)), 15000, false);
  MESSAGE("aggressive: max tilt " << max_tilt * 180 / pi << " deg, thrust " << min_thrust / weight
                                  << " .. " << max_thrust / weight << " x weight");
  CHECK(max_tilt <= p.max_tilt + 1e-12);
  CHECK(max_tilt > 0.99 * p.max_tilt);  // the moves really were at the limit
  CHECK(max_thrust <= p.max_thrust_to_weight * weight + 1e-12);
  CHECK(max_thrust >= p.max_thrust_to_weight * weight - 1e-12);
  CHECK(min_thrust >= p.min_thrust_to_weight * weight - 1e-12);
  CHECK(min_thrust <= p.min_thrust_to_weight * weight + 1e-12);
  CHECK(max_speed_xy < 1.25);  // the position loop's 1.1 m/s, plus a little overshoot
  CHECK((d.state().position - V3(0, 0, 1)).norm() < 0.05);
}

TEST_CASE("sim dynamics: stop cuts the motors; it falls and stays on the floor") {
  for (Kind k : {Kind::stop, Kind::none}) {
    CAPTURE(to_string(k));
    SimulatedDynamics d = hovering(V3(0.2, 0.4, 1.0));
    d.command(kind_sp(k));
    double min_z = 1e9;
    double landed_at = -1.0;
    for (int i = 1; i <= 3000; ++i) {
      d.step(0.001);
      const SimVehicleState& st = d.state();
      min_z = std::min(min_z, st.position.z());
      if (i > 10) {  // the controller sees the stop at its next 10 ms tick
        REQUIRE_FALSE(st.motors_on);
        REQUIRE(st.thrust == 0.0);
      }
      if (i == 300) {  // free fall (drag 0.1 /s) for 0.29 to 0.3 s
        CHECK(st.position.z() < 1.0 - 0.5 * g * 0.29 * 0.29 + 0.01);
        CHECK(st.position.z() > 1.0 - 0.5 * g * 0.30 * 0.30 - 0.01);
      }
      if (landed_at < 0.0 && st.on_ground) landed_at = i * 0.001;
    }
    CHECK(min_z == 0.0);  // never below the floor
    CHECK(landed_at > 0.44);
    CHECK(landed_at < 0.48);  // sqrt(2 / g) = 0.452 s plus the 10 ms tick and drag
    const SimVehicleState& st = d.state();
    CHECK(st.on_ground);
    CHECK(st.position.z() == 0.0);
    CHECK(st.velocity == V3::Zero());
    CHECK(st.acceleration == V3::Zero());
    CHECK(st.position.x() == doctest::Approx(0.2).epsilon(0.01));
    CHECK(st.position.y() == doctest::Approx(0.4).epsilon(0.01));

    // And it flies again on the next setpoint, from cleared integrators.
    d.command(position_sp(V3(0.2, 0.4, 0.5)));
    d.step(10.0);
    CHECK((d.state().position - V3(0.2, 0.4, 0.5)).norm() < 0.01);
  }
}

TEST_CASE("sim dynamics: a setpoint on the floor keeps it resting there") {
  SimulatedDynamics d({}, seed);
  d.command(position_sp(V3(0, 0, 0)));
  for (int i = 0; i < 2000; ++i) {
    d.step(0.001);
    REQUIRE(d.state().position == V3::Zero());
    REQUIRE(d.state().on_ground);
  }
  CHECK(d.state().motors_on);

  // Waiting on the floor under a landing setpoint below it winds nothing up: the take-off
  // that follows is the same, to the bit, as one straight from rest.
  SimulatedDynamics fresh({}, seed);
  d.command(position_sp(V3(0, 0, -0.2)));
  d.step(10.0);
  REQUIRE(d.state().position == V3::Zero());
  d.command(position_sp(V3(0, 0, 1)));
  fresh.command(position_sp(V3(0, 0, 1)));
  double peak = 0.0;
  for (int i = 0; i < 5000; ++i) {
    d.step(0.001);
    fresh.step(0.001);
    REQUIRE(d.state().position == fresh.state().position);
    peak = std::max(peak, d.state().position.z());
  }
  CHECK(peak > 1.0);
  CHECK(peak < 1.05);
}

TEST_CASE("sim dynamics: kill drops it whatever is commanded, until reset") {
  SimulatedDynamics d = hovering(V3(0, 0, 1.5));
  d.kill();
  CHECK(d.state().killed);
  CHECK_FALSE(d.state().motors_on);
  CHECK(d.state().thrust == 0.0);
  double min_z = 1e9;
  for (int i = 0; i < 3000; ++i) {
    d.command(position_sp(V3(0, 0, 1.5)));  // the ground station keeps streaming
    d.step(0.001);
    min_z = std::min(min_z, d.state().position.z());
    REQUIRE_FALSE(d.state().motors_on);
  }
  CHECK(min_z == 0.0);
  CHECK(d.state().on_ground);
  CHECK(d.state().position == V3::Zero());
  CHECK(d.setpoint().kind == Kind::none);

  d.reset(V3(0, 0, 0), 0.0);
  CHECK_FALSE(d.state().killed);
  d.command(position_sp(V3(0, 0, 1)));
  d.step(10.0);
  CHECK((d.state().position - V3(0, 0, 1)).norm() < 0.01);
}

TEST_CASE("sim dynamics: velocity setpoints fly the commanded velocity and yaw rate") {
  SimulatedDynamics d = hovering(V3(0, 0, 1));
  SimSetpoint sp;
  sp.kind = Kind::velocity;
  sp.velocity = V3(0.5, -0.2, 0.1);
  sp.yaw_rate = 0.5;
  d.command(sp);
  d.step(3.0);
  const double yaw_before = d.state().yaw;
  const V3 p_before = d.state().position;
  d.step(1.0);
  CHECK((d.state().velocity - sp.velocity).norm() < 0.01);
  CHECK((d.state().position - p_before - sp.velocity).norm() < 0.01);
  CHECK(d.state().yaw_rate == doctest::Approx(0.5));
  CHECK(d.state().yaw - yaw_before == doctest::Approx(0.5).epsilon(1e-6));
}

// The firmware's level-out (supervisor.c, supervisorOverrideSetpoint, WarningLevelOut):
// mode.x/y disabled, roll and pitch absolute 0, so controller_pid.c flies attitude 0 whatever
// the velocity loop of position_controller_pid.c says, with the thrust of its z loops.
// Horizontally only drag acts once the tilt has decayed.
//
// By hand: with the tilt decaying from theta0 as exp(-k t) (k = 1 / attitude_time_constant
// = 6 /s) and the height held (thrust * cos(tilt) = m g), the horizontal acceleration is
// g tan(theta) - d v (d = drag = 0.1 /s). Linearised in theta,
//   v(t) = v0 e^(-d t) + A (e^(-k t) - e^(-d t)),   A = g theta0 / (d - k),
//   x(T) = v0 (1 - e^(-d T)) / d + A ((1 - e^(-k T)) / k - (1 - e^(-d T)) / d).
// The first term is the drag-only coast; the second is the attitude lag.
double level_out_displacement(double v0, double theta0, double T) {
  const double d = SimDynamicsParams{}.drag;
  const double k = 1.0 / SimDynamicsParams{}.attitude_time_constant;
  const double A = g * std::tan(theta0) / (d - k);
  return v0 * (1.0 - std::exp(-d * T)) / d +
         A * ((1.0 - std::exp(-k * T)) / k - (1.0 - std::exp(-d * T)) / d);
}

TEST_CASE("sim dynamics: level zeroes roll and pitch, holds z and coasts on drag alone") {
  // Cruise at 1 m/s along x (a velocity setpoint, so nothing brakes before the switch).
  // The velocity integrator takes tens of seconds (kp / ki = 25 s) to remove the last
  // per cent of error, so v0 is a little under 1 m/s; in steady flight the tilt balances
  // drag, tan(theta0) = d v0 / g (0.0102 at 1 m/s).
  SimulatedDynamics d = hovering(V3(0, 0, 1));
  SimSetpoint cruise;
  cruise.kind = Kind::velocity;
  cruise.velocity = V3(1.0, 0, 0);
  d.command(cruise);
  d.step(5.0);
  const SimVehicleState before = d.state();
  const double v0 = before.velocity.x();
  REQUIRE(v0 == doctest::Approx(1.0).epsilon(0.03));
  REQUIRE(std::tan(before.tilt.y()) == doctest::Approx(0.1 * v0 / g).epsilon(0.02));
  REQUIRE(std::abs(before.position.z() - 1.0) < 0.01);

  SimSetpoint level = kind_sp(Kind::level);
  level.position = V3(-5.0, 7.0, 1.0);  // x and y are not controlled
  level.velocity = V3(-1.0, 0, 0);      // not used either
  level.yaw = 1.0;                      // nor this: the yaw is held
  d.command(level);
  double max_z_error = 0.0;
  for (int i = 0; i < 1500; ++i) {
    d.step(0.001);
    max_z_error = std::max(max_z_error, std::abs(d.state().position.z() - 1.0));
    REQUIRE(d.state().motors_on);
  }
  const SimVehicleState& st = d.state();
  const double dx = st.position.x() - before.position.x();
  const double expected = level_out_displacement(v0, before.tilt.y(), 1.5);
  MESSAGE("level from ", v0, " m/s: dx ", dx, " m over 1.5 s, by hand ", expected, " (drag only ",
          v0 * (1.0 - std::exp(-0.15)) / 0.1, ")");
  // Per m/s of v0: 1.393 m drag only, + 0.021 m of attitude lag. What the formula leaves
  // out (tan against the linearised tilt, the thrust not tilt-compensated while the tilt
  // decays, Euler at 1 ms) is below a millimetre here: 5 mm is a generous bound.
  CHECK(dx == doctest::Approx(expected).epsilon(0.0035));
  CHECK(dx == doctest::Approx(1.414 * v0).epsilon(0.0035));
  // Still coasting: per m/s of v0, e^(-0.15) + the lag term, 0.861 + 0.015 m/s.
  CHECK(st.velocity.x() == doctest::Approx(0.875 * v0).epsilon(0.01));
  // Levelled: theta0 e^(-9) = 1.3e-6 rad, and no velocity loop acts on the tilt.
  CHECK(st.tilt.cwiseAbs().maxCoeff() < 1e-5);
  CHECK(std::abs(st.position.y() - before.position.y()) < 1e-6);
  CHECK(std::abs(st.yaw - before.yaw) < 1e-9);
  CHECK(max_z_error < 0.01);  // the z loops hold the height (here a few mm at most)
  CHECK(d.setpoint().kind == Kind::level);
}

TEST_CASE("sim dynamics: level holds the yaw the controller was holding") {
  SUBCASE("after a position setpoint: its yaw, not the level setpoint's") {
    SimulatedDynamics d({}, seed);
    d.command(position_sp(V3(0, 0, 1), 0.5));
    d.step(10.0);
    REQUIRE(d.state().yaw == doctest::Approx(0.5).epsilon(1e-6));
    SimSetpoint level = kind_sp(Kind::level);
    level.position = V3(0, 0, 1);
    d.command(level);
    d.step(2.0);
    CHECK(d.state().yaw == doctest::Approx(0.5).epsilon(1e-6));
    CHECK(std::abs(d.state().position.z() - 1.0) < 0.01);
  }
  SUBCASE("after a yaw rate: rate 0 from the switch on") {
    SimulatedDynamics d = hovering(V3(0, 0, 1));
    SimSetpoint spin;
    spin.kind = Kind::velocity;
    spin.yaw_rate = 0.5;
    d.command(spin);
    d.step(1.0);
    REQUIRE(d.state().yaw_rate == doctest::Approx(0.5));
    SimSetpoint level = kind_sp(Kind::level);
    level.position = V3(0, 0, 1);
    level.yaw_rate = 0.5;  // not used: the supervisor sets the rate to 0
    d.command(level);
    d.step(0.001);  // the controller takes it at its next tick, which starts this step
    const double yaw = d.state().yaw;
    d.step(1.0);
    CHECK(d.state().yaw_rate == 0.0);
    CHECK(std::abs(d.state().yaw - yaw) < 1e-9);
  }
}

TEST_CASE("sim dynamics: yaw takes the short way and respects its rate limit") {
  SimulatedDynamics d({}, seed);
  d.reset(V3::Zero(), -170.0 * pi / 180.0);
  d.command(position_sp(V3(0, 0, 1), 170.0 * pi / 180.0));
  double max_rate = 0.0;
  double min_abs_yaw = 10.0;
  for (int i = 0; i < 3000; ++i) {
    d.step(0.001);
    max_rate = std::max(max_rate, std::abs(d.state().yaw_rate));
    min_abs_yaw = std::min(min_abs_yaw, std::abs(d.state().yaw));
  }
  CHECK(d.state().yaw == doctest::Approx(170.0 * pi / 180.0).epsilon(1e-3));
  CHECK(min_abs_yaw > 169.0 * pi / 180.0);  // through +-180, never through 0
  CHECK(max_rate <= d.params().max_yaw_rate);

  // A half turn saturates the rate.
  d.command(position_sp(V3(0, 0, 1), -10.0 * pi / 180.0));
  d.step(0.2);
  CHECK(std::abs(d.state().yaw_rate) == doctest::Approx(d.params().max_yaw_rate));
  // The attitude quaternion carries yaw and tilt.
  const V3 heading = d.state().attitude * V3::UnitX();
  CHECK(std::atan2(heading.y(), heading.x()) == doctest::Approx(d.state().yaw).epsilon(1e-6));
}

TEST_CASE("sim dynamics: a non-finite setpoint is ignored") {
  SimulatedDynamics d = hovering(V3(0, 0, 1));
  SimSetpoint bad = position_sp(V3(std::nan(""), 0, 1));
  d.command(bad);
  d.step(1.0);
  CHECK(d.setpoint().kind == Kind::position);
  CHECK((d.state().position - V3(0, 0, 1)).norm() < 0.002);
  CHECK(d.state().position.allFinite());
}

TEST_CASE("sim dynamics: estimate noise is seeded, white and of the configured size") {
  auto samples = [](std::uint64_t s) {
    SimulatedDynamics d = hovering(V3(0, 0, 1), {}, s);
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
  double lag1 = 0.0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    var += (a[i] - mean).cwiseAbs2();
    if (i > 0) lag1 += (a[i].x() - mean.x()) * (a[i - 1].x() - mean.x());
  }
  var /= static_cast<double>(a.size());
  const double std_expected = SimDynamicsParams{}.position_noise_std;
  for (int axis = 0; axis < 3; ++axis) {
    CAPTURE(axis);
    CHECK(std::sqrt(var[axis]) == doctest::Approx(std_expected).epsilon(0.05));
    CHECK(std::abs(mean[axis]) < 0.0002);
  }
  CHECK(std::abs(lag1 / (var.x() * a.size())) < 0.06);  // a new sample every 10 ms

  CHECK(samples(7) == a);
  const std::vector<V3> b = samples(8);
  CHECK(b != a);
  int equal = 0;
  for (std::size_t i = 0; i < a.size(); ++i) equal += a[i] == b[i] ? 1 : 0;
  CHECK(equal == 0);

  SimDynamicsParams quiet;
  quiet.position_noise_std = 0.0;
  SimulatedDynamics q = hovering(V3(0, 0, 1), quiet);
  CHECK(q.estimate() == q.state().position);
}

TEST_CASE("sim dynamics: the result does not depend on how time is sliced") {
  // The same setpoint schedule flown with 1 ms, 20 ms and 2.5 ms calls (the last carries
  // half a step over each time); the states must agree bit for bit.
  auto fly = [](double dt) {
    SimulatedDynamics d({}, seed);
    std::vector<SimVehicleState> snapshots;
    std::vector<V3> estimates;
    const std::vector<std::pair<double, SimSetpoint>> schedule = {
        {0.0, position_sp(V3(0, 0, 1))},
        {3.0, full_state_sp(V3(0.5, 0, 1), V3(0.5, 0, 0), V3::Zero())},
        {4.0, position_sp(V3(1, 1, 1.5), 1.0)},
        {6.0, kind_sp(Kind::stop)},
    };
    const int calls = static_cast<int>(std::lround(8.0 / dt));
    std::size_t next = 0;
    for (int i = 0; i < calls; ++i) {
      const double t = i * dt;
      while (next < schedule.size() && schedule[next].first <= t + 1e-9) {
        d.command(schedule[next].second);
        ++next;
      }
      d.step(dt);
      if (std::abs(std::remainder(t + dt, 0.1)) < 1e-9) {
        snapshots.push_back(d.state());
        estimates.push_back(d.estimate());
      }
    }
    return std::make_tuple(snapshots, estimates, d.time());
  };
  const auto [s1, e1, t1] = fly(0.001);
  const auto [s20, e20, t20] = fly(0.020);
  const auto [s25, e25, t25] = fly(0.0025);
  REQUIRE(s1.size() == 80);
  REQUIRE(s20.size() == s1.size());
  REQUIRE(s25.size() == s1.size());
  CHECK(t1 == doctest::Approx(8.0));
  CHECK(t20 == t1);
  CHECK(t25 == t1);
  for (std::size_t i = 0; i < s1.size(); ++i) {
    CAPTURE(i);
    REQUIRE(s20[i].position == s1[i].position);
    REQUIRE(s20[i].velocity == s1[i].velocity);
    REQUIRE(s20[i].tilt == s1[i].tilt);
    REQUIRE(s20[i].yaw == s1[i].yaw);
    REQUIRE(s20[i].thrust == s1[i].thrust);
    REQUIRE(e20[i] == e1[i]);
    REQUIRE(s25[i].position == s1[i].position);
    REQUIRE(e25[i] == e1[i]);
  }
  // It did fly (and land): the comparison is not of two drones resting on the floor.
  CHECK(s1[50].position.z() > 1.0);
  CHECK(s1.back().on_ground);
}
