#pragma once
// The real Crazyflie firmware behind a simulated Crazyflie's radio chip (simulation.firmware:
// sitl): a cf2 process (sim/sitl_process.hpp) driven by flockd's physics in real time.
//
// One UDP socket on 127.0.0.1 (an ephemeral port, handed to cf2 on its command line), one
// thread at 1 kHz on the wall clock. Each millisecond: the datagrams the firmware sent (the
// motor PWMs into the body, the gyro-bias reply, everything else queued for the station),
// one physics step of the modelled airframe flown on those PWMs (sim/dynamics.hpp with
// Firmware::in_the_loop: the same rigid body, motors, drag, wind and spread as the modelled
// firmware flies), then the IMU packet (each one drives one step of the firmware's
// stabilizer), the barometer at 50 Hz and the positioning system's pose at its rate (the
// truth with white noise, as an external position), then, in a millisecond with no other
// sensor packet, at most one packet from the station: the firmware's socket receive queue
// holds 5 packets and drops the rest (socketlink.c), the sensor packets share it, and what
// it drops is gone (a command the radio chip has acked).
//
// The firmware sends a packet for the station whenever it has one; the real STM32 hands the
// radio chip one per packet it receives (radiolinkSyslinkDispatch). The packets wait here,
// up to the firmware's CRTP_TX_QUEUE_SIZE, and leave one per unicast received, as they do
// from the modelled firmware's transmit queue.
//
// An instance that has not reported its gyro bias within calibration_timeout of its
// handshake (or made its handshake within that plus 2 s of its start) is restarted (seen once in
// about 35 starts: one that never calibrates; once, on a loaded machine, three starts of one
// instance in a row), up to max_starts times; datagrams from any peer but the one that did
// the handshake are ignored.

#include <Eigen/Core>
#include <array>
#include <atomic>
#include <chrono>
#include <cstdint>
#include <deque>
#include <mutex>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <thread>

#include "base/clock.hpp"
#include "base/unique_fd.hpp"
#include "sim/dynamics.hpp"
#include "sim/radio_chip.hpp"
#include "sim/sitl_process.hpp"
#include "sim/transmit_queue.hpp"

