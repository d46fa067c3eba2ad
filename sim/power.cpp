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

void Battery::boot(Nanos t) {
  low_stamp_ = t;
  next_update_ = t;
  state_ = PowerState::battery;
}

void Battery::update(Nanos t, bool motors_on) {
  if (t < next_update_) return;
  next_update_ = t + std::chrono::milliseconds(100);  // vTaskDelay(100)
  if (vbat(motors_on) > config_.low_voltage) low_stamp_ = t;
  state_ = t - low_stamp_ > config_.low_duration ? PowerState::low_power : PowerState::battery;
}

}  // namespace flockd::sim
