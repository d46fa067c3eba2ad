// CrazyflieLink on the mock radio: safelink, sequence bits, polling, downlink dispatch,
// reliable requests, echo latency, the setpoint mailbox and health. The real driver and
// RadioScheduler run on a SimulatedClock; every exchange is checked from the capture.

#include <doctest/doctest.h>

#include <algorithm>
#include <set>

#include "crtp/localization_codec.hpp"
#include "crtp/param_log_codec.hpp"
#include "test_link_support.hpp"

namespace flockd::crtp::test {
namespace {

constexpr std::uint64_t kCf1 = 0xE7E7E7E701;

// A UsbBackend over the mock whose dongles turn every FF 05 01 into a plain null packet on
// the way out: the drone answers an empty ack, as firmware without safelink does.
class NoSafelinkBackend final : public UsbBackend {
 public:
  explicit NoSafelinkBackend(MockUsbBackend& inner) : inner_(inner) {}
  std::vector<UsbDeviceInfo> list(std::uint16_t v, std::uint16_t p) override {
    return inner_.list(v, p);
  }
  Result<std::unique_ptr<UsbDevice>, UsbError> open(const UsbDeviceInfo& d) override {
    auto dev = inner_.open(d);
    if (!dev) return unexpected(dev.error());
    return std::unique_ptr<UsbDevice>(std::make_unique<Device>(std::move(*dev)));
  }
  std::vector<UsbHotplugEvent> poll_hotplug() override { return inner_.poll_hotplug(); }

 private:
  class Device final : public UsbDevice {
   public:
    explicit Device(std::unique_ptr<UsbDevice> d) : d_(std::move(d)) {}
    const UsbDeviceInfo& info() const override { return d_->info(); }
    Result<void, UsbError> control_out(std::uint8_t r, std::uint16_t v, std::uint16_t i,
                                       std::span<const std::uint8_t> data, UsbTimeout t) override {
      return d_->control_out(r, v, i, data, t);
    }
    Result<std::size_t, UsbError> control_in(std::uint8_t r, std::uint16_t v, std::uint16_t i,
                                             std::span<std::uint8_t> data, UsbTimeout t) override {
      return d_->control_in(r, v, i, data, t);
    }
    Result<std::size_t, UsbError> bulk_out(std::uint8_t ep, std::span<const std::uint8_t> data,
                                           UsbTimeout t) override {
      static constexpr std::array<std::uint8_t, 3> probe{0xFF, 0x05, 0x01};
      if (std::equal(data.begin(), data.end(), probe.begin(), probe.end())) {
        static constexpr std::array<std::uint8_t, 1> null{0xFF};
        auto r = d_->bulk_out(ep, null, t);
        if (!r) return r;
        return data.size();
      }
      return d_->bulk_out(ep, data, t);
    }
    Result<std::size_t, UsbError> bulk_in(std::uint8_t ep, std::span<std::uint8_t> data,
                                          UsbTimeout t) override {
      return d_->bulk_in(ep, data, t);
    }

