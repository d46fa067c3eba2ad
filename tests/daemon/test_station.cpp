// The station on the mock radio (simulated Crazyradios and Crazyflies, simulated clock):
// scripted flights through StationLoop, faults, the command interface and status.
#include <doctest/doctest.h>

#include <utility>  // before Asio: Boost 1.74's awaitable.hpp needs std::exchange

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include <unistd.h>
#include <boost/asio.hpp>
#include <nlohmann/json.hpp>

#include "config/config_loader.hpp"
#include "daemon/mission_script.hpp"
#include "daemon/report.hpp"
#include "daemon/station.hpp"
#include "daemon/station_loop.hpp"
#include "tests/config/config_test_support.hpp"
#include "tests/daemon/station_test_support.hpp"

using namespace flockd;
using config::test::load_ok;
using daemon::DroneRole;
using daemon::MissionState;
using daemon::test::fly_script;
using daemon::test::kThree;
using daemon::test::make_station;
using daemon::test::ScriptedRun;
using nlohmann::json;

namespace {

// Four drones, two on each of two mock radios; a square of side 1.5 flying 6 m.
constexpr const char* kTwoRadios = R"(
radios:
  - { id: 0, driver: mock }
  - { id: 1, driver: mock }
drones:
  - { name: cf1, uri: radio://0/80/2M/E7E7E7E701, initial_position: [0, -1.5, 0] }
  - { name: cf2, uri: radio://0/80/2M/E7E7E7E702, initial_position: [0, -0.5, 0] }
  - { name: cf3, uri: radio://1/90/2M/E7E7E7E703, initial_position: [0, 0.5, 0] }
  - { name: cf4, uri: radio://1/90/2M/E7E7E7E704, initial_position: [0, 1.5, 0] }
formation: { shape: polygon, side: 1.5, d_max: 1.5, d_min: 0.5 }
trajectory:
  max_speed: 0.5
  waypoints: [[0, 0, 1], [6, 0, 1]]
mission:
  min_drones: 2
)";

std::vector<std::string> state_path(const json& events) {
  std::vector<std::string> s;
  for (const auto& e : events) {
    if (e["kind"] == "state") {
      if (s.empty()) s.push_back(e["from"]);
      s.push_back(e["to"]);
    }
  }
  return s;
}

std::size_t count_events(const json& events, const std::string& kind,
                         const std::function<bool(const json&)>& also = {}) {
  return static_cast<std::size_t>(std::count_if(events.begin(), events.end(), [&](const json& e) {
    return e["kind"] == kind && (!also || also(e));
  }));
}

// Drives a station tick by tick as StationLoop does on the simulated clock; commands go in
// between ticks.
struct Driver {
  explicit Driver(const config::FlightConfig& c) : cfg(c), st(make_station(cfg)) {
    st->set_event_sink([this](const json& e) { events.push_back(e); });
    st->start();
  }
  config::FlightConfig cfg;
  std::unique_ptr<daemon::Station> st;
  std::vector<json> events;
  std::int64_t k = 0;

  double t() const { return st->mission_time(st->clock().now()); }
  void tick() {
    const Nanos deadline = st->epoch() + from_seconds(st->period_s()) * k;
    st->advance_to(deadline);
    st->tick(deadline, deadline);
    ++k;
  }
  bool run_until(const std::function<bool()>& done, double max_s,
                 const std::function<void()>& each = {}) {
    const double end = t() + max_s;
    while (t() < end) {
      tick();
      if (each) each();
      if (done()) return true;
    }
    return false;
  }
  void run_for(double s) {
    run_until([] { return false; }, s);
  }
  bool run_until_state(MissionState s, double max_s) {
    return run_until([&] { return st->mission().state() == s; }, max_s);
  }
  bool settled() const { return !st->mission().reshaping(t()); }

  Result<json, daemon::CommandError> cmd(const std::string& name,
                                         const json& body = json::object()) {
    return st->command(name, body, daemon::CommandOrigin{"test"});
  }
  std::string code(const std::string& name, const json& body = json::object()) {
    auto r = cmd(name, body);
    return r ? std::string("ok") : r.error().code;
  }

  void to_state(const std::string& c, MissionState s, double max_s) {
    auto r = cmd(c);
    REQUIRE_MESSAGE(r.has_value(), (r ? std::string() : r.error().message));
    REQUIRE(run_until_state(s, max_s));
  }
  void to_flying() {
    REQUIRE(run_until_state(MissionState::ready, 5.0));
    to_state("takeoff", MissionState::hovering, 10.0);
    to_state("assemble", MissionState::holding, 20.0);
    auto r = cmd("go");
    REQUIRE(r.has_value());
    REQUIRE(st->mission().state() == MissionState::flying);
  }

  std::size_t count(const std::string& kind,
                    const std::function<bool(const json&)>& also = {}) const {
    return count_events(json(events), kind, also);
  }
  formation::Vec3 reference(std::size_t i) const {
    const json s = st->status();
    const auto& r = s["drones"][i]["reference"];
    return {r[0].get<double>(), r[1].get<double>(), r[2].get<double>()};
  }
};

}  // namespace

TEST_SUITE("station") {
  TEST_CASE("a scripted flight on the mock radio completes") {
    const auto cfg = load_ok(kThree);
    const auto r = fly_script(cfg);
    CHECK(r.code == 0);
    CHECK_FALSE(r.script_failed);
    CHECK(r.station->flight_completed());
    CHECK(r.station->mission().state() == MissionState::landed);
    const json& rep = r.report;
    CHECK(rep["completed"] == true);
    CHECK(rep["final_state"] == "landed");
    CHECK(rep["setpoint"] == "full_state");
    REQUIRE(rep["metrics"]["drones"].size() == 3);
    for (const auto& d : rep["metrics"]["drones"]) {
      CAPTURE(d.dump());
      REQUIRE(d["reference_error"].is_object());
      CHECK(d["reference_error"]["n"].get<int>() > 100);
      CHECK(d["reference_error"]["mean"].get<double>() < 0.05);
      CHECK(d["cohesion"]["mean"].get<double>() == doctest::Approx(1.0).epsilon(0.05).scale(0));
    }
    REQUIRE(rep["metrics"]["min_separation"].is_object());
    CHECK(rep["metrics"]["min_separation"]["distance"].get<double>() >= cfg.formation.limits.d_min);
    CHECK(state_path(rep["events"]) == std::vector<std::string>{"idle", "connecting", "ready",
                                                                "taking_off", "hovering",
                                                                "assembling", "holding", "flying",
                                                                "holding", "landing", "landed"});
    CHECK(rep["reshapes"].empty());
    CHECK(count_events(rep["events"], "landed") == 3);
    for (const auto& l : rep["links"]) {
      CAPTURE(l.dump());
      CHECK(l["ack_rate"].get<double>() > 0.99);
    }
  }

  TEST_CASE("a drone going dead mid-flight: a reshape record, and the others finish") {
    auto cfg = load_ok(kThree, {{"mission.script",
                                 "[takeoff, assemble, go, {do: fault, after_s: 3.0, drone: cf2, "
                                 "fault: dead}, land]"}});
    const auto r = fly_script(cfg);
    CHECK(r.code == 0);
    CHECK_FALSE(r.script_failed);
    CHECK(r.station->flight_completed());
    const json& rep = r.report;
    REQUIRE(rep["reshapes"].size() == 1);
    const json& rs = rep["reshapes"][0];
    CAPTURE(rs.dump());
    CHECK(rs["drone"] == "cf2");
    REQUIRE(rs["fault_t"].is_number());
    REQUIRE(rs["completed_t"].is_number());
    const double fault_t = rs["fault_t"], detected_t = rs["detected_t"],
                 completed_t = rs["completed_t"];
    CHECK(std::abs(detected_t - fault_t - cfg.health.lost_after_s) <= 0.05);
    CHECK(completed_t - fault_t <= 2.0);
    CHECK(completed_t > detected_t);
    CHECK(rs["planned_s"].get<double>() > 0.0);
    CHECK(rep["metrics"]["min_separation"]["distance"].get<double>() >= cfg.formation.limits.d_min);
    // cf1 and cf3 landed; cf2 was lost and never came back.
    CHECK(count_events(rep["events"], "landed") == 2);
    CHECK(count_events(rep["events"], "lost", [](const json& e) { return e["drone"] == "cf2"; }) ==
          1);
    CHECK(r.station->mission().role(1) == DroneRole::lost);
    const auto path = state_path(rep["events"]);
    CHECK(path.back() == "landed");
  }

  TEST_CASE("a weaker signal is not the fault a reshape is timed from") {
    // cf2's signal drops 1.5 s before it goes dead: the reshape's clock starts at the death.
    auto cfg = load_ok(kThree, {{"mission.script",
                                 "[takeoff, assemble, go, {do: fault, after_s: 1.5, drone: cf2, "
                                 "fault: signal, value: -70}, {do: fault, after_s: 1.5, drone: "
                                 "cf2, fault: dead}, land]"}});
    const auto r = fly_script(cfg);
    CHECK(r.code == 0);
    REQUIRE(r.report["reshapes"].size() == 1);
    const json& rs = r.report["reshapes"][0];
    CAPTURE(rs.dump());
    const double fault_t = rs["fault_t"], detected_t = rs["detected_t"];
    CHECK(std::abs(detected_t - fault_t - cfg.health.lost_after_s) <= 0.05);
  }

  TEST_CASE("a drone that never answers at start-up is left out; the others fly") {
    auto cfg = load_ok(kThree, {{"mission.connect_timeout_s", "1.0"}});
    const auto r = fly_script(cfg, [](daemon::Station& s) {
      auto f = s.command("sim.fault", {{"drone", "cf3"}, {"fault", "dead"}},
                         daemon::CommandOrigin{"test"});
      REQUIRE(f.has_value());
    });
    CHECK(r.code == 0);
    CHECK(r.station->flight_completed());
    CHECK(r.station->mission().role(2) == DroneRole::absent);
    const json& ev = r.report["events"];
    CHECK(count_events(ev, "absent", [](const json& e) { return e["drone"] == "cf3"; }) == 1);
    CHECK(count_events(ev, "landed") == 2);
    CHECK(r.report["reshapes"].empty());
    // Connecting took the whole timeout.
    for (const auto& e : ev) {
      if (e["kind"] == "state" && e["to"] == "ready") {
        CHECK(e["t"].get<double>() == doctest::Approx(1.0).epsilon(0.02).scale(0));
      }
    }
  }

  TEST_CASE("firmware_params: written and read back at connect, listed in the report") {
    // Top level for all, cf2 its own; stabilizer.controller 2 is the full-state default.
    auto cfg = load_ok(kThree, {{"firmware_params", "{ctrlMel.kp_xy: 0.5}"},
                                {"drones[1].firmware_params", "{locSrv.extPosStdDev: 0.001}"}});
    Driver d(cfg);
    REQUIRE(d.run_until_state(MissionState::ready, 2.0));
    // Every drone answered and verified well before the 3 s connect timeout.
    CHECK(d.t() < 1.0);
    const json status = d.st->status();
    for (const auto& dr : status["drones"]) {
      CAPTURE(dr.dump());
      CHECK(dr["params"] == "verified");
      CHECK(dr["warnings"].empty());
      CHECK_FALSE(dr.contains("refusal"));
    }
    const json rep = d.st->report()["firmware_params"];
    REQUIRE(rep.size() == 3);
    // By hand: 0.5 and 2 are exact; 0.001 as a float32 is 0x3A83126F = 0.001000000047497451.
    const json kp = {{"name", "ctrlMel.kp_xy"}, {"value", 0.5},   {"source", "all"},
                     {"type", "float32"},       {"written", 0.5}, {"read_back", 0.5},
                     {"verified", true}};
    const json mellinger = {{"name", "stabilizer.controller"},
                            {"value", 2.0},
                            {"source", "full_state_default"},
                            {"type", "uint8"},
                            {"written", 2.0},
                            {"read_back", 2.0},
                            {"verified", true}};
    const json std_dev = {{"name", "locSrv.extPosStdDev"},
                          {"value", 0.001},
                          {"source", "drone"},
                          {"type", "float32"},
                          {"written", 0.0010000000474974513},
                          {"read_back", 0.0010000000474974513},
                          {"verified", true}};
    CHECK(rep[0] == json{{"drone", "cf1"},
                         {"state", "verified"},
                         {"params", {kp, mellinger}},
                         {"warnings", json::array()},
                         {"refusal", nullptr}});
    CHECK(rep[1]["params"] == json{kp, std_dev, mellinger});
    CHECK(rep[2]["params"] == json{kp, mellinger});
    CHECK(d.count("refused") == 0);
    CHECK(d.count("controller_warning") == 0);
  }

  TEST_CASE("initial_yaw: the Kalman filter's initial heading, and its re-init, at connect") {
    // cf2 set down facing +y (90 degrees): kalman.initialYaw = pi/2 (as a float32,
    // 0x3FC90FDB = 1.5707963705062866), then kalman.resetEstimation = 1, which the firmware
    // clears once its Kalman task has re-initialised: it reads back 0 and verifies.
    auto cfg = load_ok(kThree, {{"drones[1].initial_yaw", "90"}});
    Driver d(cfg);
    REQUIRE(d.run_until_state(MissionState::ready, 2.0));
    const json rep = d.st->report()["firmware_params"];
    CAPTURE(rep.dump());
    CHECK(rep[1]["state"] == "verified");
    const json params = rep[1]["params"];
    REQUIRE(params.size() == 3);
    CHECK(params[1]["name"] == "kalman.initialYaw");
    CHECK(params[1]["source"] == "initial_yaw");
    CHECK(params[1]["read_back"].get<double>() == 1.5707963705062866);
    CHECK(params[2]["name"] == "kalman.resetEstimation");
    CHECK(params[2]["written"] == 1.0);
    CHECK(params[2]["read_back"] == 0.0);
    CHECK(params[2]["verified"] == true);
    // The others keep the filter's default (nothing written for them).
    CHECK(rep[0]["params"].size() == 1);
    CHECK(rep[2]["params"].size() == 1);
  }

  TEST_CASE("firmware_params: position setpoints write nothing unless asked") {
    Driver d(load_ok(kThree, {{"stream.setpoint", "position"}}));
    REQUIRE(d.run_until_state(MissionState::ready, 2.0));
    // The status held: a range-for over a temporary's member would outlive it.
    const json status = d.st->status();
    for (const auto& dr : status["drones"]) CHECK(dr["params"] == "none");
    CHECK(d.st->report()["firmware_params"][0]["params"].empty());
  }

  TEST_CASE("firmware_params: an unknown name refuses only that drone; the others fly") {
    // cf3: third in the list, the first drone of the second dongle.
    auto cfg = load_ok(kTwoRadios, {{"drones[2].firmware_params", "{ctrlMel.kp_xyz: 0.5}"}});
    Driver d(cfg);
    REQUIRE(d.run_until_state(MissionState::ready, 5.0));
    CHECK(d.t() < 1.0);  // refused once the whole TOC was read, not at the timeout
    const std::string reason =
        "firmware_params: the drone's param TOC has no ctrlMel.kp_xyz (18 parameters)";
    CHECK(d.st->mission().role(2) == DroneRole::refused);
    REQUIRE(d.count("refused") == 1);
    CHECK(d.count("refused", [&](const json& e) {
      return e["drone"] == "cf3" && e["detail"] == reason + "; left out";
    }) == 1);
    CHECK(d.count("absent") == 0);
    const json status = d.st->status();
    CHECK(status["drones"][2]["params"] == "refused");
    CHECK(status["drones"][2]["refusal"] == reason);
    CHECK(status["drones"][2]["role"] == "refused");
    for (std::size_t i : {0u, 1u, 3u}) CHECK(status["drones"][i]["params"] == "verified");
    CHECK(d.st->report()["firmware_params"][2]["refusal"] == reason);
    // It cannot be attached; the other three take off, form and fly.
    CHECK(d.code("attach", {{"drone", "cf3"}}) == "invalid_state");
    d.to_state("takeoff", MissionState::hovering, 10.0);
    d.to_state("assemble", MissionState::holding, 20.0);
    CHECK(d.st->mission().members().size() == 3);
    REQUIRE(d.cmd("go").has_value());
    d.run_for(3.0);
    for (std::size_t i : {0u, 1u, 3u}) CHECK(d.st->mission().role(i) == DroneRole::member);
    CHECK(d.st->mission().role(2) == DroneRole::refused);
    CHECK(d.st->status()["drones"][2]["position"][2].get<double>() < 0.05);  // on the ground
  }

  TEST_CASE("firmware_params: a value the drone does not keep or cannot take refuses it") {
    struct Case {
      const char* legend;
      const char* params;
      const char* reason;
    };
    const Case cases[] = {
        // controllerInit ignores a type beyond the last: the PID stays.
        {"a read-back mismatch", "{stabilizer.controller: 7}",
         "firmware_params: stabilizer.controller: wrote 7, read back 1"},
        {"1.5 for a uint8", "{stabilizer.estimator: 1.5}",
         "firmware_params: stabilizer.estimator: 1.5 is not a whole number (the parameter is "
         "uint8)"},
        {"300 for a uint8", "{hlCommander.groupmask: 300}",
         "firmware_params: hlCommander.groupmask: 300 is out of range for uint8 [0, 255]"},
        {"a read-only parameter", "{firmware.revision0: 1}",
         "firmware_params: firmware.revision0: read-only on the drone"},
    };
    for (const auto& c : cases) {
      CAPTURE(c.legend);
      Driver d(load_ok(kThree, {{"drones[1].firmware_params", c.params}}));
      REQUIRE(d.run_until_state(MissionState::ready, 5.0));
      CHECK(d.st->mission().role(1) == DroneRole::refused);
      CHECK(d.st->status()["drones"][1]["refusal"] == c.reason);
      CHECK(d.count("refused", [](const json& e) { return e["drone"] == "cf2"; }) == 1);
      CHECK(d.st->mission().role(0) == DroneRole::ground);
      CHECK(d.st->mission().role(2) == DroneRole::ground);
    }
  }

  TEST_CASE("firmware_params: full state streamed to a PID warns once per drone, and flies") {
    // 0 is auto select: the firmware reads back the PID it chose (1), which verifies it.
    for (const char* controller : {"1", "0"}) {
      CAPTURE(controller);
      Driver d(load_ok(kThree, {{"firmware_params.stabilizer.controller", controller}}));
      REQUIRE(d.run_until_state(MissionState::ready, 2.0));
      d.run_for(1.0);
      CHECK(d.count("refused") == 0);
      for (const char* name : {"cf1", "cf2", "cf3"}) {
        CHECK(d.count("controller_warning", [&](const json& e) {
          return e["drone"] == name &&
                 e["detail"] ==
                     "full-state setpoints to the PID controller (stabilizer.controller = 1): it "
                     "ignores their velocity and acceleration; 2 (Mellinger) flies them";
        }) == 1);
      }
      const json status = d.st->status();
      CHECK(status["drones"][0]["warnings"].size() == 1);
      CHECK(d.st->report()["firmware_params"][2]["params"][0]["read_back"] == 1.0);
      d.to_state("takeoff", MissionState::hovering, 10.0);
    }
    // Position setpoints to the PID: as it should be, no warning.
    Driver p(load_ok(
        kThree, {{"stream.setpoint", "position"}, {"firmware_params.stabilizer.controller", "1"}}));
    REQUIRE(p.run_until_state(MissionState::ready, 2.0));
    CHECK(p.count("controller_warning") == 0);
  }

  TEST_CASE("command(): refused commands and their codes") {
    Driver d(load_ok(kThree));
    REQUIRE(d.run_until_state(MissionState::ready, 5.0));
    CHECK(d.code("nonsense") == "unknown_command");
    CHECK(d.code("assemble") == "invalid_state");
    CHECK(d.code("go") == "invalid_state");
    CHECK(d.code("takeoff") == "ok");
    CHECK(d.code("takeoff") == "invalid_state");
    CHECK(d.code("attach", json::object()) == "bad_request");
    CHECK(d.code("detach", {{"drone", 5}}) == "bad_request");
    CHECK(d.code("detach", {{"drone", "nope"}}) == "not_found");
    CHECK(d.code("land", {{"drone", "nope"}}) == "not_found");
    CHECK(d.code("estop", {{"drone", "nope"}}) == "not_found");
    CHECK(d.code("land", {{"drone", true}}) == "bad_request");
    CHECK(d.code("formation", json::object()) == "bad_request");
    CHECK(d.code("formation", {{"shape", 3}}) == "bad_request");
    CHECK(d.code("formation", {{"shape", {{"spacing", 1.0}}}}) == "bad_request");
    CHECK(d.code("formation", {{"shape", {{"type", "blob"}}}}) == "bad_request");
    CHECK(d.code("formation", {{"shape", {{"type", "line"}, {"d_min", 0.1}}}}) == "bad_request");
    CHECK(d.code("formation", {{"shape", {{"type", "line"}, {"spacing", "wide"}}}}) ==
          "bad_request");
    // Below d_min: refused, by the shape's check (bad_request) or the mission's (infeasible).
    const std::string too_close =
        d.code("formation", {{"shape", {{"type", "line"}, {"spacing", 0.2}}}});
    CHECK((too_close == "bad_request" || too_close == "infeasible"));
    CHECK(d.code("sim.fault", {{"drone", "nope"}, {"fault", "dead"}}) == "not_found");
    CHECK(d.code("sim.fault", {{"fault", "xyz"}, {"drone", "cf1"}}) == "bad_request");
    CHECK(d.code("sim.fault", {{"drone", "cf1"}}) == "bad_request");
    CHECK(d.code("sim.fault", {{"fault", "dead"}}) == "bad_request");
    CHECK(d.code("sim.fault", {{"fault", "loss"}, {"drone", "cf1"}, {"value", 2.0}}) ==
          "bad_request");
    CHECK(d.code("sim.fault", {{"fault", "loss"}, {"drone", "cf1"}, {"value", "x"}}) ==
          "bad_request");
    CHECK(d.code("sim.fault", {{"radio", 7}, {"fault", "unplug"}}) == "not_found");
    CHECK(d.code("sim.fault", {{"radio", "0"}, {"fault", "unplug"}}) == "bad_request");
    CHECK(d.code("sim.fault", {{"radio", 0}, {"fault", "dead"}}) == "bad_request");
    CHECK(d.code("go", {{"trajectory", 5}}) == "bad_request");
    // None of them did anything: the take-off goes on.
    CHECK(d.st->mission().state() == MissionState::taking_off);
    REQUIRE(d.run_until_state(MissionState::hovering, 10.0));
    CHECK(d.code("go") == "invalid_state");  // assemble first
    const auto ok = d.cmd("assemble");
    REQUIRE(ok.has_value());
    CHECK((*ok)["state"] == "assembling");
    CHECK((*ok)["message"].is_string());
    CHECK(d.count("fault") == 0);
  }

  TEST_CASE("status() has the state, the VC, the stream and every drone") {
    Driver d(load_ok(kThree));
    d.to_flying();
    d.run_for(2.0);
    const json s = d.st->status();
    CAPTURE(s.dump());
    CHECK(s["state"] == "flying");
    REQUIRE(s["vc"].is_object());
    CHECK(s["vc"]["position"].size() == 3);
    CHECK(s["vc"]["velocity"].size() == 3);
    CHECK(s["vc"]["progress"].get<double>() > 0.0);
    CHECK(s["vc"]["progress"].get<double>() < 1.0);
    REQUIRE(s["stream"]["lateness_ms"].is_object());
    CHECK(s["stream"]["lateness_ms"]["p50"].is_number());
    CHECK(s["stream"]["lateness_ms"]["p99"].is_number());
    CHECK(s["stream"]["lateness_ms"]["max"].is_number());
    CHECK(s["stream"]["ticks"].get<std::uint64_t>() == d.st->ticks());
    REQUIRE(s["drones"].size() == 3);
    const char* names[] = {"cf1", "cf2", "cf3"};
    for (std::size_t i = 0; i < 3; ++i) {
      const auto& dr = s["drones"][i];
      CHECK(dr["name"] == names[i]);
      CHECK(dr["link"] == "ok");
      CHECK(dr["attached"] == true);
      CHECK(dr["role"] == "member");
      REQUIRE(dr["reference"].size() == 3);
      CHECK(dr["reference"][2].get<double>() == doctest::Approx(1.0).epsilon(0.01).scale(0));
      CHECK(dr["ack_rate"].get<double>() > 0.95);
      CHECK(dr["position"].is_array());
    }
    // status as a command is the same object.
    auto viacmd = d.cmd("status");
    REQUIRE(viacmd.has_value());
    CHECK((*viacmd)["state"] == "flying");
    CHECK((*viacmd)["drones"].size() == 3);
  }

  TEST_CASE("a formation command in flight: the drones end up in a line 1 m apart") {
    Driver d(load_ok(kThree, {{"trajectory.waypoints", "[[0, 0, 1], [8, 0, 1]]"}}));
    d.to_flying();
    d.run_for(2.0);
    const auto r = d.cmd("formation", {{"shape", {{"type", "line"}, {"spacing", 1.0}}}});
    REQUIRE_MESSAGE(r.has_value(), (r ? std::string() : r.error().message));
    CHECK(d.st->mission().shape().kind == formation::ShapeKind::line);
    CHECK(d.st->mission().reshaping(d.t()));
    REQUIRE(d.run_until([&] { return d.settled(); }, 10.0));
    d.run_for(0.5);
    REQUIRE(d.st->mission().state() == MissionState::flying);
    std::vector<formation::Vec3> p;
    for (std::size_t i = 0; i < 3; ++i) p.push_back(d.reference(i));
    // All at the same x (across the heading, +x), y 1 m apart, same height.
    std::sort(p.begin(), p.end(), [](const auto& a, const auto& b) { return a.y() < b.y(); });
    for (std::size_t i = 0; i < 3; ++i) {
      CHECK(p[i].x() == doctest::Approx(p[0].x()).epsilon(1e-3));
      CHECK(p[i].z() == doctest::Approx(1.0).epsilon(1e-3));
    }
    CHECK(p[1].y() - p[0].y() == doctest::Approx(1.0).epsilon(1e-3));
    CHECK(p[2].y() - p[1].y() == doctest::Approx(1.0).epsilon(1e-3));
    CHECK((p[2] - p[0]).norm() == doctest::Approx(2.0).epsilon(1e-3));
    REQUIRE(d.run_until_state(MissionState::holding, 30.0));
    d.to_state("land", MissionState::landed, 90.0);  // home: back to the pads first
    CHECK(d.st->flight_completed());
  }

  TEST_CASE("go with a new trajectory from where the VC stopped") {
    Driver d(load_ok(kThree));
    d.to_flying();
    CHECK(d.code(
              "go",
              {{"trajectory",
                {{"waypoints", json::array({json::array({4, 0, 1}), json::array({4, 2, 1})})}}}}) ==
          "invalid_state");  // the VC is moving
    REQUIRE(d.run_until_state(MissionState::holding, 30.0));
    CHECK(d.code("go") == "invalid_state");  // finished: a new one is needed
    CHECK(d.code("go", {{"trajectory", {{"waypoints", "nowhere"}}}}) == "bad_request");
    const auto r = d.cmd(
        "go", {{"trajectory",
                {{"waypoints", json::array({json::array({4, 0, 1}), json::array({4, 2, 1})})}}}});
    REQUIRE_MESSAGE(r.has_value(), (r ? std::string() : r.error().message));
    CHECK(d.st->mission().state() == MissionState::flying);
    REQUIRE(d.run_until_state(MissionState::holding, 30.0));
    const json s = d.st->status();
    CHECK(s["vc"]["position"][0].get<double>() == doctest::Approx(4.0).epsilon(1e-3));
    CHECK(s["vc"]["position"][1].get<double>() == doctest::Approx(2.0).epsilon(1e-3));
    d.to_state("land", MissionState::landed, 90.0);  // home: back to the pads first
    CHECK(d.st->flight_completed());
  }

  TEST_CASE("estop of every drone in flight: emergency, the flight did not complete") {
    Driver d(load_ok(kThree));
    d.to_flying();
    d.run_for(1.0);
    const auto r = d.cmd("estop");
    REQUIRE(r.has_value());
    CHECK((*r)["state"] == "emergency");
    d.run_for(0.5);
    CHECK(d.st->mission().state() == MissionState::emergency);
    for (std::size_t i = 0; i < 3; ++i) CHECK(d.st->mission().role(i) == DroneRole::estopped);
    CHECK_FALSE(d.st->flight_completed());
    CHECK(d.count("estop") >= 1);
    CHECK(d.code("takeoff") == "invalid_state");
    CHECK(d.st->report()["completed"] == false);
  }

  TEST_CASE("a refused script step ends the script: what flies lands, the run fails") {
    // go before assemble: refused at run time (assemble first).
    auto cfg = load_ok(kThree, {{"mission.script", "[takeoff, go, assemble]"}});
    const auto r = fly_script(cfg);
    CHECK(r.code != 0);
    CHECK(r.script_failed);
    CHECK(r.script_error.find("invalid_state") != std::string::npos);
    CHECK(r.station->mission().state() == MissionState::landed);
    const auto path = state_path(r.report["events"]);
    CHECK(std::find(path.begin(), path.end(), "assembling") == path.end());
    CHECK(path.back() == "landed");
  }

  // Was a bug: status() and "link" events spelled the health "OK" / "LOST" (crtp's log
  // spelling); docs/control-protocol.md has "ok", "degraded", "lost".
  TEST_CASE("link health is spelled as the control protocol documents") {
    Driver d(load_ok(kThree));
    d.to_flying();
    d.run_for(1.0);
    CHECK(d.st->status()["drones"][0]["link"] == "ok");
    REQUIRE(d.cmd("sim.fault", {{"drone", "cf2"}, {"fault", "dead"}}).has_value());
    d.run_for(1.0);
    CHECK(d.count("link", [](const json& e) { return e["drone"] == "cf2" && e["to"] == "lost"; }) ==
          1);
  }

  // Was a bug: the shape was checked for the configured number of drones (3), so a 1.5 m
  // line, feasible for the 2 that fly on (+-0.75 m within d_max 1.0), was a bad_request.
  TEST_CASE("a formation command is checked for the drones that fly, not the configured number") {
    Driver d(load_ok(kThree, {{"trajectory.waypoints", "[[0, 0, 1], [8, 0, 1]]"}}));
    d.to_flying();
    d.run_for(1.0);
    REQUIRE(d.cmd("sim.fault", {{"drone", "cf2"}, {"fault", "dead"}}).has_value());
    REQUIRE(d.run_until([&] { return d.st->mission().members().size() == 2 && d.settled(); }, 5.0));
    const auto r = d.cmd("formation", {{"shape", {{"type", "line"}, {"spacing", 1.5}}}});
    REQUIRE_MESSAGE(r.has_value(), (r ? std::string() : r.error().code + ": " + r.error().message));
    REQUIRE(d.run_until([&] { return d.settled(); }, 10.0));
    d.tick();
    CHECK((d.reference(0) - d.reference(2)).norm() == doctest::Approx(1.5).epsilon(1e-3));
  }

  // Was a bug: two members lost in one tick (a dongle unplugged under cf1 and cf2) left both
  // records with the first plan's duration (3 drones, 0.877 s), which the second (2 drones,
  // 1.168 s) replaced at once.
  TEST_CASE("reshape records carry the duration of the reshape that ran") {
    Driver d(load_ok(kTwoRadios));
    d.to_flying();
    d.run_for(2.0);
    REQUIRE(d.cmd("sim.fault", {{"radio", 0}, {"fault", "unplug"}}).has_value());
    REQUIRE(d.run_until([&] { return d.st->reshapes().size() == 2 && d.settled(); }, 5.0));
    d.tick();
    for (const auto& rec : d.st->reshapes()) {
      CAPTURE(rec.drone);
      REQUIRE(rec.completed_t > 0.0);
      // It begins kPlanAhead_s after the loss (planned meanwhile), at a tick.
      CHECK(rec.planned_s + daemon::Mission::kPlanAhead_s ==
            doctest::Approx(rec.completed_t - rec.detected_t).epsilon(0.02));
    }
  }

  TEST_CASE(
      "a drone killed mid-flight: the members settle on their new slots within bounds "
      "from the plan") {
    Driver d(load_ok(kThree));
    d.to_flying();
    d.run_for(2.0);
    REQUIRE(d.cmd("sim.fault", {{"drone", "cf2"}, {"fault", "dead"}}).has_value());
    const double fault_t = d.t();
    // Every tick: how far the members' references are from the slots they head for (in the
    // VC frame, the offset from the VC; the end offsets are known once the reshape ended).
    struct Tick {
      double t;
      std::vector<formation::Vec3> offsets;
    };
    std::vector<Tick> ticks;
    const auto record = [&] {
      const json s = d.st->status();
      if (d.st->reshapes().empty() || !d.st->reshapes()[0].settle.tracking) return;
      const auto& vc = s["vc"];
      const double yaw = formation::deg2rad(vc["yaw_deg"].get<double>());
      const formation::Vec3 c(vc["position"][0].get<double>(), vc["position"][1].get<double>(),
                              vc["position"][2].get<double>());
      Tick tk{d.t(), {}};
      for (std::size_t i : {std::size_t{0}, std::size_t{2}}) {
        const formation::Vec3 w = d.reference(i) - c;
        tk.offsets.push_back({std::cos(yaw) * w.x() + std::sin(yaw) * w.y(),
                              -std::sin(yaw) * w.x() + std::cos(yaw) * w.y(), w.z()});
      }
      ticks.push_back(std::move(tk));
    };
    bool shown_before_settled = false;
    REQUIRE(d.run_until(
        [&] {
          const json r = d.st->status()["reshape"];
          if (r.is_object() && r["completed_t"].is_null() && !r["settled_0_10_s"].is_null()) {
            shown_before_settled = true;  // possible: within 0.10 m before the plan's end
          }
          return d.st->reshapes().size() == 1 && d.st->reshapes()[0].completed_t > 0.0;
        },
        5.0, record));
    d.run_for(2.0);  // confirmed (kSettleConfirm_s) and still in formation
    const json live = d.st->status()["reshape"];
    CAPTURE(live.dump());
    CHECK(live["drone"] == "cf2");
    CHECK(live["position_source"] == "simulated truth");
    CHECK(live["settled_0_10_s"].is_number());
    CHECK(live["settled_0_05_s"].is_number());
    CHECK(live["settle_final"] == false);
    CHECK(d.count("reshape_settled", [](const json& e) { return e["tolerance"] == 0.10; }) == 1);
    CHECK(d.count("reshape_settled", [](const json& e) { return e["tolerance"] == 0.05; }) == 1);
    REQUIRE(d.cmd("land").has_value());
    REQUIRE(d.run_until_state(MissionState::landed, 20.0));

    const json rep = d.st->report();
    REQUIRE(rep["reshapes"].size() == 1);
    const json& rs = rep["reshapes"][0];
    CAPTURE(rs.dump());
    CHECK(rs["fault_t"].get<double>() == doctest::Approx(fault_t));
    CHECK(rs["settle_final"] == true);
    CHECK(rs["settled_reason"].is_null());
    REQUIRE(rs["settled_0_10_s"].is_number());
    REQUIRE(rs["settled_0_05_s"].is_number());
    const double s10 = rs["settled_0_10_s"], s05 = rs["settled_0_05_s"];
    const double completed = rs["completed_t"].get<double>() - fault_t;
    // Bounds from the plan. e: how far a member may be from its reference during the
    // reshape; the steady error is about 0.015 m and the issue's floor 0.05 m, so 0.10 m is
    // generous. Lower: a member is within d of its slot only when its reference is within
    // d + e (triangle inequality). Upper: from the plan's end the reference stands on the
    // slot; what is left is the cascade's own settling, well under 1 s from a few
    // centimetres at the cf2's gains.
    constexpr double e = 0.10, kControllerSettle_s = 1.0;
    CHECK(s10 <= completed + kControllerSettle_s);
    CHECK(s05 <= completed + kControllerSettle_s);
    CHECK(s05 >= s10);
    const std::vector<formation::Vec3>& end = ticks.back().offsets;
    const auto reference_within = [&](double tol) {
      double since = ticks.front().t;
      for (const auto& tk : ticks) {
        double far = 0.0;
        for (std::size_t m = 0; m < end.size(); ++m) {
          far = std::max(far, (tk.offsets[m] - end[m]).norm());
        }
        if (far > tol) since = tk.t + d.st->period_s();
      }
      return since - fault_t;
    };
    CHECK(s10 >= reference_within(0.10 + e) - 1e-9);
    CHECK(s05 >= reference_within(0.05 + e) - 1e-9);
    // And never before the reshape began (its slots did not exist).
    CHECK(s10 >= rs["detection_s"].get<double>() + daemon::Mission::kPlanAhead_s - 1e-9);
    MESSAGE("settled 0.10 m ", s10, " s, 0.05 m ", s05, " s, planned end ", completed,
            " s after the fault; reference within 0.10+e ", reference_within(0.10 + e),
            " s; shown before the plan's end: ", shown_before_settled);
  }

  TEST_CASE("a second loss during the reshape: the first never settled, null with the reason") {
    Driver d(load_ok(kTwoRadios));
    d.to_flying();
    d.run_for(2.0);
    REQUIRE(d.cmd("sim.fault", {{"drone", "cf3"}, {"fault", "dead"}}).has_value());
    REQUIRE(d.run_until(
        [&] { return d.st->reshapes().size() == 1 && d.st->reshapes()[0].settle.tracking; }, 2.0));
    // cf2 dies as the reshape begins; it is detected (lost_after_s) before the plan's end.
    REQUIRE(d.st->reshapes()[0].planned_s > d.cfg.health.lost_after_s + 0.2);
    REQUIRE(d.cmd("sim.fault", {{"drone", "cf2"}, {"fault", "dead"}}).has_value());
    REQUIRE(d.run_until([&] { return d.st->reshapes().size() == 2; }, 2.0));
    CHECK(d.st->reshapes()[0].completed_t < 0.0);
    REQUIRE(d.run_until([&] { return d.st->reshapes()[1].completed_t > 0.0; }, 8.0));
    d.run_for(1.0);
    REQUIRE(d.cmd("land").has_value());
    REQUIRE(d.run_until_state(MissionState::landed, 20.0));
    const json rep = d.st->report();
    REQUIRE(rep["reshapes"].size() == 2);
    const json& first = rep["reshapes"][0];
    CAPTURE(first.dump());
    CHECK(first["settled_0_10_s"].is_null());
    CHECK(first["settled_0_05_s"].is_null());
    CHECK(first["settle_final"] == true);
    REQUIRE(first["settled_reason"].is_string());
    CHECK(first["settled_reason"].get<std::string>().find(
              "cf2 lost before every member stayed within 0.10 m of its slot") == 0);
    // The second reshape, over the two left, did settle.
    const json& second = rep["reshapes"][1];
    CAPTURE(second.dump());
    CHECK(second["settled_0_10_s"].is_number());
    CHECK(second["settled_reason"].is_null());
    std::ostringstream table;
    daemon::print_report_table(table, rep);
    CHECK(table.str().find("members never within 0.10 m of their slots") != std::string::npos);
  }

  TEST_CASE(
      "a dongle unplugged in flight: its drones are lost, the others fly on; replugged, "
      "they are landed, not rejoined") {
    Driver d(load_ok(kTwoRadios));
    d.to_flying();
    d.run_for(2.0);
    REQUIRE(d.st->mission().members().size() == 4);
    const auto u = d.cmd("sim.fault", {{"radio", 0}, {"fault", "unplug"}});
    REQUIRE_MESSAGE(u.has_value(), (u ? std::string() : u.error().message));
    const double t_unplug = d.t();
    REQUIRE(d.run_until(
        [&] {
          return d.st->mission().role(0) == DroneRole::lost &&
                 d.st->mission().role(1) == DroneRole::lost;
        },
        2.0));
    CHECK(d.t() - t_unplug <= d.cfg.health.lost_after_s + 0.1);
    CHECK(d.st->mission().state() == MissionState::flying);
    CHECK(d.st->mission().members() == std::vector<std::size_t>{2, 3});
    CHECK(d.count("radio", [](const json& e) { return e["radio"] == 0; }) >= 1);
    REQUIRE(d.st->reshapes().size() == 2);
    CHECK(d.st->reshapes()[0].fault_t == doctest::Approx(t_unplug));
    REQUIRE(d.run_until([&] { return d.settled(); }, 5.0));
    // The two left keep flying the path.
    CHECK(d.st->mission().members() == std::vector<std::size_t>{2, 3});
    CHECK(d.st->mission().state() == MissionState::flying);

    const std::size_t radio_events = d.count("radio");
    const auto p = d.cmd("sim.fault", {{"radio", 0}, {"fault", "replug"}});
    REQUIRE_MESSAGE(p.has_value(), (p ? std::string() : p.error().message));
    bool rejoined = false;
    std::vector<bool> solo(2, false);
    REQUIRE(d.run_until(
        [&] {
          return d.st->mission().role(0) == DroneRole::ground &&
                 d.st->mission().role(1) == DroneRole::ground;
        },
        15.0,
        [&] {
          for (std::size_t i = 0; i < 2; ++i) {
            const auto role = d.st->mission().role(i);
            rejoined = rejoined || role == DroneRole::member;
            solo[i] = solo[i] || role == DroneRole::solo;
          }
        }));
    CHECK_FALSE(rejoined);
    CHECK(solo[0]);
    CHECK(solo[1]);
    CHECK(d.count("radio") > radio_events);
    for (const std::string name : {"cf1", "cf2"}) {
      CAPTURE(name);
      CHECK(d.count("link",
                    [&](const json& e) { return e["drone"] == name && e["from"] == "lost"; }) >= 1);
      CHECK(d.count("link_back", [&](const json& e) { return e["drone"] == name; }) == 1);
      CHECK(d.count("landed", [&](const json& e) { return e["drone"] == name; }) == 1);
    }
    CHECK(d.st->mission().members() == std::vector<std::size_t>{2, 3});
    // The others finish the path and land normally.
    REQUIRE(d.run_until_state(MissionState::holding, 30.0));
    d.to_state("land", MissionState::landed, 90.0);  // home: back to the pads first
    CHECK(d.count("landed", [](const json& e) { return e["drone"] == "cf3"; }) == 1);
    CHECK(d.count("landed", [](const json& e) { return e["drone"] == "cf4"; }) == 1);
    CHECK(d.st->flight_completed());
    const json rep = d.st->report();
    CAPTURE(rep["metrics"]["min_separation"].dump());
    CHECK(rep["metrics"]["min_separation"]["distance"].get<double>() >= 0.5);
  }
}

namespace {

// Six drones, two on each of three mock radios (their link ids are 0 and 1 on every
// dongle), a hexagon of side 1.2 flying 12 m along +x.
std::string three_radios(const std::string& channel_of_cf6 = "90") {
  return R"(
radios:
  - { id: 0, driver: mock }
  - { id: 1, driver: mock }
  - { id: 2, driver: mock }
drones:
  - { name: cf1, uri: radio://0/80/2M/E7E7E7E701, initial_position: [0, -2.5, 0] }
  - { name: cf2, uri: radio://0/80/2M/E7E7E7E702, initial_position: [0, -1.5, 0] }
  - { name: cf3, uri: radio://1/85/2M/E7E7E7E703, initial_position: [0, -0.5, 0] }
  - { name: cf4, uri: radio://1/85/2M/E7E7E7E704, initial_position: [0, 0.5, 0] }
  - { name: cf5, uri: radio://2/90/2M/E7E7E7E705, initial_position: [0, 1.5, 0] }
  - { name: cf6, uri: radio://2/)" +
         channel_of_cf6 + R"(/2M/E7E7E7E706, initial_position: [0, 2.5, 0] }
formation: { shape: polygon, side: 1.2, d_max: 1.5, d_min: 0.5 }
trajectory:
  max_speed: 0.5
  waypoints: [[0, 0, 1], [12, 0, 1]]
mission:
  min_drones: 2
)";
}

constexpr std::size_t kSix = 6;

std::vector<double> setpoints_acked(const daemon::Station& st) {
  std::vector<double> n;
  const json report = st.report();
  for (const auto& l : report["links"]) n.push_back(l["setpoints_acked"].get<double>());
  return n;
}

// Runs `d` for `window` s and returns each drone's acked setpoint rate over it (Hz).
std::vector<double> setpoint_rates(Driver& d, double window) {
  const auto before = setpoints_acked(*d.st);
  d.run_for(window);
  const auto after = setpoints_acked(*d.st);
  std::vector<double> rate;
  for (std::size_t i = 0; i < before.size(); ++i) rate.push_back((after[i] - before[i]) / window);
  return rate;
}

}  // namespace

TEST_SUITE("station: identity is (dongle, link)") {
  TEST_CASE("three dongles: a drone killed on each dongle in turn is the only one lost") {
    // The victim is the second drone of its dongle (link id 1 there), so a lookup by link
    // id alone would pin it on cf2 (radio 0's link 1).
    for (const std::size_t victim : {std::size_t{1}, std::size_t{3}, std::size_t{5}}) {
      const std::string name = "cf" + std::to_string(victim + 1);
      CAPTURE(name);
      Driver d(load_ok(three_radios()));
      d.to_flying();
      d.run_for(2.0);
      REQUIRE(d.st->mission().members().size() == kSix);
      REQUIRE(d.cmd("sim.fault", {{"drone", name}, {"fault", "dead"}}).has_value());
      d.run_for(d.cfg.health.lost_after_s + 0.3);
      const double rate_hz = d.cfg.stream.rate_hz;
      const auto rates = setpoint_rates(d, 2.0);
      for (std::size_t i = 0; i < kSix; ++i) {
        CAPTURE(i);
        if (i == victim) {
          CHECK(d.st->mission().role(i) == DroneRole::lost);
          CHECK(d.st->mission().link(i) == crtp::LinkHealth::lost);
        } else {
          CHECK(d.st->mission().role(i) == DroneRole::member);
          CHECK(d.st->mission().link(i) == crtp::LinkHealth::ok);
          CHECK(rates[i] >= 0.9 * rate_hz);
        }
      }
      CHECK(d.count("link", [&](const json& e) { return e["to"] == "lost"; }) == 1);
      CHECK(d.count("link", [&](const json& e) {
        return e["to"] == "lost" && e["drone"] == name &&
               e["radio"] == static_cast<int>(victim / 2);
      }) == 1);
      REQUIRE(d.st->reshapes().size() == 1);
      CHECK(d.st->reshapes()[0].drone == name);
      CHECK(d.st->mission().state() == MissionState::flying);
    }
  }

  TEST_CASE("three dongles: each unplugged in turn loses only its own drones") {
    for (int radio = 0; radio < 3; ++radio) {
      CAPTURE(radio);
      Driver d(load_ok(three_radios()));
      d.to_flying();
      d.run_for(2.0);
      REQUIRE(d.cmd("sim.fault", {{"radio", radio}, {"fault", "unplug"}}).has_value());
      d.run_for(d.cfg.health.lost_after_s + 0.3);
      const auto rates = setpoint_rates(d, 2.0);
      const auto mine = [&](std::size_t i) { return static_cast<int>(i / 2) == radio; };
      for (std::size_t i = 0; i < kSix; ++i) {
        CAPTURE(i);
        CHECK(d.st->mission().role(i) == (mine(i) ? DroneRole::lost : DroneRole::member));
        if (!mine(i)) CHECK(rates[i] >= 0.9 * d.cfg.stream.rate_hz);
      }
      CHECK(d.count("link",
                    [&](const json& e) { return e["to"] == "lost" && e["radio"] != radio; }) == 0);
      CHECK(d.st->mission().state() == MissionState::flying);
    }
  }

  TEST_CASE("three dongles: a channel refused on one dongle leaves out only that drone") {
    // Channel 110 is above the Crazyradio 2.0's 100: the dongle refuses it when it opens.
    // Each dongle in turn: the refused drone is the last one of that dongle.
    for (int radio = 0; radio < 3; ++radio) {
      CAPTURE(radio);
      std::string text = three_radios();
      const std::string uri = "radio://" + std::to_string(radio) + "/";
      const auto first = text.find(uri);
      const auto second = text.find(uri, first + 1);
      REQUIRE(second != std::string::npos);
      const auto slash = second + uri.size();
      text.replace(slash, text.find('/', slash) - slash, "110");
      const std::size_t refused = static_cast<std::size_t>(2 * radio + 1);
      Driver d(load_ok(text));
      REQUIRE(d.run_until_state(MissionState::ready, 5.0));
      for (std::size_t i = 0; i < kSix; ++i) {
        CAPTURE(i);
        CHECK(d.st->mission().link(i) ==
              (i == refused ? crtp::LinkHealth::lost : crtp::LinkHealth::ok));
      }
      d.to_state("takeoff", MissionState::hovering, 10.0);
      for (std::size_t i = 0; i < kSix; ++i) {
        CAPTURE(i);
        CHECK((d.st->mission().role(i) == DroneRole::absent) == (i == refused));
      }
    }
  }
}

namespace {

// A capture's lines addressed to one drone (unicast), in order.
std::vector<json> capture_of(const std::string& path, const std::string& drone) {
  std::ifstream in(path);
  REQUIRE(in.good());
  std::vector<json> out;
  std::string line;
  while (std::getline(in, line)) {
    auto j = json::parse(line);
    if (j.value("link", "") == drone) out.push_back(std::move(j));
  }
  return out;
}

std::vector<int> hex_bytes(const std::string& hex) {
  std::vector<int> b;
  for (std::size_t i = 0; i + 1 < hex.size(); i += 2)
    b.push_back(std::stoi(hex.substr(i, 2), nullptr, 16));
  return b;
}

// CRTP header: port in bits 7-4, safelink bits 3-2, channel in bits 1-0
// (crazyflie-protocol.md §4). Written out here, not taken from the codecs under test.
bool is_packet(const json& line, int port, int channel, std::vector<int> payload) {
  const auto b = hex_bytes(line["tx"]);
  if (b.empty() || (b[0] >> 4) != port || (b[0] & 3) != channel) return false;
  return std::vector<int>(b.begin() + 1, b.end()) == payload;
}
bool is_stop_setpoint(const json& l) {
  return is_packet(l, 7, 0, {0x00});
}  // type 0: stop
// Supervisor 9:1 command 3 (protocol >= 12), or the legacy localization 6:1 type 3.
bool is_estop(const json& l) {
  return is_packet(l, 9, 1, {0x03}) || is_packet(l, 6, 1, {0x03});
}
// A poll (0xFF null packet) or a link echo (port 15) carries nothing for the firmware.
bool carries_data(const json& l) {
  const auto b = hex_bytes(l["tx"]);
  return !(b.size() == 1 && b[0] == 0xFF) && !b.empty() && (b[0] >> 4) != 15;
}

std::string temp_path(const std::string& name) {
  return (std::filesystem::temp_directory_path() /
          (name + "-" + std::to_string(::getpid()) + ".jsonl"))
      .string();
}

}  // namespace

TEST_SUITE("station: every way out stops the motors") {
  TEST_CASE("the end of a script: the last packet every drone gets is an acked stop setpoint") {
    // Two radios, and a drone lost on the second one: it gets the stop too, unacked.
    auto cfg = load_ok(kTwoRadios, {{"mission.script",
                                     "[takeoff, assemble, go, {do: fault, after_s: 2.0, drone: "
                                     "cf4, fault: dead}, land]"}});
    const std::string cap = temp_path("exit-stop");
    const auto r = fly_script(cfg, {}, cap);
    CHECK(r.code == 0);
    REQUIRE(r.report["final_stop"].is_object());
    CHECK(r.report["final_stop"]["kind"] == "stop");
    CHECK(r.report["final_stop"]["acked"] == json({"cf1", "cf2", "cf3"}));
    CHECK(r.report["final_stop"]["not_acked"] == json({"cf4"}));
    CHECK(r.report["final_stop"]["waited_s"].get<double>() <=
          daemon::Station::kFinalStopWait_s + 0.01);
    for (const std::string name : {"cf1", "cf2", "cf3"}) {
      CAPTURE(name);
      const auto lines = capture_of(cap, name);
      std::vector<json> data;
      for (const auto& l : lines) {
        if (carries_data(l)) data.push_back(l);
      }
      REQUIRE_FALSE(data.empty());
      CHECK(is_stop_setpoint(data.back()));
      CHECK(data.back()["acked"] == true);
    }
    // The lost drone is not heard: its link resends what it had in flight (safelink keeps
    // one packet pending until acked), and the stop queued behind it is reported unacked.
    std::filesystem::remove(cap);
  }

  TEST_CASE("a scripted estop: e-stop broadcasts and an acked unicast e-stop before exit") {
    auto cfg = load_ok(kTwoRadios,
                       {{"mission.script", "[takeoff, assemble, go, {do: estop, after_s: 1.5}]"}});
    const std::string cap = temp_path("exit-estop");
    const auto r = fly_script(cfg, {}, cap);
    CHECK(r.code != 0);  // an emergency is no completed flight
    REQUIRE(r.report["final_stop"].is_object());
    CHECK(r.report["final_stop"]["kind"] == "estop");
    CHECK(r.report["final_stop"]["acked"] == json({"cf1", "cf2", "cf3", "cf4"}));
    for (const std::string name : {"cf1", "cf2", "cf3", "cf4"}) {
      CAPTURE(name);
      std::vector<json> data;
      for (const auto& l : capture_of(cap, name)) {
        if (carries_data(l)) data.push_back(l);
      }
      REQUIRE_FALSE(data.empty());
      CHECK(is_estop(data.back()));
      CHECK(data.back()["acked"] == true);
    }
    // Every dongle broadcast it too.
    for (int radio : {0, 1}) {
      CAPTURE(radio);
      std::ifstream in(cap);
      std::string line;
      bool broadcast = false;
      while (std::getline(in, line)) {
        const auto j = json::parse(line);
        broadcast =
            broadcast || (j["radio"] == radio && j.value("link", "") == "broadcast" && is_estop(j));
      }
      CHECK(broadcast);
    }
    std::filesystem::remove(cap);
  }
}

TEST_SUITE("station: the minimum separation counts every drone") {
  TEST_CASE("recomputed from the recording: every drone, lost and landed ones included") {
    // cf3 (radio 1, not first) dies in flight and falls; the report's closest approach must
    // be the closest any two drones came in the recorded truth while one flew, whatever
    // their roles.
    auto cfg = load_ok(kTwoRadios, {{"mission.script",
                                     "[takeoff, assemble, go, {do: fault, after_s: 2.0, drone: "
                                     "cf3, fault: dead}, land]"}});
    const std::string rec = temp_path("separation");
    cfg.recording.path = rec;
    const auto r = fly_script(cfg);
    REQUIRE(r.code == 0);
    std::ifstream in(rec);
    REQUIRE(in.good());
    std::string line;
    std::getline(in, line);  // header
    struct Row {
      std::string role;
      formation::Vec3 p;
    };
    std::map<std::string, std::vector<Row>> ticks;  // t -> drones
    while (std::getline(in, line)) {
      std::vector<std::string> f;
      std::stringstream ss(line);
      std::string cell;
      while (std::getline(ss, cell, ',')) f.push_back(cell);
      if (f.size() < 15 || f[1] == "vc" || f[12].empty()) continue;
      ticks[f[0]].push_back({f[3], {std::stod(f[12]), std::stod(f[13]), std::stod(f[14])}});
    }
    double expected = 1e9;
    bool lost_pair_counted = false;
    for (const auto& [t, drones] : ticks) {
      const bool flying = std::any_of(drones.begin(), drones.end(), [](const Row& d) {
        return d.role == "member" || d.role == "solo";
      });
      if (!flying) continue;
      for (std::size_t i = 0; i < drones.size(); ++i) {
        for (std::size_t j = i + 1; j < drones.size(); ++j) {
          const double dist = (drones[i].p - drones[j].p).norm();
          expected = std::min(expected, dist);
          lost_pair_counted =
              lost_pair_counted || drones[i].role == "lost" || drones[j].role == "lost";
        }
      }
    }
    REQUIRE(lost_pair_counted);
    const json ms = r.report["metrics"]["min_separation"];
    REQUIRE(ms.is_object());
    // The recording keeps 4 decimals.
    CHECK(std::abs(ms["distance"].get<double>() - expected) <= 2e-4);
    CHECK(ms["source"] == "simulated truth");
    CHECK(ms["uncertainty"].get<double>() == 0.0);
    std::filesystem::remove(rec);
  }
}

// ---- the arena -------------------------------------------------------------------------

namespace {

// kThree's triangle (radius 1, cf? in front) in a narrow room: y in [-2, 2], margin 0.3, so
// every slot must keep |y| <= 1.7.
std::string three_in_room(const std::string& max_x) {
  return std::string(kThree) + "arena:\n  min: [-2, -2, 0]\n  max: [" + max_x +
         ", 2, 3]\n  margin: 0.3\n";
}

}  // namespace

TEST_SUITE("station: the arena") {
  TEST_CASE("an assembly whose flight would leave the arena is refused with the reason") {
    // The path ends at x = 4; the triangle's front slot is 1 m ahead of the VC: at x = 5,
    // past the wall x = 4.5 less its margin (4.2). The assembly checks the flight after it.
    Driver d(load_ok(three_in_room("4.5"), {{"mission.script", "[]"}}));
    REQUIRE(d.run_until_state(MissionState::ready, 5.0));
    d.to_state("takeoff", MissionState::hovering, 10.0);
    const auto r = d.cmd("assemble");
    REQUIRE_FALSE(r.has_value());
    CHECK(r.error().code == "outside_arena");
    CHECK(r.error().message.find("in flight (trajectory time) at t = ") != std::string::npos);
    CHECK(r.error().message.find("past the wall x = 4.5 (margin 0.3 m)") != std::string::npos);
    CHECK(d.count("arena_refused") == 1);
    // The daemon goes on: still hovering, and it lands.
    CHECK(d.st->mission().state() == MissionState::hovering);
    d.to_state("land", MissionState::landed, 30.0);
  }

  TEST_CASE("a formation change that would leave the arena is refused; the flight goes on") {
    Driver d(load_ok(three_in_room("12"), {{"mission.script", "[]"},
                                           {"trajectory.waypoints", "[[0, 0, 1], [8, 0, 1]]"},
                                           {"formation.d_max", "3.0"},
                                           {"formation.radius", "1.0"}}));
    d.to_flying();
    d.run_for(2.0);
    // A line 2 m apart puts the outer drones at y = +-2: on the walls, inside their margin.
    auto r = d.cmd("formation", {{"shape", {{"type", "line"}, {"spacing", 2.0}}}});
    REQUIRE_FALSE(r.has_value());
    CHECK(r.error().code == "outside_arena");
    // The planner keeps the slots inside the walls (a keep-out), and says so.
    CHECK(r.error().message.find("the arena's walls") != std::string::npos);
    CHECK(d.st->mission().shape().kind == formation::ShapeKind::polygon);
    CHECK(d.st->mission().state() == MissionState::flying);
    // 1.5 m apart (|y| = 1.5 <= 1.7) fits.
    r = d.cmd("formation", {{"shape", {{"type", "line"}, {"spacing", 1.5}}}});
    CHECK_MESSAGE(r.has_value(), (r ? std::string() : r.error().message));
    REQUIRE(d.run_until_state(MissionState::holding, 30.0));
    d.to_state("land", MissionState::landed, 90.0);
    CHECK(d.st->flight_completed());
  }

  TEST_CASE("a drone whose slot leaves the arena after a reshape is landed where it is") {
    // Four drones on a square of radius 1 turned 45 degrees: |y| = 0.707, in a room with
    // walls at y = +-1.05 and a margin of 0.2: 0.143 m to spare. cf4 goes dead: the three
    // left form a triangle of radius 1, and any triangle has a corner at |y| >= sin 60 =
    // 0.866, into the margin. A loss's reshape may use the margin (the lost drone's
    // drift is the greater danger), never the wall itself; the drone that crosses half the
    // margin (|y| > 0.95), or could no longer stop short of it, is landed where it is (from
    // where its brake ends) and detached.
    const std::string yaml = R"(
radios:
  - { id: 0, driver: mock }
drones:
  - { name: cf1, uri: radio://0/80/2M/E7E7E7E701, initial_position: [0.707, 0.707, 0] }
  - { name: cf2, uri: radio://0/80/2M/E7E7E7E702, initial_position: [-0.707, 0.707, 0] }
  - { name: cf3, uri: radio://0/80/2M/E7E7E7E703, initial_position: [-0.707, -0.707, 0] }
  - { name: cf4, uri: radio://0/80/2M/E7E7E7E704, initial_position: [0.707, -0.707, 0] }
formation: { shape: polygon, phase: 45, d_max: 1.0, d_min: 0.5 }
trajectory:
  max_speed: 0.5
  waypoints: [[0, 0, 1], [10, 0, 1]]
mission:
  min_drones: 2
arena:
  min: [-3, -1.05, 0]
  max: [14, 1.05, 3]
  margin: 0.2
)";
    Driver d(load_ok(yaml));
    d.to_flying();
    d.run_for(3.0);
    CHECK(d.count("left_arena") == 0);
    REQUIRE(d.cmd("sim.fault", {{"drone", "cf4"}, {"fault", "dead"}}).has_value());
    REQUIRE(d.run_until([&] { return d.count("left_arena") > 0; }, 15.0));
    const auto left = std::find_if(d.events.begin(), d.events.end(),
                                   [](const json& e) { return e["kind"] == "left_arena"; });
    REQUIRE(left != d.events.end());
    const std::string who = (*left)["drone"];
    const std::string detail = (*left)["detail"];
    CHECK(who != "cf4");
    CHECK(detail.find("landing where it is") != std::string::npos);
    CHECK(detail.find("past the wall y = ") != std::string::npos);
    const std::size_t i = *d.st->mission().find(who);
    CHECK(d.st->mission().left_arena(i));
    CHECK(d.st->status()["drones"][i]["left_arena"] == true);
    // Detached, the others reshape without it; it lands where it is.
    CHECK(d.count("detach", [&](const json& e) { return e["drone"] == who; }) == 1);
    const formation::Vec3 where = d.reference(i);
    // Caught from its measured state (the brake starts there): the speed it braked from.
    const double v = d.st->mission().reference(i).velocity.norm();
    CHECK(std::abs(where.y()) + 0.75 * v * v / 4.8 > 0.95 - 0.05);
    REQUIRE(d.run_until([&] { return d.st->mission().role(i) == DroneRole::ground; }, 20.0));
    CHECK(d.st->mission().members().size() == 2);
    // From where it was caught it brakes at the drones' limit (4.8 m/s^2, the quintic's
    // peak 1.5 v / T) and lands: 0.75 v^2 / a on, plus a tick at v (sampled a tick late).
    // (It braked from its reference at half the reshape acceleration before: 0.30 m on.)
    CAPTURE(v);
    CHECK(std::abs(d.reference(i).y()) - std::abs(where.y()) < 0.75 * v * v / 4.8 + 0.01 * v);
    // Caught while it could still stop short of half the margin (0.95), never past the wall.
    CHECK(std::abs(d.reference(i).y()) < 0.95 + 0.01 * v);
    MESSAGE("left at y = ", where.y(), ", landed at y = ", d.reference(i).y());
    CHECK(std::abs(d.reference(i).z()) < 1e-3);
    CHECK(d.st->mission().state() != MissionState::emergency);
  }
}
