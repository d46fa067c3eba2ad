// The simulated planner's moves and the body rates it hands the controller, as
// crtpCommanderHighLevelGetSetpoint does with poly4d_eval's omega (pptraj.c). Expected
// values by hand: s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5, s''' = 60 - 360 tau + 360 tau^2.
#include <doctest/doctest.h>

#include <chrono>
#include <cmath>

#include "sim/high_level_commander.hpp"

using namespace flockd;

namespace {
sim::HighLevelPlan go_x(double d, double duration) {
  sim::HighLevelPlan p;
  p.t0 = Nanos{0};
  p.duration = duration;
  p.from = Eigen::Vector3d(0, 0, 1);
  p.to = Eigen::Vector3d(d, 0, 1);
  return p;
}
Nanos at(double s) {
  return Nanos{static_cast<std::int64_t>(s * 1e9)};
}
}  // namespace

TEST_SUITE("high-level evaluation") {
  TEST_CASE("a 1 m move along x in 1 s: jerk 60, -30 and 60 m/s^3; pitch = jerk / g") {
    const auto p = go_x(1.0, 1.0);
    // tau = 0+: acceleration 0, jerk 60 along x, thrust straight up: pitch 60 / 9.81.
    const auto start = sim::evaluate(p, at(1e-9));
    CHECK(start.jerk.x() == doctest::Approx(60.0).epsilon(1e-6));
    CHECK(start.pitch_rate == doctest::Approx(60.0 / 9.81).epsilon(1e-4));
    CHECK(start.roll_rate == doctest::Approx(0.0));
    // tau = 0.5: acceleration 0 again, jerk -30.
    const auto mid = sim::evaluate(p, at(0.5));
    CHECK(mid.acc.norm() < 1e-9);
    CHECK(mid.jerk.x() == doctest::Approx(-30.0));
    CHECK(mid.pitch_rate == doctest::Approx(-30.0 / 9.81).epsilon(1e-4));
    // tau = 0.25: a = 60 tau (1 - 3 tau + 2 tau^2) = 5.625 m/s^2, jerk 60 - 90 + 22.5 = -7.5;
    // thrust (5.625, 0, 9.81), |f| = 11.3083, z_b = (0.49742, 0, 0.86751), x_b =
    // (0.86751, 0, -0.49742), perpendicular to z_b: pitch = (j . x_b) / |f| =
    // -7.5 * 0.86751 / 11.3083 = -0.57536.
    const auto q = sim::evaluate(p, at(0.25));
    CHECK(q.acc.x() == doctest::Approx(5.625));
    CHECK(q.jerk.x() == doctest::Approx(-7.5));
    CHECK(q.pitch_rate == doctest::Approx(-0.57536).epsilon(1e-4).scale(0));
  }
  TEST_CASE("before and after the move: no jerk, no rates") {
    const auto p = go_x(1.0, 1.0);
    for (double t : {0.0, 1.0, 2.0}) {
      CAPTURE(t);
      const auto e = sim::evaluate(p, at(t));
      CHECK(e.jerk.norm() == 0.0);
      CHECK(e.roll_rate == 0.0);
      CHECK(e.pitch_rate == 0.0);
    }
  }
  TEST_CASE("a move along y facing x is a roll, of the opposite sign") {
    sim::HighLevelPlan p = go_x(0.0, 2.0);
    p.to = Eigen::Vector3d(0, 2, 1);
    // tau = 0+: jerk 60 * 2 / 8 = 15 along y; y_b = y: roll = -15 / 9.81.
    const auto e = sim::evaluate(p, at(1e-9));
    CHECK(e.roll_rate == doctest::Approx(-15.0 / 9.81).epsilon(1e-4));
    CHECK(e.pitch_rate == doctest::Approx(0.0));
  }
}
