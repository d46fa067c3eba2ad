// A reference as the full-state packet: the body rates its jerk calls for travel in the
// packet's rate fields (milliradians per second), as the firmware's fullStateDecoder reads
// them. Expected values by hand (g = 9.81).
#include <doctest/doctest.h>

#include <numbers>
#include <variant>

#include "crtp/setpoint_codec.hpp"
#include "daemon/reference_setpoint.hpp"

using namespace flockd;

TEST_SUITE("reference_setpoint") {
  TEST_CASE("full state carries the jerk's body rates and the yaw rate") {
    formation::Reference r;
    r.position = formation::Vec3(1, 2, 1);
    r.jerk = formation::Vec3(2.0, 0, 0);  // hovering, facing x: pitch 2 / 9.81 = 0.2039 rad/s
    r.yaw_rate = 0.5;
    auto p = daemon::encode_reference(r, config::SetpointKind::full_state);
    REQUIRE(p.has_value());
    auto d = crtp::decode_generic_setpoint(*p);
    REQUIRE(d.has_value());
    const auto& fs = std::get<crtp::FullStateSetpoint>(*d);
    CHECK(fs.angular_rate.x == doctest::Approx(0.0));
    CHECK(fs.angular_rate.y == doctest::Approx(0.204).epsilon(0.003).scale(0));  // 204 mrad/s
    CHECK(fs.angular_rate.z == doctest::Approx(0.5));
  }
  TEST_CASE("rates beyond the packet's int16 are clamped, not refused") {
    formation::Reference r;
    r.jerk = formation::Vec3(0, 1000.0, 0);  // 102 rad/s of roll asked
    auto p = daemon::encode_reference(r, config::SetpointKind::full_state);
    REQUIRE(p.has_value());
    const auto d = crtp::decode_generic_setpoint(*p);
    REQUIRE(d.has_value());
    CHECK(std::get<crtp::FullStateSetpoint>(*d).angular_rate.x == doctest::Approx(-32.0));
  }
  TEST_CASE("position setpoints carry no rates") {
    formation::Reference r;
    r.jerk = formation::Vec3(2.0, 0, 0);
    auto p = daemon::encode_reference(r, config::SetpointKind::position);
    REQUIRE(p.has_value());
    const auto d = crtp::decode_generic_setpoint(*p);
    REQUIRE(d.has_value());
    CHECK(std::holds_alternative<crtp::PositionSetpoint>(*d));
  }
  TEST_CASE("a setpoint led by 0.5 s: constant jerk and yaw rate, worked by hand") {
    formation::Reference r;
    r.position = {1.0, 0.0, 1.0};
    r.velocity = {2.0, 0.0, 0.0};
    r.acceleration = {0.0, 4.0, 0.0};
    r.jerk = {0.0, 0.0, 6.0};
    r.yaw = 3.0;
    r.yaw_rate = 1.0;
    const auto l = daemon::lead_reference(r, 0.5);
    // x: 1 + 2 (0.5); y: 4 (0.25) / 2; z: 1 + 6 (0.125) / 6.
    CHECK(l.position.x() == doctest::Approx(2.0));
    CHECK(l.position.y() == doctest::Approx(0.5));
    CHECK(l.position.z() == doctest::Approx(1.125));
    CHECK(l.velocity.x() == doctest::Approx(2.0));
    CHECK(l.velocity.y() == doctest::Approx(2.0));
    CHECK(l.velocity.z() == doctest::Approx(0.75));  // 6 (0.25) / 2
    CHECK(l.acceleration.z() == doctest::Approx(3.0));
    CHECK(l.yaw == doctest::Approx(3.5 - 2 * std::numbers::pi));  // wrapped to [-pi, pi)
    CHECK(l.jerk.z() == doctest::Approx(6.0));
  }
}
