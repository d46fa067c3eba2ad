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
  }
  return "?";
}

bool is_dongle_fault(SimFault f) {
  return f == SimFault::unplug || f == SimFault::replug || f == SimFault::stall;
}

bool fault_takes_value(SimFault f) {
  return f == SimFault::loss || f == SimFault::latency;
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
  const bool has_controller = std::any_of(
      out.begin(), out.end(), [](const EffectiveParam& e) { return e.name == kControllerParam; });
  if (config.stream.setpoint == SetpointKind::full_state && !has_controller) {
    out.push_back(
        {std::string(kControllerParam), kMellingerController, ParamSource::full_state_default});
  }
  return out;
}

}  // namespace flockd::config
