// The simulated Crazyflie straight on the air (RadioMedium, no dongle): the radio chip's
// safelink and ESB behaviour, the commander watchdog, the high-level commander, the
// supervisor, param and log, platform services, and faults. Simulated clock throughout.

#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "crtp/high_level_codec.hpp"
#include "crtp/param_log_codec.hpp"
#include "crtp/platform_codec.hpp"
#include "crtp/setpoint_codec.hpp"
#include "crtp/supervisor_codec.hpp"
#include "sim_test_support.hpp"

namespace {

using namespace flockd;
using namespace flockd::crtp;
using namespace flockd::sim;
using namespace flockd::sim::test;

constexpr std::uint64_t kCf1 = 0xE7E7E7E701;
constexpr std::uint8_t kEnoent = 2;
constexpr std::uint8_t kEbusy = 16;
constexpr std::uint8_t kEacces = 13;
constexpr std::uint8_t kEexist = 17;
constexpr std::uint8_t kE2big = 7;

struct World {
  SimulatedClock clock;
  RadioMedium air{clock};
  SimulatedCrazyflie& cf;
  AirLink link;
  explicit World(SimulatedCrazyflieConfig c = cf_config("cf1", kCf1))
      : cf(air.add(std::move(c))), link(air, clock, kCf1) {}

