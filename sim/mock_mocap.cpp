#include "sim/mock_mocap.hpp"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <sys/socket.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <cmath>
#include <cstring>

#include "mocap/natnet_codec.hpp"
#include "mocap/plain_codec.hpp"
#include "mocap/qtm_codec.hpp"
#include "sim/seeded_normal.hpp"

namespace flockd::sim {

std::string_view to_string(MockMocapWire w) {
  switch (w) {
    case MockMocapWire::plain:
      return "plain";
    case MockMocapWire::natnet:
      return "natnet";
    case MockMocapWire::qtm:
      return "qtm";
  }
  return "?";
}

namespace {
constexpr mocap::NatNetVersion kNatNet{4, 1};   // what the mock serves: Motive 3.1's
constexpr std::size_t kQtmOutLimit = 1u << 20;  // a client this far behind is dropped

sockaddr_in loopback(std::uint16_t port) {
  sockaddr_in at{};
  at.sin_family = AF_INET;
  at.sin_port = htons(port);
  at.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  return at;
}
}  // namespace

Result<std::unique_ptr<MockMocap>> MockMocap::open(MockMocapConfig config,
                                                   std::vector<std::string> bodies, Nanos start) {
  if (!(config.rate_hz > 0.0) || !std::isfinite(config.rate_hz) || !(config.noise_m >= 0.0) ||
      config.latency < Nanos{0}) {
    return unexpected(std::string("mock mocap: rate must be > 0, noise and latency >= 0"));
  }
  UniqueFd fd(::socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC | SOCK_NONBLOCK, 0));
  if (fd.get() < 0) return unexpected("mock mocap: socket: " + std::string(std::strerror(errno)));
  if (config.wire == MockMocapWire::natnet) {
    const sockaddr_in at = loopback(0);
    if (::bind(fd.get(), reinterpret_cast<const sockaddr*>(&at), sizeof at) != 0) {
      return unexpected("mock mocap: bind: " + std::string(std::strerror(errno)));
    }
  }
  UniqueFd listener;
  if (config.wire == MockMocapWire::qtm) {
    listener = UniqueFd(::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC | SOCK_NONBLOCK, 0));
    const sockaddr_in at = loopback(0);
    if (listener.get() < 0 ||
        ::bind(listener.get(), reinterpret_cast<const sockaddr*>(&at), sizeof at) != 0 ||
        ::listen(listener.get(), 4) != 0) {
      return unexpected("mock mocap: qtm listener: " + std::string(std::strerror(errno)));
    }
  }
  std::unique_ptr<MockMocap> m(new MockMocap(config, std::move(bodies), start, std::move(fd)));
  m->qtm_listen_ = std::move(listener);
  return m;
}

MockMocap::MockMocap(MockMocapConfig config, std::vector<std::string> bodies, Nanos start,
                     UniqueFd fd)
    : config_(config),
      bodies_(std::move(bodies)),
      occluded_until_(bodies_.size(), Nanos{0}),
      start_(start),
      rng_(config.seed ^ 0x6d6f636170ULL),  // its own stream: "mocap"
      fd_(std::move(fd)) {}

Nanos MockMocap::exposure_time(std::uint64_t k) const {
  return start_ + from_seconds(static_cast<double>(k) / config_.rate_hz);
}

Nanos MockMocap::next_event() const {
  Nanos next = exposure_time(next_frame_);
  if (!pending_.empty()) next = std::min(next, pending_.front().send_at);
  return next;
}

void MockMocap::set_occluded(std::size_t body, Nanos until) {
  if (body < occluded_until_.size()) occluded_until_[body] = until;
}

std::uint16_t MockMocap::server_port() const {
  sockaddr_in at{};
  socklen_t len = sizeof at;
  const int fd = config_.wire == MockMocapWire::qtm ? qtm_listen_.get() : fd_.get();
  if (::getsockname(fd, reinterpret_cast<sockaddr*>(&at), &len) != 0) return 0;
  return ntohs(at.sin_port);
}

void MockMocap::qtm_drop_client() {
  qtm_client_.reset();
  qtm_in_.clear();
  qtm_out_.clear();
  qtm_udp_.reset();
  qtm_tcp_stream_ = false;
}

