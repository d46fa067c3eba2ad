// Safety as a property, measured on the simulated drones (the truth, every drone counted,
// lost and landed ones included): random formations, drone counts, speeds, victims and
// fault times; the whole scripted mission (take-off, assembly, flight, a drone going dead,
// landing) on the mock radio, and no pair ever closer than d_min.
#include <doctest/doctest.h>

#include <utility>  // before Asio: Boost 1.74's awaitable.hpp needs std::exchange

#include <boost/asio.hpp>
#include <map>
#include <nlohmann/json.hpp>
#include <random>
#include <sstream>
#include <string>

#include "daemon/mission_script.hpp"
#include "daemon/station.hpp"
#include "daemon/station_loop.hpp"
#include "tests/config/config_test_support.hpp"

using namespace flockd;
using nlohmann::json;

namespace {

struct Case {
  std::string shape;  // the formation map's body
  int drones = 3;
  double speed = 0.5;
  int victim = 0;
  double fault_after_s = 2.0;
};

std::string yaml_of(const Case& c) {
  std::ostringstream y;
  y << "radios:\n  - { id: 0, driver: mock }\n  - { id: 1, driver: mock }\n";
  y << "drones:\n";
  for (int i = 0; i < c.drones; ++i) {
    // Pads in a row 1 m apart, drones alternating between the two dongles.
    char addr[32];
    std::snprintf(addr, sizeof addr, "E7E7E7E7%02X", i + 1);
    y << "  - { name: cf" << i + 1 << ", uri: radio://" << i % 2 << "/" << (i % 2 ? 90 : 80)
      << "/2M/" << addr << ", initial_position: [" << -1.0 * (i / 4) << ", " << (i % 4) * 1.0 - 1.5
      << ", 0] }\n";
  }
  y << "formation: { " << c.shape << ", d_min: 0.5 }\n";
  y << "trajectory: { max_speed: " << c.speed << ", waypoints: [[0, 0, 1.2], [10, 0, 1.2]] }\n";
  y << "mission:\n  min_drones: 2\n  script: [takeoff, assemble, go, {do: fault, after_s: "
    << c.fault_after_s << ", drone: cf" << c.victim + 1 << ", fault: dead}, land]\n";
  return y.str();
}

json fly(const config::FlightConfig& cfg, int& code) {
  daemon::StationOptions so;
  so.simulated_clock = true;
  auto s = daemon::Station::create(cfg, so);
  REQUIRE_MESSAGE(s.has_value(), (s ? std::string() : s.error()));
  daemon::MissionScript script(cfg.mission.script);
  boost::asio::io_context io;
  daemon::LoopOptions lo;
  lo.exit_when_done = true;
  lo.max_simulated_s = 200.0;
  daemon::StationLoop loop(**s, io, &script, lo);
  code = loop.run();
  return (*s)->report();
}

// The scripted mission of `yaml`: it lands, and no two drones (all of them, lost and landed
// ones too) ever came closer than d_min in the simulated truth.
void flies_clear(const std::string& yaml) {
  const auto cfg = config::test::load_ok(yaml);
  int code = -1;
  const json r = fly(cfg, code);
  const json ms = r["metrics"]["min_separation"];
  CAPTURE(ms.dump());
  REQUIRE(ms.is_object());
  CHECK(ms["distance"].get<double>() >= cfg.formation.limits.d_min);
  CHECK(r["final_state"] == "landed");
}

}  // namespace

