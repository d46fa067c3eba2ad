#pragma once
// The mock motion-capture system: every simulated Crazyflie's truth, exposed at the
// configured rate, with white noise on each position, and sent after the configured latency
// to flockd's pose input over the plain protocol (mocap/plain_codec.hpp) on a real UDP
// socket on loopback, so the daemon's pose path is the one a lab's mocap drives. Faults: a
// body occluded for a while (the frame says it is not tracked, as NatNet's tracking-valid
// flag does) and the whole system down (no frames at all).
//
// Stepped by its owner: step(now) exposes every frame due by now (the truth as `truth`
// gives it at that moment) and sends every exposed frame whose latency has passed. Exact
// when the owner steps it at next_event() (the simulated clock); in real time it is stepped
// at the station's tick, so a frame can leave up to a tick late and its exposure is sampled
// at the step (said in docs/mock-radio.md).
//
// With `natnet` it is a NatNet server instead (mocap/natnet_codec.hpp, NatNet 4.1, unicast):
// its socket is bound on loopback (server_port()), it answers a client's connect (server
// info: clock in nanoseconds, unicast) and model request (body k is rigid body k + 1), learns
// where to stream from the client's keep-alive (else its connect), and sends each frame
// there with the exposure and transmit times on its clock; requests are answered at each
// step.
//
// With `qtm` it is a Qualisys Track Manager RT server instead (mocap/qtm_codec.hpp, protocol
// 1.19, little-endian): it listens on loopback (server_port()) for one TCP client at a time,
// welcomes it, answers Version, GetParameters 6D (body k is the k-th 6D body) and
// StreamFrames (6D and/or 3D without labels, with residuals or not, as asked; to the UDP port the
// command names, else on the TCP connection), and refuses any other command with an error packet,
// as QTM refuses what it cannot parse. Frames carry the exposure's time since the mock started in
// microseconds; an occluded body is NaN, as QTM sends it. QTM's RT stream has no latency field, so
// the client sees none (docs/mocap.md).
//
// With single_marker the frame carries unlabelled points instead of bodies: the plain
// input's markers; NatNet's labeled-marker list (model 0, the unlabelled flag) and its
// deprecated other-markers list, both (Motive's streaming settings can fill both, and a
// client must not count a point twice); QTM's 3D without labels, when
// StreamFrames asks for it (its ids numbered in the frame's order, not kept per point).
//
// Not modelled: marker swaps, the camera's own frame jitter, stray reflections.

#include <netinet/in.h>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <deque>
#include <functional>
#include <optional>
#include <random>
#include <string>
#include <vector>

#include "base/clock.hpp"
#include "base/result.hpp"
#include "base/unique_fd.hpp"
#include "mocap/pose_frame.hpp"

namespace flockd::sim {

// What the mock speaks: the plain input's sender, a NatNet server, a QTM RT server.
enum class MockMocapWire { plain, natnet, qtm };
std::string_view to_string(MockMocapWire w);

struct MockMocapConfig {
  double rate_hz = 100.0;
  double noise_m = 0.001;  // white noise per axis
  Nanos latency = std::chrono::milliseconds(5);
  bool attitude = true;  // send the attitude with each position (a rigid body)
  std::uint64_t seed = 1;
  MockMocapWire wire = MockMocapWire::plain;
  // One unlabelled marker a drone instead of named bodies: the tracked
  // bodies' positions, noisy, in a fresh random order each frame (a mocap's point cloud has
  // no order); an occluded body's marker is missing.
  bool single_marker = false;
};

struct MockBodyTruth {
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
  Eigen::Quaterniond attitude = Eigen::Quaterniond::Identity();
};

struct MockMocapStats {
  std::uint64_t frames_exposed = 0;
  std::uint64_t frames_sent = 0;
  std::uint64_t send_errors = 0;
};

class MockMocap {
 public:
  // Opens its sending socket; the first exposure is at `start`.
  static Result<std::unique_ptr<MockMocap>> open(MockMocapConfig config,
                                                 std::vector<std::string> bodies, Nanos start);
  // Where frames go: 127.0.0.1:port (0: nowhere yet; frames due are then dropped).
  void set_target_port(std::uint16_t port) { port_ = port; }
  std::uint16_t target_port() const { return port_; }
  // NatNet, QTM: where it serves (127.0.0.1:server_port(); UDP for NatNet, TCP for QTM).
  std::uint16_t server_port() const;

  // The next exposure or send time.
  Nanos next_event() const;
  void step(Nanos now, const std::function<MockBodyTruth(std::size_t body)>& truth);

  // Faults.
  void set_occluded(std::size_t body, Nanos until);
  void set_down(Nanos until) { down_until_ = until; }

  const MockMocapStats& stats() const { return stats_; }
  const MockMocapConfig& config() const { return config_; }

 private:
  MockMocap(MockMocapConfig config, std::vector<std::string> bodies, Nanos start, UniqueFd fd);
  Nanos exposure_time(std::uint64_t k) const;
  void send(const mocap::PoseFrame& frame, Nanos exposed, Nanos now);
  void serve_natnet();
  void serve_qtm();
  void qtm_write(const std::vector<std::uint8_t>& bytes);
  void qtm_drop_client();
  void send_qtm(const mocap::PoseFrame& frame, Nanos exposed);
  bool send_to(const std::vector<std::uint8_t>& bytes, const sockaddr_in& to);  // false: counted

  MockMocapConfig config_;
  std::vector<std::string> bodies_;
  std::vector<Nanos> occluded_until_;
  Nanos start_;
  Nanos down_until_{0};
  std::uint64_t next_frame_ = 0;  // the next exposure's index
  struct Pending {
    Nanos send_at;
    Nanos exposed;
    mocap::PoseFrame frame;
  };
  // NatNet: the client's command and data addresses, once it has spoken.
  std::optional<sockaddr_in> natnet_client_, natnet_data_;
  // QTM: the listener, its one client, what the client sent and what waits to go to it,
  // and where the stream goes (a UDP port, or the TCP connection).
  UniqueFd qtm_listen_, qtm_client_;
  std::vector<std::uint8_t> qtm_in_, qtm_out_;
  std::optional<sockaddr_in> qtm_udp_;
  bool qtm_tcp_stream_ = false;
  bool qtm_6d_ = true, qtm_markers_ = false;  // the components StreamFrames asked for
  bool qtm_residual_ = true;                  // ... with residuals
  std::deque<Pending> pending_;
  std::mt19937_64 rng_;  // drawn through seeded_normal.hpp: the same on every library
  UniqueFd fd_;
  std::uint16_t port_ = 0;
  MockMocapStats stats_;
};

}  // namespace flockd::sim
