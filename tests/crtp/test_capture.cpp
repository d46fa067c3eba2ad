// Packet capture: the JSON line format (exact text), parsing and its errors, the file
// writer, and the pretty-printer's decoded lines.

#include <doctest/doctest.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "crtp/capture.hpp"
#include "crtp/high_level_codec.hpp"
#include "crtp/localization_codec.hpp"
#include "crtp/param_log_codec.hpp"
#include "crtp/platform_codec.hpp"
#include "crtp/setpoint_codec.hpp"
#include "crtp/supervisor_codec.hpp"

namespace flockd::crtp {
namespace {

std::vector<std::uint8_t> wire(const CrtpPacket& p) {
  const auto w = p.to_wire();
  return {w.span().begin(), w.span().end()};
}

CaptureRecord unicast() {
  CaptureRecord r;
  r.t = 1.2345678;
  r.dt = 0.0007;
  r.radio = 1;
  r.link = "cf1";
  r.channel = 80;
  r.rate = DataRate::rate_2m;
  r.address = 0xE7E7E7E701;
  r.ack = true;
  PositionSetpoint sp;
  sp.position = {1.0f, 2.0f, 0.5f};
  sp.yaw_deg = 90.0f;
  r.tx = wire(encode_position_setpoint(sp).value());
  r.tx[0] |= 0x08;  // safelink up bit
  r.acked = true;
  r.retries = 2;
  r.rx = {0xF7};
  return r;
}

TEST_CASE("capture: one JSON object per line, exact field names and formats") {
  const std::string line = to_json_line(unicast());
  CHECK(line == R"({"t":1.234568,"dt":0.0007,"radio":1,"link":"cf1","channel":80,"rate":"2M",)"
                R"("address":"E7E7E7E701","ack":true,"tx":"78070000803F000000400000003F0000B442",)"
                R"("acked":true,"retries":2,"rx":"F7"})");

  CaptureRecord b;
  b.t = 2.0;
  b.link = "broadcast";
  b.channel = 90;
  b.rate = DataRate::rate_1m;
  b.address = kBroadcastAddress;
  b.ack = false;
  b.tx = wire(encode_notify_setpoints_stop());
  b.tx2 = b.tx;
  CHECK(
      to_json_line(b) ==
      R"({"t":2.0,"radio":0,"link":"broadcast","channel":90,"rate":"1M","address":"FFE7E7E7E7",)"
      R"("ack":false,"tx":"710000000000","tx2":"710000000000","acked":false,"retries":0,"rx":""})");

  CaptureRecord e = unicast();
  e.acked = false;
  e.rx.clear();
  e.error = "no_device";
  CHECK(to_json_line(e).find(R"("rx":"","error":"no_device"})") != std::string::npos);
}

TEST_CASE("capture: lines parse back to the same record") {
  CaptureRecord r = unicast();
  r.t = 1.234568;  // the line keeps microseconds
  CHECK(parse_capture_line(to_json_line(r)).value() == r);
  CaptureRecord b;
  b.t = 3.5;
  b.ack = false;
  b.address = kBroadcastAddress;
  b.tx = {0x71, 0, 0, 0, 0};
  b.tx2 = {0x71, 1, 0, 0, 0};
  b.error = "pipe";
  CHECK(parse_capture_line(to_json_line(b)).value() == b);
  // Lower-case hex is accepted too.
  auto lower = parse_capture_line(
      R"({"t":0,"radio":0,"channel":2,"rate":"250K","address":"e7e7e7e7e7","ack":true,)"
      R"("tx":"ff","acked":false,"retries":3,"rx":""})");
  REQUIRE(lower.has_value());
  CHECK(lower->rate == DataRate::rate_250k);
  CHECK(lower->address == 0xE7E7E7E7E7);
  CHECK(lower->tx == std::vector<std::uint8_t>{0xFF});
}

TEST_CASE("capture: parse errors name the field") {
  const std::string good = to_json_line(unicast());
  auto without = [&](const std::string& key) {
    auto j = good;
    const auto k = j.find("\"" + key + "\":");
    REQUIRE(k != std::string::npos);
    const auto end = j.find(",\"", k + 1);
    if (end == std::string::npos) {
      j.erase(k - 1, j.size() - 1 - (k - 1));  // the last field, with the comma before it
    } else {
      j.erase(k, end + 1 - k);
    }
    return parse_capture_line(j);
  };
  for (const char* key :
       {"t", "radio", "channel", "rate", "address", "ack", "tx", "acked", "retries", "rx"}) {
    CAPTURE(key);
    const auto r = without(key);
    REQUIRE(!r);
    CHECK(r.error() == std::string(key) + ": missing");
  }
  CHECK(parse_capture_line("nonsense").error() == "not JSON");
  CHECK(parse_capture_line("[1,2]").error() == "not a JSON object");
  auto replace = [&](const std::string& from, const std::string& to) {
    auto j = good;
    const auto k = j.find(from);
    REQUIRE(k != std::string::npos);
    j.replace(k, from.size(), to);
    return parse_capture_line(j);
  };
  CHECK(replace(R"("radio":1)", R"("radio":"1")").error() == "radio: wrong type");
  CHECK(replace(R"("rate":"2M")", R"("rate":"3M")").error() ==
        R"(rate: expected 250K, 1M or 2M, got "3M")");
  CHECK(replace(R"("address":"E7E7E7E701")", R"("address":"E7E7")").error() ==
        "address: expected 10 hex digits");
  CHECK(replace(R"("rx":"F7")", R"("rx":"F")").error() == "rx: odd number of hex digits");
  CHECK(replace(R"("rx":"F7")", R"("rx":"G7")").error() == "rx: not a hex digit");
  CHECK(replace(R"("channel":80)", R"("channel":126)").error() == "channel: out of range");
  CHECK(replace(R"("tx":"78070000803F000000400000003F0000B442")", R"("tx":"")").error() ==
        "tx: empty");
}

TEST_CASE("capture: decoded packets in words") {
  CHECK(describe_radio_packet(std::vector<std::uint8_t>{0xFF, 0x05, 0x01}, true) == "safelink on");
  CHECK(describe_radio_packet(std::vector<std::uint8_t>{0xFF}, true) == "null");
  CHECK(describe_radio_packet(std::vector<std::uint8_t>{0xF7}, false) == "empty ack");
  CHECK(describe_radio_packet(unicast().tx, true) ==
        "7:0 setpoint position (1.000, 2.000, 0.500) yaw 90.0 deg");

  FullStateSetpoint fs;
  fs.position = {1.0f, 0.0f, 0.5f};
  fs.velocity = {0.25f, 0.0f, 0.0f};
  CHECK(describe_radio_packet(wire(encode_full_state_setpoint(fs).value()), true) ==
        "7:0 setpoint full-state pos (1.000, 0.000, 0.500) vel (0.250, 0.000, 0.000) acc "
        "(0.000, 0.000, 0.000) q(0.000, 0.000, 0.000, 1.000) rates (0.000, 0.000, 0.000)");
  HlTakeoff to;
  to.height_m = 1.0f;
  to.duration_s = 2.0f;
  CHECK(describe_radio_packet(wire(encode_hl_takeoff(to).value()), true) ==
        "8:0 hl takeoff to 1.000 m in 2.00 s group 0");
  CHECK(describe_radio_packet(wire(encode_hl_reply({7, 0, 0, 0})), false) ==
        "8:0 hl reply command 7 result 0");
  CHECK(describe_radio_packet(wire(encode_emergency_stop(12)), true) ==
        "9:1 supervisor emergency_stop");
  CHECK(describe_radio_packet(wire(encode_emergency_stop(11)), true) ==
        "6:1 supervisor emergency_stop (legacy form)");
  CHECK(describe_radio_packet(wire(encode_arm_reply({true, true}, 12)), false) ==
        "9:1 supervisor arm ok, armed");
  const std::array<PackedPosition, 2> items{PackedPosition{1, {0.5f, 0.0f, 1.0f}},
                                            PackedPosition{2, {-0.5f, 0.0f, 1.0f}}};
  CHECK(describe_radio_packet(wire(encode_packed_positions(items).value()), true) ==
        "6:2 packed positions [1 (0.500, 0.000, 1.000)] [2 (-0.500, 0.000, 1.000)]");
  CHECK(describe_radio_packet(wire(encode_param_read_request(3)), true) == "2:1 param read 3");
  CHECK(describe_radio_packet(wire(encode_log_data({1, 1234, {}}).value()), false) ==
        "5:2 log data block 1 at 1234 ms []");
  CHECK(describe_radio_packet(wire(encode_log_start_block(1, 1)), true) ==
        "5:1 log start_block block 1 every 10 ms");
  CHECK(describe_radio_packet(wire(encode_version_request(VersionCommand::protocol_version)),
                              true) == "13:1 platform protocol_version?");
  CHECK(describe_radio_packet(wire(encode_protocol_version_reply(12)), false) ==
        "13:1 platform protocol version 12");
  CHECK(describe_radio_packet(wire(encode_console("hi\n").value()), false) ==
        "0:0 console \"hi\\n\"");
  // What does not decode says so, and shows the bytes.
  CHECK(describe_radio_packet(std::vector<std::uint8_t>{0x70, 0x07, 0x01}, true).substr(0, 36) ==
        "7:0 setpoint_generic [0701] (undecod");
}

TEST_CASE("capture: one human line per record; the pretty-printer reads a capture") {
  CHECK(describe_record(unicast()) ==
        "1.234568 r1 ch80 2M E7E7E7E701 cf1 -> [10] 7:0 setpoint position (1.000, 2.000, "
        "0.500) yaw 90.0 deg <- ack after 2 retries [01] empty ack");

  std::ostringstream text;
  CaptureWriter w(text, Nanos(0));
  CaptureRecord b;
  b.t = 2.0;
  b.radio = 0;
  b.link = "broadcast";
  b.address = kBroadcastAddress;
  b.ack = false;
  b.tx = wire(encode_notify_setpoints_stop());
  w.write(unicast());
  w.write(b);
  CHECK(w.lines() == 2);
  std::istringstream in(text.str() + "\n{\"t\":1}\n");
  std::ostringstream out;
  const PrettyPrintSummary s = pretty_print_capture(in, out);
  CHECK(s.lines == 2);
  CHECK(s.bad_lines == 1);
  CHECK(out.str() == describe_record(unicast()) + "\n" +
                         "2.000000 r0 ch80 2M FFE7E7E7E7 broadcast -> [00] 7:1 notify setpoints "
                         "stop (no ack requested)\n" +
                         "line 4: radio: missing\n");
}

TEST_CASE("capture: the file writer") {
  const auto path = std::filesystem::temp_directory_path() / "flockd_test_capture.jsonl";
  {
    auto w = CaptureWriter::open(path.string(), std::chrono::seconds(10));
    REQUIRE(w.has_value());
    CHECK((*w)->seconds(std::chrono::milliseconds(10500)) == doctest::Approx(0.5));
    (*w)->write(unicast());
    (*w)->flush();
    CHECK((*w)->write_errors() == 0);
  }
  std::ifstream in(path);
  std::string line;
  REQUIRE(std::getline(in, line));
  CHECK(line == to_json_line(unicast()));
  CHECK(!std::getline(in, line));
  std::filesystem::remove(path);
  CHECK(!CaptureWriter::open("/nonexistent-dir/x.jsonl", Nanos(0)));
}

TEST_CASE("capture: hex and addresses") {
  CHECK(to_hex(std::vector<std::uint8_t>{0x00, 0xAB, 0x7F}) == "00AB7F");
  CHECK(from_hex("00ab7F").value() == std::vector<std::uint8_t>{0x00, 0xAB, 0x7F});
  CHECK(address_hex(0xE7E7E7E701) == "E7E7E7E701");
  CHECK(address_hex(0x1) == "0000000001");
}

}  // namespace
}  // namespace flockd::crtp
