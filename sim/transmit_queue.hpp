#pragma once
// The STM32's CRTP transmit queue: every reply and log packet of the firmware's services
// waits here until the radio chip takes it. Models src/modules/src/crtp.c (crtpSendPacket
// into the link's transmit queue) with the queue of src/hal/src/radiolink.c.
//
// Simplified: one queue for every port (the firmware's is per link too); a packet sent to a
// full queue is dropped at once and counted, where the firmware's blocking senders would
// wait.

#include <cstddef>
#include <cstdint>
#include <deque>

#include "base/result.hpp"
#include "crtp/packet.hpp"

namespace flockd::sim {

class TransmitQueue {
 public:
  explicit TransmitQueue(std::size_t depth) : depth_(depth) {}

  void send(const crtp::CrtpPacket& p) {
    if (packets_.size() >= depth_) {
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
  std::uint64_t dropped() const { return dropped_; }  // queue full (replies, log data)

 private:
  std::size_t depth_;
  std::deque<crtp::CrtpPacket> packets_;
  std::uint64_t dropped_ = 0;
};

}  // namespace flockd::sim
