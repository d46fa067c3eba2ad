#pragma once
// How a config's drones become simulated Crazyflies behind mock Crazyradios: one place for
// the dry-run flight (sim_flight) and the station's SimulatedSwarm (make_mock_swarm). The
// only part of the daemon, with sim_flight, that knows the simulator.

#include <cstddef>
#include <cstdint>

#include "config/flight_config.hpp"
#include "crtp/uri.hpp"
#include "sim/simulated_crazyflie.hpp"

namespace flockd::daemon {

// The dongle a mock radio is (radios[].mock_dongle): by default a Crazyradio 2.0 with
// firmware 5.4 (inline mode with RSSI), or a Crazyradio PA with 99.55 (legacy mode).
inline constexpr std::uint16_t kMockCrazyradioBcd = 0x0504;
inline constexpr std::uint16_t kMockCrazyradioPaBcd = 0x9955;
inline std::uint16_t mock_dongle_bcd(config::MockDongle d) {
  return d == config::MockDongle::crazyradio_pa ? kMockCrazyradioPaBcd : kMockCrazyradioBcd;
}

// Drone `index` of the config, listening where its URI says, on the ground at its initial
// pose, with the simulation's noise and a seed of its own.
sim::SimulatedCrazyflieConfig simulated_crazyflie_config(const config::FlightConfig& config,
                                                         std::size_t index,
                                                         const crtp::RadioUri& uri);

}  // namespace flockd::daemon
