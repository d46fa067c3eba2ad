#include "sim/mock_mocap.hpp"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>

#include <array>
#include <cerrno>
#include <cmath>
#include <cstring>

#include "mocap/natnet_codec.hpp"
#include "mocap/plain_codec.hpp"
#include "sim/seeded_normal.hpp"

namespace flockd::sim {

namespace {
constexpr mocap::NatNetVersion kNatNet{4, 1};  // what the mock serves: Motive 3.1's
}  // namespace

Result<std::unique_ptr<MockMocap>> MockMocap::open(MockMocapConfig config,
                                                   std::vector<std::string> bodies, Nanos start) {
  if (!(config.rate_hz > 0.0) || !std::isfinite(config.rate_hz) || !(config.noise_m >= 0.0) ||
      config.latency < Nanos{0}) {
    return unexpected(std::string("mock mocap: rate must be > 0, noise and latency >= 0"));
  }
  UniqueFd fd(::socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC | SOCK_NONBLOCK, 0));
  if (fd.get() < 0) return unexpected("mock mocap: socket: " + std::string(std::strerror(errno)));
  if (config.natnet) {
    sockaddr_in at{};
    at.sin_family = AF_INET;
    at.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    if (::bind(fd.get(), reinterpret_cast<const sockaddr*>(&at), sizeof at) != 0) {
      return unexpected("mock mocap: bind: " + std::string(std::strerror(errno)));
    }
  }
  return std::unique_ptr<MockMocap>(new MockMocap(config, std::move(bodies), start, std::move(fd)));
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

std::uint16_t MockMocap::command_port() const {
  sockaddr_in at{};
  socklen_t len = sizeof at;
  if (::getsockname(fd_.get(), reinterpret_cast<sockaddr*>(&at), &len) != 0) return 0;
  return ntohs(at.sin_port);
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
  if (config_.natnet) serve_natnet();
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
    ++stats_.frames_exposed;
    pending_.push_back({at + config_.latency, at, std::move(f)});
  }
  while (!pending_.empty() && pending_.front().send_at <= now) {
    send(pending_.front().frame, pending_.front().exposed, now);
    pending_.pop_front();
  }
}

void MockMocap::send(const mocap::PoseFrame& frame, Nanos exposed, Nanos now) {
  if (config_.natnet) {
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
    if (send_to(mocap::encode_frame(f, kNatNet), *to)) ++stats_.frames_sent;
    return;
  }
  if (port_ == 0) return;
  auto bytes = mocap::encode_plain(frame);
  if (!bytes) {
    ++stats_.send_errors;
    return;
  }
  sockaddr_in to{};
  to.sin_family = AF_INET;
  to.sin_port = htons(port_);
  to.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (send_to(*bytes, to)) ++stats_.frames_sent;
}

}  // namespace flockd::sim
