// Body rates from a reference's acceleration, jerk and yaw. The expected values are worked
// out by hand from the flatness relations as the firmware's planner writes them
// (pptraj.c, poly4d_eval), g = 9.81 m/s^2.
#include <doctest/doctest.h>

#include <cmath>
#include <limits>

#include "formation/body_rates.hpp"

using flockd::formation::body_rates;
using flockd::formation::kPi;
using flockd::formation::Vec3;

TEST_SUITE("body_rates") {
  TEST_CASE("hovering, jerk forward: pitch at j / g, nothing else") {
    // z_b = z, x_b = x, y_b = y: h = (1, 0, 0) / 9.81, pitch = h . x_b.
    const auto w = body_rates(Vec3::Zero(), Vec3(1, 0, 0), 0.0, 0.0);
    CHECK(w.roll == doctest::Approx(0.0));
    CHECK(w.pitch == doctest::Approx(1.0 / 9.81).scale(0));
    CHECK(w.yaw == doctest::Approx(0.0));
  }
  TEST_CASE("facing +y, the same jerk is a roll") {
    // x_c = (0, 1, 0): y_b = z x y = -x, x_b = y; roll = -h . y_b = 1 / 9.81.
    const auto w = body_rates(Vec3::Zero(), Vec3(1, 0, 0), kPi / 2.0, 0.0);
    CHECK(w.roll == doctest::Approx(1.0 / 9.81).scale(0));
    CHECK(std::abs(w.pitch) < 1e-12);
  }
  TEST_CASE("tilted 45 degrees toward +x, jerk along +y, turning") {
    // thrust (9.81, 0, 9.81), |f| = 13.8734; z_b = (1, 0, 1)/sqrt 2, y_b = (0, 1, 0),
    // x_b = (1, 0, -1)/sqrt 2; h = (0, 1, 0) / 13.8734: roll = -0.072081, pitch 0;
    // yaw = z_b.z * 1 rad/s = 0.707107.
    const auto w = body_rates(Vec3(9.81, 0, 0), Vec3(0, 1, 0), 0.0, 1.0);
    CHECK(w.roll == doctest::Approx(-1.0 / (9.81 * std::sqrt(2.0))).scale(0));
    CHECK(std::abs(w.pitch) < 1e-12);
    CHECK(w.yaw == doctest::Approx(std::sqrt(0.5)));
  }
  TEST_CASE("jerk along the thrust changes its size, not its direction") {
    const auto w = body_rates(Vec3(0, 0, 1), Vec3(0, 0, 5), 0.3, 0.0);
    CHECK(w.roll == doctest::Approx(0.0));
    CHECK(w.pitch == doctest::Approx(0.0));
  }
  TEST_CASE("free fall or bad input: no roll or pitch rate") {
    const auto fall = body_rates(Vec3(0, 0, -9.81), Vec3(3, 0, 0), 0.0, 0.5);
    CHECK(fall.roll == 0.0);
    CHECK(fall.pitch == 0.0);
    const double nan = std::numeric_limits<double>::quiet_NaN();
    const auto bad = body_rates(Vec3::Zero(), Vec3(nan, 0, 0), 0.0, 0.0);
    CHECK(bad.roll == 0.0);
    CHECK(bad.pitch == 0.0);
  }
}
