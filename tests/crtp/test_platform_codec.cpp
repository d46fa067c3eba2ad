#include <doctest/doctest.h>

#include <string>
#include <vector>

#include "crtp/platform_codec.hpp"
#include "test_helpers.hpp"

namespace {

using namespace flockd::crtp;
using namespace flockd::crtp::test;

Bytes span_bytes(const WireBytes& w) {
  return Bytes(w.span().begin(), w.span().end());
}

}  // namespace

TEST_CASE("platform, link and console encoders: exact bytes") {
  struct Row {
    const char* legend;
    flockd::Result<CrtpPacket> packet;
    Bytes wire;
  };
  const std::vector<Row> rows = {
      {"protocol version request 13:1 [0x00]",
       encode_version_request(VersionCommand::protocol_version), bytes({0xD1, 0x00})},
      {"firmware version request", encode_version_request(VersionCommand::firmware_version),
       bytes({0xD1, 0x01})},
      {"device type request", encode_version_request(VersionCommand::device_type),
       bytes({0xD1, 0x02})},
      {"protocol version reply 12 as int32", encode_protocol_version_reply(12),
       bytes({0xD1, 0x00, 0x0C, 0x00, 0x00, 0x00})},
      {"firmware version reply",
       encode_version_text_reply({VersionCommand::firmware_version, "2025.12"}),
       cat(bytes({0xD1, 0x01}), text("2025.12"))},
      {"echo 15:0", encode_echo(bytes({1, 2, 3})), bytes({0xF0, 0x01, 0x02, 0x03})},
      {"source request 15:1 [0x00]", encode_source_request(), bytes({0xF1, 0x00})},
      {"source reply, NUL-padded to 30", encode_source_reply("Bitcraze Crazyflie"),
       cat(bytes({0xF1}), text("Bitcraze Crazyflie"), Bytes(12, 0))},
      {"console 0:0", encode_console("hello\n"), cat(bytes({0x00}), text("hello\n"))},
  };
  for (const auto& row : rows) {
    SUBCASE(row.legend) {
      REQUIRE_MESSAGE(row.packet.has_value(), row.packet.error());
      CHECK(hex(wire_of(*row.packet)) == hex(row.wire));
    }
  }
  SUBCASE("text limits") {
    CHECK(
        encode_version_text_reply({VersionCommand::device_type, std::string(29, 'x')}).has_value());
    CHECK_FALSE(
        encode_version_text_reply({VersionCommand::device_type, std::string(30, 'x')}).has_value());
    CHECK_FALSE(encode_version_text_reply({VersionCommand::protocol_version, "12"}).has_value());
    CHECK_FALSE(encode_echo(Bytes(31, 0)).has_value());
    CHECK_FALSE(encode_console(std::string(31, 'x')).has_value());
    CHECK_FALSE(encode_source_reply(std::string(31, 'x')).has_value());
    CHECK_FALSE(encode_source_reply(std::string("a\0b", 3)).has_value());
  }
}

TEST_CASE("null packet and safelink probe bytes") {
  CHECK(span_bytes(null_packet_wire()) == bytes({0xFF}));
  CHECK(span_bytes(safelink_probe_wire(true)) == bytes({0xFF, 0x05, 0x01}));
  CHECK(span_bytes(safelink_probe_wire(false)) == bytes({0xFF, 0x05, 0x00}));
  // The null packet seen as CRTP: port 15, channel 3, both link bits set.
  CHECK(decode_header(0xFF) == CrtpHeader{15, 3, 3});

  struct Row {
    const char* legend;
    Bytes ack;
    bool ok;
    bool enabled;
  };
  const std::vector<Row> rows = {
      {"echo of enable", bytes({0xFF, 0x05, 0x01}), true, true},
      {"echo of disable", bytes({0xFF, 0x05, 0x00}), true, false},
      {"link bits differ", bytes({0xF3, 0x05, 0x01}), true, true},
      {"plain empty ack", bytes({0xF3}), false, false},
      {"RSSI empty ack", bytes({0xF3, 0x01, 0x28}), false, false},
      {"bad state byte", bytes({0xFF, 0x05, 0x02}), false, false},
      {"not a null header", bytes({0xF0, 0x05, 0x01}), false, false},
      {"too long", bytes({0xFF, 0x05, 0x01, 0x00}), false, false},
      {"nothing", Bytes{}, false, false},
  };
  for (const auto& row : rows) {
    SUBCASE(row.legend) {
      auto d = decode_safelink_ack(row.ack);
      CHECK(d.has_value() == row.ok);
      if (row.ok && d.has_value()) CHECK(*d == row.enabled);
    }
  }
}

TEST_CASE("empty ack decoding") {
  CHECK(decode_empty_ack(bytes({0xF3})).value() == EmptyAck{0, std::nullopt});
  CHECK(decode_empty_ack(bytes({0xF7, 0x01, 0x28})).value() == EmptyAck{1, 40});
  CHECK(decode_empty_ack(bytes({0xFF, 0x02})).value() == EmptyAck{3, std::nullopt});
  CHECK_FALSE(decode_empty_ack(bytes({0x70, 0x00})).has_value());
  CHECK_FALSE(decode_empty_ack(Bytes{}).has_value());
  CHECK_FALSE(decode_empty_ack(Bytes(32, 0xF3)).has_value());
}

