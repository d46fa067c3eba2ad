#pragma once
// The simulated Crazyflie's commander: which setpoint the controller flies, by priority,
// and how it ages. Models src/modules/src/commander.c (commanderSetSetpoint,
// commanderRelaxPriority, commanderGetSetpoint), the generic setpoint decoders of
// src/modules/src/crtp_commander_generic.c (crtpCommanderGenericDecodeSetpoint) and the
// meta command of src/modules/src/crtp_commander.c (notifySetpointsStopDecoder), and what
// src/modules/src/supervisor.c's supervisorOverrideSetpoint makes of the setpoint (the
// level-out; the watchdog that decides it is in sim/supervisor).
//
// Simplified: no setpoint queue between tasks; attitude-level setpoints (rpyt, attitude
// rates, cppm) are not modelled; a hover setpoint becomes a velocity setpoint whose z is
// a proportional climb towards its height; the level-out holds the height it started at.

#include <cstdint>
#include <optional>
#include <string_view>

#include "base/clock.hpp"
#include "crtp/packet.hpp"
#include "sim/dynamics.hpp"

namespace flockd::sim {

// Firmware commander priorities (commander.h): a setpoint is taken if its priority is at
// least the current one.
enum class CommanderPriority : std::uint8_t { disable = 0, high_level = 1, crtp = 2 };
std::string_view to_string(CommanderPriority p);

// A generic setpoint packet as the firmware decodes it.
struct DecodedSetpoint {
  enum class Outcome {
    accepted,     // setpoint (and hover_height) hold the setpoint
    halt,         // a known type of the wrong length: the firmware ASSERTs and halts
    unsupported,  // attitude-level setpoints: not modelled, ignored
  };
  Outcome outcome = Outcome::accepted;
  SimSetpoint setpoint;
  std::optional<double> hover_height;  // z_distance of a hover setpoint
};
std::string_view to_string(DecodedSetpoint::Outcome o);

// `vehicle`: the true state, for the hover setpoint's body frame and height error.
DecodedSetpoint decode_generic_setpoint(const crtp::CrtpPacket& p, const SimVehicleState& vehicle);

// What supervisorOverrideSetpoint (supervisor.c) does to the commander's setpoint, by
// supervisor state (sim/supervisor: setpoint_override).
enum class SetpointOverride {
  none,           // ready to fly, flying, landed
  level_out,      // warning, level out: x/y disabled, roll and pitch 0, yaw rate 0, z kept
  null_setpoint,  // every other state: motors off
};
std::string_view to_string(SetpointOverride o);

class Commander {
 public:
  // A fresh boot at t: no setpoint, disable priority.
  void reset(Nanos t);

  // A setpoint from CRTP: above the high-level planner's priority, always taken (the
  // caller stops the planner, as commanderSetSetpoint does for any priority above it).
  void set_crtp_setpoint(const SimSetpoint& sp, Nanos t, std::optional<double> hover_height);
  // The high-level planner's setpoint, commanderSetSetpoint at COMMANDER_PRIORITY_HIGHLEVEL:
  // taken (and timestamped) only if no higher priority holds; false when refused.
  bool set_high_level_setpoint(const SimSetpoint& sp, Nanos t);
  // notify-setpoints-stop (commanderRelaxPriority): down to COMMANDER_PRIORITY_LOWEST, the
  // high-level planner's, so its next setpoint (the null setpoint while it is stopped) is
  // taken. The caller tells the planner the current state.
  void relax_priority() { priority_ = CommanderPriority::high_level; }

  // What the controller is handed once supervisorOverrideSetpoint has had its say:
  // the null setpoint, the level-out of the current setpoint, or the current setpoint.
  // The level-out's height is taken when it begins, from the last setpoint (or from
  // `height_now` when that had none). The priority is left alone: commanderGetSetpoint
  // only reads the setpoint, so the last CRTP setpoint still shuts the planner out.
  SimSetpoint controller_setpoint(SetpointOverride o, double height_now);

  CommanderPriority priority() const { return priority_; }
  const SimSetpoint& setpoint() const { return setpoint_; }
  Nanos setpoint_age(Nanos now) const { return now - setpoint_time_; }
  bool level_out() const { return level_out_; }

 private:
  double level_out_height(double height_now) const;

  CommanderPriority priority_ = CommanderPriority::disable;
  SimSetpoint setpoint_;
  std::optional<double> hover_height_;  // z_distance when the last CRTP setpoint was a hover
  Nanos setpoint_time_{0};
  bool level_out_ = false;
  double level_height_ = 0.0;  // m, held during the level-out
};

}  // namespace flockd::sim