TEST_SUITE("safety property") {
  TEST_CASE("random formations, victims and fault times: no pair below d_min, lost drones too") {
    const char* shapes[] = {
        "shape: polygon, side: 1.2, d_max: 2.0",
        "shape: line, axis: lateral, spacing: 0.9, d_max: 4.0",
        "shape: line, axis: longitudinal, spacing: 1.0, d_max: 4.0",
        "shape: grid, spacing: 1.0, d_max: 3.0",
        "shape: wedge, spacing: 1.0, d_max: 4.0",
        "shape: layers, layer_shape: polygon, layer_spacing: 0.8, side: 1.2, d_max: 2.0",
    };
    std::mt19937 rng(20261219);
    for (int k = 0; k < 12; ++k) {
      Case c;
      c.shape = shapes[k % 6];
      c.drones = std::uniform_int_distribution<int>(3, 7)(rng);
      c.speed = k % 3 == 2 ? 1.0 : 0.5;
      c.victim = std::uniform_int_distribution<int>(0, c.drones - 1)(rng);
      c.fault_after_s = std::uniform_real_distribution<double>(1.0, 6.0)(rng);
      const std::string yaml = yaml_of(c);
      CAPTURE(yaml);
      const auto cfg = config::test::load_ok(yaml);
      int code = -1;
      const json r = fly(cfg, code);
      const json ms = r["metrics"]["min_separation"];
      CAPTURE(ms.dump());
      std::string when;
      for (const auto& e : r["events"]) {
        const std::string kind = e["kind"];
        if (kind == "fault" || kind == "lost" || (kind == "state" && e["to"] == "landing") ||
            kind == "reshape_failed" || kind == "reshape_deferred" || kind == "landed") {
          when += kind + " " + e.value("drone", std::string(e.value("to", ""))) + " " +
                  std::to_string(e["t"].get<double>()) + "; ";
        }
      }
      CAPTURE(when);
      REQUIRE(ms.is_object());
      CHECK(ms["distance"].get<double>() >= cfg.formation.limits.d_min);
      CHECK(r["final_state"] == "landed");
    }
  }
}

