#pragma once
// The simulated Crazyflie's radio chip: the nRF51 between the air and the STM32. Models
// bitcraze/crazyflie2-nrf-firmware src/esb.c (esbInterruptHandler: every packet with a good
// CRC is taken; the safelink packet FF 05 xx and its echo; the uplink and downlink bits;
// setupTx: the ack payload ring and the empty ack) and src/main.c (handleSyslinkEvents: a
// downlink packet from the STM32 is dropped when the ring is full). The STM32 end of the
// hand-over is src/hal/src/radiolink.c (radiolinkSyslinkDispatch: one downlink packet
// released per unicast packet received; the radio log group's isConnected and numRxUc).
//
// There is no retransmission filter: the packet id bits Enhanced ShockBurst carries are
// never looked at, so without safelink every attempt the dongle repeats after a lost ack is
// forwarded again (a command runs twice) and moves the ack ring on (the downlink packet in
// the lost ack counts as sent). Only safelink's uplink and downlink bits undo that.
//
// Simplified: no syslink framing or timing, no RSSI measurement (a fixed value), no power
// management, no receive ring (the STM32 is always ready); the ack payload ring is a
// bounded queue.

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <deque>
#include <string_view>

#include "base/clock.hpp"
#include "crtp/packet.hpp"

namespace flockd::sim {

// One radio payload as Enhanced ShockBurst carries it (up to 32 bytes).
using RadioBytes = crtp::SmallBytes<32>;

struct RadioChipConfig {
  std::size_t queue_depth = 7;     // downlink (ack payload) ring: TXQ_LEN 8, one slot kept free
  int rssi_dbm = -40;              // reported in the empty ack with rssi_in_empty_ack
  bool rssi_in_empty_ack = false;  // nRF51 build option RSSI_ACK_PACKET
};

struct RadioChipCounters {
  std::uint64_t esb_retransmissions = 0;     // retries of a packet already heard (processed)
  std::uint64_t duplicates_dropped = 0;      // safelink: uplink bit unchanged, acked, not forwarded
  std::uint64_t downlink_retransmitted = 0;  // safelink: host's down bit unchanged
  std::uint64_t forwarded = 0;               // unicast packets handed to the STM32 (incl. null)
  std::uint64_t queue_full_dropped = 0;      // downlink packets the full ring could not take
};

// What the chip made of one packet heard on the own address.
struct RadioChipReception {
  RadioBytes ack;        // chosen before the STM32 sees the packet
  bool forward = false;  // hand the packet to the STM32 (and release one downlink packet)
};

// Which kind of payload the last ack carried: anything but an empty ack counts as
// delivered when the host moves on.
enum class AckContent { empty_ack, service, queue };
std::string_view to_string(AckContent c);

class RadioChip {
 public:
  explicit RadioChip(RadioChipConfig config) : config_(config) {}

  // The uplink's signal as this chip measures it (the empty ack's RSSI byte).
  void set_rssi(int dbm) { config_.rssi_dbm = dbm; }

  // Power-on state (boot and reboot): safelink off, queue empty, no exchange remembered.
  // The connection window (is_connected) is not reset, as on the STM32 side.
  void reset();

  // One attempt heard on the own address. exchange_id identifies the dongle's packet: a
  // second attempt with the same id is counted as an ESB retransmission and handled like
  // any other packet.
  RadioChipReception receive(std::uint64_t exchange_id, const RadioBytes& packet, Nanos t);

  // The STM32's downlink packet into the ack payload ring (main.c, SYSLINK_RADIO_RAW); a
  // full ring drops it (esbCanTxPacket false): false then.
  bool enqueue(const RadioBytes& packet);

  bool safelink() const { return safelink_; }
  std::size_t queued() const { return queue_.size(); }
  // radio.isConnected: a packet forwarded within the last second.
  bool is_connected(Nanos now) const;
  const RadioChipCounters& counters() const { return counters_; }

 private:
  RadioBytes receive_new(const RadioBytes& b, Nanos t, bool& forward);
  RadioBytes setup_tx(bool retry);

  RadioChipConfig config_;  // only its rssi_dbm changes (set_rssi)
  bool safelink_ = false;
  int curr_up_ = 1;
  int curr_down_ = 1;
  AckContent last_sent_ = AckContent::empty_ack;
  RadioBytes last_sent_bytes_;
  RadioBytes service_;
  bool service_pending_ = false;
  std::deque<RadioBytes> queue_;
  bool have_exchange_ = false;
  std::uint64_t last_exchange_ = 0;
  Nanos last_forwarded_{0};
  bool heard_ = false;
  RadioChipCounters counters_;
};

// The first 32 bytes of s (all of it for a radio packet).
RadioBytes radio_bytes(std::span<const std::uint8_t> s);

}  // namespace flockd::sim
