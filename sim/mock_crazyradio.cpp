#include "sim/mock_crazyradio.hpp"

#include "crtp/crazyradio.hpp"

#include <algorithm>
#include <utility>

namespace flockd::sim {

// The codecs, packet types and USB seam of the layer below, whose other end this simulates.
using namespace crtp;

std::string_view to_string(MockRadioFamily f) {
  switch (f) {
    case MockRadioFamily::crazyradio_pa:
      return "crazyradio_pa";
    case MockRadioFamily::crazyradio2:
      return "crazyradio2";
  }
  return "?";
}

namespace {

using namespace std::chrono_literals;

constexpr std::size_t kMaxRadioPacket = 32;
constexpr std::size_t kUsbPacket = 64;  // bulk max packet size: one firmware OUT
constexpr std::size_t kInlineHeader = 8;
constexpr std::size_t kMaxScanResult = 63;
constexpr Nanos kCr2AckWait = 500us;  // fixed on the 2.0, whatever ARD says

int bcd_byte(std::uint8_t b) {
  return (b >> 4) * 10 + (b & 0x0F);
}

DataRate data_rate(int raw) {
  switch (raw) {
    case 0:
      return DataRate::rate_250k;
    case 1:
      return DataRate::rate_1m;
    default:
      return DataRate::rate_2m;
  }
}

}  // namespace

MockRadioFeatures mock_radio_features(std::uint16_t bcd_device) {
  MockRadioFeatures f;
  const auto major_raw = static_cast<std::uint8_t>(bcd_device >> 8);
  f.major = bcd_byte(major_raw);
  f.minor = bcd_byte(static_cast<std::uint8_t>(bcd_device & 0xFF));
  const int version = f.major * 100 + f.minor;
  if (major_raw == 0x99 || major_raw == 0x00) {
    f.family = MockRadioFamily::crazyradio_pa;
    f.two_packet_broadcast = major_raw == 0x99;  // 0.5x sends only the first 32 bytes
    f.set_mode = major_raw == 0x99;
    f.max_channel = 125;
    f.rate_250k = true;
    f.default_channel = 2;
    return f;
  }
  f.family = MockRadioFamily::crazyradio2;
  f.two_packet_broadcast = true;
  f.set_mode = true;
  f.max_channel = 100;
  f.rate_250k = false;
  if (f.major >= 5) {
    f.packet_loss_simulation = true;
    f.inline_max_mode = version >= 503 ? 2 : (version >= 501 ? 1 : 0);
    f.radio_mode_request = version >= 504;
    f.default_channel = 42;
  } else {
    f.repeats_no_ack = true;  // fixed in 1.2.1 / 5.0; Zephyr-versioned builds predate it
    f.default_channel = 2;
  }
  return f;
}

MockRadioTiming default_mock_timing(std::uint16_t bcd_device) {
  MockRadioTiming t;
  t.control_transfer = mock_radio_features(bcd_device).family == MockRadioFamily::crazyradio_pa
                           ? Nanos(1ms)
                           : Nanos(2500us);
  t.bulk_out = 350us;
  t.bulk_in = 350us;
  t.extra_packet = 200us;
  return t;
}

std::uint64_t MockRadioSettings::address_value() const {
  std::uint64_t v = 0;
  for (std::uint8_t b : address) v = (v << 8) | b;
  return v;
}

MockCrazyradio::MockCrazyradio(MockCrazyradioConfig config, RadioMedium* medium, Clock& clock)
    : features_(mock_radio_features(config.bcd_device)),
      timing_(config.timing.value_or(default_mock_timing(config.bcd_device))),
      info_{kCrazyradioVendorId, kCrazyradioProductId, config.bcd_device,
            config.serial,       config.bus,           config.address},
      medium_(medium),
      clock_(clock),
      rng_(config.seed) {
  for (auto& f : config.faults) schedule_fault(f.at, std::move(f.fault));
  std::lock_guard lock(mutex_);
  power_on_locked();
}

namespace {
MockCrazyradioConfig config_for(std::uint16_t bcd_device, std::string serial) {
  MockCrazyradioConfig c;
  c.bcd_device = bcd_device;
  // A USB address from the serial (1..127), so that dongles made this way differ.
  std::uint32_t h = 2166136261u;
  for (char ch : serial) h = (h ^ static_cast<std::uint8_t>(ch)) * 16777619u;
  c.address = static_cast<std::uint8_t>(1 + h % 127);
  c.serial = std::move(serial);
  return c;
}
}  // namespace

MockCrazyradio::MockCrazyradio(std::uint16_t bcd_device, std::string serial, RadioMedium* medium,
                               Clock& clock)
    : MockCrazyradio(config_for(bcd_device, std::move(serial)), medium, clock) {}

void MockCrazyradio::power_on_locked() {
  settings_ = MockRadioSettings{};
  settings_.channel = features_.default_channel;
  tuned_channel_ = settings_.channel;
  ep0_ = settings_.address;
  answer_.reset();
  radio_busy_until_ = Nanos(0);
  scan_result_.clear();
  bootloader_ = false;
}

// ---- Faults ----

void MockCrazyradio::apply_fault(const DongleFault& fault) {
  std::lock_guard lock(mutex_);
  apply_locked(fault);
}

void MockCrazyradio::apply_locked(const DongleFault& fault) {
  if (std::holds_alternative<DongleUnplug>(fault)) {
    plugged_ = false;
    answer_.reset();
  } else if (std::holds_alternative<DongleReplug>(fault)) {
    // A power cycle: what a replug cures (a hung dongle) and what it loses (settings).
    plugged_ = true;
    ++generation_;
    claimed_ = false;
    stalled_ = false;
    pipe_errors_ = 0;
    power_on_locked();
  } else if (const auto* s = std::get_if<DongleStall>(&fault)) {
    stalled_ = s->stalled;
  } else if (const auto* p = std::get_if<DonglePipeErrors>(&fault)) {
    pipe_errors_ = std::max(0, p->count);
  }
}

void MockCrazyradio::schedule_fault(Nanos at, DongleFault fault) {
  std::lock_guard lock(mutex_);
  auto pos = std::upper_bound(scheduled_.begin(), scheduled_.end(), at,
                              [](Nanos a, const ScheduledDongleFault& s) { return a < s.at; });
  scheduled_.insert(pos, ScheduledDongleFault{at, std::move(fault)});
}

void MockCrazyradio::apply_due_faults() {
  std::lock_guard lock(mutex_);
  apply_due_faults_locked();
}

void MockCrazyradio::apply_due_faults_locked() {
  const Nanos now = clock_.now();
  while (!scheduled_.empty() && scheduled_.front().at <= now) {
    const DongleFault f = scheduled_.front().fault;
    scheduled_.erase(scheduled_.begin());
    apply_locked(f);
  }
}

MockCrazyradio::Gate MockCrazyradio::gate_locked() {
  apply_due_faults_locked();
  Gate g = Gate::ok;
  if (!plugged_ || bootloader_) {
    g = Gate::no_device;
  } else if (stalled_) {
    g = Gate::stalled;
  } else if (pipe_errors_ > 0) {
    --pipe_errors_;
    g = Gate::pipe;
  }
  if (g != Gate::ok) ++counters_.fault_errors;
  return g;
}

UsbError MockCrazyradio::fail(Gate g, UsbTimeout timeout, Nanos base_cost) {
  switch (g) {
    case Gate::no_device:
      return UsbError::no_device;  // libusb fails at once
    case Gate::stalled:
      sleep(effective(timeout));
      return UsbError::timeout;
    case Gate::pipe:
      sleep(base_cost);
      return UsbError::pipe;
    case Gate::ok:
      break;
  }
  return UsbError::other;
}

Nanos MockCrazyradio::effective(UsbTimeout t) const {
  return t.count() <= 0 ? Nanos(kUnlimitedTimeoutStandIn) : Nanos(t);
}

Nanos MockCrazyradio::take_debt_locked() {
  const Nanos debt = std::max(Nanos(0), debt_until_ - clock_.now());
  debt_until_ = Nanos(0);
  return debt;
}

void MockCrazyradio::sleep(Nanos d) {
  if (d > Nanos(0)) clock_.sleep_for(d);
}

bool MockCrazyradio::try_claim(std::uint64_t generation) {
  std::lock_guard lock(mutex_);
  if (!plugged_ || generation != generation_ || claimed_) return false;
  claimed_ = true;
  return true;
}

void MockCrazyradio::release_claim(std::uint64_t generation) {
  std::lock_guard lock(mutex_);
  if (generation == generation_) claimed_ = false;
}

// ---- Observation ----

bool MockCrazyradio::plugged() const {
  std::lock_guard lock(mutex_);
  return plugged_;
}

std::uint64_t MockCrazyradio::generation() const {
  std::lock_guard lock(mutex_);
  return generation_;
}

MockRadioSettings MockCrazyradio::settings() const {
  std::lock_guard lock(mutex_);
  return settings_;
}

int MockCrazyradio::tuned_channel() const {
  std::lock_guard lock(mutex_);
  return tuned_channel_;
}

MockRadioCounters MockCrazyradio::counters() const {
  std::lock_guard lock(mutex_);
  return counters_;
}

Nanos MockCrazyradio::retry_delay() const {
  std::lock_guard lock(mutex_);
  return retry_delay_locked();
}

Nanos MockCrazyradio::retry_delay_locked() const {
  if (features_.family == MockRadioFamily::crazyradio2) return kCr2AckWait;
  const std::uint8_t ard = settings_.ard;
  if (ard & 0x80) {
    // "Room for n ack payload bytes": the smallest 250 us step that carries them at this rate.
    static constexpr std::array<int, 6> k250k{0, 0, 8, 16, 24, 32};
    static constexpr std::array<int, 2> k1m{15, 32};
    static constexpr std::array<int, 2> k2m{5, 32};
    const int bytes = std::min(ard & 0x7F, 32);
    std::span<const int> caps = k2m;
    if (settings_.data_rate == 0) caps = k250k;
    if (settings_.data_rate == 1) caps = k1m;
    std::size_t step = 0;
    while (step + 1 < caps.size() && caps[step] < bytes) ++step;
    return Nanos(250us) * static_cast<int>(step + 1);
  }
  return Nanos(250us) * ((ard & 0x0F) + 1);
}

bool MockCrazyradio::settings_sendable() const {
  if (settings_.channel > features_.max_channel) return false;
  if (settings_.data_rate == 0 && !features_.rate_250k) return false;
  return true;
}

// ---- Control transfers ----

Result<void, UsbError> MockCrazyradio::control_out(std::uint8_t request, std::uint16_t value,
                                                   std::uint16_t index,
                                                   std::span<const std::uint8_t> data,
                                                   UsbTimeout timeout) {
  Gate g;
  bool accepted = false;
  Nanos extra{0};
  {
    std::lock_guard lock(mutex_);
    g = gate_locked();
    if (g == Gate::ok) {
      ++counters_.control_transfers;
      accepted = vendor_request_locked(request, value, index, data, extra);
      if (!accepted) ++counters_.stalled_requests;
    }
    extra += take_debt_locked();
  }
  // A failed transfer still waits for the OUT before it (the debt in `extra`).
  if (g != Gate::ok) return unexpected(fail(g, timeout, timing_.control_transfer + extra));
  sleep(timing_.control_transfer + extra);
  if (!accepted) return unexpected(UsbError::pipe);
  return {};
}

Result<std::size_t, UsbError> MockCrazyradio::control_in(std::uint8_t request, std::uint16_t,
                                                         std::uint16_t,
                                                         std::span<std::uint8_t> data,
                                                         UsbTimeout timeout) {
  Gate g;
  std::size_t n = 0;
  bool accepted = false;
  Nanos debt{0};
  {
    std::lock_guard lock(mutex_);
    g = gate_locked();
    if (g == Gate::ok) {
      ++counters_.control_transfers;
      if (request == static_cast<std::uint8_t>(RadioRequest::channel_scan)) {
        accepted = true;
        n = std::min(data.size(), scan_result_.size());
        std::copy_n(scan_result_.begin(), n, data.begin());
      } else {
        ++counters_.stalled_requests;
      }
    }
    debt = take_debt_locked();
  }
  if (g != Gate::ok) return unexpected(fail(g, timeout, timing_.control_transfer + debt));
  sleep(debt + timing_.control_transfer);
  if (!accepted) return unexpected(UsbError::pipe);
  return n;
}

// False: the firmware stalls the request. The two families differ in what they check: the
// PA validates in the setup handler and stalls; the 2.0 queues the request and silently
// ignores what it does not like (a wrong wLength, an out-of-range value).
bool MockCrazyradio::vendor_request_locked(std::uint8_t request, std::uint16_t value,
                                           std::uint16_t index, std::span<const std::uint8_t> data,
                                           Nanos& extra) {
  const bool pa = features_.family == MockRadioFamily::crazyradio_pa;
  const bool no_data = data.empty();
  auto leave_inline = [this] { settings_.inline_mode = 0; };
  switch (static_cast<RadioRequest>(request)) {
    case RadioRequest::set_radio_channel:
      if (pa) {
        if (value <= 125) settings_.channel = tuned_channel_ = value;
      } else if (no_data) {
        // Stored even above 100: the radio is not retuned and packets are not sent.
        settings_.channel = std::min<int>(value, 255);
        if (value <= features_.max_channel) tuned_channel_ = value;  // esb_set_channel
        leave_inline();
      }
      return true;
    case RadioRequest::set_radio_address:
      if (pa) {
        if (data.size() < 3 || data.size() > 5) return false;
        // The firmware always loads 5 bytes from its EP0 buffer.
        std::copy(data.begin(), data.end(), ep0_.begin());
        settings_.address = ep0_;
      } else if (data.size() == 5) {
        std::copy(data.begin(), data.end(), settings_.address.begin());
        leave_inline();
      }
      return true;
    case RadioRequest::set_data_rate:
      if (value <= 2 && (pa || no_data)) {
        settings_.data_rate = value;
        if (!pa) leave_inline();
      }
      return true;
    case RadioRequest::set_radio_power:
      if (pa) {
        settings_.power = value & 0x03;
      } else if (no_data) {
        settings_.power = std::min<int>(value, 3);
      }
      return true;
    case RadioRequest::set_radio_ard:
      if (pa) settings_.ard = static_cast<std::uint8_t>(value & 0xFF);
      return true;  // the 2.0 only logs it
    case RadioRequest::set_radio_arc:
      if (pa || no_data) settings_.arc = value & 0x0F;
      return true;
    case RadioRequest::ack_enable:
      if (pa || no_data) {
        settings_.ack_enabled = value != 0;
        if (!pa) leave_inline();
      }
      return true;
    case RadioRequest::set_cont_carrier:
      if (pa || no_data) settings_.cont_carrier = value != 0;
      return true;
    case RadioRequest::channel_scan:
      if (pa && data.empty()) return false;
      extra += scan_locked(value, pa ? std::min<int>(index, 125) : index, data);
      return true;
    case RadioRequest::set_mode:
      if (!features_.set_mode) return false;
      if (pa) settings_.mode = value;  // the 2.0 accepts and ignores it
      return true;
    case RadioRequest::set_inline_mode:
      if (features_.inline_max_mode == 0 || value > features_.inline_max_mode) return false;
      if (no_data) settings_.inline_mode = value;
      return true;
    case RadioRequest::set_radio_mode:
      if (!features_.radio_mode_request || value >= 2) return false;
      if (no_data) settings_.radio_mode = value;
      return true;
    case RadioRequest::set_packet_loss_simulation:
      if (!features_.packet_loss_simulation) return false;
      if (data.size() == 2) {
        settings_.packet_loss_percent = std::min<int>(data[0], 100);
        settings_.ack_loss_percent = std::min<int>(data[1], 100);
      }
      return true;
    case RadioRequest::launch_bootloader:
      // Acked, then the dongle leaves for its bootloader (a different USB device).
      bootloader_ = true;
      answer_.reset();
      return true;
    default:
      return false;
  }
}

Nanos MockCrazyradio::scan_locked(int start, int stop, std::span<const std::uint8_t> payload) {
  const bool pa = features_.family == MockRadioFamily::crazyradio_pa;
  scan_result_.clear();
  Nanos air{0};
  if (stop < start) return air;
  // crazyradio-firmware main.c: 2M channels are 2 MHz wide, so the PA steps by 2 there.
  const int step = pa && settings_.data_rate == 2 ? 2 : 1;
  const auto probe = payload.first(std::min(payload.size(), kMaxRadioPacket));
  const bool rate_ok = settings_.data_rate != 0 || features_.rate_250k;
  for (int ch = start; ch <= stop && scan_result_.size() < kMaxScanResult; ch += step) {
    // PA: radioSetChannel() moves the one channel setting. CR2 (legacy_usb.c fw_scan):
    // esb_set_channel() retunes only up to 100, so above 100 it keeps sending on the last
    // channel it could tune, and it leaves the stored channel alone (the next legacy packet
    // goes out on the scan's last frequency).
    if (pa) {
      settings_.channel = tuned_channel_ = ch;
    } else if (ch <= features_.max_channel) {
      tuned_channel_ = ch;
    }
    Nanos t{0};
    const bool acked = rate_ok && send_locked(probe, true, t).acked;
    air += t + timing_.extra_packet;
    if (acked) scan_result_.push_back(static_cast<std::uint8_t>(ch));
  }
  return air;
}

// ---- Bulk transfers ----

Result<std::size_t, UsbError> MockCrazyradio::bulk_out(std::uint8_t endpoint,
                                                       std::span<const std::uint8_t> data,
                                                       UsbTimeout timeout) {
  if (endpoint != kCrazyradioBulkOut) return unexpected(UsbError::other);
  std::size_t done = 0;
  // Each 64-byte USB packet is one OUT for the firmware.
  do {
    const auto chunk = data.subspan(done, std::min(kUsbPacket, data.size() - done));
    Gate g;
    Nanos wait{0};
    {
      std::lock_guard lock(mutex_);
      g = gate_locked();
      if (g == Gate::ok) {
        ++counters_.bulk_out;
        wait = std::max(Nanos(0), radio_busy_until_ - clock_.now());
      }
    }
    if (g != Gate::ok) return unexpected(fail(g, timeout, timing_.bulk_out));
    // The firmware takes no new OUT while its radio is busy: the host's transfer waits.
    if (wait > effective(timeout)) {
      sleep(effective(timeout));
      return unexpected(UsbError::timeout);
    }
    if (wait > Nanos(0)) sleep(wait);
    {
      // The transfer's own time is not slept here but owed: its answer is ready that much
      // later, and the next transfer pays the debt in its own sleep (a failed one too). The
      // host sees the same exchange time with one sleep instead of two (a wake-up per
      // transfer was most of the mock's CPU); the OUT returning early changes nothing for a
      // host that reads the answer next, as every caller does. The packet goes on air at
      // once: the simulated Crazyflie hears it up to one bulk_out (0.35 ms) early,
      // immaterial next to its 10 ms setpoint period.
      std::lock_guard lock(mutex_);
      if (!plugged_ || bootloader_) return unexpected(UsbError::no_device);
      const Nanos now = clock_.now();
      answer_delay_ = timing_.bulk_out;
      const Nanos air = process_out_locked(chunk);
      answer_delay_ = Nanos(0);
      radio_busy_until_ = now + timing_.bulk_out + air;
      debt_until_ = now + timing_.bulk_out;
    }
    done += chunk.size();
  } while (done < data.size());
  return done;
}

Nanos MockCrazyradio::process_out_locked(std::span<const std::uint8_t> data) {
  // Carrier test, the PA's command/PRX modes and the sniffer: no packet goes out.
  if (settings_.cont_carrier || settings_.mode != 0 || settings_.radio_mode != 0) return Nanos(0);
  if (settings_.inline_mode > 0) return inline_out_locked(data);
  return legacy_out_locked(data);
}

Nanos MockCrazyradio::legacy_out_locked(std::span<const std::uint8_t> data) {
  const std::array<std::uint8_t, 1> no_ack{0x00};
  const Nanos now = clock_.now();
  const auto first32 = data.first(std::min(data.size(), kMaxRadioPacket));
  Nanos air{0};
  if (settings_.ack_enabled) {
    if (!settings_sendable()) {
      post_answer_locked(no_ack, now + timing_.bulk_in);
      return air;
    }
    const AirResult r = send_locked(first32, true, air);
    if (!r.acked) {
      post_answer_locked(no_ack, now + air + timing_.bulk_in);
      return air;
    }
    std::array<std::uint8_t, 1 + kMaxRadioPacket> answer{};
    answer[0] = static_cast<std::uint8_t>(0x01 | (r.rssi_dbm > -64 ? 0x02 : 0x00) |
                                          (std::min(r.retries, 15) << 4));
    std::copy(r.ack_payload.span().begin(), r.ack_payload.span().end(), answer.begin() + 1);
    post_answer_locked(std::span(answer).first(1 + r.ack_payload.size()),
                       now + air + timing_.bulk_in);
    return air;
  }
  if (!settings_sendable()) {
    // The 2.0 answers 0x00 for a packet it did not send, even without ack.
    post_answer_locked(no_ack, now + timing_.bulk_in);
    return air;
  }
  if (data.size() > kMaxRadioPacket && features_.two_packet_broadcast) {
    const std::size_t half = data.size() / 2;
    Nanos second{0};
    send_locked(data.first(half), false, air);
    send_locked(data.subspan(half, half), false, second);
    return air + second + timing_.extra_packet;
  }
  send_locked(first32, false, air);
  return air;
}

Nanos MockCrazyradio::inline_out_locked(std::span<const std::uint8_t> data) {
  const Nanos now = clock_.now();
  const std::size_t header = settings_.inline_mode == 2 ? 3 : 2;
  std::array<std::uint8_t, 3 + kMaxRadioPacket> answer{};
  auto post = [&](std::uint8_t status, std::uint8_t rssi, std::span<const std::uint8_t> ack,
                  Nanos ready) {
    answer[0] = static_cast<std::uint8_t>(header + ack.size());
    answer[1] = status;
    if (header == 3) answer[2] = rssi;
    std::copy(ack.begin(), ack.end(), answer.begin() + static_cast<std::ptrdiff_t>(header));
    post_answer_locked(std::span(answer).first(header + ack.size()), ready);
  };
  constexpr std::uint8_t kInvalidSettings = 0x04;
  if (data.size() < kInlineHeader || data[0] < kInlineHeader) {
    post(kInvalidSettings, 0, {}, now + timing_.bulk_in);
    return Nanos(0);
  }
  // The settings travel with the packet and stay, as if set by vendor requests.
  const std::size_t length = std::min<std::size_t>(data[0], data.size());
  const int rate = data[1] & 0x03;
  settings_.ack_enabled = (data[1] & 0x10) != 0;
  settings_.channel = data[2];
  if (data[2] <= features_.max_channel) tuned_channel_ = data[2];
  if (rate <= 2) settings_.data_rate = rate;
  std::copy(data.begin() + 3, data.begin() + 8, settings_.address.begin());
  const auto payload =
      data.subspan(kInlineHeader, std::min(length - kInlineHeader, kMaxRadioPacket));
  if (rate > 2 || !settings_sendable()) {
    post(kInvalidSettings, 0, {}, now + timing_.bulk_in);
    return Nanos(0);
  }
  Nanos air{0};
  const bool want_ack = settings_.ack_enabled;
  const AirResult r = send_locked(payload, want_ack, air);
  std::uint8_t status = 0;
  std::uint8_t rssi = 0;
  if (want_ack && r.acked) {
    status = static_cast<std::uint8_t>(0x01 | (r.rssi_dbm > -64 ? 0x02 : 0x00) |
                                       (std::min(r.retries, 15) << 4));
    rssi = static_cast<std::uint8_t>(std::clamp(-r.rssi_dbm, 0, 255));
  }
  post(status, rssi, want_ack && r.acked ? r.ack_payload.span() : std::span<const std::uint8_t>{},
       now + air + timing_.bulk_in);
  return air;
}

AirResult MockCrazyradio::send_locked(std::span<const std::uint8_t> payload, bool ack, Nanos& air) {
  ++counters_.packets;
  AirPacket p;
  p.channel = tuned_channel_;
  p.rate = data_rate(settings_.data_rate);
  p.address = settings_.address_value();
  p.ack = ack;
  p.arc = settings_.arc;
  p.copies = !ack && features_.repeats_no_ack ? settings_.arc + 1 : 1;
  p.payload = payload;
  p.drop_packet = settings_.packet_loss_percent / 100.0;
  p.drop_ack = settings_.ack_loss_percent / 100.0;
  AirResult r;
  if (medium_) {
    r = medium_->transmit(p, &rng_);
  } else if (ack) {
    r.retries = p.arc;
  }
  const Nanos per_retry = retry_delay_locked();
  air = r.extra_latency;
  if (ack) {
    air += per_retry * r.retries;
    counters_.retries += static_cast<std::uint64_t>(r.retries);
    ++(r.acked ? counters_.acked : counters_.not_acked);
  } else {
    air += per_retry * (p.copies - 1);
  }
  return r;
}

void MockCrazyradio::post_answer_locked(std::span<const std::uint8_t> bytes, Nanos ready) {
  if (answer_) {
    if (features_.family == MockRadioFamily::crazyradio2) {
      // The IN endpoint still holds an unread answer: the new write fails, the old stays.
      ++counters_.answers_dropped;
      return;
    }
    ++counters_.answers_replaced;  // the PA rearms its IN buffer for every packet
  }
  Answer a;
  a.size = std::min(bytes.size(), a.bytes.size());
  std::copy_n(bytes.begin(), a.size, a.bytes.begin());
  a.ready = ready + answer_delay_;
  answer_ = a;
}

Result<std::size_t, UsbError> MockCrazyradio::bulk_in(std::uint8_t endpoint,
                                                      std::span<std::uint8_t> data,
                                                      UsbTimeout timeout) {
  if (endpoint != kCrazyradioBulkIn) return unexpected(UsbError::other);
  Gate g;
  std::optional<Nanos> wait;
  Nanos debt{0};
  {
    std::lock_guard lock(mutex_);
    g = gate_locked();
    if (g == Gate::ok) {
      ++counters_.bulk_in;
      if (answer_) wait = answer_->ready - clock_.now();
    }
    debt = take_debt_locked();
  }
  if (g != Gate::ok) return unexpected(fail(g, timeout, timing_.bulk_in + debt));
  // The IN starts when the OUT before it is over (its debt paid).
  const Nanos limit = effective(timeout);
  if (!wait || *wait - debt > limit) {
    sleep(debt + limit);
    std::lock_guard lock(mutex_);
    ++counters_.in_timeouts;
    return unexpected(UsbError::timeout);
  }
  sleep(std::max(*wait, debt + timing_.bulk_in));
  std::lock_guard lock(mutex_);
  if (!plugged_ || bootloader_) return unexpected(UsbError::no_device);
  if (!answer_) {
    ++counters_.in_timeouts;
    return unexpected(UsbError::timeout);
  }
  const Answer a = *answer_;
  answer_.reset();
  if (data.size() < a.size) return unexpected(UsbError::overflow);
  std::copy_n(a.bytes.begin(), a.size, data.begin());
  return a.size;
}

// ---- Backend ----

namespace {

// An opened dongle: dead once the dongle is unplugged, even after a replug (libusb handles
// do not survive re-enumeration).
class MockUsbHandle final : public UsbDevice {
 public:
  MockUsbHandle(std::shared_ptr<MockCrazyradio> dongle, std::uint64_t generation)
      : dongle_(std::move(dongle)), generation_(generation), info_(dongle_->info()) {}
  ~MockUsbHandle() override { dongle_->release_claim(generation_); }
  MockUsbHandle(const MockUsbHandle&) = delete;
  MockUsbHandle& operator=(const MockUsbHandle&) = delete;

