#include "sim/supervisor.hpp"

#include <chrono>

#include "crtp/supervisor_codec.hpp"

namespace flockd::sim {

using namespace std::chrono_literals;

std::string_view to_string(SimFlightState s) {
  switch (s) {
    case SimFlightState::not_armed:
      return "not_armed";
    case SimFlightState::ready:
      return "ready";
    case SimFlightState::flying:
      return "flying";
    case SimFlightState::warning_level_out:
      return "warning_level_out";
    case SimFlightState::locked:
      return "locked";
  }
  return "?";
}

std::string_view to_string(SupervisorAction a) {
  switch (a) {
    case SupervisorAction::none:
      return "none";
    case SupervisorAction::emergency_stop:
      return "emergency_stop";
  }
  return "?";
}

namespace {

constexpr Nanos kEmergencyWatchdog = 1000ms;  // DEFAULT_EMERGENCY_STOP_WATCHDOG_TIMEOUT

}  // namespace

void Supervisor::reset() {
  locked_ = false;
  emergency_stopped_ = false;
  watchdog_ = false;
  armed_ = !requires_arming_;
}

bool Supervisor::watchdog_expired(Nanos t) const {
  return watchdog_ && t - watchdog_last_ > kEmergencyWatchdog;
}

Handling Supervisor::on_request(const crtp::CrtpPacket& p, Nanos t, bool halted,
                                SupervisorAction& action, TransmitQueue& out) {
  action = SupervisorAction::none;
  auto req = crtp::decode_supervisor_request(p);
  if (!req) return Handling::unsupported;
  const int version =
      req->legacy ? crtp::kProtocolSupervisorPort - 1 : crtp::kProtocolSupervisorPort;
  switch (req->command) {
    case crtp::SupervisorCommand::arm: {
      const bool ok = !locked_ && !halted;
      if (ok) armed_ = req->arm;
      out.send(crtp::encode_arm_reply({ok, armed_}, version));
      break;
    }
    case crtp::SupervisorCommand::crash_recovery:
      out.send(crtp::encode_crash_recovery_reply({!locked_, !locked_}, version));
      break;
    case crtp::SupervisorCommand::emergency_stop:
      action = SupervisorAction::emergency_stop;
      break;
    case crtp::SupervisorCommand::emergency_stop_watchdog:
      watchdog_ = true;
      watchdog_last_ = t;
      break;
  }
  return Handling::handled;
}

Handling Supervisor::on_info(const crtp::CrtpPacket& p, const SupervisorInputs& in,
                             TransmitQueue& out) const {
  auto q = crtp::decode_supervisor_info_request(p);
  if (!q) return Handling::unsupported;
  const std::uint16_t bits = info_bits(in);
  const std::uint16_t value = *q == crtp::SupervisorInfo::state_bitfield
                                  ? bits
                                  : (crtp::supervisor_state_bit(bits, *q) ? 1 : 0);
  out.send(crtp::encode_supervisor_info_reply({*q, value}));
  return Handling::handled;
}

std::uint16_t Supervisor::info_bits(const SupervisorInputs& in) const {
  using crtp::SupervisorInfo;
  std::uint16_t b = 0;
  auto set = [&b](SupervisorInfo i, bool v) {
    if (v) b = static_cast<std::uint16_t>(b | (1u << (static_cast<unsigned>(i) - 1)));
  };
  set(SupervisorInfo::can_be_armed, !locked_ && !in.halted);
  set(SupervisorInfo::is_armed, armed_);
  set(SupervisorInfo::is_auto_armed, !requires_arming_);
  set(SupervisorInfo::can_fly, can_fly(in.halted));
  set(SupervisorInfo::is_flying, in.motors_on);
  set(SupervisorInfo::is_locked, locked_);
  // updateLogData: the planner following a plan, flying or landing (its state has the
  // FLYING bit), whoever holds the priority (a CRTP setpoint stops it anyway).
  set(SupervisorInfo::hl_control_active,
      in.high_level == HighLevelState::flying || in.high_level == HighLevelState::landing);
  set(SupervisorInfo::hl_traj_finished, in.high_level_finished);
  set(SupervisorInfo::hl_control_disabled, in.high_level == HighLevelState::disabled);
  return b;
}

SimFlightState Supervisor::flight_state(bool motors_on, bool level_out) const {
  if (locked_) return SimFlightState::locked;
  if (!armed_) return SimFlightState::not_armed;
  if (!motors_on) return SimFlightState::ready;
  return level_out ? SimFlightState::warning_level_out : SimFlightState::flying;
}

}  // namespace flockd::sim
