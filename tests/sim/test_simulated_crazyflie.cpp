// The simulated Crazyflie straight on the air (RadioMedium, no dongle): the radio chip's
// safelink and ESB behaviour, the commander watchdog, the high-level commander, the
// supervisor, param and log, platform services, and faults. Simulated clock throughout.

#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "crtp/high_level_codec.hpp"
#include "crtp/localization_codec.hpp"
#include "crtp/param_log_codec.hpp"
#include "crtp/platform_codec.hpp"
#include "crtp/setpoint_codec.hpp"
#include "crtp/supervisor_codec.hpp"
#include "sim/power.hpp"
#include "sim_test_support.hpp"

namespace {

// doctest's Approx allows epsilon * (1 + |value|) by default, which for the small values
// here would accept almost anything: every comparison is relative to the value alone.
doctest::Approx approx(double value) {
  return doctest::Approx(value).scale(0.0);
}

using namespace flockd;
using namespace flockd::crtp;
using namespace flockd::sim;
using namespace flockd::sim::test;

constexpr std::uint8_t kEnoent = 2;
constexpr std::uint8_t kEbusy = 16;
constexpr std::uint8_t kEacces = 13;
constexpr std::uint8_t kEexist = 17;
constexpr std::uint8_t kE2big = 7;

CrtpPacket position(float x, float y, float z) {
  return encode_position_setpoint({{x, y, z}, 0.0f}).value();
}

// What the daemon streams: a point on a straight line along x at vx, with feed-forward.
CrtpPacket full_state_on_x(float x, float vx, float z) {
  FullStateSetpoint f;
  f.position = {x, 0.0f, z};
  f.velocity = {vx, 0.0f, 0.0f};
  return encode_full_state_setpoint(f).value();
}

}  // namespace

TEST_CASE("safelink: FF 05 01 is echoed, then empty acks carry the down bit") {
  World w;
  REQUIRE(w.link.enable_safelink());
  CHECK(w.cf.snapshot().safelink);
  // Toggles restart at up = down = 1 on the Crazyflie, 0/0 on the host.
  CHECK(w.link.poll().ack == bytes({0xF3}));
  CHECK(w.link.poll().ack == bytes({0xF7}));
  CHECK(w.link.poll().ack == bytes({0xF3}));
}

TEST_CASE("safelink: a repeated uplink bit is acked but not forwarded") {
  World w;
  REQUIRE(w.link.enable_safelink());
  const auto sp = position(0.0f, 0.0f, 0.5f);
  CHECK(w.link.send_but_lose_ack(wire_of(sp)).acked);
  CHECK(w.cf.received().size() == 1);
  // The host did not see the ack and sends the same bytes again.
  CHECK(w.link.resend().acked);
  CHECK(w.cf.received().size() == 1);
  CHECK(w.cf.snapshot().counters.duplicates_dropped == 1);
  CHECK(w.cf.snapshot().counters.setpoints == 1);
  // The next packet carries the toggled bit and goes through.
  CHECK(w.link.send(sp).acked);
  CHECK(w.cf.received().size() == 2);
  CHECK(w.cf.snapshot().counters.setpoints == 2);
}

TEST_CASE("safelink: the last downlink packet is sent again while the host's down bit stays") {
  World w;
  REQUIRE(w.link.enable_safelink());
  // The reply is queued while the ack of the request is already chosen: it rides the next.
  const auto req = w.link.send(encode_version_request(VersionCommand::protocol_version));
  CHECK(req.ack == bytes({0xF3}));
  const auto lost = w.link.send_but_lose_ack(bytes({0xFF}));
  // 13:1 reply, tagged with down bit 1: D1 -> D5; [0x00, protocol version 12 as i32].
  CHECK(lost.ack == bytes({0xD5, 0x00, 0x0C, 0x00, 0x00, 0x00}));
  const auto again = w.link.resend();
  CHECK(again.ack == lost.ack);
  REQUIRE(again.accepted.has_value());
  CHECK(decode_protocol_version_reply(packet(*again.accepted)).value() == 12);
  const auto c = w.cf.snapshot().counters;
  CHECK(c.downlink_retransmitted == 1);
  CHECK(c.duplicates_dropped == 1);
  // Delivered: the next ack is empty again, bit back to 0.
  CHECK(w.link.poll().ack == bytes({0xF3}));
}

TEST_CASE("without safelink every copy is forwarded and empty acks alternate") {
  World w;
  const auto sp = position(0.0f, 0.0f, 0.5f);
  CHECK(w.link.raw(wire_of(sp)).ack == bytes({0xF3}));
  CHECK(w.link.raw(wire_of(sp)).ack == bytes({0xF7}));
  CHECK(w.cf.received().size() == 2);
  CHECK(w.cf.snapshot().counters.setpoints == 2);
}

// crazyflie2-nrf-firmware esb.c, esbInterruptHandler: every packet with a good CRC on the
// own address is pushed to the receive ring unless safelink is on and its uplink bit is the
// stored one; the ESB packet id is never compared. So without safelink each retransmission
// after a lost ack reaches the STM32 again: the setpoint is run four times.
TEST_CASE("without safelink every ESB retransmission is processed again") {
  World w;
  w.cf.set_packet_loss(0.0, 1.0);
  const auto e = w.link.raw(wire_of(position(0.0f, 0.0f, 0.5f)), 3);
  CHECK_FALSE(e.acked);
  CHECK(e.retries == 3);
  const auto c = w.cf.snapshot().counters;
  CHECK(c.unicast_heard == 4);
  CHECK(c.esb_retransmissions == 3);
  CHECK(c.downlink_lost == 4);
  CHECK(c.forwarded == 4);
  CHECK(c.setpoints == 4);
  CHECK(w.cf.received().size() == 4);
}

// The same request, one lost ack. esb.c: the retransmission is forwarded again, so the
// STM32 answers twice (platformservice.c answers every version request). setupTx(false,
// false) without safelink moves the ack ring on for every packet received: the first reply
// rode the lost ack and counts as sent; the host sees only the second.
TEST_CASE("without safelink a repeated request is answered twice, a reply in a lost ack is gone") {
  World w;
  w.cf.set_packet_loss(0.0, 1.0);
  const auto request = wire_of(encode_version_request(VersionCommand::protocol_version));
  const auto e = w.link.raw(request, 1);  // two attempts, both heard, neither ack arrives
  CHECK_FALSE(e.acked);
  CHECK(w.cf.received().size() == 2);
  CHECK(w.cf.snapshot().radio_queue == 2);  // two replies in the ack ring
  w.cf.set_packet_loss(0.0, 0.0);
  // The second attempt's (lost) ack carried reply 1; this poll takes reply 2.
  const auto first = w.link.raw(bytes({0xFF}));
  REQUIRE(first.ack.size() == 6);
  CHECK(decode_protocol_version_reply(packet(first.ack)).value() == 12);
  CHECK(w.cf.snapshot().radio_queue == 1);  // reply 2 leaves the ring at the next packet
  const auto next = w.link.raw(bytes({0xFF}));
  CHECK(next.ack.size() == 1);  // an empty ack: nothing else was queued
}

// The downlink queue (crtp.c): CRTP_TX_QUEUE_SIZE 200, and crtpTxTask retries forever, so
// queued telemetry is not thrown away but waits; only the non-blocking senders (log.c
// logRunBlock's crtpSendPacket) drop, when the queue is full. A blocking sender's reply
// (platformservice.c, crtpSendPacketBlock) waits its turn behind the queue. The radiolink.c
// link counts as connected while any packet, broadcasts included, came within 1 s, so
// broadcasts keep the log running here while no unicast packet releases anything.
TEST_CASE("the downlink queue is 200 deep: old telemetry arrives late, replies are not dropped") {
  World w;
  auto control = [&w](const CrtpPacket& p) {
    return decode_log_control_reply(w.request(p, Port::log, kLogControlChannel)).value();
  };
  const std::vector<LogBlockEntry> z = {{2, LogType::float32, LogType::float32}};
  REQUIRE(control(encode_log_create_block(1, z).value()).result == 0);
  REQUIRE(control(encode_log_start_block(1, 1)).result == 0);  // every 10 ms
  w.link.downlink.clear();
  const Nanos quiet = w.clock.now();
  AirPacket bc;
  bc.channel = 80;
  bc.address = kBroadcastAddress;
  bc.ack = false;
  const auto stop_bytes = wire_of(encode_stop_setpoint());
  bc.payload = stop_bytes;
  for (Nanos t = quiet + 100ms; t <= quiet + 2500ms; t += 100ms) {
    w.clock.advance_to(t);
    w.air.transmit(bc, nullptr);
  }
  auto s = w.cf.snapshot();
  // 250 log packets made in 2.5 s: 200 wait, the rest were dropped (the old depth of 16
  // would have kept the newest 16 and dropped 234).
  CHECK(s.firmware_queue == 200);
  CHECK(s.counters.downlink_dropped >= 45);
  CHECK(s.counters.downlink_dropped <= 55);
  CHECK(s.counters.radio_queue_dropped == 0);
  // A version request now: its reply is queued behind the 200 and still arrives.
  w.link.send(encode_version_request(VersionCommand::protocol_version));
  const Nanos asked = w.clock.now();
  std::optional<LogData> oldest;
  bool replied = false;
  for (int i = 0; i < 400 && !replied; ++i) {
    w.clock.advance(1ms);
    w.link.poll();
    while (!w.link.downlink.empty()) {
      auto p = decode_packet(w.link.downlink.front());
      w.link.downlink.pop_front();
      if (!p) continue;
      if (p->port() == Port::log && p->channel() == kLogDataChannel && !oldest) {
        oldest = decode_log_data(*p).value();
      }
      if (p->port() == Port::platform) replied = true;
    }
  }
  CHECK(replied);
  CHECK(w.clock.now() - asked > 200ms);  // one packet released per poll
  REQUIRE(oldest.has_value());
  // The first log packet to arrive was made about 2.5 s before it arrived.
  const double made_s = oldest->timestamp_ms / 1000.0;
  const double arrived_s = to_seconds(asked);
  MESSAGE("oldest log data made at ", made_s, " s, polled from ", arrived_s, " s");
  CHECK(arrived_s - made_s > 2.0);
}

