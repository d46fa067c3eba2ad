// The UDP virtual dongle (crtp/udp_radio.hpp), driven with the Crazyradio's inline transfers
// as the driver sends them, against sockets this test owns standing in for CrazySim.

#include <doctest/doctest.h>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cstdint>
#include <optional>
#include <thread>
#include <vector>

#include "crtp/udp_radio.hpp"

using namespace flockd;
using namespace flockd::crtp;
using namespace std::chrono_literals;

namespace {

// A UDP socket on an ephemeral loopback port: one simulated Crazyflie's relay port.
class Peer {
 public:
  Peer() {
    fd_ = ::socket(AF_INET, SOCK_DGRAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    ::bind(fd_, reinterpret_cast<sockaddr*>(&a), sizeof a);
    socklen_t len = sizeof a;
    ::getsockname(fd_, reinterpret_cast<sockaddr*>(&a), &len);
    port_ = ntohs(a.sin_port);
  }
  ~Peer() { ::close(fd_); }
  std::uint16_t port() const { return port_; }
  // Everything that arrived within `wait`.
  std::vector<std::vector<std::uint8_t>> receive(std::chrono::milliseconds wait = 20ms) {
    std::this_thread::sleep_for(wait);
    std::vector<std::vector<std::uint8_t>> out;
    std::array<std::uint8_t, 64> buf{};
    for (;;) {
      socklen_t len = sizeof from_;
      const ssize_t n = ::recvfrom(fd_, buf.data(), buf.size(), MSG_DONTWAIT,
                                   reinterpret_cast<sockaddr*>(&from_), &len);
      if (n < 0) break;
      out.emplace_back(buf.begin(), buf.begin() + n);
    }
    return out;
  }
  void reply(std::vector<std::uint8_t> d) {
    ::sendto(fd_, d.data(), d.size(), 0, reinterpret_cast<sockaddr*>(&from_), sizeof from_);
  }

 private:
  int fd_ = -1;
  std::uint16_t port_ = 0;
  sockaddr_in from_{};
};

// An inline OUT (length, flags, channel, address MSB first, packet) and its answer.
struct Answer {
  bool acked = false;
  std::vector<std::uint8_t> payload;
};
Answer exchange(UsbDevice& dev, std::uint64_t address, std::vector<std::uint8_t> packet) {
  std::vector<std::uint8_t> out{0, 0x12, 0};
  for (int i = 4; i >= 0; --i) out.push_back(static_cast<std::uint8_t>(address >> (8 * i)));
  out.insert(out.end(), packet.begin(), packet.end());
  out[0] = static_cast<std::uint8_t>(out.size());
  REQUIRE(dev.bulk_out(kCrazyradioBulkOut, out, 100ms).has_value());
  std::array<std::uint8_t, 64> in{};
  const auto n = dev.bulk_in(kCrazyradioBulkIn, in, 100ms);
  REQUIRE(n.has_value());
  REQUIRE(*n >= 2);
  REQUIRE(in[0] == *n);
  return {(in[1] & 0x01) != 0, std::vector<std::uint8_t>(in.begin() + 2, in.begin() + *n)};
}

}  // namespace

TEST_CASE("udp radio: a Crazyradio 2.0 to the driver, datagrams to the drones") {
  Peer cf1, cf2;
  auto backend = UdpRadioBackend::create({{"127.0.0.1", cf1.port()}, {"127.0.0.1", cf2.port()}},
                                         UdpRadioConfig{150ms, 30ms, 1000us, 0us, 4});
  REQUIRE(backend.has_value());
  const auto listed = (*backend)->list(kCrazyradioVendorId, kCrazyradioProductId);
  REQUIRE(listed.size() == 1);
  CHECK(listed[0].bcd_device == 0x0504);  // inline mode
  CHECK(listed[0].serial == "UDP");
  auto opened = (*backend)->open(listed[0]);
  REQUIRE(opened.has_value());
  UsbDevice& dev = **opened;
  const std::uint64_t a1 = udp_link_address(cf1.port());

  // Not heard yet: not acked; the packet went out, with CrazySim's connect byte and an echo.
  auto r = exchange(dev, a1, {0x30, 0x01});
  CHECK_FALSE(r.acked);
  auto got = cf1.receive();
  CHECK(std::find(got.begin(), got.end(), std::vector<std::uint8_t>{0xF3}) != got.end());
  CHECK(std::find(got.begin(), got.end(), std::vector<std::uint8_t>{0x30, 0x01}) != got.end());
  CHECK(std::find(got.begin(), got.end(), std::vector<std::uint8_t>{0xF0, 'f', 'l', 'k', 'd'}) !=
        got.end());
  CHECK(cf2.receive(0ms).empty());  // the other drone heard nothing

  // It answers: the echo's reply is taken, the telemetry packet is the next ack's payload.
  cf1.reply({0xF0, 'f', 'l', 'k', 'd'});
  cf1.reply({0x52, 0x01, 0x02});
  std::this_thread::sleep_for(10ms);
  r = exchange(dev, a1, {0xFF});  // a poll: never sent
  CHECK(r.acked);
  CHECK(r.payload == std::vector<std::uint8_t>{0x52, 0x01, 0x02});
  r = exchange(dev, a1, {0xFF});
  CHECK(r.acked);
  CHECK(r.payload.empty());
  CHECK(cf1.receive().empty());

  // Paced: a second packet within 1 ms is not acked (the link sends it again) and not sent.
  r = exchange(dev, a1, {0x30, 0x02});
  CHECK(r.acked);
  r = exchange(dev, a1, {0x30, 0x03});
  CHECK_FALSE(r.acked);
  got = cf1.receive();
  CHECK(got == std::vector<std::vector<std::uint8_t>>{{0x30, 0x02}});

  // A broadcast reaches both, unacked.
  std::this_thread::sleep_for(2ms);
  r = exchange(dev, kBroadcastAddress, {0x3C, 0x09});
  CHECK_FALSE(r.acked);
  got = cf1.receive();
  CHECK(std::find(got.begin(), got.end(), std::vector<std::uint8_t>{0x3C, 0x09}) != got.end());
  got = cf2.receive(0ms);
  CHECK(std::find(got.begin(), got.end(), std::vector<std::uint8_t>{0x3C, 0x09}) != got.end());

  // Silent past `alive`: no ack, a radio silence to the link's health.
  std::this_thread::sleep_for(200ms);
  r = exchange(dev, a1, {0xFF});
  CHECK_FALSE(r.acked);

  // A full queue drops the oldest (depth 4 here), counted.
  for (std::uint8_t i = 0; i < 6; ++i) cf1.reply({0x52, i});
  std::this_thread::sleep_for(10ms);
  r = exchange(dev, a1, {0xFF});
  CHECK(r.acked);
  CHECK(r.payload == std::vector<std::uint8_t>{0x52, 2});
  const auto stats = (*backend)->stats();
  CHECK(stats[0].dropped == 2);
  CHECK(stats[0].paced == 1);

  // An address it does not serve: no ack, nothing sent anywhere.
  r = exchange(dev, udp_link_address(1), {0x30, 0x01});
  CHECK_FALSE(r.acked);
}

TEST_CASE("udp radio: a host that is not an IPv4 address is refused") {
  auto backend = UdpRadioBackend::create({{"localhost", 19850}});
  REQUIRE_FALSE(backend.has_value());
  CHECK(backend.error().find("IPv4") != std::string::npos);
}
