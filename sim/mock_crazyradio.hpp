#pragma once
// A Crazyradio behind the UsbDevice seam, answering vendor requests and bulk transfers the
// way the Crazyradio PA (nRF24LU1+, firmware 0.5x or 99.55) or the Crazyradio 2.0
// (nRF52840, firmware 1.x or 5.x) firmware does, chosen by bcdDevice
// (crazyflie-protocol.md 1.2-1.8, docs/mock-radio.md): legacy bulk exchange with the status
// byte or the single 0x00, no-ack packets with no answer, the two-packet broadcast split,
// Crazyradio 2.0 inline mode and its quirks (channel > 100 and 250K stored but not sent).
// Radio packets go to a RadioMedium.
//
// Timing: every transfer sleeps on the Clock (a SimulatedClock moves, a SteadyClock
// sleeps): control transfers and the bulk OUT and IN halves cost fixed times (a bulk OUT's
// time is paid by the next transfer, so an exchange is one sleep), and each
// retransmission the retry delay (ARD) plus any latency the addressed Crazyflie injects.
// An answer is ready only when its air time is over: an IN read that gives up earlier
// times out, and the late answer waits for the next read.
//
// Faults: unplug (every call no_device until replug), stall (every transfer times out
// after its timeout, a hung dongle), pipe errors (the next N transfers), now or at given
// times. Thread-safe; never sleeps while holding its lock.

#include <array>
#include <chrono>
#include <cstdint>
#include <memory>
#include <mutex>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

#include "base/clock.hpp"
#include "base/result.hpp"
#include "crtp/usb_device.hpp"
#include "sim/radio_medium.hpp"
#include "sim/random.hpp"

namespace flockd::sim {

enum class MockRadioFamily {
  crazyradio_pa,  // bcdDevice major 0x00 (0.5x) or 0x99 (99.55)
  crazyradio2,    // anything else: 1.x builds report the Zephyr version (3.2), then 5.x
};
std::string_view to_string(MockRadioFamily f);

// What the firmware of a given bcdDevice does.
struct MockRadioFeatures {
  MockRadioFamily family = MockRadioFamily::crazyradio2;
  int major = 0;  // BCD digits: 0x9955 -> 99.55, 0x0504 -> 5.4
  int minor = 0;
  bool two_packet_broadcast = false;    // no-ack OUT > 32 bytes split in halves (PA 99.55, CR2)
  bool set_mode = false;                // 0x22 accepted (PA 99.55, CR2)
  int inline_max_mode = 0;              // SET_INLINE_MODE: 0 stalls; 1 (>= 5.1); 2 RSSI (>= 5.3)
  bool packet_loss_simulation = false;  // 0x30 (CR2 >= 5.0)
  bool radio_mode_request = false;      // 0x24 (CR2 >= 5.4)
  bool repeats_no_ack = false;          // CR2 1.x sends no-ack packets ARC+1 times
  int max_channel = 125;                // packets on higher channels are not sent (CR2: 100)
  bool rate_250k = true;                // CR2 stores 250K but sends nothing
  int default_channel = 2;              // power-on channel (CR2 5.x: 42)
  bool operator==(const MockRadioFeatures&) const = default;
};
MockRadioFeatures mock_radio_features(std::uint16_t bcd_device);

struct MockRadioTiming {
  Nanos control_transfer{0};  // one vendor request
  Nanos bulk_out{0};          // an OUT transfer, one radio attempt included
  Nanos bulk_in{0};           // the IN half of an exchange
  Nanos extra_packet{0};      // the second packet of a split broadcast
  bool operator==(const MockRadioTiming&) const = default;
};
// Crazyradio 2.0: control 2.5 ms, bulk OUT + IN 0.7 ms (crazyradio2-firmware issue #9).
// Crazyradio PA: control 1 ms (the PA protocol doc: "about 1ms"); bulk as the 2.0
// (no measured figure found). extra_packet 0.2 ms for both.
MockRadioTiming default_mock_timing(std::uint16_t bcd_device);

// ---- Faults ----
struct DongleUnplug {};
struct DongleReplug {};  // power cycle: settings back to power-on defaults, faults cleared
struct DongleStall {
  bool stalled = true;
};
struct DonglePipeErrors {
  int count = 1;  // the next `count` transfers fail with UsbError::pipe
};
using DongleFault = std::variant<DongleUnplug, DongleReplug, DongleStall, DonglePipeErrors>;
struct ScheduledDongleFault {
  Nanos at{0};
  DongleFault fault;
};

struct MockCrazyradioConfig {
  std::uint16_t bcd_device = 0x0504;  // Crazyradio 2.0 firmware 5.4
  std::string serial = "MOCK000000";
  std::uint8_t bus = 1;
  std::uint8_t address = 1;
  std::optional<MockRadioTiming> timing;  // default_mock_timing(bcd_device) when empty
  std::uint64_t seed = 1;                 // the loss simulation's generator
  std::vector<ScheduledDongleFault> faults;
};

// The dongle's radio settings as its firmware holds them.
struct MockRadioSettings {
  int channel = 2;
  int data_rate = 2;  // 0 = 250K, 1 = 1M, 2 = 2M
  std::array<std::uint8_t, 5> address{0xE7, 0xE7, 0xE7, 0xE7, 0xE7};
  int power = 3;
  int arc = 3;
  std::uint8_t ard = 0xA0;  // raw SET_RADIO_ARD value (PA); ignored by the 2.0
  bool ack_enabled = true;
  bool cont_carrier = false;
  int inline_mode = 0;  // 0 off, 1, 2 (with RSSI)
  int mode = 0;         // SET_MODE (0 legacy); other modes are not modelled
  int radio_mode = 0;   // SET_RADIO_MODE (0 PTX, 1 sniffer: not modelled)
  int packet_loss_percent = 0;
  int ack_loss_percent = 0;
  std::uint64_t address_value() const;  // the 40-bit number (first byte most significant)
  bool operator==(const MockRadioSettings&) const = default;
};

struct MockRadioCounters {
  std::uint64_t control_transfers = 0;
  std::uint64_t stalled_requests = 0;  // answered with a STALL (UsbError::pipe)
  std::uint64_t bulk_out = 0;
  std::uint64_t bulk_in = 0;
  std::uint64_t in_timeouts = 0;
  std::uint64_t packets = 0;  // radio packets put on air (split halves count twice)
  std::uint64_t acked = 0;
  std::uint64_t not_acked = 0;
  std::uint64_t retries = 0;           // retransmissions, summed
  std::uint64_t answers_replaced = 0;  // PA: an unread answer overwritten by a newer one
  std::uint64_t answers_dropped = 0;   // CR2: a newer answer dropped, the unread one kept
  std::uint64_t fault_errors = 0;      // transfers failed by an injected fault
  bool operator==(const MockRadioCounters&) const = default;
};

class MockCrazyradio final : public crtp::UsbDevice {
 public:
  // libusb's timeout 0 means "forever"; the mock gives up after this instead.
  static constexpr crtp::UsbTimeout kUnlimitedTimeoutStandIn{5000};

