#pragma once
// The simulated Crazyflie's supervisor: arming, the latching lock (emergency stop, the
// commander watchdog's timeout) and its keep-alive watchdog, the flight state and the
// supervisor.info bits. Models src/modules/src/supervisor.c (supervisorRequestArming,
// supervisorRequestCrashRecovery, checkEmergencyStopWatchdog, updateLogData,
// supervisorCanFly), the states of src/modules/src/supervisor_state_machine.c, and the
// requests of src/modules/src/platformservice.c (platformCommandProcess) and
// src/modules/src/crtp_localization_service.c (genericLocHandle: EMERGENCY_STOP,
// EMERGENCY_STOP_WATCHDOG).
//
// Simplified: five states instead of the state machine's full set (no tumble, crash or
// landed-timeout detection); a crash recovery request only reports; an armed drone stays
// armed after landing.

#include <cstdint>
#include <string_view>

#include "base/clock.hpp"
#include "crtp/packet.hpp"
#include "sim/commander.hpp"
#include "sim/high_level_commander.hpp"
#include "sim/packet_handling.hpp"
#include "sim/transmit_queue.hpp"

namespace flockd::sim {

// What the supervisor would say.
enum class SimFlightState {
  not_armed,          // arming required (brushless builds) and not armed
  ready,              // can fly, motors off
  flying,             // motors on, fresh setpoints
  warning_level_out,  // no setpoint for 0.5 s: levelled, height kept
  locked,             // no setpoint for 2 s while flying, or emergency stop: reboot needed
};
std::string_view to_string(SimFlightState s);

// What the rest of the firmware tells the supervisor for its info bits.
struct SupervisorInputs {
  bool halted = false;     // a firmware assertion
  bool motors_on = false;  // the controller runs the motors
  HighLevelState high_level = HighLevelState::stopped;
  bool high_level_finished = true;
  CommanderPriority priority = CommanderPriority::disable;
};

// What a supervisor request asks of the rest of the firmware.
enum class SupervisorAction { none, emergency_stop };
std::string_view to_string(SupervisorAction a);

class Supervisor {
 public:
  // requires_arming: brushless builds; brushed ones auto-arm.
  explicit Supervisor(bool requires_arming) : requires_arming_(requires_arming) {}

  // A fresh boot: unlocked, armed unless arming is required, no watchdog.
  void reset();

  // At a firmware tick: true when the emergency stop watchdog ran out (the caller stops).
  bool watchdog_expired(Nanos t) const;
  // Latches until reboot.
  void lock() { locked_ = true; }
  void emergency_stop() {
    emergency_stopped_ = true;
    lock();
  }

  // A supervisor request (arm, crash recovery, emergency stop, its watchdog); replies go to
  // `out`. An emergency stop is left to the caller, who stops the rest of the firmware.
  Handling on_request(const crtp::CrtpPacket& p, Nanos t, bool halted, SupervisorAction& action,
                      TransmitQueue& out);
  // A supervisor.info query.
  Handling on_info(const crtp::CrtpPacket& p, const SupervisorInputs& in, TransmitQueue& out) const;

  bool can_fly(bool halted) const { return !locked_ && !halted && armed_; }
  std::uint16_t info_bits(const SupervisorInputs& in) const;  // supervisor.info
  SimFlightState flight_state(bool motors_on, bool level_out) const;

  bool armed() const { return armed_; }
  bool locked() const { return locked_; }
  bool emergency_stopped() const { return emergency_stopped_; }
  bool watchdog_running() const { return watchdog_; }

 private:
  const bool requires_arming_;
  bool armed_ = true;
  bool locked_ = false;
  bool emergency_stopped_ = false;
  bool watchdog_ = false;
  Nanos watchdog_last_{0};
};

}  // namespace flockd::sim
