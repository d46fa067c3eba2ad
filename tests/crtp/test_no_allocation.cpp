// The per-tick codec paths allocate nothing: encoding every setpoint, localization and
// high-level packet a control tick sends, its wire form, and decoding log data. Counted by
// tests/support/alloc_counter (replaces operator new).
#include <doctest/doctest.h>

#include <array>
#include <vector>

#include "crtp/high_level_codec.hpp"
#include "crtp/localization_codec.hpp"
#include "crtp/param_log_codec.hpp"
#include "crtp/setpoint_codec.hpp"
#include "crtp/supervisor_codec.hpp"
#include "tests/support/alloc_counter.hpp"

using namespace flockd::crtp;

TEST_SUITE("no_allocation") {
  TEST_CASE("a tick's CRTP encoding and log decoding allocate nothing") {
    FullStateSetpoint fs;
    fs.position = {1.0f, 2.0f, 0.5f};
    fs.attitude = {0.0f, 0.0f, 0.38268343f, 0.92387953f};
    const std::array<PackedPosition, 4> positions = {};
    const std::array<PackedPose, 2> poses = {};
    const CrtpPacket log_packet = encode_log_data({1, 1234, {}}).value();

    const long before = flockd::testing::heap_allocations();
    std::size_t bytes = 0;
    for (int k = 0; k < 200; ++k) {
      bytes += encode_full_state_setpoint(fs).value().to_wire().size();
      bytes += encode_position_setpoint({{1.0f, 2.0f, 0.5f}, 45.0f}).value().size();
      bytes += encode_velocity_world_setpoint({{0.1f, 0.2f, 0.0f}, 0.0f}, 12).value().size();
      bytes += encode_hover_setpoint({0.1f, 0.0f, 0.0f, 0.5f}, 12).value().size();
      bytes += encode_stop_setpoint().size();
      bytes += encode_notify_setpoints_stop().size();
      bytes += encode_packed_positions(positions).value().size();
      bytes += encode_packed_poses(poses).value().size();
      bytes += encode_ext_pose({}).value().size();
      bytes += encode_hl_go_to({0, false, false, 1.0f, 0.0f, 1.0f, 0.0f, 2.0f}).value().size();
      bytes += encode_emergency_stop_watchdog(12).size();
      bytes += decode_log_data(log_packet).value().values.size();
      bytes += decode_generic_setpoint(encode_stop_setpoint()).has_value() ? 1 : 0;
    }
    CHECK(flockd::testing::heap_allocations() - before == 0);
    CHECK(bytes > 0);
    // The counter itself works: a vector's growth is counted.
    const long probe = flockd::testing::heap_allocations();
    std::vector<int> grow(16);
    CHECK(flockd::testing::heap_allocations() - probe >= 1);
  }
}
