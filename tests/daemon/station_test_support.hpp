#pragma once
// The station on the mock radio with the simulated clock, flown through StationLoop as
// `flockd --exit-when-done` flies it: for the station's and the onboard flight's tests.

#include <doctest/doctest.h>

#include <utility>  // before Asio: Boost 1.74's awaitable.hpp needs std::exchange

#include <boost/asio.hpp>
#include <functional>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>

#include "config/flight_config.hpp"
#include "daemon/mission_script.hpp"
#include "daemon/station.hpp"
#include "daemon/station_loop.hpp"

namespace flockd::daemon::test {

using nlohmann::json;

// Three drones on one mock radio; a triangle of radius 1 flying 4 m along +x.
inline constexpr const char* kThree = R"(
radios:
  - { id: 0, driver: mock }
drones:
  - { name: cf1, uri: radio://0/80/2M/E7E7E7E701, initial_position: [0, -1, 0] }
  - { name: cf2, uri: radio://0/80/2M/E7E7E7E702, initial_position: [0, 0, 0] }
  - { name: cf3, uri: radio://0/80/2M/E7E7E7E703, initial_position: [0, 1, 0] }
formation: { shape: polygon, d_max: 1.0, d_min: 0.5 }
trajectory:
  max_speed: 0.5
  waypoints: [[0, 0, 1], [4, 0, 1]]
mission:
  min_drones: 2
  script: [takeoff, assemble, go, land]
)";

inline std::unique_ptr<daemon::Station> make_station(const config::FlightConfig& cfg,
                                                     const std::string& capture = {}) {
  daemon::StationOptions so;
  so.simulated_clock = true;
  so.capture_path = capture;
  auto s = daemon::Station::create(cfg, so);
  REQUIRE_MESSAGE(s.has_value(), (s ? std::string() : s.error()));
  return std::move(*s);
}

// The scripted flight through StationLoop, as `flockd --exit-when-done` flies it.
struct ScriptedRun {
  std::unique_ptr<daemon::Station> station;
  int code = -1;
  json report;
  bool script_failed = false;
  std::string script_error;
};

inline ScriptedRun fly_script(const config::FlightConfig& cfg,
                              const std::function<void(daemon::Station&)>& before_start = {},
                              const std::string& capture = {}) {
  ScriptedRun r;
  r.station = make_station(cfg, capture);
  if (before_start) before_start(*r.station);
  daemon::MissionScript script(cfg.mission.script);
  boost::asio::io_context io;
  daemon::LoopOptions lo;
  lo.exit_when_done = true;
  lo.max_simulated_s = 120.0;
  daemon::StationLoop loop(*r.station, io, &script, lo);
  r.code = loop.run();
  r.report = r.station->report();
  r.script_failed = script.failed();
  r.script_error = script.error();
  return r;
}

}  // namespace flockd::daemon::test
