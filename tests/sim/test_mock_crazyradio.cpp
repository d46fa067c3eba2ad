// The mock Crazyradio at the UsbDevice seam: vendor requests per firmware, legacy and
// inline bulk exchanges byte by byte, broadcasts, the timing model on a simulated clock,
// faults, and the mock USB backend's hotplug events.

#include <doctest/doctest.h>

#include <array>
#include <functional>
#include <string>
#include <thread>
#include <vector>

#include "crtp/crazyradio.hpp"
#include "crtp/localization_codec.hpp"
#include "crtp/platform_codec.hpp"
#include "crtp/setpoint_codec.hpp"
#include "sim/mock_crazyradio.hpp"
#include "sim_test_support.hpp"

namespace {

using namespace flockd;
using namespace flockd::crtp;
using namespace flockd::sim;
using namespace flockd::sim::test;

constexpr std::uint16_t kPa = 0x9955;
constexpr std::uint16_t kPaOld = 0x0053;
constexpr std::uint16_t kCr2Early = 0x0302;
constexpr std::uint16_t kCr2v50 = 0x0500;
constexpr std::uint16_t kCr2 = 0x0504;
constexpr UsbTimeout kControlTimeout{1000};
constexpr UsbTimeout kInTimeout{10};
const Bytes kCf1Address = bytes({0xE7, 0xE7, 0xE7, 0xE7, 0x01});
const Bytes kBroadcast = bytes({0xFF, 0xE7, 0xE7, 0xE7, 0xE7});
const Bytes kNull = bytes({0xFF});

// Vendor requests as the firmware numbers them (crazyflie-protocol.md 1.3).
constexpr std::uint8_t kChannel = 0x01, kAddress = 0x02, kRate = 0x03, kPower = 0x04, kArd = 0x05,
                       kArc = 0x06, kAck = 0x10, kCarrier = 0x20, kScan = 0x21, kMode = 0x22,
                       kInline = 0x23, kRadioMode = 0x24, kLossSim = 0x30, kBootloader = 0xFF;

template <class R>
UsbError error_of(const R& r) {
  REQUIRE_FALSE(r.has_value());
  return r.error();
}

struct Rig {
  SimulatedClock clock;
  RadioMedium air{clock};
  MockCrazyradio radio;
  explicit Rig(std::uint16_t bcd) : radio(bcd, "MOCK" + std::to_string(bcd), &air, clock) {}

  Result<void, UsbError> vendor(std::uint8_t request, std::uint16_t value, const Bytes& data = {},
                                std::uint16_t index = 0) {
    return radio.control_out(request, value, index, data, kControlTimeout);
  }
  void tune(int channel, const Bytes& address) {
    REQUIRE(vendor(kChannel, static_cast<std::uint16_t>(channel)).has_value());
    REQUIRE(vendor(kAddress, 0, address).has_value());
  }
  void out(const Bytes& data) {
    const auto r = radio.bulk_out(kCrazyradioBulkOut, data, UsbTimeout(100));
    REQUIRE(r.has_value());
    REQUIRE(*r == data.size());
  }
  Result<std::size_t, UsbError> in(std::array<std::uint8_t, 64>& buf, UsbTimeout t = kInTimeout) {
    return radio.bulk_in(kCrazyradioBulkIn, buf, t);
  }
  Bytes read(UsbTimeout t = kInTimeout) {
    std::array<std::uint8_t, 64> buf{};
    const auto n = in(buf, t);
    REQUIRE_MESSAGE(n.has_value(), "IN failed: ", to_string(n.error()));
    return Bytes(buf.begin(), buf.begin() + static_cast<std::ptrdiff_t>(*n));
  }
  Bytes exchange(const Bytes& data) {
    out(data);
    return read();
  }
};

CrtpPacket position(float x, float y, float z) {
  return encode_position_setpoint({{x, y, z}, 0.0f}).value();
}

Bytes inline_out(std::uint8_t rate_ack, std::uint8_t channel, const Bytes& address,
                 const Bytes& payload) {
  Bytes b = cat(bytes({static_cast<int>(8 + payload.size()), rate_ack, channel}), address, payload);
  return b;
}

}  // namespace

