#include "daemon/air_budget.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <set>
#include <variant>

#include "crtp/uri.hpp"

namespace flockd::daemon {

namespace {

// What a transfer costs (the mock radio's timing model, sim/mock_crazyradio.cpp, from
// crazyradio2-firmware issue #9; the PA's 1 ms control transfer from its protocol doc).
constexpr double kExchange_s = 0.7e-3;          // bulk OUT + IN, one radio attempt
constexpr double kBulkOut_s = 0.35e-3;          // an OUT alone (a legacy broadcast)
constexpr double kPaControl_s = 1.0e-3;         // one vendor request on a Crazyradio PA
constexpr double kEchoesPerDrone_s = 1.0;       // LinkConfig::echo_period_streaming
constexpr double kWatchdogBroadcasts_s = 16.0;  // two encodings, twice each, every 0.25 s
constexpr double kAssumedMocapHz = 100.0;       // a real mocap's frame rate, until it streams
constexpr double kSupervisorLogHz = 2.0;        // the station's supervisor.info block (0.5 s)

std::string fmt(const char* f, double v) {
  char b[32];
  std::snprintf(b, sizeof b, f, v);
  return b;
}

// One unicast exchange on the dongle.
double exchange_s(const AirDemand& d, DongleKind kind) {
  double exchange = kExchange_s;
  if (kind == DongleKind::crazyradio_pa) {
    // Legacy mode: the address changes between drones, the channel between channels.
    exchange += (d.drones > 1 ? kPaControl_s : 0.0) + (d.channels > 1 ? kPaControl_s : 0.0);
  }
  return exchange;
}

// Unicast poses a second to each drone.
double unicasts_per_drone(const AirDemand& d) {
  return d.drones > 0 ? d.pose_unicasts_s / d.drones : 0.0;
}

// Polls a second to fetch what a drone's acks do not bring down: one packet an ack.
double downlink_polls(const AirDemand& d, double rate_hz) {
  return std::max(0.0, d.downlink_hz - rate_hz - kEchoesPerDrone_s - unicasts_per_drone(d));
}

// Air a second of one drone's stream (its setpoints, echoes, unicast poses, the polls for
// its log data) and of the rest.
double per_drone_s(const AirDemand& d, DongleKind kind, double rate_hz) {
  return (rate_hz + kEchoesPerDrone_s + unicasts_per_drone(d) + downlink_polls(d, rate_hz)) *
         exchange_s(d, kind);
}

double broadcasts_s(const AirDemand& d, DongleKind kind) {
  // Legacy: to the broadcast address with acks off, then acks on again for the next drone.
  const double each =
      kind == DongleKind::crazyradio_pa ? kBulkOut_s + 3.0 * kPaControl_s : kExchange_s;
  return (d.pose_packets_s + d.watchdog_s) * each;
}

}  // namespace

std::string_view to_string(DongleKind k) {
  switch (k) {
    case DongleKind::crazyradio2_inline:
      return "Crazyradio 2.0 (inline)";
    case DongleKind::crazyradio_pa:
      return "Crazyradio PA";
  }
  return "?";
}

double AirDemand::share(DongleKind kind) const {
  if (drones == 0) return broadcasts_s(*this, kind);
  const double rate = setpoints_s / drones;
  return drones * per_drone_s(*this, kind, rate) + broadcasts_s(*this, kind);
}

double AirDemand::setpoints_per_drone(DongleKind kind, double rate_hz) const {
  if (drones == 0) return 0.0;
  const double left = 1.0 - broadcasts_s(*this, kind);
  if (left <= 0.0) return 0.0;
  // What fits of the stream in the air the broadcasts leave (log data comes down in the
  // setpoints' acks: it takes no setpoint's place, only the air of its own polls).
  const double fit =
      left / (drones * exchange_s(*this, kind)) - kEchoesPerDrone_s - unicasts_per_drone(*this);
  return std::clamp(fit, 0.0, rate_hz);
}

std::vector<AirDemand> air_demand(const config::FlightConfig& config) {
  std::vector<AirDemand> out;
  std::vector<const config::RadioConfig*> radio;  // per entry of out
  std::vector<std::set<int>> channels;
  for (const auto& r : config.radios) {
    if (r.driver == config::RadioDriver::udp) continue;
    out.push_back(AirDemand{});
    out.back().radio = r.id;
    radio.push_back(&r);
    channels.emplace_back();
  }
  for (const auto& drone : config.drones) {
    const auto uri = crtp::parse_uri(drone.uri);
    if (!uri || uri->udp) continue;
    for (std::size_t k = 0; k < out.size(); ++k) {
      // A URI names its dongle by index or by serial.
      const bool mine = std::holds_alternative<int>(uri->dongle)
                            ? std::get<int>(uri->dongle) == radio[k]->id
                            : std::get<std::string>(uri->dongle) == radio[k]->serial;
      if (!mine) continue;
      ++out[k].drones;
      channels[k].insert(uri->channel);
      break;
    }
  }
  const bool external = config.positioning.source == config::PositioningSource::external &&
                        config.positioning.mocap.has_value();
  for (std::size_t k = 0; k < out.size(); ++k) {
    AirDemand& d = out[k];
    d.channels = static_cast<int>(channels[k].size());
    d.setpoints_s = d.drones * config.stream.rate_hz;
    d.echoes_s = d.drones * kEchoesPerDrone_s;
    // Onboard mode always feeds the watchdog (daemon/onboard_flight.hpp).
    const bool watchdog =
        config.health.estop_watchdog || config.stream.mode == config::StreamMode::onboard;
    d.watchdog_s = watchdog ? kWatchdogBroadcasts_s : 0.0;
    if (config.telemetry.period_s > 0.0) {
      d.downlink_hz = 1.0 / config.telemetry.period_s + kSupervisorLogHz;
    }
    if (config.battery.period_s > 0.0) d.downlink_hz += 1.0 / config.battery.period_s;
    if (external && d.drones > 0) {
      const auto& m = *config.positioning.mocap;
      d.poses_per_packet = m.send == config::PoseSend::positions ? 4 : 2;
      const bool mock = std::all_of(config.radios.begin(), config.radios.end(), [](const auto& r) {
        return r.driver == config::RadioDriver::mock;
      });
      const double frames = mock ? config.simulation.mocap_rate_hz : kAssumedMocapHz;
      d.pose_rate_hz = m.rate_hz > 0.0 ? std::min(m.rate_hz, frames) : frames;
      d.pose_rate_assumed = !mock && m.rate_hz <= 0.0;
      if (m.delivery == config::PoseDelivery::unicast) {
        d.pose_unicasts_s = d.drones * d.pose_rate_hz;  // one exchange each
      } else {
        d.pose_packets_s =
            std::ceil(d.drones / static_cast<double>(d.poses_per_packet)) * d.pose_rate_hz;
      }
    }
  }
  return out;
}

std::optional<std::string> describe_air_shortage(const config::FlightConfig& config,
                                                 const AirDemand& d, DongleKind kind) {
  const double share = d.share(kind);
  if (share <= kAirHeadroom) return std::nullopt;
  std::string s = std::to_string(d.drones) + " drones ask for " + fmt("%.2f", share) +
                  " s of air a second on a " + std::string(to_string(kind));
  const double rate = config.stream.rate_hz;
  if (share > 1.0 && d.setpoints_per_drone(kind, rate) >= rate - 0.5) {
    // The setpoints fit; the polls for the log data they cannot bring down do not.
    s += ": over its budget with the polls for its log data, which falls behind (raise "
         "telemetry.period_s)";
  } else if (share > 1.0) {
    s += ": over its budget, each drone gets about " +
         fmt("%.0f", d.setpoints_per_drone(kind, rate)) + " setpoints/s of " + fmt("%g", rate);
  } else {
    s += ": no room for the retransmissions of a lossy link (" + fmt("%.0f", kAirHeadroom * 100) +
         " % at most)";
  }
  // What would fit: fewer drones on it, a lower stream rate, fewer poses.
  AirDemand fewer = d;
  while (fewer.drones > 1 && fewer.share(kind) > kAirHeadroom) {
    --fewer.drones;
    fewer.setpoints_s = fewer.drones * rate;
    fewer.echoes_s = fewer.drones * kEchoesPerDrone_s;
    if (d.pose_packets_s > 0.0) {
      fewer.pose_packets_s =
          std::ceil(fewer.drones / static_cast<double>(d.poses_per_packet)) * d.pose_rate_hz;
    }
    if (d.pose_unicasts_s > 0.0) fewer.pose_unicasts_s = fewer.drones * d.pose_rate_hz;
  }
  if (fewer.drones < d.drones) {
    s += "; fits with " + std::to_string(fewer.drones) +
         " drones on it (the others on another dongle)";
  }
  for (double r : {50.0, 30.0, 20.0}) {
    AirDemand slower = d;
    slower.setpoints_s = d.drones * std::min(r, rate);
    if (r < rate && slower.share(kind) <= kAirHeadroom) {
      s += ", or with stream.rate_hz " + fmt("%g", r);
      break;
    }
  }
  if (d.pose_packets_s > 0.0 || d.pose_unicasts_s > 0.0) {
    for (double p : {50.0, 30.0}) {
      AirDemand fewer_poses = d;
      fewer_poses.pose_packets_s = d.pose_packets_s * p / d.pose_rate_hz;
      fewer_poses.pose_unicasts_s = d.pose_unicasts_s * p / d.pose_rate_hz;
      if (p < d.pose_rate_hz && fewer_poses.share(kind) <= kAirHeadroom) {
        s += ", or with positioning.mocap.rate_hz " + fmt("%g", p);
        break;
      }
    }
  }
  return s;
}

std::string describe_air_budget(const std::vector<AirDemand>& demands) {
  std::string out;
  for (const auto& d : demands) {
    out += "air: radio " + std::to_string(d.radio) + ", " + std::to_string(d.drones) +
           " drones: " + fmt("%.0f", d.setpoints_s) + " setpoints/s + " + fmt("%.0f", d.echoes_s) +
           " echoes/s";
    if (d.pose_packets_s > 0.0) {
      out += " + " + fmt("%.0f", d.pose_packets_s) + " pose broadcasts/s (at " +
             fmt("%g", d.pose_rate_hz) + " Hz" + (d.pose_rate_assumed ? ", assumed" : "") + ")";
    }
    if (d.pose_unicasts_s > 0.0) {
      out += " + " + fmt("%.0f", d.pose_unicasts_s) + " unicast poses/s (at " +
             fmt("%g", d.pose_rate_hz) + " Hz" + (d.pose_rate_assumed ? ", assumed" : "") + ")";
    }
    if (d.watchdog_s > 0.0) out += " + " + fmt("%.0f", d.watchdog_s) + " watchdog broadcasts/s";
    if (const double polls =
            d.drones * downlink_polls(d, d.drones > 0 ? d.setpoints_s / d.drones : 0.0);
        polls > 0.0) {
      out += " + " + fmt("%.0f", polls) + " polls/s for log data (" + fmt("%g", d.downlink_hz) +
             " packets/s a drone)";
    }
    out += ": " + fmt("%.2f", d.share(DongleKind::crazyradio2_inline)) + " s a second on a " +
           std::string(to_string(DongleKind::crazyradio2_inline)) + ", " +
           fmt("%.2f", d.share(DongleKind::crazyradio_pa)) + " on a " +
           std::string(to_string(DongleKind::crazyradio_pa)) + '\n';
  }
  return out;
}

}  // namespace flockd::daemon