  const UsbDeviceInfo& info() const override { return info_; }
  Result<void, UsbError> control_out(std::uint8_t request, std::uint16_t value, std::uint16_t index,
                                     std::span<const std::uint8_t> data,
                                     UsbTimeout timeout) override {
    if (stale()) return unexpected(UsbError::no_device);
    return dongle_->control_out(request, value, index, data, timeout);
  }
  Result<std::size_t, UsbError> control_in(std::uint8_t request, std::uint16_t value,
                                           std::uint16_t index, std::span<std::uint8_t> data,
                                           UsbTimeout timeout) override {
    if (stale()) return unexpected(UsbError::no_device);
    return dongle_->control_in(request, value, index, data, timeout);
  }
  Result<std::size_t, UsbError> bulk_out(std::uint8_t endpoint, std::span<const std::uint8_t> data,
                                         UsbTimeout timeout) override {
    if (stale()) return unexpected(UsbError::no_device);
    return dongle_->bulk_out(endpoint, data, timeout);
  }
  Result<std::size_t, UsbError> bulk_in(std::uint8_t endpoint, std::span<std::uint8_t> data,
                                        UsbTimeout timeout) override {
    if (stale()) return unexpected(UsbError::no_device);
    return dongle_->bulk_in(endpoint, data, timeout);
  }

