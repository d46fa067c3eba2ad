#include "daemon/mock_swarm.hpp"

namespace flockd::daemon {

crtp::SimulatedCrazyflieConfig simulated_crazyflie_config(const config::FlightConfig& config,
                                                          std::size_t index,
                                                          const crtp::RadioUri& uri) {
  const auto& d = config.drones[index];
  crtp::SimulatedCrazyflieConfig c;
  c.name = d.name;
  c.address = uri.address;
  c.channel = uri.channel;
  c.rate = uri.rate;
  c.seed = config.simulation.seed * 1000 + index;
  c.initial_position = d.initial_position;
  c.initial_yaw = d.initial_yaw;
  c.dynamics.position_noise_std = config.simulation.position_noise_m;
  return c;
}

}  // namespace flockd::daemon
