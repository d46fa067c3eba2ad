#include <doctest/doctest.h>

#include <string>
#include <vector>

#include "crtp/supervisor_codec.hpp"
#include "test_helpers.hpp"

namespace {

using namespace flockd::crtp;
using namespace flockd::crtp::test;

}  // namespace

TEST_CASE("supervisor commands are chosen by protocol version") {
  struct Row {
    const char* legend;
    CrtpPacket packet;
    Bytes wire;
  };
  const std::vector<Row> rows = {
      {"arm, protocol 12: 9:1 [0x01, 1]", encode_arm(true, 12), bytes({0x91, 0x01, 0x01})},
      {"disarm, protocol 13", encode_arm(false, 13), bytes({0x91, 0x01, 0x00})},
      {"arm, protocol 11: platform 13:0 [0x01, 1]", encode_arm(true, 11),
       bytes({0xD0, 0x01, 0x01})},
      {"crash recovery, protocol 12", encode_crash_recovery(12), bytes({0x91, 0x02})},
      {"crash recovery, protocol 8: 13:0 [0x02]", encode_crash_recovery(8), bytes({0xD0, 0x02})},
      {"emergency stop, protocol 12: 9:1 [0x03]", encode_emergency_stop(12), bytes({0x91, 0x03})},
      {"emergency stop, protocol 11: localization 6:1 [0x03]", encode_emergency_stop(11),
       bytes({0x61, 0x03})},
      {"e-stop watchdog, protocol 12: 9:1 [0x04]", encode_emergency_stop_watchdog(12),
       bytes({0x91, 0x04})},
      {"e-stop watchdog, protocol 4: 6:1 [0x04]", encode_emergency_stop_watchdog(4),
       bytes({0x61, 0x04})},
      {"unknown protocol (-1) uses the old forms", encode_emergency_stop(-1), bytes({0x61, 0x03})},
      {"state bitfield query 9:0 [0x0C]",
       encode_supervisor_info_request(SupervisorInfo::state_bitfield), bytes({0x90, 0x0C})},
      {"is_flying query", encode_supervisor_info_request(SupervisorInfo::is_flying),
       bytes({0x90, 0x05})},
      {"arm reply, protocol 12", encode_arm_reply({true, true}, 12),
       bytes({0x91, 0x81, 0x01, 0x01})},
      {"arm reply, legacy", encode_arm_reply({true, false}, 10), bytes({0xD0, 0x01, 0x01, 0x00})},
      {"recovery reply, protocol 12", encode_crash_recovery_reply({false, false}, 12),
       bytes({0x91, 0x82, 0x00, 0x00})},
      {"bitfield reply", encode_supervisor_info_reply({SupervisorInfo::state_bitfield, 0x0105}),
       bytes({0x90, 0x8C, 0x05, 0x01})},
      {"flag reply", encode_supervisor_info_reply({SupervisorInfo::is_armed, 1}),
       bytes({0x90, 0x82, 0x01})},
  };
  for (const auto& row : rows) {
    SUBCASE(row.legend) {
      CHECK(hex(wire_of(row.packet)) == hex(row.wire));
    }
  }
}

TEST_CASE("supervisor request decoder accepts every form") {
  struct Row {
    const char* legend;
    Bytes wire;
    SupervisorRequest expected;
  };
  const std::vector<Row> rows = {
      {"arm 9:1", bytes({0x91, 0x01, 0x01}), {SupervisorCommand::arm, true, false}},
      {"disarm 9:1", bytes({0x91, 0x01, 0x00}), {SupervisorCommand::arm, false, false}},
      {"arm legacy 13:0", bytes({0xD0, 0x01, 0x01}), {SupervisorCommand::arm, true, true}},
      {"recovery 9:1", bytes({0x91, 0x02}), {SupervisorCommand::crash_recovery, false, false}},
      {"recovery legacy", bytes({0xD0, 0x02}), {SupervisorCommand::crash_recovery, false, true}},
      {"e-stop 9:1", bytes({0x91, 0x03}), {SupervisorCommand::emergency_stop, false, false}},
      {"e-stop legacy 6:1", bytes({0x61, 0x03}), {SupervisorCommand::emergency_stop, false, true}},
      {"watchdog 9:1",
       bytes({0x91, 0x04}),
       {SupervisorCommand::emergency_stop_watchdog, false, false}},
      {"watchdog legacy",
       bytes({0x61, 0x04}),
       {SupervisorCommand::emergency_stop_watchdog, false, true}},
  };
  for (const auto& row : rows) {
    SUBCASE(row.legend) {
      auto d = decode_supervisor_request(packet(row.wire));
      REQUIRE_MESSAGE(d.has_value(), d.error());
      CHECK(*d == row.expected);
    }
  }
}

