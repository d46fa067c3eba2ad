#pragma once
// The battery watch of one drone in flight (config battery, docs/configuration.md): its
// pm.vbat samples, as its log block brings them, against its warning and critical levels.
// A level counts once every sample for hold_s has been below it: the voltage of a
// Crazyflie sags for a moment in a climb and recovers, which is not a flat battery. Once
// critical it stays critical (the drone is landed; a battery does not recharge in the
// air); warning clears when the voltage has been back above the warning level plus a
// small hysteresis for hold_s. A reading below kImplausible_v is no battery measurement
// (no nRF sample yet, a firmware without one): the level is `unmeasured`, never critical.
//
// A pure value class: the caller feeds samples with their times and reads the level.

#include <cstdint>
#include <optional>
#include <string_view>

#include "base/clock.hpp"
#include "config/flight_config.hpp"

namespace flockd::daemon {

enum class BatteryLevel : std::uint8_t { unknown, unmeasured, ok, warning, critical };
std::string_view to_string(BatteryLevel l);

class BatteryMonitor {
 public:
  // Below this, a 1S LiPo reading is not a battery the drone flies on.
  static constexpr double kImplausible_v = 2.0;
  // Back above warning by this much before a warning clears (ADC noise is ~10 mV).
  static constexpr double kHysteresis_v = 0.05;

  BatteryMonitor(config::BatteryLevels levels, double hold_s) : levels_(levels), hold_s_(hold_s) {}

  // A sample at t (s); the new level if it changed.
  std::optional<BatteryLevel> sample(double t, double volts);

  BatteryLevel level() const { return level_; }
  std::optional<double> volts() const { return volts_; }
  const config::BatteryLevels& levels() const { return levels_; }

 private:
  config::BatteryLevels levels_;
  double hold_s_ = 1.0;
  BatteryLevel level_ = BatteryLevel::unknown;
  std::optional<double> volts_;
  // Since when every sample has been below the level (nullopt: the last one was not).
  std::optional<double> below_warning_since_, below_critical_since_, above_clear_since_;
};

}  // namespace flockd::daemon