TEST_SUITE("safety property") {
  TEST_CASE("a column that loses its leader: the follower steps out of its way") {
    // Four drones in a column along the path, 0.8 m apart, at 1 m/s: the drone behind a
    // lost one would run into it (it coasts on, slower, then falls). Each drone lost in
    // turn; measured on the simulated drones, every pair, the lost one included.
    for (int victim = 0; victim < 4; ++victim) {
      CAPTURE(victim);
      std::ostringstream y;
      y << R"(
radios:
  - { id: 0, driver: mock }
drones:
  - { name: cf1, uri: radio://0/80/2M/E7E7E7E701, initial_position: [0, -1.5, 0] }
  - { name: cf2, uri: radio://0/80/2M/E7E7E7E702, initial_position: [0, -0.5, 0] }
  - { name: cf3, uri: radio://0/80/2M/E7E7E7E703, initial_position: [0, 0.5, 0] }
  - { name: cf4, uri: radio://0/80/2M/E7E7E7E704, initial_position: [0, 1.5, 0] }
formation: { shape: line, axis: longitudinal, spacing: 0.8, d_max: 2.0, d_min: 0.5 }
trajectory: { max_speed: 1.0, waypoints: [[0, 0, 1], [20, 0, 1]] }
mission:
  min_drones: 2
  script: [takeoff, assemble, go, {do: fault, after_s: 6.0, drone: cf)"
        << victim + 1 << ", fault: dead}, land]\n";
      flies_clear(y.str());
    }
  }
}

TEST_SUITE("safety property") {
  TEST_CASE("a 20-drone ring at 1 m/s loses one drone: nobody passes it closer than d_min") {
    // The ring that found a member passing a lost drone at 0.27 m while the report said
    // 0.64 m (radius 2.5 m, 1 m/s).
    std::ostringstream y;
    y << "radios:\n  - { id: 0, driver: mock }\n  - { id: 1, driver: mock }\n"
         "  - { id: 2, driver: mock }\ndrones:\n";
    for (int i = 0; i < 20; ++i) {
      char addr[32];
      std::snprintf(addr, sizeof addr, "E7E7E7E7%02X", i + 1);
      y << "  - { name: cf" << i + 1 << ", uri: radio://" << i % 3 << "/" << 70 + 10 * (i % 3)
        << "/2M/" << addr << ", initial_position: [" << (i / 5) * 1.0 - 6.0 << ", "
        << (i % 5) * 1.0 - 2.0 << ", 0] }\n";
    }
    y << "formation: { shape: polygon, radius: 2.5, d_max: 3.0, d_min: 0.5 }\n"
         "trajectory: { max_speed: 1.0, waypoints: [[0, 0, 1], [20, 0, 1]] }\n"
         "mission:\n  min_drones: 2\n  script: [takeoff, assemble, go, {do: fault, after_s: "
         "5.0, drone: cf8, fault: dead}, land]\n";
    flies_clear(y.str());
  }
}

namespace {
// `drones` drones as the random sweeps that found the next cases placed them: on three
// dongles in turn, pads in rows of `per_row` 1 m apart; then `rest` (formation,
// trajectory, mission).
std::string on_three_dongles(int drones, const std::string& rest, int per_row = 4) {
  std::ostringstream y;
  y << "radios:\n  - { id: 0, driver: mock }\n  - { id: 1, driver: mock }\n"
       "  - { id: 2, driver: mock }\ndrones:\n";
  for (int i = 0; i < drones; ++i) {
    char addr[32];
    std::snprintf(addr, sizeof addr, "E7E7E7E7%02X", i + 1);
    y << "  - { name: cf" << i + 1 << ", uri: radio://" << i % 3 << "/" << 70 + 10 * (i % 3)
      << "/2M/" << addr << ", initial_position: [" << -1.0 * (i / per_row) << ", "
      << (i % per_row) * 1.0 - 0.5 * (per_row - 1) << ", 0] }\n";
  }
  return y.str() + rest;
}

// Two layers 0.8 m apart (polygons of side 1.2 m) at `speed`, drone cf<victim> going dead
// `after` seconds after go.
std::string layers_lose(int drones, double speed, double after, int victim) {
  std::ostringstream rest;
  rest << "formation: { shape: layers, layer_shape: polygon, layer_spacing: 0.8, side: 1.2, "
          "d_max: 2.0, d_min: 0.5 }\n"
       << "trajectory: { max_speed: " << speed << ", waypoints: [[0, 0, 1.2], [10, 0, 1.2]] }\n"
       << "mission:\n  min_drones: 2\n  script: [takeoff, assemble, go, {do: fault, after_s: "
       << after << ", drone: cf" << victim << ", fault: dead}, land]\n";
  return on_three_dongles(drones, rest.str());
}
}  // namespace

TEST_SUITE("safety property") {
  TEST_CASE("a drone the reshape left over a lost drone's way still lands") {
    // Two layers of three at 1.5 m/s lose cf3; the reshape leaves cf4's slot above where cf3
    // may have fallen. The landing kept the whole curtain cf3 could fall through as a
    // keep-out for good, so every plan for cf4 went deeper into it: it hovered, planning
    // again each second, for the rest of the hour.
    flies_clear(layers_lose(6, 1.5, 5.81, 3));
  }

  TEST_CASE("a drone lost above another: the one below steps aside, not up through it") {
    // Layers 0.8 m apart, cf3 alone on top, 0.6 m ahead of cf2 below. Lost, it brakes and
    // hovers, then falls. The only staging was vertical: cf2 climbed through where cf3
    // hovered and passed it at 0.003 m. Aside (lateral_staged) it keeps clear of the hover
    // and the fall alike.
    flies_clear(layers_lose(3, 1.0, 5.74, 3));
  }

  TEST_CASE("a drone lost in the upper layer: the ones in its way step aside, away from it") {
    // Found by the random sweep (seed 11, flights 113 and 178): the reshape's new slots lay
    // across the lost drone's line, and every plan to them crossed it (0.42 m and 0.24 m).
    // Made way for (make_way: each drone in its way steps out on its own side, waits for
    // it to lie on the floor, then takes its slot), they keep clear of all it can reach.
    flies_clear(layers_lose(5, 1.0, 4.02, 2));
    flies_clear(layers_lose(9, 1.5, 3.47, 3));
  }

  TEST_CASE("too close behind a drone at the first sign of its loss: the ones behind brace") {
    // Inside the column rule (speed x lost_after_s + keep_out_radius = 1.05 m): a grid 0.8 m
    // apart at 1.5 m/s (found by the sweep, seed 11, flight 131: 0.43 m) and a column 0.7 m
    // apart (0.35 m). Stepping aside at DEGRADED, 0.2 s before the loss is declared, they
    // keep clear of it.
    const std::string fly =
        "trajectory: { max_speed: 1.5, waypoints: [[0, 0, 1.2], [10, 0, 1.2]] }\n"
        "mission:\n  min_drones: 2\n  script: [takeoff, assemble, go, {do: "
        "fault, after_s: 3.15, drone: cf1, fault: dead}, land]\n";
    flies_clear(on_three_dongles(4,
                                 "formation: { shape: grid, spacing: 0.8, d_max: 3.0, "
                                 "d_min: 0.5 }\n" +
                                     fly));
    flies_clear(on_three_dongles(4,
                                 "formation: { shape: line, axis: longitudinal, spacing: "
                                 "0.7, d_max: 3.0, d_min: 0.5 }\n" +
                                     fly));
  }

  TEST_CASE("a link that only falters: the drones brace, come back, and all land") {
    // The column's leader (cf2; cf1 behind it, then cf3) silent for 0.15 s: DEGRADED,
    // never LOST.
    const auto cfg = config::test::load_ok(on_three_dongles(
        3,
        "formation: { shape: line, axis: longitudinal, spacing: 0.8, d_max: 3.0, d_min: 0.5 }\n"
        "trajectory: { max_speed: 1.5, waypoints: [[0, 0, 1.2], [12, 0, 1.2]] }\n"
        "mission:\n  min_drones: 2\n  script: [takeoff, assemble, go, {do: fault, after_s: 3.0, "
        "drone: cf2, fault: dead}, {do: fault, after_s: 0.15, drone: cf2, fault: alive}, "
        "land]\n"));
    int code = -1;
    const json r = fly(cfg, code);
    std::map<std::string, int> kinds;
    for (const auto& e : r["events"]) ++kinds[e["kind"].get<std::string>()];
    CAPTURE(r["events"].dump());
    CHECK(kinds["brace"] == 1);
    CHECK(kinds["unbrace"] == 1);
    CHECK(kinds["lost"] == 0);
    CHECK(kinds["landed"] == 3);
    CHECK(r["final_state"] == "landed");
    CHECK(code == 0);
    CHECK(r["metrics"]["min_separation"]["distance"].get<double>() >= 0.5);
  }
}

TEST_SUITE("safety property") {
  TEST_CASE("bigger swarms: a grid of 14 and a ring of 12 brace, and nobody goes underground") {
    // Found by the sweep of 10 to 20 drones (seed 7, flights 39 and 52). A grid of 14, 0.8 m
    // apart at 1.5 m/s, loses cf3: straight aside the drones in its way crossed their
    // neighbours, so there was no brace, and cf2 passed it at 0.43 m. A ring of 12 (radius
    // 1.5 m, 0.78 m apart) at 1.5 m/s loses cf6: with a staged brace (a step this test
    // guards against) the brace sank cf11, and the reshape after the loss blended on from
    // that descent, lengthened, to 1.2 m below the floor: cf11 hit the ground and cf6 fell
    // 0.14 m from it. Now the drones in the way climb over the drift, and no plan in flight
    // goes below the floor.
    const auto fly_fault = [](double speed, double after, int victim) {
      std::ostringstream y;
      y << "trajectory: { max_speed: " << speed << ", waypoints: [[0, 0, 1.2], [14, 0, 1.2]] }\n"
        << "mission:\n  min_drones: 2\n  script: [takeoff, assemble, go, {do: fault, after_s: "
        << after << ", drone: cf" << victim << ", fault: dead}, land]\n";
      return y.str();
    };
    flies_clear(
        on_three_dongles(14,
                         "formation: { shape: grid, spacing: 0.8, d_max: 3.0, d_min: 0.5 }\n" +
                             fly_fault(1.5, 3.58, 3),
                         5));
    flies_clear(
        on_three_dongles(12,
                         "formation: { shape: polygon, radius: 1.5, d_max: 3.5, d_min: 0.5 }\n" +
                             fly_fault(1.5, 1.43, 6),
                         5));
  }
}