// supervisor.c (updateAndPopulateConditions: COMMANDER_WDT_TIMEOUT_STABILIZE 500 ms and
// _SHUTDOWN 2000 ms, "older than"; supervisorUpdate at RATE_SUPERVISOR 25 Hz;
// supervisorOverrideSetpoint: WarningLevelOut keeps z, ExceptFreeFall and Locked get the
// null setpoint), the transitions Flying -> WarningLevelOut -> ExceptFreeFall -> Locked of
// supervisor_state_machine.c, and commander.c (commanderGetSetpoint does not touch the
// priority). The world starts at 100 ms and streams every 10 ms for 2 s, so the last
// setpoint is at 2.09 s; the supervisor updates at multiples of 40 ms from boot: the first
// with an age above 0.5 s is at 2.60 s (last + 510 ms), above 2 s at 4.12 s (last + 2030
// ms: ExceptFreeFall, motors off), and Locked follows at the next update (last + 2070 ms).
TEST_CASE("commander watchdog: level-out after 0.5 s, motors off and locked after 2 s") {
  World w;
  const auto sp = position(0.0f, 0.0f, 0.5f);
  w.stream(sp, 2s);
  const Nanos last = w.clock.now() - 10ms;  // the last setpoint
  auto s = w.at(last + 490ms);
  CHECK(s.supervisor_state == SupervisorState::flying);
  CHECK(s.priority == CommanderPriority::crtp);
  CHECK(std::abs(s.vehicle.position.z() - 0.5) < 0.05);
  s = w.at(last + 510ms);
  CHECK(s.supervisor_state == SupervisorState::warning_level_out);
  CHECK(s.priority == CommanderPriority::crtp);  // unchanged by the watchdog
  CHECK(s.setpoint.kind == SimSetpoint::Kind::level);
  CHECK(s.setpoint.position.z() == 0.5);  // the last setpoint's z (a float, 0.5 exactly)
  CHECK(s.vehicle.motors_on);
  s = w.at(last + 1990ms);
  CHECK(s.supervisor_state == SupervisorState::warning_level_out);
  CHECK(s.priority == CommanderPriority::crtp);
  CHECK(s.vehicle.motors_on);
  CHECK(std::abs(s.vehicle.position.z() - 0.5) < 0.03);
  s = w.at(last + 2020ms);  // older than 2 s, but the supervisor has not looked yet
  CHECK(s.supervisor_state == SupervisorState::warning_level_out);
  CHECK(s.vehicle.motors_on);
  s = w.at(last + 2030ms);
  CHECK(s.supervisor_state == SupervisorState::exception_free_fall);
  CHECK_FALSE(s.vehicle.motors_on);
  s = w.at(last + 2070ms);
  CHECK(s.supervisor_state == SupervisorState::locked);
  CHECK_FALSE(s.vehicle.motors_on);
  // Locked until reboot: new setpoints do not spin the motors.
  w.stream(sp, 1s);
  s = w.cf.snapshot();
  CHECK(s.supervisor_state == SupervisorState::locked);
  CHECK_FALSE(s.vehicle.motors_on);
  CHECK(s.vehicle.position.z() == 0.0);
}

TEST_CASE("commander watchdog: a fresh setpoint during level-out resumes flight") {
  World w;
  const auto sp = position(0.0f, 0.0f, 0.5f);
  w.stream(sp, 1s);
  const Nanos last = w.clock.now() - 10ms;
  CHECK(w.at(last + 1500ms).supervisor_state == SupervisorState::warning_level_out);
  w.stream(sp, 100ms);
  const auto s = w.cf.snapshot();
  CHECK(s.supervisor_state == SupervisorState::flying);
  CHECK(s.priority == CommanderPriority::crtp);
  CHECK(s.setpoint.kind == SimSetpoint::Kind::position);
}