  // medium may be null: the air is empty, nothing is ever acked.
  MockCrazyradio(MockCrazyradioConfig config, RadioMedium* medium, Clock& clock);
  MockCrazyradio(std::uint16_t bcd_device, std::string serial, RadioMedium* medium, Clock& clock);

  // ---- UsbDevice ----
  const crtp::UsbDeviceInfo& info() const override { return info_; }
  Result<void, crtp::UsbError> control_out(std::uint8_t request, std::uint16_t value,
                                           std::uint16_t index, std::span<const std::uint8_t> data,
                                           crtp::UsbTimeout timeout) override;
  Result<std::size_t, crtp::UsbError> control_in(std::uint8_t request, std::uint16_t value,
                                                 std::uint16_t index, std::span<std::uint8_t> data,
                                                 crtp::UsbTimeout timeout) override;
  Result<std::size_t, crtp::UsbError> bulk_out(std::uint8_t endpoint,
                                               std::span<const std::uint8_t> data,
                                               crtp::UsbTimeout timeout) override;
  Result<std::size_t, crtp::UsbError> bulk_in(std::uint8_t endpoint, std::span<std::uint8_t> data,
                                              crtp::UsbTimeout timeout) override;

  // ---- Faults ----
  void apply_fault(const DongleFault& fault);
  void unplug() { apply_fault(DongleUnplug{}); }
  void replug() { apply_fault(DongleReplug{}); }
  void set_stalled(bool stalled) { apply_fault(DongleStall{stalled}); }
  void fail_next_with_pipe(int count) { apply_fault(DonglePipeErrors{count}); }
  void schedule_fault(Nanos at, DongleFault fault);
  // Applies scheduled faults whose time has come (transfers do this themselves).
  void apply_due_faults();

