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
#include <numbers>
#include <string>
#include <vector>

#include "crtp/capture.hpp"
#include "formation/se3.hpp"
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

// kThree on a quarter circle: the formation turns with the path, 90 degrees of yaw.
config::FlightConfig turning(std::vector<config::Override> more = {}) {
  more.insert(more.begin(), {{"trajectory",
                              "{max_speed: 0.5, start: [0, 0, 1], start_yaw: 0, "
                              "segments: [{arc: {radius: 3.0, angle: 90, climb: 0}}]}"},
                             {"stream.mode", "onboard"},
                             {"mission.script", "[]"}});
  return load_ok(kThree, more);
}

// A station stepped tick by tick on the simulated clock, its events kept.
struct Stepped {
  explicit Stepped(const config::FlightConfig& cfg) : st(daemon::test::make_station(cfg)) {
    st->set_event_sink([this](const json& e) { events.push_back(e); });
    st->start();
  }
  double t() const { return st->mission_time(st->clock().now()); }
  void tick() {
    const Nanos deadline = st->epoch() + from_seconds(st->period_s()) * k++;
    st->advance_to(deadline);
    st->tick(deadline, deadline);
  }
  // Ticks until done() (true) or max_s have passed (false).
  bool run_until(const std::function<bool()>& done, double max_s) {
    const double end = t() + max_s;
    while (t() < end) {
      tick();
      if (done()) return true;
    }
    return false;
  }
  void cmd(const std::string& c, const json& body = json::object()) {
    auto r = st->command(c, body, daemon::CommandOrigin{"test"});
    REQUIRE_MESSAGE(r.has_value(), (r ? std::string() : r.error().message));
  }
  std::ptrdiff_t count(const std::string& kind) const {
    return std::count_if(events.begin(), events.end(),
                         [&](const json& e) { return e["kind"] == kind; });
  }
  // Take-off, assembly and go; returns once `members` fly onboard.
  void up_and_go(std::ptrdiff_t members) {
    using daemon::MissionState;
    REQUIRE(run_until([&] { return st->mission().state() == MissionState::ready; }, 5.0));
    cmd("takeoff");
    REQUIRE(run_until([&] { return st->mission().state() == MissionState::hovering; }, 15.0));
    cmd("assemble");
    REQUIRE(run_until([&] { return st->mission().state() == MissionState::holding; }, 20.0));
    cmd("go");
    REQUIRE(run_until([&] { return count("onboard_flying") == members; }, 10.0));
  }

  std::unique_ptr<daemon::Station> st;
  std::vector<json> events;
  std::int64_t k = 0;
};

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
    Stepped s(cfg);
    auto& st = s.st;
    const auto t = [&] { return s.t(); };
    const auto run_until = [&](const std::function<bool()>& done, double max_s) {
      return s.run_until(done, max_s);
    };
    const auto cmd = [&](const std::string& c, const json& body = json::object()) {
      s.cmd(c, body);
    };
    const auto count = [&](const std::string& kind) { return s.count(kind); };
    s.up_and_go(5);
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

  TEST_CASE("a turning formation: compressed with its yaw on 2026.08, poly4d before") {
    // The format follows each drone's firmware tag (13:1): a build before 2026.08 reads a
    // compressed yaw at another scale. Checked on the simulated drones' true yaw while their
    // planners fly them, against the formation's reference: a drone playing a yaw it misreads
    // would be tens of degrees off.
    struct Case {
      const char* firmware;
      const char* format;
    };
    for (const Case c : {Case{"2026.08", "compressed"}, Case{"2026.04 +12", "poly4d"},
                         Case{"2026.08-rc1 +3", "compressed"}}) {
      const std::string firmware = c.firmware;
      CAPTURE(firmware);
      Stepped s(turning({{"simulation.firmware_version", c.firmware}}));
      s.up_and_go(3);
      std::size_t bytes = 0;
      for (const auto& e : s.events) {
        if (e["kind"] != "onboard_compiled") continue;
        CHECK(e["format"] == c.format);
        CHECK(e["max_yaw_error_rad"].get<double>() <= formation::deg2rad(2.0));
        bytes += e["bytes"].get<std::size_t>();
      }
      double worst_deg = 0.0, turned_deg = 0.0;
      int samples = 0;
      s.run_until(
          [&] {
            if (s.count("onboard_fallback") > 0) return true;  // the arc's end, holding
            for (std::size_t i = 0; i < 3; ++i) {
              const double ref = s.st->mission().reference(i).yaw;
              const double err = formation::wrap_angle(*s.st->simulated_yaw(i) - ref);
              worst_deg = std::max(worst_deg, std::abs(err) * 180.0 / std::numbers::pi);
              turned_deg = std::max(turned_deg, std::abs(ref) * 180.0 / std::numbers::pi);
              ++samples;
            }
            return false;
          },
          20.0);
      MESSAGE(std::string(c.firmware), ": ", std::string(c.format), ", ", bytes,
              " bytes for 3 drones, the true yaw at most ", worst_deg,
              " deg from the reference over ", turned_deg, " deg of turn");
      CHECK(samples > 300);
      CHECK(turned_deg > 80.0);
      CHECK(worst_deg <= 3.0);
    }
  }

  TEST_CASE("the start confirmed whatever the supervisor's phase: every member flies onboard") {
    // The supervisor's info bits are updated at 25 Hz (supervisor.c, RATE_SUPERVISOR), so
    // "does the planner follow a plan?" asked 30 ms after the start said "no" to a drone
    // that had started whenever its last update came before the start. Starts 10 ms apart
    // cover the 40 ms period; each must end with every member onboard.
    for (const char* lead : {"1.00", "1.01", "1.02", "1.03"}) {
      CAPTURE(std::string(lead));
      Stepped s(turning({{"stream.rate_hz", "100"}, {"stream.onboard_lead_s", lead}}));
      s.up_and_go(3);  // REQUIREs all three onboard within 10 s
      std::string fallbacks;
      for (const auto& e : s.events) {
        if (e["kind"] == "onboard_fallback") fallbacks += e["why"].get<std::string>() + "; ";
      }
      CAPTURE(fallbacks);
      CHECK(s.count("onboard_fallback") == 0);
    }
  }
}
