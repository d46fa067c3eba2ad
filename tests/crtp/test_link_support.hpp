#pragma once
// Helpers for the link, scheduler, capture and end-to-end tests: a simulated swarm behind
// mock dongles, driven by the real driver and RadioScheduler on a SimulatedClock, every
// exchange captured; and an independent replay of the safelink rules over a capture.

#include <doctest/doctest.h>

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include "base/clock.hpp"
#include "crtp/capture.hpp"
#include "crtp/link.hpp"
#include "crtp/platform_codec.hpp"
#include "crtp/radio_scheduler.hpp"
#include "crtp/setpoint_codec.hpp"
#include "sim/mock_crazyradio.hpp"
#include "sim/radio_medium.hpp"
#include "sim/simulated_crazyflie.hpp"

namespace flockd::crtp::test {

using namespace std::chrono_literals;
using namespace flockd::sim;  // the simulated swarm these tests fly

inline constexpr std::uint16_t kCr2 = 0x0504;  // Crazyradio 2.0, firmware 5.4: inline mode
inline constexpr std::uint16_t kPa = 0x9955;   // Crazyradio PA, firmware 99.55: legacy mode

inline std::vector<std::uint8_t> hex_bytes(std::string_view hex) {
  auto b = from_hex(hex);
  REQUIRE(b.has_value());
  return *b;
}

// A position setpoint whose x carries a number, so each one on air can be traced back.
inline CrtpPacket numbered_setpoint(double number, float y = 0.0f) {
  PositionSetpoint sp;
  sp.position = {static_cast<float>(number), y, 1.0f};
  return encode_position_setpoint(sp).value();
}

// The number of a setpoint made by numbered_setpoint, from its radio bytes.
inline std::optional<double> setpoint_number(std::span<const std::uint8_t> wire) {
  auto p = decode_packet(wire);
  if (!p || p->port() != Port::setpoint_generic || p->channel() != kSetpointChannel) {
    return std::nullopt;
  }
  auto sp = decode_generic_setpoint(*p);
  if (!sp) return std::nullopt;
  const auto* pos = std::get_if<PositionSetpoint>(&*sp);
  if (!pos) return std::nullopt;
  return pos->position.x;
}

class SimSwarm {
 public:
  // parallel: each dongle on its own LaneClock of `clock`, side by side as the station's
  // simulated runs have them; otherwise all on `clock`, taking turns.
  explicit SimSwarm(bool parallel = false) : parallel_(parallel) {}

  SimulatedClock clock;
  RadioMedium medium{clock};
  MockUsbBackend backend;
  std::ostringstream capture_text;
  CaptureWriter capture{capture_text, Nanos(0)};
  std::vector<std::unique_ptr<LaneClock>> lanes;  // before what sleeps on them
  std::vector<std::shared_ptr<MockCrazyradio>> dongles;
  std::vector<std::unique_ptr<RadioScheduler>> radios;

  RadioScheduler& add_dongle(std::uint16_t bcd, std::string serial,
                             RadioSchedulerConfig config = {}) {
    Clock* dongle_clock = &clock;
    if (parallel_) {
      lanes.push_back(std::make_unique<LaneClock>(clock));
      dongle_clock = lanes.back().get();
    }
    auto dongle = std::make_shared<MockCrazyradio>(bcd, serial, &medium, *dongle_clock);
    backend.add(dongle);
    dongles.push_back(dongle);
    config.serial = serial;
    config.radio_index = static_cast<int>(radios.size());
    radios.push_back(std::make_unique<RadioScheduler>(backend, *dongle_clock, config, &capture));
    return *radios.back();
  }

  SimulatedCrazyflie& add_drone(std::string name, std::uint64_t address, int channel = 80) {
    SimulatedCrazyflieConfig c;
    c.name = std::move(name);
    c.address = address;
    c.channel = channel;
    c.seed = address;
    return medium.add(c);
  }

  static LinkConfig link_config(std::string name, std::uint64_t address, int channel = 80) {
    LinkConfig c;
    c.name = std::move(name);
    c.target.address = address;
    c.target.channel = channel;
    return c;
  }

  std::shared_ptr<CrazyflieLink> add_link(RadioScheduler& radio, LinkConfig config) {
    auto link = radio.add_link(std::move(config));
    REQUIRE_MESSAGE(link.has_value(), link.error());
    return *link;
  }
  std::shared_ptr<CrazyflieLink> add_link(RadioScheduler& radio, std::string name,
                                          std::uint64_t address, int channel = 80) {
    return add_link(radio, link_config(std::move(name), address, channel));
  }

