#pragma once
// The simulated Crazyflie's supervisor: its state machine, arming, the commander watchdog,
// is-flying, tumble and crash detection, the pre-flight and landing timeouts, the emergency
// stop and its keep-alive watchdog, and the supervisor.info bits. Models firmware 2026.04:
// src/modules/src/supervisor.c (supervisorUpdate at RATE_SUPERVISOR 25 Hz,
// updateAndPopulateConditions, isFlyingCheck, isTumbledCheck, supervisorIsPreflightTimeout,
// supervisorIsLandingTimeout, checkEmergencyStopWatchdog, postTransitionActions,
// supervisorRequestArming, supervisorRequestCrashRecovery, supervisorOverrideSetpoint,
// supervisorAreMotorsAllowedToRun, updateLogData), the transitions of
// src/modules/src/supervisor_state_machine.c (supervisorStateUpdate), the requests of
// src/modules/src/crtp_supervisor.c (handleSupervisorCommand, handleSupervisorInfo),
// src/modules/src/platformservice.c (platformCommandProcess) and
// src/modules/src/crtp_localization_service.c (genericLocHandle: EMERGENCY_STOP,
// EMERGENCY_STOP_WATCHDOG), and the defaults of src/platform/interface/platform_defaults.h.
//
// Simplified: the motors' "ratio over idle" is the simulated thrust being above zero (idle
// thrust 0, as on brushed builds); the accelerometer is the specific force of the
// simulated vehicle, noise-free; the timeouts and the tumble check are not parameters.

#include <Eigen/Core>
#include <cstdint>
#include <optional>
#include <string_view>

#include "base/clock.hpp"
#include "crtp/packet.hpp"
#include "sim/commander.hpp"
#include "sim/dynamics.hpp"
#include "sim/high_level_commander.hpp"
#include "sim/packet_handling.hpp"
#include "sim/transmit_queue.hpp"

namespace flockd::sim {

// The supervisor's states (supervisor_state_machine.h, supervisorState_t).
enum class SupervisorState {
  not_initialized,
  pre_flight_checks_not_passed,
  pre_flight_checks_passed,  // the only state an arming request is taken in
  ready_to_fly,
  flying,
  landed,
  reset,
  warning_level_out,    // the commander watchdog's warning: levelled, height kept
  exception_free_fall,  // on the way to locked: motors off
  locked,               // reboot needed
  crashed,              // tumbled in flight: motors off until a crash recovery request
};
std::string_view to_string(SupervisorState s);

// The conditions the transitions read (supervisorConditionBits_t).
struct SupervisorConditions {
  bool armed = false;
  bool is_flying = false;
  bool is_tumbled = false;
  bool commander_watchdog_warning = false;  // setpoint older than 0.5 s
  bool commander_watchdog_timeout = false;  // setpoint older than 2 s
  bool emergency_stop = false;
  bool is_crashed = false;
  bool preflight_timeout = false;
  bool landing_timeout = false;
  bool operator==(const SupervisorConditions&) const = default;
};

// supervisorStateUpdate: the first transition of `s` whose triggers match and whose
// blockers do not, or `s`.
SupervisorState next_supervisor_state(SupervisorState s, const SupervisorConditions& c);

// supervisorAreMotorsAllowedToRun.
bool motors_allowed(SupervisorState s);

// supervisorOverrideSetpoint: what a state does to the commander's setpoint.
SetpointOverride setpoint_override(SupervisorState s);

// sensorData_t's acc: the specific force in the body frame, in g (1 on z when resting
// level, about 0 in free fall, -1 on z upside down).
Eigen::Vector3d accelerometer_g(const SimVehicleState& s);

// What the rest of the firmware shows the supervisor at its update.
struct SupervisorInputs {
  Eigen::Vector3d acc_g = Eigen::Vector3d::UnitZ();
  bool thrust_over_idle = false;  // a motor above the idle thrust
  Nanos setpoint_age{0};          // of the setpoint the commander hands out
  bool stop_param = false;        // stabilizer.stop != 0
  HighLevelState high_level = HighLevelState::stopped;
  bool high_level_finished = true;
};

class Supervisor {
 public:
  // requires_arming: brushless builds (CONFIG_MOTORS_REQUIRE_ARMING); brushed ones auto-arm.
  explicit Supervisor(bool requires_arming) : requires_arming_(requires_arming) {}

  // A fresh boot at t: not initialized, disarmed, nothing requested; first update at t.
  void reset(Nanos t);

  // Called every firmware tick; runs supervisorUpdate at 25 Hz from boot.
  void update(Nanos t, const SupervisorInputs& in);

  // A supervisor request (arm, crash recovery, emergency stop, its watchdog); replies go to
  // `out`. The stop and the watchdog act at the next update, as in the firmware.
  Handling on_request(const crtp::CrtpPacket& p, Nanos t, TransmitQueue& out);
  // A supervisor.info query: the bitfield as of the last update.
  Handling on_info(const crtp::CrtpPacket& p, TransmitQueue& out) const;

  SupervisorState state() const { return state_; }
  const SupervisorConditions& conditions() const { return conditions_; }
  bool motors_allowed() const { return sim::motors_allowed(state_); }
  SetpointOverride setpoint_override() const { return sim::setpoint_override(state_); }
  std::uint16_t info_bits() const { return info_bits_; }  // supervisor.info

  bool armed() const { return armed_; }
  bool crashed() const { return crashed_; }
  bool locked() const { return state_ == SupervisorState::locked; }
  // An emergency stop was requested, its watchdog ran out, or stabilizer.stop was set.
  bool emergency_stopped() const { return emergency_stopped_; }
  bool watchdog_running() const { return watchdog_last_.has_value(); }

 private:
  SupervisorConditions populate(Nanos t, const SupervisorInputs& in);
  bool tumble_check(Nanos t, const Eigen::Vector3d& acc_g);
  void after_transition(Nanos t);
  bool request_arming(bool arm);
  bool request_crash_recovery();
  std::uint16_t bits(const SupervisorInputs& in) const;

  const bool requires_arming_;
  SupervisorState state_ = SupervisorState::not_initialized;
  SupervisorConditions conditions_;
  Nanos next_update_{0};
  bool armed_ = false;
  bool crashed_ = false;
  bool emergency_requested_ = false;
  bool emergency_stopped_ = false;
  std::optional<Nanos> watchdog_last_;   // latest emergency-stop watchdog notification
  std::optional<Nanos> tumble_since_;    // first update tilted (initialTumbleTick)
  std::optional<Nanos> latest_thrust_;   // latest update with thrust over idle
  std::optional<Nanos> latest_arming_;   // entry into ready to fly
  std::optional<Nanos> latest_landing_;  // entry into landed
  std::uint16_t info_bits_ = 0;
};

}  // namespace flockd::sim
