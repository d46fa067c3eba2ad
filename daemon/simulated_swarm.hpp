#pragma once
// The station's view of its simulated radios and drones (radios with `driver: mock`): how
// they are built, the simulator's truth it measures the paper's metrics on, and the faults
// `sim.fault` injects. The mock swarm (daemon/mock_swarm.hpp) implements it on the
// simulator (sim/); the station sees only this, so it needs none of the simulator's headers.

#include <Eigen/Geometry>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>

#include "base/clock.hpp"
#include "config/flight_config.hpp"
#include "crtp/uri.hpp"
#include "formation/reynolds_metrics.hpp"
#include "sim/mock_mocap.hpp"  // MockMocapWire

namespace flockd::crtp {
class UsbBackend;
}  // namespace flockd::crtp

namespace flockd::daemon {

// Where a simulated drone really is, as the paper's Gazebo runs measured it (no estimate).
struct SimulatedTruth {
  formation::Vec3 position = formation::Vec3::Zero();            // world, m
  formation::Vec3 velocity = formation::Vec3::Zero();            // world, m/s
  Eigen::Quaterniond attitude = Eigen::Quaterniond::Identity();  // body -> world
};

// Radios are named by their config id, drones by their index in the config.
class SimulatedSwarm {
 public:
  virtual ~SimulatedSwarm() = default;

  // A mock Crazyradio for radio `id` on the swarm's air; returns the backend that lists and
  // opens it (one backend for all of them, as libusb is one for the real ones). Its
  // transfers sleep on `dongle_clock` (the dongle's LaneClock in simulated runs, so that
  // dongles pass their time side by side); it must outlive the swarm.
  virtual crtp::UsbBackend& add_radio(int id, const std::string& serial, Clock& dongle_clock) = 0;
  virtual bool has_radio(int id) const = 0;
  // Drone `index` of the config as a simulated Crazyflie listening where `uri` says, booted
  // at the clock's time. Throws std::invalid_argument on a bad config (a start-up error).
  virtual void add_drone(std::size_t index, const crtp::RadioUri& uri) = 0;
  // After the last add_drone: returns once every drone is ready to be connected to, as a
  // lab's drones are powered on and calibrated before the station connects (the real
  // firmware finds its gyro bias in about 1.2 s), or at `timeout`. Drones whose firmware
  // could not start are logged and left as they are: they never answer.
  virtual void wait_booted(Nanos timeout) = 0;
  // Drone `index` (must have been added) as of the clock's time: the simulated drone is
  // advanced to it first.
  virtual SimulatedTruth truth(std::size_t index) const = 0;

  // Dongle faults; radio `id` must have been added.
  virtual void unplug_radio(int id) = 0;
  virtual void replug_radio(int id) = 0;
  virtual void set_radio_stalled(int id, bool stalled) = 0;
  // Drone faults; drone `index` must have been added.
  virtual void set_dead(std::size_t index, bool dead) = 0;
  virtual void set_packet_loss(std::size_t index, double uplink, double downlink) = 0;
  virtual void set_extra_latency(std::size_t index, Nanos latency) = 0;
  virtual void reboot(std::size_t index) = 0;
  // Takes `volts` off the battery's pm.vbat from now on (0: none); false where the
  // firmware's power management is its own (SITL).
  virtual bool set_battery_sag(std::size_t index, double volts) = 0;
  // The signal between the drone and its dongle, both ways (dBm; -40 at the start).
  virtual void set_signal(std::size_t index, int dbm) = 0;

  // The mock mocap (positioning.source: external; sim/mock_mocap.hpp): every simulated
  // drone's truth, as simulation.mocap_* say, over the plain pose input to 127.0.0.1:port.
  // Started by the first set_mocap_target; before that there is none.
  virtual void set_mocap_target(std::uint16_t port) = 0;
  // Or started as a NatNet or QTM RT server on loopback (positioning.mocap.protocol: natnet,
  // qualisys): the port it serves on (nullopt: it could not open, or speaks another wire).
  virtual std::optional<std::uint16_t> start_mock_server(sim::MockMocapWire wire) = 0;
  // When it next exposes or sends a frame (nullopt: no mock mocap).
  virtual std::optional<Nanos> next_mocap_event() const = 0;
  // Exposes and sends what is due by the clock's time.
  virtual void step_mocap() = 0;
  // Mocap faults (no-ops without one): drone `index` occluded, or the system down, until.
  virtual void set_occluded(std::size_t index, Nanos until) = 0;
  virtual void set_mocap_down(Nanos until) = 0;
  virtual bool has_mocap() const = 0;
};

// The swarm on the simulator, its air on `clock` (which must outlive it).
std::unique_ptr<SimulatedSwarm> make_mock_swarm(const config::FlightConfig& config, Clock& clock);

}  // namespace flockd::daemon
