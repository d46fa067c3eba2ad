#include "sim/radio_chip.hpp"

#include <algorithm>
#include <array>

#include "crtp/platform_codec.hpp"

namespace flockd::sim {

using namespace std::chrono_literals;

std::string_view to_string(AckContent c) {
  switch (c) {
    case AckContent::empty_ack:
      return "empty_ack";
    case AckContent::service:
      return "service";
    case AckContent::queue:
      return "queue";
  }
  return "?";
}

RadioBytes radio_bytes(std::span<const std::uint8_t> s) {
  return *RadioBytes::from(s.first(std::min<std::size_t>(s.size(), RadioBytes::capacity())));
}

namespace {

constexpr Nanos kRadioActivity = 1000ms;  // radio.isConnected window

RadioBytes with_header(const RadioBytes& b, std::uint8_t header) {
  std::array<std::uint8_t, RadioBytes::capacity()> a{};
  std::copy(b.span().begin(), b.span().end(), a.begin());
  a[0] = header;
  return radio_bytes(std::span<const std::uint8_t>(a.data(), b.size()));
}

}  // namespace

void RadioChip::reset() {
  safelink_ = false;
  curr_up_ = curr_down_ = 1;
  last_sent_ = AckContent::empty_ack;
  last_sent_bytes_ = RadioBytes();
  service_pending_ = false;
  queue_.clear();
  have_exchange_ = false;
}

RadioChipReception RadioChip::receive(std::uint64_t exchange_id, const RadioBytes& packet,
                                      Nanos t) {
  if (have_exchange_ && exchange_id == last_exchange_) ++counters_.esb_retransmissions;
  have_exchange_ = true;
  last_exchange_ = exchange_id;
  RadioChipReception r;
  r.ack = receive_new(packet, t, r.forward);
  return r;
}

bool RadioChip::enqueue(const RadioBytes& packet) {
  if (queue_.size() >= config_.queue_depth) {
    ++counters_.queue_full_dropped;
    return false;
  }
  queue_.push_back(packet);
  return true;
}

// A new packet: the ack is chosen before the STM32 sees the packet, so a reply can only
// ride on a later ack.
RadioBytes RadioChip::receive_new(const RadioBytes& b, Nanos t, bool& forward) {
  forward = false;
  if (b.size() == 3 && (b[0] & 0xF3) == 0xF3 && b[1] == crtp::kSafelinkCommand) {
    safelink_ = b[2] != 0;
    service_ = b;
    service_pending_ = true;
    const RadioBytes a = setup_tx(false);
    curr_up_ = curr_down_ = 1;
    return a;
  }
  if (b.empty()) return setup_tx(true);  // no header to look at
  forward = !safelink_ || ((b[0] & 0x08) != (curr_up_ << 3));
  if (forward) {
    curr_up_ ^= 1;
  } else {
    ++counters_.duplicates_dropped;
  }
  RadioBytes a;
  if (!safelink_ || ((b[0] & 0x04) != (curr_down_ << 2))) {
    curr_down_ ^= 1;
    a = setup_tx(false);
  } else {
    ++counters_.downlink_retransmitted;
    a = setup_tx(true);
  }
  if (forward) {
    ++counters_.forwarded;
    last_forwarded_ = t;
    heard_ = true;
  }
  return a;
}

// What goes into the next ack. As the nRF51 firmware, anything but an empty ack counts as
// delivered when the host moves on (also the safelink echo, which then takes a queued
// packet with it).
RadioBytes RadioChip::setup_tx(bool retry) {
  if (retry) return last_sent_bytes_;
  if (last_sent_ != AckContent::empty_ack && !queue_.empty()) queue_.pop_front();
  if (last_sent_ == AckContent::service) service_pending_ = false;
  if (service_pending_) {
    last_sent_ = AckContent::service;
    last_sent_bytes_ = service_;
  } else if (!queue_.empty()) {
    if (safelink_) {
      queue_.front() =
          with_header(queue_.front(),
                      static_cast<std::uint8_t>((queue_.front()[0] & 0xF3) | (curr_down_ << 2)));
    }
    last_sent_ = AckContent::queue;
    last_sent_bytes_ = queue_.front();
  } else {
    std::array<std::uint8_t, 3> empty{static_cast<std::uint8_t>(0xF3 | (curr_down_ << 2)), 0x01,
                                      static_cast<std::uint8_t>(-config_.rssi_dbm)};
    last_sent_ = AckContent::empty_ack;
    last_sent_bytes_ = radio_bytes(
        std::span<const std::uint8_t>(empty.data(), config_.rssi_in_empty_ack ? empty.size() : 1));
  }
  return last_sent_bytes_;
}

bool RadioChip::is_connected(Nanos now) const {
  return heard_ && now - last_forwarded_ < kRadioActivity;
}

}  // namespace flockd::sim
