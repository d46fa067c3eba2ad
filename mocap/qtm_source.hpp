#pragma once
// A Qualisys Track Manager real-time client on the caller's Asio io_context, from Qualisys's
// public RT protocol description (mocap/qtm_codec.hpp). It connects over TCP to the server's
// little-endian port (22223 by default), waits for QTM's welcome, sets the protocol version
// (1.19, the one libmotioncapture asks for), asks for the 6D parameters (the body names, in
// the order frames list them) and starts the stream of 6D with residuals: over UDP to its
// own socket (the server sends to this host's address at the port the command names) or on
// the TCP connection itself. A lost connection, a refused command, a broken TCP stream, a
// handshake not done within 3 s or a host gone silent (TCP keep-alives, about 5 s) closes
// it; it connects again a second later, so a QTM that starts after flockd, or restarts, is
// picked up. The parameters are asked again at once when QTM says its settings changed or
// a measurement started (frames are held until they come: a body added in the middle
// shifts every name after it), and when a frame has more or fewer bodies than names (once
// a second at most). Datagrams not from QTM's address are dropped and counted. Timeouts
// are on the steady clock, the network's; frames are stamped with the caller's clock.
//
// Each frame becomes a PoseFrame of named bodies in flockd's frame: millimetres to metres,
// the column-major rotation to a quaternion, z up (or, with up_axis y, turned as for NatNet);
// a body QTM did not track (NaN position) is flagged untracked. QTM's 6D stream carries no
// latency field, so the frame's latency is 0: flockd's mocap-to-air latency with Qualisys
// counts from the frame's arrival (docs/mocap.md). Malformed packets are counted by kind
// and dropped. With read_markers (single-marker tracking) it streams QTM's unlabelled 3D
// points instead (no 6D parameters, no names to hold frames for) into PoseFrame::markers,
// mm to m, a non-finite point dropped. Never throws after open().

#include <utility>  // before Asio: Boost 1.74's awaitable.hpp needs std::exchange

#include <boost/asio.hpp>

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "base/clock.hpp"
#include "base/result.hpp"
#include "mocap/pose_source.hpp"
#include "mocap/qtm_codec.hpp"
#include "mocap/up_axis.hpp"

namespace flockd::mocap {

enum class QtmStream { udp, tcp };
std::string_view to_string(QtmStream s);

struct QtmSourceConfig {
  std::string server = "127.0.0.1:22223";  // the server's little-endian RT port
  QtmStream stream = QtmStream::udp;
  UpAxis up_axis = UpAxis::z;
  // Single-marker tracking: stream 3D points without labels (StreamFrames ... 3DNoLabels)
  // into PoseFrame::markers instead of 6D bodies; no 6D parameters are asked.
  bool read_markers = false;
};

// Where the client is in its conversation with QTM.
enum class QtmState { connecting, welcome, version, parameters, streaming };
std::string_view to_string(QtmState s);

class QtmSource final : public PoseSource {
 public:
  static Result<std::unique_ptr<QtmSource>> open(boost::asio::io_context& io,
                                                 QtmSourceConfig config, Clock& clock,
                                                 FrameHandler on_frame);
  ~QtmSource() override;

  std::string_view protocol() const override { return "qualisys"; }
  std::string endpoint() const override { return config_.server; }
  const PoseSourceStats& stats() const override { return stats_; }
  QtmState state() const { return state_; }
  std::size_t known_bodies() const { return names_.size(); }
  std::uint64_t unknown_bodies() const { return unknown_bodies_; }
  std::uint64_t held_frames() const { return held_frames_; }
  std::uint64_t foreign_datagrams() const { return foreign_datagrams_; }
  std::uint64_t connects() const { return connects_; }
  // The UDP port frames are asked to (0 with stream tcp or before the first connect).
  std::uint16_t udp_port() const;

 private:
  QtmSource(boost::asio::io_context& io, QtmSourceConfig config, Clock& clock,
            FrameHandler on_frame);
  void tick();
  void connect();
  void ask_parameters();
  void start_streaming();
  void read();
  void on_tcp_bytes(std::size_t n);
  void receive_udp();
  // One packet from either channel; false when the connection must close.
  bool on_packet(const QtmPacket& p, bool from_tcp);
  void on_frame(std::span<const std::uint8_t> payload);
  void on_markers(const QtmFrame& frame);
  void send(std::string_view command);  // queued, written in order
  void write_next();
  void drop_connection(const std::string& why);

  QtmSourceConfig config_;
  boost::asio::ip::tcp::endpoint server_;
  boost::asio::ip::tcp::socket tcp_;
  boost::asio::ip::udp::socket udp_;
  boost::asio::steady_timer timer_;
  boost::asio::ip::udp::endpoint udp_from_;
  Clock& clock_;
  FrameHandler on_frame_;
  QtmState state_ = QtmState::connecting;
  bool connect_pending_ = false;
  std::chrono::steady_clock::time_point connect_started_{};
  std::vector<std::string> out_;  // commands waiting to be written, the first in flight
  bool writing_ = false;
  std::vector<std::uint8_t> tcp_in_;  // bytes read and not yet a whole packet
  std::size_t tcp_have_ = 0;
  std::vector<std::uint8_t> udp_buffer_;
  std::vector<std::string> names_;
  bool parameters_wanted_ = false;
  bool holding_frames_ = false;  // the bodies may have changed: names first
  std::chrono::steady_clock::time_point parameters_asked_{};
  std::uint64_t unknown_bodies_ = 0;
  std::uint64_t held_frames_ = 0;
  std::uint64_t foreign_datagrams_ = 0;
  std::uint64_t connects_ = 0;
  PoseSourceStats stats_;
  PoseFrame scratch_;
  // The handlers check it: the sockets may close while an operation is queued.
  std::shared_ptr<bool> alive_ = std::make_shared<bool>(true);
};

}  // namespace flockd::mocap
