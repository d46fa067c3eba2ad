#include <doctest/doctest.h>

#include <cmath>
#include <sstream>
#include <string>

#include "daemon/air_budget.hpp"
#include "tests/config/config_test_support.hpp"

using namespace flockd;
using daemon::DongleKind;

namespace {

// n drones on radio 0 (channel 80, or alternately 80 and 90), streaming at rate_hz, with
// `extra` appended (positioning, health).
std::string swarm(int n, double rate_hz, bool two_channels, const std::string& extra) {
  std::ostringstream y;
  y << "radios:\n  - { id: 0, driver: mock }\n  - { id: 1, driver: mock }\ndrones:\n";
  for (int i = 0; i < n; ++i) {
    char addr[16];
    std::snprintf(addr, sizeof addr, "E7E7E7E7%02X", i + 1);
    y << "  - { name: cf" << i + 1 << ", uri: radio://0/" << (two_channels && i % 2 ? 90 : 80)
      << "/2M/" << addr << ", initial_position: [" << (i / 4) * 1.0 << ", " << (i % 4) * 1.0
      << ", 0] }\n";
  }
  y << "formation: { shape: grid, spacing: 1.0, d_max: 6.0, d_min: 0.5 }\n"
       "trajectory: { max_speed: 0.5, waypoints: [[0, 0, 1], [4, 0, 1]] }\n"
       "stream: { rate_hz: "
    << rate_hz << " }\n"
    << extra;
  return y.str();
}

constexpr const char* kMocap =
    "positioning:\n  source: external\n  mocap: { protocol: plain, listen: '127.0.0.1:5005' }\n";

bool close(double a, double b) {
  return std::abs(a - b) < 1e-9;
}

}  // namespace