// A drone lost at 1 m/s: what the firmware does, step by step.
//   0 to 0.5 s: no override yet (supervisor.c, Flying), the PID flies the last setpoint,
//     which brakes it towards that point (here to about half speed, tilted back).
//   0.5 to 2 s: WarningLevelOut (supervisorOverrideSetpoint): x and y disabled, roll and
//     pitch 0 (controller_pid.c takes them from the setpoint), z mode and z of the last
//     setpoint kept, so position_controller_pid.c's z loops hold its height; the commander
//     priority stays CRTP (commander.c, commanderGetSetpoint only reads the setpoint).
//   after 2 s: WDT timeout -> ExceptFreeFall -> Locked (supervisor_state_machine.c), the
//     null setpoint: motors off, it falls. The supervisor looks at 25 Hz (multiples of 40
//     ms from boot; the last setpoint is at 11.09 s): level-out from last + 510 ms,
//     motors off at last + 2030 ms.
// The coast, by hand (as in test_dynamics.cpp): from v0 and the tilt theta0 at the
// start of the window, the tilt decaying as exp(-6 t) and drag d = 0.1 /s,
//   dx = v0 (1 - e^(-d T)) / d + A ((1 - e^(-6 T)) / 6 - (1 - e^(-d T)) / d),
//   A = g tan(theta0) / (d - 6).
// The level-out levels the attitude estimate, not the drone: the filter, whose prediction
// has no drag ("drag negligible"), has learnt the cruise's drag as a pitch error d1 (about
// -drag v / g = -0.01 rad at 1 m/s), so levelled it leans by -d1 and its thrust pushes
// -g d1 along x: a further (-g d1 / d) (T - (1 - e^(-d T)) / d). (The filter goes on
// learning as the drone slows, so d1 shrinks over the window: this term is an upper bound,
// about 2 cm high.)
// The window starts at 0.52 s, when the level setpoint has surely reached the controller
// (the supervisor's update at 0.51 s, then the next 10 ms controller tick), and ends at
// 2.0 s, before the motors stop at 2.03 s: T = 1.48 s.
TEST_CASE("commander watchdog: a drone lost at 1 m/s coasts level at its height, then falls") {
  World w;
  // 10 s: the firmware's z position integral (PID_POS_Z_KI 0.5, no anti-windup) takes
  // the take-off's overshoot away at ki / kp = 0.25 /s; after 10 s e^(-2.5) of it is left.
  w.stream(position(0.0f, 0.0f, 1.0f), 12s);
  REQUIRE(std::abs(w.cf.snapshot().vehicle.position.z() - 1.0) < 0.02);
  // Accelerate gently to 1 m/s (0.5 m/s^2), then cruise for 3 s.
  double x = 0.0;
  double v = 0.0;
  for (int i = 0; i < 500; ++i) {
    v = std::min(1.0, v + 0.005);
    x += v * 0.01;
    w.link.send(full_state_on_x(static_cast<float>(x), static_cast<float>(v), 1.0f));
    w.clock.advance(10ms);
  }
  const Nanos last = w.clock.now() - 10ms;
  auto s = w.cf.snapshot();
  REQUIRE(s.vehicle.velocity.x() == approx(1.0).epsilon(0.02));

  s = w.at(last + 490ms);
  CHECK(s.supervisor_state == SupervisorState::flying);
  s = w.at(last + 520ms);
  REQUIRE(s.supervisor_state == SupervisorState::warning_level_out);
  CHECK(s.priority == CommanderPriority::crtp);
  CHECK(s.setpoint.kind == SimSetpoint::Kind::level);
  CHECK(s.setpoint.position.z() == 1.0);
  const double x0 = s.vehicle.position.x();
  const double v0 = s.vehicle.velocity.x();
  const double theta0 = s.vehicle.tilt.y();  // pitch: towards +x (yaw 0)
  const double d1 = s.attitude_error.y();
  CHECK(d1 < -0.005);  // the drag at 1 m/s, learnt as a pitch error
  CHECK(d1 > -0.02);
  CHECK(v0 > 0.3);  // the first 0.5 s braked it, but not to rest

  double max_z_error = 0.0;
  for (Nanos t = last + 530ms; t <= last + 2000ms; t += 10ms) {
    s = w.at(t);
    REQUIRE(s.supervisor_state == SupervisorState::warning_level_out);
    REQUIRE(s.priority == CommanderPriority::crtp);
    REQUIRE(s.vehicle.motors_on);
    max_z_error = std::max(max_z_error, std::abs(s.vehicle.position.z() - 1.0));
  }
  const double T = 1.48;
  const double dd = SimDynamicsParams{}.drag;
  const double k = 6.0;  // PID_ROLL_KP / PID_PITCH_KP: the attitude loop's rate, 1/s
  const double drag_only = v0 * (1.0 - std::exp(-dd * T)) / dd;
  const double A = SimDynamicsParams::gravity * std::tan(theta0) / (dd - k);
  const double push = -SimDynamicsParams::gravity * d1;
  const double expected = drag_only + A * ((1.0 - std::exp(-k * T)) / k - drag_only / v0) +
                          push / dd * (T - (1.0 - std::exp(-dd * T)) / dd);
  const double dx = s.vehicle.position.x() - x0;
  MESSAGE("lost at 1 m/s: at 0.52 s v0 ", v0, " m/s, pitch ", theta0, " rad, attitude error ", d1,
          " rad; dx over 1.48 s ", dx, " m, by hand ", expected, " (drag only ", drag_only,
          "), z within ", max_z_error);
  // The braking of the first 0.5 s leaves it tilted back (about -9 degrees), and that
  // tilt takes about g theta0 / 6 = 0.25 m/s off before it has decayed: the attitude term
  // is not small (-0.3 m of the 0.76 m drag-only coast), so it is in the expectation.
  // What is left out stays under 1 cm: the thrust is not tilt-compensated while the tilt
  // decays, so the horizontal push is g sin(theta), not g tan(theta) (theta0^3 / 2
  // terms, about 2 mm), the height loop's small correction of that, and Euler at 1 ms.
  // Now that the firmware's attitude PID flies it, its integral (ki 3), the rate loop and
  // the motors' 30 ms lag make the decay not quite e^(-6 t): 1.5 cm of the 0.36 m, so 2 cm.
  CHECK(std::abs(dx - expected) < 0.02);
  CHECK(dx > 0.3);  // braking to rest would be a few cm
  CHECK(std::abs(s.vehicle.position.y()) < 0.01);
  CHECK(max_z_error < 0.03);            // the last setpoint's z, within cm
  CHECK(s.vehicle.velocity.x() > 0.1);  // still moving when the motors stop

  // Motors off at 2.03 s (ExceptFreeFall), locked at the next update, and it falls from
  // 1 m, sqrt(2 / g) = 0.45 s.
  s = w.at(last + 2030ms);
  CHECK(s.supervisor_state == SupervisorState::exception_free_fall);
  CHECK_FALSE(s.vehicle.motors_on);
  s = w.at(last + 2070ms);
  CHECK(s.supervisor_state == SupervisorState::locked);
  s = w.at(last + 2330ms);
  CHECK_FALSE(s.vehicle.on_ground);  // 0.3 s of free fall: 0.5 g 0.3^2 = 0.44 m down
  CHECK(s.vehicle.position.z() < 0.65);
  s = w.at(last + 2600ms);
  CHECK(s.vehicle.on_ground);
  CHECK(s.vehicle.position.z() == 0.0);
  CHECK(s.priority == CommanderPriority::crtp);
}

// Hover setpoints are modeAbs in z (crtp_commander_generic.c), so the level-out holds
// their zDistance; velocity-world ones are modeVelocity in z, and the simulation holds the
// height the level-out starts at (vz = 0 here: the firmware's vz loop does the same).
TEST_CASE("commander watchdog: the height held after hover and velocity setpoints") {
  World w;
  // 10 s: the firmware's z position integral (PID_POS_Z_KI 0.5, no anti-windup) takes
  // the take-off's overshoot away at ki / kp = 0.25 /s; after 10 s e^(-2.5) of it is left.
  w.stream(position(0.0f, 0.0f, 0.6f), 10s);
  SUBCASE("hover: its z_distance") {
    HoverSetpoint h;
    h.z_distance = 0.75f;
    w.stream(encode_hover_setpoint(h, 12).value(), 3s);
    const Nanos last = w.clock.now() - 10ms;
    auto s = w.at(last + 520ms);
    REQUIRE(s.supervisor_state == SupervisorState::warning_level_out);
    CHECK(s.setpoint.kind == SimSetpoint::Kind::level);
    CHECK(s.setpoint.position.z() == 0.75);  // a float on the wire, 0.75 exactly
    s = w.at(last + 1990ms);
    CHECK(std::abs(s.vehicle.position.z() - 0.75) < 0.03);
  }
  SUBCASE("velocity-world: the height at the start of the level-out") {
    w.stream(encode_velocity_world_setpoint({{0.0f, 0.0f, 0.0f}, 0.0f}, 12).value(), 1s);
    const Nanos last = w.clock.now() - 10ms;
    auto s = w.at(last + 520ms);
    REQUIRE(s.supervisor_state == SupervisorState::warning_level_out);
    CHECK(s.setpoint.kind == SimSetpoint::Kind::level);
    CHECK(std::abs(s.setpoint.position.z() - 0.6) < 0.03);
    const double held = s.setpoint.position.z();
    s = w.at(last + 1990ms);
    CHECK(s.setpoint.position.z() == held);
    CHECK(std::abs(s.vehicle.position.z() - held) < 0.02);
  }
}

TEST_CASE("high-level commander: takeoff, go_to and land, with 4-byte replies") {
  World w;
  const auto takeoff = encode_hl_takeoff({kAllGroups, 1.0f, 0.0f, false, 2.0f}).value();
  // [cmd 7, group 0, first height byte 0x00], result 0.
  CHECK(decode_hl_reply(w.request(takeoff, Port::setpoint_hl, kHighLevelChannel)).value() ==
        HlReply{7, 0, 0, 0});
  w.fly_for(3s);
  auto s = w.cf.snapshot();
  CHECK(s.high_level == HighLevelState::flying);
  CHECK(s.priority == CommanderPriority::high_level);
  CHECK(s.supervisor_state == SupervisorState::flying);
  // The PID flies the planner's positions only; its z integral (PID_POS_Z_KI 0.5, no
  // anti-windup) collects about dz / kp = 0.5 m s during the climb and gives it back as
  // an overshoot of up to ~10 cm that decays slowly (e'' + 2 e' + 0.5 e = 0: -0.29 /s).
  CHECK(std::abs(s.vehicle.position.z() - 1.0) < 0.10);

  HlGoTo go;
  go.relative = true;
  go.x = 0.5f;
  go.duration_s = 1.0f;
  CHECK(decode_hl_reply(w.request(encode_hl_go_to(go).value(), Port::setpoint_hl, 0))
            .value()
            .result == 0);
  w.fly_for(2s);
  s = w.cf.snapshot();
  CHECK(std::abs(s.vehicle.position.x() - 0.5) < 0.05);
  CHECK(std::abs(s.vehicle.position.z() - 1.0) < 0.10);  // the take-off's tail, see above

  const auto land = encode_hl_land({kAllGroups, 0.0f, 0.0f, true, 2.0f}).value();
  CHECK(decode_hl_reply(w.request(land, Port::setpoint_hl, 0)).value().result == 0);
  w.fly_for(3s);
  s = w.cf.snapshot();
  CHECK(s.high_level == HighLevelState::stopped);
  CHECK_FALSE(s.vehicle.motors_on);
  // Not locked; still "flying" to the supervisor until the motors have been off for 2 s
  // (supervisor.c, IS_FLYING_HYSTERESIS_THRESHOLD), then landed.
  CHECK(s.supervisor_state == SupervisorState::flying);
  CHECK(s.vehicle.position.z() < 0.05);
  w.fly_for(1500ms);
  CHECK(w.cf.snapshot().supervisor_state == SupervisorState::landed);
}

TEST_CASE("high-level commander: commands for another group are answered but not flown") {
  World w;
  const auto takeoff = encode_hl_takeoff({0x02, 1.0f, 0.0f, false, 2.0f}).value();
  CHECK(decode_hl_reply(w.request(takeoff, Port::setpoint_hl, 0)).value().result == 0);
  w.fly_for(1s);
  CHECK(w.cf.snapshot().high_level == HighLevelState::stopped);  // planner.c plan_init
  CHECK_FALSE(w.cf.snapshot().vehicle.motors_on);
}

