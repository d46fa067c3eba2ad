#pragma once
// The air between mock Crazyradios and simulated Crazyflies. A packet on (channel, rate,
// address) reaches every Crazyflie listening there on its own address (unicast: the first
// one that answers gives the ack) and every one whose broadcast address it is (never
// acked). With ack requested, a lost packet or a lost ack is sent again up to ARC times;
// the number of retransmissions comes back for the status byte. Loss comes from each
// Crazyflie's own seeded generator and, for the Crazyradio 2.0 loss simulation, the
// dongle's.
//
// Thread-safe: several dongles (worker threads) may share one medium; exchanges are
// serialised. Before each exchange every Crazyflie is advanced to the clock's time, so
// physics follow simulated time.

#include <cstdint>
#include <memory>
#include <mutex>
#include <span>
#include <vector>

#include "base/clock.hpp"
#include "crtp/uri.hpp"
#include "sim/random.hpp"
#include "sim/simulated_crazyflie.hpp"

namespace flockd::sim {

struct AirPacket {
  int channel = crtp::kDefaultChannel;
  crtp::DataRate rate = crtp::DataRate::rate_2m;
  std::uint64_t address = crtp::kDefaultAddress;
  bool ack = true;  // wait for an ack; retransmit up to arc times
  int arc = 3;      // retransmissions allowed (ack) or extra copies (see copies)
  int copies = 1;   // no-ack: times the packet goes on air (old Crazyradio 2.0: ARC+1)
  std::span<const std::uint8_t> payload;
  // The dongle's own loss simulation (Crazyradio 2.0 SET_PACKET_LOSS_SIMULATION), per attempt.
  double drop_packet = 0.0;
  double drop_ack = 0.0;
};

struct AirResult {
  bool acked = false;
  int retries = 0;  // retransmissions before the ack; arc when not acked; 0 without ack
  RadioBytes ack_payload;
  int rssi_dbm = 0;        // of the ack (0 when not acked)
  Nanos extra_latency{0};  // the addressed Crazyflies' injected latency (largest)
  int receivers = 0;       // Crazyflies that heard the packet at least once
};

class RadioMedium {
 public:
  explicit RadioMedium(Clock& clock) : clock_(clock) {}
  RadioMedium(const RadioMedium&) = delete;
  RadioMedium& operator=(const RadioMedium&) = delete;

  Clock& clock() const { return clock_; }

  // Boots the Crazyflie at the clock's time; the reference stays valid as long as the
  // medium. Throws std::invalid_argument on a bad config.
  SimulatedCrazyflie& add(SimulatedCrazyflieConfig config);
  std::size_t size() const;
  SimulatedCrazyflie& at(std::size_t index);
  // The first Crazyflie with this own address, or nullptr.
  SimulatedCrazyflie* find(std::uint64_t address);

  // Physics and firmware of every Crazyflie up to t (e.g. to let a swarm fly on while no
  // dongle talks to it).
  void advance_to(Nanos t);
  void advance_to_now() { advance_to(clock_.now()); }

  // One radio packet from a dongle at the clock's time. dongle_rng draws the dongle's own
  // loss (may be null when drop_packet and drop_ack are 0).
  AirResult transmit(const AirPacket& packet, SimRng* dongle_rng);

 private:
  Clock& clock_;
  mutable std::mutex mutex_;
  std::vector<std::unique_ptr<SimulatedCrazyflie>> crazyflies_;
  std::uint64_t next_exchange_ = 1;
  std::vector<SimulatedCrazyflie*> unicast_;  // scratch, reused
  std::vector<SimulatedCrazyflie*> broadcast_;
};

}  // namespace flockd::sim
