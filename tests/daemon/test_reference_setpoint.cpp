// A reference as the full-state packet: the body rates its jerk calls for travel in the
// packet's rate fields (milliradians per second), as the firmware's fullStateDecoder reads
// them. Expected values by hand (g = 9.81).
#include <doctest/doctest.h>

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
}