TEST_CASE("commander priorities: streaming overrides the planner until notify-setpoints-stop") {
  SUBCASE("then a high-level land takes over cleanly") {
    World w;
    w.take_off();
    w.stream(position(1.0f, 0.0f, 1.0f), 2s);
    auto s = w.cf.snapshot();
    CHECK(s.priority == CommanderPriority::crtp);
    CHECK(s.high_level == HighLevelState::stopped);
    CHECK(std::abs(s.vehicle.position.x() - 1.0) < 0.1);
    w.link.send(encode_notify_setpoints_stop());
    CHECK(w.cf.snapshot().priority == CommanderPriority::high_level);
    w.request(encode_hl_land({kAllGroups, 0.0f, 0.0f, true, 2.0f}).value(), Port::setpoint_hl, 0);
    w.fly_for(3s);
    s = w.cf.snapshot();
    // Landed and not locked; the supervisor's is-flying holds 2 s after the motors stop.
    CHECK(s.supervisor_state == SupervisorState::flying);
    CHECK_FALSE(s.vehicle.motors_on);
    CHECK(s.vehicle.position.z() < 0.05);
    CHECK(std::abs(s.vehicle.position.x() - 1.0) < 0.1);  // landed where it was
  }
  SUBCASE("without a high-level command the planner's null setpoint stops the motors") {
    World w;
    w.take_off();
    w.stream(position(0.0f, 0.0f, 1.0f), 1s);
    w.link.send(encode_notify_setpoints_stop());
    w.fly_for(100ms);
    const auto s = w.cf.snapshot();
    CHECK(s.priority == CommanderPriority::high_level);
    CHECK(s.high_level == HighLevelState::stopped);
    CHECK(s.setpoint.kind == SimSetpoint::Kind::stop);
    CHECK_FALSE(s.vehicle.motors_on);
    CHECK(s.supervisor_state != SupervisorState::locked);
  }
}

// notify-setpoints-stop as firmware 2026.04 has it. crtp_commander.c
// (notifySetpointsStopDecoder) calls commander.c's commanderRelaxPriority: the priority drops
// to COMMANDER_PRIORITY_LOWEST (= HIGHLEVEL, 1) and the planner is told the state. The CRTP
// setpoints before had stopped the planner (commanderSetSetpoint -> crtpCommanderHighLevelStop
// -> planner.c plan_stop: TRAJECTORY_STATE_IDLE), and a stopped planner's
// crtpCommanderHighLevelGetSetpoint returns the null setpoint (all modes disabled, thrust 0),
// which stabilizer.c hands to commanderSetSetpoint at HIGHLEVEL at 100 Hz
// (RATE_HL_COMMANDER): from the next run on the controller gets it and the motors stop. The
// null setpoint is timestamped at each run, so the commander watchdog
// (supervisor.c, COMMANDER_WDT_TIMEOUT_STABILIZE 500 ms) never fires: no level-out, no lock.
TEST_CASE("notify-setpoints-stop: the stopped planner's null setpoint cuts the motors") {
  World w;
  // 10 s: the firmware's z position integral (PID_POS_Z_KI 0.5, no anti-windup) takes
  // the take-off's overshoot away at ki / kp = 0.25 /s; after 10 s e^(-2.5) of it is left.
  w.stream(position(0.0f, 0.0f, 1.0f), 10s);
  auto s = w.cf.snapshot();
  REQUIRE(std::abs(s.vehicle.position.z() - 1.0) < 0.05);
  // A low-level setpoint leaves the planner stopped, not disabled (plan_stop, not
  // plan_disable), so supervisor.info has no hlControlDisabled bit (0x0400).
  CHECK(s.high_level == HighLevelState::stopped);
  CHECK(s.priority == CommanderPriority::crtp);
  CHECK((s.counters.setpoints > 0));
  w.link.send(encode_notify_setpoints_stop());
  // Within one planner period (10 ms at 100 Hz) the null setpoint is what the controller
  // flies, and the next controller tick cuts the thrust.
  s = w.at(w.clock.now() + 20ms);
  CHECK(s.priority == CommanderPriority::high_level);
  CHECK(s.setpoint.kind == SimSetpoint::Kind::stop);
  CHECK_FALSE(s.vehicle.motors_on);
  CHECK(s.setpoint_age <= 10ms);  // fresh: the planner refreshes it every run
  // It falls from 1 m: sqrt(2 / g) = 0.45 s, and is never levelled out nor locked.
  const Nanos stop = w.clock.now();
  for (Nanos t = stop + 10ms; t <= stop + 3s; t += 10ms) {
    s = w.at(t);
    REQUIRE(s.supervisor_state != SupervisorState::warning_level_out);
    REQUIRE(s.supervisor_state != SupervisorState::locked);
    REQUIRE(s.setpoint_age <= 10ms);
  }
  CHECK(s.vehicle.on_ground);
  CHECK_FALSE(s.vehicle.motors_on);
  // A takeoff is accepted from stopped (planner.c plan_takeoff needs TRAJECTORY_STATE_IDLE)
  // and flies again: nothing was locked.
  const auto r = w.request(encode_hl_takeoff({kAllGroups, 0.5f, 0.0f, false, 1.0f}).value(),
                           Port::setpoint_hl, kHighLevelChannel);
  CHECK(decode_hl_reply(r).value().result == 0);
  w.fly_for(1500ms);
  s = w.cf.snapshot();
  CHECK(s.high_level == HighLevelState::flying);
  CHECK(s.vehicle.motors_on);
  CHECK(std::abs(s.vehicle.position.z() - 0.5) < 0.05);
}

// crtp_commander_high_level.c takeoff2 and land2 pass the planner's answer on as the reply's
// result byte: planner.c plan_takeoff returns 1 unless the planner is stopped (IDLE), and
// plan_land returns 1 while it is already landing.
TEST_CASE("high-level commander: takeoff only from stopped, land not twice") {
  World w;
  const auto takeoff = encode_hl_takeoff({kAllGroups, 1.0f, 0.0f, false, 2.0f}).value();
  const auto land = encode_hl_land({kAllGroups, 0.0f, 0.0f, true, 2.0f}).value();
  auto result = [&w](const CrtpPacket& p) {
    return decode_hl_reply(w.request(p, Port::setpoint_hl, kHighLevelChannel)).value().result;
  };
  CHECK(result(takeoff) == 0);
  w.fly_for(500ms);
  CHECK(result(takeoff) == kPlannerRefused);  // flying: plan_takeoff refuses
  w.fly_for(2s);
  CHECK(result(land) == 0);
  CHECK(w.cf.snapshot().high_level == HighLevelState::landing);
  CHECK(result(land) == kPlannerRefused);  // already landing
  w.fly_for(2500ms);
  const auto s = w.cf.snapshot();
  CHECK(s.high_level == HighLevelState::stopped);  // plan_current_goal: a landing ends IDLE
  CHECK_FALSE(s.vehicle.motors_on);
  CHECK(result(takeoff) == 0);  // stopped again
}

TEST_CASE("supervisor: emergency stop latches until a reboot") {
  World w;
  w.take_off();
  SUBCASE("supervisor port (protocol 12)") {
    w.link.send(encode_emergency_stop(12));
  }
  SUBCASE("localization port (protocol 11)") {
    w.link.send(encode_emergency_stop(11));
  }
  // The request only raises a flag (crtp_supervisor.c); the supervisor's next update (25 Hz)
  // goes Flying -> ExceptFreeFall (motors off) and the one after to Locked.
  w.fly_for(80ms);
  auto s = w.cf.snapshot();
  CHECK(s.emergency_stopped);
  CHECK(s.supervisor_state == SupervisorState::locked);
  CHECK_FALSE(s.vehicle.motors_on);
  w.stream(position(0.0f, 0.0f, 1.0f), 1s);
  CHECK_FALSE(w.cf.snapshot().vehicle.motors_on);
  CHECK(w.cf.snapshot().vehicle.position.z() == 0.0);
  // Arming is refused (supervisorRequestArming: not in pre-flight checks passed) and the
  // drone reports disarmed (postTransitionActions disarms outside the flying states);
  // high-level commands are busy.
  const auto arm = w.request(encode_arm(true, 12), Port::supervisor, kSupervisorCommandChannel);
  CHECK(wire_of(arm) == bytes({0x91, 0x81, 0x00, 0x00}));
  const auto hl = w.request(encode_hl_takeoff({kAllGroups, 1.0f, 0.0f, false, 2.0f}).value(),
                            Port::setpoint_hl, 0);
  CHECK(decode_hl_reply(hl).value().result == kEbusy);

  w.cf.reboot();
  CHECK_FALSE(w.link.poll().acked);
  w.clock.advance(1490ms);
  CHECK_FALSE(w.link.poll().acked);
  w.clock.advance(20ms);
  CHECK(w.link.poll().acked);
  s = w.cf.snapshot();
  CHECK(s.boots == 2);
  CHECK_FALSE(s.emergency_stopped);
  s = w.at(w.clock.now() + 100ms);  // three supervisor updates after boot
  CHECK(s.supervisor_state == SupervisorState::ready_to_fly);
}

