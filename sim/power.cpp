#include "sim/power.hpp"

namespace flockd::sim {

std::string_view to_string(PowerState s) {
  switch (s) {
    case PowerState::battery:
      return "battery";
    case PowerState::low_power:
      return "low_power";
  }
  return "?";
}

double Battery::vbat(bool motors_on) const {
  double v = config_.vbat_full - config_.vbat_drain_per_s * motor_seconds_ - injected_sag_;
  if (motors_on) v -= config_.vbat_load_sag;
  return v;
}

PowerState Battery::state(bool motors_on) const {
  return vbat(motors_on) < config_.low_voltage ? PowerState::low_power : PowerState::battery;
}

}  // namespace flockd::sim