TEST_CASE("supervisor decoders reject malformed packets") {
  struct Row {
    const char* legend;
    Bytes wire;
    const char* message_part;
  };
  const std::vector<Row> rows = {
      {"arm without the flag", bytes({0x91, 0x01}), "1 payload bytes, expected 2"},
      {"arm with an extra byte", bytes({0x91, 0x01, 0x01, 0x00}), "expected 2"},
      {"e-stop with an extra byte", bytes({0x91, 0x03, 0x00}), "expected 1"},
      {"empty", bytes({0x91}), "empty"},
      {"unknown command", bytes({0x91, 0x09}), "command 0x09 not valid"},
      {"e-stop on the platform port", bytes({0xD0, 0x03}), "not valid on port 13"},
      {"arm on the localization port", bytes({0x61, 0x01, 0x01}), "not valid on port 6"},
      {"info channel", bytes({0x90, 0x01}), "expected port 9 channel 1"},
  };
  for (const auto& row : rows) {
    SUBCASE(row.legend) {
      auto d = decode_supervisor_request(packet(row.wire));
      REQUIRE_FALSE(d.has_value());
      INFO(d.error());
      CHECK(d.error().find(row.message_part) != std::string::npos);
    }
  }
}

TEST_CASE("supervisor replies") {
  SUBCASE("arm reply both forms") {
    CHECK(decode_arm_reply(packet(bytes({0x91, 0x81, 0x01, 0x01}))).value() ==
          ArmReply{true, true});
    CHECK(decode_arm_reply(packet(bytes({0xD0, 0x01, 0x00, 0x00}))).value() ==
          ArmReply{false, false});
    CHECK_FALSE(decode_arm_reply(packet(bytes({0x91, 0x01, 0x01, 0x01}))).has_value());  // no bit
    CHECK_FALSE(decode_arm_reply(packet(bytes({0x91, 0x81, 0x01}))).has_value());
    CHECK_FALSE(decode_arm_reply(packet(bytes({0x91, 0x81, 0x01, 0x01, 0x00}))).has_value());
    CHECK_FALSE(decode_arm_reply(packet(bytes({0x90, 0x81, 0x01, 0x01}))).has_value());
    CHECK_FALSE(decode_arm_reply(packet(bytes({0x91, 0x82, 0x01, 0x01}))).has_value());
  }
  SUBCASE("recovery reply") {
    CHECK(decode_crash_recovery_reply(packet(bytes({0x91, 0x82, 0x01, 0x01}))).value() ==
          CrashRecoveryReply{true, true});
    CHECK(decode_crash_recovery_reply(packet(bytes({0xD0, 0x02, 0x01, 0x00}))).value() ==
          CrashRecoveryReply{true, false});
  }
  SUBCASE("info replies") {
    auto bits = decode_supervisor_info_reply(packet(bytes({0x90, 0x8C, 0x12, 0x00})));
    REQUIRE(bits.has_value());
    CHECK(bits->query == SupervisorInfo::state_bitfield);
    CHECK(bits->value == 0x0012);
    CHECK(supervisor_state_bit(bits->value, SupervisorInfo::is_armed));   // bit 1
    CHECK(supervisor_state_bit(bits->value, SupervisorInfo::is_flying));  // bit 4
    CHECK_FALSE(supervisor_state_bit(bits->value, SupervisorInfo::can_be_armed));
    CHECK_FALSE(supervisor_state_bit(0xFFFF, SupervisorInfo::state_bitfield));
    auto flag = decode_supervisor_info_reply(packet(bytes({0x90, 0x86, 0x01})));
    REQUIRE(flag.has_value());
    CHECK(*flag == SupervisorInfoReply{SupervisorInfo::is_tumbled, 1});
    CHECK_FALSE(decode_supervisor_info_reply(packet(bytes({0x90, 0x8C, 0x12}))).has_value());
    CHECK_FALSE(decode_supervisor_info_reply(packet(bytes({0x90, 0x86, 0x02}))).has_value());
    CHECK_FALSE(decode_supervisor_info_reply(packet(bytes({0x90, 0x06, 0x01}))).has_value());
    CHECK_FALSE(decode_supervisor_info_reply(packet(bytes({0x90, 0x8D, 0x01}))).has_value());
    CHECK_FALSE(decode_supervisor_info_reply(packet(bytes({0x90}))).has_value());
  }
  SUBCASE("info requests") {
    CHECK(decode_supervisor_info_request(packet(bytes({0x90, 0x0C}))).value() ==
          SupervisorInfo::state_bitfield);
    CHECK_FALSE(decode_supervisor_info_request(packet(bytes({0x90, 0x00}))).has_value());
    CHECK_FALSE(decode_supervisor_info_request(packet(bytes({0x90, 0x01, 0x00}))).has_value());
  }
}

TEST_CASE("supervisor enums to_string") {
  CHECK(to_string(SupervisorCommand::arm) == "arm");
  CHECK(to_string(SupervisorCommand::crash_recovery) == "crash_recovery");
  CHECK(to_string(SupervisorCommand::emergency_stop) == "emergency_stop");
  CHECK(to_string(SupervisorCommand::emergency_stop_watchdog) == "emergency_stop_watchdog");
  CHECK(to_string(SupervisorInfo::can_be_armed) == "can_be_armed");
  CHECK(to_string(SupervisorInfo::hl_control_disabled) == "hl_control_disabled");
  CHECK(to_string(SupervisorInfo::state_bitfield) == "state_bitfield");
}
