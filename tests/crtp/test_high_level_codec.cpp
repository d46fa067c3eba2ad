#include <doctest/doctest.h>

#include <cmath>
#include <string>
#include <vector>

#include "crtp/high_level_codec.hpp"
#include "test_helpers.hpp"

namespace {

using namespace flockd::crtp;
using namespace flockd::crtp::test;

}  // namespace

TEST_CASE("high-level commander encoders: exact bytes") {
  struct Row {
    const char* legend;
    flockd::Result<CrtpPacket> packet;
    Bytes wire;  // by hand from the data_* structs in crtp_commander_high_level.c
  };
  const std::vector<Row> rows = {
      // [7, mask, height f32, yaw f32, useCurrentYaw u8, duration f32]
      {"takeoff_2 to 1 m in 2 s, all groups",
       encode_hl_takeoff({kAllGroups, 1.0f, 0.0f, false, 2.0f}),
       cat(bytes({0x80, 0x07, 0x00}), f32_1, f32_0, bytes({0x00}), f32_2)},
      {"land_2 to 0 m, group 3, yaw 1.5 rad, use current yaw, 4 s",
       encode_hl_land({0x03, 0.0f, 1.5f, true, 4.0f}),
       cat(bytes({0x80, 0x08, 0x03}), f32_0, f32_1_5, bytes({0x01}), f32_4)},
      {"stop group 2", encode_hl_stop({0x02}), bytes({0x80, 0x03, 0x02})},
      // [12, mask, relative, linear, x, y, z, yaw, duration]
      {"go_to_2 relative (1, -1, 0.5) yaw 0.25 rad in 3 s",
       encode_hl_go_to({0x01, true, false, 1.0f, -1.0f, 0.5f, 0.25f, 3.0f}),
       cat(bytes({0x80, 0x0C, 0x01, 0x01, 0x00}), f32_1, f32_m1, f32_0_5, f32_0_25, f32_3)},
      {"go_to_2 linear", encode_hl_go_to({0x00, false, true, 0.0f, 0.0f, 1.0f, 0.0f, 1.0f}),
       cat(bytes({0x80, 0x0C, 0x00, 0x00, 0x01}), f32_0, f32_0, f32_1, f32_0, f32_1)},
      // [13, mask, relativePosition, relativeYaw, reversed, trajectoryId, timescale]
      {"start_trajectory_2 id 5 relative position, reversed",
       encode_hl_start_trajectory({0x00, true, false, true, 5, 1.0f}),
       cat(bytes({0x80, 0x0D, 0x00, 0x01, 0x00, 0x01, 0x05}), f32_1)},
      // The legacy form (data_start_trajectory): [5, group, relative, reversed, id, timescale]
      {"start_trajectory (legacy, command 5) id 3 group 2 relative",
       encode_hl_start_trajectory({0x02, true, false, false, 3, 1.0f, true}),
       cat(bytes({0x80, 0x05, 0x02, 0x01, 0x00, 0x03}), f32_1)},
      // [6, id, location 1 (mem), type, offset u32, n_pieces]
      {"define_trajectory id 2, compressed, offset 256, 10 pieces",
       encode_hl_define_trajectory({2, TrajectoryType::poly4d_compressed, 256, 10}),
       bytes({0x80, 0x06, 0x02, 0x01, 0x01, 0x00, 0x01, 0x00, 0x00, 0x0A})},
      {"reply: takeoff_2 refused with EBUSY (16)", encode_hl_reply({7, 0, 0, 16}),
       bytes({0x80, 0x07, 0x00, 0x00, 0x10})},
  };
  for (const auto& row : rows) {
    SUBCASE(row.legend) {
      REQUIRE_MESSAGE(row.packet.has_value(), row.packet.error());
      CHECK(hex(wire_of(*row.packet)) == hex(row.wire));
    }
  }
  SUBCASE("payload sizes") {
    CHECK(encode_hl_takeoff({0, 1.0f, 0.0f, false, 1.0f}).value().size() == 15);
    CHECK(encode_hl_land({0, 0.0f, 0.0f, false, 1.0f}).value().size() == 15);
    CHECK(encode_hl_stop({}).size() == 2);
    CHECK(encode_hl_go_to({0, false, false, 0, 0, 0, 0, 1.0f}).value().size() == 24);
    CHECK(encode_hl_start_trajectory({}).value().size() == 10);
    HlStartTrajectory legacy;
    legacy.legacy_form = true;
    CHECK(encode_hl_start_trajectory(legacy).value().size() == 9);
    CHECK(decode_hl_command(encode_hl_start_trajectory(legacy).value()).value() ==
          HlCommand(legacy));
    legacy.relative_yaw = true;  // not in the legacy form
    CHECK_FALSE(encode_hl_start_trajectory(legacy).has_value());
    CHECK(encode_hl_define_trajectory({}).size() == 9);
  }
}