TEST_CASE("vendor requests: what each firmware accepts and what it stalls") {
  struct Row {
    const char* legend;
    std::uint8_t request;
    std::uint16_t value;
    Bytes data;
    const char* expect;  // per model PA 99.55, PA 0.53, CR2 3.2, CR2 5.0, CR2 5.4: a/s(tall)
  };
  const std::vector<Row> rows = {
      {"SET_RADIO_CHANNEL 80", kChannel, 80, {}, "aaaaa"},
      {"SET_RADIO_CHANNEL 120", kChannel, 120, {}, "aaaaa"},
      {"SET_RADIO_ADDRESS, 5 bytes", kAddress, 0, kCf1Address, "aaaaa"},
      {"SET_RADIO_ADDRESS, 3 bytes (PA: 3..5; CR2 ignores)", kAddress, 0, bytes({1, 2, 3}),
       "aaaaa"},
      {"SET_RADIO_ADDRESS, 6 bytes", kAddress, 0, bytes({1, 2, 3, 4, 5, 6}), "ssaaa"},
      {"SET_RADIO_ADDRESS, 2 bytes", kAddress, 0, bytes({1, 2}), "ssaaa"},
      {"SET_DATA_RATE 250K", kRate, 0, {}, "aaaaa"},
      {"SET_DATA_RATE 3 (ignored)", kRate, 3, {}, "aaaaa"},
      {"SET_RADIO_POWER 3", kPower, 3, {}, "aaaaa"},
      {"SET_RADIO_ARD 0xA0", kArd, 0xA0, {}, "aaaaa"},
      {"SET_RADIO_ARC 3", kArc, 3, {}, "aaaaa"},
      {"ACK_ENABLE 0", kAck, 0, {}, "aaaaa"},
      {"SET_CONT_CARRIER 0", kCarrier, 0, {}, "aaaaa"},
      {"START_SCAN_CHANNELS without a probe packet", kScan, 0, {}, "ssaaa"},
      {"SET_MODE 0", kMode, 0, {}, "asaaa"},
      {"SET_INLINE_MODE 0", kInline, 0, {}, "ssssa"},
      {"SET_INLINE_MODE 1", kInline, 1, {}, "ssssa"},
      {"SET_INLINE_MODE 2 (RSSI, >= 5.3)", kInline, 2, {}, "ssssa"},
      {"SET_INLINE_MODE 3", kInline, 3, {}, "sssss"},
      {"SET_RADIO_MODE 0 (>= 5.4)", kRadioMode, 0, {}, "ssssa"},
      {"SET_RADIO_MODE 2", kRadioMode, 2, {}, "sssss"},
      {"SET_PACKET_LOSS_SIMULATION (>= 5.0)", kLossSim, 0, bytes({10, 0}), "sssaa"},
      {"unknown request 0x42", 0x42, 0, {}, "sssss"},
  };
  const std::array<std::uint16_t, 5> models = {kPa, kPaOld, kCr2Early, kCr2v50, kCr2};
  const std::array<const char*, 5> names = {"PA 99.55", "PA 0.53", "CR2 3.2", "CR2 5.0", "CR2 5.4"};
  for (const auto& row : rows) {
    for (std::size_t m = 0; m < models.size(); ++m) {
      Rig rig(models[m]);
      const auto r = rig.vendor(row.request, row.value, row.data);
      const char got = r.has_value() ? 'a' : (r.error() == UsbError::pipe ? 's' : '?');
      CHECK_MESSAGE(got == row.expect[m], row.legend, " on ", names[m]);
    }
  }
  // Device-to-host: only GET_SCAN_CHANNELS.
  for (auto bcd : models) {
    Rig rig(bcd);
    std::array<std::uint8_t, 64> buf{};
    CHECK(rig.radio.control_in(kScan, 0, 0, buf, kControlTimeout).has_value());
    CHECK(error_of(rig.radio.control_in(kChannel, 0, 0, buf, kControlTimeout)) == UsbError::pipe);
  }
}

