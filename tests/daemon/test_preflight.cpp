// Preflight's verdicts from facts written out by hand: each check's go, no-go and
// unchecked, and the reasons a no-go gives.
#include <doctest/doctest.h>

#include "daemon/preflight.hpp"

namespace {

using namespace flockd;
using daemon::BatteryLevel;
using daemon::PreflightFacts;
using daemon::run_preflight;
using daemon::Verdict;

// A drone that passes everything: a clean link, verified parameters, on its pad, charged.
PreflightFacts good() {
  PreflightFacts f;
  f.name = "cf2";
  f.ack_rate = 0.99;
  f.latency_ms = 1.2;
  f.power_detector_rate = 1.0;
  f.rssi_dbm = -42.4;  // a Crazyradio 2.0 from 5.3 measures it
  f.params = "verified";
  f.position = formation::Vec3(1.0, 0.02, 0.0);
  f.start = formation::Vec3(1.0, 0.0, 0.0);
  f.battery_watched = true;
  f.battery_v = 4.15;
  f.battery_level = BatteryLevel::ok;
  f.supervisor_watched = true;
  f.supervisor_info = 0x020E;  // armed, auto-armed, can fly, trajectory finished
  f.protocol_version = 12;
  f.firmware_version = "2026.04";
  f.radio = 1;
  f.air_share = 0.42;  // six drones at 100 Hz on a Crazyradio 2.0 (paper-12's radio 1)
  f.dongle_kind = "Crazyradio 2.0 (inline)";
  return f;
}

const daemon::PreflightCheck& check_of(const daemon::DronePreflight& d, const std::string& name) {
  for (const auto& c : d.checks) {
    if (c.name == name) return c;
  }
  FAIL("no check " << name);
  return d.checks.front();
}

Verdict verdict_of(const daemon::DronePreflight& d, const std::string& check) {
  for (const auto& c : d.checks) {
    if (c.name == check) return c.verdict;
  }
  FAIL("no check " << check);
  return Verdict::go;
}

const config::PreflightConfig kLimits{};  // 0.9 acks, 10 ms
constexpr double kTolerance = 0.25;

}  // namespace

