#include <doctest/doctest.h>

#include <cmath>
#include <string>
#include <vector>

#include "crtp/setpoint_codec.hpp"
#include "test_helpers.hpp"

namespace {

using namespace flockd::crtp;
using namespace flockd::crtp::test;

struct EncodeRow {
  const char* legend;
  flockd::Result<CrtpPacket> packet;
  Bytes wire;  // header + payload, by hand from crtp_commander_generic.c
};

}  // namespace

TEST_CASE("generic setpoint encoders: exact bytes") {
  FullStateSetpoint full;
  full.position = {1.0f, -2.0f, 0.5f};
  full.velocity = {0.1f, 0.0f, -0.1f};
  full.acceleration = {0.0f, 0.0f, 9.81f};
  full.attitude = {0.0f, 0.0f, 0.0f, 1.0f};
  full.angular_rate = {0.001f, -0.002f, 1.5f};

  FullStateSetpoint tilted = full;
  tilted.attitude = {0.5f, 0.5f, 0.5f, 0.5f};

  const std::vector<EncodeRow> rows = {
      {"stop: type 0 alone", encode_stop_setpoint(), bytes({0x70, 0x00})},
      {"position (1, 2, 0.5) m, yaw 90 deg", encode_position_setpoint({{1.0f, 2.0f, 0.5f}, 90.0f}),
       cat(bytes({0x70, 0x07}), f32_1, f32_2, f32_0_5, f32_90)},
      {"velocity-world, protocol 9: type 8, yaw rate as is",
       encode_velocity_world_setpoint({{0.5f, -0.5f, 0.0f}, 45.0f}, 9),
       cat(bytes({0x70, 0x08}), f32_0_5, f32_m0_5, f32_0, f32_45)},
      {"velocity-world, protocol 8: legacy type 1, yaw rate negated",
       encode_velocity_world_setpoint({{0.5f, -0.5f, 0.0f}, 45.0f}, 8),
       cat(bytes({0x70, 0x01}), f32_0_5, f32_m0_5, f32_0, f32_m45)},
      {"hover, protocol 12: type 10 (vx, vy, yaw rate, z)",
       encode_hover_setpoint({1.0f, 0.0f, -90.0f, 0.5f}, 12),
       cat(bytes({0x70, 0x0A}), f32_1, f32_0, f32_m90, f32_0_5)},
      {"hover, protocol 7: legacy type 5, yaw rate negated",
       encode_hover_setpoint({1.0f, 0.0f, -90.0f, 0.5f}, 7),
       cat(bytes({0x70, 0x05}), f32_1, f32_0, f32_90, f32_0_5)},
      // mm: 1000 = E8 03, -2000 = 30 F8, 500 = F4 01; mm/s: 100 = 64 00, -100 = 9C FF;
      // mm/s^2: 9810 = 52 26; identity = C0000000; mrad/s: 1, -2 = FE FF, 1500 = DC 05
      {"full state, identity attitude", encode_full_state_setpoint(full),
       bytes({0x70, 0x06, 0xE8, 0x03, 0x30, 0xF8, 0xF4, 0x01, 0x64, 0x00,
              0x00, 0x00, 0x9C, 0xFF, 0x00, 0x00, 0x00, 0x00, 0x52, 0x26,
              0x00, 0x00, 0x00, 0xC0, 0x01, 0x00, 0xFE, 0xFF, 0xDC, 0x05})},
      {"full state, quaternion (0.5, 0.5, 0.5, 0.5) = 0x1695A569",
       encode_full_state_setpoint(tilted),
       bytes({0x70, 0x06, 0xE8, 0x03, 0x30, 0xF8, 0xF4, 0x01, 0x64, 0x00,
              0x00, 0x00, 0x9C, 0xFF, 0x00, 0x00, 0x00, 0x00, 0x52, 0x26,
              0x69, 0xA5, 0x95, 0x16, 0x01, 0x00, 0xFE, 0xFF, 0xDC, 0x05})},
      {"notify setpoints stop, 0 ms: 7:1 [0x00, u32]", encode_notify_setpoints_stop(),
       bytes({0x71, 0x00, 0x00, 0x00, 0x00, 0x00})},
      {"notify setpoints stop, 100 ms", encode_notify_setpoints_stop(100),
       bytes({0x71, 0x00, 0x64, 0x00, 0x00, 0x00})},
  };
  for (const auto& row : rows) {
    SUBCASE(row.legend) {
      REQUIRE_MESSAGE(row.packet.has_value(), row.packet.error());
      CHECK(hex(wire_of(*row.packet)) == hex(row.wire));
    }
  }
}