TEST_CASE("vendor requests: the settings each firmware keeps") {
  SUBCASE("power-on defaults") {
    CHECK(Rig(kPa).radio.settings().channel == 2);
    CHECK(Rig(kCr2).radio.settings().channel == 42);
    CHECK(Rig(kCr2).radio.settings().address_value() == 0xE7E7E7E7E7);
  }
  SUBCASE("PA: channel above 125 ignored, short address keeps the old tail, power masked") {
    Rig rig(kPa);
    REQUIRE(rig.vendor(kChannel, 126).has_value());
    CHECK(rig.radio.settings().channel == 2);
    REQUIRE(rig.vendor(kAddress, 0, kCf1Address).has_value());
    REQUIRE(rig.vendor(kAddress, 0, bytes({0x11, 0x22, 0x33})).has_value());
    CHECK(rig.radio.settings().address_value() == 0x112233E701);
    REQUIRE(rig.vendor(kPower, 5).has_value());
    CHECK(rig.radio.settings().power == 1);
  }
  SUBCASE("CR2: channel above 100 stored, wrong-length address ignored, power clamped") {
    Rig rig(kCr2);
    REQUIRE(rig.vendor(kChannel, 120).has_value());
    CHECK(rig.radio.settings().channel == 120);
    REQUIRE(rig.vendor(kAddress, 0, bytes({0x11, 0x22, 0x33})).has_value());
    CHECK(rig.radio.settings().address_value() == 0xE7E7E7E7E7);
    REQUIRE(rig.vendor(kPower, 5).has_value());
    CHECK(rig.radio.settings().power == 3);
    REQUIRE(rig.vendor(kLossSim, 0, bytes({30, 150})).has_value());
    CHECK(rig.radio.settings().packet_loss_percent == 30);
    CHECK(rig.radio.settings().ack_loss_percent == 100);
  }
  SUBCASE("channel > 100 and 250K: stored on CR2 but nothing is sent (0x00)") {
    for (auto bcd : {kPa, kCr2}) {
      Rig rig(bcd);
      auto& cf = rig.air.add(cf_config("cf", kCf1, 120));
      rig.tune(120, kCf1Address);
      const Bytes answer = rig.exchange(kNull);
      if (bcd == kPa) {
        CHECK(answer == bytes({0x03, 0xF3}));
        CHECK(cf.snapshot().counters.unicast_heard == 1);
      } else {
        CHECK(answer == bytes({0x00}));
        CHECK(cf.snapshot().counters.unicast_heard == 0);
      }
    }
    for (auto bcd : {kPa, kCr2}) {
      Rig rig(bcd);
      rig.air.add(cf_config("cf", kCf1, 80, DataRate::rate_250k));
      rig.tune(80, kCf1Address);
      REQUIRE(rig.vendor(kRate, 0).has_value());
      CHECK(rig.exchange(kNull) == (bcd == kPa ? bytes({0x03, 0xF3}) : bytes({0x00})));
    }
  }
  SUBCASE("LAUNCH_BOOTLOADER is acked, then the dongle is gone") {
    Rig rig(kCr2);
    CHECK(rig.vendor(kBootloader, 0).has_value());
    CHECK(error_of(rig.vendor(kChannel, 80)) == UsbError::no_device);
  }
}

TEST_CASE("legacy exchange: status byte, ack payload, the single 0x00 on no ack") {
  for (auto bcd : {kPa, kCr2}) {
    CAPTURE(bcd);
    Rig rig(bcd);
    auto& cf = rig.air.add(cf_config("cf1", kCf1));
    auto weak_config = cf_config("weak", 0xE7E7E7E702);
    weak_config.rssi_dbm = -70;
    rig.air.add(weak_config);
    rig.tune(80, kCf1Address);
    // Acked (bit 0), strong signal (bit 1), no retry; empty acks alternate without safelink.
    CHECK(rig.exchange(kNull) == bytes({0x03, 0xF3}));
    CHECK(rig.exchange(kNull) == bytes({0x03, 0xF7}));
    // A reply rides the ack after the request's.
    CHECK(rig.exchange(wire_of(encode_version_request(VersionCommand::protocol_version))) ==
          bytes({0x03, 0xF3}));
    CHECK(rig.exchange(kNull) == bytes({0x03, 0xD1, 0x00, 0x0C, 0x00, 0x00, 0x00}));
    // Weaker than -64 dBm: no power-detector bit.
    rig.tune(80, bytes({0xE7, 0xE7, 0xE7, 0xE7, 0x02}));
    CHECK(rig.exchange(kNull) == bytes({0x01, 0xF3}));
    // Nobody there.
    rig.tune(80, bytes({0xE7, 0xE7, 0xE7, 0xE7, 0x7F}));
    CHECK(rig.exchange(kNull) == bytes({0x00}));
    CHECK(cf.snapshot().counters.forwarded == 4);
  }
}

TEST_CASE("legacy exchange: retransmissions are counted in bits 4-7") {
  Rig rig(kCr2);
  auto& cf = rig.air.add(cf_config("cf1", kCf1));
  cf.set_packet_loss(0.4, 0.2);
  rig.tune(80, kCf1Address);
  int retried = 0, lost = 0;
  for (int i = 0; i < 100; ++i) {
    const auto before = cf.snapshot().counters;
    const Bytes answer = rig.exchange(kNull);
    const auto after = cf.snapshot().counters;
    const auto losses =
        (after.uplink_lost - before.uplink_lost) + (after.downlink_lost - before.downlink_lost);
    REQUIRE_FALSE(answer.empty());
    if (answer.size() == 1) {
      CHECK(answer[0] == 0x00);
      CHECK(losses == 4);  // ARC 3: four attempts
      ++lost;
    } else {
      CHECK((answer[0] & 0x01) == 0x01);
      CHECK((answer[0] >> 4) == static_cast<int>(losses));
      if (losses > 0) ++retried;
    }
  }
  CHECK(retried > 20);
  CHECK(lost > 0);
  CHECK(rig.radio.counters().not_acked == static_cast<std::uint64_t>(lost));
}

