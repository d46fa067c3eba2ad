#pragma once
// A simulated Crazyflie, as far as a ground station can tell it from a real one through the
// radio (docs/mock-radio.md). The composition of the firmware's modules, each in its own
// file with the firmware sources it models:
//   - radio_chip: the nRF51 (safelink, ESB retransmission filter, ack payload queue,
//     empty acks);
//   - transmit_queue: the STM32's CRTP transmit queue, one packet released per unicast
//     packet received;
//   - crtp_services: param and log TOC (v2), log blocks, platform version, link echo and
//     source;
//   - commander: generic setpoints, priorities, notify-setpoints-stop, the level-out
//     setpoint;
//   - high_level_commander: takeoff, land, go_to, stop, the planner's states;
//   - supervisor: the firmware's state machine (arming, the 0.5 s level-out / 2 s lock
//     watchdog, is-flying, tumble and crash, timeouts, emergency stop);
//   - estimator: the state estimate of the Kalman filter (sim/kalman_core.hpp) and the
//     external positions it fuses;
//   - power: the battery;
//   - dynamics: the flight and its controller, stepped on the simulated time passed in
//     advance_to().
// Here: the firmware tick that runs them in order, the packet routing by port, and the
// faults: dead (no radio at all), packet loss per direction, extra latency, reboot, battery
// sag, knocked over, now or at given times.
//
// Thread-safe: every public member locks the Crazyflie's own mutex. Time only moves when
// advance_to() (or a reception, which advances first) is called with a later time.

#include <Eigen/Core>
#include <chrono>
#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

#include "base/clock.hpp"
#include "crtp/packet.hpp"
#include "crtp/uri.hpp"
#include "sim/commander.hpp"
#include "sim/dynamics.hpp"
#include "sim/high_level_commander.hpp"
#include "sim/radio_chip.hpp"
#include "sim/sitl_firmware.hpp"
#include "sim/supervisor.hpp"
#include "sim/transmit_queue.hpp"

namespace flockd::sim {

// ---- Faults ----

struct CrazyflieDead {
  bool dead = true;  // no reception at all (no acks, no broadcasts); the firmware runs on
};
struct CrazyfliePacketLoss {
  double uplink = 0.0;    // probability that a packet from the station is not heard
  double downlink = 0.0;  // probability that the ack is lost
};
struct CrazyflieExtraLatency {
  Nanos latency{0};  // added to the air time of every exchange addressed to this Crazyflie
};
struct CrazyflieReboot {};  // motors off, silent for reboot_duration, then a fresh boot
// The signal between it and the dongle weakens (or recovers) to `dbm`, both ways: what the
// dongle measures on its acks (Crazyradio 2.0 inline mode 2, the power-detector bit), what
// the nRF51 measures (radio.rssi, the empty ack's RSSI). Loss is separate (the packet loss
// fault): the simulator does not lose packets for a weak signal (docs/mock-radio.md).
struct CrazyflieSignal {
  int dbm = -40;
};
struct CrazyflieBatterySag {
  double volts = 0.0;  // subtracted from pm.vbat
};
// A collision: the drone lies on the floor rolled by `roll` rad (pi/2 on its side, pi upside
// down) until another knock-over with roll 0 sets it upright; the motors run on until the
// supervisor's tumble check stops them.
struct CrazyflieKnockedOver {
  double roll = 1.5707963267948966;
};
using CrazyflieFault =
    std::variant<CrazyflieDead, CrazyfliePacketLoss, CrazyflieExtraLatency, CrazyflieReboot,
                 CrazyflieBatterySag, CrazyflieKnockedOver, CrazyflieSignal>;

struct ScheduledCrazyflieFault {
  Nanos at{0};  // simulated time
  CrazyflieFault fault;
};

struct SimulatedCrazyflieConfig {
  std::string name = "cf";
  std::uint64_t address = crtp::kDefaultAddress;  // 40 bits
  int channel = crtp::kDefaultChannel;
  crtp::DataRate rate = crtp::DataRate::rate_2m;
  std::uint64_t broadcast_address = crtp::kBroadcastAddress;  // nRF logical address 1

  Eigen::Vector3d initial_position = Eigen::Vector3d::Zero();  // m, on the floor
  double initial_yaw = 0.0;                                    // rad
  SimDynamicsParams dynamics{};
  std::uint64_t seed = 1;  // dynamics noise and packet loss