TEST_SUITE("air budget") {
  TEST_CASE("twelve drones at 100 Hz with 100 Hz poses on one dongle, by hand") {
    const auto cfg = config::test::load_ok(swarm(12, 100.0, false, kMocap));
    const auto air = daemon::air_demand(cfg);
    REQUIRE(air.size() == 2);
    const auto& d = air[0];
    CHECK(d.drones == 12);
    CHECK(air[1].drones == 0);
    CHECK(close(d.setpoints_s, 1200.0));
    CHECK(close(d.echoes_s, 12.0));
    // Positions 4 a packet: 3 packets a frame, at simulation.mocap_rate_hz 100.
    CHECK(close(d.pose_packets_s, 300.0));
    CHECK_FALSE(d.pose_rate_assumed);
    // Crazyradio 2.0, inline: every transfer 0.7 ms. (1200 + 12 + 300) x 0.7 ms.
    CHECK(close(d.share(DongleKind::crazyradio2_inline), 1512 * 0.7e-3));
    // What the stream gets of the 1 - 0.21 s the poses leave: 0.79 / (12 x 0.7 ms) less
    // the echo, 93.05 a second (measured on the mock: 92.5, docs/mocap.md).
    CHECK(close(d.setpoints_per_drone(DongleKind::crazyradio2_inline, 100.0),
                0.79 / (12 * 0.7e-3) - 1.0));
    // Crazyradio PA: 1 ms more an exchange for the address between drones, a broadcast
    // 0.35 ms + three 1 ms control transfers. 1212 x 1.7 ms + 300 x 3.35 ms.
    CHECK(close(d.share(DongleKind::crazyradio_pa), 1212 * 1.7e-3 + 300 * 3.35e-3));
    const auto w = daemon::describe_air_shortage(cfg, d, DongleKind::crazyradio2_inline);
    REQUIRE(w.has_value());
    CAPTURE(*w);
    CHECK(w->find("1.06 s of air a second") != std::string::npos);
    CHECK(w->find("about 93 setpoints/s of 100") != std::string::npos);
    // Nine fit: 9 x 101 x 0.7 ms + 3 packets x 100 x 0.7 ms = 0.846 s (ten: 0.917 s).
    CHECK(w->find("fits with 9 drones on it") != std::string::npos);
    CHECK(w->find("stream.rate_hz 50") != std::string::npos);
  }

  TEST_CASE("unicast poses: one exchange per drone per pose, by hand") {
    const auto unicast = [](int n) {
      return config::test::load_ok(
          swarm(n, 100.0, false,
                "positioning:\n  source: external\n  mocap: { protocol: plain, listen: "
                "'127.0.0.1:5005', delivery: unicast }\n"));
    };
    const auto six = unicast(6);
    const auto air6 = daemon::air_demand(six);
    const auto& d = air6[0];
    CHECK(d.drones == 6);
    CHECK(close(d.pose_packets_s, 0.0));     // no broadcasts
    CHECK(close(d.pose_unicasts_s, 600.0));  // 6 drones x 100 Hz
    // Each drone: 100 setpoints + 1 echo + 100 poses a second, 0.7 ms each on a 2.0:
    // 6 x 201 x 0.7 ms = 0.844 s, within the 0.85 headroom.
    CHECK(close(d.share(DongleKind::crazyradio2_inline), 6 * 201 * 0.7e-3));
    CHECK_FALSE(daemon::describe_air_shortage(six, d, DongleKind::crazyradio2_inline));
    CHECK(close(d.setpoints_per_drone(DongleKind::crazyradio2_inline, 100.0), 100.0));
    // PA: 1.7 ms an exchange (the address between drones): 6 x 201 x 1.7 ms = 2.05 s, and
    // 1 / (6 x 1.7 ms) = 98 exchanges a drone, all taken by its echo and poses: none left.
    CHECK(close(d.share(DongleKind::crazyradio_pa), 6 * 201 * 1.7e-3));
    CHECK(close(d.setpoints_per_drone(DongleKind::crazyradio_pa, 100.0), 0.0));
    CHECK(daemon::describe_air_budget(air6).find("600 unicast poses/s") != std::string::npos);

    // Eight: 8 x 201 x 0.7 ms = 1.13 s. Six fit (0.844 s); so do 50 Hz setpoints or 50 Hz
    // poses (8 x 151 x 0.7 ms = 0.846 s).
    const auto eight = unicast(8);
    const auto air8 = daemon::air_demand(eight);
    const auto& e = air8[0];
    const auto w = daemon::describe_air_shortage(eight, e, DongleKind::crazyradio2_inline);
    REQUIRE(w.has_value());
    CAPTURE(*w);
    CHECK(w->find("1.13 s of air a second") != std::string::npos);
    CHECK(w->find("fits with 6 drones on it") != std::string::npos);
    CHECK(w->find("stream.rate_hz 50") != std::string::npos);
    CHECK(w->find("positioning.mocap.rate_hz 50") != std::string::npos);
  }

  TEST_CASE("room to spare, the watchdog's broadcasts, two channels on a PA") {
    const auto six =
        config::test::load_ok(swarm(6, 100.0, true, "health: { estop_watchdog: true }\n"));
    const auto d = daemon::air_demand(six)[0];
    CHECK(d.channels == 2);
    CHECK(close(d.watchdog_s, 16.0));
    CHECK(close(d.pose_packets_s, 0.0));
    // 606 x 0.7 ms + 16 x 0.7 ms: room on a 2.0.
    CHECK(close(d.share(DongleKind::crazyradio2_inline), 622 * 0.7e-3));
    CHECK_FALSE(daemon::describe_air_shortage(six, d, DongleKind::crazyradio2_inline));
    // On a PA the channel changes too: 606 x 2.7 ms + 16 x 3.35 ms, over a second.
    CHECK(close(d.share(DongleKind::crazyradio_pa), 606 * 2.7e-3 + 16 * 3.35e-3));
    CHECK(daemon::describe_air_shortage(six, d, DongleKind::crazyradio_pa).has_value());
    const std::string lines = daemon::describe_air_budget(daemon::air_demand(six));
    CHECK(lines.find("air: radio 0, 6 drones: 600 setpoints/s + 6 echoes/s + 16 watchdog "
                     "broadcasts/s: 0.44 s a second") != std::string::npos);
    CHECK(lines.find("air: radio 1, 0 drones") != std::string::npos);
  }

  TEST_CASE("log data the setpoints' acks cannot bring down is polled for, by hand") {
    // Ten drones at 30 Hz with the default log blocks: telemetry every 20 ms (50 packets/s),
    // supervisor.info every 0.5 s and the battery every 0.5 s (2 each): 54 packets/s a drone.
    // The acks of its 30 setpoints and 1 echo bring 31 down; 23 polls fetch the rest.
    const auto cfg = config::test::load_ok(swarm(10, 30.0, false, ""));
    const auto d = daemon::air_demand(cfg)[0];
    CHECK(close(d.downlink_hz, 54.0));
    CHECK(close(d.share(DongleKind::crazyradio2_inline), (300 + 10 + 230) * 0.7e-3));
    CHECK(daemon::describe_air_budget(daemon::air_demand(cfg)).find("230 polls/s for log data") !=
          std::string::npos);
    // Telemetry at 10 Hz: 14 packets/s, which the acks carry; no polls.
    const auto slow =
        config::test::load_ok(swarm(10, 30.0, false, "telemetry: { period_s: 0.1 }\n"));
    const auto e = daemon::air_demand(slow)[0];
    CHECK(close(e.downlink_hz, 14.0));
    CHECK(close(e.share(DongleKind::crazyradio2_inline), (300 + 10) * 0.7e-3));
  }
}