  SimCrazyflieSnapshot at(Nanos t) {
    clock.advance_to(t);
    air.advance_to(t);
    return cf.snapshot();
  }
  // Keeps the link polled (every 10 ms) while simulated time passes, collecting downlink.
  void fly_for(Nanos d) {
    const Nanos end = clock.now() + d;
    while (clock.now() < end) {
      clock.advance(10ms);
      link.poll();
    }
  }
  void stream(const CrtpPacket& sp, Nanos d, Nanos period = 10ms) {
    const Nanos end = clock.now() + d;
    while (clock.now() < end) {
      link.send(sp);
      clock.advance(period);
    }
  }
  CrtpPacket request(const CrtpPacket& p, Port port, std::uint8_t channel) {
    link.send(p);
    auto reply = link.await(port, channel);
    REQUIRE_MESSAGE(reply.has_value(), "no reply on port ", to_string(port));
    return *reply;
  }
  void take_off(float height = 1.0f) {
    const auto r = request(encode_hl_takeoff({kAllGroups, height, 0.0f, false, 2.0f}).value(),
                           Port::setpoint_hl, kHighLevelChannel);
    REQUIRE(decode_hl_reply(r).value().result == 0);
    fly_for(3s);
  }
};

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

TEST_CASE("ESB retransmissions after lost acks are answered, not processed again") {
  World w;
  w.cf.set_packet_loss(0.0, 1.0);
  const auto e = w.link.raw(wire_of(position(0.0f, 0.0f, 0.5f)), 3);
  CHECK_FALSE(e.acked);
  CHECK(e.retries == 3);
  const auto c = w.cf.snapshot().counters;
  CHECK(c.unicast_heard == 4);
  CHECK(c.esb_retransmissions == 3);
  CHECK(c.downlink_lost == 4);
  CHECK(c.setpoints == 1);
}

// supervisor.c (updateAndPopulateConditions: COMMANDER_WDT_TIMEOUT_STABILIZE 500 ms and
// _SHUTDOWN 2000 ms; supervisorOverrideSetpoint: WarningLevelOut keeps z), the transitions
// Flying -> WarningLevelOut -> ExceptFreeFall -> Locked of supervisor_state_machine.c, and
// commander.c (commanderGetSetpoint does not touch the priority).
TEST_CASE("commander watchdog: level-out after 0.5 s, motors off and locked after 2 s") {
  World w;
  const auto sp = position(0.0f, 0.0f, 0.5f);
  w.stream(sp, 2s);
  const Nanos last = w.clock.now() - 10ms;  // the last setpoint
  auto s = w.at(last + 490ms);
  CHECK(s.flight_state == SimFlightState::flying);
  CHECK(s.priority == CommanderPriority::crtp);
  CHECK(std::abs(s.vehicle.position.z() - 0.5) < 0.05);
  s = w.at(last + 510ms);
  CHECK(s.flight_state == SimFlightState::warning_level_out);
  CHECK(s.priority == CommanderPriority::crtp);  // unchanged by the watchdog
  CHECK(s.setpoint.kind == SimSetpoint::Kind::level);
  CHECK(s.setpoint.position.z() == 0.5);  // the last setpoint's z (a float, 0.5 exactly)
  CHECK(s.vehicle.motors_on);
  s = w.at(last + 1990ms);
  CHECK(s.flight_state == SimFlightState::warning_level_out);
  CHECK(s.priority == CommanderPriority::crtp);
  CHECK(s.vehicle.motors_on);
  CHECK(std::abs(s.vehicle.position.z() - 0.5) < 0.03);
  s = w.at(last + 2010ms);
  CHECK(s.flight_state == SimFlightState::locked);
  CHECK_FALSE(s.vehicle.motors_on);
  // Locked until reboot: new setpoints do not spin the motors.
  w.stream(sp, 1s);
  s = w.cf.snapshot();
  CHECK(s.flight_state == SimFlightState::locked);
  CHECK_FALSE(s.vehicle.motors_on);
  CHECK(s.vehicle.position.z() == 0.0);
}

TEST_CASE("commander watchdog: a fresh setpoint during level-out resumes flight") {
  World w;
  const auto sp = position(0.0f, 0.0f, 0.5f);
  w.stream(sp, 1s);
  const Nanos last = w.clock.now() - 10ms;
  CHECK(w.at(last + 1500ms).flight_state == SimFlightState::warning_level_out);
  w.stream(sp, 100ms);
  const auto s = w.cf.snapshot();
  CHECK(s.flight_state == SimFlightState::flying);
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
//     null setpoint: motors off, it falls.
// The coast, by hand (as in test_dynamics.cpp): from v0 and the tilt theta0 at the
// start of the window, the tilt decaying as exp(-6 t) and drag d = 0.1 /s,
//   dx = v0 (1 - e^(-d T)) / d + A ((1 - e^(-6 T)) / 6 - (1 - e^(-d T)) / d),
//   A = g tan(theta0) / (d - 6).
// The window starts at 0.52 s, when the level setpoint has surely reached the controller
// (first watchdog tick after 0.5 s at 0.502 s, next 10 ms controller tick), and ends at
// 2.0 s, before the lock at 2.002 s: T = 1.48 s.
TEST_CASE("commander watchdog: a drone lost at 1 m/s coasts level at its height, then falls") {
  World w;
  w.stream(position(0.0f, 0.0f, 1.0f), 6s);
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
  REQUIRE(s.vehicle.velocity.x() == doctest::Approx(1.0).epsilon(0.02));

  s = w.at(last + 490ms);
  CHECK(s.flight_state == SimFlightState::flying);
  s = w.at(last + 520ms);
  REQUIRE(s.flight_state == SimFlightState::warning_level_out);
  CHECK(s.priority == CommanderPriority::crtp);
  CHECK(s.setpoint.kind == SimSetpoint::Kind::level);
  CHECK(s.setpoint.position.z() == 1.0);
  const double x0 = s.vehicle.position.x();
  const double v0 = s.vehicle.velocity.x();
  const double theta0 = s.vehicle.tilt.y();  // pitch: towards +x (yaw 0)
  CHECK(v0 > 0.3);                           // the first 0.5 s braked it, but not to rest

  double max_z_error = 0.0;
  for (Nanos t = last + 530ms; t <= last + 2000ms; t += 10ms) {
    s = w.at(t);
    REQUIRE(s.flight_state == SimFlightState::warning_level_out);
    REQUIRE(s.priority == CommanderPriority::crtp);
    REQUIRE(s.vehicle.motors_on);
    max_z_error = std::max(max_z_error, std::abs(s.vehicle.position.z() - 1.0));
  }
  const double T = 1.48;
  const double dd = SimDynamicsParams{}.drag;
  const double k = 1.0 / SimDynamicsParams{}.attitude_time_constant;
  const double drag_only = v0 * (1.0 - std::exp(-dd * T)) / dd;
  const double A = SimDynamicsParams::gravity * std::tan(theta0) / (dd - k);
  const double expected = drag_only + A * ((1.0 - std::exp(-k * T)) / k - drag_only / v0);
  const double dx = s.vehicle.position.x() - x0;
  MESSAGE("lost at 1 m/s: at 0.52 s v0 ", v0, " m/s, pitch ", theta0, " rad; dx over 1.48 s ", dx,
          " m, by hand ", expected, " (drag only ", drag_only, "), z within ", max_z_error);
  // The braking of the first 0.5 s leaves it tilted back (about -9 degrees), and that
  // tilt takes about g theta0 / 6 = 0.25 m/s off before it has decayed: the attitude term
  // is not small (-0.3 m of the 0.76 m drag-only coast), so it is in the expectation.
  // What is left out stays under 1 cm: the thrust is not tilt-compensated while the tilt
  // decays, so the horizontal push is g sin(theta), not g tan(theta) (theta0^3 / 2
  // terms, about 2 mm), the height loop's small correction of that, and Euler at 1 ms.
  CHECK(std::abs(dx - expected) < 0.01);
  CHECK(dx > 0.3);  // braking to rest would be a few cm
  CHECK(std::abs(s.vehicle.position.y()) < 0.01);
  CHECK(max_z_error < 0.03);            // the last setpoint's z, within cm
  CHECK(s.vehicle.velocity.x() > 0.1);  // still moving when the motors stop

  // Motors off at 2.002 s: locked, and it falls from 1 m, sqrt(2 / g) = 0.45 s.
  s = w.at(last + 2010ms);
  CHECK(s.flight_state == SimFlightState::locked);
  CHECK_FALSE(s.vehicle.motors_on);
  s = w.at(last + 2300ms);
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
  w.stream(position(0.0f, 0.0f, 0.6f), 3s);
  SUBCASE("hover: its z_distance") {
    HoverSetpoint h;
    h.z_distance = 0.75f;
    w.stream(encode_hover_setpoint(h, 12).value(), 3s);
    const Nanos last = w.clock.now() - 10ms;
    auto s = w.at(last + 520ms);
    REQUIRE(s.flight_state == SimFlightState::warning_level_out);
    CHECK(s.setpoint.kind == SimSetpoint::Kind::level);
    CHECK(s.setpoint.position.z() == 0.75);  // a float on the wire, 0.75 exactly
    s = w.at(last + 1990ms);
    CHECK(std::abs(s.vehicle.position.z() - 0.75) < 0.03);
  }
  SUBCASE("velocity-world: the height at the start of the level-out") {
    w.stream(encode_velocity_world_setpoint({{0.0f, 0.0f, 0.0f}, 0.0f}, 12).value(), 1s);
    const Nanos last = w.clock.now() - 10ms;
    auto s = w.at(last + 520ms);
    REQUIRE(s.flight_state == SimFlightState::warning_level_out);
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
  CHECK(s.high_level == HighLevelState::active);
  CHECK(s.priority == CommanderPriority::high_level);
  CHECK(s.flight_state == SimFlightState::flying);
  CHECK(std::abs(s.vehicle.position.z() - 1.0) < 0.05);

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
  CHECK(std::abs(s.vehicle.position.z() - 1.0) < 0.05);

  const auto land = encode_hl_land({kAllGroups, 0.0f, 0.0f, true, 2.0f}).value();
  CHECK(decode_hl_reply(w.request(land, Port::setpoint_hl, 0)).value().result == 0);
  w.fly_for(3s);
  s = w.cf.snapshot();
  CHECK(s.high_level == HighLevelState::stopped);
  CHECK_FALSE(s.vehicle.motors_on);
  CHECK(s.flight_state == SimFlightState::ready);  // landed, not locked
  CHECK(s.vehicle.position.z() < 0.05);
}

TEST_CASE("high-level commander: commands for another group are answered but not flown") {
  World w;
  const auto takeoff = encode_hl_takeoff({0x02, 1.0f, 0.0f, false, 2.0f}).value();
  CHECK(decode_hl_reply(w.request(takeoff, Port::setpoint_hl, 0)).value().result == 0);
  w.fly_for(1s);
  CHECK(w.cf.snapshot().high_level == HighLevelState::disabled);
  CHECK_FALSE(w.cf.snapshot().vehicle.motors_on);
}

TEST_CASE("commander priorities: streaming overrides the planner until notify-setpoints-stop") {
  SUBCASE("then a high-level land takes over cleanly") {
    World w;
    w.take_off();
    w.stream(position(1.0f, 0.0f, 1.0f), 2s);
    auto s = w.cf.snapshot();
    CHECK(s.priority == CommanderPriority::crtp);
    CHECK(s.high_level == HighLevelState::disabled);
    CHECK(std::abs(s.vehicle.position.x() - 1.0) < 0.1);
    w.link.send(encode_notify_setpoints_stop());
    CHECK(w.cf.snapshot().priority == CommanderPriority::high_level);
    w.request(encode_hl_land({kAllGroups, 0.0f, 0.0f, true, 2.0f}).value(), Port::setpoint_hl, 0);
    w.fly_for(3s);
    s = w.cf.snapshot();
    CHECK(s.flight_state == SimFlightState::ready);
    CHECK(s.vehicle.position.z() < 0.05);
    CHECK(std::abs(s.vehicle.position.x() - 1.0) < 0.1);  // landed where it was
  }
  SUBCASE("without a high-level command the last setpoint ages into the watchdog") {
    World w;
    w.take_off();
    w.stream(position(0.0f, 0.0f, 1.0f), 1s);
    w.link.send(encode_notify_setpoints_stop());
    w.fly_for(1s);
    CHECK(w.cf.snapshot().flight_state == SimFlightState::warning_level_out);
    w.fly_for(1100ms);
    CHECK(w.cf.snapshot().flight_state == SimFlightState::locked);
  }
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
  w.fly_for(20ms);
  auto s = w.cf.snapshot();
  CHECK(s.emergency_stopped);
  CHECK(s.flight_state == SimFlightState::locked);
  CHECK_FALSE(s.vehicle.motors_on);
  w.stream(position(0.0f, 0.0f, 1.0f), 1s);
  CHECK_FALSE(w.cf.snapshot().vehicle.motors_on);
  CHECK(w.cf.snapshot().vehicle.position.z() == 0.0);
  // Arming is refused, high-level commands are busy.
  const auto arm = w.request(encode_arm(true, 12), Port::supervisor, kSupervisorCommandChannel);
  CHECK(wire_of(arm) == bytes({0x91, 0x81, 0x00, 0x01}));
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
  CHECK(s.flight_state == SimFlightState::ready);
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
  CHECK(w.cf.snapshot().flight_state == SimFlightState::locked);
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
  // can_be_armed (bit 0), hl_traj_finished (9), hl_control_disabled (10).
  CHECK(bits() == 0x0601);
  CHECK(w.cf.snapshot().flight_state == SimFlightState::not_armed);
  const auto arm = w.request(encode_arm(true, 12), Port::supervisor, kSupervisorCommandChannel);
  CHECK(decode_arm_reply(arm).value() == ArmReply{true, true});
  // + is_armed (1), can_fly (3).
  CHECK(bits() == 0x060B);
  w.take_off();
  CHECK(w.cf.snapshot().vehicle.motors_on);
}

TEST_CASE("param: TOC v2, read, write and set-by-name") {
  World w;
  const auto info = w.request(encode_toc_info_request(TocKind::param), Port::param, kTocChannel);
  CHECK(decode_toc_info_reply(TocKind::param, info).value().count == 13);
  // PARAM_ADD_CORE(PARAM_UINT8, estimator, ...): uint8 0x08 | core 0x20.
  const auto item = w.request(encode_toc_item_request(TocKind::param, 0), Port::param, kTocChannel);
  CHECK(decode_toc_item_reply(TocKind::param, item).value() ==
        TocItem{0, 0x28, "stabilizer", "estimator"});
  // PARAM_ADD_CORE(PARAM_FLOAT | PARAM_PERSISTENT, kp_xy, ...): float 0x06 | extended 0x10 |
  // core 0x20.
  const auto mel = w.request(encode_toc_item_request(TocKind::param, 11), Port::param, kTocChannel);
  CHECK(decode_toc_item_reply(TocKind::param, mel).value() ==
        TocItem{11, 0x36, "ctrlMel", "kp_xy"});
  const auto end = w.request(encode_toc_item_request(TocKind::param, 13), Port::param, kTocChannel);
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
  // stabilizer.stop keeps the motors off whatever is commanded.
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
  CHECK(std::abs(v[0]) < 0.02);                        // on the floor, estimate noise
  CHECK(v[1] == doctest::Approx(4.15).epsilon(1e-6));  // full battery, motors off
  CHECK(v[2] == 0x060F);  // can be armed, armed, auto-armed, can fly, hl finished/disabled

  w.cf.set_battery_sag(0.5);
  w.fly_for(200ms);
  auto p = decode_packet(w.link.downlink.back());
  const auto sagged = unpack_log_values(decode_log_data(*p).value().values.span(), types).value();
  CHECK(sagged[1] == doctest::Approx(3.65).epsilon(1e-6));

  CHECK(control(encode_log_stop_block(1)).result == 0);
  w.link.downlink.clear();
  w.fly_for(300ms);
  CHECK(w.link.downlink.empty());
  CHECK(control(encode_log_reset()).result == 0);
  CHECK(control(encode_log_start_block(1, 10)).result == kEnoent);
}

TEST_CASE("platform version, firmware and device strings, echo, source") {
  World w;
  auto version = [&w](VersionCommand c) {
    return w.request(encode_version_request(c), Port::platform, kPlatformVersionChannel);
  };
  CHECK(decode_protocol_version_reply(version(VersionCommand::protocol_version)).value() == 12);
  CHECK(decode_version_text_reply(version(VersionCommand::firmware_version)).value().text ==
        "2026.04");
  CHECK(decode_version_text_reply(version(VersionCommand::device_type)).value().text == "CF21");
  const auto echo = encode_echo(bytes({1, 2, 3})).value();
  CHECK(w.request(echo, Port::link, kLinkEchoChannel) == echo);
  const auto source = w.request(encode_source_request(), Port::link, kLinkSourceChannel);
  CHECK(is_crazyflie_source(decode_source_reply(source).value()));
}

TEST_CASE("a setpoint of the wrong length halts the firmware; the radio chip still acks") {
  World w;
  const auto e = w.link.send(shorter(position(0.0f, 0.0f, 1.0f)));
  CHECK(e.acked);
  CHECK(w.cf.snapshot().halted);
  w.link.send(encode_version_request(VersionCommand::protocol_version));
  CHECK_FALSE(w.link.await(Port::platform, kPlatformVersionChannel, 20).has_value());
  CHECK(w.link.poll().acked);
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
  w.stream(position(0.0f, 0.0f, 1.0f), 3s, 10ms);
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