TEST_CASE("supervisor: the emergency-stop watchdog stops a drone that is not kept alive") {
  World w;
  w.take_off();
  w.link.send(encode_emergency_stop_watchdog(12));
  w.fly_for(900ms);
  w.link.send(encode_emergency_stop_watchdog(12));
  w.fly_for(900ms);
  CHECK_FALSE(w.cf.snapshot().emergency_stopped);
  CHECK(w.cf.snapshot().emergency_watchdog_running);
  w.fly_for(200ms);
  CHECK(w.cf.snapshot().emergency_stopped);
  CHECK(w.cf.snapshot().supervisor_state == SupervisorState::locked);
}

// positioning: external (estimator_kalman.c with only external positions): at boot the
// estimate is kalman.initialX/Y/Z = 0, not where the drone stands; each position for this
// drone that comes over the radio (crtp_localization_service.c: extPositionHandler, the
// packed forms by the address's last byte) is fused with locSrv.extPosStdDev, so the first
// one puts the estimate there (K = 100 / (100 + 0.01^2)), and stateEstimate.x says so.
// Positions for another drone in a packed broadcast are not.
TEST_CASE("estimator: external positions over the radio are fused, others' are not") {
  auto c = cf_config("cf1", kCf1);
  c.initial_position = Eigen::Vector3d(1.5, -0.5, 0.0);
  c.dynamics.positioning = SimDynamicsParams::Positioning::external;
  World w(c);
  w.fly_for(200ms);
  CHECK(w.cf.snapshot().estimate.norm() < 0.01);  // not at (1.5, -0.5): no position yet
  w.link.send(encode_ext_position({{1.5f, -0.5f, 0.0f}}).value());
  w.fly_for(20ms);
  CHECK((w.cf.snapshot().estimate - Eigen::Vector3d(1.5, -0.5, 0.0)).norm() < 0.001);

  // A packed broadcast whose entry for this drone (id 0x01) says 0.2 m further in x, at
  // 1 mm resolution: fused at the default std 0.01 m (P_pp about 1e-4 after the first: K
  // about 1/2), the estimate moves about half way.
  const std::vector<PackedPosition> packed = {{0x02, {9.0f, 9.0f, 0.0f}},
                                              {0x01, {1.7f, -0.5f, 0.0f}}};
  w.link.send(encode_packed_positions(packed).value());
  w.fly_for(20ms);
  const Eigen::Vector3d e = w.cf.snapshot().estimate;
  CHECK(e.x() > 1.55);
  CHECK(e.x() < 1.65);
  CHECK(std::abs(e.y() + 0.5) < 0.01);  // not drone 0x02's 9 m
}

TEST_CASE("supervisor: state queries and arming on a brushless build") {
  auto c = cf_config("cf1", kCf1);
  c.requires_arming = true;
  World w(c);
  auto bits = [&w] {
    const auto r = w.request(encode_supervisor_info_request(SupervisorInfo::state_bitfield),
                             Port::supervisor, kSupervisorInfoChannel);
    return decode_supervisor_info_reply(r).value().value;
  };
  // can_be_armed (bit 0), hl_traj_finished (9); not hl_control_disabled (10): the planner
  // boots stopped (planner.c plan_init: TRAJECTORY_STATE_IDLE), not disabled.
  CHECK(bits() == 0x0201);
  CHECK(w.cf.snapshot().supervisor_state == SupervisorState::pre_flight_checks_passed);
  const auto arm = w.request(encode_arm(true, 12), Port::supervisor, kSupervisorCommandChannel);
  CHECK(decode_arm_reply(arm).value() == ArmReply{true, true});
  // At the next supervisor update (25 Hz) it is ready to fly: is_armed (1), can_fly (3),
  // and no longer can_be_armed, which updateLogData sets in pre-flight checks passed only.
  w.at(w.clock.now() + 40ms);
  CHECK(w.cf.snapshot().supervisor_state == SupervisorState::ready_to_fly);
  CHECK(bits() == 0x020A);
  w.take_off();
  CHECK(w.cf.snapshot().vehicle.motors_on);
}

TEST_CASE("kalman.initialYaw is taken at the re-init resetEstimation asks for, then cleared") {
  // estimator_kalman.c kalmanTask: `if (resetEstimation) { estimatorKalmanInit();
  // resetEstimation = false; }`; kalmanCoreInit starts the quaternion at initialYaw.
  World w;
  CHECK(w.cf.snapshot().attitude_error.norm() < 0.01);  // a little tilt noise
  REQUIRE(w.cf.write_param("kalman.initialYaw", 1.0));
  w.at(w.clock.now() + 50ms);
  CHECK(std::abs(w.cf.snapshot().attitude_error.z()) < 0.01);  // nothing until a re-init
  REQUIRE(w.cf.write_param("kalman.resetEstimation", 1));
  w.at(w.clock.now() + 10ms);
  // The drone stands at yaw 0: its estimate is now 1 rad to the left of it.
  CHECK(w.cf.snapshot().attitude_error.z() == doctest::Approx(1.0).epsilon(0.01));
  const auto read = w.request(encode_param_read_request(13), Port::param, kParamReadChannel);
  CHECK(wire_of(read) == bytes({0x21, 0x0D, 0x00, 0x00, 0x00}));  // id 13, status 0, value 0
}

TEST_CASE("param: TOC v2, read, write and set-by-name") {
  World w;
  const auto info = w.request(encode_toc_info_request(TocKind::param), Port::param, kTocChannel);
  CHECK(decode_toc_info_reply(TocKind::param, info).value().count == 18);
  // PARAM_ADD_CORE(PARAM_UINT8, estimator, ...): uint8 0x08 | core 0x20.
  const auto item = w.request(encode_toc_item_request(TocKind::param, 0), Port::param, kTocChannel);
  CHECK(decode_toc_item_reply(TocKind::param, item).value() ==
        TocItem{0, 0x28, "stabilizer", "estimator"});
  // PARAM_ADD_CORE(PARAM_FLOAT | PARAM_PERSISTENT, kp_xy, ...): float 0x06 | extended 0x10 |
  // core 0x20.
  const auto mel = w.request(encode_toc_item_request(TocKind::param, 11), Port::param, kTocChannel);
  CHECK(decode_toc_item_reply(TocKind::param, mel).value() ==
        TocItem{11, 0x36, "ctrlMel", "kp_xy"});
  // PARAM_ADD_CORE(PARAM_UINT8, resetEstimation, ...) and PARAM_ADD_CORE(PARAM_FLOAT,
  // initialYaw, ...) (estimator_kalman.c): 0x28 and float 0x06 | core 0x20.
  const auto reset =
      w.request(encode_toc_item_request(TocKind::param, 13), Port::param, kTocChannel);
  CHECK(decode_toc_item_reply(TocKind::param, reset).value() ==
        TocItem{13, 0x28, "kalman", "resetEstimation"});
  const auto yaw = w.request(encode_toc_item_request(TocKind::param, 17), Port::param, kTocChannel);
  CHECK(decode_toc_item_reply(TocKind::param, yaw).value() ==
        TocItem{17, 0x26, "kalman", "initialYaw"});
  const auto end = w.request(encode_toc_item_request(TocKind::param, 18), Port::param, kTocChannel);
  CHECK_FALSE(decode_toc_item_reply(TocKind::param, end).value().has_value());

  // stabilizer.estimator = 2 (EKF): [id 0x0000, status 0, value 0x02].
  const auto read = w.request(encode_param_read_request(0), Port::param, kParamReadChannel);
  CHECK(wire_of(read) == bytes({0x21, 0x00, 0x00, 0x00, 0x02}));
  const auto missing = w.request(encode_param_read_request(99), Port::param, kParamReadChannel);
  CHECK(decode_param_read_reply(missing).value().status == kEnoent);

  // hlCommander.groupmask is id 6.
  const auto echo =
      w.request(encode_param_write(6, std::uint8_t{3}), Port::param, kParamWriteChannel);
  CHECK(wire_of(echo) == bytes({0x22, 0x06, 0x00, 0x03}));
  const auto back = w.request(encode_param_read_request(6), Port::param, kParamReadChannel);
  CHECK(wire_of(back) == bytes({0x21, 0x06, 0x00, 0x00, 0x03}));

  auto set = [&w](std::string_view group, std::string_view name, const ParamValue& v) {
    const auto r =
        w.request(encode_param_set_by_name(group, name, v).value(), Port::param, kParamMiscChannel);
    return decode_param_set_by_name_reply(r).value().result;
  };
  CHECK(set("stabilizer", "stop", std::uint8_t{1}) == 0);
  CHECK(set("firmware", "revision0", std::uint32_t{1}) == kEacces);
  CHECK(set("nope", "nothing", std::uint8_t{1}) == kEnoent);
  // stabilizer.stop is the supervisor's paramEmergencyStop (supervisor.c): an emergency
  // stop condition, so Locked, motors off whatever is commanded, even once it is cleared.
  w.stream(position(0.0f, 0.0f, 1.0f), 300ms);
  CHECK_FALSE(w.cf.snapshot().vehicle.motors_on);
  CHECK(w.cf.snapshot().supervisor_state == SupervisorState::locked);
  CHECK(set("stabilizer", "stop", std::uint8_t{0}) == 0);
  w.stream(position(0.0f, 0.0f, 1.0f), 300ms);
  CHECK_FALSE(w.cf.snapshot().vehicle.motors_on);
}