TEST_CASE("generic setpoint payload sizes match the firmware's ASSERTed struct sizes") {
  // Payload = type byte + sizeof(struct ...Packet_s): a wrong size fails an ASSERT and resets the
  // Crazyflie.
  CHECK(encode_stop_setpoint().size() == 1);
  CHECK(encode_position_setpoint({}).value().size() == 1 + 16);
  CHECK(encode_velocity_world_setpoint({}, 12).value().size() == 1 + 16);
  CHECK(encode_velocity_world_setpoint({}, 1).value().size() == 1 + 16);
  CHECK(encode_hover_setpoint({}, 12).value().size() == 1 + 16);
  CHECK(encode_full_state_setpoint({}).value().size() == 1 + 28);
  // notifySetpointsStop: type byte + uint32 = 5 payload bytes, 6 bytes on the air with the
  // header (crtp_commander.c ASSERTs datalen == 4 after the type byte).
  CHECK(encode_notify_setpoints_stop().size() == 5);
  CHECK(encode_notify_setpoints_stop().to_wire().size() == 6);
}

TEST_CASE("generic setpoint encoders reject bad values with the field named") {
  struct Row {
    const char* legend;
    flockd::Result<CrtpPacket> packet;
    const char* message_part;
  };
  FullStateSetpoint far;
  far.position.x = 40.0f;
  FullStateSetpoint zero_quat;
  zero_quat.attitude = {0.0f, 0.0f, 0.0f, 0.0f};
  FullStateSetpoint nan_rate;
  nan_rate.angular_rate.z = NAN;
  FullStateSetpoint fast;
  fast.velocity.y = -33.0f;
  const std::vector<Row> rows = {
      {"position NaN x", encode_position_setpoint({{NAN, 0.0f, 0.0f}, 0.0f}), "x is not finite"},
      {"position inf yaw", encode_position_setpoint({{}, INFINITY}), "yaw is not finite"},
      {"velocity NaN vz", encode_velocity_world_setpoint({{0.0f, 0.0f, NAN}, 0.0f}, 9),
       "vz is not finite"},
      {"hover NaN z", encode_hover_setpoint({0.0f, 0.0f, 0.0f, NAN}, 9),
       "z distance is not finite"},
      {"full state x = 40 m exceeds int16 mm", encode_full_state_setpoint(far),
       "x = 40.000000 out of the int16 range"},
      {"full state vy = -33 m/s", encode_full_state_setpoint(fast), "vy"},
      {"full state zero quaternion", encode_full_state_setpoint(zero_quat), "quaternion is zero"},
      {"full state NaN yaw rate", encode_full_state_setpoint(nan_rate), "yaw rate is not finite"},
  };
  for (const auto& row : rows) {
    SUBCASE(row.legend) {
      REQUIRE_FALSE(row.packet.has_value());
      INFO(row.packet.error());
      CHECK(row.packet.error().find(row.message_part) != std::string::npos);
    }
  }
  SUBCASE("full state at the int16 limits is accepted") {
    FullStateSetpoint edge;
    edge.position = {32.767f, -32.768f, 0.0f};
    auto p = encode_full_state_setpoint(edge);
    REQUIRE(p.has_value());
    const Bytes w = wire_of(*p);
    CHECK(hex(Bytes(w.begin() + 2, w.begin() + 6)) == "FF 7F 00 80");
  }
}

