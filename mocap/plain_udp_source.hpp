#pragma once
// The plain input (mocap/plain_codec.hpp) on a UDP socket, on the caller's Asio io_context:
// one receive at a time into one 64 KiB buffer (the largest datagram there is), each
// datagram decoded and handed on, or counted by what was wrong with it and dropped. A
// multicast address is joined on every interface the system picks; anything else is bound.
// Never throws after open(); a socket error is counted and the receive goes on.

#include <utility>  // before Asio: Boost 1.74's awaitable.hpp needs std::exchange

#include <boost/asio.hpp>

#include <memory>
#include <string>
#include <vector>

#include "base/clock.hpp"
#include "base/result.hpp"
#include "mocap/pose_source.hpp"

namespace flockd::mocap {

// "host:port" (IPv4, or [IPv6]:port), e.g. "0.0.0.0:5005", "239.255.42.99:5005".
Result<boost::asio::ip::udp::endpoint> parse_endpoint(const std::string& text);

class PlainUdpSource final : public PoseSource {
 public:
  static Result<std::unique_ptr<PlainUdpSource>> open(boost::asio::io_context& io,
                                                      const std::string& listen, Clock& clock,
                                                      FrameHandler on_frame);
  ~PlainUdpSource() override;

  std::string_view protocol() const override { return "plain"; }
  std::string endpoint() const override;
  const PoseSourceStats& stats() const override { return stats_; }
  // The port actually bound (listen may say 0).
  std::uint16_t port() const;

 private:
  PlainUdpSource(boost::asio::io_context& io, Clock& clock, FrameHandler on_frame);
  void receive();
  void on_datagram(std::size_t n);

  boost::asio::ip::udp::socket socket_;
  boost::asio::ip::udp::endpoint sender_;
  Clock& clock_;
  FrameHandler on_frame_;
  std::vector<std::uint8_t> buffer_;
  PoseSourceStats stats_;
  // The receive handler checks it: the socket may close while a receive is queued.
  std::shared_ptr<bool> alive_ = std::make_shared<bool>(true);
};

}  // namespace flockd::mocap
