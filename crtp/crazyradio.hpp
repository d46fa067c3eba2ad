#pragma once
// The Crazyradio driver over the UsbDevice seam: radio settings (cached, so no control
// transfer is repeated), one packet exchange with its ack, broadcasts (no ack, two packets
// per transfer where the firmware allows), and Crazyradio 2.0 inline mode, where the
// settings travel with every packet. The same code drives a real dongle through libusb and
// the mock Crazyradio.

#include <chrono>
#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <string_view>
#include <vector>

#include "base/result.hpp"
#include "crtp/packet.hpp"
#include "crtp/uri.hpp"
#include "crtp/usb_device.hpp"

namespace flockd::crtp {

enum class RadioModel {
  crazyradio_pa_old,  // CR-PA firmware 0.5x: no reliable no-ack, no two-packet broadcast
  crazyradio_pa,      // CR-PA firmware 99.55
  crazyradio2_early,  // CR2 firmware 1.x (bcdDevice = Zephyr version, e.g. 3.2)
  crazyradio2,        // CR2 firmware >= 5.0
  unknown,
};
std::string_view to_string(RadioModel m);

// What bcdDevice says about a dongle (docs: crazyflie-protocol.md 1.2).
struct RadioFirmware {
  RadioModel model = RadioModel::unknown;
  int major = 0, minor = 0;  // as printed: 99.55, 0.53, 5.4
  bool broadcast_two_per_transfer = false;
  bool inline_mode = false;             // CR2 >= 5.1
  bool inline_rssi = false;             // CR2 >= 5.3: inline mode 2 gives each ack's RSSI
  bool packet_loss_simulation = false;  // CR2 >= 5.0
  int max_channel = 125;                // 100 on CR2
  // CR2 accepts SET_DATA_RATE 250K but then never transmits (and, in legacy mode, leaves a
  // 0x00 answer even for no-ack packets), so the driver refuses 250K there.
  bool rate_250k = true;
  bool operator==(const RadioFirmware&) const = default;
};
// bcdDevice high byte = major, low byte = minor, each read as two BCD digits (0x9955 ->
// 99.55, 0x0504 -> 5.4). A byte that is not BCD gives RadioModel::unknown.
RadioFirmware classify_firmware(std::uint16_t bcd_device);

// Vendor requests (bmRequestType 0x40) the driver sends (crazyflie-protocol.md 1.3).
enum class RadioRequest : std::uint8_t {
  set_radio_channel = 0x01,
  set_radio_address = 0x02,  // 5 data bytes
  set_data_rate = 0x03,
  set_radio_power = 0x04,
  set_radio_ard = 0x05,
  set_radio_arc = 0x06,
  ack_enable = 0x10,
  set_cont_carrier = 0x20,
  channel_scan = 0x21,  // OUT: start a scan; IN: its result
  set_mode = 0x22,
  set_inline_mode = 0x23,             // CR2 >= 5.1; stalls elsewhere
  set_radio_mode = 0x24,              // CR2 >= 5.4 (sniffer)
  set_packet_loss_simulation = 0x30,  // CR2 >= 5.0; a different request on the PA
  launch_bootloader = 0xFF,
};
std::string_view to_string(RadioRequest r);

// USB timeouts. Control transfers as cflib/link-cpp. The IN timeout after a unicast OUT is
// short (an answer normally comes within a few ms) and grows with ARC and 250K air time;
// an IN timeout there means "no answer", reported as not acked and counted.
inline constexpr UsbTimeout kRadioControlTimeout{1000};
inline constexpr UsbTimeout kRadioBulkOutTimeout{100};
inline constexpr UsbTimeout kRadioBulkInBaseTimeout{10};
// After an IN timeout the late answer may still arrive; one read this short before the next
// exchange swallows it so it is not taken for the next packet's ack.
inline constexpr UsbTimeout kRadioDrainTimeout{1};

// The timeouts one Crazyradio uses; the defaults above unless a test or an unusual host
// needs more slack (e.g. an emulated device).
struct CrazyradioTimeouts {
  UsbTimeout control = kRadioControlTimeout;
  UsbTimeout bulk_out = kRadioBulkOutTimeout;
  UsbTimeout bulk_in_base = kRadioBulkInBaseTimeout;  // + (ARC+1) x 1 ms (x 3 ms at 250K)
  UsbTimeout drain = kRadioDrainTimeout;
};

// Where one packet goes.
struct RadioTarget {
  int channel = 80;
  DataRate rate = DataRate::rate_2m;
  std::uint64_t address = 0xE7E7E7E7E7;
  bool operator==(const RadioTarget&) const = default;
};

// kBroadcastAddress (0xFFE7E7E7E7) comes from crtp/uri.hpp.

// The result of one unicast exchange.
struct RadioAck {
  bool acked = false;
  bool power_detector = false;    // status bit 1
  std::optional<int> rssi_dbm;    // inline mode 2 (CR2 >= 5.3): the ack's signal, -60 dBm
  int retries = 0;                // status bits 4..7 (the configured ARC when not acked)
  SmallBytes<32> payload;         // ack payload (CRTP header first), possibly empty
  bool invalid_settings = false;  // inline status bit 2: the dongle refused rate/channel
};

// One firmware channel scan (START_SCAN_CHANNELS then GET_SCAN_CHANNELS): the dongle sends
// the probe on every channel of [first, last] at `rate` to `address` and lists the channels
// on which something acked.
struct ChannelScanRequest {
  DataRate rate = DataRate::rate_2m;
  std::uint64_t address = 0xE7E7E7E7E7;
  int first = 0;
  int last = 125;  // clamped to the dongle's max_channel
  int arc = 1;     // retries per channel while scanning (cflib scans with 1)
  bool operator==(const ChannelScanRequest&) const = default;
};

struct CrazyradioStats {
  std::uint64_t control_transfers = 0;
  std::uint64_t bulk_out = 0;
  std::uint64_t bulk_in = 0;                  // includes drain reads
  std::uint64_t errors = 0;                   // UsbErrors returned by the device
  std::uint64_t in_timeouts = 0;              // unicast IN timeouts, reported as "not acked"
  std::uint64_t consecutive_in_timeouts = 0;  // reset by any answer; a hung dongle grows it
  std::uint64_t stale_answers = 0;            // late answers swallowed by a drain read
  std::uint64_t malformed_answers = 0;        // IN data that is not the protocol: "not acked"
  std::uint64_t rejected = 0;                 // calls refused before any transfer (bad arguments)
};

// Errors: every UsbError of the device is returned as a value. Arguments the dongle cannot
// take (packet not 1..32 bytes, channel above firmware().max_channel, address above 40 bits,
// 250K on a CR2, power/ARC/ARD out of range) return UsbError::other without any transfer
// and count in stats().rejected. After UsbError::no_device every call returns no_device
// without touching the device (the object stays for reporting; re-open to recover).
// Answers that are not the protocol (malformed, or an IN timeout) are "not acked", counted.
// Not thread-safe: one radio worker owns it. Never sleeps; blocks at most for USB timeouts.
class Crazyradio {
 public:
  // Takes the opened device; runs nothing until init().
  explicit Crazyradio(std::unique_ptr<UsbDevice> device, CrazyradioTimeouts timeouts = {});