TEST_CASE("generic setpoint decoders") {
  SUBCASE("stop") {
    auto d = decode_generic_setpoint(packet(bytes({0x70, 0x00})));
    REQUIRE(d.has_value());
    CHECK(std::holds_alternative<StopSetpoint>(*d));
  }
  SUBCASE("position") {
    auto d =
        decode_generic_setpoint(packet(cat(bytes({0x70, 0x07}), f32_1, f32_2, f32_0_5, f32_90)));
    REQUIRE(d.has_value());
    CHECK(std::get<PositionSetpoint>(*d) == PositionSetpoint{{1.0f, 2.0f, 0.5f}, 90.0f});
  }
  SUBCASE("velocity world type 8 and legacy type 1 give the applied yaw rate") {
    auto v8 =
        decode_generic_setpoint(packet(cat(bytes({0x70, 0x08}), f32_0_5, f32_m0_5, f32_0, f32_45)));
    auto v1 = decode_generic_setpoint(
        packet(cat(bytes({0x70, 0x01}), f32_0_5, f32_m0_5, f32_0, f32_m45)));
    REQUIRE(v8.has_value());
    REQUIRE(v1.has_value());
    const VelocityWorldSetpoint expected{{0.5f, -0.5f, 0.0f}, 45.0f};
    CHECK(std::get<VelocityWorldSetpoint>(*v8) == expected);
    CHECK(std::get<VelocityWorldSetpoint>(*v1) == expected);
  }
  SUBCASE("hover type 10 and legacy type 5") {
    auto h10 =
        decode_generic_setpoint(packet(cat(bytes({0x70, 0x0A}), f32_1, f32_0, f32_m90, f32_0_5)));
    auto h5 =
        decode_generic_setpoint(packet(cat(bytes({0x70, 0x05}), f32_1, f32_0, f32_90, f32_0_5)));
    REQUIRE(h10.has_value());
    REQUIRE(h5.has_value());
    const HoverSetpoint expected{1.0f, 0.0f, -90.0f, 0.5f};
    CHECK(std::get<HoverSetpoint>(*h10) == expected);
    CHECK(std::get<HoverSetpoint>(*h5) == expected);
  }
  SUBCASE("full state in SI units") {
    auto d = decode_generic_setpoint(
        packet(bytes({0x70, 0x06, 0xE8, 0x03, 0x30, 0xF8, 0xF4, 0x01, 0x64, 0x00,
                      0x00, 0x00, 0x9C, 0xFF, 0x00, 0x00, 0x00, 0x00, 0x52, 0x26,
                      0x00, 0x00, 0x00, 0xC0, 0x01, 0x00, 0xFE, 0xFF, 0xDC, 0x05})));
    REQUIRE(d.has_value());
    const auto& fs = std::get<FullStateSetpoint>(*d);
    CHECK(fs.position.x == doctest::Approx(1.0));
    CHECK(fs.position.y == doctest::Approx(-2.0));
    CHECK(fs.position.z == doctest::Approx(0.5));
    CHECK(fs.velocity.x == doctest::Approx(0.1).scale(0));
    CHECK(fs.velocity.z == doctest::Approx(-0.1).scale(0));
    CHECK(fs.acceleration.z == doctest::Approx(9.81));
    CHECK(fs.attitude == Quaternion{0.0f, 0.0f, 0.0f, 1.0f});
    CHECK(fs.angular_rate.x == doctest::Approx(0.001).scale(0));
    CHECK(fs.angular_rate.y == doctest::Approx(-0.002).scale(0));
    CHECK(fs.angular_rate.z == doctest::Approx(1.5));
  }
  SUBCASE("notify setpoints stop") {
    auto d = decode_meta_command(packet(bytes({0x71, 0x00, 0x64, 0x00, 0x00, 0x00})));
    REQUIRE(d.has_value());
    CHECK(d->remain_valid_ms == 100);
  }
}

