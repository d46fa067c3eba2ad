#include "sim/radio_medium.hpp"

#include <algorithm>
#include <cassert>
#include <optional>

namespace flockd::sim {

SimulatedCrazyflie& RadioMedium::add(SimulatedCrazyflieConfig config) {
  auto cf = std::make_unique<SimulatedCrazyflie>(std::move(config), clock_.now());
  std::lock_guard lock(mutex_);
  crazyflies_.push_back(std::move(cf));
  return *crazyflies_.back();
}

std::size_t RadioMedium::size() const {
  std::lock_guard lock(mutex_);
  return crazyflies_.size();
}

SimulatedCrazyflie& RadioMedium::at(std::size_t index) {
  std::lock_guard lock(mutex_);
  assert(index < crazyflies_.size());
  return *crazyflies_[index];
}

SimulatedCrazyflie* RadioMedium::find(std::uint64_t address) {
  std::lock_guard lock(mutex_);
  for (auto& cf : crazyflies_) {
    if (cf->config().address == address) return cf.get();
  }
  return nullptr;
}

void RadioMedium::advance_to(Nanos t) {
  std::lock_guard lock(mutex_);
  for (auto& cf : crazyflies_) cf->advance_to(t);
}

AirResult RadioMedium::transmit(const AirPacket& packet, SimRng* dongle_rng) {
  std::lock_guard lock(mutex_);
  const Nanos now = clock_.now();
  unicast_.clear();
  broadcast_.clear();
  for (auto& cf : crazyflies_) {
    cf->advance_to(now);
    const auto& c = cf->config();
    if (!cf->listens(packet.channel, packet.rate)) continue;
    if (c.address == packet.address) unicast_.push_back(cf.get());
    if (c.broadcast_address == packet.address) broadcast_.push_back(cf.get());
  }
  // Each packet the dongle puts on air gets a new ESB packet id; its retransmissions keep it.
  const std::uint64_t exchange = next_exchange_++;
  auto dongle_drops = [dongle_rng](double p) { return dongle_rng && dongle_rng->chance(p); };

  AirResult r;
  for (auto* cf : unicast_) r.extra_latency = std::max(r.extra_latency, cf->extra_latency());
  std::vector<bool> heard(unicast_.size() + broadcast_.size(), false);

  const int attempts = packet.ack ? 1 + std::max(0, packet.arc) : std::max(1, packet.copies);
  for (int attempt = 0; attempt < attempts; ++attempt) {
    if (dongle_drops(packet.drop_packet)) continue;
    std::optional<RadioBytes> ack;
    int rssi = 0;
    for (std::size_t i = 0; i < unicast_.size(); ++i) {
      const UnicastReception rec = unicast_[i]->receive_unicast(exchange, packet.payload, now);
      if (rec.heard) heard[i] = true;
      if (rec.ack && !ack) {
        ack = rec.ack;
        rssi = unicast_[i]->rssi_dbm();
      }
    }
    for (std::size_t i = 0; i < broadcast_.size(); ++i) {
      if (broadcast_[i]->receive_broadcast(packet.payload, now)) heard[unicast_.size() + i] = true;
    }
    if (packet.ack && ack && !dongle_drops(packet.drop_ack)) {
      r.acked = true;
      r.retries = attempt;
      r.ack_payload = *ack;
      r.rssi_dbm = rssi;
      break;
    }
  }
  if (packet.ack && !r.acked) r.retries = std::max(0, packet.arc);
  r.receivers = static_cast<int>(std::count(heard.begin(), heard.end(), true));
  return r;
}

}  // namespace flockd::sim
