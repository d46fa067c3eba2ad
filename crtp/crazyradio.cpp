#include "crtp/crazyradio.hpp"

#include <algorithm>
#include <array>
#include <cassert>
#include <tuple>
#include <utility>

namespace flockd::crtp {

namespace {

constexpr std::size_t kMaxRadioPayload = 32;
constexpr std::size_t kInlineOutHeader = 8;     // length, flags, channel, 5 address bytes
constexpr std::size_t kInlineInHeader = 2;      // length, status
constexpr std::size_t kInlineInHeaderRssi = 3;  // length, status, RSSI (inline mode 2)
constexpr std::uint8_t kInlineFlagAck = 0x10;
constexpr std::uint8_t kStatusAck = 0x01;
constexpr std::uint8_t kStatusPower = 0x02;
constexpr std::uint8_t kStatusInvalidSettings = 0x04;
constexpr std::uint64_t kMaxAddress = 0xFFFFFFFFFF;  // 40 bits
constexpr std::size_t kMaxScanResult = 63;           // channels one scan lists

// The open-time values (crazyflie-protocol.md 1.3), as cflib and link-cpp send them.
constexpr int kInitChannel = 2;
constexpr std::uint64_t kInitAddress = 0xE7E7E7E7E7;
constexpr int kInitPower = 3;  // 0 dBm
constexpr int kInitArc = 3;
constexpr int kInitArdBytes = 32;
constexpr std::uint16_t kArdBytesFlag = 0x80;

// -1 if the byte is not two BCD digits.
int bcd_byte(std::uint8_t b) {
  const int hi = b >> 4, lo = b & 0x0F;
  if (hi > 9 || lo > 9) return -1;
  return hi * 10 + lo;
}

std::uint8_t rate_code(DataRate r) {
  switch (r) {
    case DataRate::rate_250k:
      return 0;
    case DataRate::rate_1m:
      return 1;
    case DataRate::rate_2m:
      return 2;
  }
  return 2;
}

// Written order: byte 0 = bits 39..32 (crazyflie-protocol.md 1.4).
std::array<std::uint8_t, 5> address_bytes(std::uint64_t a) {
  std::array<std::uint8_t, 5> out{};
  for (std::size_t i = 0; i < out.size(); ++i) {
    out[i] = static_cast<std::uint8_t>(a >> (8 * (out.size() - 1 - i)));
  }
  return out;
}

}  // namespace

std::string_view to_string(RadioModel m) {
  switch (m) {
    case RadioModel::crazyradio_pa_old:
      return "crazyradio_pa_old";
    case RadioModel::crazyradio_pa:
      return "crazyradio_pa";
    case RadioModel::crazyradio2_early:
      return "crazyradio2_early";
    case RadioModel::crazyradio2:
      return "crazyradio2";
    case RadioModel::unknown:
      return "unknown";
  }
  return "?";
}

std::string_view to_string(RadioRequest r) {
  switch (r) {
    case RadioRequest::set_radio_channel:
      return "SET_RADIO_CHANNEL";
    case RadioRequest::set_radio_address:
      return "SET_RADIO_ADDRESS";
    case RadioRequest::set_data_rate:
      return "SET_DATA_RATE";
    case RadioRequest::set_radio_power:
      return "SET_RADIO_POWER";
    case RadioRequest::set_radio_ard:
      return "SET_RADIO_ARD";
    case RadioRequest::set_radio_arc:
      return "SET_RADIO_ARC";
    case RadioRequest::ack_enable:
      return "ACK_ENABLE";
    case RadioRequest::set_cont_carrier:
      return "SET_CONT_CARRIER";
    case RadioRequest::channel_scan:
      return "CHANNEL_SCAN";
    case RadioRequest::set_mode:
      return "SET_MODE";
    case RadioRequest::set_inline_mode:
      return "SET_INLINE_MODE";
    case RadioRequest::set_radio_mode:
      return "SET_RADIO_MODE";
    case RadioRequest::set_packet_loss_simulation:
      return "SET_PACKET_LOSS_SIMULATION";
    case RadioRequest::launch_bootloader:
      return "LAUNCH_BOOTLOADER";
  }
  return "?";
}

RadioFirmware classify_firmware(std::uint16_t bcd_device) {
  RadioFirmware f;
  const auto hi = static_cast<std::uint8_t>(bcd_device >> 8);
  const auto lo = static_cast<std::uint8_t>(bcd_device & 0xFF);
  const int major = bcd_byte(hi), minor = bcd_byte(lo);
  if (major < 0 || minor < 0) {
    f.major = hi;
    f.minor = lo;
    return f;  // unknown: legacy protocol only, no optional features
  }
  f.major = major;
  f.minor = minor;
  if (hi == 0x99) {
    // 99.55 was chosen so hosts can detect working no-ack and two-packet broadcast.
    f.model = RadioModel::crazyradio_pa;
    f.broadcast_two_per_transfer = true;
  } else if (hi == 0x00) {
    f.model = RadioModel::crazyradio_pa_old;
  } else if (major == 3) {
    // CR2 1.x reports the Zephyr kernel version here.
    f.model = RadioModel::crazyradio2_early;
    f.broadcast_two_per_transfer = true;  // the CR2 legacy path splits > 32-byte transfers
    f.max_channel = 100;
    f.rate_250k = false;
  } else if (major >= 5) {
    f.model = RadioModel::crazyradio2;
    f.broadcast_two_per_transfer = true;  // legacy mode only; never used while inline
    f.max_channel = 100;
    f.rate_250k = false;
    f.packet_loss_simulation = true;
    f.inline_mode = std::make_pair(major, minor) >= std::make_pair(5, 1);
    f.inline_rssi = std::make_pair(major, minor) >= std::make_pair(5, 3);
  }
  return f;
}

Crazyradio::Crazyradio(std::unique_ptr<UsbDevice> device, CrazyradioTimeouts timeouts)
    : device_(std::move(device)), timeouts_(timeouts) {
  assert(device_);
  firmware_ = classify_firmware(device_->info().bcd_device);
}

UsbError Crazyradio::failed(UsbError e) {
  ++stats_.errors;
  if (e == UsbError::no_device) dead_ = true;
  return e;
}

Result<void, UsbError> Crazyradio::control(std::uint8_t request, std::uint16_t value,
                                           std::span<const std::uint8_t> data) {
  if (dead_) return unexpected(UsbError::no_device);
  ++stats_.control_transfers;
  auto r = device_->control_out(request, value, 0, data, timeouts_.control);
  if (!r) return unexpected(failed(r.error()));
  return {};
}

Result<void, UsbError> Crazyradio::control(RadioRequest request, std::uint16_t value,
                                           std::span<const std::uint8_t> data) {
  return control(static_cast<std::uint8_t>(request), value, data);
}

Result<void, UsbError> Crazyradio::bulk_out(std::span<const std::uint8_t> data) {
  if (dead_) return unexpected(UsbError::no_device);
  ++stats_.bulk_out;
  auto r = device_->bulk_out(kCrazyradioBulkOut, data, timeouts_.bulk_out);
  if (!r) {
    // A timed-out OUT may still reach the radio and produce an answer later.
    if (r.error() == UsbError::timeout) drain_pending_ = true;
    return unexpected(failed(r.error()));
  }
  if (*r != data.size()) return unexpected(failed(UsbError::io));  // short write
  return {};
}

Result<std::optional<std::size_t>, UsbError> Crazyradio::bulk_in(std::span<std::uint8_t> data,
                                                                 UsbTimeout timeout) {
  if (dead_) return unexpected(UsbError::no_device);
  ++stats_.bulk_in;
  auto r = device_->bulk_in(kCrazyradioBulkIn, data, timeout);
  if (!r) {
    if (r.error() == UsbError::timeout) {
      ++stats_.in_timeouts;
      ++stats_.consecutive_in_timeouts;
      drain_pending_ = true;
      return std::optional<std::size_t>{};
    }
    return unexpected(failed(r.error()));
  }
  stats_.consecutive_in_timeouts = 0;
  return std::optional<std::size_t>{std::min(*r, data.size())};
}

Result<void, UsbError> Crazyradio::drain() {
  if (!drain_pending_) return {};
  drain_pending_ = false;
  std::array<std::uint8_t, 64> buf{};
  ++stats_.bulk_in;
  auto r = device_->bulk_in(kCrazyradioBulkIn, buf, timeouts_.drain);
  if (r) {
    ++stats_.stale_answers;
    return {};
  }
  if (r.error() == UsbError::timeout) return {};  // nothing was pending: the usual case
  return unexpected(failed(r.error()));
}

UsbTimeout Crazyradio::in_timeout(DataRate rate) const {
  // Worst case on air: ARC+1 attempts, each a packet plus the ack wait (CR-PA at 250K:
  // 1.5 ms wait + ~1.3 ms for 32 bytes); USB scheduling slack is the base.
  const int per_attempt_ms = rate == DataRate::rate_250k ? 3 : 1;
  return timeouts_.bulk_in_base + UsbTimeout((arc_ + 1) * per_attempt_ms);
}

bool Crazyradio::valid(const RadioTarget& to, std::span<const std::uint8_t> packet) const {
  if (packet.empty() || packet.size() > kMaxRadioPayload) return false;
  if (to.channel < 0 || to.channel > firmware_.max_channel) return false;
  if (to.address > kMaxAddress) return false;
  if (to.rate == DataRate::rate_250k && !firmware_.rate_250k) return false;
  return true;
}

Result<void, UsbError> Crazyradio::set_cached(RadioRequest request, std::optional<int>& cached,
                                              int value, std::uint16_t wire_value) {
  if (dead_) return unexpected(UsbError::no_device);
  if (cached == value) return {};
  cached.reset();  // unknown until the dongle has confirmed it
  if (auto r = control(request, wire_value); !r) return r;
  cached = value;
  return {};
}

Result<void, UsbError> Crazyradio::init() {
  if (dead_) return unexpected(UsbError::no_device);
  current_ = {};
  inline_ = inline_rssi_ = false;

  if (auto r = control(RadioRequest::set_data_rate, rate_code(DataRate::rate_2m)); !r) return r;
  current_.rate = DataRate::rate_2m;
  if (auto r = control(RadioRequest::set_radio_channel, kInitChannel); !r) return r;
  current_.channel = kInitChannel;
  if (auto r = control(RadioRequest::set_cont_carrier, 0); !r) return r;
  const auto addr = address_bytes(kInitAddress);
  if (auto r = control(RadioRequest::set_radio_address, 0, addr); !r) return r;
  current_.address = kInitAddress;
  if (auto r = set_power(kInitPower); !r) return r;
  if (auto r = set_arc(kInitArc); !r) return r;
  if (auto r = set_ard_bytes(kInitArdBytes); !r) return r;
  if (auto r = control(RadioRequest::ack_enable, 1); !r) return r;
  current_.ack = true;

  if (firmware_.inline_mode && !inline_refused_) return enable_inline();
  return {};
}

Result<void, UsbError> Crazyradio::enable_inline() {
  for (int mode = firmware_.inline_rssi && !rssi_refused_ ? 2 : 1; mode >= 1; --mode) {
    ++stats_.control_transfers;
    auto r = device_->control_out(static_cast<std::uint8_t>(RadioRequest::set_inline_mode),
                                  static_cast<std::uint16_t>(mode), 0, {}, timeouts_.control);
    if (r) {
      inline_ = true;
      inline_rssi_ = mode == 2;
      return {};
    }
    if (r.error() != UsbError::pipe) return unexpected(failed(r.error()));
    // Not supported after all (a stall is the firmware's "unknown value"): one mode less,
    // no error.
    (mode == 2 ? rssi_refused_ : inline_refused_) = true;
  }
  return {};
}

Result<std::vector<int>, UsbError> Crazyradio::scan_channels(const ChannelScanRequest& request) {
  if (dead_) return unexpected(UsbError::no_device);
  if ((request.rate == DataRate::rate_250k && !firmware_.rate_250k) || request.first < 0 ||
      request.last > 125 || request.first > request.last || request.arc < 0 || request.arc > 15 ||
      request.address > kMaxAddress) {
    ++stats_.rejected;
    return unexpected(UsbError::other);
  }
  std::vector<int> found;
  const int last = std::min(request.last, firmware_.max_channel);
  if (request.first > last) return found;

  const bool was_inline = inline_;
  if (inline_) {
    // Inline packets moved the dongle's settings; the vendor requests below leave inline
    // mode, and the cache starts from nothing.
    inline_ = false;
    current_ = {};
  }
  const int arc_before = arc_;
  RadioTarget target{request.first, request.rate, request.address};
  if (auto r = apply(target, true); !r) return unexpected(r.error());
  if (auto r = set_arc(request.arc); !r) return unexpected(r.error());

  const bool pa = firmware_.model == RadioModel::crazyradio_pa ||
                  firmware_.model == RadioModel::crazyradio_pa_old;
  const int passes = pa && request.rate == DataRate::rate_2m && request.first < last ? 2 : 1;
  // The control transfer lasts as long as the scan: every channel may take all its tries.
  const auto per_try = request.rate == DataRate::rate_250k ? std::chrono::milliseconds(3)
                                                           : std::chrono::milliseconds(1);
  const int channels = last - request.first + 1;
  const UsbTimeout scan_timeout{timeouts_.control.count() +
                                channels * (request.arc + 1) * per_try.count()};
  static constexpr std::array<std::uint8_t, 1> kProbe{0xFF};
  for (int pass = 0; pass < passes; ++pass) {
    ++stats_.control_transfers;
    current_.channel.reset();  // the dongle is left on a scanned channel, even on failure
    auto out = device_->control_out(static_cast<std::uint8_t>(RadioRequest::channel_scan),
                                    static_cast<std::uint16_t>(request.first + pass),
                                    static_cast<std::uint16_t>(last), kProbe, scan_timeout);
    if (!out) return unexpected(failed(out.error()));
    std::array<std::uint8_t, 64> result{};
    ++stats_.control_transfers;
    auto in = device_->control_in(static_cast<std::uint8_t>(RadioRequest::channel_scan), 0, 0,
                                  result, timeouts_.control);
    if (!in) return unexpected(failed(in.error()));
    if (*in > kMaxScanResult) continue;  // crazyradio-firmware issue #9: an empty scan
    for (std::size_t i = 0; i < *in; ++i) found.push_back(result[i]);
  }
  std::sort(found.begin(), found.end());
  found.erase(std::unique(found.begin(), found.end()), found.end());

  if (auto r = set_arc(arc_before); !r) return unexpected(r.error());
  if (was_inline) {
    if (auto r = enable_inline(); !r) return unexpected(r.error());
  }
  return found;
}

Result<void, UsbError> Crazyradio::set_power(int level) {
  if (dead_) return unexpected(UsbError::no_device);
  if (level < 0 || level > 3) {
    ++stats_.rejected;
    return unexpected(UsbError::other);
  }
  return set_cached(RadioRequest::set_radio_power, current_.power, level,
                    static_cast<std::uint16_t>(level));
}

Result<void, UsbError> Crazyradio::set_arc(int retries) {
  if (dead_) return unexpected(UsbError::no_device);
  if (retries < 0 || retries > 15) {
    ++stats_.rejected;
    return unexpected(UsbError::other);
  }
  auto r = set_cached(RadioRequest::set_radio_arc, current_.arc, retries,
                      static_cast<std::uint16_t>(retries));
  if (r) arc_ = retries;
  return r;
}

Result<void, UsbError> Crazyradio::set_ard_bytes(int bytes) {
  if (dead_) return unexpected(UsbError::no_device);
  if (bytes < 0 || bytes > static_cast<int>(kMaxRadioPayload)) {
    ++stats_.rejected;
    return unexpected(UsbError::other);
  }
  return set_cached(RadioRequest::set_radio_ard, current_.ard, bytes,
                    static_cast<std::uint16_t>(kArdBytesFlag | bytes));
}

// Legacy mode only: while inline, these requests would switch inline mode off.
Result<void, UsbError> Crazyradio::apply(const RadioTarget& to, bool ack) {
  assert(!inline_);
  if (current_.channel != to.channel) {
    current_.channel.reset();
    if (auto r = control(RadioRequest::set_radio_channel, static_cast<std::uint16_t>(to.channel));
        !r)
      return r;
    current_.channel = to.channel;
  }
  if (current_.rate != to.rate) {
    current_.rate.reset();
    if (auto r = control(RadioRequest::set_data_rate, rate_code(to.rate)); !r) return r;
    current_.rate = to.rate;
  }
  if (current_.address != to.address) {
    current_.address.reset();
    const auto addr = address_bytes(to.address);
    if (auto r = control(RadioRequest::set_radio_address, 0, addr); !r) return r;
    current_.address = to.address;
  }
  if (current_.ack != ack) {
    current_.ack.reset();
    if (auto r = control(RadioRequest::ack_enable, ack ? 1 : 0); !r) return r;
    current_.ack = ack;
  }
  return {};
}

Result<RadioAck, UsbError> Crazyradio::exchange_inline(const RadioTarget& to,
                                                       std::span<const std::uint8_t> packet,
                                                       bool ack) {
  std::array<std::uint8_t, kInlineOutHeader + kMaxRadioPayload> out{};
  out[0] = static_cast<std::uint8_t>(kInlineOutHeader + packet.size());
  out[1] = static_cast<std::uint8_t>(rate_code(to.rate) | (ack ? kInlineFlagAck : 0));
  out[2] = static_cast<std::uint8_t>(to.channel);
  const auto addr = address_bytes(to.address);
  std::copy(addr.begin(), addr.end(), out.begin() + 3);
  std::copy(packet.begin(), packet.end(), out.begin() + kInlineOutHeader);
  if (auto r = bulk_out(std::span(out).first(kInlineOutHeader + packet.size())); !r) {
    return unexpected(r.error());
  }

  // An answer comes for every inline OUT, also without ack.
  std::array<std::uint8_t, 64> in{};
  auto n = bulk_in(in, in_timeout(to.rate));
  if (!n) return unexpected(n.error());
  RadioAck result;
  result.retries = arc_;
  if (!*n) return result;
  const std::size_t size = **n;
  const std::size_t header = inline_rssi_ ? kInlineInHeaderRssi : kInlineInHeader;
  if (size < header || in[0] != size || size > header + kMaxRadioPayload) {
    ++stats_.malformed_answers;
    return result;
  }
  const std::uint8_t status = in[1];
  result.invalid_settings = (status & kStatusInvalidSettings) != 0;
  if (status & kStatusAck) {
    result.acked = true;
    result.power_detector = (status & kStatusPower) != 0;
    result.retries = status >> 4;
    // The magnitude: 60 is -60 dBm (legacy_usb.c; valid only on an acked packet).
    if (inline_rssi_) result.rssi_dbm = -static_cast<int>(in[2]);
    result.payload = *SmallBytes<32>::from(std::span(in).subspan(header, size - header));
  }
  return result;
}

Result<RadioAck, UsbError> Crazyradio::send(const RadioTarget& to,
                                            std::span<const std::uint8_t> packet) {
  if (dead_) return unexpected(UsbError::no_device);
  if (!valid(to, packet)) {
    ++stats_.rejected;
    return unexpected(UsbError::other);
  }
  if (auto r = drain(); !r) return unexpected(r.error());
  if (inline_) return exchange_inline(to, packet, true);

  if (auto r = apply(to, true); !r) return unexpected(r.error());
  if (auto r = bulk_out(packet); !r) return unexpected(r.error());
  std::array<std::uint8_t, 64> in{};
  auto n = bulk_in(in, in_timeout(to.rate));
  if (!n) return unexpected(n.error());
  RadioAck result;
  result.retries = arc_;  // what "not acked" means: every retry was used
  if (!*n) return result;
  const std::size_t size = **n;
  if (size == 0 || size > 1 + kMaxRadioPayload) {
    ++stats_.malformed_answers;
    return result;
  }
  const std::uint8_t status = in[0];
  if (status & kStatusAck) {
    result.acked = true;
    result.power_detector = (status & kStatusPower) != 0;
    result.retries = status >> 4;
    result.payload = *SmallBytes<32>::from(std::span(in).subspan(1, size - 1));
  }
  return result;
}

Result<void, UsbError> Crazyradio::broadcast(const RadioTarget& to,
                                             std::span<const std::uint8_t> packet,
                                             std::optional<std::span<const std::uint8_t>> second) {
  if (dead_) return unexpected(UsbError::no_device);
  if (!valid(to, packet) || (second && !valid(to, *second))) {
    ++stats_.rejected;
    return unexpected(UsbError::other);
  }
  if (auto r = drain(); !r) return r;

  if (inline_) {
    if (auto r = exchange_inline(to, packet, false); !r) return unexpected(r.error());
    if (second) {
      if (auto r = exchange_inline(to, *second, false); !r) return unexpected(r.error());
    }
    return {};
  }

  // Legacy: with ack off the dongle sends once and writes nothing to the IN endpoint.
  if (auto r = apply(to, false); !r) return r;
  if (second && firmware_.broadcast_two_per_transfer && second->size() == packet.size() &&
      packet.size() * 2 > kMaxRadioPayload) {
    std::array<std::uint8_t, 2 * kMaxRadioPayload> both{};
    std::copy(packet.begin(), packet.end(), both.begin());
    std::copy(second->begin(), second->end(), both.begin() + packet.size());
    return bulk_out(std::span(both).first(2 * packet.size()));
  }
  if (auto r = bulk_out(packet); !r) return r;
  if (second) return bulk_out(*second);
  return {};
}

}  // namespace flockd::crtp
