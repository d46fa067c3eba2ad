#include "crtp/udp_radio.hpp"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <cstring>
#include <deque>
#include <optional>
#include <thread>

#include "base/unique_fd.hpp"
#include "crtp/crazyradio.hpp"
#include "crtp/packet.hpp"
#include "crtp/uri.hpp"

namespace flockd::crtp {

namespace {

using SteadyTime = std::chrono::steady_clock::time_point;

// The inline transfer formats (crazyradio.cpp writes and reads the same).
constexpr std::size_t kInlineOutHeader = 8;  // length, flags, channel, 5 address bytes
constexpr std::uint8_t kStatusAck = 0x01;
constexpr std::uint8_t kConnect = 0xF3;
constexpr std::uint8_t kDisconnect = 0xF4;
// A link echo (port 15, channel 0) whose payload says it is this device's own.
constexpr std::array<std::uint8_t, 5> kEcho{0xF0, 'f', 'l', 'k', 'd'};

bool is_null(std::uint8_t header) {
  return (header & 0xF3) == 0xF3;
}

}  // namespace

// The inline IN transfer: length, status (ack bit), the ack payload.
struct InlineAnswer {
  std::array<std::uint8_t, 2 + 32> bytes{2, 0};
  std::size_t size = 2;
};

struct UdpRadioBackend::Shared {
  struct Endpoint {
    UdpEndpointStats stats;
    UniqueFd socket;
    std::uint64_t address = 0;
    std::deque<SmallBytes<32>> queue;
    std::optional<SteadyTime> heard;
    SteadyTime last_sent{};
    SteadyTime last_echo{};
    SteadyTime last_connect{};
  };
  UdpRadioConfig config;
  mutable std::mutex mutex;
  std::vector<Endpoint> endpoints;

  void send(Endpoint& e, std::span<const std::uint8_t> d) {
    if (::send(e.socket.get(), d.data(), d.size(), 0) < 0) {
      ++e.stats.send_errors;  // ECONNREFUSED while CrazySim is not up yet: a silence
      return;
    }
    ++e.stats.sent;
  }

  void pump(Endpoint& e, SteadyTime now) {
    std::array<std::uint8_t, 64> buf{};
    for (;;) {
      const ssize_t n = ::recv(e.socket.get(), buf.data(), buf.size(), MSG_DONTWAIT);
      if (n < 0) break;
      e.heard = now;
      ++e.stats.received;
      const std::span<const std::uint8_t> d(buf.data(), static_cast<std::size_t>(n));
      if (n == static_cast<ssize_t>(kEcho.size()) &&
          std::equal(d.begin(), d.end(), kEcho.begin())) {
        continue;  // our keep-alive's reply
      }
      if (n == 0 || n > 32 || is_null(buf[0])) continue;
      if (e.queue.size() >= config.queue_depth) {
        e.queue.pop_front();
        ++e.stats.dropped;
      }
      if (auto b = SmallBytes<32>::from(d)) e.queue.push_back(*b);
    }
    // Until it has been heard, knock (CrazySim's relay connects a station on 0xF3).
    if (!e.heard && now - e.last_connect > std::chrono::milliseconds(200)) {
      const std::uint8_t c = kConnect;
      send(e, std::span(&c, 1));
      e.last_connect = now;
    }
  }

  Endpoint* find(std::uint64_t address) {
    for (auto& e : endpoints) {
      if (e.address == address) return &e;
    }
    return nullptr;
  }

  // One inline exchange: the answer's bytes (length, status, payload). No allocation: it
  // runs in the radio worker's loop.
  InlineAnswer exchange(std::span<const std::uint8_t> out) {
    InlineAnswer answer;
    if (out.size() < kInlineOutHeader || out[0] != out.size()) return answer;
    std::uint64_t address = 0;
    for (std::size_t i = 0; i < 5; ++i) address = (address << 8) | out[3 + i];
    const auto packet = out.subspan(kInlineOutHeader);
    const SteadyTime now = std::chrono::steady_clock::now();
    std::lock_guard lock(mutex);
    if (address == kBroadcastAddress) {
      for (auto& e : endpoints) {
        pump(e, now);
        if (!packet.empty() && !is_null(packet[0])) send(e, packet);
      }
      return answer;
    }
    Endpoint* e = find(address);
    if (e == nullptr) return answer;
    pump(*e, now);
    if (!packet.empty() && !is_null(packet[0])) {
      if (now - e->last_sent < config.spacing) {
        ++e->stats.paced;
        return answer;  // not acked: the link sends it again
      }
      send(*e, packet);
      e->last_sent = now;
    }
    if ((!e->heard || now - *e->heard > config.echo_every) &&
        now - e->last_echo > config.echo_every) {
      send(*e, kEcho);
      ++e->stats.echoes_sent;
      e->last_echo = now;
    }
    if (!e->heard || now - *e->heard > config.alive) return answer;
    answer.bytes[1] = kStatusAck;
    if (!e->queue.empty()) {
      const auto payload = e->queue.front().span();
      std::copy(payload.begin(), payload.end(), answer.bytes.begin() + 2);
      answer.size += payload.size();
      e->queue.pop_front();
    }
    answer.bytes[0] = static_cast<std::uint8_t>(answer.size);
    return answer;
  }

