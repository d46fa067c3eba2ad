#include "config/flight_config.hpp"

#include <algorithm>

namespace flockd::config {

std::string_view to_string(SetpointKind k) {
  switch (k) {
    case SetpointKind::full_state:
      return "full_state";
    case SetpointKind::position:
      return "position";
  }
  return "?";
}

std::string_view to_string(StreamMode m) {
  switch (m) {
    case StreamMode::streaming:
      return "streaming";
    case StreamMode::onboard:
      return "onboard";
    case StreamMode::auto_select:
      return "auto";
  }
  return "?";
}

std::string_view to_string(OnboardFormat f) {
  switch (f) {
    case OnboardFormat::auto_select:
      return "auto";
    case OnboardFormat::compressed:
      return "compressed";
    case OnboardFormat::poly4d:
      return "poly4d";
  }
  return "?";
}

std::string_view to_string(RadioDriver d) {
  switch (d) {
    case RadioDriver::crazyradio:
      return "crazyradio";
    case RadioDriver::mock:
      return "mock";
    case RadioDriver::udp:
      return "udp";
  }
  return "?";
}

std::string_view to_string(MockDongle d) {
  switch (d) {
    case MockDongle::crazyradio2:
      return "crazyradio2";
    case MockDongle::crazyradio_pa:
      return "crazyradio_pa";
  }
  return "?";
}

std::string_view to_string(MocapProtocol p) {
  switch (p) {
    case MocapProtocol::plain:
      return "plain";
    case MocapProtocol::natnet:
      return "natnet";
    case MocapProtocol::qualisys:
      return "qualisys";
  }
  return "unknown";
}

std::string_view to_string(MocapTracking t) {
  switch (t) {
    case MocapTracking::rigid_bodies:
      return "rigid_bodies";
    case MocapTracking::single_marker:
      return "single_marker";
  }
  return "?";
}

std::string_view to_string(PoseDelivery d) {
  switch (d) {
    case PoseDelivery::broadcast:
      return "broadcast";
    case PoseDelivery::unicast:
      return "unicast";
  }
  return "?";
}

std::string_view to_string(MocapStream s) {
  switch (s) {
    case MocapStream::udp:
      return "udp";
    case MocapStream::tcp:
      return "tcp";
  }
  return "?";
}

std::string_view to_string(MocapUpAxis a) {
  switch (a) {
    case MocapUpAxis::z:
      return "z";
    case MocapUpAxis::y:
      return "y";
  }
  return "unknown";
}

std::string_view to_string(PoseSend s) {
  switch (s) {
    case PoseSend::positions:
      return "positions";
    case PoseSend::poses:
      return "poses";
  }
  return "unknown";
}

std::string_view to_string(PositioningSource s) {
  switch (s) {
    case PositioningSource::onboard:
      return "onboard";
    case PositioningSource::external:
      return "external";
  }
  return "unknown";
}

std::string_view to_string(SimFirmware f) {
  switch (f) {
    case SimFirmware::modelled:
      return "modelled";
    case SimFirmware::sitl:
      return "sitl";
  }
  return "unknown";
}

std::string_view to_string(LostPolicy p) {
  switch (p) {
    case LostPolicy::land:
      return "land";
    case LostPolicy::stop:
      return "stop";
  }
  return "?";
}

std::string_view to_string(ScriptAction a) {
  switch (a) {
    case ScriptAction::takeoff:
      return "takeoff";
    case ScriptAction::assemble:
      return "assemble";
    case ScriptAction::go:
      return "go";
    case ScriptAction::pause:
      return "pause";
    case ScriptAction::resume:
      return "resume";
    case ScriptAction::formation:
      return "formation";
    case ScriptAction::detach:
      return "detach";
    case ScriptAction::attach:
      return "attach";
    case ScriptAction::land:
      return "land";
    case ScriptAction::estop:
      return "estop";
    case ScriptAction::wait:
      return "wait";
    case ScriptAction::fault:
      return "fault";
  }
  return "?";
}

std::string_view to_string(SimFault f) {
  switch (f) {
    case SimFault::dead:
      return "dead";
    case SimFault::alive:
      return "alive";
    case SimFault::loss:
      return "loss";
    case SimFault::latency:
      return "latency";
    case SimFault::reboot:
      return "reboot";
    case SimFault::unplug:
      return "unplug";
    case SimFault::replug:
      return "replug";
    case SimFault::stall:
      return "stall";
    case SimFault::occluded:
      return "occluded";
    case SimFault::mocap_down:
      return "mocap_down";
    case SimFault::battery:
      return "battery";
    case SimFault::signal:
      return "signal";
  }
  return "?";
}

bool is_dongle_fault(SimFault f) {
  return f == SimFault::unplug || f == SimFault::replug || f == SimFault::stall;
}

bool is_mocap_fault(SimFault f) {
  return f == SimFault::mocap_down;
}

bool fault_takes_value(SimFault f) {
  return f == SimFault::loss || f == SimFault::latency || f == SimFault::occluded ||
         f == SimFault::mocap_down || f == SimFault::battery || f == SimFault::signal;
}

std::string_view to_string(ParamSource s) {
  switch (s) {
    case ParamSource::all:
      return "all";
    case ParamSource::type:
      return "type";
    case ParamSource::drone:
      return "drone";
    case ParamSource::full_state_default:
      return "full_state_default";
    case ParamSource::external_default:
      return "external_default";
    case ParamSource::initial_yaw:
      return "initial_yaw";
  }
  return "?";
}

std::vector<EffectiveParam> effective_firmware_params(const FlightConfig& config,
                                                      std::size_t drone) {
  std::vector<EffectiveParam> out;
  const auto apply = [&](const std::vector<FirmwareParam>& level, ParamSource source) {
    for (const auto& p : level) {
      const auto it = std::find_if(out.begin(), out.end(),
                                   [&](const EffectiveParam& e) { return e.name == p.name; });
      if (it != out.end()) {
        *it = {p.name, p.value, source};
      } else {
        out.push_back({p.name, p.value, source});
      }
    }
  };
  apply(config.firmware_params, ParamSource::all);
  const DroneConfig& d = config.drones.at(drone);
  for (const auto& t : config.drone_types) {
    if (t.name == d.type) apply(t.firmware_params, ParamSource::type);
  }
  apply(d.firmware_params, ParamSource::drone);
  // Whether a level of the config already sets `name` (flockd's defaults then stay out).
  const auto given = [&](std::string_view name) {
    return std::any_of(out.begin(), out.end(),
                       [&](const EffectiveParam& e) { return e.name == name; });
  };
  const auto add = [&](std::string_view name, double value, ParamSource source) {
    if (!given(name)) out.push_back({std::string(name), value, source});
  };
  if (config.stream.setpoint == SetpointKind::full_state) {
    add(kControllerParam, kMellingerController, ParamSource::full_state_default);
  }
  if (config.positioning.source == PositioningSource::external) {
    // The firmware fuses an external position with std 0.01 m by default, a figure for a
    // coarse system; a mocap is good to a millimetre, and with 1 cm the filter leans on its
    // accelerometer and lags in every manoeuvre (flown: +55 % reference error on the HIL
    // line, +9 % with 1 to 2 mm). Crazyswarm2 writes 1e-3 and 0.05 rad for the attitude.
    add(kExtPosStdDevParam, kExternalPosStdDev, ParamSource::external_default);
    if (config.positioning.mocap && config.positioning.mocap->send == PoseSend::poses) {
      add(kExtQuatStdDevParam, kExternalQuatStdDev, ParamSource::external_default);
    }
  }
  if (d.initial_yaw != 0.0) {
    // The Kalman filter starts at yaw 0 (kalmanCoreDefaultParams), and positions alone (a
    // mocap's, a Loco's) make yaw only weakly observable: a drone set down at 90 degrees
    // flew its first metres on a yaw estimate a quarter turn off (3.8 m from its reference
    // in the simulator). Its heading as initialYaw, then a re-init that takes it; not
    // initialX/Y/Z, which would make a positioning system that never converged look as if
    // every drone stood on its pad (Mission::check_start_positions).
    // The re-init last, so that it takes the yaw (a reset the config asks for is its own).
    if (!given(kInitialYawParam)) {
      add(kInitialYawParam, d.initial_yaw, ParamSource::initial_yaw);
      add(kResetEstimationParam, 1.0, ParamSource::initial_yaw);
    }
  }
  return out;
}

BatteryLevels battery_levels(const FlightConfig& config, std::size_t drone) {
  const std::string& type = config.drones.at(drone).type;
  for (const auto& t : config.drone_types) {
    if (t.name == type && t.battery) return *t.battery;
  }
  return config.battery.levels;
}

}  // namespace flockd::config
