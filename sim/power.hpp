#pragma once
// The simulated Crazyflie's power management: the battery voltage it logs as pm.vbat and
// the state as pm.state. Models src/hal/src/pm_stm32f4.c (pmSetBatteryVoltage, pmUpdateState,
// the pm log group) as far as the station reads it.
//
// Simplified: no cell model, no charger, no filtering. The voltage is full at rest, minus a
// fixed sag while the motors run, minus a drain per second of motor time, minus an
// injected sag (a fault); pm.state is only battery or low power (no charging, charged or
// shutdown), low below one threshold.

#include <cstdint>
#include <string_view>

namespace flockd::sim {

// pm.state values the simulation reports (pm.h PMStates numbering).
enum class PowerState : std::int8_t { battery = 0, low_power = 3 };
std::string_view to_string(PowerState s);

struct PowerConfig {
  double vbat_full = 4.15;          // V at rest, fully charged
  double vbat_load_sag = 0.25;      // V lost while the motors run
  double vbat_drain_per_s = 0.002;  // V per second of motor time
  double low_voltage = 3.2;         // V: below, pm.state says low power
};

// Survives reboots: the battery is not replaced by one.
class Battery {
 public:
  explicit Battery(PowerConfig config) : config_(config) {}

  // One firmware tick of `seconds` with the motors running.
  void add_motor_time(double seconds) { motor_seconds_ += seconds; }
  void set_injected_sag(double volts) { injected_sag_ = volts; }

  double vbat(bool motors_on) const;
  PowerState state(bool motors_on) const;

 private:
  PowerConfig config_;
  double motor_seconds_ = 0.0;
  double injected_sag_ = 0.0;
};

}  // namespace flockd::sim