TEST_CASE("generic setpoint decoders reject malformed packets") {
  struct Row {
    const char* legend;
    Bytes wire;
    const char* message_part;
  };
  const std::vector<Row> rows = {
      {"empty", bytes({0x70}), "empty"},
      {"stop with a trailing byte", bytes({0x70, 0x00, 0x00}), "2 payload bytes, expected 1"},
      {"position one byte short", cat(bytes({0x70, 0x07}), f32_1, f32_2, f32_0_5, bytes({0, 0, 0})),
       "16 payload bytes, expected 17"},
      {"hover one byte long", cat(bytes({0x70, 0x0A}), f32_1, f32_0, f32_m90, f32_0_5, bytes({0})),
       "18 payload bytes, expected 17"},
      {"full state 28 bytes", cat(bytes({0x70, 0x06}), Bytes(27, 0)), "expected 29"},
      {"unknown type 0x20", bytes({0x70, 0x20}), "unknown type 0x20"},
      {"unsupported manual type", cat(bytes({0x70, 0x0B}), Bytes(15, 0)), "manual"},
      {"wrong channel", bytes({0x71, 0x00}), "expected port 7 channel 0"},
      {"wrong port", bytes({0x80, 0x00}), "expected port 7 channel 0, got port 8"},
  };
  for (const auto& row : rows) {
    SUBCASE(row.legend) {
      auto d = decode_generic_setpoint(packet(row.wire));
      REQUIRE_FALSE(d.has_value());
      INFO(d.error());
      CHECK(d.error().find(row.message_part) != std::string::npos);
    }
  }
  SUBCASE("meta command: 4 bytes, 6 bytes, unknown type, empty, wrong channel") {
    CHECK_FALSE(decode_meta_command(packet(bytes({0x71, 0x00, 0x00, 0x00, 0x00}))).has_value());
    CHECK_FALSE(
        decode_meta_command(packet(bytes({0x71, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00}))).has_value());
    CHECK_FALSE(decode_meta_command(packet(bytes({0x71, 0x01, 0, 0, 0, 0}))).has_value());
    CHECK_FALSE(decode_meta_command(packet(bytes({0x71}))).has_value());
    CHECK_FALSE(decode_meta_command(packet(bytes({0x70, 0x00, 0, 0, 0, 0}))).has_value());
  }
}

TEST_CASE("generic setpoints round-trip through encode and decode") {
  const std::vector<GenericSetpoint> cases = {
      StopSetpoint{},
      PositionSetpoint{{-1.25f, 3.5f, 0.75f}, -170.0f},
      VelocityWorldSetpoint{{0.2f, -0.3f, 0.1f}, 12.5f},
      HoverSetpoint{0.4f, -0.1f, 30.0f, 1.2f},
  };
  for (int version : {7, 9, 12}) {
    for (const auto& sp : cases) {
      auto p = encode_setpoint(sp, version);
      REQUIRE(p.has_value());
      auto d = decode_generic_setpoint(*p);
      REQUIRE(d.has_value());
      CHECK(*d == sp);
    }
  }
  FullStateSetpoint fs;
  fs.position = {1.234f, -0.567f, 2.0f};
  fs.velocity = {0.5f, 0.25f, -0.125f};
  fs.acceleration = {-1.0f, 2.5f, 0.3f};
  fs.attitude = {0.1f, -0.2f, 0.3f, 0.927362f};
  fs.angular_rate = {0.5f, -1.0f, 3.0f};
  auto p = encode_setpoint(fs, 12);
  REQUIRE(p.has_value());
  auto d = decode_generic_setpoint(*p);
  REQUIRE(d.has_value());
  const auto& out = std::get<FullStateSetpoint>(*d);
  CHECK(out.position.x == doctest::Approx(1.234).epsilon(0.001).scale(0));
  CHECK(out.position.y == doctest::Approx(-0.567).epsilon(0.002).scale(0));
  CHECK(out.acceleration.y == doctest::Approx(2.5));
  CHECK(out.angular_rate.z == doctest::Approx(3.0));
  CHECK(out.attitude.w == doctest::Approx(0.927362).epsilon(0.003).scale(0));
  CHECK(out.attitude.x == doctest::Approx(0.1).epsilon(0.03).scale(0));
}

TEST_CASE("GenericSetpointType and MetaCommandType to_string") {
  CHECK(to_string(GenericSetpointType::stop) == "stop");
  CHECK(to_string(GenericSetpointType::full_state) == "full_state");
  CHECK(to_string(GenericSetpointType::velocity_world) == "velocity_world");
  CHECK(to_string(GenericSetpointType::legacy_hover) == "legacy_hover");
  CHECK(to_string(static_cast<GenericSetpointType>(99)) == "unknown");
  CHECK(to_string(MetaCommandType::notify_setpoints_stop) == "notify_setpoints_stop");
}