TEST_CASE("param: stabilizer.controller and estimator keep what the stabilizer loop selects") {
  World w;
  auto write_read = [&w](std::uint16_t id, std::uint8_t v) {
    w.request(encode_param_write(id, v), Port::param, kParamWriteChannel);
    const auto r = w.request(encode_param_read_request(id), Port::param, kParamReadChannel);
    return decode_param_read_reply(r).value().value[0];
  };
  // stabilizer.controller is id 1: after boot PID (1), as controllerInit(auto) leaves it.
  const auto boot = w.request(encode_param_read_request(1), Port::param, kParamReadChannel);
  CHECK(decode_param_read_reply(boot).value().value[0] == 1);
  CHECK(write_read(1, 2) == 2);  // Mellinger
  CHECK(write_read(1, 0) == 1);  // auto select: DEFAULT_CONTROLLER, the PID
  CHECK(write_read(1, 4) == 4);  // Brescianini, the last type
  CHECK(write_read(1, 5) == 4);  // ControllerType_COUNT: ignored, the current one stays
  // stabilizer.estimator is id 0: EKF at boot; 0 is DEFAULT_ESTIMATOR, the complementary.
  CHECK(write_read(0, 0) == 1);
  CHECK(write_read(0, 3) == 1);  // no UKF in this build: ignored
  CHECK(write_read(0, 2) == 2);
}

TEST_CASE("param: stabilizer.controller selects the controller flown, in flight too") {
  World w;
  auto write = [&w](std::uint8_t v) {
    w.request(encode_param_write(1, v), Port::param, kParamWriteChannel);
  };
  CHECK(w.cf.snapshot().controller == ControllerType::pid);  // controllerInit(auto)
  w.stream(position(0.0f, 0.0f, 1.0f), 10s);
  CHECK(w.cf.snapshot().controller == ControllerType::pid);
  write(2);
  w.stream(position(0.0f, 0.0f, 1.0f), 2s);  // the next stabilizer tick applies it
  auto s = w.cf.snapshot();
  CHECK(s.controller == ControllerType::mellinger);
  CHECK(std::abs(s.vehicle.position.z() - 1.0) < 0.05);  // switched in flight, still flying
  write(0);                                              // auto select: the PID again
  w.stream(position(0.0f, 0.0f, 1.0f), 1s);
  CHECK(w.cf.snapshot().controller == ControllerType::pid);
  write(2);
  w.fly_for(1s);
  w.cf.reboot();  // a reboot boots the PID, as the param table does
  w.fly_for(2s);
  CHECK(w.cf.snapshot().controller == ControllerType::pid);
}

TEST_CASE("log: a block of state estimate, battery and supervisor state arrives every 100 ms") {
  World w;
  const auto info = w.request(encode_toc_info_request(TocKind::log), Port::log, kTocChannel);
  const auto toc = decode_toc_info_reply(TocKind::log, info).value();
  CHECK(toc.count == 15);
  CHECK(toc.max_blocks == 16);
  CHECK(toc.max_ops == 128);
  const auto z = w.request(encode_toc_item_request(TocKind::log, 2), Port::log, kTocChannel);
  CHECK(decode_toc_item_reply(TocKind::log, z).value() == TocItem{2, 7, "stateEstimate", "z"});

  auto control = [&w](const CrtpPacket& p) {
    return decode_log_control_reply(w.request(p, Port::log, kLogControlChannel)).value();
  };
  const std::vector<LogBlockEntry> entries = {{2, LogType::float32, LogType::float32},
                                              {7, LogType::float32, LogType::float32},
                                              {9, LogType::uint16, LogType::uint16}};
  CHECK(control(encode_log_create_block(1, entries).value()).result == 0);
  CHECK(control(encode_log_create_block(1, entries).value()).result == kEexist);
  // 6 floats fit the 26 value bytes, a 7th does not.
  const std::vector<LogBlockEntry> six(6, LogBlockEntry{0, LogType::float32, LogType::float32});
  CHECK(control(encode_log_create_block(2, six).value()).result == 0);
  const std::vector<LogBlockEntry> one(1, LogBlockEntry{0, LogType::float32, LogType::float32});
  CHECK(control(encode_log_append_block(2, one).value()).result == kE2big);
  CHECK(control(encode_log_start_block(1, 10)).result == 0);

  w.fly_for(1050ms);
  std::vector<LogData> data;
  for (const auto& raw : w.link.downlink) {
    auto p = decode_packet(raw);
    if (p && p->port() == Port::log && p->channel() == kLogDataChannel) {
      data.push_back(decode_log_data(*p).value());
    }
  }
  w.link.downlink.clear();
  REQUIRE(data.size() == 10);
  for (std::size_t i = 1; i < data.size(); ++i) {
    CHECK(data[i].timestamp_ms - data[i - 1].timestamp_ms == 100);
  }
  const std::vector<LogType> types = {LogType::float32, LogType::float32, LogType::uint16};
  const auto v = unpack_log_values(data.back().values.span(), types).value();
  CHECK(std::abs(v[0]) < 0.02);               // on the floor, estimate noise
  CHECK(v[1] == approx(4.15).epsilon(1e-6));  // full battery, motors off
  // Ready to fly (supervisor.c updateLogData): armed, auto-armed, can fly, hl finished; not
  // can be armed (pre-flight checks passed only), not hl disabled (planner.c plan_init).
  CHECK(v[2] == 0x020E);

  w.cf.set_battery_sag(0.5);
  w.fly_for(200ms);
  auto p = decode_packet(w.link.downlink.back());
  const auto sagged = unpack_log_values(decode_log_data(*p).value().values.span(), types).value();
  CHECK(sagged[1] == approx(3.65).epsilon(1e-6));

  CHECK(control(encode_log_stop_block(1)).result == 0);
  w.link.downlink.clear();
  w.fly_for(300ms);
  CHECK(w.link.downlink.empty());
  CHECK(control(encode_log_reset()).result == 0);
  CHECK(control(encode_log_start_block(1, 10)).result == kEnoent);
}

TEST_CASE("pm.state: low power after 5 s at or below pm.lowVoltage, as pmTask decides") {
  // pm_stm32f4.c: every 100 ms the low timestamp follows the clock while pm.vbat is above
  // 3.2 V; lowPower once it is more than 5 s old (platform_defaults_cf2.h).
  flockd::sim::Battery b(flockd::sim::PowerConfig{});
  b.boot(Nanos(0));
  auto run = [&b](int from_ms, int to_ms, bool motors) {
    for (int ms = from_ms; ms <= to_ms; ms += 10)
      b.update(Nanos(std::chrono::milliseconds(ms)), motors);
  };
  run(0, 1000, true);
  CHECK(b.vbat(true) == approx(3.9).epsilon(1e-9));  // 4.15 less the 0.25 V load sag
  CHECK(b.state() == flockd::sim::PowerState::battery);
  // 0.75 V more sag from 1.05 s: 3.15 V. The last update above was at 1.0 s.
  b.set_injected_sag(0.75);
  run(1010, 5990, true);
  CHECK(b.vbat(true) < 3.2);
  CHECK(b.state() == flockd::sim::PowerState::battery);  // 4.9 s since 1.0 s
  run(6000, 6090, true);
  CHECK(b.state() == flockd::sim::PowerState::battery);  // exactly 5 s is not more than 5 s
  run(6100, 6100, true);
  CHECK(b.state() == flockd::sim::PowerState::low_power);
  // Motors off (landed): 0.25 V back, above 3.2 V: battery again at the next update.
  run(6110, 6200, false);
  CHECK(b.state() == flockd::sim::PowerState::battery);
}

