// The "done when" test of issue 3: a simulated swarm on two dongles (a Crazyradio 2.0 with
// four drones, a Crazyradio PA with two), through the real driver and RadioScheduler,
// streaming setpoints at 100 Hz and broadcasting mocap positions at 50 Hz. From the
// capture alone it checks that every setpoint on air decodes to one that was sent (and
// fresh), that the safelink sequence bits are right, that broadcasts use the broadcast
// address, and that a drone that dies goes LOST within its threshold while the others
// keep their rate.

#include <doctest/doctest.h>

#include <map>
#include <set>

#include "crtp/localization_codec.hpp"
#include "test_link_support.hpp"

namespace flockd::crtp::test {
namespace {

struct Drone {
  std::string name;
  std::uint64_t address;
  int channel;
  int radio;
};

TEST_CASE("end to end: a swarm on two dongles, from the capture") {
  SimSwarm s;
  RadioScheduler& cr2 = s.add_dongle(kCr2, "CR2A");
  RadioScheduler& pa = s.add_dongle(kPa, "PAB");
  const std::vector<Drone> drones{{"cf1", 0xE7E7E7E701, 80, 0}, {"cf2", 0xE7E7E7E702, 80, 0},
                                  {"cf3", 0xE7E7E7E703, 80, 0}, {"cf4", 0xE7E7E7E704, 80, 0},
                                  {"cf5", 0xE7E7E7E705, 90, 1}, {"cf6", 0xE7E7E7E706, 90, 1}};
  std::vector<SimulatedCrazyflie*> cfs;
  std::vector<std::shared_ptr<CrazyflieLink>> links;
  for (const auto& d : drones) {
    cfs.push_back(&s.add_drone(d.name, d.address, d.channel));
    links.push_back(s.add_link(d.radio == 0 ? cr2 : pa, d.name, d.address, d.channel));
  }
  s.connect();

  // What was posted: per link, the setpoint numbers and when they were made. The number is
  // the time in ms; y carries the drone's index.
  std::vector<std::map<double, double>> posted(drones.size());
  const Nanos t_start = s.clock.now();
  const Nanos t_death = t_start + 1500ms;
  const Nanos t_end = t_start + 3000ms;
  bool killed = false;
  int tick = 0;
  for (Nanos t = t_start; t < t_end; t += 10ms, ++tick) {
    s.run_until(t);
    if (!killed && s.clock.now() >= t_death) {
      cfs[1]->set_dead(true);  // cf2
      killed = true;
    }
    const Nanos now = s.clock.now();
    for (std::size_t i = 0; i < links.size(); ++i) {
      const double number = static_cast<double>(tick);
      links[i]->post_setpoint(numbered_setpoint(number, static_cast<float>(i)), now);
      posted[i][number] = to_seconds(now);
    }
    if (tick % 2 == 0) {  // mocap at 50 Hz: one packed-positions broadcast per dongle
      for (int r = 0; r < 2; ++r) {
        std::vector<PackedPosition> items;
        for (const auto& d : drones) {
          if (d.radio == r) items.push_back({packed_id(d.address), {0.01f * tick, 0.0f, 1.0f}});
        }
        (r == 0 ? cr2 : pa).broadcast(encode_packed_positions(items).value());
      }
    }
  }
  s.run_until(t_end);
  const auto recs = s.records();
  REQUIRE(recs.size() > 2000);

  std::map<std::string, std::size_t> index;
  for (std::size_t i = 0; i < drones.size(); ++i) index[drones[i].name] = i;

  // Every setpoint on air: to its own drone's address, decodes to one that was posted to
  // that drone, never older than setpoint_max_age, never out of order.
  std::vector<double> last_number(drones.size(), -1.0);
  int setpoints_on_air = 0;
  int broadcasts = 0;
  for (const auto& r : recs) {
    if (!r.ack) {
      ++broadcasts;
      CHECK(r.link == "broadcast");
      CHECK(r.address == kBroadcastAddress);
      CHECK((r.tx[0] & 0x0C) == 0);  // no safelink bits on broadcasts
      auto p = decode_packet(r.tx);
      REQUIRE(p.has_value());
      CHECK(p->port() == Port::localization);
      CHECK(p->channel() == kExtPositionPackedChannel);
      CHECK(decode_localization(*p).has_value());
      CHECK(r.channel == (r.radio == 0 ? 80 : 90));
      continue;
    }
    REQUIRE(index.count(r.link) == 1);
    const std::size_t i = index[r.link];
    CHECK(r.address == drones[i].address);
    CHECK(r.radio == drones[i].radio);
    CHECK(r.channel == drones[i].channel);
    auto p = decode_packet(r.tx);
    if (!p || p->port() != Port::setpoint_generic) continue;
    ++setpoints_on_air;
    auto sp = decode_generic_setpoint(*p);
    REQUIRE(sp.has_value());
    const auto* pos = std::get_if<PositionSetpoint>(&*sp);
    REQUIRE(pos != nullptr);
    CHECK(pos->position.y == static_cast<float>(i));
    const double number = pos->position.x;
    const auto it = posted[i].find(number);
    REQUIRE_MESSAGE(it != posted[i].end(), r.link << " sent setpoint " << number);
    CHECK(r.t >= it->second - 1e-9);
    CHECK(r.t - it->second <= 0.100 + 1e-9);
    CHECK(number >= last_number[i]);
    last_number[i] = number;
  }
  CHECK(setpoints_on_air > 1500);
  CHECK(broadcasts >= 2 * 150 - 2);

  // Safelink sequence bits, replayed from the capture, link by link.
  for (const auto& d : drones) {
    CAPTURE(d.name);
    const BitCheck bits = check_safelink_bits(s.records_of(d.name));
    CHECK_MESSAGE(bits.wrong == 0, bits.first_error);
    CHECK(bits.checked > 140);  // cf2: 1.5 s of 100 Hz setpoints before it died, the others 3 s
    CHECK(bits.probes == 1);
  }

  // cf2: LOST within its threshold (0.5 s after its last ack, which came before it died).
  const auto events = cr2.take_link_events();
  std::vector<LinkEvent> cf2_events;
  for (const auto& e : events) {
    CHECK(e.link_name == "cf2");  // nobody else changed
    if (e.link_name == "cf2") cf2_events.push_back(e);
  }
  REQUIRE(cf2_events.size() == 2);
  CHECK(cf2_events[0].to == LinkHealth::degraded);
  CHECK(cf2_events[1].to == LinkHealth::lost);
  double last_ack = 0;
  for (const auto& r : s.records_of("cf2")) {
    if (r.acked) last_ack = r.t + r.dt;
  }
  CHECK(last_ack <= to_seconds(t_death) + 1e-9);
  CHECK(to_seconds(cf2_events[1].t) >= last_ack + 0.5 - 1e-9);
  CHECK(to_seconds(cf2_events[1].t) <= last_ack + 0.5 + 0.005);
  CHECK(cf2_events[1].t - t_death <= 505ms);
  CHECK(pa.take_link_events().empty());

  // The others keep their rate: acked setpoints per second before the death and after it
  // (once cf2 is rationed).
  auto rate = [&](std::string_view name, double from, double to) {
    int n = 0;
    for (const auto& r : s.records_of(name)) {
      if (r.t >= from && r.t < to && r.acked && setpoint_number(r.tx)) ++n;
    }
    return n / (to - from);
  };
  const double t0 = to_seconds(t_start);
  for (const auto& d : drones) {
    if (d.name == "cf2") continue;
    CAPTURE(d.name);
    const double before = rate(d.name, t0 + 0.5, t0 + 1.5);
    const double after = rate(d.name, t0 + 1.6, t0 + 3.0);
    CHECK(before >= 90.0);
    CHECK(after >= 0.9 * before);
  }

  // And the firmware got each of them, once.
  std::set<double> delivered;
  int duplicates = 0;
  for (const auto& p : cfs[0]->received()) {
    if (auto n = setpoint_number(p.bytes.span())) duplicates += delivered.insert(*n).second ? 0 : 1;
  }
  CHECK(duplicates == 0);
  CHECK(delivered.size() > 250);
  for (auto* cf : cfs) CHECK(cf->snapshot().counters.broadcasts_heard > 0);
}

}  // namespace
}  // namespace flockd::crtp::test
