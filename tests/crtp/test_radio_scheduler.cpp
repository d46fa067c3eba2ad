// RadioScheduler on the mock radio (SimulatedClock, real driver): fairness, dead-link
// containment, broadcast priority, settings changed only when needed, dongle faults and
// recovery, and the real-time worker.

#include <doctest/doctest.h>

#include <algorithm>
#include <map>
#include <numeric>
#include <set>
#include <string>
#include <vector>

#include "crtp/localization_codec.hpp"
#include "crtp/supervisor_codec.hpp"
#include "test_link_support.hpp"

namespace flockd::crtp::test {
namespace {

constexpr std::uint64_t address_of(int i) {
  return 0xE7E7E7E700 + static_cast<std::uint64_t>(i);
}

// Links that always want a slot: polls in every free slot, no echo.
LinkConfig busy_link(int i, int channel = 80) {
  LinkConfig c = SimSwarm::link_config("cf" + std::to_string(i), address_of(i), channel);
  c.poll_period = Nanos(0);
  c.echo_period = Nanos(0);
  return c;
}

std::map<std::string, int> exchanges_by_link(const std::vector<CaptureRecord>& recs, double from,
                                             double to) {
  std::map<std::string, int> n;
  for (const auto& r : recs) {
    if (r.t >= from && r.t < to && r.ack) ++n[r.link];
  }
  return n;
}

TEST_CASE("fairness: links that all want every slot get equal shares") {
  for (const std::uint16_t bcd : {kCr2, kPa}) {
    CAPTURE(bcd);
    SimSwarm s;
    auto& radio = s.add_dongle(bcd, "D1");
    std::vector<std::shared_ptr<CrazyflieLink>> links;
    for (int i = 1; i <= 5; ++i) {
      s.add_drone("cf" + std::to_string(i), address_of(i));
      links.push_back(s.add_link(radio, busy_link(i)));
    }
    s.connect();
    const double t0 = to_seconds(s.clock.now());
    s.run_for(1s);
    const auto n = exchanges_by_link(s.records(), t0, t0 + 1.0);
    REQUIRE(n.size() == 5);
    int lo = 1 << 30, hi = 0, total = 0;
    for (const auto& [name, count] : n) {
      lo = std::min(lo, count);
      hi = std::max(hi, count);
      total += count;
    }
    CHECK(hi - lo <= 1);  // round robin: within one exchange
    // The timing model's limit: OUT + IN (0.7 ms), plus the address switch (a control
    // transfer) per exchange in legacy mode.
    const double per_exchange = bcd == kCr2 ? 0.0007 : 0.0017;
    CHECK(total == doctest::Approx(1.0 / per_exchange).epsilon(0.01));
  }
}

TEST_CASE("dongles side by side: on lanes three dongles carry three dongles' exchanges") {
  // Three Crazyradio 2.0s, 8 drones each streaming 100 setpoints/s: 800 exchanges a second
  // a dongle, 0.56 s of its air at 0.7 ms each (the timing model), which each dongle has
  // alone. Taking turns on one clock, the three would need 1.68 s a second: each drone
  // would get at most 1 / (24 x 0.7 ms) = 59.5 of its 100.
  for (const bool parallel : {true, false}) {
    CAPTURE(parallel);
    SimSwarm s(parallel);
    std::vector<std::shared_ptr<CrazyflieLink>> links;
    for (int d = 0; d < 3; ++d) {
      auto& radio = s.add_dongle(kCr2, "D" + std::to_string(d));
      const int channel = 60 + 10 * d;
      for (int k = 1; k <= 8; ++k) {
        const int i = 8 * d + k;
        s.add_drone("cf" + std::to_string(i), address_of(i), channel);
        links.push_back(s.add_link(
            radio, SimSwarm::link_config("cf" + std::to_string(i), address_of(i), channel)));
      }
    }
    s.connect();
    std::vector<std::uint64_t> before;
    for (auto& l : links) before.push_back(l->stats().counters.setpoints_acked);
    const Nanos t0 = s.clock.now();
    for (int tick = 1; tick <= 200; ++tick) {
      for (auto& l : links) l->post_setpoint(numbered_setpoint(tick), s.clock.now());
      s.run_until(t0 + tick * 10ms);
    }
    std::uint64_t lo = ~0ULL, hi = 0;
    for (std::size_t i = 0; i < links.size(); ++i) {
      const std::uint64_t n = links[i]->stats().counters.setpoints_acked - before[i];
      lo = std::min(lo, n);
      hi = std::max(hi, n);
    }
    if (parallel) {
      CHECK(lo >= 196);  // every one of the 200 but a tick or two at the edges
      for (auto& r : s.radios) {
        // 0.56 s of a second busy each, not a third of the time shared.
        CHECK(to_seconds(r->stats().busy) / 2.0 == doctest::Approx(0.56).epsilon(0.1));
      }
    } else {
      CHECK(hi <= 125);  // 59.5 a second for 2 s, and a little of what was queued
    }
  }
}

TEST_CASE("an idle link on a saturated dongle is still tried every keepalive_max_gap") {
  // Eight links streaming 200 setpoints/s ask 1600 exchanges a second of a dongle that does
  // 1/0.7 ms = 1429: setpoints (work) always wait. A ninth link with nothing to send polls
  // only in free air, which never comes: without the gap bound its health would read
  // DEGRADED at 0.1 s and LOST at 0.3 s of the scheduler's own silence.
  SimSwarm s;
  auto& radio = s.add_dongle(kCr2, "D1");
  std::vector<std::shared_ptr<CrazyflieLink>> busy;
  for (int i = 1; i <= 8; ++i) {
    s.add_drone("cf" + std::to_string(i), address_of(i));
    LinkConfig c = SimSwarm::link_config("cf" + std::to_string(i), address_of(i));
    c.echo_period = Nanos(0);
    busy.push_back(s.add_link(radio, c));
  }
  s.add_drone("idle", address_of(9));
  auto idle = s.add_link(radio, SimSwarm::link_config("idle", address_of(9)));
  s.connect();
  const Nanos t0 = s.clock.now();
  for (int tick = 1; tick <= 400; ++tick) {  // 2 s at 200 Hz
    for (auto& l : busy) l->post_setpoint(numbered_setpoint(tick), s.clock.now());
    s.run_until(t0 + tick * 5ms);
    REQUIRE(idle->stats().health == LinkHealth::ok);
  }
  std::vector<double> at;
  for (const auto& r : s.records_of("idle")) {
    if (r.t >= to_seconds(t0)) at.push_back(r.t);
  }
  REQUIRE(at.size() >= 40);
  double gap = 0.0;
  for (std::size_t k = 1; k < at.size(); ++k) gap = std::max(gap, at[k] - at[k - 1]);
  // 40 ms, plus the exchange in progress when it became due and the scheduler's choice among
  // equally old claims (a slot or two).
  CHECK(gap <= 0.040 + 0.003);
  // The busy links lose only those slots: 2 s x 25 polls of 1429 exchanges a second.
  std::uint64_t acked = 0;
  for (auto& l : busy) acked += l->stats().counters.setpoints_acked;
  CHECK(acked >= 2 * 1429 - 2 * 30 - 20);
}

TEST_CASE("dead-link containment: one dead drone, the others keep their rate") {
  for (const std::uint16_t bcd : {kCr2, kPa}) {
    CAPTURE(bcd);
    SimSwarm s;
    auto& radio = s.add_dongle(bcd, "D1");
    std::vector<SimulatedCrazyflie*> cfs;
    for (int i = 1; i <= 5; ++i) {
      cfs.push_back(&s.add_drone("cf" + std::to_string(i), address_of(i)));
      s.add_link(radio, busy_link(i));
    }
    s.connect();
    const double t0 = to_seconds(s.clock.now());
    s.run_for(1s);
    cfs[2]->set_dead(true);
    s.run_for(200ms);  // rationed after 3 misses; LOST after 0.5 s, still probed
    const double t1 = to_seconds(s.clock.now());
    const auto probes_before = radio.stats().probe_airtime;
    s.run_for(1s);
    const auto before = exchanges_by_link(s.records(), t0, t0 + 1.0);
    const auto after = exchanges_by_link(s.records(), t1, t1 + 1.0);
    for (const auto& entry : before) {
      const std::string& name = entry.first;
      if (name == "cf3") continue;
      CAPTURE(name);
      CHECK(after.at(name) >= 0.9 * entry.second);
    }
    // The dead one: probed at most every 20 ms, within 5 % of the air time (+ the burst).
    CHECK(after.at("cf3") >= 10);
    CHECK(after.at("cf3") <= 50);
    const double share = to_seconds(radio.stats().probe_airtime - probes_before) / 1.0;
    CHECK(share <= 0.05 + 0.01);
    CHECK(share > 0.02);
  }
}

TEST_CASE("broadcasts: before the links, the emergency lane first, on FFE7E7E7E7") {
  SimSwarm s;
  auto& radio = s.add_dongle(kCr2, "D1");
  for (int i = 1; i <= 3; ++i) {
    s.add_drone("cf" + std::to_string(i), address_of(i));
    s.add_link(radio, busy_link(i));
  }
  s.connect();
  s.run_for(10ms);
  const std::array<PackedPosition, 1> items{PackedPosition{1, {0.5f, 0.25f, 1.0f}}};
  const CrtpPacket packed = encode_packed_positions(items).value();
  const CrtpPacket estop = encode_emergency_stop(12);
  const std::size_t before = s.records().size();
  radio.broadcast(packed);
  radio.emergency_broadcast(estop);
  s.run_for(5ms);
  const auto recs = s.records();
  REQUIRE(recs.size() > before + 3);
  const CaptureRecord& first = recs[before];
  const CaptureRecord& second = recs[before + 1];
  CHECK(first.link == "broadcast");
  CHECK(first.address == kBroadcastAddress);
  CHECK(!first.ack);
  CHECK(first.tx == hex_bytes(to_hex(estop.to_wire().span())));
  CHECK(second.address == kBroadcastAddress);
  CHECK(second.tx == hex_bytes(to_hex(packed.to_wire().span())));
  CHECK(recs[before + 2].link != "broadcast");  // then the links again
  CHECK(radio.stats().broadcast_packets == 2);

  // The drones heard them (never acked, no safelink bits).
  for (std::size_t i = 0; i < s.medium.size(); ++i) {
    CHECK(s.medium.at(i).snapshot().counters.broadcasts_heard == 2);
    CHECK(s.medium.at(i).snapshot().emergency_stopped);
  }
}

TEST_CASE("broadcasts: repeats with spacing; expired ones dropped; two per transfer on the PA") {
  SimSwarm s;
  auto& radio = s.add_dongle(kPa, "PA1");
  s.add_drone("cf1", address_of(1));
  s.add_link(radio, busy_link(1));
  s.connect();
  const std::size_t before = s.records().size();

  SUBCASE("repeats") {
    BroadcastOptions o;
    o.repeats = 3;
    o.spacing = 2ms;
    radio.broadcast(encode_notify_setpoints_stop(), o);
    s.run_for(10ms);
    std::vector<double> times;
    for (const auto& r : s.records()) {
      if (r.link == "broadcast") times.push_back(r.t);
    }
    REQUIRE(times.size() == 3);
    CHECK(times[1] - times[0] >= 0.002 - 1e-9);
    CHECK(times[2] - times[1] >= 0.002 - 1e-9);
    CHECK(times[2] - times[0] < 0.008);
  }

  SUBCASE("two equal packets longer than 16 bytes go in one transfer") {
    std::array<PackedPosition, 4> items{};
    for (std::uint8_t i = 0; i < 4; ++i) items[i] = PackedPosition{i, {0.1f * i, 0.0f, 1.0f}};
    const CrtpPacket a = encode_packed_positions(items).value();
    items[0].position.x = 2.0f;
    const CrtpPacket b = encode_packed_positions(items).value();
    radio.broadcast(a);
    radio.broadcast(b);
    s.run_for(5ms);
    const auto recs = s.records();
    REQUIRE(recs.size() > before);
    const auto it =
        std::find_if(recs.begin(), recs.end(), [](const auto& r) { return r.link == "broadcast"; });
    REQUIRE(it != recs.end());
    CHECK(to_hex(it->tx) == to_hex(a.to_wire().span()));
    CHECK(to_hex(it->tx2) == to_hex(b.to_wire().span()));
    CHECK(radio.stats().broadcast_transfers == 1);
    CHECK(radio.stats().broadcast_packets == 2);
    CHECK(s.medium.at(0).snapshot().counters.broadcasts_heard == 2);
  }

  SUBCASE("lost to a fault, or older than broadcast_max_age: dropped; an emergency one kept") {
    auto& dongle = *s.dongles[0];
    dongle.set_stalled(true);
    radio.broadcast(encode_notify_setpoints_stop());  // tried: the transfer times out
    s.run_for(500ms);
    CHECK(radio.state() == DongleState::recovering);
    CHECK(radio.stats().broadcasts_failed == 1);
    radio.broadcast(encode_notify_setpoints_stop());  // waits while the dongle is away
    radio.emergency_broadcast(encode_emergency_stop(12));
    s.run_for(1000ms);
    dongle.set_stalled(false);
    s.run_for(3s);
    CHECK(radio.state() == DongleState::running);
    CHECK(radio.stats().broadcasts_expired == 1);
    CHECK(radio.stats().broadcast_packets == 1);  // the emergency stop, after recovery
    CHECK(s.medium.at(0).snapshot().emergency_stopped);
  }
}

TEST_CASE("settings: changed only when needed") {
  SUBCASE("Crazyradio 2.0 inline: no control transfer after the open") {
    SimSwarm s;
    auto& radio = s.add_dongle(kCr2, "D1");
    for (int i = 1; i <= 3; ++i) {
      s.add_drone("cf" + std::to_string(i), address_of(i), 80 + i);  // even other channels
      s.add_link(radio, busy_link(i, 80 + i));
    }
    s.connect();
    const auto after_open = s.dongles[0]->counters().control_transfers;
    CHECK(after_open == 9);  // the 8 open-time settings and SET_INLINE_MODE
    s.run_for(500ms);
    CHECK(s.dongles[0]->counters().control_transfers == after_open);
    CHECK(radio.stats().inline_mode);
  }
  SUBCASE("PA, one link: none after the first retune") {
    SimSwarm s;
    auto& radio = s.add_dongle(kPa, "PA1");
    s.add_drone("cf1", address_of(1));
    s.add_link(radio, busy_link(1));
    s.connect();
    const auto c0 = s.dongles[0]->counters().control_transfers;
    CHECK(c0 == 8 + 2);  // open-time settings, then channel 80 and the link's address
    s.run_for(500ms);
    CHECK(s.dongles[0]->counters().control_transfers == c0);
    CHECK(radio.stats().exchanges > 500);
  }
  SUBCASE("PA, two channels: grouped, so a round retunes the channel twice") {
    SimSwarm s;
    auto& radio = s.add_dongle(kPa, "PA1");
    // Added interleaved; served grouped by channel: cf1 cf3 | cf2 cf4.
    for (int i = 1; i <= 4; ++i) {
      const int ch = i % 2 ? 80 : 90;
      s.add_drone("cf" + std::to_string(i), address_of(i), ch);
      s.add_link(radio, busy_link(i, ch));
    }
    s.connect();
    s.run_for(100ms);
    const auto recs = s.records();
    std::vector<std::string> order;
    for (std::size_t i = recs.size() - 8; i < recs.size(); ++i) order.push_back(recs[i].link);
    const auto pos = std::find(order.begin(), order.end(), "cf1") - order.begin();
    REQUIRE(pos + 4 <= 8);
    CHECK(std::vector<std::string>(order.begin() + pos, order.begin() + pos + 4) ==
          std::vector<std::string>{"cf1", "cf3", "cf2", "cf4"});
    // Per round of 4: 4 address switches and 2 channel switches.
    const auto c0 = s.dongles[0]->counters().control_transfers;
    const auto e0 = radio.stats().exchanges;
    s.run_for(400ms);
    const double per_exchange =
        static_cast<double>(s.dongles[0]->counters().control_transfers - c0) /
        static_cast<double>(radio.stats().exchanges - e0);
    CHECK(per_exchange == doctest::Approx(1.5).epsilon(0.01));
  }
}

TEST_CASE("dongle unplug: links LOST with the reason, back-off, replug, settings re-applied") {
  SimSwarm s;
  auto& a = s.add_dongle(kCr2, "CR2A");
  auto& b = s.add_dongle(kPa, "PAB");
  s.add_drone("cf1", address_of(1));
  s.add_drone("cf2", address_of(2));
  s.add_drone("cf9", address_of(9), 90);
  auto l1 = s.add_link(a, "cf1", address_of(1));
  auto l2 = s.add_link(a, "cf2", address_of(2));
  auto l9 = s.add_link(b, "cf9", address_of(9), 90);
  s.connect();
  s.run_for(100ms);
  CHECK(a.take_dongle_events().size() == 1);  // opened
  b.take_dongle_events();
  CHECK(a.take_link_events().empty());

  const Nanos t_unplug = s.clock.now();
  s.backend.unplug("CR2A");
  s.run_for(1s);
  const Nanos t_replug = s.clock.now();
  s.backend.replug("CR2A");
  s.run_for(2s);

  auto devents = a.take_dongle_events();
  REQUIRE(devents.size() == 2);
  CHECK(devents[0].to == DongleState::recovering);
  CHECK(devents[0].reason == "usb error: no_device");
  CHECK(devents[0].t - t_unplug < 2ms);
  CHECK(devents[1].to == DongleState::running);
  CHECK(devents[1].reason == "opened: crazyradio2 5.4, inline");
  // Attempts 100, 300, 700, 1500 ms after the fault: the one after the replug succeeds.
  CHECK(devents[1].t - devents[0].t >= 1500ms);
  CHECK(devents[1].t - devents[0].t < 1530ms);
  CHECK(devents[1].t > t_replug);
  CHECK(a.stats().open_attempts == 1 + 4);
  CHECK(a.stats().faults == 1);

  auto levents = a.take_link_events();
  std::map<std::string, std::vector<LinkEvent>> by_link;
  for (auto& e : levents) by_link[e.link_name].push_back(e);
  for (const char* name : {"cf1", "cf2"}) {
    CAPTURE(name);
    const auto& ev = by_link[name];
    REQUIRE(ev.size() == 2);
    CHECK(ev[0].to == LinkHealth::lost);
    CHECK(ev[0].reason == "dongle CR2A: usb error: no_device");
    CHECK(ev[1].to == LinkHealth::ok);
    CHECK(ev[1].t > devents[1].t);
  }
  CHECK(l1->health() == LinkHealth::ok);
  CHECK(l2->safelink() == SafelinkState::active);
  // The replug reset the dongle to its power-on settings; the reopen re-applied them.
  const auto settings = s.dongles[0]->settings();
  CHECK(settings.inline_mode == 2);  // with RSSI: the mock is a 5.4
  CHECK(settings.arc == 3);
  CHECK(settings.power == 3);

  // The other dongle did not notice.
  CHECK(b.take_dongle_events().empty());
  CHECK(b.take_link_events().empty());
  CHECK(l9->health() == LinkHealth::ok);
  CHECK(b.stats().faults == 0);
}

TEST_CASE("dongle faults: stall (timeouts) and pipe errors are recovered; reconnect_now") {
  SimSwarm s;
  auto& radio = s.add_dongle(kCr2, "CR2A");
  s.add_drone("cf1", address_of(1));
  auto link = s.add_link(radio, "cf1", address_of(1));
  s.connect();
  s.run_for(50ms);
  radio.take_dongle_events();

  SUBCASE("stall") {
    s.dongles[0]->set_stalled(true);
    s.run_for(3s);
    CHECK(radio.state() == DongleState::recovering);
    CHECK(link->health() == LinkHealth::lost);
    s.dongles[0]->set_stalled(false);
    s.run_for(3s);
    CHECK(radio.state() == DongleState::running);
    CHECK(link->health() == LinkHealth::ok);
    const auto ev = radio.take_dongle_events();
    REQUIRE(ev.size() == 2);
    CHECK(ev[0].reason == "usb error: timeout");
    CHECK(ev[1].to == DongleState::running);
    const auto lev = radio.take_link_events();
    REQUIRE(lev.size() == 2);
    CHECK(lev[0].reason == "dongle CR2A: usb error: timeout");
  }

  SUBCASE("one pipe error") {
    s.dongles[0]->fail_next_with_pipe(1);
    const Nanos t0 = s.clock.now();
    s.run_for(300ms);
    const auto ev = radio.take_dongle_events();
    REQUIRE(ev.size() == 2);
    CHECK(ev[0].reason == "usb error: pipe");
    CHECK(ev[1].t - t0 < 100ms + 30ms);  // one back-off, then the open-time settings
    CHECK(link->health() == LinkHealth::ok);
  }

  SUBCASE("unplugged: reconnect_now skips the back-off") {
    s.backend.unplug("CR2A");
    s.run_for(3s);  // back-off now at 2 s
    s.backend.replug("CR2A");
    s.run_for(10ms);
    radio.reconnect_now();
    const Nanos t0 = s.clock.now();
    s.run_for(50ms);
    const auto ev = radio.take_dongle_events();
    REQUIRE(ev.size() == 2);
    CHECK(ev[1].to == DongleState::running);
    CHECK(ev[1].t - t0 < 30ms);
  }
}

TEST_CASE("a dongle that is absent at start: recovering, links LOST, then found") {
  SimSwarm s;
  auto& radio = s.add_dongle(kCr2, "CR2A");
  s.backend.unplug("CR2A");
  s.add_drone("cf1", address_of(1));
  auto link = s.add_link(radio, "cf1", address_of(1));
  s.run_for(500ms);
  CHECK(radio.state() == DongleState::recovering);
  auto ev = radio.take_dongle_events();
  REQUIRE(ev.size() == 1);
  CHECK(ev[0].from == DongleState::closed);
  CHECK(ev[0].reason == "not present");
  CHECK(link->health() == LinkHealth::lost);
  s.backend.replug("CR2A");
  s.run_for(2s);
  CHECK(radio.state() == DongleState::running);
  CHECK(link->health() == LinkHealth::ok);
}

TEST_CASE("channel scans: served between the links' work, every channel found, links unharmed") {
  SimSwarm s;
  auto& pa = s.add_dongle(kPa, "PA0");
  auto& cr2 = s.add_dongle(kCr2, "CR2");
  s.add_drone("cf1", address_of(1));      // streamed on both dongles during the scans
  s.add_drone("cf5", address_of(5), 90);  // on the 2.0
  s.add_drone("odd", address_of(2), 97);  // odd channel: the PA's 2M scan steps by 2
  s.add_drone("twin", address_of(2), 40);
  s.add_drone("high", address_of(2), 110);  // out of the 2.0's reach
  auto l1 = s.add_link(pa, "cf1", address_of(1));
  auto l5 = s.add_link(cr2, "cf5", address_of(5), 90);
  s.connect();
  s.run_for(100ms);

  const ChannelScanRequest all{DataRate::rate_2m, address_of(2), 0, 125, 1};
  const auto id_pa = pa.request_scan(all);
  const auto id_cr2 = cr2.request_scan(all);
  const auto id_250k = cr2.request_scan({DataRate::rate_250k, address_of(2), 0, 100, 1});
  const double t_scan = to_seconds(s.clock.now());
  s.run_for(1s);

  const auto rp = pa.take_scan_results();
  REQUIRE(rp.size() == 1);
  CHECK(rp[0].id == id_pa);
  CHECK(rp[0].error.empty());
  CHECK(rp[0].channels == std::vector<int>{40, 97, 110});
  const auto rc = cr2.take_scan_results();
  REQUIRE(rc.size() == 2);
  CHECK(rc[0].id == id_cr2);
  CHECK(rc[0].channels == std::vector<int>{40, 97});  // 0..100 only
  CHECK(rc[1].id == id_250k);
  CHECK_FALSE(rc[1].error.empty());
  CHECK(rc[1].channels.empty());
  CHECK(pa.stats().scans == 1);
  CHECK(cr2.stats().scans == 2);
  CHECK(pa.state() == DongleState::running);  // a refused scan is no dongle fault
  CHECK(cr2.state() == DongleState::running);
  // Mock timing: at least one 0.5 ms retry on each of the 126 channels nobody answers.
  CHECK(to_seconds(rp[0].took) > 0.063);
  CHECK(to_seconds(rp[0].took) < 0.4);

  // The links kept going, and their drones still ack after the scans moved the radios: as
  // many acked exchanges per 100 ms as before the scans.
  const auto before = exchanges_by_link(s.records(), t_scan - 0.1, t_scan);
  const auto after = exchanges_by_link(s.records(), t_scan + 0.9, t_scan + 1.0);
  for (const char* name : {"cf1", "cf5"}) {
    CAPTURE(name);
    CHECK(before.at(name) >= 5);
    CHECK(after.at(name) >= before.at(name) - 1);
  }
  CHECK(l1->health() == LinkHealth::ok);
  CHECK(l5->health() == LinkHealth::ok);

  SUBCASE("a dongle that is gone fails its scans at once") {
    s.backend.unplug("PA0");
    s.run_for(10ms);
    pa.request_scan(all);
    s.run_for(10ms);
    const auto r = pa.take_scan_results();
    REQUIRE(r.size() == 1);
    CHECK(r[0].error == "dongle recovering");
  }
}

TEST_CASE("add_link refuses what the dongle cannot do") {
  SimSwarm s;
  auto& radio = s.add_dongle(kCr2, "CR2A");
  s.add_link(radio, "cf1", address_of(1));
  auto dup = radio.add_link(SimSwarm::link_config("cf1b", address_of(1)));
  REQUIRE(!dup);
  CHECK(dup.error() == "cf1b: cf1 already uses this channel, rate and address");
  s.run_for(30ms);  // open: the firmware is known now
  auto high = radio.add_link(SimSwarm::link_config("cf2", address_of(2), 110));
  REQUIRE(!high);
  CHECK(high.error() == "cf2: channel 110 is above this dongle's 100");
  auto slow = SimSwarm::link_config("cf3", address_of(3));
  slow.target.rate = DataRate::rate_250k;
  CHECK(radio.add_link(slow).error() == "cf3: this dongle cannot send at 250K");
  // Added before the open: LOST at the open, with the reason.
  SimSwarm s2;
  auto& radio2 = s2.add_dongle(kCr2, "CR2B");
  auto early = s2.add_link(radio2, "cf4", address_of(4), 110);
  s2.run_for(50ms);
  const auto ev = radio2.take_link_events();
  REQUIRE(ev.size() == 1);
  CHECK(ev[0].to == LinkHealth::lost);
  CHECK(ev[0].reason == "refused by dongle CR2B: channel 110 is above this dongle's 100");
  CHECK(early->health() == LinkHealth::lost);
  CHECK(radio2.stats().rejected >= 1);  // the driver refuses its packets; no air time used
  RadioSchedulerConfig bad;
  bad.probe_share = 0.0;
  CHECK_THROWS_AS(RadioScheduler(s.backend, s.clock, bad), std::invalid_argument);
}

TEST_CASE("real time: the worker thread waits when idle and serves new work at once") {
  SteadyClock clock;
  RadioMedium medium(clock);
  MockUsbBackend backend;
  auto dongle = std::make_shared<MockCrazyradio>(kCr2, "RT1", &medium, clock);
  backend.add(dongle);
  SimulatedCrazyflieConfig c;
  c.name = "cf1";
  c.address = address_of(1);
  auto& cf = medium.add(c);
  RadioSchedulerConfig cfg;
  cfg.serial = "RT1";
  RadioScheduler radio(backend, clock, cfg);
  LinkConfig lc = SimSwarm::link_config("cf1", address_of(1));
  lc.echo_period = Nanos(0);
  lc.poll_period = 20ms;
  auto link = radio.add_link(lc).value();

  const auto wall0 = std::chrono::steady_clock::now();
  radio.start();
  CHECK(radio.started());
  std::this_thread::sleep_for(300ms);
  const auto idle_exchanges = radio.stats().exchanges;
  const auto elapsed = std::chrono::steady_clock::now() - wall0;
  // Polls every 20 ms after the ~25 ms open: about 14 in 300 ms. A busy loop would make
  // hundreds (each exchange costs 0.7 ms of mock time, slept for real).
  CHECK(idle_exchanges >= 3);
  CHECK(static_cast<double>(idle_exchanges) <= to_seconds(elapsed) / 0.020 + 3);
  link->post_setpoint(numbered_setpoint(42));
  // Served at the worker's next wake-up; the bound is generous so a loaded machine (the
  // sanitizer run beside the fuzzers) cannot make it flaky.
  const auto posted = std::chrono::steady_clock::now();
  while (link->stats().counters.setpoints_acked == 0 &&
         std::chrono::steady_clock::now() - posted < 2s) {
    std::this_thread::sleep_for(1ms);
  }
  radio.stop();
  CHECK(!radio.started());
  CHECK(link->stats().counters.setpoints_acked == 1);
  bool got = false;
  for (const auto& p : cf.received()) got = got || setpoint_number(p.bytes.span()) == 42.0;
  CHECK(got);
}

}  // namespace

// ---- Oldest work first (radio_scheduler.hpp, link.hpp) ----

namespace {

// Streams numbered setpoints to every link at 100 Hz for `duration`.
void stream(SimSwarm& s, const std::vector<std::shared_ptr<CrazyflieLink>>& links, Nanos duration,
            int& tick) {
  const Nanos end = s.clock.now() + duration;
  while (s.clock.now() < end) {
    const Nanos t = s.clock.now();
    for (std::size_t i = 0; i < links.size(); ++i) {
      links[i]->post_setpoint(numbered_setpoint(tick, static_cast<float>(i)), t);
    }
    ++tick;
    s.run_until(t + 10ms);
  }
}

}  // namespace

TEST_CASE(
    "streaming: no keep-alive polls, echoes at most once a second, none in a setpoint's slot") {
  SimSwarm s;
  auto& radio = s.add_dongle(kCr2, "D1");
  std::vector<std::shared_ptr<CrazyflieLink>> links;
  for (int i = 1; i <= 3; ++i) {
    s.add_drone("cf" + std::to_string(i), address_of(i));
    links.push_back(s.add_link(radio, SimSwarm::link_config("cf" + std::to_string(i),
                                                            address_of(i))));  // defaults
  }
  s.connect();
  int tick = 0;
  stream(s, links, 200ms, tick);
  const double t0 = to_seconds(s.clock.now());
  const auto before = links[0]->stats().counters;
  stream(s, links, 3s, tick);
  for (const auto& link : links) {
    CAPTURE(link->name());
    int polls = 0, echoes = 0;
    std::vector<double> echo_times;
    for (const auto& r : s.records_of(link->name())) {
      if (r.t < t0) continue;
      if (r.tx.size() == 1 && (r.tx[0] & 0xF3) == 0xF3) ++polls;
      if (!r.tx.empty() && (r.tx[0] >> 4) == 15 && (r.tx[0] & 0x03) == 0) {
        echo_times.push_back(r.t);
        ++echoes;
      }
    }
    // The setpoints' acks are the keep-alive: the only null packets fetch an echo's reply.
    CHECK(polls <= echoes);
    // Three seconds, one a second at most (the default echo_period_streaming), and some.
    CHECK(echoes >= 2);
    CHECK(echoes <= 4);
    for (std::size_t i = 1; i < echo_times.size(); ++i) {
      CHECK(echo_times[i] - echo_times[i - 1] >= 1.0 - 1e-6);
    }
  }
  // Every tick's setpoint was delivered: the echoes took free air, not a setpoint's slot.
  const auto after = links[0]->stats().counters;
  CHECK(after.setpoints_acked - before.setpoints_acked == 300);
  CHECK(after.setpoints_superseded == before.setpoints_superseded);
}

TEST_CASE("order: the drone flying the oldest value first; a broadcast behind older values") {
  SimSwarm s;
  auto& radio = s.add_dongle(kCr2, "D1");
  std::vector<std::shared_ptr<CrazyflieLink>> links;
  for (int i = 1; i <= 4; ++i) {
    s.add_drone("cf" + std::to_string(i), address_of(i));
    links.push_back(s.add_link(radio, busy_link(i)));
  }
  s.connect();
  int tick = 0;
  stream(s, links, 100ms, tick);
  // cf3 misses a tick: its drone flies a value 10 ms older than the others'.
  const Nanos t1 = s.clock.now();
  for (std::size_t i = 0; i < links.size(); ++i) {
    if (i != 2) links[i]->post_setpoint(numbered_setpoint(tick, static_cast<float>(i)), t1);
  }
  ++tick;
  s.run_until(t1 + 10ms);
  // Next tick: everyone posts, and a broadcast is due at the same time.
  const Nanos t2 = s.clock.now();
  const std::size_t before = s.records().size();
  for (std::size_t i = 0; i < links.size(); ++i) {
    links[i]->post_setpoint(numbered_setpoint(tick, static_cast<float>(i)), t2);
  }
  radio.broadcast(encode_notify_setpoints_stop());
  s.run_until(t2 + 10ms);
  const auto recs = s.records();
  REQUIRE(recs.size() >= before + 5);
  // cf3 (its drone flies the value of two ticks ago) first, then the three whose drones fly
  // last tick's, then the broadcast (due now: younger than all of those values).
  CHECK(recs[before].link == "cf3");
  std::set<std::string> rest;
  for (std::size_t k = before + 1; k < before + 4; ++k) rest.insert(recs[k].link);
  CHECK(rest == std::set<std::string>{"cf1", "cf2", "cf4"});
  CHECK(recs[before + 4].link == "broadcast");
}

TEST_CASE("a fresher setpoint after an unacked one goes as new, and the drone takes it") {
  // Acks lost only (the drone hears every packet): every unacked setpoint was heard, so a
  // fresher one sent with the same bits would be dropped by the drone as a repeat.
  auto run = [](bool guess) {
    SimSwarm s;
    auto& radio = s.add_dongle(kCr2, "D1");
    s.add_drone("cf1", address_of(1));
    LinkConfig lc = busy_link(1);
    lc.setpoint_guess_heard = guess;
    auto link = s.add_link(radio, lc);
    s.connect();
    s.medium.at(0).set_packet_loss(0.0, 0.85);
    const auto taken_before = s.medium.at(0).snapshot().counters.setpoints;
    int tick = 0;
    stream(s, {link}, 3s, tick);
    const BitCheck bits = check_safelink_bits(s.records_of("cf1"), guess);
    CHECK_MESSAGE(bits.wrong == 0, bits.first_error);
    CHECK(bits.guesses == static_cast<int>(link->stats().counters.setpoint_guesses));
    return std::make_pair(s.medium.at(0).snapshot().counters.setpoints - taken_before,
                          link->stats().counters.setpoint_guesses);
  };
  const auto [taken_guessing, guesses] = run(true);
  const auto [taken_repeating, no_guesses] = run(false);
  CHECK(guesses > 20);
  CHECK(no_guesses == 0);
  // Every guess here is right: each one delivers a value the repeat would have lost.
  CHECK(taken_guessing > taken_repeating + guesses / 2);
}

}  // namespace flockd::crtp::test