TEST_CASE("legacy exchange: with ack disabled nothing comes back and the IN times out") {
  Rig rig(kCr2);
  auto& cf = rig.air.add(cf_config("cf1", kCf1));
  rig.tune(80, kCf1Address);
  REQUIRE(rig.vendor(kAck, 0).has_value());
  const Nanos t0 = rig.clock.now();
  rig.out(kNull);
  std::array<std::uint8_t, 64> buf{};
  CHECK(error_of(rig.in(buf, kInTimeout)) == UsbError::timeout);
  CHECK(rig.clock.now() - t0 == 350us + 10ms);
  CHECK(cf.snapshot().counters.forwarded == 1);  // its own address: heard, ack ignored
}

TEST_CASE("broadcast: two equal halves in one transfer reach every Crazyflie on the channel") {
  const std::array<PackedPosition, 3> first = {
      {{0x01, {1.0f, 2.0f, 3.0f}}, {0x02, {4.0f, 5.0f, 6.0f}}, {0x09, {0.0f, 0.0f, 0.0f}}}};
  const std::array<PackedPosition, 3> second = {
      {{0x01, {1.5f, 2.0f, 3.0f}}, {0x02, {4.5f, 5.0f, 6.0f}}, {0x09, {0.0f, 0.0f, 0.0f}}}};
  const Bytes p1 = wire_of(encode_packed_positions(first).value());
  const Bytes p2 = wire_of(encode_packed_positions(second).value());
  REQUIRE(p1.size() == 22);
  const Bytes both = cat(p1, p2);

  struct Row {
    std::uint16_t bcd;
    std::vector<Bytes> expect;  // what each Crazyflie on the channel receives
  };
  const std::vector<Row> rows = {
      {kPa, {p1, p2}},
      {kCr2, {p1, p2}},
      {kPaOld, {Bytes(both.begin(), both.begin() + 32)}},  // no split: the first 32 bytes
      {kCr2Early, {p1, p1, p1, p1, p2, p2, p2, p2}},       // ARC+1 copies of each
  };
  for (const auto& row : rows) {
    CAPTURE(row.bcd);
    Rig rig(row.bcd);
    auto& a = rig.air.add(cf_config("a", 0xE7E7E7E701));
    auto& b = rig.air.add(cf_config("b", 0xE7E7E7E702));
    auto& other_channel = rig.air.add(cf_config("c", 0xE7E7E7E703, 90));
    auto& other_rate = rig.air.add(cf_config("d", 0xE7E7E7E704, 80, DataRate::rate_1m));
    rig.tune(80, kBroadcast);
    REQUIRE(rig.vendor(kAck, 0).has_value());
    rig.out(both);
    std::array<std::uint8_t, 64> buf{};
    CHECK(error_of(rig.in(buf)) == UsbError::timeout);
    for (auto* cf : {&a, &b}) {
      const auto got = cf->received();
      REQUIRE(got.size() == row.expect.size());
      for (std::size_t i = 0; i < got.size(); ++i) {
        CHECK(got[i].broadcast);
        CHECK(to_bytes(got[i].bytes.span()) == row.expect[i]);
      }
      CHECK(cf->snapshot().counters.forwarded == 0);  // nothing on its own address
    }
    CHECK(other_channel.received().empty());
    CHECK(other_rate.received().empty());
    if (row.bcd == kPa || row.bcd == kCr2) {
      // Each drone takes its own item of the packed positions.
      CHECK(a.snapshot().external_position.value().isApprox(Eigen::Vector3d(1.5, 2.0, 3.0)));
      CHECK(b.snapshot().external_position.value().isApprox(Eigen::Vector3d(4.5, 5.0, 6.0)));
    }
  }
}

