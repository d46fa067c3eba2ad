#include <doctest/doctest.h>

#include <cmath>
#include <string>
#include <vector>

#include "crtp/localization_codec.hpp"
#include "test_helpers.hpp"

namespace {

using namespace flockd::crtp;
using namespace flockd::crtp::test;

}  // namespace

TEST_CASE("localization encoders: exact bytes") {
  const std::vector<PackedPosition> positions = {{0x0A, {1.0f, -2.0f, 0.5f}},
                                                 {0x0B, {0.0f, 0.0f, 0.001f}}};
  const std::vector<PackedPose> poses = {{0x01, {1.0f, -2.0f, 0.5f}, {0.0f, 0.0f, 0.0f, 1.0f}},
                                         {0x02, {0.0f, 0.0f, 0.0f}, {0.0f, 0.0f, -0.6f, 0.8f}}};
  struct Row {
    const char* legend;
    flockd::Result<CrtpPacket> packet;
    Bytes wire;
  };
  const std::vector<Row> rows = {
      {"ext position 6:0 (1, 2, 0.5)", encode_ext_position({{1.0f, 2.0f, 0.5f}}),
       cat(bytes({0x60}), f32_1, f32_2, f32_0_5)},
      {"ext pose 6:1 type 8", encode_ext_pose({{1.0f, 2.0f, 0.5f}, {0.0f, 0.0f, 0.0f, 1.0f}}),
       cat(bytes({0x61, 0x08}), f32_1, f32_2, f32_0_5, f32_0, f32_0, f32_0, f32_1)},
      // id, x, y, z mm: 1000 = E8 03, -2000 = 30 F8, 500 = F4 01, 1 = 01 00
      {"two packed positions 6:2", encode_packed_positions(positions),
       bytes({0x62, 0x0A, 0xE8, 0x03, 0x30, 0xF8, 0xF4, 0x01, 0x0B, 0x00, 0x00, 0x00, 0x00, 0x01,
              0x00})},
      // identity = 00 00 00 C0; (0, 0, -0.6, 0.8) = 0xC00003B2
      {"two packed poses 6:1 type 9", encode_packed_poses(poses),
       bytes({0x61, 0x09, 0x01, 0xE8, 0x03, 0x30, 0xF8, 0xF4, 0x01, 0x00, 0x00, 0x00,
              0xC0, 0x02, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0xB2, 0x03, 0x00, 0xC0})},
  };
  for (const auto& row : rows) {
    SUBCASE(row.legend) {
      REQUIRE_MESSAGE(row.packet.has_value(), row.packet.error());
      CHECK(hex(wire_of(*row.packet)) == hex(row.wire));
    }
  }
  SUBCASE("sizes: 12, 29, 7n, 1 + 11n") {
    CHECK(encode_ext_position({}).value().size() == 12);
    CHECK(encode_ext_pose({}).value().size() == 29);
    const std::vector<PackedPosition> four(4);
    CHECK(encode_packed_positions(four).value().size() == 28);
    const std::vector<PackedPose> two(2);
    CHECK(encode_packed_poses(two).value().size() == 23);
  }
  SUBCASE("packed id is the last address byte") {
    CHECK(packed_id(0xE7E7E7E70A) == 0x0A);
  }
}

TEST_CASE("localization encoders reject bad input") {
  const std::vector<PackedPosition> five(5);
  const std::vector<PackedPose> three(3);
  const std::vector<PackedPosition> far = {{1, {0.0f, 33.0f, 0.0f}}};
  const std::vector<PackedPose> zero_quat = {{1, {}, {0.0f, 0.0f, 0.0f, 0.0f}}};
  struct Row {
    const char* legend;
    flockd::Result<CrtpPacket> packet;
    const char* message_part;
  };
  const std::vector<Row> rows = {
      {"ext position NaN", encode_ext_position({{NAN, 0.0f, 0.0f}}), "x is not finite"},
      {"ext pose inf qw", encode_ext_pose({{}, {0.0f, 0.0f, 0.0f, INFINITY}}), "qw is not finite"},
      {"no packed positions", encode_packed_positions({}), "0 items, expected 1..4"},
      {"five packed positions", encode_packed_positions(five), "5 items, expected 1..4"},
      {"three packed poses", encode_packed_poses(three), "3 items, expected 1..2"},
      {"packed position out of int16 mm", encode_packed_positions(far),
       "y = 33.000000 m out of range"},
      {"packed pose zero quaternion", encode_packed_poses(zero_quat), "quaternion is zero"},
  };
  for (const auto& row : rows) {
    SUBCASE(row.legend) {
      REQUIRE_FALSE(row.packet.has_value());
      INFO(row.packet.error());
      CHECK(row.packet.error().find(row.message_part) != std::string::npos);
    }
  }
}