void MockMocap::qtm_write(const std::vector<std::uint8_t>& bytes) {
  if (qtm_client_.get() < 0) return;
  qtm_out_.insert(qtm_out_.end(), bytes.begin(), bytes.end());
  while (!qtm_out_.empty()) {
    const ssize_t n =
        ::send(qtm_client_.get(), qtm_out_.data(), qtm_out_.size(), MSG_NOSIGNAL | MSG_DONTWAIT);
    if (n <= 0) break;  // full (the rest waits for the next step) or gone (the read sees it)
    qtm_out_.erase(qtm_out_.begin(), qtm_out_.begin() + n);
  }
  if (qtm_out_.size() > kQtmOutLimit) {
    ++stats_.send_errors;
    qtm_drop_client();
  }
}

void MockMocap::serve_qtm() {
  if (qtm_client_.get() < 0) {
    UniqueFd c(::accept4(qtm_listen_.get(), nullptr, nullptr, SOCK_CLOEXEC | SOCK_NONBLOCK));
    if (c.get() < 0) return;
    // Each frame leaves as it is written, not held for the last one's ack: on the
    // simulated clock a frame Nagle delays arrives stale.
    const int one = 1;
    ::setsockopt(c.get(), IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
    qtm_client_ = std::move(c);
    qtm_write(mocap::encode_qtm_text(mocap::QtmPacketType::command, "QTM RT Interface connected"));
  }
  std::array<std::uint8_t, 4096> buf{};
  for (;;) {
    const ssize_t n = ::recv(qtm_client_.get(), buf.data(), buf.size(), MSG_DONTWAIT);
    if (n == 0 || (n < 0 && errno != EAGAIN && errno != EWOULDBLOCK)) {
      qtm_drop_client();  // closed: the next step accepts the next one
      return;
    }
    if (n < 0) break;
    qtm_in_.insert(qtm_in_.end(), buf.begin(), buf.begin() + n);
  }
  qtm_write({});  // what the last step could not send
  for (;;) {
    const auto p =
        mocap::decode_qtm_packet(std::span<const std::uint8_t>(qtm_in_.data(), qtm_in_.size()));
    if (!p) {
      qtm_drop_client();  // a broken stream: QTM would close it too
      return;
    }
    if (!p->has_value()) return;
    const auto text = mocap::decode_qtm_text((*p)->payload);
    const std::string cmd = text ? *text : std::string();
    qtm_in_.erase(qtm_in_.begin(), qtm_in_.begin() + static_cast<std::ptrdiff_t>((*p)->size));
    using mocap::QtmPacketType;
    if (cmd.rfind("Version ", 0) == 0) {
      qtm_write(mocap::encode_qtm_text(QtmPacketType::command, "Version set to " + cmd.substr(8)));
    } else if (cmd == "GetParameters 6D") {
      qtm_write(
          mocap::encode_qtm_text(QtmPacketType::xml, mocap::encode_qtm_6d_parameters(bodies_)));
    } else if (cmd.rfind("StreamFrames AllFrames", 0) == 0) {
      // "StreamFrames AllFrames [UDP:port ]components": the client's port on this host; the
      // components 6D, 6DRes, 3DNoLabels, 3DNoLabelsRes (anything else QTM would refuse).
      bool six_d = false, markers = false, residual = false, bad = false;
      std::optional<long> port;
      std::size_t from = 22;
      while (from < cmd.size()) {
        const std::size_t sp = cmd.find(' ', from);
        const std::string word = cmd.substr(from, sp == std::string::npos ? sp : sp - from);
        from = sp == std::string::npos ? cmd.size() : sp + 1;
        if (word.empty()) continue;
        if (word.rfind("UDP:", 0) == 0) {
          port = std::strtol(word.c_str() + 4, nullptr, 10);
        } else if (word == "6D" || word == "6DRes") {
          six_d = true;
          residual = residual || word == "6DRes";
        } else if (word == "3DNoLabels" || word == "3DNoLabelsRes") {
          markers = true;
          residual = residual || word == "3DNoLabelsRes";
        } else {
          bad = true;
        }
      }
      if (bad || (!six_d && !markers)) {
        qtm_write(mocap::encode_qtm_text(QtmPacketType::error, "Parse error"));
        continue;
      }
      if (port && (*port <= 0 || *port > 65535)) {
        qtm_write(mocap::encode_qtm_text(QtmPacketType::error, "Bad UDP port"));
        continue;
      }
      qtm_udp_.reset();
      qtm_tcp_stream_ = !port;
      qtm_6d_ = six_d;
      qtm_markers_ = markers;
      qtm_residual_ = residual;
      if (port) qtm_udp_ = loopback(static_cast<std::uint16_t>(*port));
    } else {
      qtm_write(mocap::encode_qtm_text(QtmPacketType::error, "Parse error"));
    }
  }
}

void MockMocap::send_qtm(const mocap::PoseFrame& frame, Nanos exposed) {
  if (!qtm_udp_ && !qtm_tcp_stream_) return;  // nobody asked for frames
  mocap::QtmFrame f;
  f.timestamp_us = std::chrono::duration_cast<std::chrono::microseconds>(exposed - start_).count();
  f.frame_number = static_cast<std::uint32_t>(frame.sequence);
  f.has_6d = qtm_6d_;
  f.has_markers = qtm_markers_;
  // QTM numbers each unlabelled trajectory; the mock's points are numbered in the frame's
  // (shuffled) order, so an id says nothing about which drone it is (flockd reads none).
  for (std::size_t k = 0; k < frame.markers.size() && qtm_markers_; ++k) {
    mocap::QtmMarker m;
    for (int c = 0; c < 3; ++c)
      m.position_mm[static_cast<std::size_t>(c)] = static_cast<float>(1000.0 * frame.markers[k][c]);
    m.id = static_cast<std::uint32_t>(k + 1);
    if (qtm_residual_) m.residual = static_cast<float>(1000.0 * config_.noise_m);
    f.markers.push_back(m);
  }
  f.bodies.reserve(frame.bodies.size());
  for (const auto& b : frame.bodies) {
    mocap::QtmBody q;
    if (!b.tracked) {
      q.position_mm.fill(std::nanf(""));
      q.rotation.fill(std::nanf(""));
    } else {
      for (int k = 0; k < 3; ++k)
        q.position_mm[static_cast<std::size_t>(k)] = static_cast<float>(1000.0 * b.position[k]);
      q.set_rotation(b.attitude ? b.attitude->toRotationMatrix() : Eigen::Matrix3d::Identity());
      if (qtm_residual_) q.residual = static_cast<float>(1000.0 * config_.noise_m);
    }
    f.bodies.push_back(q);
  }
  const auto bytes = mocap::encode_qtm_packet(mocap::QtmPacketType::data,
                                              mocap::encode_qtm_data(f, qtm_residual_));
  if (qtm_tcp_stream_) {
    qtm_write(bytes);
    ++stats_.frames_sent;
  } else if (send_to(bytes, *qtm_udp_)) {
    ++stats_.frames_sent;
  }
}

void MockMocap::serve_natnet() {
  std::array<std::uint8_t, 1024> buf{};
  for (;;) {
    sockaddr_in from{};
    socklen_t len = sizeof from;
    const ssize_t n =
        ::recvfrom(fd_.get(), buf.data(), buf.size(), 0, reinterpret_cast<sockaddr*>(&from), &len);
    if (n < 0) return;  // nothing more (non-blocking)
    const auto p = mocap::decode_natnet_packet(
        std::span<const std::uint8_t>(buf.data(), static_cast<std::size_t>(n)));
    if (!p) continue;
    switch (static_cast<mocap::NatNetMessage>(p->id)) {
      case mocap::NatNetMessage::connect: {
        natnet_client_ = from;
        mocap::NatNetServerInfo info;
        info.app_name = "flockd mock mocap";
        info.natnet_version = {static_cast<std::uint8_t>(kNatNet.major),
                               static_cast<std::uint8_t>(kNatNet.minor), 0, 0};
        info.clock_hz = 1000000000;  // its clock is the simulation's, in nanoseconds
        info.multicast = false;
        send_to(mocap::encode_server_info(info), from);
        break;
      }
      case mocap::NatNetMessage::request_model_def: {
        std::vector<mocap::NatNetRigidBodyDef> defs;
        for (std::size_t i = 0; i < bodies_.size(); ++i)
          defs.push_back({static_cast<std::int32_t>(i + 1), bodies_[i]});
        send_to(mocap::encode_model_def(defs, kNatNet), from);
        break;
      }
      case mocap::NatNetMessage::keep_alive:
        natnet_data_ = from;
        break;
      default:
        break;
    }
  }
}

bool MockMocap::send_to(const std::vector<std::uint8_t>& bytes, const sockaddr_in& to) {
  const ssize_t n = ::sendto(fd_.get(), bytes.data(), bytes.size(), 0,
                             reinterpret_cast<const sockaddr*>(&to), sizeof to);
  if (n == static_cast<ssize_t>(bytes.size())) return true;
  ++stats_.send_errors;
  return false;
}

void MockMocap::step(Nanos now, const std::function<MockBodyTruth(std::size_t)>& truth) {
  if (config_.wire == MockMocapWire::natnet) serve_natnet();
  if (config_.wire == MockMocapWire::qtm) serve_qtm();
  for (Nanos at = exposure_time(next_frame_); at <= now; at = exposure_time(++next_frame_)) {
    if (at < down_until_) continue;  // the system is down: nothing exposed, nothing sent
    mocap::PoseFrame f;
    f.sequence = next_frame_;
    f.latency_us = static_cast<std::uint32_t>(
        std::chrono::duration_cast<std::chrono::microseconds>(config_.latency).count());
    f.bodies.reserve(bodies_.size());
    for (std::size_t i = 0; i < bodies_.size(); ++i) {
      mocap::BodyPose b;
      b.name = bodies_[i];
      const MockBodyTruth t = truth(i);
      if (at < occluded_until_[i]) {
        b.tracked = false;  // named, flagged untracked, as a mocap reports a lost body
      } else {
        b.position = t.position + config_.noise_m * normal3(rng_);
        if (config_.attitude) b.attitude = t.attitude;
      }
      f.bodies.push_back(std::move(b));
    }
    if (config_.single_marker) {
      for (const auto& b : f.bodies) {
        if (b.tracked) f.markers.push_back(b.position);
      }
      // Fisher-Yates on the raw draws: the same order on every standard library.
      for (std::size_t k = f.markers.size(); k > 1; --k) {
        std::swap(f.markers[k - 1], f.markers[static_cast<std::size_t>(rng_() % k)]);
      }
      f.bodies.clear();
    }
    ++stats_.frames_exposed;
    pending_.push_back({at + config_.latency, at, std::move(f)});
  }
  while (!pending_.empty() && pending_.front().send_at <= now) {
    send(pending_.front().frame, pending_.front().exposed, now);
    pending_.pop_front();
  }
}

void MockMocap::send(const mocap::PoseFrame& frame, Nanos exposed, Nanos now) {
  if (config_.wire == MockMocapWire::qtm) return send_qtm(frame, exposed);
  if (config_.wire == MockMocapWire::natnet) {
    const auto& to = natnet_data_ ? natnet_data_ : natnet_client_;
    if (!to) return;  // no client yet
    mocap::NatNetFrame f;
    f.frame_number = static_cast<std::int32_t>(frame.sequence & 0x7FFFFFFF);
    f.mid_exposure = static_cast<std::uint64_t>(exposed.count());
    f.data_received = f.mid_exposure;
    f.transmit = static_cast<std::uint64_t>(now.count());
    for (std::size_t i = 0; i < frame.bodies.size(); ++i) {
      const auto& b = frame.bodies[i];
      mocap::NatNetRigidBody r;
      r.id = static_cast<std::int32_t>(i + 1);
      r.tracked = b.tracked;
      for (int k = 0; k < 3; ++k)
        r.position[static_cast<std::size_t>(k)] = static_cast<float>(b.position[k]);
      if (b.attitude) {
        r.quaternion = {static_cast<float>(b.attitude->x()), static_cast<float>(b.attitude->y()),
                        static_cast<float>(b.attitude->z()), static_cast<float>(b.attitude->w())};
      }
      f.bodies.push_back(r);
    }
    // Unlabelled points in the labeled-marker list with no model and the unlabelled flag,
    // and again in the deprecated "other markers" list: a client must read them once.
    for (std::size_t k = 0; k < frame.markers.size(); ++k) {
      mocap::NatNetMarker m;
      m.id = static_cast<std::int32_t>(k + 1);  // model 0, marker k + 1
      for (int c = 0; c < 3; ++c) {
        m.position[static_cast<std::size_t>(c)] = static_cast<float>(frame.markers[k][c]);
      }
      m.size = 0.014f;
      m.params = mocap::NatNetMarker::kUnlabeled;
      m.residual = static_cast<float>(config_.noise_m);
      f.labeled_markers.push_back(m);
      f.other_markers.push_back(m.position);
    }
    if (send_to(mocap::encode_frame(f, kNatNet), *to)) ++stats_.frames_sent;
    return;
  }
  if (port_ == 0) return;
  auto bytes = mocap::encode_plain(frame);
  if (!bytes) {
    ++stats_.send_errors;
    return;
  }
  if (send_to(*bytes, loopback(port_))) ++stats_.frames_sent;
}

}  // namespace flockd::sim