  // ---- Observation ----
  bool plugged() const;
  // Increments on every replug: a handle opened before it is stale (MockUsbBackend).
  std::uint64_t generation() const;
  const MockRadioFeatures& features() const { return features_; }
  const MockRadioTiming& timing() const { return timing_; }
  MockRadioSettings settings() const;
  // The channel the radio transmits on. Usually settings().channel; on a Crazyradio 2.0
  // in legacy mode a scan leaves it on the scan's last channel (legacy_usb.c).
  int tuned_channel() const;
  MockRadioCounters counters() const;
  // Per retransmission: the PA's ARD for its data rate, 500 us on the 2.0.
  Nanos retry_delay() const;

  // For MockUsbBackend: one open handle per plug generation. False if already claimed or
  // the generation is stale.
  bool try_claim(std::uint64_t generation);
  void release_claim(std::uint64_t generation);

 private:
  struct Answer {
    std::array<std::uint8_t, 64> bytes{};
    std::size_t size = 0;
    Nanos ready{0};
  };
  enum class Gate { ok, no_device, stalled, pipe };

  Gate gate_locked();
  crtp::UsbError fail(Gate g, crtp::UsbTimeout timeout, Nanos base_cost);
  void apply_locked(const DongleFault& fault);
  void apply_due_faults_locked();
  bool vendor_request_locked(std::uint8_t request, std::uint16_t value, std::uint16_t index,
                             std::span<const std::uint8_t> data, Nanos& extra_time);
  // One firmware OUT (at most 64 bytes) at the clock's time; returns its air time.
  Nanos process_out_locked(std::span<const std::uint8_t> data);
  Nanos legacy_out_locked(std::span<const std::uint8_t> data);
  Nanos inline_out_locked(std::span<const std::uint8_t> data);
  AirResult send_locked(std::span<const std::uint8_t> payload, bool ack, Nanos& air);
  Nanos scan_locked(int start, int stop, std::span<const std::uint8_t> payload);
  bool settings_sendable() const;  // CR2: rate not 250K, channel <= max
  void post_answer_locked(std::span<const std::uint8_t> bytes, Nanos ready);
  void power_on_locked();
  Nanos retry_delay_locked() const;
  Nanos effective(crtp::UsbTimeout t) const;
  // The time a bulk OUT still owes (0 when it is over); clears it.
  Nanos take_debt_locked();
  void sleep(Nanos d);

  const MockRadioFeatures features_;
  const MockRadioTiming timing_;
  const crtp::UsbDeviceInfo info_;
  RadioMedium* const medium_;
  Clock& clock_;

  mutable std::mutex mutex_;
  SimRng rng_;
  MockRadioSettings settings_;
  int tuned_channel_ = 2;              // the frequency the radio is on (CR2: not above 100)
  std::array<std::uint8_t, 5> ep0_{};  // PA: a short address write keeps the old tail
  std::optional<Answer> answer_;
  Nanos radio_busy_until_{0};
  Nanos debt_until_{0};    // a bulk OUT's time, paid by the next transfer's sleep
  Nanos answer_delay_{0};  // while an OUT is handled: its answer is ready this much later
  std::vector<std::uint8_t> scan_result_;
  bool plugged_ = true;
  bool bootloader_ = false;
  bool stalled_ = false;
  int pipe_errors_ = 0;
  std::uint64_t generation_ = 0;
  bool claimed_ = false;
  std::vector<ScheduledDongleFault> scheduled_;
  MockRadioCounters counters_;
};

// A UsbBackend over a set of mock dongles, with plug/unplug producing hotplug events.
// Dongles added are present from the start (no arrival event, like devices present at
// libusb_init); later unplugs and replugs, direct or scheduled, are reported by
// poll_hotplug. An opened handle dies with an unplug: after a replug the dongle must be
// opened again. One open handle per dongle at a time (a second open is UsbError::busy).
class MockUsbBackend final : public crtp::UsbBackend {
 public:
  MockUsbBackend() = default;

  void add(std::shared_ptr<MockCrazyradio> dongle);
  std::shared_ptr<MockCrazyradio> find(std::string_view serial) const;
  void unplug(std::string_view serial);
  void replug(std::string_view serial);

  std::vector<crtp::UsbDeviceInfo> list(std::uint16_t vendor_id, std::uint16_t product_id) override;
  Result<std::unique_ptr<crtp::UsbDevice>, crtp::UsbError> open(
      const crtp::UsbDeviceInfo& device) override;
  std::vector<crtp::UsbHotplugEvent> poll_hotplug() override;

 private:
  struct Entry {
    std::shared_ptr<MockCrazyradio> dongle;
    bool reported_plugged = true;
    std::uint64_t reported_generation = 0;
  };
  mutable std::mutex mutex_;
  std::vector<Entry> dongles_;
};

}  // namespace flockd::sim