   private:
    std::unique_ptr<UsbDevice> d_;
  };
  MockUsbBackend& inner_;
};

TEST_CASE("safelink: FF 05 01 handshake first, then the sequence bits of every exchange") {
  SimSwarm s;
  auto& radio = s.add_dongle(kCr2, "CR2A");
  auto& cf = s.add_drone("cf1", kCf1);
  auto link = s.add_link(radio, "cf1", kCf1);

  s.connect();
  CHECK(link->safelink() == SafelinkState::active);
  s.run_for(5ms);
  auto recs = s.records_of("cf1");
  REQUIRE(recs.size() >= 3);
  CHECK(to_hex(recs[0].tx) == "FF0501");
  CHECK(recs[0].acked);
  CHECK(to_hex(recs[0].rx) == "FF0501");
  CHECK((recs[1].tx[0] & 0x0C) == 0x00);  // the host starts with up 0, down 0
  CHECK(to_hex(recs[1].rx) == "F3");      // the drone's empty ack, tagged down 0: taken
  CHECK((recs[2].tx[0] & 0x0C) == 0x0C);  // acked: up toggles; taken: down toggles

  // Stream numbered setpoints through a lossy link (both directions).
  cf.set_packet_loss(0.2, 0.3);
  int posted = 0;
  for (; posted < 300; ++posted) {
    link->post_setpoint(numbered_setpoint(posted));
    s.run_for(5ms);
  }
  recs = s.records_of("cf1");
  const BitCheck bits = check_safelink_bits(recs);
  CHECK_MESSAGE(bits.wrong == 0, bits.first_error);
  CHECK(bits.checked > 300);
  CHECK(bits.probes == 1);

  // The check can fail: one flipped uplink bit is found.
  auto tampered = recs;
  tampered[10].tx[0] ^= 0x08;
  CHECK(check_safelink_bits(tampered).wrong == 1);

  // Exactly once: the drone's firmware got each setpoint at most once, in order, and every
  // setpoint the host saw acked among them, although acks were lost.
  const auto snap = cf.snapshot();
  CHECK(snap.counters.duplicates_dropped > 0);  // lost acks did cause retransmissions
  std::vector<double> delivered;
  for (const auto& p : cf.received()) {
    if (auto n = setpoint_number(p.bytes.span())) delivered.push_back(*n);
  }
  CHECK(std::adjacent_find(delivered.begin(), delivered.end(),
                           [](double a, double b) { return b <= a; }) == delivered.end());
  const std::set<double> got(delivered.begin(), delivered.end());
  int acked = 0;
  for (const auto& r : recs) {
    const auto n = setpoint_number(r.tx);
    if (!n || !r.acked) continue;
    ++acked;
    CHECK_MESSAGE(got.count(*n) == 1, "acked setpoint " << *n << " never reached the firmware");
  }
  CHECK(acked > 200);
  CHECK(snap.counters.downlink_retransmitted > 0);  // and repeated downlink for lost acks
}

TEST_CASE("safelink off (URI safelink=0): no handshake, link bits zero") {
  SimSwarm s;
  auto& radio = s.add_dongle(kCr2, "CR2A");
  s.add_drone("cf1", kCf1);
  auto cfg = SimSwarm::link_config("cf1", kCf1);
  cfg.safelink = false;
  auto link = s.add_link(radio, cfg);
  link->post_setpoint(numbered_setpoint(7));
  s.run_for(50ms);
  CHECK(link->safelink() == SafelinkState::off);
  const auto recs = s.records_of("cf1");
  REQUIRE(recs.size() > 3);
  CHECK(to_hex(recs[0].tx).substr(0, 2) == "70");  // the setpoint first, header 7:0, bits 00
  CHECK(setpoint_number(recs[0].tx) == 7.0);
  for (const auto& r : recs) {
    CHECK(!is_probe(r));
    if (r.tx.size() == 1) CHECK(r.tx[0] == 0xFF);  // polls: the plain null packet
    if (r.tx.size() > 1) CHECK((r.tx[0] & 0x0C) == 0);
  }
}

TEST_CASE("safelink: without an echo after 10 acked probes the link runs without it") {
  SimSwarm s;
  NoSafelinkBackend backend(s.backend);
  auto dongle = std::make_shared<MockCrazyradio>(kPa, "PA01", &s.medium, s.clock);
  s.backend.add(dongle);
  RadioSchedulerConfig cfg;
  cfg.serial = "PA01";
  RadioScheduler radio(backend, s.clock, cfg, &s.capture);
  auto& cf = s.add_drone("cf1", kCf1);
  auto link = radio.add_link(SimSwarm::link_config("cf1", kCf1)).value();

  radio.run_for(30ms);  // 8 x 1 ms of open-time settings, then 10 probes
  CHECK(link->safelink() == SafelinkState::unsupported);
  CHECK(!cf.snapshot().safelink);
  const auto recs = s.records_of("cf1");
  REQUIRE(recs.size() > 12);
  for (int i = 0; i < 10; ++i) {
    CHECK(is_probe(recs[static_cast<std::size_t>(i)]));
    // An empty ack (its down bit is the drone's own), no echo.
    REQUIRE(recs[static_cast<std::size_t>(i)].rx.size() == 1);
    CHECK(is_null_header(recs[static_cast<std::size_t>(i)].rx[0]));
  }
  CHECK(!is_probe(recs[10]));
  CHECK(link->stats().counters.safelink_probes == 10);

  // Requests still work: without safelink they rely on the reply timeout.
  const CrtpPacket req = encode_version_request(VersionCommand::protocol_version);
  link->request(req, ExpectedReply::echoing(req, 1));
  radio.run_for(20ms);
  const auto results = link->take_results();
  REQUIRE(results.size() == 1);
  REQUIRE(results[0].outcome.has_value());
  CHECK(decode_protocol_version_reply(results[0].outcome.value().value()).value() == 12);
}

TEST_CASE("polling: an idle link polls with 0xFF every poll_period, and at once for replies") {
  SimSwarm s;
  auto& radio = s.add_dongle(kCr2, "CR2A");
  s.add_drone("cf1", kCf1);
  auto cfg = SimSwarm::link_config("cf1", kCf1);
  cfg.echo_period = Nanos(0);
  auto link = s.add_link(radio, cfg);
  s.connect();
  s.run_until(1000ms);
  auto recs = s.records_of("cf1");
  // The probe, then polls only, 10 ms apart (the first at once).
  REQUIRE(recs.size() >= 2);
  const double expected = 1.0 + (1.0 - recs[0].t) / 0.010;
  CHECK(static_cast<double>(recs.size()) >= expected - 1.0);
  CHECK(static_cast<double>(recs.size()) <= expected + 1.0);
  for (std::size_t i = 1; i < recs.size(); ++i) {
    CHECK(recs[i].tx.size() == 1);
    CHECK((recs[i].tx[0] & 0xF3) == 0xF3);
  }
  for (std::size_t i = 2; i < recs.size(); ++i) {
    CHECK(recs[i].t - recs[i - 1].t == doctest::Approx(0.010).epsilon(1e-4).scale(0));
  }
  CHECK(link->stats().window.null_fraction == doctest::Approx(1.0));
  CHECK(link->stats().window.congestion == doctest::Approx(0.0));

  // A request: polls follow at once until the reply is in.
  const CrtpPacket req = encode_param_read_request(0);
  link->request(req, ExpectedReply::echoing(req, 2));
  const double t0 = to_seconds(s.clock.now());
  s.run_for(20ms);
  recs = s.records_of("cf1");
  std::vector<CaptureRecord> after;
  for (const auto& r : recs) {
    if (r.t >= t0) after.push_back(r);
  }
  REQUIRE(after.size() >= 3);
  CHECK(after[0].tx.size() == 3);          // 2:1 [00 00]
  CHECK(after[1].t - after[0].t < 0.001);  // polled at once: the reply rides on this ack
  CHECK(to_hex(after[1].rx).substr(2) == "00000002");  // id 0, status 0, estimator 2 (EKF)
}

TEST_CASE("downlink dispatch: replies to their request, log data to the queue") {
  SimSwarm s;
  auto& radio = s.add_dongle(kCr2, "CR2A");
  s.add_drone("cf1", kCf1);
  auto link = s.add_link(radio, "cf1", kCf1);
  s.connect();

  const CrtpPacket read = encode_param_read_request(0);
  const RequestId read_id = link->request(read, ExpectedReply::echoing(read, 2));
  const std::array<LogBlockEntry, 1> entries{LogBlockEntry{0, LogType::float32, LogType::float32}};
  const CrtpPacket create = encode_log_create_block(1, entries).value();
  const RequestId create_id = link->request(create, ExpectedReply::echoing(create, 2));
  const CrtpPacket start = encode_log_start_block(1, 1);  // every 10 ms
  const RequestId start_id = link->request(start, ExpectedReply::echoing(start, 2));
  s.run_for(30ms);

  auto results = link->take_results();
  REQUIRE(results.size() == 3);
  std::sort(results.begin(), results.end(), [](auto& a, auto& b) { return a.id < b.id; });
  CHECK(results[0].id == read_id);
  CHECK(results[1].id == create_id);
  CHECK(results[2].id == start_id);
  for (const auto& r : results) {
    REQUIRE(r.outcome.has_value());
    CHECK(r.attempts == 1);
  }
  const auto read_reply = decode_param_read_reply(**results[0].outcome).value();
  CHECK(read_reply.id == 0);
  CHECK(read_reply.status == 0);
  CHECK(to_hex(read_reply.value.span()) == "02");
  CHECK(decode_log_control_reply(**results[1].outcome).value() ==
        LogControlReply{LogControlCommand::create_block, 1, 0});
  CHECK(decode_log_control_reply(**results[2].outcome).value() ==
        LogControlReply{LogControlCommand::start_block, 1, 0});

  s.run_for(200ms);
  int log_packets = 0;
  for (const auto& d : link->take_downlink()) {
    REQUIRE(d.packet.port() == Port::log);
    CHECK(d.packet.channel() == kLogDataChannel);
    const auto data = decode_log_data(d.packet).value();
    CHECK(data.block_id == 1);
    CHECK(data.values.size() == 4);
    ++log_packets;
  }
  CHECK(log_packets >= 19);  // 100 Hz for 200 ms (+ the 30 ms before)
  CHECK(log_packets <= 24);
  CHECK(link->stats().counters.downlink >= static_cast<std::uint64_t>(log_packets + 3));
}

TEST_CASE("requests: retried after the timeout, failed after the last attempt") {
  SimSwarm s;
  auto& radio = s.add_dongle(kCr2, "CR2A");
  auto& cf = s.add_drone("cf1", kCf1);
  auto link = s.add_link(radio, "cf1", kCf1);
  s.connect();

  SUBCASE("dead for 250 ms: the second attempt gets the reply") {
    cf.set_dead(true);
    const Nanos t0 = s.clock.now();
    const CrtpPacket req = encode_version_request(VersionCommand::protocol_version);
    const RequestId id = link->request(req, ExpectedReply::echoing(req, 1), {200ms, 3});
    s.run_until(t0 + 250ms);
    CHECK(link->take_results().empty());
    cf.set_dead(false);
    s.run_until(t0 + 600ms);
    const auto results = link->take_results();
    REQUIRE(results.size() == 1);
    CHECK(results[0].id == id);
    CHECK(results[0].attempts == 2);
    REQUIRE(results[0].outcome.has_value());
    CHECK(decode_protocol_version_reply(**results[0].outcome).value() == 12);
    CHECK(results[0].finished > t0 + 250ms);
    CHECK(results[0].finished < t0 + 350ms);
    CHECK(link->stats().counters.request_retries == 1);
  }

  SUBCASE("never answered: timed_out after attempts x timeout, each attempt on air") {
    // A write to a read-only parameter is acked but never answered.
    const CrtpPacket write = encode_param_write(9, ParamValue{std::uint32_t{1}});
    const Nanos t0 = s.clock.now();
    const RequestId id = link->request(write, ExpectedReply::echoing(write, 2), {100ms, 3});
    s.run_until(t0 + 299ms);
    CHECK(link->take_results().empty());
    s.run_until(t0 + 320ms);
    const auto results = link->take_results();
    REQUIRE(results.size() == 1);
    CHECK(results[0].id == id);
    CHECK(results[0].attempts == 3);
    REQUIRE(!results[0].outcome.has_value());
    CHECK(results[0].outcome.error() == RequestError::timed_out);
    CHECK(results[0].finished >= t0 + 300ms);
    CHECK(results[0].finished < t0 + 302ms);
    int on_air = 0;
    for (const auto& r : s.records_of("cf1")) {
      if (r.tx.size() == write.to_wire().size() && (r.tx[0] & 0xF3) == write.header() &&
          std::equal(r.tx.begin() + 1, r.tx.end(), write.payload().begin())) {
        CHECK(r.acked);
        ++on_air;
      }
    }
    CHECK(on_air == 3);
    CHECK(link->stats().counters.requests_failed == 1);
  }

  SUBCASE("a command without reply completes when acked") {
    const RequestId id = link->command(encode_notify_setpoints_stop());
    s.run_for(2ms);
    const auto results = link->take_results();
    REQUIRE(results.size() == 1);
    CHECK(results[0].id == id);
    CHECK(results[0].attempts == 1);
    REQUIRE(results[0].outcome.has_value());
    CHECK(!results[0].outcome.value().has_value());
  }

  SUBCASE("removing the link fails its requests") {
    cf.set_dead(true);
    const CrtpPacket req = encode_version_request(VersionCommand::protocol_version);
    link->request(req, ExpectedReply::echoing(req, 1));
    s.run_for(10ms);
    radio.remove_link(link->id());
    const auto results = link->take_results();
    REQUIRE(results.size() == 1);
    CHECK(results[0].outcome.error() == RequestError::link_removed);
    CHECK(radio.links().empty());
  }
}

TEST_CASE("echo latency: 15:0 with a timestamp every echo_period, percentiles of the replies") {
  SimSwarm s;
  auto& radio = s.add_dongle(kCr2, "CR2A");
  auto& cf = s.add_drone("cf1", kCf1);
  auto link = s.add_link(radio, "cf1", kCf1);
  s.connect();
  const Nanos t0 = s.clock.now();
  s.run_until(t0 + 1005ms);
  auto st = link->stats();
  CHECK(st.counters.echoes_sent == 11);  // at once, then every 100 ms
  CHECK(st.counters.echoes_received == 11);
  CHECK(st.latency.samples == 11);
  // Echo out (0.7 ms), the reply on the next poll right after (0.7 ms).
  CHECK(to_seconds(st.latency.p50) == doctest::Approx(0.0014).epsilon(0.01).scale(0));
  CHECK(st.latency.max >= st.latency.p95);
  CHECK(st.latency.p95 >= st.latency.p50);

  cf.set_extra_latency(4ms);  // every exchange to it 4 ms longer
  s.run_until(t0 + 3005ms);
  st = link->stats();
  CHECK(to_seconds(st.latency.p50) == doctest::Approx(0.0094).epsilon(0.01).scale(0));
  CHECK(link->take_downlink().empty());  // our echoes never reach the downlink queue
}

TEST_CASE("setpoint mailbox: the latest wins, a stale one is never sent") {
  SimSwarm s;
  auto& radio = s.add_dongle(kCr2, "CR2A");
  auto& cf = s.add_drone("cf1", kCf1);
  auto link = s.add_link(radio, "cf1", kCf1);
  s.connect();

  SUBCASE("latest wins") {
    link->post_setpoint(numbered_setpoint(1));
    link->post_setpoint(numbered_setpoint(2));
    s.run_for(5ms);
    std::vector<double> on_air;
    for (const auto& r : s.records_of("cf1")) {
      if (auto n = setpoint_number(r.tx)) on_air.push_back(*n);
    }
    CHECK(on_air == std::vector<double>{2.0});
    CHECK(link->stats().counters.setpoints_superseded == 1);
  }

  SUBCASE("older than setpoint_max_age when its turn comes: dropped") {
    link->post_setpoint(numbered_setpoint(1), s.clock.now() - 150ms);
    s.run_for(5ms);
    for (const auto& r : s.records_of("cf1")) CHECK(!setpoint_number(r.tx));
    CHECK(link->stats().counters.setpoints_stale == 1);
  }

  SUBCASE("a dead drone: retransmissions stop carrying a setpoint once it is stale") {
    cf.set_dead(true);
    const Nanos t0 = s.clock.now();
    link->post_setpoint(numbered_setpoint(to_seconds(t0)));
    s.run_for(400ms);
    int carried = 0;
    for (const auto& r : s.records_of("cf1")) {
      const auto n = setpoint_number(r.tx);
      if (!n) continue;
      ++carried;
      CHECK(r.t - *n <= 0.100);  // never older than setpoint_max_age on air
    }
    CHECK(carried >= 2);
    CHECK(link->stats().counters.setpoints_stale == 1);
  }

  SUBCASE("streaming: every setpoint on air is the latest one and fresh") {
    cf.set_packet_loss(0.3, 0.3);
    for (int k = 0; k < 200; ++k) {
      const Nanos made = s.clock.now();
      link->post_setpoint(numbered_setpoint(to_seconds(made)), made);
      s.run_for(3ms);
    }
    int n_on_air = 0;
    for (const auto& r : s.records_of("cf1")) {
      if (auto n = setpoint_number(r.tx)) {
        ++n_on_air;
        CHECK(r.t >= *n - 1e-6);
        CHECK(r.t - *n <= 0.100);
      }
    }
    CHECK(n_on_air >= 200);
  }
}

namespace {
// A unicast external position whose x is its number (the pose mailbox's tests).
CrtpPacket numbered_pose(double number) {
  return encode_ext_position({{static_cast<float>(number), 0.0f, 1.0f}}).value();
}
std::optional<double> pose_number(std::span<const std::uint8_t> wire) {
  auto p = decode_packet(wire);
  if (!p || p->port() != Port::localization) return std::nullopt;
  auto m = decode_localization(*p);
  if (!m) return std::nullopt;
  const auto* e = std::get_if<ExtPosition>(&*m);
  if (!e) return std::nullopt;
  return e->position.x;
}
}  // namespace

TEST_CASE("pose mailbox: latest wins, never stale on air, shares the stream with setpoints") {
  SimSwarm s;
  auto& radio = s.add_dongle(kCr2, "CR2A");
  auto& cf = s.add_drone("cf1", kCf1);
  auto link = s.add_link(radio, "cf1", kCf1);
  s.connect();
  constexpr Nanos kMaxAge = 30ms;

  SUBCASE("latest wins, and the drone gets it") {
    link->post_pose(numbered_pose(1), s.clock.now(), kMaxAge);
    link->post_pose(numbered_pose(2), s.clock.now(), kMaxAge);
    s.run_for(5ms);
    std::vector<double> on_air;
    for (const auto& r : s.records_of("cf1")) {
      if (auto n = pose_number(r.tx)) on_air.push_back(*n);
    }
    CHECK(on_air == std::vector<double>{2.0});
    const auto c = link->stats().counters;
    CHECK(c.poses_superseded == 1);
    CHECK(c.poses_sent == 1);
    CHECK(c.poses_acked == 1);
    REQUIRE(cf.snapshot().external_position.has_value());
    CHECK(cf.snapshot().external_position->x() == doctest::Approx(2.0));
  }

  SUBCASE("older than its max age when its turn comes: dropped, never sent") {
    link->post_pose(numbered_pose(1), s.clock.now() - 40ms, kMaxAge);
    s.run_for(5ms);
    for (const auto& r : s.records_of("cf1")) CHECK(!pose_number(r.tx));
    CHECK(link->stats().counters.poses_stale == 1);
  }

  SUBCASE("100 Hz setpoints and 100 Hz poses at 30 % loss: both flow, fresh; requests too") {
    cf.set_packet_loss(0.3, 0.3);
    int completed = 0;
    for (int k = 0; k < 200; ++k) {  // 1 s
      const Nanos made = s.clock.now();
      link->post_setpoint(numbered_setpoint(to_seconds(made)), made);
      s.run_for(2500us);
      const Nanos exposed = s.clock.now() - 5ms;  // a mocap's latency
      link->post_pose(numbered_pose(to_seconds(exposed)), exposed, kMaxAge);
      if (k % 20 == 0) link->command(numbered_setpoint(-1.0));  // a request every 100 ms
      s.run_for(2500us);
      for (const auto& r : link->take_results()) completed += r.outcome.has_value() ? 1 : 0;
    }
    s.run_for(200ms);
    for (const auto& r : link->take_results()) completed += r.outcome.has_value() ? 1 : 0;
    int poses = 0, setpoints = 0;
    for (const auto& r : s.records_of("cf1")) {
      if (auto n = pose_number(r.tx)) {
        ++poses;
        CHECK(r.t - *n <= to_seconds(kMaxAge) + 1e-6);  // never staler than its max age
      }
      if (auto n = setpoint_number(r.tx); n && *n >= 0.0) ++setpoints;
    }
    // 200 of each were posted; the link sends each at most once per ack, 70 % of tries get
    // through, and the stream shares its slots: most of both go out.
    CHECK(poses >= 150);
    CHECK(setpoints >= 150);
    CHECK(completed == 10);  // every request completed: the two streams did not starve them
    const auto c = link->stats().counters;
    CHECK(c.poses_acked >= 100);
  }
}

TEST_CASE("health: DEGRADED and LOST at the thresholds, OK again when acks return") {
  SimSwarm s;
  auto& radio = s.add_dongle(kCr2, "CR2A");
  auto& cf = s.add_drone("cf1", kCf1);
  auto cfg = SimSwarm::link_config("cf1", kCf1);
  cfg.health = {50ms, 200ms};
  auto link = s.add_link(radio, cfg);
  s.connect();
  s.run_until(100ms);
  CHECK(radio.take_link_events().empty());
  CHECK(link->health() == LinkHealth::ok);

  cf.set_dead(true);
  s.run_until(400ms);
  double last_ack = 0;
  for (const auto& r : s.records_of("cf1")) {
    if (r.acked) last_ack = r.t + r.dt;
  }
  REQUIRE(last_ack > 0.085);
  auto events = radio.take_link_events();
  REQUIRE(events.size() == 2);
  CHECK(events[0].link_name == "cf1");
  CHECK(events[0].from == LinkHealth::ok);
  CHECK(events[0].to == LinkHealth::degraded);
  CHECK(to_seconds(events[0].t) >= last_ack + 0.050 - 1e-6);
  CHECK(to_seconds(events[0].t) <= last_ack + 0.050 + 0.003);
  CHECK(events[0].reason.substr(0, 11) == "no ack for ");
  CHECK(events[1].to == LinkHealth::lost);
  CHECK(to_seconds(events[1].t) >= last_ack + 0.200 - 1e-6);
  CHECK(to_seconds(events[1].t) <= last_ack + 0.200 + 0.003);
  CHECK(link->health() == LinkHealth::lost);
  CHECK(link->stats().since_last_ack >= 290ms);

  // Still probed while LOST, and OK at the first ack after it comes back.
  const auto probes_before = radio.stats().probes;
  s.run_until(1000ms);
  CHECK(radio.stats().probes > probes_before + 5);
  cf.set_dead(false);
  s.run_until(1100ms);
  events = radio.take_link_events();
  REQUIRE(events.size() == 1);
  CHECK(events[0].from == LinkHealth::lost);
  CHECK(events[0].to == LinkHealth::ok);
  CHECK(events[0].reason == "acks resumed");
  CHECK(to_seconds(events[0].t) < 1.0 + 0.060);  // within one probe of the revival
  // Back from LOST, the handshake is made again (the drone may have rebooted).
  int probes = 0;
  for (const auto& r : s.records_of("cf1")) probes += is_probe(r) ? 1 : 0;
  CHECK(probes == 2);
  CHECK(link->safelink() == SafelinkState::active);
}

TEST_CASE("signal: a 2.0 from 5.3 measures every ack; every dongle has the power detector") {
  // The mock's 2.0 (5.4) answers in inline mode 2 with the ack's RSSI, and sets the
  // power-detector bit above -64 dBm (legacy_usb.c); the PA has the bit only (nRF24 RPD).
  SimSwarm s;
  auto& cr2 = s.add_dongle(kCr2, "CR2A");
  auto& pa = s.add_dongle(kPa, "PA1");
  auto& cf1 = s.add_drone("cf1", kCf1);
  auto& cf2 = s.add_drone("cf2", 0xE7E7E7E702);
  auto on_cr2 = s.add_link(cr2, "cf1", kCf1);
  auto on_pa = s.add_link(pa, "cf2", 0xE7E7E7E702);
  s.connect();
  s.run_for(1s);
  auto w = on_cr2->stats().window;
  REQUIRE(w.rssi_dbm.has_value());
  CHECK(*w.rssi_dbm == doctest::Approx(-40.0));  // the simulated drones' default signal
  CHECK(*w.power_detector_rate == doctest::Approx(1.0));
  w = on_pa->stats().window;
  CHECK_FALSE(w.rssi_dbm.has_value());
  CHECK(*w.power_detector_rate == doctest::Approx(1.0));

  // Weaker than -64 dBm: the bit goes, the 2.0 reports the value; a second later the
  // window holds only the new signal.
  cf1.set_signal(-71);
  cf2.set_signal(-71);
  s.run_for(300ms);
  w = on_cr2->stats().window;
  REQUIRE(w.rssi_dbm.has_value());
  CHECK(*w.rssi_dbm < -47.0);  // part old (-40), part new (-71)
  CHECK(*w.rssi_dbm > -71.0);
  s.run_for(1100ms);
  w = on_cr2->stats().window;
  CHECK(*w.rssi_dbm == doctest::Approx(-71.0));
  CHECK(*w.power_detector_rate == doctest::Approx(0.0));
  CHECK(w.ack_rate == doctest::Approx(1.0));  // a weak signal alone loses nothing here
  CHECK(on_pa->stats().window.power_detector_rate.value() == doctest::Approx(0.0));
}

TEST_CASE("health: a reboot is survived (silent 1.5 s, safelink made again)") {
  SimSwarm s;
  auto& radio = s.add_dongle(kCr2, "CR2A");
  auto& cf = s.add_drone("cf1", kCf1);
  auto link = s.add_link(radio, "cf1", kCf1);
  s.connect();
  s.run_until(100ms);
  cf.reboot();
  for (int k = 0; k < 300; ++k) {
    link->post_setpoint(numbered_setpoint(k));
    s.run_for(10ms);
  }
  const auto events = radio.take_link_events();
  REQUIRE(events.size() == 3);
  CHECK(events[1].to == LinkHealth::lost);
  CHECK(events[2].to == LinkHealth::ok);
  CHECK(cf.snapshot().safelink);
  CHECK(cf.snapshot().boots == 2);
  const BitCheck bits = check_safelink_bits(s.records_of("cf1"));
  CHECK_MESSAGE(bits.wrong == 0, bits.first_error);
  // After the reboot the firmware gets setpoints again.
  int after = 0;
  for (const auto& p : cf.received()) {
    if (setpoint_number(p.bytes.span()) && p.t > 1700ms) ++after;
  }
  CHECK(after > 100);
}

TEST_CASE("link config: from a URI, and validated") {
  const RadioUri uri = parse_uri("radio://0/90/1M/E7E7E7E70A?safelink=0&autoping=0").value();
  const LinkConfig c = link_config_from_uri(uri, "cf10");
  CHECK(c.name == "cf10");
  CHECK(c.target == RadioTarget{90, DataRate::rate_1m, 0xE7E7E7E70A});
  CHECK(!c.safelink);
  CHECK(!c.autoping);
  CHECK(validate(c).empty());

  LinkConfig bad = c;
  bad.health = {500ms, 100ms};
  CHECK(validate(bad) == "health thresholds must satisfy 0 < degraded < lost");
  bad = c;
  bad.target.address = kBroadcastAddress;
  CHECK(validate(bad) == "the broadcast address is not a link");
  bad = c;
  bad.name.clear();
  CHECK(validate(bad) == "link name is empty");
}

TEST_CASE("expected replies match port, channel and leading bytes") {
  const CrtpPacket read = encode_param_read_request(0x0102);
  const ExpectedReply e = ExpectedReply::echoing(read, 2);
  const auto one = *SmallBytes<8>::from(std::array<std::uint8_t, 1>{7});
  CHECK(e.matches(encode_param_read_reply({0x0102, 0, one}).value()));
  CHECK(!e.matches(encode_param_read_reply({0x0103, 0, one}).value()));
  CHECK(!e.matches(CrtpPacket::make(Port::param, 2, read.payload()).value()));
  const std::array<std::uint8_t, 1> prefix{0x81};
  const ExpectedReply arm = ExpectedReply::on(Port::supervisor, 1, prefix);
  CHECK(arm.matches(
      CrtpPacket::make(Port::supervisor, 1, std::array<std::uint8_t, 3>{0x81, 1, 1}).value()));
  CHECK(!arm.matches(
      CrtpPacket::make(Port::supervisor, 1, std::array<std::uint8_t, 2>{0x82, 1}).value()));
}

}  // namespace
}  // namespace flockd::crtp::test
