// The Crazyradio driver against a scripted UsbDevice: every transfer is recorded as text
// ("C <request> <wValue> [data] <timeout ms>", "O <ep> [data] <timeout>", "I <ep> <buffer
// size> <timeout>") and compared exactly with sequences written out from the protocol
// reference (crazyflie-protocol.md 1.3-1.8), never produced by the driver under test.

#include <doctest/doctest.h>

#include <cstdio>
#include <deque>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "crtp/crazyradio.hpp"
#include "test_helpers.hpp"

// Print recorded transfer logs one per line when a comparison fails.
namespace doctest {
template <>
struct StringMaker<std::vector<std::string>> {
  static String convert(const std::vector<std::string>& v) {
    std::string out = "\n";
    for (const auto& line : v) out += "  " + line + "\n";
    return String(out.c_str());
  }
};
}  // namespace doctest

namespace flockd::crtp {
namespace {

using test::Bytes;
using test::bytes;
using test::hex;
using Log = std::vector<std::string>;

std::string hex2(unsigned v) {
  char buf[8];
  std::snprintf(buf, sizeof buf, "%02X", v & 0xFF);
  return buf;
}
std::string hex4(unsigned v) {
  char buf[8];
  std::snprintf(buf, sizeof buf, "%04X", v & 0xFFFF);
  return buf;
}

// What the fake answers; shared with the test after the device moved into the driver.
struct Script {
  Log log;
  std::deque<Result<Bytes, UsbError>> in_answers;        // empty: the IN times out
  std::map<std::uint8_t, UsbError> control_errors;       // per request, every time
  std::map<std::uint8_t, UsbError> control_errors_once;  // per request, the next time only
  std::optional<UsbError> next_bulk_out_error;           // once
  std::optional<UsbError> every_transfer;                // e.g. no_device after an unplug
  bool short_writes = false;
  std::deque<Bytes> control_in_answers;  // empty: a STALL
};

class FakeDevice final : public UsbDevice {
 public:
  FakeDevice(std::uint16_t bcd, std::shared_ptr<Script> s) : script_(std::move(s)) {
    info_.vendor_id = kCrazyradioVendorId;
    info_.product_id = kCrazyradioProductId;
    info_.bcd_device = bcd;
  }
  const UsbDeviceInfo& info() const override { return info_; }

  Result<void, UsbError> control_out(std::uint8_t request, std::uint16_t value, std::uint16_t index,
                                     std::span<const std::uint8_t> data,
                                     UsbTimeout timeout) override {
    // Only START_SCAN_CHANNELS has a wIndex (the last channel), logged after wValue.
    CHECK((index == 0 || request == 0x21));
    script_->log.push_back("C " + hex2(request) + " " + hex4(value) +
                           (request == 0x21 ? " " + hex4(index) : std::string()) + " [" +
                           hex(Bytes(data.begin(), data.end())) + "] " +
                           std::to_string(timeout.count()));
    if (script_->every_transfer) return unexpected(*script_->every_transfer);
    if (auto it = script_->control_errors_once.find(request);
        it != script_->control_errors_once.end()) {
      const UsbError e = it->second;
      script_->control_errors_once.erase(it);
      return unexpected(e);
    }
    if (auto it = script_->control_errors.find(request); it != script_->control_errors.end()) {
      return unexpected(it->second);
    }
    return {};
  }
  Result<std::size_t, UsbError> control_in(std::uint8_t request, std::uint16_t, std::uint16_t,
                                           std::span<std::uint8_t> data,
                                           UsbTimeout timeout) override {
    script_->log.push_back("CI " + hex2(request) + " " + std::to_string(data.size()) + " " +
                           std::to_string(timeout.count()));
    if (script_->control_in_answers.empty()) return unexpected(UsbError::pipe);
    const Bytes answer = std::move(script_->control_in_answers.front());
    script_->control_in_answers.pop_front();
    REQUIRE(answer.size() <= data.size());
    std::copy(answer.begin(), answer.end(), data.begin());
    return answer.size();
  }
  Result<std::size_t, UsbError> bulk_out(std::uint8_t endpoint, std::span<const std::uint8_t> data,
                                         UsbTimeout timeout) override {
    script_->log.push_back("O " + hex2(endpoint) + " [" + hex(Bytes(data.begin(), data.end())) +
                           "] " + std::to_string(timeout.count()));
    if (script_->every_transfer) return unexpected(*script_->every_transfer);
    if (auto e = std::exchange(script_->next_bulk_out_error, std::nullopt)) return unexpected(*e);
    return script_->short_writes ? data.size() - 1 : data.size();
  }
  Result<std::size_t, UsbError> bulk_in(std::uint8_t endpoint, std::span<std::uint8_t> data,
                                        UsbTimeout timeout) override {
    script_->log.push_back("I " + hex2(endpoint) + " " + std::to_string(data.size()) + " " +
                           std::to_string(timeout.count()));
    if (script_->every_transfer) return unexpected(*script_->every_transfer);
    if (script_->in_answers.empty()) return unexpected(UsbError::timeout);
    auto answer = std::move(script_->in_answers.front());
    script_->in_answers.pop_front();
    if (!answer) return unexpected(answer.error());
    REQUIRE(answer->size() <= data.size());
    std::copy(answer->begin(), answer->end(), data.begin());
    return answer->size();
  }