  // The open-time sequence (data rate, channel, carrier off, address, power, ARC, ARD, ack
  // enable), then inline mode on a Crazyradio 2.0 that has it: mode 2, with each ack's RSSI,
  // from firmware 5.3, else mode 1 (a stall of mode 2 falls back to mode 1, a stall of mode
  // 1 to legacy mode; both remembered for later init() calls). Forgets all cached settings first,
  // so calling it again after a fault re-applies everything.
  Result<void, UsbError> init();

  const RadioFirmware& firmware() const { return firmware_; }
  const UsbDeviceInfo& info() const { return device_->info(); }
  const CrazyradioStats& stats() const { return stats_; }
  bool inline_active() const { return inline_; }
  bool rssi_active() const { return inline_ && inline_rssi_; }  // acks carry rssi_dbm
  bool device_lost() const { return dead_; }                    // no_device was seen

  // One packet (1..32 bytes, CRTP header first) with ack. Settings are changed only when
  // they differ from the dongle's current ones (or travel inline).
  Result<RadioAck, UsbError> send(const RadioTarget& to, std::span<const std::uint8_t> packet);

  // No ack. With `second`, both packets go in one USB transfer where the firmware allows
  // (legacy mode), they have the same length and together exceed 32 bytes (the firmware
  // splits only transfers longer than 32); otherwise two transfers.
  Result<void, UsbError> broadcast(const RadioTarget& to, std::span<const std::uint8_t> packet,
                                   std::optional<std::span<const std::uint8_t>> second = {});