TEST_CASE("platform version, firmware and device strings, echo, source") {
  World w;
  auto version = [&w](VersionCommand c) {
    return w.request(encode_version_request(c), Port::platform, kPlatformVersionChannel);
  };
  CHECK(decode_protocol_version_reply(version(VersionCommand::protocol_version)).value() == 12);
  CHECK(decode_version_text_reply(version(VersionCommand::firmware_version)).value().text ==
        "2026.08");
  CHECK(decode_version_text_reply(version(VersionCommand::device_type)).value().text == "CF21");
  const auto echo = encode_echo(bytes({1, 2, 3})).value();
  CHECK(w.request(echo, Port::link, kLinkEchoChannel) == echo);
  const auto source = w.request(encode_source_request(), Port::link, kLinkSourceChannel);
  CHECK(is_crazyflie_source(decode_source_reply(source).value()));
}

TEST_CASE("a setpoint of the wrong length fails an ASSERT: the STM32 resets, the nRF51 acks") {
  World w;
  const auto e = w.link.send(shorter(position(0.0f, 0.0f, 1.0f)));
  CHECK(e.acked);
  CHECK(w.cf.snapshot().halted);
  CHECK(w.cf.snapshot().counters.firmware_resets == 1);
  w.link.send(encode_version_request(VersionCommand::protocol_version));
  CHECK_FALSE(w.link.await(Port::platform, kPlatformVersionChannel, 20).has_value());
  CHECK(w.link.poll().acked);
  // assertFail resets (NVIC_SystemReset): after the boot the firmware answers again.
  w.fly_for(2s);
  const auto s = w.cf.snapshot();
  CHECK_FALSE(s.halted);
  CHECK(s.boots == 2);
  w.link.send(encode_version_request(VersionCommand::protocol_version));
  CHECK(w.link.await(Port::platform, kPlatformVersionChannel, 20).has_value());
}

TEST_CASE("faults: dead, packet loss, extra latency, reboot, scheduled") {
  World w;
  SUBCASE("dead: nothing heard, nothing acked") {
    w.cf.set_dead(true);
    const auto e = w.link.raw(bytes({0xFF}), 3);
    CHECK_FALSE(e.acked);
    CHECK(e.retries == 3);
    CHECK(w.cf.snapshot().counters.unicast_heard == 0);
    w.cf.set_dead(false);
    CHECK(w.link.poll().acked);
  }
  SUBCASE("uplink loss: not heard at all") {
    w.cf.set_packet_loss(1.0, 0.0);
    CHECK_FALSE(w.link.poll().acked);
    CHECK(w.cf.snapshot().counters.uplink_lost == 4);
    CHECK(w.cf.snapshot().counters.forwarded == 0);
  }
  SUBCASE("half the packets lost: the retries reported are the losses") {
    w.cf.set_packet_loss(0.3, 0.3);
    int acked = 0, retried = 0;
    for (int i = 0; i < 200; ++i) {
      const auto before = w.cf.snapshot().counters;
      const auto e = w.link.poll();
      const auto after = w.cf.snapshot().counters;
      const auto losses =
          (after.uplink_lost - before.uplink_lost) + (after.downlink_lost - before.downlink_lost);
      if (e.acked) {
        ++acked;
        CHECK(static_cast<std::uint64_t>(e.retries) == losses);
        if (e.retries > 0) ++retried;
      } else {
        CHECK(losses == 4);
      }
    }
    CHECK(acked > 150);
    CHECK(retried > 30);
  }
  SUBCASE("extra latency is reported with the exchange") {
    w.cf.set_extra_latency(7ms);
    AirPacket p;
    p.address = kCf1;
    const auto wire = null_packet_wire();
    p.payload = wire.span();
    const auto r = w.air.transmit(p, nullptr);
    CHECK(r.acked);
    CHECK(r.extra_latency == 7ms);
  }
  SUBCASE("reboot: silent for the reboot time, then a fresh boot without safelink") {
    REQUIRE(w.link.enable_safelink());
    w.cf.reboot();
    CHECK(w.cf.snapshot().rebooting);
    w.clock.advance(1400ms);
    CHECK_FALSE(w.link.raw(bytes({0xFF})).acked);
    w.clock.advance(200ms);
    CHECK(w.link.raw(bytes({0xFF})).acked);
    const auto s = w.cf.snapshot();
    CHECK_FALSE(s.safelink);
    CHECK(s.boots == 2);
    CHECK(s.uptime < 200ms);
  }
  SUBCASE("scheduled: dead at 1 s, back at 2 s") {
    w.cf.schedule_fault(1s, CrazyflieDead{true});
    w.cf.schedule_fault(2s, CrazyflieDead{false});
    w.clock.advance_to(990ms);
    CHECK(w.link.poll().acked);
    w.clock.advance_to(1010ms);
    CHECK_FALSE(w.link.poll().acked);
    w.clock.advance_to(2010ms);
    CHECK(w.link.poll().acked);
  }
}

TEST_CASE("position-only setpoints are tracked with a lag") {
  World w;
  // 10 s: the firmware's z position integral (PID_POS_Z_KI 0.5, no anti-windup) takes
  // the take-off's overshoot away at ki / kp = 0.25 /s; after 10 s e^(-2.5) of it is left.
  w.stream(position(0.0f, 0.0f, 1.0f), 10s, 10ms);
  CHECK(std::abs(w.cf.snapshot().vehicle.position.z() - 1.0) < 0.05);
  // Move at 0.5 m/s along x: position-only lags behind the reference.
  double lag_position = 0.0;
  for (int i = 0; i < 200; ++i) {
    const float x = 0.005f * static_cast<float>(i);
    w.link.send(position(x, 0.0f, 1.0f));
    w.clock.advance(10ms);
    lag_position = x - w.cf.snapshot().vehicle.position.x();
  }
  CHECK(lag_position > 0.1);
}

// ---- Supervisor (firmware 2026.04: supervisor.c, supervisor_state_machine.c) ----

namespace {

constexpr double kPi = 3.14159265358979323846;

// The supervisor's updates are at multiples of 40 ms from boot (RATE_SUPERVISOR, 25 Hz).
Nanos next_update_after(Nanos t) {
  return (t / 40ms + 1) * 40ms;
}

std::uint16_t supervisor_bits(World& w) {
  const auto r = w.request(encode_supervisor_info_request(SupervisorInfo::state_bitfield),
                           Port::supervisor, kSupervisorInfoChannel);
  return decode_supervisor_info_reply(r).value().value;
}

ArmReply arm(World& w, bool on) {
  return decode_arm_reply(
             w.request(encode_arm(on, 12), Port::supervisor, kSupervisorCommandChannel))
      .value();
}

}  // namespace

// supervisor_state_machine.c: NotInitialized -> PreFlChecksNotPassed always;
// PreFlChecksNotPassed -> PreFlChecksPassed unless tumbled (the only pre-flight check of
// this firmware); PreFlChecksPassed -> ReadyToFly once armed. supervisor.c: postTransitionActions
// auto-arms on entering PreFlChecksPassed on builds without CONFIG_MOTORS_REQUIRE_ARMING;
// supervisorRequestArming takes an arm request only in PreFlChecksPassed (supervisorCanArm).
TEST_CASE("supervisor: boot, pre-flight checks and arming, one update at a time") {
  SUBCASE("brushed: auto-armed, ready to fly at the third update") {
    SimulatedCrazyflie cf(cf_config("cf1", kCf1), Nanos(0));
    cf.advance_to(0ms);
    CHECK(cf.snapshot().supervisor_state == SupervisorState::pre_flight_checks_not_passed);
    cf.advance_to(38ms);
    CHECK(cf.snapshot().supervisor_state == SupervisorState::pre_flight_checks_not_passed);
    cf.advance_to(40ms);
    CHECK(cf.snapshot().supervisor_state == SupervisorState::pre_flight_checks_passed);
    CHECK(cf.snapshot().armed);
    cf.advance_to(80ms);
    CHECK(cf.snapshot().supervisor_state == SupervisorState::ready_to_fly);
  }
  SUBCASE("brushless: arming only in pre-flight checks passed, never while tumbled") {
    auto c = cf_config("cf1", kCf1);
    c.requires_arming = true;
    World w(c);
    CHECK(w.cf.snapshot().supervisor_state == SupervisorState::pre_flight_checks_passed);
    CHECK_FALSE(w.cf.snapshot().armed);
    // Lying on its side: acc.z = cos(90 deg) = 0 < 0.5 g for more than 1 s is tumbled
    // (isTumbledCheck), and PreFlChecksPassed goes back to PreFlChecksNotPassed.
    w.cf.knock_over(kPi / 2);
    w.fly_for(1100ms);
    auto s = w.cf.snapshot();
    CHECK(s.tumbled);
    CHECK(s.supervisor_state == SupervisorState::pre_flight_checks_not_passed);
    CHECK(arm(w, true) == ArmReply{false, false});
    CHECK((supervisor_bits(w) & 0x0021) == 0x0020);  // is tumbled, not can be armed
    // A takeoff is busy: the motors may not run (crtpCommanderBlock).
    const auto hl = w.request(encode_hl_takeoff({kAllGroups, 1.0f, 0.0f, false, 2.0f}).value(),
                              Port::setpoint_hl, 0);
    CHECK(decode_hl_reply(hl).value().result == kEbusy);
    // Upright again: the next update is not tumbled, the one after passes the checks.
    w.cf.knock_over(0.0);
    w.fly_for(100ms);
    CHECK(w.cf.snapshot().supervisor_state == SupervisorState::pre_flight_checks_passed);
    CHECK(arm(w, true) == ArmReply{true, true});
    w.fly_for(50ms);
    CHECK(w.cf.snapshot().supervisor_state == SupervisorState::ready_to_fly);
    CHECK(arm(w, true) == ArmReply{true, true});  // already armed: taken as done
  }
}

