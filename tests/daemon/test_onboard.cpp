// stream.mode: onboard on the mock radio (simulated clock): the members' flight compiled,
// uploaded and started by one broadcast; checked on what the drones did and what the air
// carried (the capture), not on the station's plan.
#include <doctest/doctest.h>

#include <unistd.h>
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <string>
#include <vector>

#include "crtp/capture.hpp"
#include "tests/config/config_test_support.hpp"
#include "tests/daemon/station_test_support.hpp"

using namespace flockd;
using config::test::load_ok;
using daemon::test::fly_script;
using daemon::test::kThree;
using nlohmann::json;

namespace {

// Five drones on three dongles (two channels), a pentagon on a 6 m path.
constexpr const char* kThreeDongles = R"(
radios:
  - { id: 0, driver: mock }
  - { id: 1, driver: mock }
  - { id: 2, driver: mock }
drones:
  - { name: cf1, uri: radio://0/80/2M/E7E7E7E701, initial_position: [0, -2, 0] }
  - { name: cf2, uri: radio://0/80/2M/E7E7E7E702, initial_position: [0, -1, 0] }
  - { name: cf3, uri: radio://1/90/2M/E7E7E7E703, initial_position: [0, 0, 0] }
  - { name: cf4, uri: radio://1/90/2M/E7E7E7E704, initial_position: [0, 1, 0] }
  - { name: cf5, uri: radio://2/70/2M/E7E7E7E705, initial_position: [0, 2, 0] }
formation: { shape: polygon, d_max: 1.6, d_min: 0.5 }
trajectory:
  max_speed: 0.5
  waypoints: [[0, 0, 1], [6, 0, 1]]
stream: { mode: onboard }
mission:
  min_drones: 3
  script: [takeoff, assemble, go, land]
)";

std::string temp_path(const std::string& name) {
  return (std::filesystem::temp_directory_path() /
          ("flockd-onboard-" + std::to_string(::getpid()) + "-" + name))
      .string();
}

std::vector<crtp::CaptureRecord> read_capture(const std::string& path) {
  std::vector<crtp::CaptureRecord> out;
  std::ifstream in(path);
  std::string line;
  while (std::getline(in, line)) {
    auto r = crtp::parse_capture_line(line);
    REQUIRE_MESSAGE(r.has_value(), r.error());
    out.push_back(std::move(*r));
  }
  return out;
}

bool is_port(const std::vector<std::uint8_t>& b, int port, int channel) {
  return !b.empty() && b[0] != 0xFF && (b[0] >> 4) == port && (b[0] & 0x03) == channel;
}

std::vector<json> events_of(const json& events, const std::string& kind) {
  std::vector<json> out;
  for (const auto& e : events) {
    if (e["kind"] == kind) out.push_back(e);
  }
  return out;
}

double first_t(const json& events, const std::string& kind) {
  for (const auto& e : events) {
    if (e["kind"] == kind) return e["t"].get<double>();
  }
  return -1.0;
}

double state_t(const json& events, const std::string& to) {
  for (const auto& e : events) {
    if (e["kind"] == "state" && e["to"] == to) return e["t"].get<double>();
  }
  return -1.0;
}

}  // namespace

TEST_SUITE("onboard flight") {
  TEST_CASE("three drones fly their uploaded trajectories: no setpoint streamed in flight") {
    const auto cfg = load_ok(kThree, {{"stream.mode", "onboard"}});
    const std::string cap = temp_path("three.jsonl");
    const auto r = fly_script(cfg, {}, cap);
    CHECK(r.code == 0);
    CHECK(r.station->flight_completed());
    const json& ev = r.report["events"];
    CAPTURE(r.report["onboard"].dump());
    const auto flying = events_of(ev, "onboard_flying");
    REQUIRE(flying.size() == 3);
    // All three streamed again when the VC reached its end (holding), before the landing.
    CHECK(events_of(ev, "onboard_fallback").size() == 3);
    for (const auto& e : events_of(ev, "onboard_fallback"))
      CHECK(e["why"] == "the mission is holding");
    for (const auto& e : events_of(ev, "onboard_compiled")) {
      CHECK(e["format"] == "compressed");  // the triangle does not turn: the yaw stays 0
      CHECK(e["max_position_error_m"].get<double>() <= 0.005);
    }
    // Upload air: the issue's floor is 20 ms a drone per 10 s of flight.
    const double flight_s = events_of(ev, "onboard_compiled")[0]["duration_s"];
    for (const auto& e : events_of(ev, "onboard_ready")) {
      CHECK(e["upload_air_ms_estimated"].get<double>() <= 20.0 * std::max(1.0, flight_s / 10.0));
    }
    // Between the hand-over and the landing, not one setpoint on the air to any drone.
    const double from = flying.back()["t"].get<double>() + 0.05;
    const double to = state_t(ev, "landing");
    REQUIRE(to > from + 5.0);
    std::map<std::string, int> setpoints;
    for (const auto& c : read_capture(cap)) {
      if (c.t > from && c.t < to && is_port(c.tx, 7, 0)) ++setpoints[c.link];
    }
    CHECK(setpoints.empty());
    // The drones were where the formation wanted them: the steady reference error.
    for (const auto& d : r.report["metrics"]["drones"]) {
      CAPTURE(d.dump());
      CHECK(d["reference_error"]["mean"].get<double>() < 0.05);
    }
    CHECK(r.report["metrics"]["min_separation"]["distance"].get<double>() >=
          cfg.formation.limits.d_min);
    std::filesystem::remove(cap);
  }

  TEST_CASE("three dongles: the start broadcast on each, every copy within 5 ms") {
    const auto cfg = load_ok(kThreeDongles);
    const std::string cap = temp_path("skew.jsonl");
    const auto r = fly_script(cfg, {}, cap);
    CHECK(r.code == 0);
    const json& ev = r.report["events"];
    REQUIRE(events_of(ev, "onboard_flying").size() == 5);
    // The start: 8:0 start_trajectory_2 (0x0D), broadcast (no ack), two copies a dongle, the
    // dongles side by side (each on its lane of the simulated clock, as real ones in parallel):
    // a drone hears a copy when it is on the air. Measured 2.1 ms.
    std::map<int, std::vector<double>> copies;
    for (const auto& c : read_capture(cap)) {
      if (!c.ack && is_port(c.tx, 8, 0) && c.tx.size() > 1 && c.tx[1] == 0x0D) {
        copies[c.radio].push_back(c.t + c.dt);
      }
    }
    REQUIRE(copies.size() == 3);
    // A repeated start restarts the trajectory (t_begin = now): a drone starts at the last
    // copy it heard, so the worst skew is from the earliest first copy to the latest last.
    double first = 1e9, last = -1e9;
    for (const auto& entry : copies) {
      const int radio = entry.first;
      const std::vector<double>& ts = entry.second;
      CAPTURE(radio);
      CHECK(ts.size() == 2);
      first = std::min(first, ts.front());
      last = std::max(last, ts.back());
    }
    MESSAGE("start skew, worst case over the three dongles' copies: ", (last - first) * 1000.0,
            " ms");
    CHECK(last - first <= 0.005);
    std::filesystem::remove(cap);
  }

  TEST_CASE("a drone of the second dongle dies in onboard flight: the rest reshape, it stops") {
    auto cfg = load_ok(kThreeDongles, {{"mission.script",
                                        "[takeoff, assemble, go, {do: fault, after_s: 4.0, drone: "
                                        "cf4, fault: dead}, land]"}});
    const auto r = fly_script(cfg);
    CHECK(r.code == 0);
    const json& ev = r.report["events"];
    REQUIRE(r.report["reshapes"].size() == 1);
    const json& rs = r.report["reshapes"][0];
    CAPTURE(rs.dump());
    CHECK(rs["drone"] == "cf4");
    // Only cf4 is lost. The survivors the reshape moves went back to streaming in the tick
    // it began; one whose slot stays flew on onboard, until the end of the path.
    CHECK(events_of(ev, "lost").size() == 1);
    double reshape_t = -1.0;  // the reshape after the fault (the assembly is one too)
    for (const auto& e : events_of(ev, "reshape_started")) {
      if (reshape_t < 0.0 && e["t"].get<double>() > rs["fault_t"].get<double>()) reshape_t = e["t"];
    }
    REQUIRE(reshape_t > 0.0);
    int at_reshape = 0;
    for (const auto& e : events_of(ev, "onboard_fallback")) {
      CAPTURE(e.dump());
      if (e["drone"] == "cf4") continue;
      const double t = e["t"];
      if (t <= reshape_t + 0.011) {
        ++at_reshape;
      } else {
        CHECK(e["why"] == "the mission is holding");
      }
    }
    CHECK(at_reshape >= 3);
    // The survivors within 0.10 m of their new slots 2.5 s after the fault at most.
    const auto settle = rs["settled_0_10_s"];
    REQUIRE(settle.is_number());
    CHECK(settle.get<double>() <= 2.5);
    // Every drone counted, the lost one included, never closer than d_min.
    CHECK(r.report["metrics"]["min_separation"]["distance"].get<double>() >=
          cfg.formation.limits.d_min);
    CHECK(first_t(ev, "onboard_prepare") > 0.0);
  }

  TEST_CASE(
      "a drone dead in onboard flight flies on: its keep-out follows it, the others back onboard") {
    // cf3 (radio 1) dies about 1.3 s after the start, while the VC still
    // accelerates: its planner flies it on along its trajectory until the emergency-stop
    // watchdog stops its motors (1 s after the last feed it heard), then it falls. Checked on
    // the simulated drone, each tick: while it flies, it is within 0.15 m of the middle of
    // the keep-out the reshape avoids (the path its trajectory takes, not a straight drift
    // from its last telemetry); the survivors go back onboard after the reshape.
    auto cfg = load_ok(kThreeDongles, {{"mission.script", "[]"},
                                       {"telemetry.period_s", "0.1"},
                                       {"trajectory.max_speed", "1.0"},
                                       {"trajectory.waypoints", "[[0, 0, 1], [12, 0, 1]]"}});
    auto st = daemon::test::make_station(cfg);
    std::vector<json> events;
    st->set_event_sink([&](const json& e) { events.push_back(e); });
    st->start();
    std::int64_t k = 0;
    const auto t = [&] { return st->mission_time(st->clock().now()); };
    const auto tick = [&] {
      const Nanos deadline = st->epoch() + from_seconds(st->period_s()) * k++;
      st->advance_to(deadline);
      st->tick(deadline, deadline);
    };
    const auto run_until = [&](const std::function<bool()>& done, double max_s) {
      const double end = t() + max_s;
      while (t() < end) {
        tick();
        if (done()) return true;
      }
      return false;
    };
    const auto cmd = [&](const std::string& c, const json& body = json::object()) {
      auto r = st->command(c, body, daemon::CommandOrigin{"test"});
      REQUIRE_MESSAGE(r.has_value(), (r ? std::string() : r.error().message));
    };
    const auto count = [&](const std::string& kind) {
      return std::count_if(events.begin(), events.end(),
                           [&](const json& e) { return e["kind"] == kind; });
    };
    REQUIRE(run_until([&] { return st->mission().state() == daemon::MissionState::ready; }, 5.0));
    cmd("takeoff");
    REQUIRE(
        run_until([&] { return st->mission().state() == daemon::MissionState::hovering; }, 15.0));
    cmd("assemble");
    REQUIRE(
        run_until([&] { return st->mission().state() == daemon::MissionState::holding; }, 20.0));
    cmd("go");
    REQUIRE(run_until([&] { return count("onboard_flying") == 5; }, 10.0));
    run_until([] { return false; }, 0.5);  // the VC still speeds up
    const std::size_t dead = 2;            // cf3
    cmd("sim.fault", {{"drone", "cf3"}, {"fault", "dead"}});
    const double fault_t = t();
    const formation::Vec3 at_fault = *st->simulated_position(dead);
    double worst = 0.0, flew = 0.0;
    int checked = 0;
    REQUIRE(run_until([&] { return st->mission().role(dead) == daemon::DroneRole::lost; }, 1.0));
    const double lost_t = t();
    run_until(
        [&] {
          const formation::Vec3 p = *st->simulated_position(dead);
          flew = std::max(flew, (p - at_fault).head<2>().norm());
          // Still up: in the air the keep-out must hold it closely (down, it only must hold it).
          if (p.z() > 0.5 && t() < fault_t + 1.0) {
            for (const auto& ko : st->mission().active_keep_outs(t())) {
              if (ko.shaped()) continue;
              const auto [a, b] = ko.ends_at(t());
              const formation::Vec3 ab = b - a;
              const double u = ab.squaredNorm() > 0.0
                                   ? std::clamp((p - a).dot(ab) / ab.squaredNorm(), 0.0, 1.0)
                                   : 0.0;
              worst = std::max(worst, (p - (a + u * ab)).norm());
              ++checked;
            }
          }
          return false;
        },
        3.0);
    CAPTURE(lost_t - fault_t);
    CHECK(checked > 10);
    CHECK(flew > 0.4);  // it flew on (0.5 m/s and more), it did not stop where it was lost
    MESSAGE("the dead drone's largest distance from its keep-out's middle: ", worst, " m");
    CHECK(worst <= 0.15);
    // The reshape came, and after it the survivors flew onboard again.
    REQUIRE(run_until([&] { return count("onboard_flying") >= 5 + 4; }, 8.0));
    CHECK(st->report()["metrics"]["min_separation"]["distance"].get<double>() >=
          cfg.formation.limits.d_min);
  }
}
