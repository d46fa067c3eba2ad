#pragma once
// The controller the firmware flies, chosen by the stabilizer.controller parameter.
//
// Models crazyflie-firmware 6a4d2d00 (CrazySim sitl-release, April 2024):
//   src/modules/src/controller/controller.c       controllerInit, controller,
//                                                 controllerGetName, DEFAULT_CONTROLLER
//   src/modules/interface/controller/controller.h ControllerType
//   src/modules/src/stabilizer.c                  stabilizerInit,
//                                    updateStateEstimatorAndControllerTypes, the param
//
// The parameter is a uint8. A write takes effect at the next stabilizer step: if it
// differs from the controller in use, controllerInit(value) runs and the parameter is then
// set back to the controller in use. So 0 (auto-select) selects PID and reads back 1;
// 1 PID, 2 Mellinger, 3 INDI, 4 Brescianini; 5 and above (ControllerType_COUNT; no
// out-of-tree controller is built) change nothing and read back the controller in use.
// Selecting a controller runs its init even when it is the one in use (writing 0 while PID
// flies re-initializes PID's position loop). Every controller keeps its own state across
// switches, as the firmware's statics do. A Kconfig-forced controller (CONTROLLER_PID, ...)
// replaces every valid selection.
//
// Not modeled: INDI and Brescianini. Selecting one is accepted as the firmware accepts it
// (type() and param() say so), but update() then returns a zero control, motors off, and
// modeled() is false: the simulator must not pretend to fly a controller it lacks.

#include <cstdint>
#include <optional>
#include <string_view>

#include "sim/controller/controller_mellinger.hpp"
#include "sim/controller/controller_pid.hpp"

namespace flockd::sim {

enum class ControllerType : std::uint8_t {
  auto_select = 0,
  pid = 1,
  mellinger = 2,
  indi = 3,
  brescianini = 4,
};
inline constexpr int controller_type_count = 5;  // ControllerType_COUNT
std::string_view to_string(ControllerType t);
// controllerGetName's names: "None" (auto-select), "PID", "Mellinger", "INDI", "Brescianini".
std::string_view firmware_name(ControllerType t);
// Whether flockd computes this controller (PID and Mellinger).
bool is_modeled(ControllerType t);

struct ControllerConfig {
  PidControllerParams pid;
  MellingerParams mellinger;
  // The Kconfig choice that forces a controller; none (auto-select) by default.
  std::optional<ControllerType> forced;
};

class Controller {
 public:
  // stabilizerInit: controllerInit(auto-select), so PID unless forced.
  explicit Controller(const ControllerConfig& config = {});

  // A write of stabilizer.controller (a uint8), applied at the next update().
  void set_param(std::uint8_t value) { param_ = value; }
  // What reading stabilizer.controller returns now.
  std::uint8_t param() const { return param_; }
  // controllerGetType: the controller in use (never auto_select).
  ControllerType type() const { return current_; }
  bool modeled() const { return is_modeled(current_); }

  // One stabilizer step: apply a pending parameter write, then run the controller in use.
  Control update(const Setpoint& setpoint, const State& state, const SensorData& sensors,
                 StabilizerStep step);

  const ControllerPid& pid() const { return pid_; }
  const ControllerMellinger& mellinger() const { return mellinger_; }

 private:
  void init(std::uint8_t requested);

  std::optional<ControllerType> forced_;
  ControllerPid pid_;
  ControllerMellinger mellinger_;
  ControllerType current_ = ControllerType::auto_select;
  std::uint8_t param_ = 0;
};

}  // namespace flockd::sim