// supervisor.c isFlyingCheck: flying while a motor ran above idle within the last 2 s
// (IS_FLYING_HYSTERESIS_THRESHOLD); Flying -> Landed when that clears. Landed -> Reset when
// supervisorIsLandingTimeout (LANDING_TIMEOUT_MS 3000, from entering Landed), Reset ->
// PreFlChecksNotPassed, where postTransitionActions disarms: a brushless drone must be
// armed again, a brushed one re-arms itself in PreFlChecksPassed.
TEST_CASE("supervisor: is-flying holds 2 s after the motors stop; 3 s after landing it disarms") {
  auto c = cf_config("cf1", kCf1);
  c.requires_arming = true;
  World w(c);
  REQUIRE(arm(w, true).is_armed);
  w.fly_for(50ms);
  w.take_off();
  const auto land = encode_hl_land({kAllGroups, 0.0f, 0.0f, true, 2.0f}).value();
  REQUIRE(decode_hl_reply(w.request(land, Port::setpoint_hl, 0)).value().result == 0);
  // The planner stops at the end of the landing and its null setpoint cuts the motors.
  Nanos off = w.clock.now();
  while (w.at(off).vehicle.motors_on) off += 2ms;
  REQUIRE(off < w.clock.now() + 3s);
  // The last update that saw thrust is the one before `off`, so Landed comes at the first
  // update 2 s after that one: between off + 1960 and off + 2000 ms.
  const Nanos last_thrust = next_update_after(off) - 40ms;
  const Nanos landed = last_thrust + 2000ms;
  CHECK(w.at(landed - 2ms).supervisor_state == SupervisorState::flying);
  CHECK(w.at(landed).supervisor_state == SupervisorState::landed);
  CHECK(w.cf.snapshot().armed);
  // More than 3 s after entering Landed: Reset, then PreFlChecksNotPassed (disarmed), then
  // PreFlChecksPassed, waiting for an arm request.
  CHECK(w.at(landed + 3000ms).supervisor_state == SupervisorState::landed);
  CHECK(w.at(landed + 3040ms).supervisor_state == SupervisorState::reset);
  CHECK(w.at(landed + 3080ms).supervisor_state == SupervisorState::pre_flight_checks_not_passed);
  auto s = w.at(landed + 3120ms);
  CHECK(s.supervisor_state == SupervisorState::pre_flight_checks_passed);
  CHECK_FALSE(s.armed);
}

// supervisor_state_machine.c: Flying -> Crashed on isTumbled; Crashed (the firmware's
// transitionsTumbled) -> PreFlChecksNotPassed only when neither crashed nor tumbled.
// supervisor.c isTumbledCheck: acc.z < 0.5 g for more than 1000 ms, or < -0.2 g (upside
// down) for more than 100 ms, timed from the first update that saw it; entering Crashed sets
// isCrashed, which only supervisorRequestCrashRecovery clears, and refuses while tumbled.
// Crashed is not a state the motors may run in, so supervisorOverrideSetpoint nulls them.
void crash_and_recover(bool upside_down) {
  World w;
  w.stream(position(0.0f, 0.0f, 1.0f), 3s);
  REQUIRE(w.cf.snapshot().supervisor_state == SupervisorState::flying);
  const Nanos knocked = w.clock.now();
  w.cf.knock_over(upside_down ? kPi : kPi / 2);
  const Nanos first_seen = next_update_after(knocked - 1ns);
  const Nanos crash = first_seen + (upside_down ? 120ms : 1040ms);  // first update past
  // The setpoints keep coming, the propellers keep pushing it against the floor.
  w.stream(position(0.0f, 0.0f, 1.0f), crash - knocked - 10ms);
  auto s = w.at(crash - 2ms);
  CHECK(s.supervisor_state == SupervisorState::flying);
  CHECK(s.vehicle.motors_on);
  s = w.at(crash);
  CHECK(s.supervisor_state == SupervisorState::crashed);
  CHECK(s.crashed);
  CHECK_FALSE(s.armed);  // postTransitionActions disarms outside the flying states
  w.stream(position(0.0f, 0.0f, 1.0f), 200ms);
  CHECK_FALSE(w.cf.snapshot().vehicle.motors_on);
  auto recover = [&w] {
    return decode_crash_recovery_reply(
               w.request(encode_crash_recovery(12), Port::supervisor, kSupervisorCommandChannel))
        .value();
  };
  CHECK(recover() == CrashRecoveryReply{false, false});  // still tumbled
  CHECK((supervisor_bits(w) & 0x00A0) == 0x00A0);        // is tumbled, is crashed
  w.cf.knock_over(0.0);
  w.fly_for(50ms);
  CHECK(w.cf.snapshot().supervisor_state == SupervisorState::crashed);  // until recovered
  CHECK(recover() == CrashRecoveryReply{true, true});
  // Crashed -> PreFlChecksNotPassed -> PreFlChecksPassed (auto-armed) -> ReadyToFly, then
  // the setpoints fly it again.
  w.stream(position(0.0f, 0.0f, 1.0f), 2s);
  s = w.cf.snapshot();
  CHECK(s.supervisor_state == SupervisorState::flying);
  CHECK(s.vehicle.motors_on);
  CHECK(s.vehicle.position.z() > 0.5);
}

TEST_CASE("supervisor: tumbled in flight is a crash: motors off until upright and recovered") {
  SUBCASE("on its side, 1 s") {
    crash_and_recover(false);
  }
  SUBCASE("upside down, 0.1 s") {
    crash_and_recover(true);
  }
}

// supervisor_state_machine.c: WarningLevelOut -> ExceptFreeFall on isTumbled, then Locked:
// a drone that tumbles while levelling out is locked until reboot, not merely crashed.
TEST_CASE("supervisor: tumbled during the level-out locks") {
  World w;
  w.stream(position(0.0f, 0.0f, 1.0f), 3s);
  const Nanos last = w.clock.now() - 10ms;
  REQUIRE(w.at(last + 600ms).supervisor_state == SupervisorState::warning_level_out);
  w.cf.knock_over(kPi);
  const Nanos tumbled = next_update_after(w.clock.now() - 1ns) + 120ms;
  CHECK(w.at(tumbled - 2ms).supervisor_state == SupervisorState::warning_level_out);
  CHECK(w.at(tumbled).supervisor_state == SupervisorState::exception_free_fall);
  auto s = w.at(tumbled + 40ms);
  CHECK(s.supervisor_state == SupervisorState::locked);
  CHECK_FALSE(s.vehicle.motors_on);
  CHECK(tumbled < last + 2000ms);  // the tumble, not the watchdog, locked it
}

// supervisor.c supervisorIsPreflightTimeout: in ReadyToFly for more than PREFLIGHT_TIMEOUT_MS
// (30000) since entering it, without taking off; ReadyToFly -> PreFlChecksNotPassed
// (disarmed) -> PreFlChecksPassed, where only a brushed build re-arms itself.
void preflight_timeout(bool brushless) {
  auto c = cf_config("cf1", kCf1);
  c.requires_arming = brushless;
  World w(c);
  Nanos ready = 80ms;  // brushed: the third update after boot
  if (brushless) {
    REQUIRE(arm(w, true).is_armed);
    ready = next_update_after(w.clock.now() - 1ns);
  }
  REQUIRE(w.at(ready).supervisor_state == SupervisorState::ready_to_fly);
  CHECK(w.at(ready + 30000ms).supervisor_state == SupervisorState::ready_to_fly);
  CHECK(w.at(ready + 30040ms).supervisor_state == SupervisorState::pre_flight_checks_not_passed);
  auto s = w.at(ready + 30080ms);
  CHECK(s.supervisor_state == SupervisorState::pre_flight_checks_passed);
  CHECK(s.armed == !brushless);
  s = w.at(ready + 30120ms);
  CHECK(s.supervisor_state ==
        (brushless ? SupervisorState::pre_flight_checks_passed : SupervisorState::ready_to_fly));
}

TEST_CASE("supervisor: 30 s ready to fly without flying disarms") {
  SUBCASE("brushed: re-armed") {
    preflight_timeout(false);
  }
  SUBCASE("brushless: stays disarmed") {
    preflight_timeout(true);
  }
}
