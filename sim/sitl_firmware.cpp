#include "sim/sitl_firmware.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <sys/socket.h>

#include <cerrno>
#include <cstring>
#include <stdexcept>
#include <utility>

#include "crtp/localization_codec.hpp"
#include "sim/seeded_normal.hpp"
#include "sim/sitl_codec.hpp"

namespace flockd::sim {

namespace {

using SteadyTime = std::chrono::steady_clock::time_point;
constexpr auto kStep = std::chrono::milliseconds(1);
constexpr int kBarometerEvery = 20;  // ms: CrazySim's 50 Hz
constexpr Nanos kHandshakeGrace = std::chrono::seconds(2);
constexpr double kRadToDeg = 180.0 / 3.14159265358979323846;

SimDynamicsParams in_the_loop(SimDynamicsParams p) {
  p.firmware = SimDynamicsParams::Firmware::in_the_loop;
  return p;
}

}  // namespace

std::string_view to_string(SitlState s) {
  switch (s) {
    case SitlState::starting:
      return "starting";
    case SitlState::calibrating:
      return "calibrating";
    case SitlState::running:
      return "running";
    case SitlState::failed:
      return "failed";
  }
  return "?";
}

SitlFirmware::SitlFirmware(SitlFirmwareConfig config, SimDynamicsParams airframe,
                           const Eigen::Vector3d& position, double yaw)
    : config_(std::move(config)),
      body_(in_the_loop(std::move(airframe)), config_.seed),
      rng_(config_.seed ^ 0x51715171ull) {
  socket_ = UniqueFd(::socket(AF_INET, SOCK_DGRAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0));
  if (!socket_.valid()) {
    throw std::runtime_error(std::string("sitl socket: ") + std::strerror(errno));
  }
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  addr.sin_port = 0;  // ephemeral: parallel runs never share a port
  if (::bind(socket_.get(), reinterpret_cast<const sockaddr*>(&addr), sizeof addr) != 0) {
    throw std::runtime_error(std::string("sitl socket bind: ") + std::strerror(errno));
  }
  socklen_t len = sizeof addr;
  ::getsockname(socket_.get(), reinterpret_cast<sockaddr*>(&addr), &len);
  port_ = ntohs(addr.sin_port);
  if (config_.ground_station_port != 0) {
    station_socket_ = UniqueFd(::socket(AF_INET, SOCK_DGRAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0));
    sockaddr_in gs{};
    gs.sin_family = AF_INET;
    gs.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    gs.sin_port = htons(config_.ground_station_port);
    if (!station_socket_.valid() ||
        ::bind(station_socket_.get(), reinterpret_cast<const sockaddr*>(&gs), sizeof gs) != 0) {
      throw std::runtime_error("sitl ground-station port " +
                               std::to_string(config_.ground_station_port) + ": " +
                               std::strerror(errno));
    }
  }
  body_.reset(position, yaw);
  {
    std::lock_guard lock(mutex_);
    start_process();
  }
  thread_ = std::thread([this] { run(); });
}

SitlFirmware::~SitlFirmware() {
  stop_.store(true);
  if (thread_.joinable()) thread_.join();
  std::lock_guard lock(mutex_);
  process_.reset();
}

void SitlFirmware::start_process() {
  process_.reset();
  peer_.reset();
  uplink_.clear();
  downlink_.clear();
  ++counters_.starts;
  started_ = std::chrono::steady_clock::now();
  auto p = SitlProcess::start(config_.binary, port_, config_.log_path);
  if (!p) {
    state_ = SitlState::failed;
    error_ = p.error();
    return;
  }
  process_.emplace(std::move(p).value());
  state_ = SitlState::starting;
}

void SitlFirmware::restart_or_fail(const std::string& why) {
  if (static_cast<int>(counters_.starts) >= config_.max_starts) {
    process_.reset();
    state_ = SitlState::failed;
    error_ = why + " (" + std::to_string(counters_.starts) + " starts)";
    return;
  }
  start_process();
}

void SitlFirmware::run() {
  SteadyTime next = std::chrono::steady_clock::now();
  while (!stop_.load()) {
    next += kStep;
    const SteadyTime now = std::chrono::steady_clock::now();
    if (now > next + std::chrono::milliseconds(20)) {
      // Starved of CPU: the firmware's wall clock went on without us; do not replay the
      // backlog as a burst of sensor packets its 5-deep queue would drop.
      std::lock_guard lock(mutex_);
      ++counters_.late_steps;
      next = now;
    }
    step_once(now);
    std::this_thread::sleep_until(next);
  }
}

void SitlFirmware::send_to(const UniqueFd& socket, const std::optional<UdpPeer>& peer,
                           std::span<const std::uint8_t> d) {
  if (!peer) return;
  sockaddr_in to{};
  to.sin_family = AF_INET;
  to.sin_addr.s_addr = peer->address;
  to.sin_port = peer->port;
  (void)::sendto(socket.get(), d.data(), d.size(), 0, reinterpret_cast<const sockaddr*>(&to),
                 sizeof to);
}

void SitlFirmware::send_datagram(std::span<const std::uint8_t> d) {
  send_to(socket_, peer_, d);
}

void SitlFirmware::receive_datagrams() {
  std::array<std::uint8_t, 64> buf{};
  for (;;) {
    sockaddr_in from{};
    socklen_t len = sizeof from;
    const ssize_t n = ::recvfrom(socket_.get(), buf.data(), buf.size(), 0,
                                 reinterpret_cast<sockaddr*>(&from), &len);
    if (n < 0) return;  // EAGAIN: nothing more
    const std::span<const std::uint8_t> d(buf.data(), static_cast<std::size_t>(n));
    const UdpPeer sender{from.sin_addr.s_addr, from.sin_port};
    const bool from_peer = peer_ == sender;
    if (!peer_ && state_ == SitlState::starting && n == 1 && buf[0] == sitl::kHandshake) {
      // The instance we started is the only one that knows this ephemeral port.
      peer_ = sender;
      state_ = SitlState::calibrating;
      started_ = std::chrono::steady_clock::now();
      const std::uint8_t hs = sitl::kHandshake;
      send_datagram(std::span<const std::uint8_t>(&hs, 1));
      continue;
    }
    if (!from_peer) {
      ++counters_.foreign_datagrams;
      continue;
    }
    const auto f = sitl::classify_firmware_datagram(d);
    using K = sitl::FirmwareDatagram::Kind;
    switch (f.kind) {
      case K::motors:
        ++counters_.motor_packets;
        body_.set_motor_pwm(f.pwm);
        break;
      case K::bias_found:
        if (state_ == SitlState::calibrating) state_ = SitlState::running;
        break;
      case K::station: {
        ++counters_.downlink_received;
        if (station_socket_.valid()) {
          to_station(d);
          break;
        }
        if (downlink_.size() >= config_.downlink_queue_depth) {
          ++counters_.downlink_dropped;
          break;
        }
        if (auto b = RadioBytes::from(d)) downlink_.push_back(*b);
        break;
      }
      case K::sim_other:
      case K::invalid:
        break;
    }
  }
}

void SitlFirmware::to_station(std::span<const std::uint8_t> d) {
  send_to(station_socket_, station_, d);
}

void SitlFirmware::receive_station() {
  std::array<std::uint8_t, 64> buf{};
  for (;;) {
    sockaddr_in from{};
    socklen_t len = sizeof from;
    const ssize_t n = ::recvfrom(station_socket_.get(), buf.data(), buf.size(), 0,
                                 reinterpret_cast<sockaddr*>(&from), &len);
    if (n <= 0) return;
    if (n == 1 && buf[0] == sitl::kHandshake) {
      station_ = UdpPeer{from.sin_addr.s_addr, from.sin_port};
      ++counters_.station_connects;
      continue;
    }
    if (n == 1 && buf[0] == sitl::kDisconnect) {
      station_.reset();
      continue;
    }
    if (station_ != UdpPeer{from.sin_addr.s_addr, from.sin_port}) {
      ++counters_.foreign_datagrams;
      continue;
    }
    if (uplink_.size() >= config_.uplink_queue_depth) {
      ++counters_.uplink_dropped;
      continue;
    }
    if (auto b = RadioBytes::from(
            std::span<const std::uint8_t>(buf.data(), static_cast<std::size_t>(n)))) {
      uplink_.push_back(*b);
    }
  }
}

void SitlFirmware::step_once(SteadyTime now) {
  std::lock_guard lock(mutex_);
  if (state_ == SitlState::failed) {
    body_.step(1e-3);
    return;
  }
  if (process_ && !process_->running()) {
    restart_or_fail("the firmware exited");
    return;
  }
  receive_datagrams();
  if (station_socket_.valid()) receive_station();
  if (state_ != SitlState::running) {
    // An instance that hangs before its handshake gets the process's start-up time more.
    const auto limit = config_.calibration_timeout + (peer_ ? Nanos(0) : kHandshakeGrace);
    if (now - started_ > limit) {
      const auto ms = std::chrono::duration_cast<std::chrono::milliseconds>(limit).count();
      restart_or_fail((peer_ ? "no gyro bias within " : "no handshake within ") +
                      std::to_string(ms) + " ms");
      return;
    }
  }
  body_.step(1e-3);
  ++steps_;
  if (!peer_) return;

  const auto imu = body_.imu();
  const Eigen::Vector3d acc = imu.acc_g + config_.acc_noise_g * normal3(rng_);
  const Eigen::Vector3d gyro = imu.gyro * kRadToDeg + config_.gyro_noise_deg_s * normal3(rng_);
  send_datagram(sitl::encode_imu(acc, gyro));
  ++counters_.imu_sent;

  const SimVehicleState& s = body_.state();
  bool extra = false;  // a second sensor datagram this ms: the station's waits for the next
  if (steps_ % kBarometerEvery == 5) {  // off the poses' milliseconds
    extra = true;
    sitl::Barometer b;
    b.altitude_m = static_cast<float>(s.position.z());
    b.pressure_mbar = static_cast<float>(sitl::pressure_mbar_at(s.position.z()));
    send_datagram(sitl::encode_barometer(b));
  }
  if (config_.pose_rate_hz > 0.0) {
    const auto every = static_cast<std::uint64_t>(std::max(1.0, 1000.0 / config_.pose_rate_hz));
    if (steps_ % every == 0) {
      extra = true;
      const Eigen::Vector3d p =
          s.position + config_.pose_bias + config_.pose_noise_m * normal3(rng_);
      const crtp::Vec3f position{static_cast<float>(p.x()), static_cast<float>(p.y()),
                                 static_cast<float>(p.z())};
      if (config_.pose_attitude) {
        crtp::ExtPose pose;
        pose.position = position;
        const Eigen::Quaterniond& q = s.attitude;
        pose.attitude = {static_cast<float>(q.x()), static_cast<float>(q.y()),
                         static_cast<float>(q.z()), static_cast<float>(q.w())};
        if (auto pkt = crtp::encode_ext_pose(pose)) send_datagram(pkt->to_wire().span());
      } else if (auto pkt = crtp::encode_ext_position(crtp::ExtPosition{position})) {
        send_datagram(pkt->to_wire().span());
      }
    }
  }
  if (!uplink_.empty() && !extra) {
    send_datagram(uplink_.front().span());
    uplink_.pop_front();
    ++counters_.uplink_sent;
  }
}

void SitlFirmware::send(std::span<const std::uint8_t> packet) {
  std::lock_guard lock(mutex_);
  if (uplink_.size() >= config_.uplink_queue_depth) {
    ++counters_.uplink_dropped;
    return;
  }
  if (auto b = RadioBytes::from(packet)) uplink_.push_back(*b);
}

std::optional<RadioBytes> SitlFirmware::pop_downlink() {
  std::lock_guard lock(mutex_);
  if (downlink_.empty()) return std::nullopt;
  RadioBytes b = downlink_.front();
  downlink_.pop_front();
  return b;
}

std::size_t SitlFirmware::downlink_queued() const {
  std::lock_guard lock(mutex_);
  return downlink_.size();
}

void SitlFirmware::reboot() {
  std::lock_guard lock(mutex_);
  const SimVehicleState s = body_.state();
  body_.reset(s.position, s.yaw);
  counters_.starts = 0;  // a reboot is a fresh set of tries
  start_process();
}

void SitlFirmware::knock_over(double roll) {
  std::lock_guard lock(mutex_);
  body_.knock_over(roll);
}

SimVehicleState SitlFirmware::vehicle() const {
  std::lock_guard lock(mutex_);
  return body_.state();
}

SitlStatus SitlFirmware::status() const {
  std::lock_guard lock(mutex_);
  SitlStatus s;
  s.state = state_;
  s.error = error_;
  s.port = port_;
  s.pid = process_ ? process_->pid() : -1;
  s.counters = counters_;
  return s;
}

bool SitlFirmware::wait_until_running(std::chrono::milliseconds timeout) const {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  for (;;) {
    const SitlState s = status().state;
    if (s == SitlState::running) return true;
    if (s == SitlState::failed || std::chrono::steady_clock::now() >= deadline) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
}

}  // namespace flockd::sim