TEST_CASE("inline mode (CR2 5.4): the settings travel with the packet, an answer always") {
  Rig rig(kCr2);
  auto& cf = rig.air.add(cf_config("cf1", kCf1));
  REQUIRE(rig.vendor(kInline, 1).has_value());
  // [len 9, 2M | ack, channel 80, address, payload 0xFF] -> [len 3, acked + strong, 0xF3].
  CHECK(rig.exchange(inline_out(0x12, 80, kCf1Address, kNull)) == bytes({0x03, 0x03, 0xF3}));
  CHECK(rig.radio.settings().channel == 80);
  CHECK(rig.radio.settings().address_value() == kCf1);
  // Without ack: still an answer, status 0.
  CHECK(rig.exchange(inline_out(0x02, 80, kCf1Address, kNull)) == bytes({0x02, 0x00}));
  CHECK(cf.snapshot().counters.forwarded == 2);
  // Invalid settings (bit 2): channel above 100, 250K. Nothing sent.
  CHECK(rig.exchange(inline_out(0x12, 101, kCf1Address, kNull)) == bytes({0x02, 0x04}));
  CHECK(rig.exchange(inline_out(0x10, 80, kCf1Address, kNull)) == bytes({0x02, 0x04}));
  CHECK(cf.snapshot().counters.forwarded == 2);
  // Mode 2 adds the RSSI magnitude before the payload.
  REQUIRE(rig.vendor(kInline, 2).has_value());
  CHECK(rig.exchange(inline_out(0x12, 80, kCf1Address, kNull)) == bytes({0x04, 0x03, 40, 0xF3}));
  // SET_RADIO_CHANNEL leaves inline mode; the legacy protocol is back.
  REQUIRE(rig.vendor(kChannel, 80).has_value());
  CHECK(rig.radio.settings().inline_mode == 0);
  CHECK(rig.exchange(kNull) == bytes({0x03, 0xF7}));
}

TEST_CASE("scan: the channels on which a Crazyflie acked") {
  for (auto bcd : {kPa, kCr2}) {
    CAPTURE(bcd);
    Rig rig(bcd);
    rig.air.add(cf_config("a", 0xE7E7E7E7E7, 80));
    rig.air.add(cf_config("b", 0xE7E7E7E7E7, 81));
    REQUIRE(rig.vendor(kScan, 0, kNull, 100).has_value());
    std::array<std::uint8_t, 64> buf{};
    const auto n = rig.radio.control_in(kScan, 0, 0, buf, kControlTimeout);
    REQUIRE(n.has_value());
    // At 2M the PA steps by 2 channels.
    const Bytes expect = bcd == kPa ? bytes({80}) : bytes({80, 81});
    CHECK(Bytes(buf.begin(), buf.begin() + static_cast<std::ptrdiff_t>(*n)) == expect);
  }
}

TEST_CASE("scan: where each firmware leaves the radio, and a 2.0 scanning above 100") {
  std::array<std::uint8_t, 64> buf{};
  SUBCASE("PA: the channel setting is the last channel scanned (main.c radioSetChannel)") {
    Rig rig(kPa);
    rig.air.add(cf_config("a", 0xE7E7E7E7E7, 80));
    REQUIRE(rig.vendor(kChannel, 80).has_value());
    REQUIRE(rig.vendor(kScan, 10, kNull, 20).has_value());
    CHECK(rig.radio.settings().channel == 20);
    CHECK(rig.radio.tuned_channel() == 20);
    CHECK((rig.exchange(kNull).at(0) & 0x01) == 0);  // sent on 20: nobody there
  }
  SUBCASE("2.0: the stored channel stays, the radio stays tuned to the scan's last") {
    Rig rig(kCr2);
    rig.air.add(cf_config("a", 0xE7E7E7E7E7, 80));
    REQUIRE(rig.vendor(kChannel, 80).has_value());
    REQUIRE(rig.vendor(kScan, 10, kNull, 20).has_value());
    CHECK(rig.radio.settings().channel == 80);
    CHECK(rig.radio.tuned_channel() == 20);
    CHECK((rig.exchange(kNull).at(0) & 0x01) == 0);  // legacy packet on 20, not 80
    REQUIRE(rig.vendor(kChannel, 80).has_value());
    CHECK((rig.exchange(kNull).at(0) & 0x01) == 1);
  }
  SUBCASE("2.0: above 100 it keeps sending on 100, so a drone there acks every channel") {
    Rig rig(kCr2);
    rig.air.add(cf_config("a", 0xE7E7E7E7E7, 100));
    REQUIRE(rig.vendor(kScan, 98, kNull, 103).has_value());
    const auto n = rig.radio.control_in(kScan, 0, 0, buf, kControlTimeout);
    REQUIRE(n.has_value());
    CHECK(Bytes(buf.begin(), buf.begin() + static_cast<std::ptrdiff_t>(*n)) ==
          bytes({100, 101, 102, 103}));
  }
}