 private:
  bool stale() {
    dongle_->apply_due_faults();
    return dongle_->generation() != generation_;
  }
  std::shared_ptr<MockCrazyradio> dongle_;
  std::uint64_t generation_;
  UsbDeviceInfo info_;
};

}  // namespace

void MockUsbBackend::add(std::shared_ptr<MockCrazyradio> dongle) {
  std::lock_guard lock(mutex_);
  const bool plugged = dongle->plugged();
  const std::uint64_t generation = dongle->generation();
  dongles_.push_back(Entry{std::move(dongle), plugged, generation});
}

std::shared_ptr<MockCrazyradio> MockUsbBackend::find(std::string_view serial) const {
  std::lock_guard lock(mutex_);
  for (const auto& e : dongles_) {
    if (e.dongle->info().serial == serial) return e.dongle;
  }
  return nullptr;
}

void MockUsbBackend::unplug(std::string_view serial) {
  if (auto d = find(serial)) d->unplug();
}

void MockUsbBackend::replug(std::string_view serial) {
  if (auto d = find(serial)) d->replug();
}

std::vector<UsbDeviceInfo> MockUsbBackend::list(std::uint16_t vendor_id, std::uint16_t product_id) {
  std::vector<UsbDeviceInfo> out;
  if (vendor_id != kCrazyradioVendorId || product_id != kCrazyradioProductId) return out;
  std::lock_guard lock(mutex_);
  for (const auto& e : dongles_) {
    e.dongle->apply_due_faults();
    if (e.dongle->plugged()) out.push_back(e.dongle->info());
  }
  return out;
}

Result<std::unique_ptr<UsbDevice>, UsbError> MockUsbBackend::open(const UsbDeviceInfo& device) {
  std::shared_ptr<MockCrazyradio> dongle;
  {
    std::lock_guard lock(mutex_);
    for (const auto& e : dongles_) {
      const auto& info = e.dongle->info();
      const bool match = device.serial.empty()
                             ? info.bus == device.bus && info.address == device.address
                             : info.serial == device.serial;
      if (match) {
        dongle = e.dongle;
        break;
      }
    }
  }
  if (!dongle) return unexpected(UsbError::no_device);
  dongle->apply_due_faults();
  if (!dongle->plugged()) return unexpected(UsbError::no_device);
  const std::uint64_t generation = dongle->generation();
  if (!dongle->try_claim(generation)) return unexpected(UsbError::busy);
  return std::unique_ptr<UsbDevice>(std::make_unique<MockUsbHandle>(std::move(dongle), generation));
}

std::vector<UsbHotplugEvent> MockUsbBackend::poll_hotplug() {
  std::vector<UsbHotplugEvent> events;
  std::lock_guard lock(mutex_);
  for (auto& e : dongles_) {
    e.dongle->apply_due_faults();
    const bool plugged = e.dongle->plugged();
    const std::uint64_t generation = e.dongle->generation();
    const bool replaced = generation != e.reported_generation;
    if (e.reported_plugged && (!plugged || replaced)) {
      events.push_back({UsbHotplugEvent::Kind::left, e.dongle->info()});
    }
    if (plugged && (!e.reported_plugged || replaced)) {
      events.push_back({UsbHotplugEvent::Kind::arrived, e.dongle->info()});
    }
    e.reported_plugged = plugged;
    e.reported_generation = generation;
  }
  return events;
}

}  // namespace flockd::sim
