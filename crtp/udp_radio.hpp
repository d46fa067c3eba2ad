#pragma once
// Crazyflies over UDP instead of a radio: udp://HOST:PORT links, as CrazySim serves its
// simulated Crazyflies (a ground-station port per drone, 19850 + N: the station sends 0xF3 to
// connect and 0xF4 to disconnect, then one CRTP packet per datagram each way) and as cflib's
// udp driver speaks to it.
//
// It plugs in at the UsbDevice seam as one virtual Crazyradio 2.0 in inline mode, so the
// links, the scheduler, telemetry and parameters are the radio's code unchanged. Each drone
// is an endpoint, known by the radio address its URI maps to (udp_link_address). What the
// air gave the radio layer, UDP does not, and the device stands in for it:
//   - acks: there are none. A packet counts as acked while the drone has been heard within
//     `alive` (its telemetry, its replies, or the link echoes this device sends it every
//     `echo_every` when it is otherwise silent; their replies are taken here, never passed
//     on), so LinkHealth sees a silent drone as a radio silence;
//   - the ack payload: one datagram the drone sent, oldest first (a bounded queue; the
//     oldest is dropped when full, counted);
//   - null packets (polls, the safelink probe) never leave: they only fetch what waits;
//   - pacing: the firmware's receive queue holds 5 packets (socketlink.c) and drops the
//     rest, so at most one datagram per `spacing` goes to a drone; a packet that would
//     exceed it is not acked, and the link sends it again;
//   - a broadcast goes to every endpoint (each drone hears it), unacked;
//   - each exchange takes `exchange_time` (a Crazyradio 2.0's order), so an idle scheduler
//     polling its links does not spin.
// Each endpoint has its own connected socket: datagrams from any other peer never arrive.

#include <chrono>
#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <string_view>
#include <vector>

#include "base/result.hpp"
#include "crtp/uri.hpp"
#include "crtp/usb_device.hpp"

namespace flockd::crtp {

struct UdpRadioConfig {
  std::chrono::milliseconds alive{150};
  std::chrono::milliseconds echo_every{30};
  std::chrono::microseconds spacing{1000};
  std::chrono::microseconds exchange_time{250};
  std::size_t queue_depth = 200;  // datagrams waiting per drone (the STM32's CRTP_TX_QUEUE_SIZE)
};

struct UdpEndpointStats {
  UdpEndpoint endpoint;
  std::uint64_t sent = 0;
  std::uint64_t received = 0;
  std::uint64_t echoes_sent = 0;
  std::uint64_t paced = 0;    // packets not sent (not acked) to keep the spacing
  std::uint64_t dropped = 0;  // received with the queue full
  std::uint64_t send_errors = 0;
};

class UdpRadioBackend final : public UsbBackend {
 public:
  // Fails on a host that is not an IPv4 address or a socket that cannot be made.
  static Result<std::unique_ptr<UdpRadioBackend>> create(std::vector<UdpEndpoint> endpoints,
                                                         UdpRadioConfig config = {});
  ~UdpRadioBackend() override;

  std::vector<UsbDeviceInfo> list(std::uint16_t vendor_id, std::uint16_t product_id) override;
  Result<std::unique_ptr<UsbDevice>, UsbError> open(const UsbDeviceInfo& device) override;
  std::vector<UsbHotplugEvent> poll_hotplug() override { return {}; }

  std::vector<UdpEndpointStats> stats() const;

  struct Shared;  // the endpoints' sockets and queues, shared with the open device

 private:
  explicit UdpRadioBackend(std::shared_ptr<Shared> shared) : shared_(std::move(shared)) {}
  std::shared_ptr<Shared> shared_;
};

}  // namespace flockd::crtp