 private:
  UsbDeviceInfo info_;
  std::shared_ptr<Script> script_;
};

constexpr std::uint16_t kPa = 0x9955;
constexpr std::uint16_t kPaOld = 0x0053;
constexpr std::uint16_t kCr2 = 0x0502;      // inline mode 1 (>= 5.1), no RSSI
constexpr std::uint16_t kCr2Rssi = 0x0504;  // inline mode 2: each ack's RSSI (>= 5.3)
constexpr std::uint16_t kCr2NoInline = 0x0500;

struct Rig {
  std::shared_ptr<Script> script = std::make_shared<Script>();
  std::unique_ptr<Crazyradio> radio;

  explicit Rig(std::uint16_t bcd, bool run_init = true) {
    radio = std::make_unique<Crazyradio>(std::make_unique<FakeDevice>(bcd, script));
    if (run_init) {
      REQUIRE(radio->init().has_value());
      script->log.clear();
    }
  }
  Log take_log() { return std::exchange(script->log, {}); }
  void answer(std::initializer_list<int> b) { script->in_answers.push_back(bytes(b)); }
};

const Log kLegacyInit = {
    "C 03 0002 [] 1000",                // SET_DATA_RATE 2M
    "C 01 0002 [] 1000",                // SET_RADIO_CHANNEL 2
    "C 20 0000 [] 1000",                // SET_CONT_CARRIER off
    "C 02 0000 [E7 E7 E7 E7 E7] 1000",  // SET_RADIO_ADDRESS
    "C 04 0003 [] 1000",                // SET_RADIO_POWER 0 dBm
    "C 06 0003 [] 1000",                // SET_RADIO_ARC 3
    "C 05 00A0 [] 1000",                // SET_RADIO_ARD 32 bytes
    "C 10 0001 [] 1000",                // ACK_ENABLE on
};

Log with(Log a, const Log& b) {
  a.insert(a.end(), b.begin(), b.end());
  return a;
}

const RadioTarget kDrone1{80, DataRate::rate_2m, 0xE7E7E7E701};
const Bytes kNull = bytes({0xFF});

TEST_CASE("classify_firmware reads bcdDevice as two BCD bytes") {
  struct Row {
    std::uint16_t bcd;
    RadioModel model;
    int major, minor;
    bool two, inl, loss;
    int max_channel;
    bool r250k;
  };
  const Row rows[] = {
      {0x9955, RadioModel::crazyradio_pa, 99, 55, true, false, false, 125, true},
      {0x0053, RadioModel::crazyradio_pa_old, 0, 53, false, false, false, 125, true},
      {0x0052, RadioModel::crazyradio_pa_old, 0, 52, false, false, false, 125, true},
      {0x0302, RadioModel::crazyradio2_early, 3, 2, true, false, false, 100, false},
      {0x0500, RadioModel::crazyradio2, 5, 0, true, false, true, 100, false},
      {0x0501, RadioModel::crazyradio2, 5, 1, true, true, true, 100, false},
      {0x0502, RadioModel::crazyradio2, 5, 2, true, true, true, 100, false},
      {0x0503, RadioModel::crazyradio2, 5, 3, true, true, true, 100, false},
      {0x0504, RadioModel::crazyradio2, 5, 4, true, true, true, 100, false},
      {0x0510, RadioModel::crazyradio2, 5, 10, true, true, true, 100, false},
      {0x0600, RadioModel::crazyradio2, 6, 0, true, true, true, 100, false},
      {0x0100, RadioModel::unknown, 1, 0, false, false, false, 125, true},
      {0x0400, RadioModel::unknown, 4, 0, false, false, false, 125, true},
      {0x00AB, RadioModel::unknown, 0x00, 0xAB, false, false, false, 125, true},  // not BCD
      {0x9A55, RadioModel::unknown, 0x9A, 0x55, false, false, false, 125, true},
  };
  for (const auto& row : rows) {
    CAPTURE(row.bcd);
    const auto f = classify_firmware(row.bcd);
    CHECK(f.model == row.model);
    CHECK(f.major == row.major);
    CHECK(f.minor == row.minor);
    CHECK(f.broadcast_two_per_transfer == row.two);
    CHECK(f.inline_mode == row.inl);
    CHECK(f.inline_rssi == (row.model == RadioModel::crazyradio2 && row.bcd >= 0x0503));
    CHECK(f.packet_loss_simulation == row.loss);
    CHECK(f.max_channel == row.max_channel);
    CHECK(f.rate_250k == row.r250k);
  }
  CHECK(to_string(RadioModel::crazyradio_pa) == "crazyradio_pa");
  CHECK(to_string(RadioModel::crazyradio2_early) == "crazyradio2_early");
  CHECK(to_string(RadioRequest::set_inline_mode) == "SET_INLINE_MODE");
  CHECK(static_cast<int>(RadioRequest::ack_enable) == 0x10);
}

TEST_CASE("init: the open-time sequence on a Crazyradio PA 99.55") {
  Rig rig(kPa, false);
  REQUIRE(rig.radio->init().has_value());
  CHECK(rig.take_log() == kLegacyInit);
  CHECK_FALSE(rig.radio->inline_active());
  CHECK(rig.radio->stats().control_transfers == 8);
  CHECK(rig.radio->stats().errors == 0);
}

TEST_CASE("init: Crazyradio 2.0 5.2 adds SET_INLINE_MODE(1); 5.0 does not") {
  {
    Rig rig(kCr2, false);
    REQUIRE(rig.radio->init().has_value());
    CHECK(rig.take_log() == with(kLegacyInit, {"C 23 0001 [] 1000"}));
    CHECK(rig.radio->inline_active());
    CHECK(rig.radio->stats().control_transfers == 9);
  }
  {
    Rig rig(kCr2NoInline, false);
    REQUIRE(rig.radio->init().has_value());
    CHECK(rig.take_log() == kLegacyInit);
    CHECK_FALSE(rig.radio->inline_active());
  }
}

TEST_CASE("init: a stalled SET_INLINE_MODE falls back to legacy mode, remembered") {
  Rig rig(kCr2, false);
  rig.script->control_errors[0x23] = UsbError::pipe;
  REQUIRE(rig.radio->init().has_value());
  CHECK(rig.take_log() == with(kLegacyInit, {"C 23 0001 [] 1000"}));
  CHECK_FALSE(rig.radio->inline_active());
  CHECK(rig.radio->stats().errors == 0);
  // Legacy exchange from now on.
  rig.answer({0x01});
  auto ack = rig.radio->send(kDrone1, kNull);
  REQUIRE(ack.has_value());
  CHECK(ack->acked);
  CHECK(rig.take_log() ==
        Log{"C 01 0050 [] 1000", "C 02 0000 [E7 E7 E7 E7 01] 1000", "O 01 [FF] 100", "I 81 64 14"});
  // Re-init does not ask again.
  REQUIRE(rig.radio->init().has_value());
  CHECK(rig.take_log() == kLegacyInit);
}

TEST_CASE("init: another error on SET_INLINE_MODE is returned") {
  Rig rig(kCr2, false);
  rig.script->control_errors[0x23] = UsbError::timeout;
  auto r = rig.radio->init();
  REQUIRE_FALSE(r.has_value());
  CHECK(r.error() == UsbError::timeout);
  CHECK_FALSE(rig.radio->inline_active());
  CHECK(rig.radio->stats().errors == 1);
}

TEST_CASE("init: Crazyradio 2.0 5.4 asks for inline mode 2, with each ack's RSSI") {
  Rig rig(kCr2Rssi, false);
  REQUIRE(rig.radio->init().has_value());
  CHECK(rig.take_log() == with(kLegacyInit, {"C 23 0002 [] 1000"}));
  CHECK(rig.radio->inline_active());
  CHECK(rig.radio->rssi_active());
  CHECK(rig.radio->stats().control_transfers == 9);

  // A 5.2 stays in mode 1: its IN header has no RSSI byte.
  Rig mode1(kCr2);
  CHECK(mode1.radio->inline_active());
  CHECK_FALSE(mode1.radio->rssi_active());
}

TEST_CASE("init: a stalled inline mode 2 falls back to mode 1, remembered") {
  Rig rig(kCr2Rssi, false);
  rig.script->control_errors_once[0x23] = UsbError::pipe;  // 2 stalls, 1 is taken
  REQUIRE(rig.radio->init().has_value());
  CHECK(rig.take_log() == with(kLegacyInit, {"C 23 0002 [] 1000", "C 23 0001 [] 1000"}));
  CHECK(rig.radio->inline_active());
  CHECK_FALSE(rig.radio->rssi_active());
  CHECK(rig.radio->stats().errors == 0);
  // Mode 1's answers: no RSSI byte.
  rig.answer({0x03, 0x01, 0x55});
  auto ack = rig.radio->send(kDrone1, kNull);
  REQUIRE(ack.has_value());
  CHECK(ack->acked);
  CHECK_FALSE(ack->rssi_dbm.has_value());
  CHECK(Bytes(ack->payload.span().begin(), ack->payload.span().end()) == bytes({0x55}));
  rig.take_log();
  // Re-init asks for mode 1 only.
  REQUIRE(rig.radio->init().has_value());
  CHECK(rig.take_log() == with(kLegacyInit, {"C 23 0001 [] 1000"}));

  // Both stalling: legacy mode, as on a firmware without inline mode.
  Rig legacy(kCr2Rssi, false);
  legacy.script->control_errors[0x23] = UsbError::pipe;
  REQUIRE(legacy.radio->init().has_value());
  CHECK(legacy.take_log() == with(kLegacyInit, {"C 23 0002 [] 1000", "C 23 0001 [] 1000"}));
  CHECK_FALSE(legacy.radio->inline_active());
  CHECK_FALSE(legacy.radio->rssi_active());
}

TEST_CASE("legacy settings cache: a setting is sent only when it changes") {
  Rig rig(kPa);
  rig.answer({0x01});
  REQUIRE(rig.radio->send(kDrone1, kNull).has_value());
  CHECK(rig.take_log() ==
        Log{"C 01 0050 [] 1000", "C 02 0000 [E7 E7 E7 E7 01] 1000", "O 01 [FF] 100", "I 81 64 14"});

  // Same target: no control transfer in between.
  rig.answer({0x01});
  REQUIRE(rig.radio->send(kDrone1, kNull).has_value());
  CHECK(rig.take_log() == Log{"O 01 [FF] 100", "I 81 64 14"});

  // Another channel: exactly one SET_RADIO_CHANNEL.
  rig.answer({0x01});
  RadioTarget ch81 = kDrone1;
  ch81.channel = 81;
  REQUIRE(rig.radio->send(ch81, kNull).has_value());
  CHECK(rig.take_log() == Log{"C 01 0051 [] 1000", "O 01 [FF] 100", "I 81 64 14"});

  // Another rate: exactly one SET_DATA_RATE; 250K waits longer for the answer.
  rig.answer({0x01});
  RadioTarget slow = ch81;
  slow.rate = DataRate::rate_250k;
  REQUIRE(rig.radio->send(slow, kNull).has_value());
  CHECK(rig.take_log() == Log{"C 03 0000 [] 1000", "O 01 [FF] 100", "I 81 64 22"});

  // Another address: exactly one SET_RADIO_ADDRESS, in written order.
  rig.answer({0x01});
  RadioTarget other = slow;
  other.address = 0x0102030405;
  REQUIRE(rig.radio->send(other, kNull).has_value());
  CHECK(rig.take_log() == Log{"C 02 0000 [01 02 03 04 05] 1000", "O 01 [FF] 100", "I 81 64 22"});
}

TEST_CASE("power, ARC and ARD are cached too") {
  Rig rig(kPa);
  REQUIRE(rig.radio->set_power(3).has_value());  // init set it already
  REQUIRE(rig.radio->set_arc(3).has_value());
  REQUIRE(rig.radio->set_ard_bytes(32).has_value());
  CHECK(rig.take_log().empty());
  REQUIRE(rig.radio->set_power(1).has_value());
  REQUIRE(rig.radio->set_arc(10).has_value());
  REQUIRE(rig.radio->set_ard_bytes(5).has_value());
  REQUIRE(rig.radio->set_arc(10).has_value());
  CHECK(rig.take_log() == Log{"C 04 0001 [] 1000", "C 06 000A [] 1000", "C 05 0085 [] 1000"});
  // ARC feeds the IN timeout: 10 ms + (ARC + 1) x 1 ms (x 3 ms at 250K).
  CHECK(rig.radio->in_timeout(DataRate::rate_2m) == UsbTimeout(21));
  CHECK(rig.radio->in_timeout(DataRate::rate_250k) == UsbTimeout(43));
  for (int bad : {-1, 4}) CHECK(rig.radio->set_power(bad).error() == UsbError::other);
  for (int bad : {-1, 16}) CHECK(rig.radio->set_arc(bad).error() == UsbError::other);
  for (int bad : {-1, 33}) CHECK(rig.radio->set_ard_bytes(bad).error() == UsbError::other);
  CHECK(rig.radio->stats().rejected == 6);
  CHECK(rig.take_log().empty());
}

TEST_CASE("a failed control transfer forgets the setting, so it is sent again") {
  Rig rig(kPa);
  rig.script->control_errors[0x01] = UsbError::pipe;
  auto r = rig.radio->send(kDrone1, kNull);
  REQUIRE_FALSE(r.has_value());
  CHECK(r.error() == UsbError::pipe);
  CHECK(rig.take_log() == Log{"C 01 0050 [] 1000"});
  CHECK_FALSE(rig.radio->device_lost());

  rig.script->control_errors.clear();
  rig.answer({0x01});
  REQUIRE(rig.radio->send(kDrone1, kNull).has_value());
  CHECK(rig.take_log() ==
        Log{"C 01 0050 [] 1000", "C 02 0000 [E7 E7 E7 E7 01] 1000", "O 01 [FF] 100", "I 81 64 14"});
  CHECK(rig.radio->stats().errors == 1);
}

TEST_CASE("legacy status byte: ack, power detector, retries in bits 4..7") {
  struct Row {
    Bytes answer;
    bool acked, power;
    int retries;
    Bytes payload;
  };
  const Row rows[] = {
      {bytes({0x01}), true, false, 0, {}},
      {bytes({0x31}), true, false, 3, {}},
      {bytes({0x03}), true, true, 0, {}},
      {bytes({0xF3}), true, true, 15, {}},
      {bytes({0x00}), false, false, 3, {}},  // no ack: the configured ARC
      {bytes({0x02}), false, false, 3, {}},  // power bit without ack means nothing
      {bytes({0x21, 0xF3, 0x00, 0x01}), true, false, 2, bytes({0xF3, 0x00, 0x01})},
  };
  for (const auto& row : rows) {
    CAPTURE(hex(row.answer));
    Rig rig(kPa);
    rig.script->in_answers.push_back(row.answer);
    auto ack = rig.radio->send(kDrone1, kNull);
    REQUIRE(ack.has_value());
    CHECK(ack->acked == row.acked);
    CHECK(ack->power_detector == row.power);
    CHECK(ack->retries == row.retries);
    CHECK(Bytes(ack->payload.span().begin(), ack->payload.span().end()) == row.payload);
    CHECK(rig.radio->stats().malformed_answers == 0);
  }
  SUBCASE("a full 32-byte ack payload") {
    Rig rig(kPa);
    Bytes answer{0x11};
    for (int i = 0; i < 32; ++i) answer.push_back(static_cast<std::uint8_t>(i));
    rig.script->in_answers.push_back(answer);
    auto ack = rig.radio->send(kDrone1, kNull);
    REQUIRE(ack.has_value());
    CHECK(ack->retries == 1);
    CHECK(ack->payload.size() == 32);
    CHECK(ack->payload[31] == 31);
  }
  SUBCASE("not acked reports the ARC set last") {
    Rig rig(kPa);
    REQUIRE(rig.radio->set_arc(7).has_value());
    rig.answer({0x00});
    CHECK(rig.radio->send(kDrone1, kNull)->retries == 7);
  }
  SUBCASE("answers that are not the protocol are not acked and counted") {
    Rig rig(kPa);
    rig.script->in_answers.push_back(Bytes{});
    rig.script->in_answers.push_back(Bytes(34, 0x01));
    for (int i = 0; i < 2; ++i) {
      auto ack = rig.radio->send(kDrone1, kNull);
      REQUIRE(ack.has_value());
      CHECK_FALSE(ack->acked);
      CHECK(ack->payload.empty());
    }
    CHECK(rig.radio->stats().malformed_answers == 2);
  }
}

TEST_CASE("inline mode: settings travel in the 8-byte OUT header, no control transfer") {
  Rig rig(kCr2);
  REQUIRE(rig.radio->inline_active());
  rig.answer({0x04, 0x21, 0xAA, 0xBB});
  auto ack = rig.radio->send(kDrone1, bytes({0x30, 0x01, 0x02}));
  REQUIRE(ack.has_value());
  // length 8+3, flags 2M | ack, channel 80, address in written order, payload.
  CHECK(rig.take_log() == Log{"O 01 [0B 12 50 E7 E7 E7 E7 01 30 01 02] 100", "I 81 64 14"});
  CHECK(ack->acked);
  CHECK(ack->retries == 2);
  CHECK_FALSE(ack->power_detector);
  CHECK(Bytes(ack->payload.span().begin(), ack->payload.span().end()) == bytes({0xAA, 0xBB}));

  // Other channel, rate and address: still nothing but the exchange.
  rig.answer({0x02, 0x00});
  const RadioTarget other{7, DataRate::rate_1m, 0x0102030405};
  ack = rig.radio->send(other, kNull);
  REQUIRE(ack.has_value());
  CHECK(rig.take_log() == Log{"O 01 [09 11 07 01 02 03 04 05 FF] 100", "I 81 64 14"});
  CHECK_FALSE(ack->acked);
  CHECK(ack->retries == 3);
  CHECK(rig.radio->stats().control_transfers == 9);  // init's only
}

TEST_CASE("inline mode: IN status and length parsing, mode 1 and mode 2 (RSSI)") {
  // Mode 1 (a 5.2): [length, status, payload...]. Mode 2 (a 5.4; compatible-usb-protocol.md,
  // legacy_usb.c): [length, status, rssi, payload...], the RSSI valid only on an acked
  // packet; 42 is -42 dBm.
  struct Row {
    std::uint16_t dongle;
    Bytes answer;
    bool acked, power, invalid;
    std::optional<int> rssi;
    int retries;
    Bytes payload;
    bool malformed;
  };
  const std::optional<int> none;
  const Row rows[] = {
      {kCr2, bytes({0x02, 0x01}), true, false, false, none, 0, {}, false},
      {kCr2, bytes({0x03, 0x33, 0x55}), true, true, false, none, 3, bytes({0x55}), false},
      {kCr2, bytes({0x02, 0x00}), false, false, false, none, 3, {}, false},
      {kCr2, bytes({0x02, 0x04}), false, false, true, none, 3, {}, false},  // invalid settings
      {kCr2, bytes({0x05, 0x01}), false, false, false, none, 3, {}, true},  // says 5, got 2
      {kCr2, bytes({0x01}), false, false, false, none, 3, {}, true},
      {kCr2Rssi, bytes({0x03, 0x03, 0x2A}), true, true, false, -42, 0, {}, false},
      {kCr2Rssi, bytes({0x05, 0x11, 0x4B, 0xAA, 0xBB}), true, false, false, -75, 1,
       bytes({0xAA, 0xBB}), false},
      {kCr2Rssi, bytes({0x03, 0x00, 0x50}), false, false, false, none, 3, {}, false},
      {kCr2Rssi, bytes({0x03, 0x04, 0x00}), false, false, true, none, 3, {}, false},
      {kCr2Rssi, bytes({0x02, 0x01}), false, false, false, none, 3, {}, true},  // mode 1's
      {kCr2Rssi, bytes({0x06, 0x01, 0x30, 0xAA}), false, false, false, none, 3, {}, true},
  };
  for (const auto& row : rows) {
    CAPTURE(row.dongle);
    CAPTURE(hex(row.answer));
    Rig rig(row.dongle);
    rig.script->in_answers.push_back(row.answer);
    auto ack = rig.radio->send(kDrone1, kNull);
    REQUIRE(ack.has_value());
    CHECK(ack->acked == row.acked);
    CHECK(ack->power_detector == row.power);
    CHECK(ack->invalid_settings == row.invalid);
    CHECK(ack->rssi_dbm == row.rssi);
    CHECK(ack->retries == row.retries);
    CHECK(Bytes(ack->payload.span().begin(), ack->payload.span().end()) == row.payload);
    CHECK(rig.radio->stats().malformed_answers == (row.malformed ? 1u : 0u));
  }
  // A broadcast's answer in mode 2 has the same three-byte header: read, nothing malformed.
  Rig rig(kCr2Rssi);
  rig.answer({0x03, 0x00, 0x00});
  REQUIRE(rig.radio->broadcast({80, DataRate::rate_2m, kBroadcastAddress}, kNull).has_value());
  CHECK(rig.radio->stats().malformed_answers == 0);
}

TEST_CASE("broadcast on a PA 99.55: ack off once, two equal packets in one transfer") {
  Rig rig(kPa);
  const RadioTarget bc{80, DataRate::rate_2m, kBroadcastAddress};
  const Bytes a(20, 0xA1), b(20, 0xB2);
  REQUIRE(rig.radio->broadcast(bc, a, b).has_value());
  CHECK(rig.take_log() == Log{"C 01 0050 [] 1000", "C 02 0000 [FF E7 E7 E7 E7] 1000",
                              "C 10 0000 [] 1000", "O 01 [" + hex(test::cat(a, b)) + "] 100"});
  // Cached: the next broadcast is one OUT, and no IN is ever read.
  REQUIRE(rig.radio->broadcast(bc, a, b).has_value());
  CHECK(rig.take_log() == Log{"O 01 [" + hex(test::cat(a, b)) + "] 100"});
  CHECK(rig.radio->stats().bulk_in == 0);

  // Back to unicast: address and ack enable return.
  rig.answer({0x01});
  REQUIRE(rig.radio->send(kDrone1, kNull).has_value());
  CHECK(rig.take_log() ==
        Log{"C 02 0000 [E7 E7 E7 E7 01] 1000", "C 10 0001 [] 1000", "O 01 [FF] 100", "I 81 64 14"});
}

TEST_CASE("broadcast: two transfers when the firmware or the lengths do not allow one") {
  const RadioTarget bc{80, DataRate::rate_2m, kBroadcastAddress};
  const Log settings{"C 01 0050 [] 1000", "C 02 0000 [FF E7 E7 E7 E7] 1000", "C 10 0000 [] 1000"};
  SUBCASE("old PA firmware") {
    Rig rig(kPaOld);
    const Bytes a(20, 0xA1), b(20, 0xB2);
    REQUIRE(rig.radio->broadcast(bc, a, b).has_value());
    CHECK(rig.take_log() ==
          with(settings, {"O 01 [" + hex(a) + "] 100", "O 01 [" + hex(b) + "] 100"}));
  }
  SUBCASE("different lengths") {
    Rig rig(kPa);
    const Bytes a(20, 0xA1), b(21, 0xB2);
    REQUIRE(rig.radio->broadcast(bc, a, b).has_value());
    CHECK(rig.take_log() ==
          with(settings, {"O 01 [" + hex(a) + "] 100", "O 01 [" + hex(b) + "] 100"}));
  }
  SUBCASE("together not above 32 bytes (the firmware would send them as one packet)") {
    Rig rig(kPa);
    const Bytes a(16, 0xA1), b(16, 0xB2);
    REQUIRE(rig.radio->broadcast(bc, a, b).has_value());
    CHECK(rig.take_log() ==
          with(settings, {"O 01 [" + hex(a) + "] 100", "O 01 [" + hex(b) + "] 100"}));
  }
  SUBCASE("one packet") {
    Rig rig(kPa);
    REQUIRE(rig.radio->broadcast(bc, kNull).has_value());
    CHECK(rig.take_log() == with(settings, {"O 01 [FF] 100"}));
  }
}

TEST_CASE("broadcast in inline mode: ack bit clear, one exchange per packet, answer read") {
  Rig rig(kCr2);
  const RadioTarget bc{80, DataRate::rate_2m, kBroadcastAddress};
  rig.answer({0x02, 0x00});
  rig.answer({0x02, 0x00});
  const Bytes a(20, 0xA1), b(20, 0xB2);
  REQUIRE(rig.radio->broadcast(bc, a, b).has_value());
  const std::string header = "1C 02 50 FF E7 E7 E7 E7 ";
  CHECK(rig.take_log() == Log{"O 01 [" + header + hex(a) + "] 100", "I 81 64 14",
                              "O 01 [" + header + hex(b) + "] 100", "I 81 64 14"});
  CHECK(rig.script->in_answers.empty());
  CHECK(rig.radio->stats().control_transfers == 9);
}

TEST_CASE("an IN timeout is 'not acked', counted, and the late answer is drained") {
  Rig rig(kPa);
  REQUIRE(rig.radio->send(kDrone1, kNull).has_value());  // warm the cache
  rig.take_log();

  // Nothing scripted: the IN times out.
  auto ack = rig.radio->send(kDrone1, kNull);
  REQUIRE(ack.has_value());
  CHECK_FALSE(ack->acked);
  CHECK(ack->retries == 3);
  CHECK(rig.radio->stats().in_timeouts == 2);
  CHECK(rig.radio->stats().consecutive_in_timeouts == 2);
  CHECK(rig.radio->stats().errors == 0);
  rig.take_log();

  // The late answer arrives: the 1 ms drain read takes it, the real answer follows.
  rig.answer({0x01});
  rig.answer({0x21, 0x42});
  ack = rig.radio->send(kDrone1, kNull);
  REQUIRE(ack.has_value());
  CHECK(rig.take_log() == Log{"I 81 64 1", "O 01 [FF] 100", "I 81 64 14"});
  CHECK(ack->acked);
  CHECK(ack->retries == 2);
  CHECK(ack->payload.size() == 1);
  CHECK(rig.radio->stats().stale_answers == 1);
  CHECK(rig.radio->stats().consecutive_in_timeouts == 0);
  CHECK(rig.radio->stats().in_timeouts == 2);

  // Drained: no further drain read.
  rig.answer({0x01});
  REQUIRE(rig.radio->send(kDrone1, kNull).has_value());
  CHECK(rig.take_log() == Log{"O 01 [FF] 100", "I 81 64 14"});
}

TEST_CASE("a drain that finds nothing is not an error") {
  Rig rig(kCr2);
  REQUIRE(rig.radio->send(kDrone1, kNull).has_value());  // IN timeout
  rig.take_log();
  rig.answer({0x02, 0x01});
  // The drain read times out (nothing pending)... but the scripted answer would be taken
  // by it, so script the drain's timeout explicitly.
  rig.script->in_answers.push_front(unexpected(UsbError::timeout));
  auto ack = rig.radio->send(kDrone1, kNull);
  REQUIRE(ack.has_value());
  CHECK(ack->acked);
  CHECK(rig.take_log() == Log{"I 81 64 1", "O 01 [09 12 50 E7 E7 E7 E7 01 FF] 100", "I 81 64 14"});
  CHECK(rig.radio->stats().stale_answers == 0);
  CHECK(rig.radio->stats().in_timeouts == 1);
}

TEST_CASE("no_device propagates and stays") {
  Rig rig(kPa);
  rig.script->every_transfer = UsbError::no_device;
  auto r = rig.radio->send(kDrone1, kNull);
  REQUIRE_FALSE(r.has_value());
  CHECK(r.error() == UsbError::no_device);
  CHECK(rig.radio->device_lost());
  CHECK(rig.take_log() == Log{"C 01 0050 [] 1000"});

  // Even if the device answered again, nothing touches it any more.
  rig.script->every_transfer.reset();
  CHECK(rig.radio->send(kDrone1, kNull).error() == UsbError::no_device);
  CHECK(rig.radio->broadcast(kDrone1, kNull).error() == UsbError::no_device);
  CHECK(rig.radio->init().error() == UsbError::no_device);
  CHECK(rig.radio->set_power(1).error() == UsbError::no_device);
  CHECK(rig.radio->set_arc(1).error() == UsbError::no_device);
  CHECK(rig.radio->set_ard_bytes(1).error() == UsbError::no_device);
  CHECK(rig.take_log().empty());
  CHECK(rig.radio->stats().errors == 1);
  CHECK(rig.radio->info().bcd_device == kPa);  // still there for reporting
}

TEST_CASE("bulk errors are returned, not sticky") {
  Rig rig(kPa);
  rig.script->next_bulk_out_error = UsbError::io;
  CHECK(rig.radio->send(kDrone1, kNull).error() == UsbError::io);
  rig.script->in_answers.push_back(unexpected(UsbError::pipe));
  CHECK(rig.radio->send(kDrone1, kNull).error() == UsbError::pipe);
  rig.answer({0x01});
  CHECK(rig.radio->send(kDrone1, kNull)->acked);
  CHECK(rig.radio->stats().errors == 2);
  CHECK_FALSE(rig.radio->device_lost());

  rig.script->short_writes = true;
  CHECK(rig.radio->send(kDrone1, kNull).error() == UsbError::io);
}

TEST_CASE("a timed-out OUT schedules a drain before the next exchange") {
  Rig rig(kPa);
  rig.script->next_bulk_out_error = UsbError::timeout;
  CHECK(rig.radio->send(kDrone1, kNull).error() == UsbError::timeout);
  rig.take_log();
  rig.answer({0x00});  // the late answer
  rig.answer({0x01});
  CHECK(rig.radio->send(kDrone1, kNull)->acked);
  CHECK(rig.take_log() == Log{"I 81 64 1", "O 01 [FF] 100", "I 81 64 14"});
}

TEST_CASE("arguments the dongle cannot take are refused without a transfer") {
  Rig pa(kPa);
  Rig cr2(kCr2);
  const Bytes too_long(33, 0x00);
  RadioTarget ch126 = kDrone1, ch101 = kDrone1, ch100 = kDrone1, wide = kDrone1, slow = kDrone1;
  ch126.channel = 126;
  ch101.channel = 101;
  ch100.channel = 100;
  wide.address = 0x10000000000;
  slow.rate = DataRate::rate_250k;

  CHECK(pa.radio->send(kDrone1, Bytes{}).error() == UsbError::other);
  CHECK(pa.radio->send(kDrone1, too_long).error() == UsbError::other);
  CHECK(pa.radio->send(ch126, kNull).error() == UsbError::other);
  CHECK(pa.radio->send(wide, kNull).error() == UsbError::other);
  CHECK(pa.radio->broadcast(kDrone1, kNull, too_long).error() == UsbError::other);
  CHECK(pa.radio->stats().rejected == 5);
  CHECK(pa.take_log().empty());

  CHECK(cr2.radio->send(ch101, kNull).error() == UsbError::other);
  CHECK(cr2.radio->send(slow, kNull).error() == UsbError::other);
  CHECK(cr2.radio->broadcast(ch101, kNull).error() == UsbError::other);
  CHECK(cr2.radio->stats().rejected == 3);
  CHECK(cr2.take_log().empty());
  CHECK(cr2.radio->stats().errors == 0);

  // The limits themselves are fine.
  pa.answer({0x01});
  RadioTarget ch125 = slow;
  ch125.channel = 125;
  CHECK(pa.radio->send(ch125, Bytes(32, 0x01))->acked);
  cr2.answer({0x02, 0x01});
  CHECK(cr2.radio->send(ch100, kNull)->acked);
}

TEST_CASE("channel scan on a PA at 2M: two passes (the firmware steps by 2), then restored") {
  Rig rig(kPa);
  rig.script->control_in_answers.push_back(bytes({80}));
  rig.script->control_in_answers.push_back(bytes({81, 97}));
  const auto found = rig.radio->scan_channels({DataRate::rate_2m, 0xE7E7E7E701, 0, 125, /*arc=*/1});
  REQUIRE(found.has_value());
  CHECK(*found == std::vector<int>{80, 81, 97});
  // 126 channels x 2 tries x 1 ms on top of the control timeout.
  CHECK(rig.take_log() == Log{
                              "C 01 0000 [] 1000",                // SET_RADIO_CHANNEL 0
                              "C 02 0000 [E7 E7 E7 E7 01] 1000",  // SET_RADIO_ADDRESS
                              "C 06 0001 [] 1000",                // SET_RADIO_ARC 1
                              "C 21 0000 007D [FF] 1252",         // even channels
                              "CI 21 64 1000",
                              "C 21 0001 007D [FF] 1252",  // odd channels
                              "CI 21 64 1000",
                              "C 06 0003 [] 1000",  // ARC back to 3
                          });
  // The dongle was left on a scanned channel: the next packet sets its channel again.
  rig.answer({0x01, 0xF3});
  REQUIRE(rig.radio->send(kDrone1, kNull).has_value());
  CHECK(rig.take_log() == Log{"C 01 0050 [] 1000", "O 01 [FF] 100", "I 81 64 14"});
}

TEST_CASE("channel scan on a 2.0 in inline mode: clamped to 100, inline mode back on") {
  Rig rig(kCr2);
  REQUIRE(rig.radio->inline_active());
  std::vector<int> many(64, 7);  // crazyradio-firmware issue #9: 64 bytes = an empty scan
  rig.script->control_in_answers.push_back(Bytes(many.begin(), many.end()));
  const auto found = rig.radio->scan_channels({DataRate::rate_1m, 0xE7E7E7E7E7, 0, 125, 1});
  REQUIRE(found.has_value());
  CHECK(found->empty());
  CHECK(rig.take_log() == Log{
                              "C 01 0000 [] 1000",
                              "C 03 0001 [] 1000",  // SET_DATA_RATE 1M
                              "C 02 0000 [E7 E7 E7 E7 E7] 1000",
                              "C 10 0001 [] 1000",  // ACK_ENABLE: unknown after inline
                              "C 06 0001 [] 1000",
                              "C 21 0000 0064 [FF] 1202",  // one pass, 0..100
                              "CI 21 64 1000", "C 06 0003 [] 1000",
                              "C 23 0001 [] 1000",  // SET_INLINE_MODE on again
                          });
  CHECK(rig.radio->inline_active());

  // A 5.4 goes back to mode 2, with the RSSI.
  Rig rssi(kCr2Rssi);
  rssi.script->control_in_answers.push_back(Bytes(many.begin(), many.end()));
  REQUIRE(rssi.radio->scan_channels({DataRate::rate_2m, 0xE7E7E7E7E7, 0, 100, 1}).has_value());
  const Log log = rssi.take_log();
  REQUIRE_FALSE(log.empty());
  CHECK(log.back() == "C 23 0002 [] 1000");
  CHECK(rssi.radio->rssi_active());
}

TEST_CASE("channel scan: arguments the dongle cannot take, no transfer") {
  Rig cr2(kCr2);
  CHECK(cr2.radio->scan_channels({DataRate::rate_250k, 0xE7E7E7E7E7, 0, 100, 1}).error() ==
        UsbError::other);
  CHECK(cr2.radio->scan_channels({DataRate::rate_2m, 0xE7E7E7E7E7, 10, 9, 1}).error() ==
        UsbError::other);
  CHECK(cr2.radio->scan_channels({DataRate::rate_2m, 0xE7E7E7E7E7, 0, 126, 1}).error() ==
        UsbError::other);
  CHECK(cr2.radio->scan_channels({DataRate::rate_2m, 0x1E7E7E7E7E7, 0, 100, 1}).error() ==
        UsbError::other);
  CHECK(cr2.radio->scan_channels({DataRate::rate_2m, 0xE7E7E7E7E7, 0, 100, 16}).error() ==
        UsbError::other);
  CHECK(cr2.take_log().empty());
  CHECK(cr2.radio->stats().rejected == 5);
  // Above the 2.0's last channel: nothing to scan, nothing sent.
  const auto none = cr2.radio->scan_channels({DataRate::rate_2m, 0xE7E7E7E7E7, 101, 125, 1});
  REQUIRE(none.has_value());
  CHECK(none->empty());
  CHECK(cr2.take_log().empty());
}

TEST_CASE("custom timeouts are the ones passed to the device") {
  auto script = std::make_shared<Script>();
  CrazyradioTimeouts t;
  t.control = UsbTimeout(50);
  t.bulk_out = UsbTimeout(7);
  t.bulk_in_base = UsbTimeout(40);
  t.drain = UsbTimeout(3);
  Crazyradio radio(std::make_unique<FakeDevice>(kPa, script), t);
  REQUIRE(radio.set_arc(3).has_value());
  REQUIRE(radio.send(kDrone1, kNull).has_value());  // IN times out
  REQUIRE(radio.send(kDrone1, kNull).has_value());
  CHECK(script->log == Log{"C 06 0003 [] 50", "C 01 0050 [] 50", "C 03 0002 [] 50",
                           "C 02 0000 [E7 E7 E7 E7 01] 50", "C 10 0001 [] 50", "O 01 [FF] 7",
                           "I 81 64 44", "I 81 64 3", "O 01 [FF] 7", "I 81 64 44"});
}

TEST_CASE("send before init works in legacy mode with what it needs") {
  Rig rig(kCr2, false);
  rig.answer({0x01});
  REQUIRE(rig.radio->send(kDrone1, kNull).has_value());
  CHECK(rig.take_log() == Log{"C 01 0050 [] 1000", "C 03 0002 [] 1000",
                              "C 02 0000 [E7 E7 E7 E7 01] 1000", "C 10 0001 [] 1000",
                              "O 01 [FF] 100", "I 81 64 14"});
}

}  // namespace
}  // namespace flockd::crtp
