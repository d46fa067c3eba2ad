#pragma once
// The air a config asks of each dongle, a second at a time: the setpoint exchanges of its
// drones, the polls that fetch the log data their acks cannot carry (a drone sending more
// log packets a second than it gets setpoints), the pose broadcasts (positioning:
// external), the e-stop watchdog's broadcasts and the latency echoes, each priced at what a
// transfer costs on the dongle (the mock radio's timing model, docs/mock-radio.md: 0.7 ms for a
// Crazyradio 2.0 exchange in inline mode; a Crazyradio PA in legacy mode pays a 1 ms control
// transfer to change the address between drones, another to change the channel). A dongle asked for
// more than a second of air a second cannot carry it: its drones get fewer setpoints than the
// stream sends. Losses make it worse (each retransmission is 0.5 ms more), so a share above
// kAirHeadroom is flagged too.

#include <optional>
#include <string>
#include <vector>

#include "config/flight_config.hpp"

namespace flockd::daemon {

enum class DongleKind { crazyradio2_inline, crazyradio_pa };
std::string_view to_string(DongleKind k);
// What an open dongle costs on the air: inline mode's, or legacy mode's (a PA, and a 2.0
// whose firmware has no inline mode, pay a control transfer for each setting change).
inline DongleKind dongle_kind(bool inline_mode) {
  return inline_mode ? DongleKind::crazyradio2_inline : DongleKind::crazyradio_pa;
}

// Above this share of the air a dongle has nothing left for the retransmissions of a lossy
// link (at 10 % loss an exchange takes 1.23 attempts, about 14 % more air).
inline constexpr double kAirHeadroom = 0.85;

struct AirDemand {
  int radio = 0;                   // its id in the config
  int drones = 0;                  // on it
  int channels = 0;                // distinct channels among them
  double setpoints_s = 0.0;        // exchanges a second: drones x stream.rate_hz
  double echoes_s = 0.0;           // latency echoes while streaming: one a second a drone
  double pose_packets_s = 0.0;     // packed pose broadcasts a second (external positioning)
  double pose_unicasts_s = 0.0;    // or unicast poses a second (delivery: unicast), exchanges
  double pose_rate_hz = 0.0;       // the rate they were counted at
  int poses_per_packet = 4;        // positions 4, poses 2
  bool pose_rate_assumed = false;  // the mocap's frame rate is not known from the config
  double watchdog_s = 0.0;         // e-stop watchdog broadcasts a second
  // Log packets a second each drone sends (telemetry, battery, supervisor blocks). Each
  // comes down in one ack: a setpoint's while they stream, a poll's for the rest.
  double downlink_hz = 0.0;
  // Seconds of air a second on each kind of dongle.
  double share(DongleKind kind) const;
  // Setpoints a second each drone gets when the air is short (stream.rate_hz otherwise).
  double setpoints_per_drone(DongleKind kind, double rate_hz) const;
};

// One entry per configured radio (udp:// links have no air and are not counted).
std::vector<AirDemand> air_demand(const config::FlightConfig& config);

// "12 drones ask for 1.06 s of air a second on a Crazyradio 2.0 (inline): over its budget,
// each drone gets about 93 setpoints/s of 100; fits with 9 drones on it (the others on
// another dongle), or with stream.rate_hz 50", or nullopt when the dongle has room (a
// share of at most kAirHeadroom).
std::optional<std::string> describe_air_shortage(const config::FlightConfig& config,
                                                 const AirDemand& d, DongleKind kind);

// One line per radio, for --check-config: its demand on both kinds of dongle.
std::string describe_air_budget(const std::vector<AirDemand>& demands);

}  // namespace flockd::daemon
