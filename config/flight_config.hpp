#pragma once
// The whole configuration of a flight and of the station, as plain validated values.
// config/config_loader.hpp turns YAML into this; nothing here does I/O.

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "formation/formation_shape.hpp"
#include "formation/transition.hpp"
#include "formation/vc_trajectory.hpp"

namespace flockd::config {

using formation::Vec3;

enum class SetpointKind { full_state, position };
std::string_view to_string(SetpointKind k);

enum class RadioDriver { crazyradio, mock };
std::string_view to_string(RadioDriver d);

enum class LostPolicy { land, stop };
std::string_view to_string(LostPolicy p);

struct StreamConfig {
  double rate_hz = 100.0;  // setpoints per drone per second
  SetpointKind setpoint = SetpointKind::full_state;
  double lookahead_s = 0.0;  // sample references this far ahead of the tick
};

struct RadioConfig {
  int id = 0;  // the dongle index used in drone URIs
  RadioDriver driver = RadioDriver::crazyradio;
  std::string serial;  // optional: bind this id to a dongle serial
};

struct DroneConfig {
  std::string name;
  std::string uri;  // validated with crtp::parse_uri
  Vec3 initial_position = Vec3::Zero();
  double initial_yaw = 0.0;  // rad (degrees in YAML)
};

struct FormationConfig {
  formation::ShapeSpec shape;
  formation::FormationLimits limits;
};

struct MissionConfig {
  double takeoff_height = 1.0;             // m above each drone's initial position
  double takeoff_speed = 0.5;              // m/s
  double land_speed = 0.4;                 // m/s
  int min_drones = 1;                      // fewer attached drones than this: do not fly / land
  formation::TransitionLimits transition;  // assembly and reshape limits
  double keep_out_radius = 0.6;            // around a lost drone's last position (m)
};

struct HealthConfig {
  double degraded_after_s = 0.1;  // no ack for this long: DEGRADED
  double lost_after_s = 0.5;      // no ack for this long: LOST
  LostPolicy on_link_back = LostPolicy::land;
};

struct ControlConfig {
  std::string socket_path = "/run/flockd/control.sock";
  std::string group;          // empty: the daemon's own group
  std::uint32_t mode = 0660;  // octal in YAML as a string "0660" or an integer
  int max_clients = 16;
};

struct RecordingConfig {
  std::string path;  // empty: no recording
  double flush_interval_s = 0.5;
};

struct SimulationConfig {
  std::uint64_t seed = 1;
  bool realtime = false;            // false: simulated clock, as fast as it runs
  double position_noise_m = 0.002;  // std of the simulated position estimate
};

struct FlightConfig {
  std::string source;  // file the config came from
  StreamConfig stream;
  std::vector<RadioConfig> radios;
  std::vector<DroneConfig> drones;
  FormationConfig formation;
  formation::TrajectorySpec trajectory;
  MissionConfig mission;
  HealthConfig health;
  ControlConfig control;
  RecordingConfig recording;
  SimulationConfig simulation;
};

}  // namespace flockd::config