namespace flockd::sim {

struct SitlFirmwareConfig {
  std::string name = "cf";
  std::string binary;    // the cf2 executable (scripts/sitl-firmware builds it)
  std::string log_path;  // its output, appended; empty: discarded
  std::chrono::milliseconds calibration_timeout{3000};
  int max_starts = 5;
  // The positioning system, sent as external poses (locSrv.extPosStdDev fuses them): the
  // truth plus white noise of pose_noise_m, pose_rate_hz times a second; 0: none (the
  // estimate then drifts, as a real drone's without positioning).
  double pose_rate_hz = 100.0;
  double pose_noise_m = 0.002;
  Eigen::Vector3d pose_bias = Eigen::Vector3d::Zero();  // m, this drone's constant offset
  // The attitude too (an ext pose), or the position only (an ext position: what an onboard
  // system's position measurements give the filter). Off by default: this firmware
  // (April 2024) fuses a pose's quaternion with the residual's product in the wrong order
  // (mm_pose.c; crazyflie-firmware issue 1292, fixed by PR 1531 in 2025) and its estimate
  // leaves its bounds once the yaw passes about 120 degrees; the SITL tier found it as a
  // crash of every drone at the demo's third corner.
  bool pose_attitude = false;
  // The IMU's white noise per 1 kHz sample (sim/dynamics.hpp).
  double gyro_noise_deg_s = kBmi088GyroNoiseDegS;
  double acc_noise_g = kBmi088AccNoiseG;
  // 0: the radio chip's firmware (send() and pop_downlink()). Else CrazySim's ground-station
  // side on 127.0.0.1:ground_station_port: a station connects with 0xF3 (and leaves with
  // 0xF4), its datagrams go to the firmware paced as above, the firmware's packets for the
  // station go back to it (dropped while none is connected).
  std::uint16_t ground_station_port = 0;
  std::size_t uplink_queue_depth = 16;
  std::size_t downlink_queue_depth = kCrtpTxQueueSize;
  std::uint64_t seed = 1;
};

enum class SitlState {
  starting,     // the process runs, no handshake yet
  calibrating,  // handshake done, no gyro bias yet
  running,      // calibrated: the firmware flies
  failed,       // could not be started, or never calibrated in max_starts
};
std::string_view to_string(SitlState s);

struct SitlCounters {
  std::uint64_t starts = 0;
  std::uint64_t imu_sent = 0;
  std::uint64_t motor_packets = 0;
  std::uint64_t uplink_sent = 0;
  std::uint64_t uplink_dropped = 0;  // the bounded queue here was full
  std::uint64_t downlink_received = 0;
  std::uint64_t downlink_dropped = 0;   // more than downlink_queue_depth waiting
  std::uint64_t foreign_datagrams = 0;  // from a peer other than the handshake's
  std::uint64_t late_steps = 0;         // the 1 kHz loop fell more than 20 ms behind
  std::uint64_t station_connects = 0;   // ground-station mode: 0xF3 received
};

struct SitlStatus {
  SitlState state = SitlState::starting;
  std::string error;  // why it failed
  std::uint16_t port = 0;
  int pid = -1;
  SitlCounters counters;
};

// A UDP peer, in network order as sockaddr_in holds it.
struct UdpPeer {
  std::uint32_t address = 0;
  std::uint16_t port = 0;
  bool operator==(const UdpPeer&) const = default;
};

class SitlFirmware {
 public:
  // Starts the process and the physics, the airframe at rest at `position`. Throws
  // std::runtime_error when the socket cannot be opened (a start-up error); a binary that
  // cannot be started is the state `failed`.
  SitlFirmware(SitlFirmwareConfig config, SimDynamicsParams airframe,
               const Eigen::Vector3d& position, double yaw);
  ~SitlFirmware();
  SitlFirmware(const SitlFirmware&) = delete;
  SitlFirmware& operator=(const SitlFirmware&) = delete;

  // A packet the radio chip forwarded to the STM32 (header first).
  void send(std::span<const std::uint8_t> packet);
  // The oldest packet the firmware sent for the station.
  std::optional<RadioBytes> pop_downlink();
  std::size_t downlink_queued() const;

  // A reboot: motors off, the process restarted, the airframe where it lies.
  void reboot();
  void knock_over(double roll);

  SimVehicleState vehicle() const;
  SitlStatus status() const;
  // Blocks until running or failed, or `timeout`; true if running.
  bool wait_until_running(std::chrono::milliseconds timeout) const;

 private:
  void run();
  void step_once(std::chrono::steady_clock::time_point now);
  void receive_datagrams();
  void receive_station();
  void to_station(std::span<const std::uint8_t> d);
  // One datagram to a peer, if there is one; a full socket buffer drops it, as the
  // firmware's queue would.
  static void send_to(const UniqueFd& socket, const std::optional<UdpPeer>& peer,
                      std::span<const std::uint8_t> d);
  void send_datagram(std::span<const std::uint8_t> d);
  void start_process();  // with the lock held
  void restart_or_fail(const std::string& why);

  const SitlFirmwareConfig config_;
  UniqueFd socket_;
  std::uint16_t port_ = 0;
  UniqueFd station_socket_;         // ground-station mode
  std::optional<UdpPeer> station_;  // the connected ground station

  mutable std::mutex mutex_;
  SimulatedDynamics body_;
  std::optional<SitlProcess> process_;
  SitlState state_ = SitlState::starting;
  std::string error_;
  std::optional<UdpPeer> peer_;  // the instance, once it made its handshake
  std::chrono::steady_clock::time_point started_{};
  std::deque<RadioBytes> uplink_;
  std::deque<RadioBytes> downlink_;
  SitlCounters counters_;
  std::uint64_t steps_ = 0;
  std::mt19937_64 rng_;

  std::atomic<bool> stop_{false};
  std::thread thread_;
};

}  // namespace flockd::sim
