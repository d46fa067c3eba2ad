// The mission state machine driven with plain times (no radio, no clock): start-up,
// take-off, assembly, flight, pause and resume, refused commands, a lost drone and the
// reshape of the others around it, detach and attach, landing and emergency stops.
#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <string>
#include <vector>

#include "config/config_loader.hpp"
#include "daemon/mission.hpp"
#include "tests/config/config_test_support.hpp"

using namespace flockd;
using config::test::load_ok;
using daemon::DroneOutput;
using daemon::DroneRole;
using daemon::MissionState;
using formation::Vec3;

namespace {

constexpr double kDt = 0.01;  // the tick, s

// Four drones on the ground 1 m apart; a square of side 2 m (d_min 0.5) flying 12 m
// straight along +x at 0.5 m/s.
constexpr const char* kSquare = R"(
drones:
  - { name: cf1, uri: radio://0/80/2M/E7E7E7E701, initial_position: [0, -1.5, 0] }
  - { name: cf2, uri: radio://0/80/2M/E7E7E7E702, initial_position: [0, -0.5, 0] }
  - { name: cf3, uri: radio://0/80/2M/E7E7E7E703, initial_position: [0, 0.5, 0] }
  - { name: cf4, uri: radio://0/80/2M/E7E7E7E704, initial_position: [0, 1.5, 0] }
formation: { shape: polygon, side: 2.0, d_max: 2.0, d_min: 0.5 }
trajectory:
  max_speed: 0.5
  waypoints: [[0, 0, 1], [12, 0, 1]]
mission:
  min_drones: 2
)";

// config/examples/paper-12.yaml's formation: two stacked hexagons (side 1.5 m, 1 m apart)
// of twelve drones that start on the ground in two rows of six, flying one turn of a
// climbing helix at 1 m/s.
constexpr const char* kLayers12 = R"(
radios:
  - { id: 0, driver: mock }
  - { id: 1, driver: mock }
drones:
  - { name: drone0, uri: radio://0/80/2M/E7E7E7E700, initial_position: [-4, -2.5, 0] }
  - { name: drone1, uri: radio://0/80/2M/E7E7E7E701, initial_position: [-4, -1.5, 0] }
  - { name: drone2, uri: radio://0/80/2M/E7E7E7E702, initial_position: [-4, -0.5, 0] }
  - { name: drone3, uri: radio://0/80/2M/E7E7E7E703, initial_position: [-4, 0.5, 0] }
  - { name: drone4, uri: radio://0/80/2M/E7E7E7E704, initial_position: [-4, 1.5, 0] }
  - { name: drone5, uri: radio://0/80/2M/E7E7E7E705, initial_position: [-4, 2.5, 0] }
  - { name: drone6, uri: radio://1/90/2M/E7E7E7E706, initial_position: [-5, -2.5, 0] }
  - { name: drone7, uri: radio://1/90/2M/E7E7E7E707, initial_position: [-5, -1.5, 0] }
  - { name: drone8, uri: radio://1/90/2M/E7E7E7E708, initial_position: [-5, -0.5, 0] }
  - { name: drone9, uri: radio://1/90/2M/E7E7E7E709, initial_position: [-5, 0.5, 0] }
  - { name: drone10, uri: radio://1/90/2M/E7E7E7E70A, initial_position: [-5, 1.5, 0] }
  - { name: drone11, uri: radio://1/90/2M/E7E7E7E70B, initial_position: [-5, 2.5, 0] }
formation:
  { shape: layers, layers: 2, layer_spacing: 1.0, layer_shape: polygon, side: 1.5, d_max: 2.0,
    d_min: 0.5 }
trajectory:
  yaw: path_facing
  max_speed: 1.0
  max_accel: 1.0
  start: [0, 0, 1.5]
  segments: [ { helix: { radius: 4.0, turns: 1, climb: 1.5 } } ]
mission:
  min_drones: 12
)";

double min_pair_distance(const std::vector<Vec3>& p) {
  double d = 1e9;
  for (std::size_t i = 0; i < p.size(); ++i) {
    for (std::size_t j = i + 1; j < p.size(); ++j) d = std::min(d, (p[i] - p[j]).norm());
  }
  return d;
}

// A mission ticked every 10 ms; commands are given at the time of the last tick.
struct Flight {
  explicit Flight(const config::FlightConfig& c)
      : cfg(c), m(cfg), out(c.drones.size()), prev(c.drones.size()) {}

  config::FlightConfig cfg;
  daemon::Mission m;
  std::vector<DroneOutput> out, prev;
  std::vector<daemon::MissionEvent> events;
  long k = 0;
  // Largest jump between two ticks of any drone streaming setpoints in both.
  double max_dp = 0.0, max_dv = 0.0;
  std::vector<bool> continuity;  // which drones the jumps are measured on (all by default)

  double t() const { return static_cast<double>(k) * kDt; }
  std::size_t n() const { return out.size(); }

  void tick() {
    prev = out;
    ++k;
    m.tick(t(), out);
    collect();
    for (std::size_t i = 0; i < n(); ++i) {
      if (!continuity.empty() && !continuity[i]) continue;
      if (prev[i].kind != DroneOutput::Kind::setpoint || out[i].kind != DroneOutput::Kind::setpoint)
        continue;
      max_dp = std::max(max_dp, (out[i].reference.position - prev[i].reference.position).norm());
      max_dv = std::max(max_dv, (out[i].reference.velocity - prev[i].reference.velocity).norm());
    }
  }
  void collect() {
    for (auto& e : m.take_events()) events.push_back(std::move(e));
  }
  // Ticks until done() (true) or max_s have passed (false); each() after every tick.
  bool run_until(const std::function<bool()>& done, double max_s,
                 const std::function<void()>& each = {}) {
    const double end = t() + max_s;
    while (t() < end - 1e-9) {
      tick();
      if (each) each();
      if (done()) return true;
    }
    return false;
  }
  void run_for(double s, const std::function<void()>& each = {}) {
    run_until([] { return false; }, s, each);
  }
  bool run_until_state(MissionState s, double max_s, const std::function<void()>& each = {}) {
    return run_until([&] { return m.state() == s; }, max_s, each);
  }

  void connect(const std::vector<bool>& present) {
    m.begin_connecting(t());
    tick();
    collect();
    m.connected(t(), present);
    collect();
    tick();
  }
  void connect_all() { connect(std::vector<bool>(n(), true)); }
  // Connected, in formation and `s` seconds along the path.
  void cruise(double s) {
    connect_all();
    to_flying();
    run_for(s);
  }
  // No jump between ticks in the drones measured (a reference a drone can follow).
  void check_continuous() const {
    CHECK(max_dp < 0.04);
    CHECK(max_dv < 0.06);
  }
  // Drone i's link LOST now, at its reference.
  void lose(std::size_t i) { m.on_link(t(), i, crtp::LinkHealth::lost, out[i].reference.position); }

  void to_hovering() {
    REQUIRE(m.takeoff(t()));
    REQUIRE(run_until_state(MissionState::hovering, 10.0));
  }
  void to_holding() {
    to_hovering();
    REQUIRE(m.assemble(t()));
    collect();
    REQUIRE(m.state() == MissionState::assembling);
    REQUIRE(run_until_state(MissionState::holding, 30.0));
  }
  void to_flying() {
    to_holding();
    REQUIRE(m.go(t()));
    collect();
    REQUIRE(m.state() == MissionState::flying);
  }

  std::vector<Vec3> positions(const std::vector<std::size_t>& which) const {
    std::vector<Vec3> p;
    for (std::size_t i : which) p.push_back(out[i].reference.position);
    return p;
  }
  std::vector<std::size_t> streaming() const {
    std::vector<std::size_t> s;
    for (std::size_t i = 0; i < n(); ++i) {
      if (out[i].kind == DroneOutput::Kind::setpoint) s.push_back(i);
    }
    return s;
  }

  std::size_t count(const std::string& kind, const std::string& drone = {}) const {
    return static_cast<std::size_t>(
        std::count_if(events.begin(), events.end(), [&](const daemon::MissionEvent& e) {
          return e.kind == kind && (drone.empty() || e.drone == drone);
        }));
  }
  const daemon::MissionEvent* last(const std::string& kind) const {
    for (auto it = events.rbegin(); it != events.rend(); ++it) {
      if (it->kind == kind) return &*it;
    }
    return nullptr;
  }
  std::vector<std::string> states() const {
    std::vector<std::string> s;
    for (const auto& e : events) {
      if (e.kind == "state") s.push_back(e.to);
    }
    return s;
  }
};

std::string code(const daemon::CommandResult& r) {
  return r ? std::string("ok") : r.error().code;
}

bool is_member(const daemon::Mission& m, std::size_t i) {
  const auto& mem = m.members();
  return std::find(mem.begin(), mem.end(), i) != mem.end();
}

}  // namespace

TEST_SUITE("mission") {
  TEST_CASE("connect: every drone answers -> ready") {
    Flight f(load_ok(kSquare));
    CHECK(f.m.state() == MissionState::idle);
    f.m.begin_connecting(0.0);
    CHECK(f.m.state() == MissionState::connecting);
    f.m.connected(0.5, {true, true, true, true});
    CHECK(f.m.state() == MissionState::ready);
    for (std::size_t i = 0; i < 4; ++i) {
      CHECK(f.m.role(i) == DroneRole::ground);
      CHECK(f.m.attached(i));
    }
    f.collect();
    CHECK(f.count("absent") == 0);
    CHECK(f.states() == std::vector<std::string>{"connecting", "ready"});
  }

  TEST_CASE("connect: an absent drone is reported and left out") {
    Flight f(load_ok(kSquare));
    f.connect({true, false, true, true});
    CHECK(f.m.state() == MissionState::ready);
    CHECK(f.m.role(1) == DroneRole::absent);
    CHECK_FALSE(f.m.attached(1));
    REQUIRE(f.count("absent", "cf2") == 1);
    CHECK(f.count("absent") == 1);
    f.to_holding();
    CHECK(f.m.members() == std::vector<std::size_t>{0, 2, 3});
    CHECK(f.m.role(1) == DroneRole::absent);
    CHECK(f.out[1].kind == DroneOutput::Kind::none);
    // Three on a triangle of side 2.
    const auto p = f.positions({0, 2, 3});
    CHECK(min_pair_distance(p) == doctest::Approx(2.0).epsilon(1e-6));
    // It cannot be attached to the flight either.
    CHECK(code(f.m.attach(f.t(), "cf2")) == "invalid_state");
  }

  TEST_CASE("connect: a min_drones that cannot be met refuses take-off") {
    Flight f(load_ok(kSquare, {{"mission.min_drones", "4"}}));
    f.connect({true, true, false, true});
    REQUIRE(f.m.state() == MissionState::ready);
    const auto r = f.m.takeoff(f.t());
    REQUIRE_FALSE(r);
    CHECK(r.error().code == "invalid_state");
    CHECK(f.m.state() == MissionState::ready);
    f.run_for(1.0);
    for (std::size_t i = 0; i < 4; ++i) CHECK(f.out[i].kind == DroneOutput::Kind::none);
    // With min_drones met it flies.
    Flight g(load_ok(kSquare, {{"mission.min_drones", "3"}}));
    g.connect({true, true, false, true});
    CHECK(g.m.takeoff(g.t()));
  }

  // kSquare's drones stand in a row 1 m apart. cf3 reports the Kalman filter's
  // kalman.initialX/Y/Z (0, 0, 0), where nobody stands: 0.5 m from its pad at (0, 0.5, 0),
  // further than the default 0.25 m; cf2 is 0.1 m off, within it. Take-off is refused
  // naming cf3 only; swapped pads (1 m and 3 m off) are refused too; once every drone
  // reports its pad, it flies.
  TEST_CASE("take-off is refused while a drone reports a position away from its pad") {
    Flight f(load_ok(kSquare));
    f.connect_all();
    const auto pad = [&](std::size_t i) { return f.cfg.drones[i].initial_position; };
    for (std::size_t i = 0; i < 4; ++i) f.m.on_position(i, pad(i));
    f.m.on_position(1, pad(1) + formation::Vec3(0.1, 0.0, 0.0));
    f.m.on_position(2, formation::Vec3::Zero());
    const double off = pad(2).norm();
    REQUIRE(off > 0.25);
    const auto r = f.m.takeoff(f.t());
    REQUIRE_FALSE(r);
    CHECK(r.error().code == "misplaced");
    CHECK(r.error().message.find("cf3 reports (0.00, 0.00, 0.00)") != std::string::npos);
    CHECK(r.error().message.find("cf2") == std::string::npos);
    CHECK(f.m.state() == MissionState::ready);
    f.collect();
    CHECK(f.count("takeoff_refused") == 1);
    f.run_for(1.0);
    for (std::size_t i = 0; i < 4; ++i) CHECK(f.out[i].kind == DroneOutput::Kind::none);
    // Swapped pads are caught too: cf1 and cf4 on each other's.
    f.m.on_position(2, pad(2));
    f.m.on_position(0, pad(3));
    f.m.on_position(3, pad(0));
    const auto swapped = f.m.takeoff(f.t());
    REQUIRE_FALSE(swapped);
    CHECK(swapped.error().message.find("cf1 reports") != std::string::npos);
    CHECK(swapped.error().message.find("cf4 reports") != std::string::npos);
    f.m.on_position(0, pad(0));
    f.m.on_position(3, pad(3));
    CHECK(f.m.takeoff(f.t()));
  }

  TEST_CASE("take-off: from the ground to takeoff_height, at rest at both ends, then hovering") {
    Flight f(load_ok(kSquare));
    f.connect_all();
    for (std::size_t i = 0; i < 4; ++i) CHECK(f.out[i].kind == DroneOutput::Kind::none);
    const double t0 = f.t();
    REQUIRE(f.m.takeoff(t0));
    CHECK(f.m.state() == MissionState::taking_off);
    std::vector<double> last_z(4, 0.0);
    double max_vz = 0.0;
    bool first = true;
    REQUIRE(f.run_until_state(MissionState::hovering, 10.0, [&] {
      for (std::size_t i = 0; i < 4; ++i) {
        REQUIRE(f.out[i].kind == DroneOutput::Kind::setpoint);
        const auto& r = f.out[i].reference;
        CHECK(r.position.x() == doctest::Approx(f.cfg.drones[i].initial_position.x()));
        CHECK(r.position.y() == doctest::Approx(f.cfg.drones[i].initial_position.y()));
        CHECK(r.position.z() >= last_z[i] - 1e-12);
        CHECK(r.position.z() <= 1.0 + 1e-12);
        if (first) {
          CHECK(r.position.z() < 1e-3);     // starts on the ground ...
          CHECK(r.velocity.norm() < 0.01);  // ... at rest
        }
        last_z[i] = r.position.z();
        max_vz = std::max(max_vz, r.velocity.z());
      }
      first = false;
    }));
    // 1 m at 0.5 m/s with a quintic: 1.875 * 1 / 0.5 = 3.75 s.
    CHECK(f.t() - t0 == doctest::Approx(3.75).epsilon(0.01));
    CHECK(max_vz == doctest::Approx(0.5).epsilon(0.02).scale(0));
    for (std::size_t i = 0; i < 4; ++i) {
      CHECK(f.out[i].reference.position.z() == doctest::Approx(1.0));
      CHECK(f.out[i].reference.velocity.norm() < 1e-9);
      CHECK(f.out[i].reference.acceleration.norm() < 1e-9);
    }
    f.run_for(1.0);  // hovering stays put
    CHECK(f.m.state() == MissionState::hovering);
    for (std::size_t i = 0; i < 4; ++i) {
      CHECK(f.out[i].reference.position.z() == doctest::Approx(1.0));
      CHECK(f.out[i].reference.velocity.norm() < 1e-9);
    }
    CHECK(f.states() == std::vector<std::string>{"connecting", "ready", "taking_off", "hovering"});
  }

  TEST_CASE("assemble -> holding in formation; go -> flying -> holding at the trajectory's end") {
    Flight f(load_ok(kSquare));
    f.connect_all();
    f.to_hovering();
    REQUIRE(f.m.assemble(f.t()));
    f.collect();
    CHECK(f.m.state() == MissionState::assembling);
    CHECK(f.count("reshape_started") == 1);
    double dmin = 1e9;
    auto each = [&] { dmin = std::min(dmin, min_pair_distance(f.positions({0, 1, 2, 3}))); };
    REQUIRE(f.run_until_state(MissionState::holding, 30.0, each));
    CHECK(f.count("reshape_completed") == 1);
    // The square around the trajectory's start, at rest.
    const auto vc = f.m.vc(f.t());
    CHECK((vc.position - Vec3(0, 0, 1)).norm() < 1e-9);
    for (std::size_t i = 0; i < 4; ++i) {
      CHECK((f.out[i].reference.position - vc.position).norm() ==
            doctest::Approx(std::sqrt(2.0)).epsilon(1e-6));
      CHECK(f.out[i].reference.velocity.norm() < 1e-9);
    }
    f.run_for(0.5, each);
    CHECK(f.m.state() == MissionState::holding);

    REQUIRE(f.m.go(f.t()));
    CHECK(f.m.state() == MissionState::flying);
    REQUIRE(f.run_until_state(MissionState::holding, 60.0, each));
    CHECK(f.count("trajectory_done") == 1);
    CHECK(f.m.vc_clock().finished(f.t()));
    CHECK(f.m.trajectory_progress(f.t()) == doctest::Approx(1.0));
    CHECK((f.m.vc(f.t()).position - Vec3(12, 0, 1)).norm() < 1e-6);
    for (std::size_t i = 0; i < 4; ++i) {
      CHECK((f.out[i].reference.position - Vec3(12, 0, 1)).norm() ==
            doctest::Approx(std::sqrt(2.0)).epsilon(1e-6));
      CHECK(f.out[i].reference.velocity.norm() < 1e-6);
    }
    CHECK(dmin >= 0.5);
    CHECK(f.max_dp < 0.03);
    CHECK(f.max_dv < 0.05);
    CHECK(f.states() == std::vector<std::string>{"connecting", "ready", "taking_off", "hovering",
                                                 "assembling", "holding", "flying", "holding"});
  }

  TEST_CASE("pause stops the VC on its path; resume flies on") {
    Flight f(load_ok(kSquare));
    f.connect_all();
    f.to_flying();
    f.run_for(6.0);
    const double tp = f.t();
    REQUIRE(f.m.pause(tp));
    CHECK(f.m.state() == MissionState::holding);
    const double ramp = f.m.vc_clock().ramp_duration();
    f.run_for(ramp + 0.1);
    const auto held = f.m.vc(f.t());
    CHECK(held.velocity.norm() < 1e-9);
    CHECK(std::abs(held.position.y()) < 1e-6);  // on the line
    CHECK(held.position.x() > 2.0);
    CHECK(held.position.x() < 10.0);
    f.run_for(2.0);
    CHECK((f.m.vc(f.t()).position - held.position).norm() < 1e-12);
    for (std::size_t i = 0; i < 4; ++i) CHECK(f.out[i].reference.velocity.norm() < 1e-9);
    REQUIRE(f.m.resume(f.t()));
    CHECK(f.m.state() == MissionState::flying);
    f.run_for(ramp + 0.5);
    CHECK(f.m.vc(f.t()).velocity.norm() == doctest::Approx(0.5).epsilon(0.01).scale(0));
    REQUIRE(f.run_until_state(MissionState::holding, 60.0));
    CHECK((f.m.vc(f.t()).position - Vec3(12, 0, 1)).norm() < 1e-6);
    CHECK(f.max_dp < 0.03);
    CHECK(f.max_dv < 0.05);
  }

  TEST_CASE("every command in a wrong state is refused with invalid_state") {
    Flight f(load_ok(kSquare));
    const double t = 0.0;
    // idle
    CHECK(code(f.m.takeoff(t)) == "invalid_state");
    CHECK(code(f.m.assemble(t)) == "invalid_state");
    CHECK(code(f.m.go(t)) == "invalid_state");
    CHECK(code(f.m.pause(t)) == "invalid_state");
    CHECK(code(f.m.resume(t)) == "invalid_state");
    CHECK(code(f.m.land(t)) == "invalid_state");
    CHECK(code(f.m.land(t, "cf1")) == "invalid_state");
    f.connect_all();
    // ready
    CHECK(code(f.m.assemble(f.t())) == "invalid_state");
    CHECK(code(f.m.go(f.t())) == "invalid_state");
    CHECK(code(f.m.pause(f.t())) == "invalid_state");
    CHECK(code(f.m.resume(f.t())) == "invalid_state");
    // Landing what is on the ground already is done, not an error (a script's last step).
    CHECK(f.m.land(f.t()).has_value());
    CHECK(code(f.m.land(f.t(), "cf2")) == "invalid_state");
    // taking off
    REQUIRE(f.m.takeoff(f.t()));
    f.run_for(0.5);
    CHECK(code(f.m.takeoff(f.t())) == "invalid_state");
    CHECK(code(f.m.assemble(f.t())) == "invalid_state");
    CHECK(code(f.m.go(f.t())) == "invalid_state");
    CHECK(code(f.m.pause(f.t())) == "invalid_state");
    CHECK(code(f.m.resume(f.t())) == "invalid_state");
    REQUIRE(f.run_until_state(MissionState::hovering, 10.0));
    // hovering
    CHECK(code(f.m.takeoff(f.t())) == "invalid_state");
    CHECK(code(f.m.go(f.t())) == "invalid_state");
    CHECK(code(f.m.pause(f.t())) == "invalid_state");
    CHECK(code(f.m.resume(f.t())) == "invalid_state");
    REQUIRE(f.m.assemble(f.t()));
    // assembling
    CHECK(code(f.m.takeoff(f.t())) == "invalid_state");
    CHECK(code(f.m.assemble(f.t())) == "invalid_state");
    CHECK(code(f.m.go(f.t())) == "invalid_state");
    CHECK(code(f.m.pause(f.t())) == "invalid_state");
    CHECK(code(f.m.resume(f.t())) == "invalid_state");
    REQUIRE(f.run_until_state(MissionState::holding, 30.0));
    // holding (assembled)
    CHECK(code(f.m.takeoff(f.t())) == "invalid_state");
    CHECK(code(f.m.assemble(f.t())) == "invalid_state");
    CHECK(code(f.m.pause(f.t())) == "invalid_state");
    REQUIRE(f.m.go(f.t()));
    f.run_for(1.0);
    // flying
    CHECK(code(f.m.takeoff(f.t())) == "invalid_state");
    CHECK(code(f.m.assemble(f.t())) == "invalid_state");
    CHECK(code(f.m.resume(f.t())) == "invalid_state");
    CHECK(code(f.m.go(f.t())) == "ok");  // "already flying"
    CHECK(f.m.state() == MissionState::flying);
    // A new trajectory only while the VC is at rest.
    CHECK(code(f.m.go(f.t(), formation::VcTrajectory::stationary(Vec3(1, 0, 1), 0.0))) ==
          "invalid_state");
    REQUIRE(f.run_until_state(MissionState::holding, 60.0));
    // holding (finished)
    CHECK(code(f.m.go(f.t())) == "invalid_state");
    CHECK(code(f.m.resume(f.t())) == "invalid_state");
    CHECK(code(f.m.pause(f.t())) == "invalid_state");
    REQUIRE(f.m.land(f.t()));
    // landing
    CHECK(f.m.state() == MissionState::landing);
    CHECK(code(f.m.takeoff(f.t())) == "invalid_state");
    CHECK(code(f.m.assemble(f.t())) == "invalid_state");
    CHECK(code(f.m.go(f.t())) == "invalid_state");
    CHECK(code(f.m.pause(f.t())) == "invalid_state");
    CHECK(code(f.m.resume(f.t())) == "invalid_state");
    CHECK(code(f.m.change_formation(f.t(), f.cfg.formation.shape)) == "invalid_state");
    CHECK(code(f.m.land(f.t())) == "ok");                    // "already landing"
    REQUIRE(f.run_until_state(MissionState::landed, 90.0));  // home from 12 m at 0.5 m/s
    // landed
    CHECK(code(f.m.assemble(f.t())) == "invalid_state");
    CHECK(code(f.m.go(f.t())) == "invalid_state");
    CHECK(code(f.m.pause(f.t())) == "invalid_state");
    CHECK(code(f.m.resume(f.t())) == "invalid_state");
    CHECK(f.m.land(f.t()).has_value());
    f.run_for(0.5);
    CHECK(code(f.m.land(f.t(), "cf1")) == "invalid_state");
    CHECK(code(f.m.detach(f.t(), "cf1")) == "ok");  // on the ground: "will not fly"
    CHECK_FALSE(f.m.attached(0));
    // emergency
    REQUIRE(f.m.estop(f.t()));
    CHECK(f.m.state() == MissionState::emergency);
    CHECK(code(f.m.takeoff(f.t())) == "invalid_state");
    CHECK(code(f.m.assemble(f.t())) == "invalid_state");
    CHECK(code(f.m.go(f.t())) == "invalid_state");
    CHECK(code(f.m.pause(f.t())) == "invalid_state");
    CHECK(code(f.m.resume(f.t())) == "invalid_state");
    CHECK(code(f.m.land(f.t())) == "invalid_state");
    CHECK(code(f.m.change_formation(f.t(), f.cfg.formation.shape)) == "invalid_state");
  }

  TEST_CASE("drone commands in a wrong state: a drone that is not in the formation") {
    Flight f(load_ok(kSquare));
    f.connect_all();
    f.to_flying();
    f.run_for(2.0);
    REQUIRE(f.m.detach(f.t(), "cf2"));
    f.run_for(0.5);
    CHECK(code(f.m.detach(f.t(), "cf2")) == "invalid_state");  // already out
    CHECK(code(f.m.attach(f.t(), "cf1")) == "ok");             // "already in the formation"
    REQUIRE(f.m.estop(f.t(), "cf3"));
    CHECK(code(f.m.land(f.t(), "cf3")) == "invalid_state");    // estopped
    CHECK(code(f.m.attach(f.t(), "cf3")) == "invalid_state");  // estopped: cannot join
    CHECK(code(f.m.detach(f.t(), "cf3")) == "invalid_state");
    REQUIRE(f.m.land(f.t()));
    CHECK(code(f.m.attach(f.t(), "cf2")) == "invalid_state");  // landing: no joining
  }

  TEST_CASE("an unknown drone is not_found") {
    Flight f(load_ok(kSquare));
    f.connect_all();
    CHECK(code(f.m.attach(f.t(), "nope")) == "not_found");
    CHECK(code(f.m.detach(f.t(), "nope")) == "not_found");
    CHECK(code(f.m.land(f.t(), "nope")) == "not_found");
    CHECK(code(f.m.estop(f.t(), "nope")) == "not_found");
    CHECK_FALSE(f.m.find("nope"));
    f.to_flying();
    CHECK(code(f.m.attach(f.t(), "nope")) == "not_found");
    CHECK(code(f.m.detach(f.t(), "nope")) == "not_found");
    CHECK(code(f.m.land(f.t(), "nope")) == "not_found");
    CHECK(code(f.m.estop(f.t(), "nope")) == "not_found");
    CHECK(f.m.state() == MissionState::flying);
    CHECK(f.m.members().size() == 4);
  }

  TEST_CASE("a member's link LOST while flying: the others reshape around it, continuously") {
    for (std::size_t lost = 0; lost < 4; ++lost) {
      CAPTURE(lost);
      Flight f(load_ok(kSquare));
      f.connect_all();
      f.to_flying();
      f.run_for(6.0);  // cruising at 0.5 m/s
      REQUIRE(f.m.vc(f.t()).velocity.norm() == doctest::Approx(0.5).epsilon(0.01).scale(0));
      const double t_lost = f.t();
      const Vec3 where = f.out[lost].reference.position;
      const std::size_t events_before = f.events.size();
      const std::size_t started_before = f.count("reshape_started");
      f.m.on_link(t_lost, lost, crtp::LinkHealth::degraded, where);
      f.m.on_link(t_lost, lost, crtp::LinkHealth::lost, where);
      f.collect();
      CHECK(f.m.role(lost) == DroneRole::lost);
      CHECK_FALSE(is_member(f.m, lost));
      CHECK(f.m.members().size() == 3);
      CHECK(f.m.state() == MissionState::flying);
      CHECK(f.count("lost", f.cfg.drones[lost].name) == 1);
      CHECK(f.count("detach", f.cfg.drones[lost].name) == 1);
      // Planned off the tick: it begins kPlanAhead_s later, at the first tick from then.
      CHECK(f.count("reshape_started") == started_before);
      CHECK(f.events.size() > events_before);
      CHECK(f.m.reshaping(t_lost));

      std::vector<std::size_t> rest;
      for (std::size_t i = 0; i < 4; ++i) {
        if (i != lost) rest.push_back(i);
      }
      f.continuity.assign(4, true);
      f.continuity[lost] = false;
      f.max_dp = f.max_dv = 0.0;
      double dmin = 1e9, clearance = 1e9;
      double completed_t = -1.0;
      f.run_for(4.0, [&] {
        CHECK(f.out[lost].kind == DroneOutput::Kind::none);
        for (std::size_t i : rest) REQUIRE(f.out[i].kind == DroneOutput::Kind::setpoint);
        const auto p = f.positions(rest);
        dmin = std::min(dmin, min_pair_distance(p));
        if (f.t() <= t_lost + 2.0) {  // the keep-out is active for 2 s
          for (const auto& q : p) clearance = std::min(clearance, (q - where).norm());
        }
        if (completed_t < 0.0 && f.count("reshape_completed") == 2) completed_t = f.t();
      });
      CHECK(f.m.state() == MissionState::flying);
      CHECK(dmin >= 0.5);
      CHECK(clearance >= f.cfg.mission.keep_out_radius);
      REQUIRE(f.count("reshape_started") == started_before + 1);
      const double begun = f.last("reshape_started")->t;
      CHECK(begun >= t_lost + daemon::Mission::kPlanAhead_s - 1e-9);
      CHECK(begun <= t_lost + daemon::Mission::kPlanAhead_s + kDt + 1e-9);
      REQUIRE(completed_t > 0.0);  // the second reshape_completed (the first: the assembly)
      CHECK(completed_t - t_lost <= 1.5);
      CHECK_FALSE(f.m.reshaping(f.t()));
      CHECK(f.max_dp < 0.04);
      CHECK(f.max_dv < 0.06);
      // A triangle of side 2 (the side is kept as N changes).
      CHECK(min_pair_distance(f.positions(rest)) == doctest::Approx(2.0).epsilon(1e-3));
      REQUIRE(f.run_until_state(MissionState::holding, 60.0));
      CHECK(f.out[lost].kind == DroneOutput::Kind::none);
    }
  }

  TEST_CASE("a link DEGRADED with a drone too close behind: the ones in its way step aside") {
    // A column 0.8 m apart at 1.5 m/s: a loss declared at lost_after_s 0.3 s is too late
    // for the drone behind (speed x 0.3 + keep_out_radius 0.6 = 1.05 m > 0.8 m). At the
    // first sign, DEGRADED, the two behind step aside; the leader keeps its slot.
    const std::string column = R"(
drones:
  - { name: cf1, uri: radio://0/80/2M/E7E7E7E701, initial_position: [0, -1.5, 0] }
  - { name: cf2, uri: radio://0/80/2M/E7E7E7E702, initial_position: [0, -0.5, 0] }
  - { name: cf3, uri: radio://0/80/2M/E7E7E7E703, initial_position: [0, 0.5, 0] }
formation: { shape: line, axis: longitudinal, spacing: 0.8, d_max: 2.0, d_min: 0.5 }
trajectory: { max_speed: 1.5, waypoints: [[0, 0, 1.2], [40, 0, 1.2]] }
mission:
  min_drones: 2
)";
    for (const bool recovers : {true, false}) {
      CAPTURE(recovers);
      Flight f(load_ok(column));
      f.cruise(8.0);
      REQUIRE(f.m.vc(f.t()).velocity.norm() == doctest::Approx(1.5).epsilon(1e-3).scale(0));
      // The leader: furthest along the path.
      std::size_t lead = 0;
      for (std::size_t i = 1; i < 3; ++i) {
        if (f.out[i].reference.position.x() > f.out[lead].reference.position.x()) lead = i;
      }
      const Vec3 where = f.out[lead].reference.position;
      f.m.on_link(f.t(), lead, crtp::LinkHealth::degraded, where);
      f.collect();
      REQUIRE(f.count("brace", f.cfg.drones[lead].name) == 1);
      CHECK(f.m.members().size() == 3);
      f.run_for(1.5);
      // Where the other two wait, by hand: the reach of the drift it would have (heard last
      // 0.1 s ago; motors off 2 s after that, then 1.2 m of fall, 0.4946 s), 0.6 m + 0.15 m/s
      // x 2.4946 s = 0.9742 m, plus 0.1 m, aside of its path (y = 0), on the +y side (they
      // are right behind it, and so is the formation's middle).
      const double reach = 0.6 + 0.15 * (2.0 + std::sqrt(2.0 * 1.2 / 9.81)) + 0.1;
      for (std::size_t i = 0; i < 3; ++i) {
        CAPTURE(i);
        const double y = f.out[i].reference.position.y();
        CHECK(std::abs(y - (i == lead ? 0.0 : reach)) < 1e-6);
      }
      if (recovers) {
        f.m.on_link(f.t(), lead, crtp::LinkHealth::ok, f.out[lead].reference.position);
        f.collect();
        CHECK(f.count("unbrace", f.cfg.drones[lead].name) == 1);
        f.run_for(4.0);
        // Back in the column, the same three.
        CHECK(f.m.members().size() == 3);
        for (std::size_t i = 0; i < 3; ++i) CHECK(std::abs(f.out[i].reference.position.y()) < 1e-6);
        CHECK(min_pair_distance(f.positions({0, 1, 2})) ==
              doctest::Approx(0.8).epsilon(1e-6).scale(0));
      } else {
        f.m.on_link(f.t(), lead, crtp::LinkHealth::lost, where);
        f.collect();
        CHECK(f.count("lost", f.cfg.drones[lead].name) == 1);
        CHECK(f.m.members().size() == 2);
        f.run_for(4.0);
        CHECK(f.m.state() == MissionState::flying);
        CHECK(f.count("unbrace") == 0);
      }
    }
    // Off, or nobody trailing too close (the square at 0.5 m/s): no brace.
    Flight off(load_ok(column + "health: { brace: false }\n"));
    off.cruise(8.0);
    for (std::size_t i = 0; i < 3; ++i) {
      off.m.on_link(off.t(), i, crtp::LinkHealth::degraded, off.out[i].reference.position);
    }
    off.collect();
    CHECK(off.count("brace") == 0);
    Flight square(load_ok(kSquare));
    square.cruise(6.0);
    for (std::size_t i = 0; i < 4; ++i) {
      square.m.on_link(square.t(), i, crtp::LinkHealth::degraded, square.out[i].reference.position);
    }
    square.collect();
    CHECK(square.count("brace") == 0);
  }

  TEST_CASE("a reshape planned elsewhere begins at its start; until then the others fly on") {
    using daemon::Mission;
    Flight f(load_ok(kSquare));  // the job taken and planned "on a worker"
    Flight g(load_ok(kSquare));  // no loss: what the old plan does
    Flight h(load_ok(kSquare));  // the same loss, the job left to the tick (inline)
    for (Flight* x : {&f, &g, &h}) {
      x->connect_all();
      x->to_flying();
      x->run_for(6.0);
    }
    const double t_lost = f.t();
    const Vec3 where = f.out[1].reference.position;
    f.m.on_link(t_lost, 1, crtp::LinkHealth::lost, where);
    h.m.on_link(t_lost, 1, crtp::LinkHealth::lost, where);
    auto job = f.m.take_reshape_job();
    REQUIRE(job);
    CHECK_FALSE(f.m.take_reshape_job());  // handed out once
    CHECK(job->t_start == doctest::Approx(t_lost + Mission::kPlanAhead_s));
    CHECK(job->request.t_start == job->t_start);
    CHECK(job->request.from.size() == 3);
    REQUIRE(job->request.keep_outs.size() == 1);
    CHECK((job->request.keep_outs[0].center - where).norm() < 1e-12);
    // A polygon around a lost drone's drift: four rotations tried (planned fast, best effort).
    CHECK(job->phases.size() == 4);
    CHECK(job->request.best_effort);
    CHECK(job->request.keep_outs[0].drifts());
    const daemon::ReshapeOutcome outcome = daemon::plan_reshape(*job);
    REQUIRE(outcome.plan);
    CHECK(outcome.id == job->id);
    CHECK(outcome.planning_s >= 0.0);
    f.m.reshape_planned(f.t(), outcome);  // early: kept until its start
    f.collect();
    const std::size_t started = f.count("reshape_started");
    f.continuity = {true, false, true, true};
    const std::vector<std::size_t> rest{0, 2, 3};
    double begun = -1.0;
    for (int k = 0; k < 300; ++k) {
      f.tick();
      g.tick();
      h.tick();
      if (f.t() < job->t_start - 1e-9) {
        // The old plan, exactly: the same references as the flight without the loss.
        for (std::size_t i : rest) {
          CHECK((f.out[i].reference.position - g.out[i].reference.position).norm() < 1e-12);
        }
        CHECK(f.count("reshape_started") == started);
      } else if (begun < 0.0) {
        REQUIRE(f.count("reshape_started") == started + 1);
        begun = f.last("reshape_started")->t;
      }
      // The plan is the same whoever made it.
      for (std::size_t i : rest) {
        CHECK((f.out[i].reference.position - h.out[i].reference.position).norm() < 1e-12);
      }
      CHECK(min_pair_distance(f.positions(rest)) >= 0.5);
    }
    CHECK(begun == doctest::Approx(job->t_start).epsilon(1e-9));
    CHECK(f.count("reshape_completed") == 2);
    f.check_continuous();
  }

  TEST_CASE("the landing planned off the tick: the members hover until it is back, then land") {
    // Real time (plans off the tick): fifty drones take plan_landing 1.5 s, which no tick
    // may take. The landing becomes a job; the members hold where the braking left them until
    // its start; a plan that comes too late is made again, further ahead.
    using daemon::Mission;
    for (const bool late : {false, true}) {
      CAPTURE(late);
      Flight f(load_ok(kSquare));
      Flight inline_plan(load_ok(kSquare));  // the simulated clock's way: in the tick
      f.m.set_plans_off_tick(true);
      for (Flight* x : {&f, &inline_plan}) {
        x->cruise(6.0);
        REQUIRE(x->m.land(x->t()));
      }
      std::optional<daemon::ReshapeJob> job;
      REQUIRE(f.run_until([&] { return (job = f.m.take_reshape_job()).has_value(); }, 15.0));
      REQUIRE(job->landing);
      CHECK(job->t_start == doctest::Approx(f.t() + Mission::kLandingPlanAhead_s));
      REQUIRE(
          inline_plan.run_until([&] { return inline_plan.count("landing_planned") == 1; }, 15.0));
      const std::vector<Vec3> held = f.positions({0, 1, 2, 3});
      const double until = job->t_start + (late ? Mission::kLatePlanAccept_s + 0.1 : -0.1);
      REQUIRE(f.run_until([&] { return f.t() >= until; }, 5.0));
      CHECK(f.count("landing_planned") == 0);
      const std::vector<Vec3> now = f.positions({0, 1, 2, 3});
      for (std::size_t i = 0; i < 4; ++i) CHECK((now[i] - held[i]).norm() < 1e-9);
      daemon::ReshapeOutcome o = daemon::plan_reshape(*job);
      REQUIRE(o.landing_plan);
      REQUIRE(o.landing_plan->has_value());
      o.planning_s = 0.8;
      f.m.reshape_planned(f.t(), o);
      f.collect();
      if (late) {
        CHECK(f.count("landing_replanned") == 1);
        std::optional<daemon::ReshapeJob> again;
        REQUIRE(f.run_until([&] { return (again = f.m.take_reshape_job()).has_value(); }, 2.0));
        REQUIRE(again->landing);
        // Further ahead by what the late one took: 1.5 x 0.8 s.
        CHECK(again->t_start == doctest::Approx(f.t() + 1.2));
        f.m.reshape_planned(f.t(), daemon::plan_reshape(*again));
        job = again;
      }
      REQUIRE(f.run_until([&] { return f.count("landing_planned") == 1; }, 3.0));
      CHECK(f.last("landing_planned")->t >= job->t_start - 1e-9);
      REQUIRE(f.run_until_state(daemon::MissionState::landed, 60.0));
      CHECK(f.count("landed") == 4);
      CHECK(f.last("landing_planned")->detail == inline_plan.last("landing_planned")->detail);
    }
  }

  TEST_CASE("a plan that comes too late is planned again, from where the old plan put them") {
    using daemon::Mission;
    Flight f(load_ok(kSquare));
    f.cruise(6.0);
    f.continuity = {true, true, false, true};
    f.max_dp = f.max_dv = 0.0;
    f.lose(2);
    auto job = f.m.take_reshape_job();
    REQUIRE(job);
    // The planner is slow: the members fly on along their old plan past the start.
    f.run_for(Mission::kPlanAhead_s + Mission::kLatePlanAccept_s + 0.05);
    CHECK(f.count("reshape_started") == 1);  // the assembly's
    CHECK(f.m.reshaping(f.t()));
    daemon::ReshapeOutcome late = daemon::plan_reshape(*job);
    REQUIRE(late.plan);
    late.planning_s = 0.2;  // as if it had taken that long
    f.m.reshape_planned(f.t(), late);
    f.collect();
    CHECK(f.count("reshape_replanned") == 1);
    CHECK(f.count("reshape_started") == 1);
    auto again = f.m.take_reshape_job();
    REQUIRE(again);
    CHECK(again->id != job->id);
    CHECK(again->t_start == doctest::Approx(f.t() + 2 * late.planning_s));
    f.m.reshape_planned(f.t(), daemon::plan_reshape(*again));
    REQUIRE(f.run_until([&] { return f.count("reshape_completed") == 2; }, 5.0));
    CHECK(f.last("reshape_started")->t == doctest::Approx(again->t_start).epsilon(1e-9));
    CHECK(min_pair_distance(f.positions({0, 1, 3})) >= 0.5);
    f.check_continuous();
  }

  TEST_CASE("a plan overtaken by another loss or by pause is dropped, the newest runs") {
    Flight f(load_ok(kSquare));
    f.cruise(6.0);
    f.lose(0);
    auto first = f.m.take_reshape_job();
    REQUIRE(first);
    f.tick();
    f.lose(3);
    auto second = f.m.take_reshape_job();
    REQUIRE(second);
    CHECK(second->request.from.size() == 2);
    CHECK(second->request.keep_outs.size() == 2);              // both lost drones' neighbourhoods
    f.m.reshape_planned(f.t(), daemon::plan_reshape(*first));  // superseded: ignored
    f.run_for(0.2);
    CHECK(f.count("reshape_started") == 1);
    CHECK(f.m.reshaping(f.t()));
    // Pause changes the VC's motion the plan assumed: planned again.
    REQUIRE(f.m.pause(f.t()));
    auto third = f.m.take_reshape_job();
    REQUIRE(third);
    CHECK(third->id != second->id);
    f.m.reshape_planned(f.t(), daemon::plan_reshape(*second));  // ignored
    f.m.reshape_planned(f.t(), daemon::plan_reshape(*third));
    REQUIRE(f.run_until([&] { return f.count("reshape_completed") == 2; }, 8.0));
    CHECK(f.count("reshape_started") == 2);
    CHECK(f.last("reshape_started")->detail.find("2 drones") != std::string::npos);
    CHECK(min_pair_distance(f.positions({1, 2})) >= 0.5);
  }

  TEST_CASE("no plan clear of a lost drone's reach: the others evade it, not hold their slots") {
    // A keep-out larger than the square: every survivor starts inside the lost drone's
    // reach, so no plan keeps clear of it. They do not hold their slots (flying on into
    // it, as before): the plan that goes least deep runs, said by a reshape_evasive event.
    // Measured against holding the slots: the same offsets from the VC, on its straight
    // path along +x (yaw 0), worked out here.
    Flight f(load_ok(kSquare, {{"mission.keep_out_radius", "3.0"}}));
    f.cruise(6.0);
    const double t_lost = f.t();
    std::vector<Vec3> offset;
    for (std::size_t j : {0, 2, 3})
      offset.push_back(f.out[j].reference.position - f.m.vc(t_lost).position);
    f.m.on_link(t_lost, 1, crtp::LinkHealth::lost, f.out[1].reference.position);
    const formation::KeepOut reach = f.m.drift_keep_out(t_lost, 1);
    f.continuity = {true, false, true, true};
    f.max_dp = f.max_dv = 0.0;
    double dmin = 1e9, flown = 1e9, held = 1e9;
    REQUIRE(f.run_until(
        [&] { return f.count("reshape_completed") == 2; }, 10.0,
        [&] {
          dmin = std::min(dmin, min_pair_distance(f.positions({0, 2, 3})));
          if (f.t() > reach.until) return;
          std::size_t k = 0;
          for (std::size_t j : {0, 2, 3}) {
            flown = std::min(flown, reach.clearance(f.out[j].reference.position, f.t()));
            held = std::min(held, reach.clearance(f.m.vc(f.t()).position + offset[k++], f.t()));
          }
        }));
    CAPTURE(flown);
    CAPTURE(held);
    CHECK(f.count("reshape_failed") == 0);
    CHECK(f.count("reshape_evasive") == 1);
    CHECK(flown > held + 0.1);
    CHECK(f.m.state() == MissionState::flying);
    CHECK(dmin >= 0.5);
    f.check_continuous();
  }

  TEST_CASE("ReshapeWorker: plans on its own thread, outcomes back by id") {
    Flight f(load_ok(kSquare));
    f.cruise(6.0);
    f.lose(1);
    auto job = f.m.take_reshape_job();
    REQUIRE(job);
    const auto inline_outcome = daemon::plan_reshape(*job);
    REQUIRE(inline_outcome.plan);
    {
      daemon::ReshapeWorker worker;
      CHECK_FALSE(worker.poll());
      worker.submit(*job);
      worker.wait_idle();
      auto o = worker.poll();
      REQUIRE(o);
      CHECK(o->id == job->id);
      REQUIRE(o->plan);
      CHECK(o->plan->duration() == inline_outcome.plan->duration());
      CHECK(o->plan->assignment() == inline_outcome.plan->assignment());
      CHECK_FALSE(worker.poll());
      worker.submit(*job);  // still queued or running when the worker goes: joined
    }
  }

  TEST_CASE("link back after LOST (on_link_back: land): a solo descent, then stop; no rejoining") {
    Flight f(load_ok(kSquare));
    f.connect_all();
    f.to_flying();
    f.run_for(5.0);
    const Vec3 where = f.out[1].reference.position;
    f.m.on_link(f.t(), 1, crtp::LinkHealth::lost, where);
    f.run_for(1.0);
    CHECK(f.out[1].kind == DroneOutput::Kind::none);
    // It is heard again: it fell a little meanwhile.
    const Vec3 now_at = where - Vec3(0, 0, 0.3);
    f.m.on_link(f.t(), 1, crtp::LinkHealth::ok, now_at);
    f.collect();
    CHECK(f.count("link_back", "cf2") == 1);
    CHECK(f.m.role(1) == DroneRole::solo);
    CHECK_FALSE(is_member(f.m, 1));
    CHECK(f.m.members().size() == 3);
    bool first = true;
    double last_z = 1e9;
    int stops = 0;
    bool rejoined = false;
    f.run_until([&] { return f.m.role(1) == DroneRole::ground; }, 10.0,
                [&] {
                  rejoined = rejoined || is_member(f.m, 1);
                  if (f.out[1].kind == DroneOutput::Kind::setpoint) {
                    const auto& r = f.out[1].reference;
                    if (first) {
                      CHECK((r.position - now_at).norm() < 0.01);
                      CHECK(r.velocity.norm() < 0.01);
                      first = false;
                    }
                    CHECK(r.position.x() == doctest::Approx(now_at.x()));  // vertical
                    CHECK(r.position.y() == doctest::Approx(now_at.y()));
                    CHECK(r.position.z() <= last_z + 1e-12);
                    last_z = r.position.z();
                  } else {
                    CHECK(f.out[1].kind == DroneOutput::Kind::stop);
                    ++stops;
                  }
                });
    CHECK_FALSE(first);
    CHECK(std::abs(last_z) < 1e-9);  // its ground z
    CHECK(stops >= 1);
    CHECK(f.count("landed", "cf2") == 1);
    CHECK(f.m.role(1) == DroneRole::ground);
    CHECK_FALSE(rejoined);
    f.run_for(0.5);
    CHECK(f.out[1].kind == DroneOutput::Kind::none);
    CHECK_FALSE(is_member(f.m, 1));
    CHECK(f.m.state() == MissionState::flying);
    CHECK(f.m.members().size() == 3);
  }

  TEST_CASE("link back: its landing alone never crosses the formation flying on") {
    // The VC flies on along the line: behind a lost drone come the ones that followed it,
    // so a straight descent from where it was can be run into. Every drone in turn, heard
    // again at times before its firmware would stop the motors (2 s without setpoints).
    for (std::size_t k = 0; k < 4; ++k) {
      for (const double away : {0.3, 0.8, 1.3, 1.8}) {
        CAPTURE(k);
        CAPTURE(away);
        Flight f(load_ok(kSquare));
        f.connect_all();
        f.to_flying();
        f.run_for(4.0);
        const Vec3 where = f.out[k].reference.position;
        f.m.on_link(f.t(), k, crtp::LinkHealth::lost, where);
        f.run_for(away);
        f.m.on_link(f.t(), k, crtp::LinkHealth::ok, where - Vec3(0, 0, 0.1));
        double closest = 1e9;
        REQUIRE(f.run_until(
            [&] { return f.m.role(k) == DroneRole::ground; }, 40.0,
            [&] {
              if (f.out[k].kind != DroneOutput::Kind::setpoint) return;
              for (std::size_t j : f.streaming()) {
                if (j == k) continue;
                closest = std::min(
                    closest, (f.out[k].reference.position - f.out[j].reference.position).norm());
              }
            }));
        CHECK(closest >= f.cfg.mission.keep_out_radius);
        CHECK(f.count("landed", f.cfg.drones[k].name) == 1);
        CHECK(f.m.state() == MissionState::flying);
        CHECK(f.count("descent_unsafe") == 0);
      }
    }
  }

  TEST_CASE("link back right in a member's path: it waits above, lands once the way is clear") {
    Flight f(load_ok(kSquare));
    f.connect_all();
    f.to_flying();
    f.run_for(4.0);
    f.m.on_link(f.t(), 1, crtp::LinkHealth::lost, f.out[1].reference.position);
    f.run_for(1.8);  // the others have reshaped and fly on at 0.5 m/s
    // Heard again where a member will be in 1.5 s (it drifted ahead of the formation).
    const Vec3 ahead = f.out[0].reference.position + 1.5 * f.out[0].reference.velocity;
    f.m.on_link(f.t(), 1, crtp::LinkHealth::ok, ahead);
    f.collect();
    REQUIRE(f.count("descent_waiting", "cf2") == 1);
    CHECK(f.count("descent_unsafe") == 0);
    double closest = 1e9, highest = 0.0;
    REQUIRE(f.run_until([&] { return f.m.role(1) == DroneRole::ground; }, 40.0,
                        [&] {
                          if (f.out[1].kind != DroneOutput::Kind::setpoint) return;
                          highest = std::max(highest, f.out[1].reference.position.z());
                          for (std::size_t j : {0, 2, 3}) {
                            closest = std::min(
                                closest,
                                (f.out[1].reference.position - f.out[j].reference.position).norm());
                          }
                        }));
    CHECK(closest >= f.cfg.mission.keep_out_radius);
    CHECK(highest > ahead.z() + f.cfg.mission.keep_out_radius);  // it went up out of the way
    CHECK(f.count("landed", "cf2") == 1);
    CHECK(f.m.state() == MissionState::flying);
  }

  // Landing after a loss: the reshape the loss asked for runs while the VC brakes.
  void land_after_loss_keeps_clear(const std::string& yaml) {
    for (std::size_t k = 0; k < 4; ++k) {
      CAPTURE(k);
      Flight f(load_ok(yaml, {{"mission.min_drones", "4"}}));
      f.cruise(6.0);
      const Vec3 where = f.out[k].reference.position;
      const double t_lost = f.t();
      f.lose(k);
      f.collect();
      CHECK(f.m.state() == MissionState::landing);
      double clearance = 1e9, dmin = 1e9;
      REQUIRE(f.run_until_state(MissionState::landed, 60.0, [&] {
        std::vector<std::size_t> rest;
        for (std::size_t j : f.streaming()) {
          if (j != k) rest.push_back(j);
        }
        if (rest.size() > 1) dmin = std::min(dmin, min_pair_distance(f.positions(rest)));
        if (f.t() > t_lost + 2.0) return;  // the keep-out's life
        for (std::size_t j : rest) {
          clearance = std::min(clearance, (f.out[j].reference.position - where).norm());
        }
      }));
      CHECK(clearance >= f.cfg.mission.keep_out_radius);
      CHECK(dmin >= 0.5);
    }
  }

  TEST_CASE("a loss that leaves fewer than min_drones: they land, clear of the lost drone") {
    land_after_loss_keeps_clear(kSquare);
  }

  // The column that loses a drone (0.8 m apart at 1 m/s) is flown on the simulated drones
  // in tests/daemon/test_safety_property.cpp: the lost drone coasts on and falls, so it is
  // measured there, on the truth, not here against its last position.

  TEST_CASE("link back, then land all: the waiting drone comes down clear of the others") {
    Flight f(load_ok(kSquare));
    f.cruise(4.0);
    f.lose(1);
    f.run_for(1.8);
    const Vec3 ahead = f.out[0].reference.position + 1.5 * f.out[0].reference.velocity;
    f.m.on_link(f.t(), 1, crtp::LinkHealth::ok, ahead);
    f.collect();
    REQUIRE(f.count("descent_waiting", "cf2") == 1);
    f.run_for(0.5);
    REQUIRE(f.m.land(f.t()));  // the others brake and descend under it
    double closest = 1e9;
    REQUIRE(f.run_until_state(MissionState::landed, 60.0, [&] {
      if (f.out[1].kind != DroneOutput::Kind::setpoint) return;
      for (std::size_t j : f.streaming()) {
        if (j == 1) continue;
        closest =
            std::min(closest, (f.out[1].reference.position - f.out[j].reference.position).norm());
      }
    }));
    CHECK(closest >= f.cfg.mission.keep_out_radius);
    CHECK(f.count("landed", "cf2") == 1);
  }

  TEST_CASE("link back after LOST with on_link_back: stop -> stop setpoints, then ground") {
    Flight f(load_ok(kSquare, {{"health.on_link_back", "stop"}}));
    f.connect_all();
    f.to_flying();
    f.run_for(5.0);
    f.m.on_link(f.t(), 2, crtp::LinkHealth::lost, f.out[2].reference.position);
    f.run_for(1.0);
    f.m.on_link(f.t(), 2, crtp::LinkHealth::ok, std::nullopt);
    CHECK(f.m.role(2) == DroneRole::stopping);
    f.tick();
    CHECK(f.out[2].kind == DroneOutput::Kind::stop);
    f.run_for(0.5);
    CHECK(f.m.role(2) == DroneRole::ground);
    CHECK(f.out[2].kind == DroneOutput::Kind::none);
    CHECK_FALSE(is_member(f.m, 2));
  }

  TEST_CASE("detach by the operator: the drone brakes and hovers, the others reshape") {
    Flight f(load_ok(kSquare));
    f.connect_all();
    f.to_flying();
    f.run_for(5.0);
    const std::size_t completed_before = f.count("reshape_completed");
    REQUIRE(f.m.detach(f.t(), "cf3"));
    f.collect();
    CHECK(f.m.role(2) == DroneRole::solo);
    CHECK_FALSE(f.m.attached(2));
    CHECK(f.m.members().size() == 3);
    CHECK(f.count("detach", "cf3") == 1);
    const double t_detach = f.t();
    double dmin = 1e9;
    f.run_for(3.0, [&] { dmin = std::min(dmin, min_pair_distance(f.positions({0, 1, 2, 3}))); });
    CHECK(f.count("reshape_completed") == completed_before + 1);
    REQUIRE(f.last("reshape_started") != nullptr);
    CHECK(f.last("reshape_started")->t ==
          doctest::Approx(t_detach + daemon::Mission::kPlanAhead_s).epsilon(1e-9));
    CHECK(dmin >= 0.5);
    CHECK(f.max_dp < 0.04);
    CHECK(f.max_dv < 0.06);
    // It rises out of the formation's plane (keep-out radius + d_min), then hovers at rest
    // while the formation flies on.
    const double z_formation = f.out[0].reference.position.z();
    f.run_for(4.5);
    REQUIRE(f.out[2].kind == DroneOutput::Kind::setpoint);
    CHECK(f.out[2].reference.position.z() ==
          doctest::Approx(z_formation + f.cfg.mission.keep_out_radius + 0.5).epsilon(1e-6));
    const Vec3 hover = f.out[2].reference.position;
    CHECK(f.out[2].reference.velocity.norm() < 1e-9);
    f.run_for(1.0);
    CHECK((f.out[2].reference.position - hover).norm() < 1e-12);
    CHECK(f.m.role(2) == DroneRole::solo);
    CHECK(f.m.state() == MissionState::flying);
  }

  TEST_CASE("detach of any member: the formation flies on clear of the hovering drone") {
    for (std::size_t k = 0; k < 4; ++k) {
      CAPTURE(k);
      Flight f(load_ok(kSquare));
      f.connect_all();
      f.to_flying();
      f.run_for(5.0);
      REQUIRE(f.m.detach(f.t(), f.cfg.drones[k].name));
      double dmin = 1e9;
      REQUIRE(f.run_until_state(MissionState::holding, 30.0, [&] {
        REQUIRE(f.streaming().size() == 4);
        dmin = std::min(dmin, min_pair_distance(f.positions(f.streaming())));
      }));
      CHECK(dmin >= f.cfg.mission.keep_out_radius);
      CHECK(f.m.role(k) == DroneRole::solo);
    }
  }

  // Was a bug (fixed by keeping every keep-out in force): Mission::remove_member planned the
  // reshape with the new keep-out only; the keep-outs of earlier losses and detaches (still
  // active) were dropped. kSquare, go, 5 s into the
  // path (t = 14.4, VC cruising at 0.5 m/s) on_link(cf2, LOST, at its reference), 0.5 s
  // later on_link(cf1, LOST, at its reference): the second reshape is planned without cf2's
  // keep-out (0.6 m, until 16.4); expected cf3's and cf4's references >= 0.6 m from cf2's
  // last position until 16.4, got 0.543 m.
  TEST_CASE("a second loss within the first one's keep-out keeps both keep-outs") {
    Flight f(load_ok(kSquare));
    f.connect_all();
    f.to_flying();
    f.run_for(5.0);
    const double t0 = f.t();
    const Vec3 first = f.out[1].reference.position;
    f.m.on_link(t0, 1, crtp::LinkHealth::lost, first);
    f.run_for(0.5);
    f.m.on_link(f.t(), 0, crtp::LinkHealth::lost, f.out[0].reference.position);
    double clearance = 1e9;
    f.run_for(3.0, [&] {
      if (f.t() > t0 + 2.0) return;
      for (std::size_t i : {2, 3}) {
        clearance = std::min(clearance, (f.out[i].reference.position - first).norm());
      }
    });
    CHECK(clearance >= f.cfg.mission.keep_out_radius);
  }

  // Was a bug (fixed: solo drones are keep-outs of every reshape, and a detached drone rises
  // out of the formation's plane): a detached drone hovering outside the formation was
  // protected only by the detach's keep-out (5 s), and a later reshape dropped even that: kSquare,
  // go, at t = 14.4 (5 s into the path) detach cf2 -> it brakes and hovers at (3.85, 0, 1), behind
  // the formation; at t = 16.4 on_link(cf1, LOST) -> cf3 and cf4 reshape into a 2-drone polygon (a
  // column along the path, +-1 m), cf3 behind the hovering cf2, and the VC carries cf3 through it:
  // expected every pair of streamed references >= d_min 0.5 m, got 0.0017 m (cf3 - cf2 at
  // t = 19.6).
  TEST_CASE("later reshapes keep clear of a detached drone hovering nearby") {
    Flight f(load_ok(kSquare));
    f.connect_all();
    f.to_flying();
    f.run_for(5.0);
    REQUIRE(f.m.detach(f.t(), "cf2"));
    f.run_for(2.0);
    f.m.on_link(f.t(), 0, crtp::LinkHealth::lost, f.out[0].reference.position);
    double dmin = 1e9;
    f.run_for(15.0, [&] { dmin = std::min(dmin, min_pair_distance(f.positions(f.streaming()))); });
    CHECK(dmin >= 0.5);
  }

  TEST_CASE("attach of a hovering solo drone: it rejoins the formation") {
    Flight f(load_ok(kSquare));
    f.connect_all();
    f.to_holding();
    REQUIRE(f.m.detach(f.t(), "cf2"));
    f.run_for(3.0);
    REQUIRE(f.m.role(1) == DroneRole::solo);
    REQUIRE_FALSE(f.m.reshaping(f.t()));
    CHECK(f.m.members().size() == 3);
    REQUIRE(f.m.attach(f.t(), "cf2"));
    f.collect();
    CHECK(f.m.role(1) == DroneRole::member);
    CHECK(f.m.attached(1));
    CHECK(is_member(f.m, 1));
    CHECK(f.m.members().size() == 4);
    CHECK(f.count("attach", "cf2") == 1);
    CHECK(f.m.reshaping(f.t()));
    double dmin = 1e9;
    REQUIRE(f.run_until([&] { return !f.m.reshaping(f.t()); }, 10.0,
                        [&] {
                          dmin = std::min(dmin, min_pair_distance(f.positions({0, 1, 2, 3})));
                        }));
    f.tick();
    CHECK(dmin >= 0.5);
    CHECK(f.max_dp < 0.04);
    CHECK(f.max_dv < 0.06);
    const auto vc = f.m.vc(f.t());
    for (std::size_t i = 0; i < 4; ++i) {
      CHECK((f.out[i].reference.position - vc.position).norm() ==
            doctest::Approx(std::sqrt(2.0)).epsilon(1e-6));
    }
    // And flies the trajectory with the others.
    REQUIRE(f.m.go(f.t()));
    REQUIRE(f.run_until_state(MissionState::holding, 60.0));
    CHECK(f.m.members().size() == 4);
  }

  TEST_CASE("land all while flying: the VC brakes, every drone descends vertically, then stop") {
    // In place: the square's footprints are 2 m apart.
    Flight f(load_ok(kSquare, {{"mission.landing", "in_place"}}));
    f.connect_all();
    f.to_flying();
    f.run_for(6.0);
    const double tl = f.t();
    REQUIRE(f.m.land(tl));
    CHECK(f.m.state() == MissionState::landing);
    const double ramp = f.m.vc_clock().ramp_duration();
    // Braking: the formation stays rigid around the VC, which slows down along its path.
    double last_speed = 1e9;
    f.run_until([&] { return f.m.vc_clock().at_rest(f.t()); }, ramp + 1.0,
                [&] {
                  const auto vc = f.m.vc(f.t());
                  CHECK(vc.velocity.norm() <= last_speed + 1e-12);
                  last_speed = vc.velocity.norm();
                  CHECK(std::abs(vc.position.y()) < 1e-9);
                  for (std::size_t i = 0; i < 4; ++i) {
                    CHECK((f.out[i].reference.position - vc.position).norm() ==
                          doctest::Approx(std::sqrt(2.0)).epsilon(1e-6));
                  }
                });
    CHECK(f.t() - tl == doctest::Approx(ramp).epsilon(0.02).scale(0));
    // Descending: from where each hovers, straight down to its ground z (0).
    f.tick();
    std::vector<Vec3> top(4);
    for (std::size_t i = 0; i < 4; ++i) {
      REQUIRE(f.out[i].kind == DroneOutput::Kind::setpoint);
      top[i] = f.out[i].reference.position;
      CHECK(top[i].z() == doctest::Approx(1.0).epsilon(1e-3));
    }
    std::vector<double> last_z(4, 1e9);
    std::vector<int> stops(4, 0);
    std::vector<bool> was_stopped(4, false);
    REQUIRE(f.run_until_state(MissionState::landed, 20.0, [&] {
      for (std::size_t i = 0; i < 4; ++i) {
        const auto& o = f.out[i];
        if (o.kind == DroneOutput::Kind::setpoint) {
          CHECK_FALSE(was_stopped[i]);
          CHECK(o.reference.position.x() == doctest::Approx(top[i].x()).epsilon(1e-9));
          CHECK(o.reference.position.y() == doctest::Approx(top[i].y()).epsilon(1e-9));
          CHECK(o.reference.position.z() <= last_z[i] + 1e-12);
          last_z[i] = o.reference.position.z();
        } else {
          CHECK(o.kind == DroneOutput::Kind::stop);
          was_stopped[i] = true;
          ++stops[i];
        }
      }
    }));
    for (std::size_t i = 0; i < 4; ++i) CHECK(last_z[i] == doctest::Approx(0.0));
    f.run_for(0.5, [&] {
      for (std::size_t i = 0; i < 4; ++i) {
        if (f.out[i].kind == DroneOutput::Kind::stop) ++stops[i];
      }
    });
    for (std::size_t i = 0; i < 4; ++i) {
      CHECK(stops[i] == 10);
      CHECK(f.out[i].kind == DroneOutput::Kind::none);
      CHECK(f.m.role(i) == DroneRole::ground);
    }
    CHECK(f.m.state() == MissionState::landed);
    CHECK(f.count("landed") == 4);
    CHECK(f.max_dp < 0.03);
    CHECK(f.max_dv < 0.05);
    // And may take off again.
    CHECK(f.m.takeoff(f.t()));
  }

  TEST_CASE("estop all: every output is estop, state emergency") {
    Flight f(load_ok(kSquare));
    f.connect({true, true, true, false});
    f.to_flying();
    f.run_for(3.0);
    REQUIRE(f.m.estop(f.t()));
    CHECK(f.m.state() == MissionState::emergency);
    CHECK(f.m.members().empty());
    f.run_for(1.0, [&] {
      for (std::size_t i = 0; i < 3; ++i) CHECK(f.out[i].kind == DroneOutput::Kind::estop);
      CHECK(f.out[3].kind == DroneOutput::Kind::none);  // absent
    });
    for (std::size_t i = 0; i < 3; ++i) CHECK(f.m.role(i) == DroneRole::estopped);
    CHECK(f.m.state() == MissionState::emergency);
  }

  TEST_CASE("estop one: it stops, the others reshape") {
    Flight f(load_ok(kSquare));
    f.connect_all();
    f.to_flying();
    f.run_for(5.0);
    const std::size_t started = f.count("reshape_started");
    REQUIRE(f.m.estop(f.t(), "cf1"));
    f.collect();
    CHECK(f.m.role(0) == DroneRole::estopped);
    CHECK(f.m.reshaping(f.t()));
    CHECK(f.m.members().size() == 3);
    CHECK(f.m.state() == MissionState::flying);
    f.continuity = {false, true, true, true};
    double dmin = 1e9;
    f.run_for(3.0, [&] {
      CHECK(f.out[0].kind == DroneOutput::Kind::estop);
      dmin = std::min(dmin, min_pair_distance(f.positions({1, 2, 3})));
    });
    CHECK(f.count("reshape_started") == started + 1);
    CHECK(f.count("reshape_completed") == 2);
    CHECK(dmin >= 0.5);
    CHECK(f.max_dp < 0.04);
    CHECK(f.max_dv < 0.06);
    CHECK(f.m.state() == MissionState::flying);
  }

  TEST_CASE("fewer members than min_drones while flying: landing") {
    Flight f(load_ok(kSquare, {{"mission.min_drones", "3"}}));
    f.connect_all();
    f.to_flying();
    f.run_for(5.0);
    f.m.on_link(f.t(), 0, crtp::LinkHealth::lost, f.out[0].reference.position);
    f.run_for(2.0);
    CHECK(f.m.state() == MissionState::flying);  // 3 left: enough
    f.m.on_link(f.t(), 3, crtp::LinkHealth::lost, f.out[3].reference.position);
    f.collect();
    CHECK(f.m.state() == MissionState::landing);
    f.continuity = {false, true, true, false};
    REQUIRE(f.run_until_state(MissionState::landed, 30.0, [&] {
      CHECK(f.out[0].kind == DroneOutput::Kind::none);
      CHECK(f.out[3].kind == DroneOutput::Kind::none);
    }));
    CHECK(f.count("landed", "cf2") == 1);
    CHECK(f.count("landed", "cf3") == 1);
    CHECK(f.max_dp < 0.04);
    CHECK(f.max_dv < 0.06);
  }

  TEST_CASE("a formation change while holding reshapes to the new shape") {
    Flight f(load_ok(kSquare));
    f.connect_all();
    f.to_holding();
    formation::ShapeSpec line;
    line.kind = formation::ShapeKind::line;
    line.spacing = 1.0;
    REQUIRE(f.m.change_formation(f.t(), line));
    CHECK(f.m.shape().kind == formation::ShapeKind::line);
    REQUIRE(f.run_until([&] { return !f.m.reshaping(f.t()); }, 10.0));
    f.tick();
    std::vector<double> ys;
    for (std::size_t i = 0; i < 4; ++i) {
      CHECK(std::abs(f.out[i].reference.position.x()) < 1e-9);
      ys.push_back(f.out[i].reference.position.y());
    }
    std::sort(ys.begin(), ys.end());
    for (std::size_t i = 1; i < 4; ++i) CHECK(ys[i] - ys[i - 1] == doctest::Approx(1.0));
    // An infeasible shape is refused.
    line.spacing = 0.2;  // below d_min
    CHECK(code(f.m.change_formation(f.t(), line)) == "infeasible");
  }

  TEST_CASE("go with a new trajectory once the VC is at rest at the end of the first") {
    Flight f(load_ok(kSquare));
    f.connect_all();
    f.to_flying();
    REQUIRE(f.run_until_state(MissionState::holding, 60.0));
    const auto vc = f.m.vc(f.t());
    formation::TrajectorySpec spec = f.cfg.trajectory;
    spec.start = vc.position;
    spec.start_yaw = vc.yaw;
    spec.segments = {formation::LineSegment{Vec3(12, 3, 1), 0.0}};
    auto traj = formation::VcTrajectory::build(spec);
    REQUIRE(traj.has_value());
    REQUIRE(f.m.go(f.t(), std::move(*traj)));
    CHECK(f.m.state() == MissionState::flying);
    REQUIRE(f.run_until_state(MissionState::holding, 60.0));
    CHECK((f.m.vc(f.t()).position - Vec3(12, 3, 1)).norm() < 1e-6);
    CHECK(f.max_dp < 0.03);
    CHECK(f.max_dv < 0.05);
  }

  TEST_CASE("land one member: it brakes and descends alone, the others reshape and fly on") {
    Flight f(load_ok(kSquare));
    f.connect_all();
    f.to_flying();
    f.run_for(5.0);
    REQUIRE(f.m.land(f.t(), "cf4"));
    f.collect();
    CHECK(f.m.role(3) == DroneRole::solo);
    CHECK_FALSE(is_member(f.m, 3));
    CHECK(f.m.members().size() == 3);
    CHECK(f.count("land", "cf4") == 1);
    double dmin = 1e9;
    REQUIRE(
        f.run_until([&] { return f.m.role(3) == DroneRole::ground; }, 15.0,
                    [&] { dmin = std::min(dmin, min_pair_distance(f.positions(f.streaming()))); }));
    CHECK(f.count("landed", "cf4") == 1);
    CHECK(dmin >= 0.5);
    CHECK(f.m.state() == MissionState::flying);
    CHECK(f.max_dp < 0.04);
    CHECK(f.max_dv < 0.06);
  }

  TEST_CASE("a drone lost while taking off is left out; the others assemble without it") {
    Flight f(load_ok(kSquare));
    f.connect_all();
    REQUIRE(f.m.takeoff(f.t()));
    f.run_for(1.0);
    f.m.on_link(f.t(), 2, crtp::LinkHealth::lost, std::nullopt);
    CHECK(f.m.role(2) == DroneRole::lost);
    CHECK(f.m.members() == std::vector<std::size_t>{0, 1, 3});
    REQUIRE(f.run_until_state(MissionState::hovering, 10.0));
    CHECK(f.out[2].kind == DroneOutput::Kind::none);
    REQUIRE(f.m.assemble(f.t()));
    REQUIRE(f.run_until_state(MissionState::holding, 30.0));
    CHECK(min_pair_distance(f.positions({0, 1, 3})) == doctest::Approx(2.0).epsilon(1e-6));
  }

  TEST_CASE("take off, land, and take off again from where the drones landed") {
    Flight f(load_ok(kSquare));
    f.connect_all();
    f.to_hovering();
    REQUIRE(f.m.land(f.t()));  // from hovering: straight down
    CHECK(f.m.state() == MissionState::landing);
    REQUIRE(f.run_until_state(MissionState::landed, 10.0));
    f.run_for(0.5);
    for (std::size_t i = 0; i < 4; ++i) {
      CHECK((f.out[i].reference.position - f.cfg.drones[i].initial_position).norm() < 1e-9);
    }
    REQUIRE(f.m.takeoff(f.t()));
    REQUIRE(f.run_until_state(MissionState::hovering, 10.0));
    CHECK(f.max_dp < 0.03);
  }

  // Was a bug (fixed: the last reference is the fallback): a second take-off without
  // position telemetry (telemetry.period_s: 0, or no on_position) started every drone's
  // climb at its *configured* initial position, not where it landed. kSquare: fly the
  // 12 m line, land (cf1 lands at (12, -1.41, 0)), take off again: expected the first climb
  // reference at (12, -1.41, ~0), got (0, -1.5, ~0), a 12 m jump. The last reference
  // (where the mission landed it) would be the right fallback.
  TEST_CASE("a second take-off starts where the drones landed, without telemetry") {
    Flight f(load_ok(kSquare, {{"mission.landing", "in_place"}}));  // not where they started
    f.connect_all();
    f.to_flying();
    REQUIRE(f.run_until_state(MissionState::holding, 60.0));
    REQUIRE(f.m.land(f.t()));
    REQUIRE(f.run_until_state(MissionState::landed, 30.0));
    f.run_for(0.5);
    std::vector<Vec3> landed_at;
    for (std::size_t i = 0; i < 4; ++i) landed_at.push_back(f.out[i].reference.position);
    REQUIRE(f.m.takeoff(f.t()));
    f.tick();
    for (std::size_t i = 0; i < 4; ++i) {
      CAPTURE(i);
      CHECK((f.out[i].reference.position - landed_at[i]).norm() < 0.01);
    }
  }

  TEST_CASE("detach and attach on the ground decide who takes off") {
    Flight f(load_ok(kSquare));
    f.connect_all();
    REQUIRE(f.m.detach(f.t(), "cf3"));
    CHECK_FALSE(f.m.attached(2));
    REQUIRE(f.m.takeoff(f.t()));
    CHECK(f.m.members() == std::vector<std::size_t>{0, 1, 3});
    f.tick();
    CHECK(f.out[2].kind == DroneOutput::Kind::none);
    REQUIRE(f.run_until_state(MissionState::hovering, 10.0));
    REQUIRE(f.m.land(f.t()));
    REQUIRE(f.run_until_state(MissionState::landed, 10.0));
    REQUIRE(f.m.attach(f.t(), "cf3"));
    CHECK(f.m.attached(2));
    f.run_for(0.5);
    REQUIRE(f.m.takeoff(f.t()));
    CHECK(f.m.members().size() == 4);
  }

  TEST_CASE("the references during a whole flight keep d_min and are continuous") {
    Flight f(load_ok(kSquare));
    f.connect_all();
    double dmin = 1e9;
    auto each = [&] {
      const auto s = f.streaming();
      if (s.size() == 4) dmin = std::min(dmin, min_pair_distance(f.positions(s)));
    };
    REQUIRE(f.m.takeoff(f.t()));
    REQUIRE(f.run_until_state(MissionState::hovering, 10.0, each));
    REQUIRE(f.m.assemble(f.t()));
    REQUIRE(f.run_until_state(MissionState::holding, 30.0, each));
    REQUIRE(f.m.go(f.t()));
    REQUIRE(f.run_until_state(MissionState::holding, 60.0, each));
    REQUIRE(f.m.land(f.t()));
    REQUIRE(f.run_until_state(MissionState::landed, 90.0, each));  // home, 12 m at 0.5 m/s
    CHECK(dmin >= 0.5);
    CHECK(f.max_dp < 0.03);
    CHECK(f.max_dv < 0.05);
  }

  // ---- Landing on pads ----

  // Every drone's reference (flying, stopping or on the ground: where it is), every tick.
  struct Separation {
    double closest = 1e9, t = 0.0;
    std::size_t i = 0, j = 0;
    void add(const Flight& f) {
      for (std::size_t a = 0; a < f.n(); ++a) {
        for (std::size_t b = a + 1; b < f.n(); ++b) {
          const double d = (f.out[a].reference.position - f.out[b].reference.position).norm();
          if (d < closest) *this = {d, f.t(), a, b};
        }
      }
    }
  };

  // Landed: every drone on the ground on its own pad (expected: the config's), pairwise at
  // least d_min apart.
  void check_on_pads(Flight & f, const std::vector<Vec3>& pads) {
    f.run_for(0.5);
    for (std::size_t i = 0; i < f.n(); ++i) {
      CAPTURE(f.cfg.drones[i].name);
      CHECK(f.m.role(i) == DroneRole::ground);
      CHECK(f.out[i].kind == DroneOutput::Kind::none);
      CHECK((f.out[i].reference.position - pads[i]).norm() < 1e-6);
      for (std::size_t j = i + 1; j < f.n(); ++j) {
        CHECK((f.out[i].reference.position - f.out[j].reference.position).norm() >=
              f.cfg.formation.limits.d_min);
      }
    }
  }

  std::vector<Vec3> initial_positions(const config::FlightConfig& c) {
    std::vector<Vec3> p;
    for (const auto& d : c.drones) p.push_back(d.initial_position);
    return p;
  }

  // Was a bug (the safety issue, part 3): the landing went straight down from the slots, so
  // stacked layers landed on each other (paper-12: drone0 and drone1 0.000 m apart at
  // (0.75, -1.30, 0), drone2 and drone3 likewise, ...). Expected: every drone on its own
  // pad (its initial_position, mission.landing's default), no pair ever below d_min.
  TEST_CASE("paper-12's two layers land, each drone on its own pad, never closer than d_min") {
    for (const bool early : {false, true}) {
      CAPTURE(early);
      Flight f(load_ok(kLayers12));
      f.connect_all();
      f.to_flying();
      if (early) {
        f.run_for(12.0);  // half way round the helix: the formation faces back
      } else {
        REQUIRE(f.run_until_state(MissionState::holding, 60.0));
      }
      REQUIRE(f.m.land(f.t()));
      f.collect();
      Separation sep;
      REQUIRE(f.run_until_state(MissionState::landed, 180.0, [&] { sep.add(f); }));
      CAPTURE(sep.i);
      CAPTURE(sep.j);
      CAPTURE(sep.t);
      CHECK(sep.closest >= f.cfg.formation.limits.d_min);
      check_on_pads(f, initial_positions(f.cfg));
      // Not only the first in the list: an upper-layer drone of the second dongle.
      CHECK((f.out[7].reference.position - Vec3(-5, -1.5, 0)).norm() < 1e-6);
      CHECK(f.count("landed") == 12);
      CHECK(f.count("landing_planned") >= 1);
      CHECK(f.count("landing_unsafe") == 0);
      CHECK(f.max_dp < 0.03);
      CHECK(f.max_dv < 0.05);
    }
  }

  TEST_CASE("landing in place with stacked layers: home instead, and an event says why") {
    Flight f(load_ok(kLayers12, {{"mission.landing", "in_place"}}));
    f.connect_all();
    f.to_flying();
    REQUIRE(f.run_until_state(MissionState::holding, 60.0));
    REQUIRE(f.m.land(f.t()));
    Separation sep;
    REQUIRE(f.run_until_state(MissionState::landed, 180.0, [&] { sep.add(f); }));
    const auto* fallback = f.last("landing_fallback");
    REQUIRE(fallback != nullptr);
    CAPTURE(fallback->detail);
    CHECK(fallback->detail.find("landing home instead: not in_place: the footprints of drones") !=
          std::string::npos);
    CHECK(fallback->detail.find("0.000 m apart horizontally, below d_min 0.500 m") !=
          std::string::npos);
    CHECK(sep.closest >= f.cfg.formation.limits.d_min);
    check_on_pads(f, initial_positions(f.cfg));
  }

  TEST_CASE("landing on configured pads: each drone on its own, the order kept") {
    std::string yaml = kSquare;
    const auto pad = [&](const char* name, const char* p) {
      const std::string key = std::string("name: ") + name + ",";
      const auto at = yaml.find("}", yaml.find(key));
      yaml.insert(at, std::string(", landing_pad: ") + p + " ");
    };
    // Ahead of the end of the line, in the reverse order of the start.
    pad("cf1", "[13, 1.5, 0]");
    pad("cf2", "[13, 0.5, 0]");
    pad("cf3", "[13, -0.5, 0.2]");
    pad("cf4", "[13, -1.5, 0]");
    Flight f(load_ok(yaml, {{"mission.landing", "pads"}}));
    f.connect_all();
    f.to_flying();
    REQUIRE(f.run_until_state(MissionState::holding, 60.0));
    REQUIRE(f.m.land(f.t()));
    Separation sep;
    REQUIRE(f.run_until_state(MissionState::landed, 90.0, [&] { sep.add(f); }));
    CHECK(sep.closest >= f.cfg.formation.limits.d_min);
    check_on_pads(f, {Vec3(13, 1.5, 0), Vec3(13, 0.5, 0), Vec3(13, -0.5, 0.2), Vec3(13, -1.5, 0)});
    CHECK(f.count("landing_fallback") == 0);
  }

  TEST_CASE("a drone on the ground counts: no landing on it, the next safe plan instead") {
    std::string yaml = kSquare;
    const auto pad = [&](const char* name, const char* p) {
      const std::string key = std::string("name: ") + name + ",";
      const auto at = yaml.find("}", yaml.find(key));
      yaml.insert(at, std::string(", landing_pad: ") + p + " ");
    };
    // cf1's pad 0.2 m from where cf4 stays on the ground (its initial position).
    pad("cf1", "[0.2, 1.5, 0]");
    pad("cf2", "[0, -0.5, 0]");
    pad("cf3", "[0, 0.5, 0]");
    pad("cf4", "[0, 3, 0]");
    Flight f(load_ok(
        yaml, {{"mission.landing", "pads"}, {"trajectory.waypoints", "[[0, 0, 1], [3, 0, 1]]"}}));
    f.connect_all();
    REQUIRE(f.m.detach(f.t(), "cf4"));  // it does not fly
    f.to_flying();
    REQUIRE(f.run_until_state(MissionState::holding, 60.0));
    REQUIRE(f.m.land(f.t()));
    f.collect();
    Separation sep;
    REQUIRE(f.run_until_state(MissionState::landed, 90.0, [&] { sep.add(f); }));
    CHECK(sep.closest >= f.cfg.formation.limits.d_min);
    const auto* fallback = f.last("landing_fallback");
    REQUIRE(fallback != nullptr);
    CAPTURE(fallback->detail);
    CHECK(fallback->detail.find("landing in_place instead: not pads: ") != std::string::npos);
    CHECK(fallback->detail.find("drone 0 would descend") != std::string::npos);
    f.run_for(0.5);
    CHECK((f.out[3].reference.position - Vec3(0, 1.5, 0)).norm() < 1e-9);  // never moved
    for (std::size_t i = 0; i < 3; ++i) {
      CHECK(f.m.role(i) == DroneRole::ground);
      CHECK((f.out[i].reference.position - f.out[3].reference.position).norm() >= 0.5);
    }
  }

  // Two drones stacked (a vertical line) whose pads each have a drone on the ground 0.2 m
  // from them: neither home nor in place is safe, one at a time neither. They used to hold
  // there until the mission timed out (an hour: on hardware, until the batteries die); now
  // each lands on the nearest free spot beside its pad, none on a drone on the ground.
  TEST_CASE("pads taken and no footprint free: they land beside their pads, not hover") {
    std::string yaml = kSquare;
    yaml.replace(yaml.find("[0, -1.5, 0]"), 12, "[0, -1.0, 0]");
    yaml.replace(yaml.find("[0, -0.5, 0]"), 12, "[0, 1.0, 0]");
    yaml.replace(yaml.find("[0, 0.5, 0]"), 11, "[0.2, -1.0, 0]");
    yaml.replace(yaml.find("[0, 1.5, 0]"), 11, "[0.2, 1.0, 0]");
    yaml.replace(yaml.find("shape: polygon, side: 2.0,"), 26,
                 "shape: line, axis: vertical, spacing: 1.0,");
    Flight f(load_ok(yaml, {{"trajectory.waypoints", "[[0, 0, 1.5], [2, 0, 1.5]]"}}));
    f.connect_all();
    REQUIRE(f.m.detach(f.t(), "cf3"));
    REQUIRE(f.m.detach(f.t(), "cf4"));
    f.to_flying();
    REQUIRE(f.run_until_state(MissionState::holding, 60.0));
    REQUIRE(f.m.land(f.t()));
    f.collect();
    Separation sep;
    REQUIRE(f.run_until_state(MissionState::landed, 120.0, [&] { sep.add(f); }));
    CHECK(sep.closest >= f.cfg.formation.limits.d_min);
    CHECK(f.count("landing_unsafe") == 0);
    const auto* planned = f.last("landing_planned");
    REQUIRE(planned != nullptr);
    CAPTURE(planned->detail);
    CHECK(planned->detail.find("pad is taken") != std::string::npos);
    f.run_for(0.5);
    for (std::size_t i = 0; i < 2; ++i) {
      CAPTURE(i);
      CHECK(f.m.role(i) == DroneRole::ground);
      const Vec3 at = f.out[i].reference.position;
      CHECK(at.z() == doctest::Approx(0.0));
      for (std::size_t k = 2; k < 4; ++k) {  // the drones on the ground
        CHECK((at - f.out[k].reference.position).norm() >= f.cfg.formation.limits.d_min - 1e-9);
      }
    }
  }
}