  // A firmware channel scan with the CRTP null packet [0xFF] as probe; the answering
  // channels in increasing order. What the firmwares do, and how the driver evens it out
  // (docs: crazyflie-protocol.md 1.3; crazyradio-firmware main.c, crazyradio2 legacy_usb.c):
  //   - the PA steps by 2 channels at 2M, so the driver scans twice (even, then odd);
  //   - the 2.0 keeps transmitting on channel 100 for channels above it, so the range is
  //     clamped to firmware().max_channel;
  //   - a result longer than 63 bytes is a host bug on an empty scan (firmware issue #9):
  //     nothing found;
  //   - both leave the radio on the last scanned channel (the 2.0 without saying so), so the
  //     cached channel is forgotten; the ARC is set back, and inline mode (left for the
  //     scan, which runs on the legacy settings) is switched on again.
  // Rejected without any transfer: 250K where the dongle cannot send it, a range outside
  // 0..125 or reversed, an ARC outside 0..15, an address above 40 bits.
  Result<std::vector<int>, UsbError> scan_channels(const ChannelScanRequest& request);

  Result<void, UsbError> set_power(int level);      // 0..3
  Result<void, UsbError> set_arc(int retries);      // 0..15
  Result<void, UsbError> set_ard_bytes(int bytes);  // ack payload length the ARD allows

  // The bulk IN timeout used after a unicast OUT at `rate` with the current ARC.
  UsbTimeout in_timeout(DataRate rate) const;

 private:
  struct Settings {
    std::optional<int> channel;
    std::optional<DataRate> rate;
    std::optional<std::uint64_t> address;
    std::optional<bool> ack;
    std::optional<int> power, arc, ard;
  };
  Result<void, UsbError> apply(const RadioTarget& to, bool ack);
  Result<void, UsbError> control(std::uint8_t request, std::uint16_t value,
                                 std::span<const std::uint8_t> data = {});
  Result<void, UsbError> control(RadioRequest request, std::uint16_t value,
                                 std::span<const std::uint8_t> data = {});
  Result<void, UsbError> bulk_out(std::span<const std::uint8_t> data);
  // nullopt: the IN timed out (counted; a drain is scheduled).
  Result<std::optional<std::size_t>, UsbError> bulk_in(std::span<std::uint8_t> data,
                                                       UsbTimeout timeout);
  Result<void, UsbError> drain();
  Result<void, UsbError> enable_inline();
  Result<RadioAck, UsbError> exchange_inline(const RadioTarget& to,
                                             std::span<const std::uint8_t> packet, bool ack);
  Result<void, UsbError> set_cached(RadioRequest request, std::optional<int>& cached, int value,
                                    std::uint16_t wire_value);
  bool valid(const RadioTarget& to, std::span<const std::uint8_t> packet) const;
  UsbError failed(UsbError e);

  std::unique_ptr<UsbDevice> device_;
  CrazyradioTimeouts timeouts_;
  RadioFirmware firmware_;
  Settings current_;
  bool inline_ = false;
  bool inline_refused_ = false;  // SET_INLINE_MODE stalled once: stay in legacy mode
  bool inline_rssi_ = false;     // inline mode 2: the IN header has the RSSI byte
  bool rssi_refused_ = false;    // SET_INLINE_MODE 2 stalled once: mode 1 from then on
  bool dead_ = false;
  bool drain_pending_ = false;
  int arc_ = 3;
  CrazyradioStats stats_;
};

}  // namespace flockd::crtp
