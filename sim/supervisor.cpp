#include "sim/supervisor.hpp"

#include <chrono>
#include <cmath>

#include "crtp/supervisor_codec.hpp"

namespace flockd::sim {

using namespace std::chrono_literals;

std::string_view to_string(SupervisorState s) {
  switch (s) {
    case SupervisorState::not_initialized:
      return "not_initialized";
    case SupervisorState::pre_flight_checks_not_passed:
      return "pre_flight_checks_not_passed";
    case SupervisorState::pre_flight_checks_passed:
      return "pre_flight_checks_passed";
    case SupervisorState::ready_to_fly:
      return "ready_to_fly";
    case SupervisorState::flying:
      return "flying";
    case SupervisorState::landed:
      return "landed";
    case SupervisorState::reset:
      return "reset";
    case SupervisorState::warning_level_out:
      return "warning_level_out";
    case SupervisorState::exception_free_fall:
      return "exception_free_fall";
    case SupervisorState::locked:
      return "locked";
    case SupervisorState::crashed:
      return "crashed";
  }
  return "?";
}

namespace {

// supervisor.c and platform_defaults.h (firmware 2026.04).
constexpr Nanos kUpdatePeriod = 40ms;          // RATE_SUPERVISOR, 25 Hz
constexpr Nanos kEmergencyWatchdog = 1000ms;   // DEFAULT_EMERGENCY_STOP_WATCHDOG_TIMEOUT
constexpr Nanos kIsFlyingHysteresis = 2000ms;  // IS_FLYING_HYSTERESIS_THRESHOLD
constexpr Nanos kWatchdogWarning = 500ms;      // COMMANDER_WDT_TIMEOUT_STABILIZE
constexpr Nanos kWatchdogTimeout = 2000ms;     // COMMANDER_WDT_TIMEOUT_SHUTDOWN
constexpr Nanos kPreflightTimeout = 30000ms;   // PREFLIGHT_TIMEOUT_MS
constexpr Nanos kLandingTimeout = 3000ms;      // LANDING_TIMEOUT_MS
// isTumbledCheck (SUPERVISOR_TUMBLE_CHECK_ACCEPTED_*): tilted means acc.z below 0.5 g
// (60 degrees when resting), for more than 1 s; upside down below -0.2 g, for more than
// 0.1 s; all three axes under 0.1 g is free fall, which restarts the clock.
constexpr double kTiltAccZ = 0.5;
constexpr Nanos kTiltTime = 1000ms;
constexpr double kUpsideDownAccZ = -0.2;
constexpr Nanos kUpsideDownTime = 100ms;
constexpr double kFreeFall = 0.1;

}  // namespace

// The transition lists of supervisor_state_machine.c, in their order: the first match wins.
SupervisorState next_supervisor_state(SupervisorState s, const SupervisorConditions& c) {
  using S = SupervisorState;
  switch (s) {
    case S::not_initialized:
      return S::pre_flight_checks_not_passed;
    case S::pre_flight_checks_not_passed:
      if (c.emergency_stop) return S::exception_free_fall;
      if (!c.is_tumbled) return S::pre_flight_checks_passed;  // the only pre-flight check
      return s;
    case S::pre_flight_checks_passed:
      if (c.emergency_stop) return S::exception_free_fall;
      if (c.is_tumbled) return S::pre_flight_checks_not_passed;
      if (c.armed) return S::ready_to_fly;
      return s;
    case S::ready_to_fly:
      if (c.emergency_stop) return S::exception_free_fall;
      if (c.is_tumbled || c.preflight_timeout || !c.armed) return S::pre_flight_checks_not_passed;
      if (c.is_flying) return S::flying;
      return s;
    case S::flying:
      if (c.commander_watchdog_timeout || c.emergency_stop) return S::exception_free_fall;
      if (c.is_tumbled) return S::crashed;
      if (!c.armed) return S::reset;
      if (c.commander_watchdog_warning) return S::warning_level_out;
      if (!c.is_flying) return S::landed;
      return s;
    case S::landed:
      if (c.landing_timeout || !c.armed) return S::reset;
      if (c.is_flying) return S::flying;
      return s;
    case S::reset:
      return S::pre_flight_checks_not_passed;
    case S::warning_level_out:
      if (c.commander_watchdog_timeout || c.is_tumbled || c.emergency_stop) {
        return S::exception_free_fall;
      }
      if (!c.commander_watchdog_warning && !c.commander_watchdog_timeout) return S::flying;
      return s;
    case S::exception_free_fall:
      return S::locked;
    case S::locked:
      return s;
    case S::crashed:  // the firmware's transitionsTumbled
      if (!c.is_crashed && !c.is_tumbled) return S::pre_flight_checks_not_passed;
      if (c.emergency_stop) return S::locked;
      return s;
  }
  return s;
}

bool motors_allowed(SupervisorState s) {
  return s == SupervisorState::ready_to_fly || s == SupervisorState::flying ||
         s == SupervisorState::warning_level_out || s == SupervisorState::landed;
}

SetpointOverride setpoint_override(SupervisorState s) {
  switch (s) {
    case SupervisorState::ready_to_fly:
    case SupervisorState::landed:
    case SupervisorState::flying:
      return SetpointOverride::none;
    case SupervisorState::warning_level_out:
      return SetpointOverride::level_out;
    default:
      return SetpointOverride::null_setpoint;
  }
}

Eigen::Vector3d accelerometer_g(const SimVehicleState& s) {
  const Eigen::Vector3d specific_force =
      s.acceleration + SimDynamicsParams::gravity * Eigen::Vector3d::UnitZ();
  return s.attitude.conjugate() * specific_force / SimDynamicsParams::gravity;
}

void Supervisor::reset(Nanos t) {
  state_ = SupervisorState::not_initialized;
  conditions_ = SupervisorConditions{};
  next_update_ = t;
  armed_ = false;
  crashed_ = false;
  emergency_requested_ = false;
  emergency_stopped_ = false;
  watchdog_last_.reset();
  tumble_since_.reset();
  latest_thrust_.reset();
  latest_arming_.reset();
  latest_landing_.reset();
  info_bits_ = 0;
}

void Supervisor::update(Nanos t, const SupervisorInputs& in) {
  if (t < next_update_) return;
  next_update_ += kUpdatePeriod;
  conditions_ = populate(t, in);
  const SupervisorState next = next_supervisor_state(state_, conditions_);
  if (next != state_) {
    state_ = next;
    after_transition(t);
  }
  info_bits_ = bits(in);
}

SupervisorConditions Supervisor::populate(Nanos t, const SupervisorInputs& in) {
  SupervisorConditions c;
  c.armed = armed_;
  if (in.thrust_over_idle) latest_thrust_ = t;
  c.is_flying = latest_thrust_ && t - *latest_thrust_ < kIsFlyingHysteresis;
  c.is_tumbled = tumble_check(t, in.acc_g);
  c.commander_watchdog_warning = in.setpoint_age > kWatchdogWarning;
  c.commander_watchdog_timeout = in.setpoint_age > kWatchdogTimeout;
  const bool watchdog_ok = !watchdog_last_ || t < *watchdog_last_ + kEmergencyWatchdog;
  c.emergency_stop = !watchdog_ok || emergency_requested_ || in.stop_param;
  if (c.emergency_stop) emergency_stopped_ = true;
  c.is_crashed = crashed_;
  c.preflight_timeout = state_ == SupervisorState::ready_to_fly && latest_arming_ &&
                        t - *latest_arming_ > kPreflightTimeout;
  c.landing_timeout = latest_landing_ && t - *latest_landing_ > kLandingTimeout;
  return c;
}

bool Supervisor::tumble_check(Nanos t, const Eigen::Vector3d& a) {
  if (std::abs(a.x()) < kFreeFall && std::abs(a.y()) < kFreeFall && std::abs(a.z()) < kFreeFall) {
    tumble_since_.reset();  // falling is a flight mode
  }
  if (a.z() >= kTiltAccZ) {
    tumble_since_.reset();
    return false;
  }
  if (!tumble_since_) tumble_since_ = t;
  const Nanos tilted_for = t - *tumble_since_;
  return (a.z() < kUpsideDownAccZ && tilted_for > kUpsideDownTime) || tilted_for > kTiltTime;
}

// postTransitionActions.
void Supervisor::after_transition(Nanos t) {
  if (state_ == SupervisorState::ready_to_fly) latest_arming_ = t;
  if (state_ == SupervisorState::landed) latest_landing_ = t;
  if (state_ == SupervisorState::crashed) crashed_ = true;
  if (!motors_allowed()) request_arming(false);  // disarmed outside the flying states
  if (!requires_arming_ && state_ == SupervisorState::pre_flight_checks_passed) {
    request_arming(true);  // auto-arming
  }
}

bool Supervisor::request_arming(bool arm) {
  if (arm == armed_) return true;
  if (arm && state_ != SupervisorState::pre_flight_checks_passed) return false;
  armed_ = arm;
  return true;
}

bool Supervisor::request_crash_recovery() {
  if (!crashed_) return true;
  if (conditions_.is_tumbled) return false;  // still lying on its side
  crashed_ = false;
  return true;
}

Handling Supervisor::on_request(const crtp::CrtpPacket& p, Nanos t, TransmitQueue& out) {
  auto req = crtp::decode_supervisor_request(p);
  if (!req) return Handling::unsupported;
  const int version =
      req->legacy ? crtp::kProtocolSupervisorPort - 1 : crtp::kProtocolSupervisorPort;
  switch (req->command) {
    case crtp::SupervisorCommand::arm: {
      const bool ok = request_arming(req->arm);
      out.send(crtp::encode_arm_reply({ok, armed_}, version));
      break;
    }
    case crtp::SupervisorCommand::crash_recovery: {
      const bool ok = request_crash_recovery();
      out.send(crtp::encode_crash_recovery_reply({ok, !crashed_}, version));
      break;
    }
    case crtp::SupervisorCommand::emergency_stop:
      emergency_requested_ = true;
      break;
    case crtp::SupervisorCommand::emergency_stop_watchdog:
      watchdog_last_ = t;
      break;
  }
  return Handling::handled;
}

Handling Supervisor::on_info(const crtp::CrtpPacket& p, TransmitQueue& out) const {
  auto q = crtp::decode_supervisor_info_request(p);
  if (!q) return Handling::unsupported;
  const std::uint16_t value = *q == crtp::SupervisorInfo::state_bitfield
                                  ? info_bits_
                                  : (crtp::supervisor_state_bit(info_bits_, *q) ? 1 : 0);
  out.send(crtp::encode_supervisor_info_reply({*q, value}));
  return Handling::handled;
}

// updateLogData.
std::uint16_t Supervisor::bits(const SupervisorInputs& in) const {
  using crtp::SupervisorInfo;
  std::uint16_t b = 0;
  auto set = [&b](SupervisorInfo i, bool v) {
    if (v) b = static_cast<std::uint16_t>(b | (1u << (static_cast<unsigned>(i) - 1)));
  };
  set(SupervisorInfo::can_be_armed, state_ == SupervisorState::pre_flight_checks_passed);
  set(SupervisorInfo::is_armed, armed_);
  set(SupervisorInfo::is_auto_armed, !requires_arming_);
  set(SupervisorInfo::can_fly, motors_allowed());
  set(SupervisorInfo::is_flying,
      state_ == SupervisorState::flying || state_ == SupervisorState::warning_level_out);
  set(SupervisorInfo::is_tumbled, conditions_.is_tumbled);
  set(SupervisorInfo::is_locked, locked());
  set(SupervisorInfo::is_crashed, crashed_);
  // The planner following a plan, flying or landing (its state has the FLYING bit).
  set(SupervisorInfo::hl_control_active,
      in.high_level == HighLevelState::flying || in.high_level == HighLevelState::landing);
  set(SupervisorInfo::hl_traj_finished, in.high_level_finished);
  set(SupervisorInfo::hl_control_disabled, in.high_level == HighLevelState::disabled);
  return b;
}

}  // namespace flockd::sim