TEST_CASE("timing model: every transfer moves the simulated clock by its cost") {
  SUBCASE("control transfers: 2.5 ms on CR2, 1 ms on PA") {
    Rig cr2(kCr2);
    REQUIRE(cr2.vendor(kChannel, 80).has_value());
    CHECK(cr2.clock.now() == 2500us);
    Rig pa(kPa);
    REQUIRE(pa.vendor(kChannel, 80).has_value());
    CHECK(pa.clock.now() == 1ms);
  }
  SUBCASE("bulk OUT + IN: 0.7 ms acked, plus the ack wait per retry otherwise") {
    struct Row {
      std::uint16_t bcd;
      int rate, arc, ard;
      bool cf_there;
      Nanos expect;
    };
    const std::vector<Row> rows = {
        {kCr2, 2, 3, 0xA0, true, 700us},
        {kCr2, 2, 3, 0xA0, false, 700us + 3 * 500us},
        {kCr2, 2, 0, 0xA0, false, 700us},
        {kCr2, 2, 3, 0x0F, false, 700us + 3 * 500us},  // the 2.0 ignores ARD
        {kPa, 2, 3, 0xA0, false, 700us + 3 * 500us},   // 32 bytes at 2M: 500 us
        {kPa, 0, 3, 0xA0, false, 700us + 3 * 1500us},  // 32 bytes at 250K: 1500 us
        {kPa, 2, 3, 0x03, false, 700us + 3 * 1000us},  // (3 + 1) x 250 us
        {kPa, 2, 15, 0x00, false, 700us + 15 * 250us},
    };
    for (const auto& row : rows) {
      CAPTURE(row.bcd);
      CAPTURE(row.ard);
      Rig rig(row.bcd);
      if (row.cf_there) rig.air.add(cf_config("cf1", kCf1));
      rig.tune(80, kCf1Address);
      REQUIRE(rig.vendor(kRate, static_cast<std::uint16_t>(row.rate)).has_value());
      REQUIRE(rig.vendor(kArc, static_cast<std::uint16_t>(row.arc)).has_value());
      REQUIRE(rig.vendor(kArd, static_cast<std::uint16_t>(row.ard)).has_value());
      const Nanos t0 = rig.clock.now();
      rig.exchange(kNull);
      CHECK(rig.clock.now() - t0 == row.expect);
    }
  }
  SUBCASE("a late ack: the IN times out, the answer waits for the next read") {
    Rig rig(kCr2);
    auto& cf = rig.air.add(cf_config("cf1", kCf1));
    cf.set_extra_latency(5ms);
    rig.tune(80, kCf1Address);
    const Nanos t0 = rig.clock.now();
    rig.out(kNull);
    std::array<std::uint8_t, 64> buf{};
    CHECK(error_of(rig.in(buf, UsbTimeout(2))) == UsbError::timeout);
    CHECK(rig.clock.now() - t0 == 350us + 2ms);
    CHECK(rig.read() == bytes({0x03, 0xF3}));
    CHECK(rig.clock.now() - t0 == 350us + 5ms + 350us);
  }
}

TEST_CASE("faults: unplug, stall, pipe errors, scheduled, a dead Crazyflie") {
  Rig rig(kCr2);
  auto& cf = rig.air.add(cf_config("cf1", kCf1));
  rig.tune(80, kCf1Address);
  std::array<std::uint8_t, 64> buf{};
  SUBCASE("unplug: no_device at once until replug, which restores power-on settings") {
    rig.radio.unplug();
    const Nanos t0 = rig.clock.now();
    CHECK(error_of(rig.vendor(kChannel, 80)) == UsbError::no_device);
    CHECK(error_of(rig.radio.bulk_out(kCrazyradioBulkOut, kNull, UsbTimeout(100))) ==
          UsbError::no_device);
    CHECK(error_of(rig.in(buf)) == UsbError::no_device);
    CHECK(error_of(rig.radio.control_in(kScan, 0, 0, buf, kControlTimeout)) == UsbError::no_device);
    CHECK(rig.clock.now() == t0);
    rig.radio.replug();
    CHECK(rig.radio.settings().channel == 42);
    rig.tune(80, kCf1Address);
    CHECK(rig.exchange(kNull) == bytes({0x03, 0xF3}));
  }
  SUBCASE("stall: every transfer times out after its timeout") {
    rig.radio.set_stalled(true);
    Nanos t0 = rig.clock.now();
    CHECK(error_of(rig.vendor(kChannel, 80)) == UsbError::timeout);
    CHECK(rig.clock.now() - t0 == 1000ms);
    t0 = rig.clock.now();
    CHECK(error_of(rig.radio.bulk_out(kCrazyradioBulkOut, kNull, UsbTimeout(100))) ==
          UsbError::timeout);
    CHECK(error_of(rig.in(buf, kInTimeout)) == UsbError::timeout);
    CHECK(rig.clock.now() - t0 == 110ms);
    CHECK(cf.snapshot().counters.unicast_heard == 0);
    rig.radio.replug();  // what cures a hung dongle
    rig.tune(80, kCf1Address);
    CHECK(rig.exchange(kNull) == bytes({0x03, 0xF3}));
  }
  SUBCASE("pipe errors: the next N transfers, then normal") {
    rig.radio.fail_next_with_pipe(2);
    CHECK(error_of(rig.vendor(kChannel, 80)) == UsbError::pipe);
    CHECK(error_of(rig.radio.bulk_out(kCrazyradioBulkOut, kNull, UsbTimeout(100))) ==
          UsbError::pipe);
    CHECK(rig.exchange(kNull) == bytes({0x03, 0xF3}));
  }
  SUBCASE("scheduled unplug at 1 s") {
    rig.radio.schedule_fault(1s, DongleUnplug{});
    rig.clock.advance_to(990ms);
    CHECK(rig.vendor(kChannel, 80).has_value());
    rig.clock.advance_to(1s);
    CHECK(error_of(rig.vendor(kChannel, 80)) == UsbError::no_device);
  }
  SUBCASE("a dead Crazyflie: no ack, the single 0x00") {
    cf.set_dead(true);
    CHECK(rig.exchange(kNull) == bytes({0x00}));
  }
}

