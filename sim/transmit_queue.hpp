#pragma once
// The STM32's CRTP transmit queue: every reply and log packet of the firmware's services
// waits here until the radio chip takes it. Models src/modules/src/crtp.c of firmware
// 2026.04: crtpSendPacket and crtpSendPacketBlock into the CRTP_TX_QUEUE_SIZE (200) queue,
// and crtpTxTask, which hands each packet on to the link and retries forever (10 ms apart)
// until the link takes it, so nothing queued is ever dropped on the way to the radio.
// Who drops: only the non-blocking senders, when the queue is full. Of the services
// modelled those are log data (log.c, logRunBlock) and the supervisor's replies
// (crtp_supervisor.c, sendSupervisorResponse); every other service (param, log control and
// TOC, high-level commander, platform, link) sends with crtpSendPacketBlock, so its task
// waits for room and the reply goes out after the queue.
//
// Simplified: one queue for every port (the firmware's is per link too); radiolink.c's
// one-packet hand-over queue is folded into it; a blocking sender's packet is queued past
// the depth at once (the firmware's task would sleep, then queue it in the same order).

#include <cstddef>
#include <cstdint>
#include <deque>

#include "base/result.hpp"
#include "crtp/packet.hpp"
#include "crtp/param_log_codec.hpp"

namespace flockd::sim {

// crtp.c CRTP_TX_QUEUE_SIZE.
inline constexpr std::size_t kCrtpTxQueueSize = 200;

// The firmware sends this packet with crtpSendPacket (dropped when the queue is full)
// rather than crtpSendPacketBlock.
inline bool sent_without_blocking(const crtp::CrtpPacket& p) {
  return (p.port() == crtp::Port::log && p.channel() == crtp::kLogDataChannel) ||
         p.port() == crtp::Port::supervisor;
}

class TransmitQueue {
 public:
  explicit TransmitQueue(std::size_t depth) : depth_(depth) {}

  void send(const crtp::CrtpPacket& p) {
    if (packets_.size() >= depth_ && sent_without_blocking(p)) {
      ++dropped_;
      return;
    }
    packets_.push_back(p);
  }
  // An encoder's result: nothing to send when it failed.
  void send(const Result<crtp::CrtpPacket>& p) {
    if (p) send(*p);
  }

  bool empty() const { return packets_.empty(); }
  std::size_t size() const { return packets_.size(); }
  const crtp::CrtpPacket& front() const { return packets_.front(); }
  void pop() { packets_.pop_front(); }
  void clear() { packets_.clear(); }
  std::uint64_t dropped() const { return dropped_; }  // queue full: log data, supervisor replies

 private:
  std::size_t depth_;
  std::deque<crtp::CrtpPacket> packets_;
  std::uint64_t dropped_ = 0;
};

}  // namespace flockd::sim
