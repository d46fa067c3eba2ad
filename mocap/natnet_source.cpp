#include "mocap/natnet_source.hpp"

#include <cmath>

#include "mocap/plain_udp_source.hpp"  // parse_endpoint

namespace flockd::mocap {

namespace asio = boost::asio;
using asio::ip::udp;
using namespace std::chrono_literals;

namespace {
constexpr auto kRetry = 1s;  // connect, model requests, keep-alives
}  // namespace

NatNetSource::NatNetSource(asio::io_context& io, NatNetSourceConfig config, Clock& clock,
                           FrameHandler on_frame)
    : config_(std::move(config)),
      command_(io),
      data_(io),
      timer_(io),
      clock_(clock),
      on_frame_(std::move(on_frame)),
      command_buffer_(65536),
      data_buffer_(65536) {}

NatNetSource::~NatNetSource() {
  *alive_ = false;
  boost::system::error_code ignored;
  timer_.cancel();
  command_.close(ignored);
  data_.close(ignored);
}

Result<std::unique_ptr<NatNetSource>> NatNetSource::open(asio::io_context& io,
                                                         NatNetSourceConfig config, Clock& clock,
                                                         FrameHandler on_frame) {
  auto at = parse_endpoint(config.server);
  if (!at) return unexpected(at.error());
  std::unique_ptr<NatNetSource> s(
      new NatNetSource(io, std::move(config), clock, std::move(on_frame)));
  s->server_ = *at;
  boost::system::error_code ec;
  s->command_.open(at->protocol(), ec);
  if (!ec) s->command_.bind(udp::endpoint(at->protocol(), 0), ec);
  if (ec) return unexpected("mocap: natnet command socket: " + ec.message());
  s->receive(s->command_, s->command_from_, s->command_buffer_);
  s->tick();
  return s;
}

void NatNetSource::send_command(NatNetMessage m) {
  const auto bytes = encode_natnet_packet(m);
  boost::system::error_code ec;
  // The keep-alive goes from the data socket: in unicast it tells the server where to stream.
  auto& from = m == NatNetMessage::keep_alive ? data_ : command_;
  from.send_to(asio::buffer(bytes), server_, 0, ec);
  if (ec) ++stats_.receive_errors;
}

void NatNetSource::tick() {
  if (!info_) {
    send_command(NatNetMessage::connect);
  } else if (!have_models_ || models_wanted_) {
    send_command(NatNetMessage::request_model_def);
    models_wanted_ = false;
  }
  if (info_ && !data_.is_open()) open_data_socket();  // a failed open is tried again
  if (info_ && !info_->multicast && data_.is_open()) send_command(NatNetMessage::keep_alive);
  timer_.expires_after(kRetry);
  timer_.async_wait([this, alive = alive_](const boost::system::error_code& ec) {
    if (!*alive || ec) return;
    tick();
  });
}

void NatNetSource::open_data_socket() {
  boost::system::error_code ec;
  const auto& g = info_->multicast_group;
  if (info_->multicast) {
    const auto group = asio::ip::address_v4({g[0], g[1], g[2], g[3]});
    data_.open(udp::v4(), ec);
    if (!ec) data_.set_option(asio::socket_base::reuse_address(true), ec);
    if (!ec) data_.bind(udp::endpoint(udp::v4(), info_->data_port), ec);
    if (!ec) data_.set_option(asio::ip::multicast::join_group(group), ec);
  } else {
    data_.open(server_.protocol(), ec);
    if (!ec) data_.bind(udp::endpoint(server_.protocol(), 0), ec);
  }
  if (ec) {
    ++stats_.receive_errors;
    stats_.last_error = "natnet data socket: " + ec.message();
    boost::system::error_code ignored;
    data_.close(ignored);
    return;
  }
  receive(data_, data_from_, data_buffer_);
  if (!info_->multicast) send_command(NatNetMessage::keep_alive);
}

void NatNetSource::receive(udp::socket& s, udp::endpoint& from, std::vector<std::uint8_t>& buffer) {
  s.async_receive_from(asio::buffer(buffer), from,
                       [this, &s, &from, &buffer, alive = alive_](
                           const boost::system::error_code& ec, std::size_t n) {
                         if (!*alive || ec == asio::error::operation_aborted) return;
                         if (ec) {
                           ++stats_.receive_errors;
                         } else {
                           on_datagram(std::span<const std::uint8_t>(buffer.data(), n));
                         }
                         receive(s, from, buffer);
                       });
}

void NatNetSource::on_datagram(std::span<const std::uint8_t> d) {
  ++stats_.datagrams;
  const auto packet = decode_natnet_packet(d);
  if (!packet) return stats_.count_malformed(packet.error());
  switch (static_cast<NatNetMessage>(packet->id)) {
    case NatNetMessage::server_info: {
      auto info = decode_server_info(packet->payload);
      if (!info) return stats_.count_malformed(info.error());
      if (!info->version().at_least(3, 0)) {
        return stats_.count_malformed(
            {PlainError::bad_version,
             "server speaks NatNet " + std::to_string(info->version().major) + "." +
                 std::to_string(info->version().minor) + ", reads 3.0 and later"});
      }
      const bool first = !info_;
      info_ = *info;
      if (first) {
        open_data_socket();
        send_command(NatNetMessage::request_model_def);
      }
      return;
    }
    case NatNetMessage::model_def: {
      if (!info_) return;  // the version is needed to read it
      auto defs = decode_model_def(packet->payload, info_->version());
      if (!defs) return stats_.count_malformed(defs.error());
      names_.clear();
      for (const auto& b : *defs) names_[b.id] = b.name;
      have_models_ = true;
      return;
    }
    case NatNetMessage::frame:
      break;
    default:
      return;  // responses, message strings: nothing flockd needs
  }
  if (!info_) return;
  auto frame = decode_frame(packet->payload, info_->version());
  if (!frame) return stats_.count_malformed(frame.error());
  if (frame->models_changed) models_wanted_ = true;
  PoseFrame& out = scratch_;
  out.sequence = static_cast<std::uint64_t>(static_cast<std::uint32_t>(frame->frame_number));
  out.latency_us = 0;
  if (info_->clock_hz > 0 && frame->transmit >= frame->mid_exposure) {
    const double us = 1e6 * static_cast<double>(frame->transmit - frame->mid_exposure) /
                      static_cast<double>(info_->clock_hz);
    out.latency_us = static_cast<std::uint32_t>(std::min(us, 4e9));
  }
  out.bodies.clear();
  for (const auto& b : frame->bodies) {
    const auto name = names_.find(b.id);
    if (name == names_.end()) {
      ++unknown_ids_;
      models_wanted_ = true;
      continue;
    }
    BodyPose p;
    p.name = name->second;
    p.tracked = b.tracked;
    p.position = to_flockd_frame(Eigen::Vector3d(b.position[0], b.position[1], b.position[2]),
                                 config_.up_axis);
    const Eigen::Quaterniond q(b.quaternion[3], b.quaternion[0], b.quaternion[1], b.quaternion[2]);
    if (std::isfinite(q.norm()) && q.norm() > 1e-6) {
      p.attitude = to_flockd_frame(q.normalized(), config_.up_axis);
    }
    out.bodies.push_back(std::move(p));
  }
  out.markers.clear();
  if (config_.read_markers) {
    const auto add = [&](const std::array<float, 3>& m) {
      const Eigen::Vector3d at(m[0], m[1], m[2]);
      if (at.allFinite()) out.markers.push_back(to_flockd_frame(at, config_.up_axis));
    };
    if (!frame->labeled_markers.empty()) {
      for (const auto& m : frame->labeled_markers) {
        if ((m.model_id() == 0 || m.unlabeled()) && !m.occluded()) add(m.position);
      }
    } else {
      for (const auto& m : frame->other_markers) add(m);
    }
  }
  ++stats_.frames;
  if (on_frame_) on_frame_(out, clock_.now());
}

}  // namespace flockd::mocap