  void run_until(Nanos t) {
    std::vector<RadioScheduler*> all;
    for (auto& r : radios) all.push_back(r.get());
    crtp::run_until(all, t);
  }
  void run_for(Nanos d) { run_until(clock.now() + d); }

  // Until every dongle is open and every link past its safelink handshake (the open-time
  // settings alone take 9 x 2.5 ms on a Crazyradio 2.0).
  void connect() {
    for (int i = 0; i < 200; ++i) {
      bool done = true;
      for (auto& r : radios) {
        if (r->state() != DongleState::running) done = false;
        for (auto& l : r->links()) {
          if (l->safelink() == SafelinkState::pending) done = false;
        }
      }
      if (done) return;
      run_for(1ms);
    }
    FAIL("the swarm did not connect within 200 ms");
  }

  std::vector<CaptureRecord> records() const {
    std::vector<CaptureRecord> out;
    std::istringstream in(capture_text.str());
    std::string line;
    while (std::getline(in, line)) {
      auto r = parse_capture_line(line);
      REQUIRE_MESSAGE(r.has_value(), r.error());
      out.push_back(std::move(*r));
    }
    return out;
  }
  std::vector<CaptureRecord> records_of(std::string_view link) const {
    std::vector<CaptureRecord> out;
    for (auto& r : records()) {
      if (r.link == link) out.push_back(std::move(r));
    }
    return out;
  }

 private:
  bool parallel_ = false;
};

inline bool is_probe(const CaptureRecord& r) {
  return r.tx == std::vector<std::uint8_t>{0xFF, 0x05, 0x01};
}

// Replays crazyflie-protocol.md 4.2 over one link's records (host side, as cflib does it)
// and counts the exchanges whose header bits differ from what the rules require. After a
// failed exchange (USB error) the state is unknown until the next probe. One exception,
// flockd's (link.hpp): a generic setpoint (port 7) that replaces an unacked one with other
// bytes goes with the uplink bit toggled, as if the unacked one had been heard; it is
// counted in `guesses`, and any other packet after an unacked one must repeat its bits.
struct BitCheck {
  int checked = 0;
  int wrong = 0;
  int probes = 0;
  int guesses = 0;
  std::string first_error;
};

inline bool is_generic_setpoint(const std::vector<std::uint8_t>& tx) {
  return !tx.empty() && (tx[0] >> 4) == 7 && (tx[0] & 0x03) == 0;
}

// fresher_as_new: the link ran with LinkConfig::setpoint_guess_heard.
inline BitCheck check_safelink_bits(const std::vector<CaptureRecord>& records,
                                    bool fresher_as_new = true) {
  BitCheck c;
  bool known = false;
  int up = 0, down = 0;
  const CaptureRecord* unacked = nullptr;  // the last exchange, if it got no ack
  for (std::size_t i = 0; i < records.size(); ++i) {
    const CaptureRecord& r = records[i];
    if (!r.ack) continue;
    const CaptureRecord* previous = unacked;
    unacked = r.acked ? nullptr : &r;
    if (is_probe(r)) {
      ++c.probes;
      if (r.acked && r.rx == r.tx) {
        known = true;
        up = down = 0;
      }
      continue;
    }
    if (!r.error.empty()) {
      known = false;
      continue;
    }
    if (!known) continue;
    ++c.checked;
    const int bits = r.tx[0] & 0x0C;
    if (fresher_as_new && previous && is_generic_setpoint(previous->tx) &&
        is_generic_setpoint(r.tx) &&
        (previous->tx.size() != r.tx.size() ||
         !std::equal(r.tx.begin() + 1, r.tx.end(), previous->tx.begin() + 1))) {
      up ^= 1;  // a fresher setpoint as a new packet
      ++c.guesses;
    }
    if (bits != ((up << 3) | (down << 2))) {
      if (c.wrong++ == 0) {
        c.first_error = "record " + std::to_string(i) + " at t=" + std::to_string(r.t) + ": bits " +
                        std::to_string(bits >> 2) + ", expected up " + std::to_string(up) +
                        " down " + std::to_string(down);
      }
    }
    if (!r.acked) continue;
    up ^= 1;
    if (!r.rx.empty() && (r.rx[0] & 0x04) == (down << 2)) down ^= 1;
  }
  return c;
}

}  // namespace flockd::crtp::test