TEST_CASE("platform decoders") {
  SUBCASE("version requests") {
    CHECK(decode_version_request(packet(bytes({0xD1, 0x02}))).value() ==
          VersionCommand::device_type);
    CHECK_FALSE(decode_version_request(packet(bytes({0xD1, 0x03}))).has_value());
    CHECK_FALSE(decode_version_request(packet(bytes({0xD1, 0x00, 0x00}))).has_value());
    CHECK_FALSE(decode_version_request(packet(bytes({0xD0, 0x00}))).has_value());
  }
  SUBCASE("protocol version reply") {
    CHECK(decode_protocol_version_reply(packet(bytes({0xD1, 0x00, 0x0C, 0x00, 0x00, 0x00})))
              .value() == 12);
    CHECK(decode_protocol_version_reply(packet(bytes({0xD1, 0x00, 0xFF, 0xFF, 0xFF, 0xFF})))
              .value() == -1);
    CHECK_FALSE(decode_protocol_version_reply(packet(bytes({0xD1, 0x00, 0x0C}))).has_value());
    CHECK_FALSE(
        decode_protocol_version_reply(packet(bytes({0xD1, 0x00, 0x0C, 0, 0, 0, 0}))).has_value());
    CHECK_FALSE(
        decode_protocol_version_reply(packet(bytes({0xD1, 0x01, 0x0C, 0, 0, 0}))).has_value());
    CHECK_FALSE(decode_protocol_version_reply(packet(bytes({0xD1}))).has_value());
  }
  SUBCASE("version text replies") {
    auto fw = decode_version_text_reply(packet(cat(bytes({0xD1, 0x01}), text("2025.12 +42"))));
    REQUIRE(fw.has_value());
    CHECK(*fw == VersionTextReply{VersionCommand::firmware_version, "2025.12 +42"});
    auto dev = decode_version_text_reply(packet(cat(bytes({0xD1, 0x02}), text("CF2.1", true))));
    REQUIRE(dev.has_value());
    CHECK(dev->text == "CF2.1");
    CHECK_FALSE(decode_version_text_reply(packet(bytes({0xD1, 0x00, 0x0C}))).has_value());
    CHECK_FALSE(decode_version_text_reply(packet(bytes({0xD1}))).has_value());
  }
  SUBCASE("echo") {
    auto e = decode_echo(packet(bytes({0xF0, 0x01, 0x02})));
    REQUIRE(e.has_value());
    CHECK(e->size() == 2);
    CHECK(decode_echo(packet(bytes({0xF0}))).has_value());
    CHECK_FALSE(decode_echo(packet(bytes({0xF1, 0x00}))).has_value());
  }
  SUBCASE("source reply") {
    auto s =
        decode_source_reply(packet(cat(bytes({0xF1}), text("Bitcraze Crazyflie"), Bytes(12, 0))));
    REQUIRE(s.has_value());
    CHECK(*s == "Bitcraze Crazyflie");
    CHECK(is_crazyflie_source(*s));
    CHECK_FALSE(is_crazyflie_source("Bitcraze"));
    CHECK_FALSE(
        decode_source_reply(packet(cat(bytes({0xF1}), text("Bitcraze Crazyflie")))).has_value());
  }
  SUBCASE("console") {
    CHECK(decode_console(packet(cat(bytes({0x00}), text("SYS: ok\n")))).value() == "SYS: ok\n");
    CHECK(decode_console(packet(bytes({0x00}))).value().empty());
    CHECK_FALSE(decode_console(packet(bytes({0x01, 0x41}))).has_value());
  }
}

TEST_CASE("VersionCommand to_string") {
  CHECK(to_string(VersionCommand::protocol_version) == "protocol_version");
  CHECK(to_string(VersionCommand::firmware_version) == "firmware_version");
  CHECK(to_string(VersionCommand::device_type) == "device_type");
}

// The tags of bitcraze/crazyflie-firmware (git tag) as versionTemplate.py reports them: the
// nearest tag, then " +N" for the commits past it.
TEST_CASE("firmware tags") {
  using flockd::crtp::FirmwareTag;
  using flockd::crtp::parse_firmware_tag;
  CHECK(parse_firmware_tag("2026.08") == FirmwareTag{2026, 8, 0, "", 0});
  CHECK(parse_firmware_tag("2013.4") == FirmwareTag{2013, 4, 0, "", 0});
  CHECK(parse_firmware_tag("2025.12.1") == FirmwareTag{2025, 12, 1, "", 0});
  CHECK(parse_firmware_tag("2025.12.1-rc1") == FirmwareTag{2025, 12, 1, "rc1", 0});
  CHECK(parse_firmware_tag("2013.11-beta1") == FirmwareTag{2013, 11, 0, "beta1", 0});
  CHECK(parse_firmware_tag("2026.04 +12") == FirmwareTag{2026, 4, 0, "", 12});
  CHECK(parse_firmware_tag("2026.08-rc2 +3") == FirmwareTag{2026, 8, 0, "rc2", 3});
  // Not a release's: a branch build, no git, a fork's names, damage.
  for (const char* bad :
       {"NA", "sitl-release", "Production-V2", "fridayhack-170505", "", "2026", "2026.", "2026.13",
        "2026.0", "2026.08-", "2026.08 +", "2026.08 +x", "2026.08x", "1999.01", "20261.01"}) {
    CHECK_MESSAGE(!parse_firmware_tag(bad), bad);
  }
}
