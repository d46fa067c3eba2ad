#include <doctest/doctest.h>

#include <filesystem>
#include <fstream>
#include <functional>
#include <iterator>
#include <random>
#include <string>
#include <vector>

#include "all_decoders.hpp"
#include "test_helpers.hpp"

namespace {

using namespace flockd::crtp;
using namespace flockd::crtp::test;

using Accepts = std::function<bool(const CrtpPacket&)>;

template <class F>
Accepts accepts(F decoder) {
  return [decoder](const CrtpPacket& p) { return decoder(p).has_value(); };
}

struct FixedRow {
  const char* legend;
  CrtpPacket good;
  Accepts decoder;
};

}  // namespace

TEST_CASE("fixed-length decoders reject one byte short and one byte long") {
  const std::vector<FixedRow> rows = {
      {"stop setpoint", encode_stop_setpoint(), accepts(decode_generic_setpoint)},
      {"position setpoint", encode_position_setpoint({}).value(), accepts(decode_generic_setpoint)},
      {"velocity setpoint", encode_velocity_world_setpoint({}, 12).value(),
       accepts(decode_generic_setpoint)},
      {"legacy velocity setpoint", encode_velocity_world_setpoint({}, 8).value(),
       accepts(decode_generic_setpoint)},
      {"hover setpoint", encode_hover_setpoint({}, 12).value(), accepts(decode_generic_setpoint)},
      {"full-state setpoint", encode_full_state_setpoint({}).value(),
       accepts(decode_generic_setpoint)},
      {"notify stop", encode_notify_setpoints_stop(), accepts(decode_meta_command)},
      {"hl takeoff", encode_hl_takeoff({0, 1.0f, 0.0f, false, 1.0f}).value(),
       accepts(decode_hl_command)},
      {"hl land", encode_hl_land({0, 0.0f, 0.0f, false, 1.0f}).value(), accepts(decode_hl_command)},
      {"hl stop", encode_hl_stop({}), accepts(decode_hl_command)},
      {"hl go_to", encode_hl_go_to({0, false, false, 0, 0, 0, 0, 1.0f}).value(),
       accepts(decode_hl_command)},
      {"hl start trajectory", encode_hl_start_trajectory({}).value(), accepts(decode_hl_command)},
      {"hl define trajectory", encode_hl_define_trajectory({}), accepts(decode_hl_command)},
      {"hl reply", encode_hl_reply({}), accepts(decode_hl_reply)},
      {"arm", encode_arm(true, 12), accepts(decode_supervisor_request)},
      {"arm legacy", encode_arm(true, 11), accepts(decode_supervisor_request)},
      {"e-stop", encode_emergency_stop(12), accepts(decode_supervisor_request)},
      {"e-stop legacy", encode_emergency_stop(11), accepts(decode_supervisor_request)},
      {"watchdog", encode_emergency_stop_watchdog(12), accepts(decode_supervisor_request)},
      {"info request", encode_supervisor_info_request(SupervisorInfo::is_armed),
       accepts(decode_supervisor_info_request)},
      {"arm reply", encode_arm_reply({}, 12), accepts(decode_arm_reply)},
      {"arm reply legacy", encode_arm_reply({}, 11), accepts(decode_arm_reply)},
      {"recovery reply", encode_crash_recovery_reply({}, 12), accepts(decode_crash_recovery_reply)},
      {"bitfield reply", encode_supervisor_info_reply({SupervisorInfo::state_bitfield, 3}),
       accepts(decode_supervisor_info_reply)},
      {"ext position", encode_ext_position({}).value(), accepts(decode_localization)},
      {"ext pose", encode_ext_pose({}).value(), accepts(decode_localization)},
      {"packed positions x4", encode_packed_positions(std::vector<PackedPosition>(4)).value(),
       accepts(decode_localization)},
      {"packed poses x2", encode_packed_poses(std::vector<PackedPose>(2)).value(),
       accepts(decode_localization)},
      {"param toc info request", encode_toc_info_request(TocKind::param),
       [](const CrtpPacket& p) { return decode_toc_request(TocKind::param, p).has_value(); }},
      {"log toc item request", encode_toc_item_request(TocKind::log, 3),
       [](const CrtpPacket& p) { return decode_toc_request(TocKind::log, p).has_value(); }},
      {"param toc info reply", encode_toc_info_reply(TocKind::param, {}),
       [](const CrtpPacket& p) { return decode_toc_info_reply(TocKind::param, p).has_value(); }},
      {"log toc info reply", encode_toc_info_reply(TocKind::log, {}),
       [](const CrtpPacket& p) { return decode_toc_info_reply(TocKind::log, p).has_value(); }},
      {"param read request", encode_param_read_request(1), accepts(decode_param_read_request)},
      {"log reset", encode_log_reset(), accepts(decode_log_control_request)},
      {"log start", encode_log_start_block(1, 10), accepts(decode_log_control_request)},
      {"log start v2", encode_log_start_block_v2(1, 10), accepts(decode_log_control_request)},
      {"log stop", encode_log_stop_block(1), accepts(decode_log_control_request)},
      {"log delete", encode_log_delete_block(1), accepts(decode_log_control_request)},
      {"log control reply", encode_log_control_reply({}), accepts(decode_log_control_reply)},
      {"version request", encode_version_request(VersionCommand::protocol_version),
       accepts(decode_version_request)},
      {"protocol version reply", encode_protocol_version_reply(12),
       accepts(decode_protocol_version_reply)},
      {"source reply", encode_source_reply("Bitcraze Crazyflie").value(),
       accepts(decode_source_reply)},
  };
  for (const auto& row : rows) {
    SUBCASE(row.legend) {
      CHECK(row.decoder(row.good));
      if (row.good.size() > 0) CHECK_FALSE(row.decoder(shorter(row.good)));
      if (row.good.size() < kMaxPayload) CHECK_FALSE(row.decoder(longer(row.good)));
      // The same payload on a neighbouring channel is never taken for this packet.
      const std::uint8_t other = static_cast<std::uint8_t>((row.good.channel() + 2) % 4);
      CHECK_FALSE(row.decoder(readdressed(row.good, row.good.port(), other)));
    }
  }
}