TEST_CASE("high-level commander encoders reject bad values") {
  struct Row {
    const char* legend;
    flockd::Result<CrtpPacket> packet;
    const char* message_part;
  };
  const std::vector<Row> rows = {
      {"takeoff NaN height", encode_hl_takeoff({0, NAN, 0.0f, false, 1.0f}),
       "height is not finite"},
      {"takeoff zero duration", encode_hl_takeoff({0, 1.0f, 0.0f, false, 0.0f}),
       "duration must be > 0"},
      {"land negative duration", encode_hl_land({0, 0.0f, 0.0f, false, -1.0f}),
       "duration must be > 0"},
      {"go_to inf x", encode_hl_go_to({0, false, false, INFINITY, 0, 0, 0, 1.0f}),
       "x is not finite"},
      {"go_to zero duration", encode_hl_go_to({0, false, false, 0, 0, 0, 0, 0.0f}),
       "duration must be > 0"},
      {"start_trajectory timescale 0",
       encode_hl_start_trajectory({0, false, false, false, 1, 0.0f}), "timescale must be > 0"},
      {"start_trajectory NaN timescale",
       encode_hl_start_trajectory({0, false, false, false, 1, NAN}), "timescale is not finite"},
  };
  for (const auto& row : rows) {
    SUBCASE(row.legend) {
      REQUIRE_FALSE(row.packet.has_value());
      INFO(row.packet.error());
      CHECK(row.packet.error().find(row.message_part) != std::string::npos);
    }
  }
}

TEST_CASE("high-level commander decoders") {
  SUBCASE("every supported command round-trips") {
    const std::vector<HlCommand> cases = {
        HlTakeoff{0x01, 0.8f, -0.5f, false, 2.5f},
        HlLand{0x00, 0.05f, 0.0f, true, 3.0f},
        HlStop{0x04},
        HlGoTo{0x02, true, true, 1.5f, -2.0f, 0.7f, 3.1f, 4.0f},
        HlStartTrajectory{0x00, true, true, false, 7, 0.5f},
        HlDefineTrajectory{3, TrajectoryType::poly4d, 0x01020304, 31},
    };
    for (const auto& c : cases) {
      auto p = encode_hl_command(c);
      REQUIRE(p.has_value());
      auto d = decode_hl_command(*p);
      REQUIRE_MESSAGE(d.has_value(), d.error());
      CHECK(*d == c);
    }
  }
  SUBCASE("takeoff from hand-written bytes") {
    auto d = decode_hl_command(
        packet(cat(bytes({0x80, 0x07, 0x00}), f32_1, f32_0, bytes({0x00}), f32_2)));
    REQUIRE(d.has_value());
    CHECK(std::get<HlTakeoff>(*d) == HlTakeoff{0, 1.0f, 0.0f, false, 2.0f});
  }
  SUBCASE("reply") {
    auto d = decode_hl_reply(packet(bytes({0x80, 0x0C, 0x01, 0x00, 0x00})));
    REQUIRE(d.has_value());
    CHECK(*d == HlReply{12, 1, 0, 0});
  }
}

TEST_CASE("high-level commander decoders reject malformed packets") {
  struct Row {
    const char* legend;
    Bytes wire;
    const char* message_part;
  };
  const std::vector<Row> rows = {
      {"empty", bytes({0x80}), "empty"},
      {"takeoff_2 14 bytes", cat(bytes({0x80, 0x07, 0x00}), f32_1, f32_0, f32_2),
       "hl command takeoff_2: 14 payload bytes, expected 15"},
      {"stop 3 bytes", bytes({0x80, 0x03, 0x00, 0x00}), "expected 2"},
      {"go_to_2 23 bytes", cat(bytes({0x80, 0x0C, 0x00, 0x00}), Bytes(20, 0)), "expected 24"},
      {"start_trajectory_2 11 bytes", cat(bytes({0x80, 0x0D}), Bytes(10, 0)), "expected 10"},
      {"start_trajectory (legacy) 10 bytes", cat(bytes({0x80, 0x05}), Bytes(9, 0)), "expected 9"},
      {"define_trajectory bad location",
       bytes({0x80, 0x06, 0x02, 0x02, 0x00, 0x00, 0x00, 0x00, 0x00, 0x01}), "unknown location 2"},
      {"define_trajectory bad type",
       bytes({0x80, 0x06, 0x02, 0x01, 0x05, 0x00, 0x00, 0x00, 0x00, 0x01}),
       "unknown trajectory type 5"},
      {"deprecated go_to (4)", cat(bytes({0x80, 0x04}), Bytes(22, 0)), "go_to not supported"},
      {"unknown command 0x40", bytes({0x80, 0x40}), "unknown command 0x40"},
      {"wrong port", bytes({0x70, 0x03, 0x00}), "expected port 8 channel 0"},
  };
  for (const auto& row : rows) {
    SUBCASE(row.legend) {
      auto d = decode_hl_command(packet(row.wire));
      REQUIRE_FALSE(d.has_value());
      INFO(d.error());
      CHECK(d.error().find(row.message_part) != std::string::npos);
    }
  }
  SUBCASE("reply of 3 or 5 bytes") {
    CHECK_FALSE(decode_hl_reply(packet(bytes({0x80, 0x07, 0x00, 0x00}))).has_value());
    CHECK_FALSE(decode_hl_reply(packet(bytes({0x80, 0x07, 0x00, 0x00, 0x00, 0x00}))).has_value());
  }
}

TEST_CASE("high-level enums to_string") {
  CHECK(to_string(HlCommandId::takeoff_2) == "takeoff_2");
  CHECK(to_string(HlCommandId::go_to_2) == "go_to_2");
  CHECK(to_string(HlCommandId::start_trajectory_2) == "start_trajectory_2");
  CHECK(to_string(HlCommandId::define_trajectory) == "define_trajectory");
  CHECK(to_string(static_cast<HlCommandId>(200)) == "unknown");
  CHECK(to_string(TrajectoryType::poly4d) == "poly4d");
  CHECK(to_string(TrajectoryType::poly4d_compressed) == "poly4d_compressed");
}
