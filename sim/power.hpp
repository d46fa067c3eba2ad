#pragma once
// The simulated Crazyflie's power management: the battery voltage it logs as pm.vbat and
// the state as pm.state. Models src/hal/src/pm_stm32f4.c (pmSetBatteryVoltage, pmUpdateState,
// the pm log group) as far as the station reads it.
//
// pm.state as pmTask computes it every 100 ms: low power once pm.vbat has stayed at or
// below pm.lowVoltage (3.2 V) for more than DEFAULT_BAT_LOW_DURATION_TO_TRIGGER_SEC (5 s,
// platform_defaults_cf2.h), battery otherwise (the low timestamp follows the clock while
// the voltage is above). The critical level's shutdown is left out as the stock firmware
// leaves it out (pmSystemShutdown does nothing without CONFIG_PM_AUTO_SHUTDOWN, default n).
//
// Simplified: no cell model, no charger, no filtering. The voltage is full at rest, minus a
// fixed sag while the motors run (not one that grows with thrust), minus a drain per
// second of motor time, minus an injected sag (a fault); pm.state is only battery or low
// power (no charging or charged). Thrust does not fall with the voltage: a simulated
// drone at 3.0 V still flies as at 4.1 V (docs/mock-radio.md).

#include <cstdint>
#include <string_view>

#include "base/clock.hpp"

namespace flockd::sim {

// pm.state values the simulation reports (pm.h PMStates numbering).
enum class PowerState : std::int8_t { battery = 0, low_power = 3 };
std::string_view to_string(PowerState s);

struct PowerConfig {
  double vbat_full = 4.15;                       // V at rest, fully charged
  double vbat_load_sag = 0.25;                   // V lost while the motors run
  double vbat_drain_per_s = 0.002;               // V per second of motor time
  double low_voltage = 3.2;                      // V: pm.lowVoltage
  Nanos low_duration = std::chrono::seconds(5);  // at or below it this long: low power
};

// Survives reboots: the battery is not replaced by one.
class Battery {
 public:
  explicit Battery(PowerConfig config) : config_(config) {}

  // One firmware tick of `seconds` with the motors running.
  void add_motor_time(double seconds) { motor_seconds_ += seconds; }
  void set_injected_sag(double volts) { injected_sag_ = volts; }

  double vbat(bool motors_on) const;
  // pmTask's loop at t (it runs every 100 ms; calls in between do nothing).
  void update(Nanos t, bool motors_on);
  // pmInit at a boot: the low timestamp starts at t.
  void boot(Nanos t);
  PowerState state() const { return state_; }

 private:
  PowerConfig config_;
  double motor_seconds_ = 0.0;
  double injected_sag_ = 0.0;
  PowerState state_ = PowerState::battery;
  Nanos low_stamp_{0};  // batteryLowTimeStamp
  Nanos next_update_{0};
};

}  // namespace flockd::sim