TEST_CASE("mock USB backend: list, open, busy, hotplug events, stale handles") {
  SimulatedClock clock;
  RadioMedium air(clock);
  MockUsbBackend backend;
  auto a = std::make_shared<MockCrazyradio>(kCr2, "SERIALA", &air, clock);
  auto b = std::make_shared<MockCrazyradio>(kPa, "SERIALB", &air, clock);
  backend.add(a);
  backend.add(b);
  CHECK(backend.poll_hotplug().empty());  // present from the start
  auto list = backend.list(kCrazyradioVendorId, kCrazyradioProductId);
  REQUIRE(list.size() == 2);
  CHECK(list[0].serial == "SERIALA");
  CHECK(list[0].bcd_device == kCr2);
  CHECK(backend.list(0x1234, kCrazyradioProductId).empty());

  auto handle = backend.open(list[0]);
  REQUIRE(handle.has_value());
  CHECK(error_of(backend.open(list[0])) == UsbError::busy);
  CHECK((*handle)->control_out(kChannel, 80, 0, {}, kControlTimeout).has_value());

  backend.unplug("SERIALA");
  auto events = backend.poll_hotplug();
  REQUIRE(events.size() == 1);
  CHECK(events[0].kind == UsbHotplugEvent::Kind::left);
  CHECK(events[0].device.serial == "SERIALA");
  CHECK(backend.list(kCrazyradioVendorId, kCrazyradioProductId).size() == 1);
  CHECK(error_of((*handle)->control_out(kChannel, 80, 0, {}, kControlTimeout)) ==
        UsbError::no_device);
  CHECK(error_of(backend.open(list[0])) == UsbError::no_device);

  backend.replug("SERIALA");
  events = backend.poll_hotplug();
  REQUIRE(events.size() == 1);
  CHECK(events[0].kind == UsbHotplugEvent::Kind::arrived);
  // The old handle does not come back; a new open does.
  CHECK(error_of((*handle)->control_out(kChannel, 80, 0, {}, kControlTimeout)) ==
        UsbError::no_device);
  auto fresh = backend.open(list[0]);
  REQUIRE(fresh.has_value());
  handle = unexpected(UsbError::other);  // the old handle goes; the new claim stays
  CHECK(error_of(backend.open(list[0])) == UsbError::busy);
  CHECK((*fresh)->control_out(kChannel, 80, 0, {}, kControlTimeout).has_value());

  // A scheduled power cycle shows as left + arrived.
  b->schedule_fault(clock.now() + 1s, DongleReplug{});
  clock.advance(2s);
  events = backend.poll_hotplug();
  REQUIRE(events.size() == 2);
  CHECK(events[0].kind == UsbHotplugEvent::Kind::left);
  CHECK(events[1].kind == UsbHotplugEvent::Kind::arrived);
  CHECK(events[1].device.serial == "SERIALB");
}