  int protocol_version = 12;  // 13:1 [0x00]
  // 13:1 [0x01], at most 29 characters. The build's behaviour follows it where releases
  // differ: the compressed format's stored yaw scale (sim/onboard_trajectory.hpp).
  std::string firmware_version = "2026.08";
  std::string device_type = "CF21";  // 13:1 [0x02]
  bool requires_arming = false;      // brushless builds; brushed ones auto-arm

  Nanos firmware_tick = std::chrono::milliseconds(2);       // commander/supervisor/log rate
  Nanos reboot_duration = std::chrono::milliseconds(1500);  // silent time of a reboot
  // nRF51 downlink (ack payload) queue: esb.c's TXQ_LEN 8 ring, one slot always free.
  std::size_t radio_queue_depth = 7;
  // STM32 CRTP transmit queue (crtp.c CRTP_TX_QUEUE_SIZE); full: log data and supervisor
  // replies dropped, other replies wait (sim/transmit_queue.hpp).
  std::size_t firmware_queue_depth = kCrtpTxQueueSize;
  int rssi_dbm = -40;              // signal the dongle measures on the acks
  bool rssi_in_empty_ack = false;  // nRF51 build option RSSI_ACK_PACKET

  double uplink_loss = 0.0;
  double downlink_loss = 0.0;
  Nanos extra_latency{0};

  // Battery (pm.vbat): full at rest, minus a sag while the motors run, minus a drain per
  // second of motor time, minus an injected sag. pm.state says low power below low_voltage.
  double vbat_full = 4.15;
  double vbat_load_sag = 0.25;
  double vbat_drain_per_s = 0.002;
  double low_voltage = 3.2;

  std::vector<ScheduledCrazyflieFault> faults;

  // The firmware behind the radio chip: nullopt, the modelled modules above; set, the real
  // firmware in a cf2 process (sim/sitl_firmware.hpp), flown on `dynamics`' airframe in
  // real time (advance_to only applies the scheduled faults then). With it, the battery sag
  // has no effect and the snapshot knows only the vehicle, the radio chip and the process.
  std::optional<SitlFirmwareConfig> sitl;
};

struct SimCrazyflieCounters {
  std::uint64_t unicast_heard = 0;           // attempts heard on the own address
  std::uint64_t esb_retransmissions = 0;     // retries of a packet already heard (processed)
  std::uint64_t duplicates_dropped = 0;      // safelink: uplink bit unchanged, acked, not forwarded
  std::uint64_t downlink_retransmitted = 0;  // safelink: host's down bit unchanged
  std::uint64_t forwarded = 0;               // unicast packets handed to the firmware (incl. null)
  std::uint64_t broadcasts_heard = 0;        // radio.numRxBc
  std::uint64_t uplink_lost = 0;             // injected loss
  std::uint64_t downlink_lost = 0;
  std::uint64_t downlink_dropped = 0;     // firmware queue full (log data, supervisor replies)
  std::uint64_t radio_queue_dropped = 0;  // handed to a full nRF51 queue (main.c drops it)
  std::uint64_t setpoints = 0;
  std::uint64_t log_packets = 0;
  std::uint64_t unsupported = 0;        // packets the simulation does not model (ignored)
  std::uint64_t firmware_resets = 0;    // failed ASSERTs and hard faults (the MCU reset)
  std::uint64_t trajectory_writes = 0;  // memory writes into the trajectory memory
  std::uint64_t trajectory_reads = 0;
  bool operator==(const SimCrazyflieCounters&) const = default;
};

struct SimCrazyflieSnapshot {
  Nanos time{0};    // simulated time reached
  Nanos uptime{0};  // since the last boot
  std::uint32_t boots = 1;
  SimVehicleState vehicle;
  Eigen::Vector3d estimate = Eigen::Vector3d::Zero();           // stateEstimate.x/y/z
  Eigen::Vector3d estimate_velocity = Eigen::Vector3d::Zero();  // stateEstimate.vx/vy/vz
  std::uint32_t estimator_resets = 0;  // the filter left kalman.maxPos/maxVel and restarted
  // How far the filter's attitude is turned from the truth (rad, the rotation vector of
  // truth^-1 * estimate, body axes): a tilt it has learnt, a yaw it has drifted by.
  Eigen::Vector3d attitude_error = Eigen::Vector3d::Zero();
  SimSetpoint setpoint;                             // what the controller flies now
  ControllerType controller = ControllerType::pid;  // stabilizer.controller in use
  SupervisorState supervisor_state = SupervisorState::not_initialized;
  CommanderPriority priority = CommanderPriority::disable;
  HighLevelState high_level = HighLevelState::stopped;
  PlanType high_level_plan = PlanType::move;  // what the planner follows
  Nanos setpoint_age{0};
  bool armed = false;
  bool crashed = false;  // supervisor.info isCrashed: a crash recovery request is needed
  bool tumbled = false;  // the supervisor's tumble check, at its last update
  bool emergency_stopped = false;
  bool emergency_watchdog_running = false;
  bool halted = false;  // the STM32 resets (a failed ASSERT, a hard fault); the nRF51 acks
  bool rebooting = false;
  bool dead = false;
  bool safelink = false;
  double vbat = 0.0;
  std::optional<Eigen::Vector3d> external_position;  // last mocap position for this drone
  std::size_t radio_queue = 0;
  std::size_t firmware_queue = 0;
  std::size_t log_blocks_running = 0;
  SimCrazyflieCounters counters;
  std::optional<SitlStatus> sitl;  // the firmware process, when it is the real firmware
};

// A packet the firmware was handed (after the radio chip's filters), null packets excluded.
struct SimReceivedPacket {
  Nanos t{0};
  bool broadcast = false;
  RadioBytes bytes;  // CRTP header (with its link bits) first
};

// What one radio attempt on the Crazyflie's own address produced.
struct UnicastReception {
  bool heard = false;             // reached the radio chip
  std::optional<RadioBytes> ack;  // the ack payload, or nullopt when no ack came back
};

class SimulatedCrazyflie {
 public:
  static constexpr std::size_t kReceivedLogSize = 1024;

