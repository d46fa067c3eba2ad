#pragma once
// Helpers for the mock radio and simulated Crazyflie tests: configs, and a host-side link
// straight on the air (RadioMedium) that sets and follows the safelink bits as cflib does.

#include <doctest/doctest.h>

#include <chrono>
#include <cstdint>
#include <deque>
#include <optional>
#include <string>

#include "../crtp/test_helpers.hpp"
#include "base/clock.hpp"
#include "crtp/high_level_codec.hpp"
#include "crtp/packet.hpp"
#include "crtp/platform_codec.hpp"
#include "sim/radio_medium.hpp"
#include "sim/simulated_crazyflie.hpp"

namespace flockd::sim::test {

using namespace std::chrono_literals;
using namespace flockd::crtp;
using namespace flockd::crtp::test;  // the byte helpers

inline SimulatedCrazyflieConfig cf_config(std::string name, std::uint64_t address, int channel = 80,
                                          DataRate rate = DataRate::rate_2m) {
  SimulatedCrazyflieConfig c;
  c.name = std::move(name);
  c.address = address;
  c.channel = channel;
  c.rate = rate;
  c.seed = address;
  return c;
}

inline Bytes to_bytes(std::span<const std::uint8_t> s) {
  return Bytes(s.begin(), s.end());
}

class AirLink {
 public:
  struct Exchange {
    bool acked = false;
    int retries = 0;
    Bytes ack;                      // raw ack payload (empty if not acked)
    std::optional<Bytes> accepted;  // downlink data taken (not a duplicate, not a null packet)
  };

  AirLink(RadioMedium& medium, SimulatedClock& clock, std::uint64_t address, int channel = 80)
      : medium_(medium), clock_(clock), address_(address), channel_(channel) {}

  // Exactly these bytes, with ack.
  Exchange raw(const Bytes& wire, int arc = 3) {
    AirPacket p;
    p.channel = channel_;
    p.address = address_;
    p.arc = arc;
    p.payload = wire;
    const AirResult r = medium_.transmit(p, nullptr);
    Exchange e;
    e.acked = r.acked;
    e.retries = r.retries;
    if (r.acked) e.ack = to_bytes(r.ack_payload.span());
    return e;
  }

  // FF 05 01; true if the Crazyflie confirmed it.
  bool enable_safelink() {
    const auto e = raw(to_bytes(safelink_probe_wire(true).span()));
    const auto confirmed = decode_safelink_ack(e.ack);
    safelink = e.acked && confirmed && *confirmed;
    up = down = 0;
    return safelink;
  }

  // The header's link bits set from up/down, and the toggles followed, like cflib.
  Exchange send(Bytes wire) {
    if (safelink) {
      wire[0] = static_cast<std::uint8_t>((wire[0] & 0xF3) | (up << 3) | (down << 2));
    }
    last_sent = wire;
    return follow(raw(wire));
  }
  Exchange send(const CrtpPacket& p) { return send(wire_of(p)); }
  Exchange poll() { return send(bytes({0xFF})); }
  // As send(), but the ack is lost on its way to the host: nothing is followed.
  Exchange send_but_lose_ack(Bytes wire) {
    if (safelink) {
      wire[0] = static_cast<std::uint8_t>((wire[0] & 0xF3) | (up << 3) | (down << 2));
    }
    last_sent = wire;
    return raw(wire);
  }
  // The last packet again, same bits (a host retry after a lost ack).
  Exchange resend() { return follow(raw(last_sent)); }

  // Polls every `step` until a downlink packet on port/channel arrives.
  std::optional<CrtpPacket> await(Port port, std::uint8_t channel, int max_polls = 50,
                                  Nanos step = 1ms) {
    for (int i = 0; i <= max_polls; ++i) {
      while (!downlink.empty()) {
        auto p = decode_packet(downlink.front());
        downlink.pop_front();
        if (p && p->port() == port && p->channel() == channel) return *p;
      }
      clock_.advance(step);
      poll();
    }
    return std::nullopt;
  }

  bool safelink = false;
  int up = 0;
  int down = 0;
  Bytes last_sent;
  std::deque<Bytes> downlink;

 private:
  Exchange follow(Exchange e) {
    if (!e.acked) return e;
    if (safelink) up ^= 1;
    if (e.ack.empty()) return e;
    if (safelink) {
      if ((e.ack[0] & 0x04) != (down << 2)) return e;  // a repeat: already taken
      down ^= 1;
    }
    if (!is_null_header(e.ack[0])) {
      e.accepted = e.ack;
      downlink.push_back(e.ack);
    }
    return e;
  }

  RadioMedium& medium_;
  SimulatedClock& clock_;
  std::uint64_t address_;
  int channel_;
};

inline constexpr std::uint64_t kCf1 = 0xE7E7E7E701;

// One simulated Crazyflie on the air and a host link to it, on the simulated clock.
struct World {
  SimulatedClock clock;
  RadioMedium air{clock};
  SimulatedCrazyflie& cf;
  AirLink link;
  // Starts 100 ms after boot: the supervisor (25 Hz, supervisor.c supervisorUpdate) has
  // gone not initialized -> pre-flight checks not passed (0 ms) -> passed, auto-armed on
  // brushed builds (40 ms) -> ready to fly (80 ms). Before that it lets no motor run and
  // the planner answers EBUSY (crtpCommanderBlock).
  explicit World(SimulatedCrazyflieConfig c = cf_config("cf1", kCf1))
      : cf(air.add(std::move(c))), link(air, clock, kCf1) {
    at(kBooted);
  }
  static constexpr Nanos kBooted = 100ms;

  SimCrazyflieSnapshot at(Nanos t) {
    clock.advance_to(t);
    air.advance_to(t);
    return cf.snapshot();
  }
  // Keeps the link polled (every 10 ms) while simulated time passes, collecting downlink.
  void fly_for(Nanos d) {
    const Nanos end = clock.now() + d;
    while (clock.now() < end) {
      clock.advance(10ms);
      link.poll();
    }
  }
  void stream(const CrtpPacket& sp, Nanos d, Nanos period = 10ms) {
    const Nanos end = clock.now() + d;
    while (clock.now() < end) {
      link.send(sp);
      clock.advance(period);
    }
  }
  CrtpPacket request(const CrtpPacket& p, Port port, std::uint8_t channel) {
    link.send(p);
    auto reply = link.await(port, channel);
    REQUIRE_MESSAGE(reply.has_value(), "no reply on port ", to_string(port));
    return *reply;
  }
  void take_off(float height = 1.0f) {
    const auto r = request(encode_hl_takeoff({kAllGroups, height, 0.0f, false, 2.0f}).value(),
                           Port::setpoint_hl, kHighLevelChannel);
    REQUIRE(decode_hl_reply(r).value().result == 0);
    fly_for(3s);
  }
};

}  // namespace flockd::sim::test