TEST_CASE("the Crazyradio driver over the mock: init, unicast with ack payload, broadcast") {
  for (auto bcd : {kPa, kCr2}) {
    CAPTURE(bcd);
    SimulatedClock clock;
    RadioMedium air(clock);
    auto& a = air.add(cf_config("a", 0xE7E7E7E701));
    auto& b = air.add(cf_config("b", 0xE7E7E7E702));
    MockUsbBackend backend;
    backend.add(std::make_shared<MockCrazyradio>(bcd, "DRIVER", &air, clock));
    auto device = backend.open(backend.list(kCrazyradioVendorId, kCrazyradioProductId).at(0));
    REQUIRE(device.has_value());
    Crazyradio radio(std::move(*device));
    REQUIRE(radio.init().has_value());
    CHECK(radio.inline_active() == (bcd == kCr2));

    const RadioTarget to_a{80, DataRate::rate_2m, 0xE7E7E7E701};
    const Bytes request = wire_of(encode_version_request(VersionCommand::protocol_version));
    auto ack = radio.send(to_a, request);
    REQUIRE(ack.has_value());
    CHECK(ack->acked);
    CHECK(ack->retries == 0);
    ack = radio.send(to_a, kNull);
    REQUIRE(ack.has_value());
    CHECK(to_bytes(ack->payload.span()) == bytes({0xD1, 0x00, 0x0C, 0x00, 0x00, 0x00}));

    const RadioTarget nobody{80, DataRate::rate_2m, 0xE7E7E7E77F};
    ack = radio.send(nobody, kNull);
    REQUIRE(ack.has_value());
    CHECK_FALSE(ack->acked);

    const Bytes p1 = wire_of(position(1.0f, 0.0f, 1.0f));
    const Bytes p2 = wire_of(position(2.0f, 0.0f, 1.0f));
    REQUIRE(radio.broadcast({80, DataRate::rate_2m, kBroadcastAddress}, p1, p2).has_value());
    for (auto* cf : {&a, &b}) {
      const auto got = cf->received();
      REQUIRE(got.size() >= 2);
      CHECK(got[got.size() - 2].broadcast);
      CHECK(to_bytes(got[got.size() - 2].bytes.span()) == p1);
      CHECK(to_bytes(got.back().bytes.span()) == p2);
    }
    // After a broadcast the unicast link still works (inline or re-applied settings).
    ack = radio.send(to_a, kNull);
    REQUIRE(ack.has_value());
    CHECK(ack->acked);
  }
}

TEST_CASE("on a steady clock the transfers take real time") {
  SteadyClock clock;
  RadioMedium air(clock);
  air.add(cf_config("cf1", kCf1));
  MockCrazyradio radio(kCr2, "STEADY", &air, clock);
  REQUIRE(radio.control_out(kAddress, 0, 0, kCf1Address, kControlTimeout).has_value());
  REQUIRE(radio.control_out(kChannel, 80, 0, {}, kControlTimeout).has_value());
  const Nanos t0 = clock.now();
  REQUIRE(radio.bulk_out(kCrazyradioBulkOut, kNull, UsbTimeout(100)).has_value());
  std::array<std::uint8_t, 64> buf{};
  const auto n = radio.bulk_in(kCrazyradioBulkIn, buf, kInTimeout);
  REQUIRE(n.has_value());
  CHECK(*n == 2);
  CHECK(clock.now() - t0 >= 700us);
}

TEST_CASE("two dongles on two threads share the air") {
  SimulatedClock clock;
  RadioMedium air(clock);
  auto& a = air.add(cf_config("a", 0xE7E7E7E701));
  auto& b = air.add(cf_config("b", 0xE7E7E7E702));
  MockCrazyradio ra(kCr2, "A", &air, clock);
  MockCrazyradio rb(kPa, "B", &air, clock);
  auto worker = [](MockCrazyradio& radio, std::uint8_t last, int* acked) {
    const std::array<std::uint8_t, 5> address{0xE7, 0xE7, 0xE7, 0xE7, last};
    if (!radio.control_out(kAddress, 0, 0, address, kControlTimeout)) return;
    if (!radio.control_out(kChannel, 80, 0, {}, kControlTimeout)) return;
    const std::array<std::uint8_t, 1> null{0xFF};
    std::array<std::uint8_t, 64> buf{};
    for (int i = 0; i < 300; ++i) {
      if (!radio.bulk_out(kCrazyradioBulkOut, null, UsbTimeout(100))) return;
      const auto n = radio.bulk_in(kCrazyradioBulkIn, buf, UsbTimeout(10));
      if (n && *n == 2 && (buf[0] & 0x01)) ++*acked;
    }
  };
  int acked_a = 0, acked_b = 0;
  std::thread ta(worker, std::ref(ra), std::uint8_t{0x01}, &acked_a);
  std::thread tb(worker, std::ref(rb), std::uint8_t{0x02}, &acked_b);
  ta.join();
  tb.join();
  CHECK(acked_a == 300);
  CHECK(acked_b == 300);
  CHECK(a.snapshot().counters.forwarded == 300);
  CHECK(b.snapshot().counters.forwarded == 300);
}