  // Boots at `now`. Throws std::invalid_argument on a bad config (start-up error).
  explicit SimulatedCrazyflie(SimulatedCrazyflieConfig config, Nanos now = Nanos(0));
  ~SimulatedCrazyflie();
  SimulatedCrazyflie(const SimulatedCrazyflie&) = delete;
  SimulatedCrazyflie& operator=(const SimulatedCrazyflie&) = delete;

  // Fixed at construction.
  const SimulatedCrazyflieConfig& config() const;
  bool listens(int channel, crtp::DataRate rate) const;

  // Runs firmware ticks and physics up to t (never backwards).
  void advance_to(Nanos t);

  // ---- The air (RadioMedium) ----
  // One attempt of a packet on the own address. exchange_id identifies the dongle's packet;
  // a second attempt with the same id (an ESB retransmission) is counted, and otherwise
  // handled as a new packet, as the nRF51 does (only safelink filters repeats).
  UnicastReception receive_unicast(std::uint64_t exchange_id, std::span<const std::uint8_t> packet,
                                   Nanos t);
  // A packet on the broadcast address: never acked, never releases downlink data. False if
  // not heard.
  bool receive_broadcast(std::span<const std::uint8_t> packet, Nanos t);
  Nanos extra_latency() const;
  int rssi_dbm() const;

  // ---- Faults, now ----
  void apply_fault(const CrazyflieFault& fault);
  void set_dead(bool dead) { apply_fault(CrazyflieDead{dead}); }
  void set_packet_loss(double uplink, double downlink) {
    apply_fault(CrazyfliePacketLoss{uplink, downlink});
  }
  void set_extra_latency(Nanos latency) { apply_fault(CrazyflieExtraLatency{latency}); }
  void reboot() { apply_fault(CrazyflieReboot{}); }
  void set_battery_sag(double volts) { apply_fault(CrazyflieBatterySag{volts}); }
  void set_signal(int dbm) { apply_fault(CrazyflieSignal{dbm}); }
  void knock_over(double roll) { apply_fault(CrazyflieKnockedOver{roll}); }
  // ... or when simulated time reaches `at`.
  void schedule_fault(Nanos at, CrazyflieFault fault);

  // ---- Parameters ----
  // A parameter write by "group.name" without the radio, standing in for a ground
  // station's write at connect (the dry-run flight has no param session); false if the
  // TOC has no such writable parameter.
  bool write_param(std::string_view full_name, double value);

  // ---- Observation ----
  SimCrazyflieSnapshot snapshot() const;
  std::vector<SimReceivedPacket> received() const;  // oldest first, at most kReceivedLogSize
  void clear_received();
  // A copy of the high-level commander's trajectory memory (what an upload wrote).
  TrajectoryMemory trajectory_memory() const;
  // The high-level setpoint the planner would hand out at `t` (its plan, evaluated).
  HighLevelEval high_level_eval(Nanos t) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace flockd::sim