TEST_CASE("localization decoder") {
  SUBCASE("ext position") {
    auto d = decode_localization(packet(cat(bytes({0x60}), f32_1, f32_2, f32_0_5)));
    REQUIRE(d.has_value());
    CHECK(std::get<ExtPosition>(*d) == ExtPosition{{1.0f, 2.0f, 0.5f}});
  }
  SUBCASE("ext pose") {
    auto d = decode_localization(
        packet(cat(bytes({0x61, 0x08}), f32_1, f32_2, f32_0_5, f32_0, f32_0, f32_0, f32_1)));
    REQUIRE(d.has_value());
    CHECK(std::get<ExtPose>(*d) == ExtPose{{1.0f, 2.0f, 0.5f}, {0.0f, 0.0f, 0.0f, 1.0f}});
  }
  SUBCASE("packed positions: count from the length") {
    auto d = decode_localization(packet(bytes({0x62, 0x0A, 0xE8, 0x03, 0x30, 0xF8, 0xF4, 0x01, 0x0B,
                                               0x00, 0x00, 0x00, 0x00, 0x01, 0x00})));
    REQUIRE(d.has_value());
    const auto& items = std::get<std::vector<PackedPosition>>(*d);
    REQUIRE(items.size() == 2);
    CHECK(items[0] == PackedPosition{0x0A, {1.0f, -2.0f, 0.5f}});
    CHECK(items[1].id == 0x0B);
    CHECK(items[1].position.z == doctest::Approx(0.001).scale(0));
  }
  SUBCASE("packed poses") {
    auto d = decode_localization(packet(
        bytes({0x61, 0x09, 0x01, 0xE8, 0x03, 0x30, 0xF8, 0xF4, 0x01, 0x00, 0x00, 0x00, 0xC0})));
    REQUIRE(d.has_value());
    const auto& items = std::get<std::vector<PackedPose>>(*d);
    REQUIRE(items.size() == 1);
    CHECK(items[0] == PackedPose{1, {1.0f, -2.0f, 0.5f}, {0.0f, 0.0f, 0.0f, 1.0f}});
  }
  SUBCASE("malformed") {
    struct Row {
      const char* legend;
      Bytes wire;
      const char* message_part;
    };
    const std::vector<Row> rows = {
        {"ext position 11 bytes", cat(bytes({0x60}), f32_1, f32_2, bytes({0, 0, 0})),
         "11 payload bytes, expected 12"},
        {"ext position 13 bytes", cat(bytes({0x60}), f32_1, f32_2, f32_0_5, bytes({0})),
         "expected 12"},
        {"ext pose 28 bytes", cat(bytes({0x61, 0x08}), Bytes(27, 0)), "expected 29"},
        {"packed positions 8 bytes", cat(bytes({0x62}), Bytes(8, 0)), "expected 7, 14, 21 or 28"},
        {"packed positions empty", bytes({0x62}), "expected 7, 14, 21 or 28"},
        {"packed poses 11 bytes", cat(bytes({0x61, 0x09}), Bytes(10, 0)), "expected 12 or 23"},
        {"packed poses type only", bytes({0x61, 0x09}), "expected 12 or 23"},
        {"generic empty", bytes({0x61}), "empty"},
        {"deprecated e-stop is not a localization message", bytes({0x61, 0x03}), "emergency_stop"},
        {"unknown type", bytes({0x61, 0x42}), "type 0x42"},
        {"channel 3", bytes({0x63, 0x00}), "unknown channel 3"},
        {"wrong port", cat(bytes({0x70}), f32_1, f32_2, f32_0_5), "expected port 6"},
    };
    for (const auto& row : rows) {
      SUBCASE(row.legend) {
        auto d = decode_localization(packet(row.wire));
        REQUIRE_FALSE(d.has_value());
        INFO(d.error());
        CHECK(d.error().find(row.message_part) != std::string::npos);
      }
    }
  }
}

TEST_CASE("LocalizationType to_string") {
  CHECK(to_string(LocalizationType::ext_pose) == "ext_pose");
  CHECK(to_string(LocalizationType::ext_pose_packed) == "ext_pose_packed");
  CHECK(to_string(LocalizationType::emergency_stop) == "emergency_stop");
  CHECK(to_string(static_cast<LocalizationType>(5)) == "unknown");
}
