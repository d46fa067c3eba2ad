#include "sim/mock_mocap.hpp"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>

#include <cerrno>
#include <cmath>
#include <cstring>

#include "mocap/plain_codec.hpp"
#include "sim/seeded_normal.hpp"

namespace flockd::sim {

Result<std::unique_ptr<MockMocap>> MockMocap::open(MockMocapConfig config,
                                                   std::vector<std::string> bodies, Nanos start) {
  if (!(config.rate_hz > 0.0) || !std::isfinite(config.rate_hz) || !(config.noise_m >= 0.0) ||
      config.latency < Nanos{0}) {
    return unexpected(std::string("mock mocap: rate must be > 0, noise and latency >= 0"));
  }
  UniqueFd fd(::socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC | SOCK_NONBLOCK, 0));
  if (fd.get() < 0) return unexpected("mock mocap: socket: " + std::string(std::strerror(errno)));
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

void MockMocap::step(Nanos now, const std::function<MockBodyTruth(std::size_t)>& truth) {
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
    pending_.push_back({at + config_.latency, std::move(f)});
  }
  while (!pending_.empty() && pending_.front().send_at <= now) {
    send(pending_.front().frame);
    pending_.pop_front();
  }
}

void MockMocap::send(const mocap::PoseFrame& frame) {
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
  const ssize_t n = ::sendto(fd_.get(), bytes->data(), bytes->size(), 0,
                             reinterpret_cast<const sockaddr*>(&to), sizeof to);
  if (n != static_cast<ssize_t>(bytes->size())) {
    ++stats_.send_errors;
    return;
  }
  ++stats_.frames_sent;
}

}  // namespace flockd::sim
