#pragma once
// An OptiTrack NatNet client (Motive 2.x and later: NatNet 3.0 to 4.x) on the caller's Asio
// io_context, from NatNet's public packet description (mocap/natnet_codec.hpp). It asks the
// server (its command port, 1510) for its server info (NatNet version, clock, data port,
// multicast or not) and its model definitions (rigid-body names by id), then receives the
// frames: from the multicast group the server names (joined on the data port), or in
// unicast on its own data socket, which sends the server a keep-alive every second so it
// knows where to stream (and frames that come to the command socket are read too). The
// connect and the model request are repeated every second until answered; the models are
// asked again when a frame says they changed or names an unknown id (once a second at
// most). Each frame becomes a PoseFrame of named bodies, in flockd's frame (z up; with
// up_axis y, Motive's default, rotated +90 degrees about x), its latency from the
// camera's mid-exposure to the server's transmit on the server's clock. Malformed
// datagrams are counted by kind and dropped. Never throws after open().

#include <utility>  // before Asio: Boost 1.74's awaitable.hpp needs std::exchange

#include <boost/asio.hpp>

#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "base/clock.hpp"
#include "base/result.hpp"
#include "mocap/natnet_codec.hpp"
#include "mocap/pose_source.hpp"
#include "mocap/up_axis.hpp"

namespace flockd::mocap {

struct NatNetSourceConfig {
  std::string server = "127.0.0.1:1510";  // the server's command port
  UpAxis up_axis = UpAxis::z;
  // Single-marker tracking: each frame's unlabelled points become PoseFrame::markers. They
  // are the labeled-marker list's points that belong to no asset (model 0) or are flagged
  // unlabelled, not occluded; a frame whose list is empty (a server before Motive 2) gives
  // its deprecated "other markers" instead, so a point is never read twice.
  bool read_markers = false;
};

class NatNetSource final : public PoseSource {
 public:
  static Result<std::unique_ptr<NatNetSource>> open(boost::asio::io_context& io,
                                                    NatNetSourceConfig config, Clock& clock,
                                                    FrameHandler on_frame);
  ~NatNetSource() override;

  std::string_view protocol() const override { return "natnet"; }
  std::string endpoint() const override { return config_.server; }
  const PoseSourceStats& stats() const override { return stats_; }
  // What the server said of itself, once it has.
  const std::optional<NatNetServerInfo>& server_info() const { return info_; }
  std::size_t known_bodies() const { return names_.size(); }
  std::uint64_t unknown_ids() const { return unknown_ids_; }

 private:
  NatNetSource(boost::asio::io_context& io, NatNetSourceConfig config, Clock& clock,
               FrameHandler on_frame);
  void tick();
  void receive(boost::asio::ip::udp::socket& s, boost::asio::ip::udp::endpoint& from,
               std::vector<std::uint8_t>& buffer);
  void on_datagram(std::span<const std::uint8_t> d);
  void open_data_socket();
  void send_command(NatNetMessage m);

  NatNetSourceConfig config_;
  boost::asio::ip::udp::endpoint server_;
  boost::asio::ip::udp::socket command_, data_;
  boost::asio::steady_timer timer_;
  boost::asio::ip::udp::endpoint command_from_, data_from_;
  Clock& clock_;
  FrameHandler on_frame_;
  std::vector<std::uint8_t> command_buffer_, data_buffer_;
  std::optional<NatNetServerInfo> info_;
  bool have_models_ = false;
  bool models_wanted_ = false;  // asked again (changed, or an unknown id)
  std::map<std::int32_t, std::string> names_;
  std::uint64_t unknown_ids_ = 0;
  PoseSourceStats stats_;
  PoseFrame scratch_;
  // The handlers check it: the sockets may close while a receive is queued.
  std::shared_ptr<bool> alive_ = std::make_shared<bool>(true);
};

}  // namespace flockd::mocap
