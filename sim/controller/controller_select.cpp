#include "sim/controller/controller_select.hpp"

namespace flockd::sim {

std::string_view to_string(ControllerType t) {
  switch (t) {
    case ControllerType::auto_select:
      return "auto_select";
    case ControllerType::pid:
      return "pid";
    case ControllerType::mellinger:
      return "mellinger";
    case ControllerType::indi:
      return "indi";
    case ControllerType::brescianini:
      return "brescianini";
  }
  return "unknown";
}

std::string_view firmware_name(ControllerType t) {
  switch (t) {
    case ControllerType::auto_select:
      return "None";
    case ControllerType::pid:
      return "PID";
    case ControllerType::mellinger:
      return "Mellinger";
    case ControllerType::indi:
      return "INDI";
    case ControllerType::brescianini:
      return "Brescianini";
  }
  return "unknown";
}

bool is_modeled(ControllerType t) {
  return t == ControllerType::pid || t == ControllerType::mellinger;
}

Controller::Controller(const ControllerConfig& config)
    : forced_(config.forced), pid_(config.pid), mellinger_(config.mellinger) {
  // The constructors above are the firmware's first init; stabilizerInit's
  // controllerInit(auto-select) then picks the controller.
  init(static_cast<std::uint8_t>(ControllerType::auto_select));
  param_ = static_cast<std::uint8_t>(current_);
}

void Controller::init(std::uint8_t requested) {
  if (requested >= controller_type_count) return;  // out of range: nothing changes
  current_ = static_cast<ControllerType>(requested);
  if (current_ == ControllerType::auto_select) current_ = ControllerType::pid;
  if (forced_ && *forced_ != ControllerType::auto_select) current_ = *forced_;
  switch (current_) {
    case ControllerType::pid:
      pid_.init();
      break;
    case ControllerType::mellinger:
      mellinger_.init();
      break;
    case ControllerType::auto_select:
    case ControllerType::indi:
    case ControllerType::brescianini:
      break;
  }
}

Control Controller::update(const Setpoint& setpoint, const State& state, const SensorData& sensors,
                           StabilizerStep step) {
  if (param_ != static_cast<std::uint8_t>(current_)) {
    init(param_);
    param_ = static_cast<std::uint8_t>(current_);
  }
  switch (current_) {
    case ControllerType::pid:
      return pid_.update(setpoint, state, sensors, step);
    case ControllerType::mellinger:
      return mellinger_.update(setpoint, state, sensors, step);
    case ControllerType::auto_select:
    case ControllerType::indi:
    case ControllerType::brescianini:
      break;
  }
  return Control{};
}

}  // namespace flockd::sim