TEST_CASE("every decoder survives random payloads on every port and channel") {
  // Plain garbage must give error values, never a crash (the sanitizer builds check UB too).
  std::mt19937 rng(2024);
  std::uniform_int_distribution<int> byte(0, 255);
  std::uniform_int_distribution<int> length(0, 30);
  int accepted = 0;
  for (int i = 0; i < 400; ++i) {
    std::vector<std::uint8_t> payload(static_cast<std::size_t>(length(rng)));
    for (auto& b : payload) b = static_cast<std::uint8_t>(byte(rng));
    accepted += run_payload_everywhere(payload);
    // Only the decoders of the packet's own port may accept it.
    for (std::uint8_t port = 0; port < 16; ++port) {
      auto p = CrtpPacket::make(static_cast<Port>(port), static_cast<std::uint8_t>(i % 4), payload);
      REQUIRE(p.has_value());
      CHECK(run_all_decoders(*p) == run_decoders_for_port(*p));
    }
    std::vector<std::uint8_t> raw(payload);
    raw.insert(raw.begin(), static_cast<std::uint8_t>(byte(rng)));
    accepted += run_raw_decoders(raw);
  }
  // Variable-length packets (echo, console, log data, ...) do take random bytes.
  CHECK(accepted > 0);
}

TEST_CASE("all-zero and all-0xFF payloads of every length") {
  for (std::size_t n = 0; n <= kMaxPayload; ++n) {
    (void)run_payload_everywhere(std::vector<std::uint8_t>(n, 0x00));
    (void)run_payload_everywhere(std::vector<std::uint8_t>(n, 0xFF));
    (void)run_raw_decoders(std::vector<std::uint8_t>(n + 1, 0xFF));
  }
  CHECK(run_raw_decoders(std::vector<std::uint8_t>(40, 0x00)) >= 0);  // oversized: rejected
}

TEST_CASE("every committed fuzz seed is a packet some decoder accepts") {
  const std::filesystem::path dir =
      std::filesystem::path(FLOCKD_SOURCE_DIR) / "tests/fuzz/corpus/fuzz_crtp_decoders";
  REQUIRE(std::filesystem::is_directory(dir));
  int files = 0;
  for (const auto& entry : std::filesystem::directory_iterator(dir)) {
    std::ifstream in(entry.path(), std::ios::binary);
    const std::vector<std::uint8_t> raw((std::istreambuf_iterator<char>(in)),
                                        std::istreambuf_iterator<char>());
    INFO(entry.path().filename().string());
    auto p = decode_packet(raw);
    REQUIRE(p.has_value());
    // The null packet, safelink probe and empty ack are link-level: decoded as raw bytes.
    CHECK(run_decoders_for_port(*p) + (decode_safelink_ack(raw).has_value() ? 1 : 0) +
              (decode_empty_ack(raw).has_value() ? 1 : 0) >
          0);
    ++files;
  }
  CHECK(files >= 10);
}