  void disconnect_all() {
    std::lock_guard lock(mutex);
    for (auto& e : endpoints) {
      const std::uint8_t d = kDisconnect;
      send(e, std::span(&d, 1));
    }
  }
};

namespace {

class UdpCrazyradio final : public UsbDevice {
 public:
  UdpCrazyradio(std::shared_ptr<UdpRadioBackend::Shared> shared, UsbDeviceInfo info)
      : shared_(std::move(shared)), info_(std::move(info)) {}

  const UsbDeviceInfo& info() const override { return info_; }

  // Settings only matter on the air: every one is taken, but for inline mode 2: a UDP
  // link measures no signal strength, so it stalls as a firmware before 5.3 would and the
  // driver keeps to mode 1.
  Result<void, UsbError> control_out(std::uint8_t request, std::uint16_t value, std::uint16_t,
                                     std::span<const std::uint8_t>, UsbTimeout) override {
    if (request == static_cast<std::uint8_t>(RadioRequest::set_inline_mode) && value > 1) {
      return unexpected(UsbError::pipe);
    }
    return {};
  }
  Result<std::size_t, UsbError> control_in(std::uint8_t, std::uint16_t, std::uint16_t,
                                           std::span<std::uint8_t>, UsbTimeout) override {
    return unexpected(UsbError::pipe);
  }

  Result<std::size_t, UsbError> bulk_out(std::uint8_t, std::span<const std::uint8_t> data,
                                         UsbTimeout) override {
    answer_ = shared_->exchange(data);
    std::this_thread::sleep_for(shared_->config.exchange_time);
    return data.size();
  }

  Result<std::size_t, UsbError> bulk_in(std::uint8_t, std::span<std::uint8_t> data,
                                        UsbTimeout) override {
    if (!answer_) return unexpected(UsbError::timeout);
    const std::size_t n = std::min(answer_->size, data.size());
    std::copy_n(answer_->bytes.begin(), n, data.begin());
    answer_.reset();
    return n;
  }

 private:
  std::shared_ptr<UdpRadioBackend::Shared> shared_;
  UsbDeviceInfo info_;
  std::optional<InlineAnswer> answer_;  // for the bulk IN after each OUT
};

UsbDeviceInfo udp_dongle_info() {
  UsbDeviceInfo i;
  i.vendor_id = kCrazyradioVendorId;
  i.product_id = kCrazyradioProductId;
  i.bcd_device = 0x0504;  // a Crazyradio 2.0 with inline mode
  i.serial = std::string(kUdpDongleSerial);
  return i;
}

}  // namespace

Result<std::unique_ptr<UdpRadioBackend>> UdpRadioBackend::create(std::vector<UdpEndpoint> endpoints,
                                                                 UdpRadioConfig config) {
  auto shared = std::make_shared<Shared>();
  shared->config = config;
  for (const auto& ep : endpoints) {
    sockaddr_in to{};
    to.sin_family = AF_INET;
    to.sin_port = htons(ep.port);
    if (::inet_pton(AF_INET, ep.host.c_str(), &to.sin_addr) != 1) {
      return unexpected("udp://" + ep.host + ":" + std::to_string(ep.port) +
                        ": the host must be an IPv4 address");
    }
    Shared::Endpoint e;
    e.stats.endpoint = ep;
    e.address = udp_link_address(ep.port);
    e.socket = UniqueFd(::socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0));
    if (!e.socket.valid() ||
        ::connect(e.socket.get(), reinterpret_cast<const sockaddr*>(&to), sizeof to) != 0) {
      return unexpected("udp://" + ep.host + ":" + std::to_string(ep.port) + ": " +
                        std::strerror(errno));
    }
    shared->endpoints.push_back(std::move(e));
  }
  return std::unique_ptr<UdpRadioBackend>(new UdpRadioBackend(std::move(shared)));
}

UdpRadioBackend::~UdpRadioBackend() {
  shared_->disconnect_all();
}

std::vector<UsbDeviceInfo> UdpRadioBackend::list(std::uint16_t vendor_id,
                                                 std::uint16_t product_id) {
  if (vendor_id != kCrazyradioVendorId || product_id != kCrazyradioProductId) return {};
  return {udp_dongle_info()};
}

Result<std::unique_ptr<UsbDevice>, UsbError> UdpRadioBackend::open(const UsbDeviceInfo& device) {
  if (device.serial != kUdpDongleSerial) return unexpected(UsbError::no_device);
  return std::unique_ptr<UsbDevice>(std::make_unique<UdpCrazyradio>(shared_, udp_dongle_info()));
}

std::vector<UdpEndpointStats> UdpRadioBackend::stats() const {
  std::lock_guard lock(shared_->mutex);
  std::vector<UdpEndpointStats> out;
  for (const auto& e : shared_->endpoints) out.push_back(e.stats);
  return out;
}

}  // namespace flockd::crtp