TEST_SUITE("preflight") {
  TEST_CASE("a good drone: go on every check") {
    const auto d = run_preflight(good(), kLimits, kTolerance);
    CHECK(d.go());
    CHECK(d.reasons().empty());
    REQUIRE(d.checks.size() == 8);
    for (const auto& c : d.checks) CHECK_MESSAGE(c.verdict == Verdict::go, c.name);
    CHECK(check_of(d, "link").value == "OK, 0.99 acks, 0.00 retries, 1.2 ms, -42 dBm");
    CHECK(check_of(d, "battery").value == "4.15 V at rest");
    CHECK(check_of(d, "firmware").value == "protocol 12, 2026.04");
    CHECK(check_of(d, "supervisor").value == "can fly");
    CHECK(check_of(d, "air").value == "radio 1: 0.42 s a second on a Crazyradio 2.0 (inline)");
  }

  TEST_CASE("mocap (external positioning): tracked on its pad, its estimate agreeing") {
    auto f = good();  // estimate (1, 0.02, 0), start (1, 0, 0)
    CHECK(run_preflight(f, kLimits, kTolerance).checks.size() == 8);  // onboard: no mocap row
    f.mocap_used = true;
    f.mocap_position = formation::Vec3(1.0, 0.01, 0.0);
    auto d = run_preflight(f, kLimits, kTolerance);
    CHECK(d.go());
    CHECK(check_of(d, "mocap").value == "0.01 m from its start, estimate 0.01 m off");
    // Its body is another drone's, half a metre away: both distances are 0.50 m.
    f.mocap_position = formation::Vec3(1.5, 0.0, 0.0);
    d = run_preflight(f, kLimits, kTolerance);
    CHECK_FALSE(d.go());
    CHECK(d.reasons() ==
          "mocap: the mocap sees it 0.50 m from its start, more than 0.25; its estimate is "
          "0.50 m from the mocap's pose: its filter has not converged, or its body is another "
          "drone's");
    CHECK_FALSE(d.misplaced_only());  // a per-drone no-go, not the whole take-off
    f.mocap_position.reset();
    f.mocap_state = "lost";
    d = run_preflight(f, kLimits, kTolerance);
    CHECK(d.reasons() == "mocap: the motion capture does not track it (lost)");
  }

  TEST_CASE("air: more than the dongle has is a no-go; near it, a go that says so") {
    // paper-12's radio on a Crazyradio PA: 600 setpoints/s + 6 echoes/s need 1.03 s a second
    // (flockd --check-config).
    auto f = good();
    f.air_share = 1.03;
    f.dongle_kind = "Crazyradio PA";
    auto d = run_preflight(f, kLimits, kTolerance);
    CHECK_FALSE(d.go());
    CHECK(d.reasons() ==
          "air: radio 1 is asked for 1.03 s of air a second: it cannot stream this (flockd "
          "--check-config says what fits)");
    f.air_share = 0.9;  // above the 0.85 headroom (air_budget.hpp)
    d = run_preflight(f, kLimits, kTolerance);
    CHECK(d.go());
    CHECK(check_of(d, "air").value ==
          "radio 1: 0.90 s a second on a Crazyradio PA, no room for retransmissions");
    f.air_share.reset();  // its dongle not open
    d = run_preflight(f, kLimits, kTolerance);
    CHECK(d.go());
    CHECK(verdict_of(d, "air") == Verdict::unchecked);
  }

  TEST_CASE("an unacked, a retrying, a slow and a lost link are no-go") {
    auto f = good();
    f.ack_rate = 0.71;  // 30 % injected loss
    auto d = run_preflight(f, kLimits, kTolerance);
    CHECK_FALSE(d.go());
    CHECK(d.reasons() == "link: 0.71 of its packets acked, fewer than 0.90");
    f = good();
    f.mean_retries = 1.04;  // 30 % loss each way: acked, after a retry a packet
    CHECK(run_preflight(f, kLimits, kTolerance).reasons() ==
          "link: 1.04 retransmissions per acked packet, more than 0.50");
    f = good();
    f.latency_ms = 12.5;
    CHECK(run_preflight(f, kLimits, kTolerance).reasons() ==
          "link: median latency 12.5 ms, above 10.0 ms");
    f = good();
    f.health = crtp::LinkHealth::lost;
    CHECK(run_preflight(f, kLimits, kTolerance).reasons() == "link: the link is lost");
    // Exactly at the limits: go.
    f = good();
    f.ack_rate = 0.9;
    f.mean_retries = 0.5;
    f.latency_ms = 10.0;
    CHECK(run_preflight(f, kLimits, kTolerance).go());
  }

  TEST_CASE("the signal: weaker than min_rssi_dbm is a no-go; without a measure, only shown") {
    auto f = good();
    f.rssi_dbm = -83.0;
    f.power_detector_rate = 0.0;
    auto d = run_preflight(f, kLimits, kTolerance);
    CHECK_FALSE(d.go());
    CHECK(d.reasons() == "link: its acks arrive at -83 dBm, weaker than -80 dBm");
    CHECK(check_of(d, "link").value == "OK, 0.99 acks, 0.00 retries, 1.2 ms, -83 dBm");
    f.rssi_dbm = -80.0;  // at the limit: go
    CHECK(run_preflight(f, kLimits, kTolerance).go());
    config::PreflightConfig strict;
    strict.min_rssi_dbm = -60.0;
    f.rssi_dbm = -61.0;
    CHECK(run_preflight(f, strict, kTolerance).reasons() ==
          "link: its acks arrive at -61 dBm, weaker than -60 dBm");

    // A PA or a 2.0 before 5.3: the power detector's share, no verdict on it.
    f = good();
    f.rssi_dbm.reset();
    f.power_detector_rate = 0.25;
    d = run_preflight(f, strict, kTolerance);
    CHECK(d.go());
    CHECK(check_of(d, "link").value == "OK, 0.99 acks, 0.00 retries, 1.2 ms, 0.25 above -64 dBm");
    // Nothing acked yet: no share to show (and no 0.00 that reads as a weak signal).
    f.power_detector_rate.reset();
    CHECK(check_of(run_preflight(f, strict, kTolerance), "link").value ==
          "OK, 0.99 acks, 0.00 retries, 1.2 ms");
  }

  TEST_CASE("a battery below takeoff_min_v at rest is no-go; one never read is unchecked") {
    auto f = good();
    f.battery_v = 3.61;
    auto d = run_preflight(f, kLimits, kTolerance);
    CHECK(verdict_of(d, "battery") == Verdict::no_go);
    CHECK(d.reasons() == "battery: 3.61 V at rest, below 3.80 V");
    f.takeoff_min_v = 3.6;  // its type's, a smaller margin
    CHECK(run_preflight(f, kLimits, kTolerance).go());
    // Critical in an earlier flight: no-go even after it recovered at rest.
    f = good();
    f.battery_level = BatteryLevel::critical;
    CHECK(verdict_of(run_preflight(f, kLimits, kTolerance), "battery") == Verdict::no_go);
    // SITL: no pm variables. Unchecked, not a no-go.
    f = good();
    f.battery_v.reset();
    f.battery_level = BatteryLevel::unknown;
    f.battery_log_error = "the drone has no log variable pm.vbat, pm.state";
    d = run_preflight(f, kLimits, kTolerance);
    CHECK(verdict_of(d, "battery") == Verdict::unchecked);
    CHECK(d.go());
    CHECK(check_of(d, "battery").detail == "the drone has no log variable pm.vbat, pm.state");
    f.battery_watched = false;
    CHECK(check_of(run_preflight(f, kLimits, kTolerance), "battery").value == "off");
  }

  TEST_CASE("the supervisor: locked, tumbled, crashed, not armed are no-go; none is unchecked") {
    // Bit n-1 is query n: 0x40 locked, 0x20 tumbled, 0x80 crashed, 0x08 can fly, 0x02 armed.
    auto f = good();
    f.supervisor_info = 0x0046;  // armed, auto-armed, locked (an e-stop), cannot fly
    auto d = run_preflight(f, kLimits, kTolerance);
    CHECK(d.reasons() == "supervisor: the supervisor says locked (an emergency stop: reboot it)");
    f.supervisor_info = 0x002E;  // can fly, but tumbled
    CHECK(run_preflight(f, kLimits, kTolerance).reasons() ==
          "supervisor: the supervisor says tumbled");
    f.supervisor_info = 0x00A6;  // tumbled and crashed
    CHECK(run_preflight(f, kLimits, kTolerance).reasons() ==
          "supervisor: the supervisor says tumbled, crashed");
    f.supervisor_info = 0x0001;  // can be armed, not armed (a firmware that needs arming)
    CHECK(run_preflight(f, kLimits, kTolerance).reasons() ==
          "supervisor: the supervisor says cannot fly: not armed");
    f.supervisor_info.reset();
    f.supervisor_log_error = "the drone has no log variable supervisor.info";
    d = run_preflight(f, kLimits, kTolerance);
    CHECK(d.go());
    CHECK(check_of(d, "supervisor").verdict == Verdict::unchecked);
  }

  TEST_CASE("the firmware: an older CRTP protocol is no-go; no answer is unchecked") {
    auto f = good();
    f.protocol_version = 6;  // firmware before 2023.11
    f.firmware_version = "2023.06";
    auto d = run_preflight(f, kLimits, kTolerance);
    CHECK(check_of(d, "firmware").value == "protocol 6, 2023.06");
    CHECK(d.reasons() ==
          "firmware: CRTP protocol 6, older than 7 (preflight.min_protocol): update its firmware");
    f.protocol_version = 7;  // 2023.11: the oldest let fly
    CHECK(run_preflight(f, kLimits, kTolerance).go());
    f.protocol_version.reset();
    f.firmware_version.reset();
    f.version_error = "no reply to the version request: no reply in 1.000 s (5 transmissions)";
    d = run_preflight(f, kLimits, kTolerance);
    CHECK(d.go());
    CHECK(check_of(d, "firmware").verdict == Verdict::unchecked);
    CHECK(check_of(d, "firmware").detail == f.version_error);
  }

  TEST_CASE("parameters not verified, no telemetry, off its pad") {
    auto f = good();
    f.params = "refused";
    f.refusal = "firmware_params: stabilizer.controller wrote 2, read back 1";
    CHECK(run_preflight(f, kLimits, kTolerance).reasons() ==
          "params: firmware_params: stabilizer.controller wrote 2, read back 1");
    f = good();
    f.params = "writing";
    CHECK(run_preflight(f, kLimits, kTolerance).reasons() == "params: not verified yet (writing)");
    f = good();
    f.params = "none";
    CHECK(run_preflight(f, kLimits, kTolerance).go());

    f = good();
    f.position.reset();
    auto d = run_preflight(f, kLimits, kTolerance);
    CHECK(verdict_of(d, "telemetry") == Verdict::no_go);
    CHECK(verdict_of(d, "position") == Verdict::unchecked);
    CHECK_FALSE(d.misplaced_only());

    f = good();
    f.position = formation::Vec3(1.3, 0.4, 0.0);  // 0.5 m off: on another's pad
    d = run_preflight(f, kLimits, kTolerance);
    CHECK(verdict_of(d, "position") == Verdict::no_go);
    CHECK(d.misplaced_only());
    CHECK(d.reasons() == "position: 0.50 m from (1.00, 0.00, 0.00), more than 0.25 m");
    f.battery_v = 3.5;
    CHECK_FALSE(run_preflight(f, kLimits, kTolerance).misplaced_only());
  }
}
