#include "mocap/qtm_source.hpp"

#include <netinet/in.h>
#include <netinet/tcp.h>
#include <sys/socket.h>

#include <cmath>
#include <cstring>

#include "mocap/le_bytes.hpp"
#include "mocap/plain_udp_source.hpp"  // parse_endpoint

namespace flockd::mocap {

namespace asio = boost::asio;
using asio::ip::tcp;
using asio::ip::udp;
using namespace std::chrono_literals;

std::string_view to_string(QtmStream s) {
  switch (s) {
    case QtmStream::udp:
      return "udp";
    case QtmStream::tcp:
      return "tcp";
  }
  return "?";
}

std::string_view to_string(QtmState s) {
  switch (s) {
    case QtmState::connecting:
      return "connecting";
    case QtmState::welcome:
      return "welcome";
    case QtmState::version:
      return "version";
    case QtmState::parameters:
      return "parameters";
    case QtmState::streaming:
      return "streaming";
  }
  return "?";
}

namespace {
using Steady = std::chrono::steady_clock;
constexpr auto kRetry = 1s;             // reconnects, repeated parameter requests
constexpr auto kConnectTimeout = 2s;    // a server that neither accepts nor refuses
constexpr auto kHandshakeTimeout = 3s;  // connected, but no welcome, version or names
constexpr std::string_view kVersion = "1.19";
constexpr std::string_view kWelcome = "QTM RT Interface connected";
constexpr std::size_t kReadChunk = 64 * 1024;

// TCP keep-alives: a QTM host that loses power or its cable is noticed in about 5 s (the
// command connection is idle while frames come over UDP). Linux's own options.
void keep_alive(tcp::socket& s) {
  boost::system::error_code ec;
  s.set_option(asio::socket_base::keep_alive(true), ec);
  const int idle = 2, interval = 1, count = 3;
  ::setsockopt(s.native_handle(), IPPROTO_TCP, TCP_KEEPIDLE, &idle, sizeof idle);
  ::setsockopt(s.native_handle(), IPPROTO_TCP, TCP_KEEPINTVL, &interval, sizeof interval);
  ::setsockopt(s.native_handle(), IPPROTO_TCP, TCP_KEEPCNT, &count, sizeof count);
}
}  // namespace

QtmSource::QtmSource(asio::io_context& io, QtmSourceConfig config, Clock& clock,
                     FrameHandler on_frame)
    : config_(std::move(config)),
      tcp_(io),
      udp_(io),
      timer_(io),
      clock_(clock),
      on_frame_(std::move(on_frame)),
      tcp_in_(kReadChunk),
      udp_buffer_(65536) {}

QtmSource::~QtmSource() {
  *alive_ = false;
  boost::system::error_code ignored;
  timer_.cancel();
  tcp_.close(ignored);
  udp_.close(ignored);
}

Result<std::unique_ptr<QtmSource>> QtmSource::open(asio::io_context& io, QtmSourceConfig config,
                                                   Clock& clock, FrameHandler on_frame) {
  auto at = parse_endpoint(config.server);
  if (!at) return unexpected(at.error());
  std::unique_ptr<QtmSource> s(new QtmSource(io, std::move(config), clock, std::move(on_frame)));
  s->server_ = tcp::endpoint(at->address(), at->port());
  if (s->config_.stream == QtmStream::udp) {
    boost::system::error_code ec;
    s->udp_.open(at->protocol(), ec);
    if (!ec) s->udp_.bind(udp::endpoint(at->protocol(), 0), ec);
    if (ec) return unexpected("mocap: qualisys stream socket: " + ec.message());
    s->receive_udp();
  }
  s->tick();
  return s;
}

std::uint16_t QtmSource::udp_port() const {
  boost::system::error_code ec;
  if (!udp_.is_open()) return 0;
  const auto at = udp_.local_endpoint(ec);
  return ec ? 0 : at.port();
}

void QtmSource::tick() {
  const auto now = Steady::now();
  switch (state_) {
    case QtmState::connecting:
      if (!connect_pending_) {
        connect();
      } else if (now - connect_started_ >= kConnectTimeout) {
        stats_.last_error = "qualisys connect: no answer from " + config_.server + " in 2 s";
        boost::system::error_code ignored;
        tcp_.close(ignored);  // its handler sees the abort and leaves it to the next tick
      }
      break;
    case QtmState::welcome:
    case QtmState::version:
    case QtmState::parameters:
      if (now - connect_started_ >= kHandshakeTimeout) {
        drop_connection("qualisys: no answer in " + std::string(to_string(state_)) +
                        " within 3 s of connecting");
      }
      break;
    case QtmState::streaming:
      if ((parameters_wanted_ || holding_frames_) && now - parameters_asked_ >= kRetry) {
        ask_parameters();
      }
      break;
  }
  timer_.expires_after(kRetry);
  timer_.async_wait([this, alive = alive_](const boost::system::error_code& ec) {
    if (!*alive || ec) return;
    tick();
  });
}

void QtmSource::connect() {
  connect_pending_ = true;
  connect_started_ = Steady::now();
  boost::system::error_code ignored;
  tcp_.close(ignored);
  tcp_.async_connect(server_, [this, alive = alive_](const boost::system::error_code& ec) {
    if (!*alive) return;
    connect_pending_ = false;
    if (ec) {
      if (ec != asio::error::operation_aborted) {
        ++stats_.receive_errors;
        stats_.last_error = "qualisys connect: " + ec.message();
      }
      boost::system::error_code ignored2;
      tcp_.close(ignored2);
      return;  // the next tick tries again
    }
    boost::system::error_code nodelay_ec;
    tcp_.set_option(tcp::no_delay(true), nodelay_ec);  // commands are small; send them now
    keep_alive(tcp_);
    ++connects_;
    connect_started_ = Steady::now();  // the handshake's deadline counts from here
    state_ = QtmState::welcome;
    tcp_have_ = 0;
    out_.clear();
    writing_ = false;
    read();
  });
}

void QtmSource::read() {
  if (tcp_have_ == tcp_in_.size()) tcp_in_.resize(tcp_in_.size() * 2);
  const std::uint64_t connection = connects_;
  tcp_.async_read_some(
      asio::buffer(tcp_in_.data() + tcp_have_, tcp_in_.size() - tcp_have_),
      [this, connection, alive = alive_](const boost::system::error_code& ec, std::size_t n) {
        if (!*alive || connection != connects_ || state_ == QtmState::connecting) return;
        if (ec) {
          ++stats_.receive_errors;
          return drop_connection(ec == asio::error::eof
                                     ? "qualisys: the server closed the connection"
                                     : "qualisys: " + ec.message());
        }
        on_tcp_bytes(n);
        if (state_ != QtmState::connecting) read();
      });
}

void QtmSource::on_tcp_bytes(std::size_t n) {
  tcp_have_ += n;
  std::size_t used = 0;
  for (;;) {
    const auto p =
        decode_qtm_packet(std::span<const std::uint8_t>(tcp_in_.data() + used, tcp_have_ - used));
    if (!p) {
      stats_.count_malformed(p.error());
      // Past a broken header nothing in the stream can be trusted: start again.
      return drop_connection("qualisys: broken TCP stream: " + p.error().detail);
    }
    if (!p->has_value()) break;
    ++stats_.datagrams;
    const QtmPacket packet = **p;
    used += packet.size;
    if (!on_packet(packet, true)) return;
  }
  if (used > 0) {
    std::memmove(tcp_in_.data(), tcp_in_.data() + used, tcp_have_ - used);
    tcp_have_ -= used;
  }
  // A packet bigger than the buffer: room for all of it (bounded by kQtmMaxPacketBytes).
  if (tcp_have_ >= kQtmHeaderBytes) {
    const std::uint32_t size = LeReader(std::span<const std::uint8_t>(tcp_in_.data(), 4)).u32();
    if (size > tcp_in_.size()) tcp_in_.resize(size);
  }
}

void QtmSource::receive_udp() {
  udp_.async_receive_from(
      asio::buffer(udp_buffer_), udp_from_,
      [this, alive = alive_](const boost::system::error_code& ec, std::size_t n) {
        if (!*alive || ec == asio::error::operation_aborted) return;
        if (ec) {
          ++stats_.receive_errors;
        } else {
          ++stats_.datagrams;
          // Only QTM's: anyone else on the network could feed the drones their poses.
          if (udp_from_.address() != server_.address()) {
            ++foreign_datagrams_;
            stats_.count_malformed(
                {PlainError::bad_field,
                 "a datagram from " + udp_from_.address().to_string() + ", not QTM"});
            return receive_udp();
          }
          const auto d = std::span<const std::uint8_t>(udp_buffer_.data(), n);
          const auto p = decode_qtm_packet(d);
          if (!p) {
            stats_.count_malformed(p.error());
          } else if (!p->has_value() || (*p)->size != n) {
            stats_.count_malformed({PlainError::truncated, "a datagram of " + std::to_string(n) +
                                                               " bytes is not one whole packet"});
          } else if ((*p)->type == QtmPacketType::data) {
            on_frame((*p)->payload);
          }
        }
        receive_udp();
      });
}

void QtmSource::start_streaming() {
  std::string cmd = "StreamFrames AllFrames ";
  if (config_.stream == QtmStream::udp) cmd += "UDP:" + std::to_string(udp_port()) + " ";
  state_ = QtmState::streaming;
  send(cmd + (config_.read_markers ? "3DNoLabels" : "6DRes"));
}

void QtmSource::ask_parameters() {
  parameters_asked_ = Steady::now();
  parameters_wanted_ = false;
  send("GetParameters 6D");
}

bool QtmSource::on_packet(const QtmPacket& p, bool from_tcp) {
  switch (p.type) {
    case QtmPacketType::command: {
      auto text = decode_qtm_text(p.payload);
      if (!text) {
        stats_.count_malformed(text.error());
        return true;
      }
      if (state_ == QtmState::welcome && text->rfind(kWelcome, 0) == 0) {
        state_ = QtmState::version;
        send("Version " + std::string(kVersion));
        return true;
      }
      if (state_ == QtmState::version) {
        if (text->rfind("Version set to", 0) != 0) {
          drop_connection("qualisys: version " + std::string(kVersion) + " refused: " + *text);
          return false;
        }
        if (config_.read_markers) {
          start_streaming();  // points have no names to ask for
        } else {
          state_ = QtmState::parameters;
          ask_parameters();
        }
        return true;
      }
      return true;  // other replies carry nothing flockd needs
    }
    case QtmPacketType::xml: {
      auto text = decode_qtm_text(p.payload);
      auto names =
          text ? decode_qtm_6d_names(*text)
               : Result<std::vector<std::string>, PlainDecodeError>(unexpected(text.error()));
      if (!names) {
        stats_.count_malformed(names.error());
        if (state_ != QtmState::parameters) return true;  // keep the names it has
        drop_connection("qualisys: unreadable 6D parameters: " + names.error().detail);
        return false;
      }
      names_ = std::move(*names);
      holding_frames_ = false;
      if (state_ == QtmState::parameters) start_streaming();
      return true;
    }
    case QtmPacketType::error: {
      auto text = decode_qtm_text(p.payload);
      drop_connection("qualisys refused " + std::string(to_string(state_)) + ": " +
                      (text ? *text : std::string("(no text)")));
      return false;
    }
    case QtmPacketType::data:
      if (from_tcp) on_frame(p.payload);
      return true;
    case QtmPacketType::event: {
      if (p.payload.empty()) {
        stats_.count_malformed({PlainError::truncated, "an event without its number"});
        return true;
      }
      const auto e = static_cast<QtmEvent>(p.payload[0]);
      if (e == QtmEvent::qtm_shutting_down) {
        drop_connection("qualisys: QTM is shutting down");
        return false;
      }
      // The bodies may have changed with the settings or the measurement: until the names
      // come again, a frame could name a body by another's place.
      if ((e == QtmEvent::connected || e == QtmEvent::camera_settings_changed ||
           e == QtmEvent::capture_started || e == QtmEvent::rt_from_file_started ||
           e == QtmEvent::calibration_stopped) &&
          state_ == QtmState::streaming && !config_.read_markers) {
        holding_frames_ = true;
        ask_parameters();
      }
      return true;
    }
    default:
      return true;  // no more data (QTM is not measuring), files, discovery: nothing to do
  }
}

void QtmSource::on_frame(std::span<const std::uint8_t> payload) {
  if (state_ != QtmState::streaming) return;  // names first
  auto frame = decode_qtm_data(payload);
  if (!frame) return stats_.count_malformed(frame.error());
  if (config_.read_markers) return on_markers(*frame);
  if (!frame->has_6d) return;
  if (holding_frames_) {
    ++held_frames_;
    return;
  }
  if (frame->bodies.size() != names_.size()) parameters_wanted_ = true;  // asked at the tick
  PoseFrame& out = scratch_;
  out.sequence = frame->frame_number;
  out.latency_us = 0;  // the RT stream does not say (see the header)
  out.bodies.clear();
  for (std::size_t i = 0; i < frame->bodies.size(); ++i) {
    if (i >= names_.size()) {
      ++unknown_bodies_;
      continue;
    }
    const QtmBody& b = frame->bodies[i];
    BodyPose p;
    p.name = names_[i];
    p.tracked = b.tracked();
    if (p.tracked) {
      const Eigen::Vector3d mm(b.position_mm[0], b.position_mm[1], b.position_mm[2]);
      p.position = to_flockd_frame(Eigen::Vector3d(mm / 1000.0), config_.up_axis);
      const Eigen::Matrix3d r = b.rotation_matrix();
      // Only a rotation becomes an attitude: a degenerate matrix leaves the position alone.
      if (r.allFinite() && std::abs(r.determinant() - 1.0) < 0.05 &&
          (r.transpose() * r - Eigen::Matrix3d::Identity()).norm() < 0.05) {
        p.attitude = to_flockd_frame(Eigen::Quaterniond(r).normalized(), config_.up_axis);
      }
    }
    out.bodies.push_back(std::move(p));
  }
  ++stats_.frames;
  if (on_frame_) on_frame_(out, clock_.now());
}

void QtmSource::on_markers(const QtmFrame& frame) {
  if (!frame.has_markers) return;
  PoseFrame& out = scratch_;
  out.sequence = frame.frame_number;
  out.latency_us = 0;
  out.bodies.clear();
  out.markers.clear();
  for (const QtmMarker& m : frame.markers) {
    const Eigen::Vector3d mm(m.position_mm[0], m.position_mm[1], m.position_mm[2]);
    if (mm.allFinite())
      out.markers.push_back(to_flockd_frame(Eigen::Vector3d(mm / 1000.0), config_.up_axis));
  }
  ++stats_.frames;
  if (on_frame_) on_frame_(out, clock_.now());
}

void QtmSource::send(std::string_view command) {
  out_.emplace_back(command);
  if (!writing_) write_next();
}

void QtmSource::write_next() {
  if (out_.empty()) {
    writing_ = false;
    return;
  }
  writing_ = true;
  auto bytes = std::make_shared<std::vector<std::uint8_t>>(
      encode_qtm_text(QtmPacketType::command, out_.front()));
  const std::uint64_t connection = connects_;
  asio::async_write(
      tcp_, asio::buffer(*bytes),
      [this, bytes, connection, alive = alive_](const boost::system::error_code& ec, std::size_t) {
        if (!*alive || connection != connects_) return;
        if (ec) {
          writing_ = false;
          if (ec == asio::error::operation_aborted) return;
          ++stats_.receive_errors;
          return drop_connection("qualisys: send: " + ec.message());
        }
        out_.erase(out_.begin());
        write_next();
      });
}

void QtmSource::drop_connection(const std::string& why) {
  stats_.last_error = why;
  boost::system::error_code ignored;
  tcp_.close(ignored);
  state_ = QtmState::connecting;
  tcp_have_ = 0;
  names_.clear();
  parameters_wanted_ = false;
  holding_frames_ = false;
  out_.clear();
  writing_ = false;
}

}  // namespace flockd::mocap
