#pragma once
// The station: the radios and links of a config, the mission, and the tick that joins them.
//
// One tick (at its absolute deadline, from the event loop or the simulated-time driver):
//   link and dongle events -> mission (LOST -> detach -> reshape), telemetry -> positions,
//   the mission's outputs -> setpoint codec -> each drone's mailbox (never blocks),
//   metrics, recording, events to subscribers.
// Commands from the control socket or the mission script go through command(), between
// ticks, on the same thread.
//
// Radios whose driver is `mock` are simulated in-process: a mock Crazyradio 2.0 speaking
// the real USB protocol, and a simulated Crazyflie for every drone on it, so the daemon's
// whole radio stack runs as it would on hardware.

#include <nlohmann/json.hpp>

#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "base/clock.hpp"
#include "base/result.hpp"
#include "config/flight_config.hpp"
#include "crtp/capture.hpp"
#include "crtp/link.hpp"
#include "crtp/radio_scheduler.hpp"
#include "crtp/udp_radio.hpp"
#include "daemon/air_budget.hpp"
#include "daemon/battery_monitor.hpp"
#include "daemon/channel_scan.hpp"
#include "daemon/marker_tracker.hpp"
#include "daemon/mission.hpp"
#include "daemon/onboard_flight.hpp"
#include "daemon/pose_forwarder.hpp"
#include "daemon/preflight.hpp"
#include "daemon/recorder.hpp"
#include "daemon/reshape_planner.hpp"
#include "daemon/settle_tracker.hpp"
#include "daemon/tick_stats.hpp"
#include "formation/reynolds_metrics.hpp"
#include "mocap/pose_source.hpp"
#include "sim/mock_mocap.hpp"  // MockMocapWire

namespace flockd::crtp {
class UsbBackend;
class TocCache;
class TelemetrySession;
class ParamSession;
}  // namespace flockd::crtp

namespace flockd::daemon {

class SimulatedSwarm;  // daemon/simulated_swarm.hpp

// Link health as the control protocol and the recording spell it ("ok", "degraded", "lost");
// logs keep crtp's upper case.
const char* link_health_name(crtp::LinkHealth h);

struct StationOptions {
  // true: a SimulatedClock the caller moves with advance_to(); false: the steady clock and
  // one worker thread per dongle.
  bool simulated_clock = false;
  std::string capture_path;    // every radio exchange, JSON lines (docs/capture.md)
  std::string recording_path;  // overrides recording.path
};

// Who asked (the control socket's peer), for the log of commands that move drones.
struct CommandOrigin {
  std::string who = "script";  // "uid 1000 pid 4242", "script", "signal"
};

// What every way out put on the air before the radios stopped: the stop setpoint, or after
// an emergency stop the e-stop broadcasts and unicasts, to every drone that had answered.
struct FinalStop {
  std::string kind;                    // "stop" or "estop"
  std::vector<std::string> acked;      // the drones whose radio acked it
  std::vector<std::string> not_acked;  // no ack within the bound (logged by name)
  double waited_s = 0.0;               // how long the radios ran for it
};

// How a reshape's members reached their new slots, measured on positions.
struct ReshapeSettle {
  static constexpr double kLoose_m = 0.10, kTight_m = 0.05;
  bool tracking = false;  // its reshape began: the members head for their new slots
  SettleTracker loose{kLoose_m}, tight{kTight_m};
  // reshape_settled was sent for the current run within (again after a member left).
  bool announced_loose = false, announced_tight = false;
  std::string farthest_drone;  // the latest sample's farthest member
  std::string closed_by;       // what ended the window: "landing began", "cf3 lost", ...
};

struct ReshapeRecord {
  double fault_t = -1.0;      // when the fault was injected (simulation), else -1
  double detected_t = 0.0;    // link LOST
  double completed_t = -1.0;  // reshape complete (-1: not yet, or none planned)
  std::string drone;
  double planned_s = 0.0;
  ReshapeSettle settle;
  // The time settle times count from: the fault, else the detection.
  double origin_t() const { return fault_t >= 0.0 ? fault_t : detected_t; }
};

class Station {
 public:
  static Result<std::unique_ptr<Station>> create(const config::FlightConfig& config,
                                                 StationOptions options);
  ~Station();
  Station(const Station&) = delete;
  Station& operator=(const Station&) = delete;

  Clock& clock();
  Mission& mission() { return mission_; }
  const Mission& mission() const { return mission_; }
  const config::FlightConfig& config() const { return config_; }
  double period_s() const { return 1.0 / config_.stream.rate_hz; }
  // Mission time (s) of a clock time.
  double mission_time(Nanos t) const { return to_seconds(t - epoch_); }
  Nanos epoch() const { return epoch_; }

  // Opens the dongles (workers start in real time) and begins the connect phase.
  void start();
  // Simulated clock only: runs the radios until t, and the mock mocap.
  void advance_to(Nanos t);
  // Simulated clock: the next moment before a tick that something outside the radios
  // happens (the mock mocap exposes or sends a frame): the loop advances to it and polls
  // its sockets, so a pose is received when it is sent, not at the next tick.
  std::optional<Nanos> next_sim_event() const;

  // A frame from the pose source (positioning.source: external), as it arrives.
  void on_pose_frame(const mocap::PoseFrame& frame, Nanos received);
  // Simulation: where the mock mocap sends its frames (the pose source's bound port).
  void set_mock_mocap_target(std::uint16_t port);
  // In simulation with protocol natnet or qualisys: the port the mock mocap serves that
  // protocol on (nullopt when there is no simulation or no mock).
  std::optional<std::uint16_t> start_mock_server(sim::MockMocapWire wire);
  // The pose source, for status and the report (what it received and dropped); it must
  // outlive the station's use of it, or be set back to null.
  void set_pose_source(const mocap::PoseSource* source) { pose_source_ = source; }
  const PoseForwarder* poses() const { return poses_.get(); }
  // One tick. `deadline` is its absolute time; `now` when it actually runs.
  void tick(Nanos deadline, Nanos now);
  // Every way out ends here: puts the motors-off packets on the air and waits for their
  // acks (at most kFinalStopWait_s), then stops streaming and the radios. Idempotent; the
  // destructor calls it too.
  void shutdown();
  static constexpr double kFinalStopWait_s = 0.3;
  // Set by shutdown(); also in report().
  const std::optional<FinalStop>& final_stop() const { return final_stop_; }

  // A command: {"cmd": ..., fields...}. The result object, or an error with a protocol
  // code (bad_request, unknown_command, invalid_state, not_found, infeasible).
  Result<nlohmann::json, CommandError> command(const std::string& cmd, const nlohmann::json& body,
                                               const CommandOrigin& origin);

  // The formation command with a shape already validated (the mission script's).
  Result<nlohmann::json, CommandError> change_formation_to(const formation::ShapeSpec& shape,
                                                           const CommandOrigin& origin);

  nlohmann::json status() const;
  nlohmann::json stream_json() const;
  nlohmann::json metrics() const;
  nlohmann::json report() const;
  // The closest two drones have been while any flew (null before): distance, when, the
  // pair, and the uncertainty of the positions it was measured on.
  nlohmann::json min_separation_json() const;
  // The live view (docs/live-view.md, daemon/live_view.cpp): its scene, sent once to a
  // browser, and a frame of now; `missed_ticks` from the loop.
  nlohmann::json view_scene() const;
  nlohmann::json view_frame(std::uint64_t missed_ticks) const;
  // Called with every event (state changes, link changes, detach, reshape, faults...).
  void set_event_sink(std::function<void(const nlohmann::json&)> sink) { sink_ = std::move(sink); }

  // flockctl scan (docs/operations.md "Scan"): a scan runs, or the last one's result (null
  // before the first).
  bool scanning() const { return scan_.has_value(); }
  const nlohmann::json& last_scan() const { return last_scan_; }

  bool healthy_tick() const { return healthy_; }
  const LatenessHistogram& lateness() const { return lateness_; }
  std::uint64_t ticks() const { return ticks_; }
  bool simulated() const { return sim_ != nullptr; }  // some radios are mock
  bool simulated_clock() const { return options_.simulated_clock; }
  // The flight ended on the ground by landing, without an emergency stop (a drone lost and
  // reshaped around still counts as completed: that is the design working).
  bool flight_completed() const;
  const std::vector<ReshapeRecord>& reshapes() const { return reshapes_; }
  // An onboard go is compiling and uploading: the VC starts at its start.
  bool onboard_go_pending() const { return pending_go_.has_value(); }
  // Status shows a settle time once every member has stayed within for this long (the
  // report's value is final when the next reshape or the landing begins).
  static constexpr double kSettleConfirm_s = 0.5;
  // What settle times are measured on: "simulated truth" or "estimate".
  const char* position_source() const { return sim_ ? "simulated truth" : "estimate"; }
  // Where the simulator has drone i now (a mock-radio drone only; nullopt otherwise).
  std::optional<formation::Vec3> simulated_position(std::size_t i) const;
  std::optional<double> simulated_yaw(std::size_t i) const;  // rad, from its true attitude
  // A reshape's settle times, reason and position source; `live`: for status (a time shown
  // once confirmed), else for the report (the run's end closes an open window).
  nlohmann::json settle_json(const ReshapeRecord& rs, bool live) const;

 private:
  struct DroneLink {
    std::string name;
    int radio = 0;
    std::shared_ptr<crtp::CrazyflieLink> link;
    bool simulated = false;  // on a mock radio: a drone of sim_
    std::unique_ptr<crtp::TelemetrySession> telemetry;
    // The battery's log block (config battery) and its watch; null when not watched. The
    // block starts once telemetry runs: telemetry's start resets every block.
    std::unique_ptr<crtp::TelemetrySession> power;
    std::optional<BatteryMonitor> battery;
    // The supervisor's state bits (supervisor.info), for preflight; null without telemetry.
    std::unique_ptr<crtp::TelemetrySession> supervisor;
    bool side_blocks_pending = false;  // power and supervisor, to start once telemetry runs
    // Its firmware, as the platform service answers (13:1), asked at start and after a
    // link comes back; for preflight and status.
    crtp::RequestId protocol_request = 0, firmware_request = 0;
    Nanos versions_asked{0};
    std::optional<int> protocol_version;
    std::optional<std::string> firmware_version;
    std::string version_error;
    std::uint64_t power_samples_seen = 0;  // samples the watch has been fed
    std::optional<int> pm_state;           // the firmware's pm.state, as last logged
    // Its firmware_params (effective_firmware_params), written and read back at connect;
    // null when it has none.
    std::vector<config::EffectiveParam> wanted_params;
    std::unique_ptr<crtp::ParamSession> params;
    bool params_settled = false;        // verified or refused, and logged
    std::string refusal;                // why it was refused at connect ("" if it was not)
    std::vector<std::string> warnings;  // found at connect (full state to a PID)
    bool connected = false;             // answered at least once
    bool mailbox_cleared = false;       // nothing to stream, and the mailbox was emptied
    bool estop_sent = false;
  };

  Station(const config::FlightConfig& config, StationOptions options);
  Result<void> build();
  void emit(nlohmann::json event);
  void handle_mission_events();
  // Outcomes from the planner to the mission, and its new job to the planner.
  void exchange_reshape_jobs(double t);
  // Logs the late ticks not logged yet (count and worst), and clears them.
  void report_late_ticks();
  void poll_radios(double t);
  void check_tracking(double t, Nanos now);
  // Drone i's battery sample, if a new one came: events, and a landing when critical.
  void watch_battery(double t, std::size_t i);
  // Asks drone i's firmware for its protocol and firmware versions.
  void ask_versions(DroneLink& dl);
  // A reply (or its failure) to one of them; false if `r` is not one.
  bool on_version_result(DroneLink& dl, const crtp::RequestResult& r);
  // The preflight rows of the drones that could take off (present, on the ground).
  std::vector<DronePreflight> preflight() const;
  nlohmann::json preflight_json(const std::vector<DronePreflight>& rows) const;
  // On takeoff (preflight.on_takeoff): keeps the no-go drones on the ground (detached; what
  // it says of them, for the reply); an error when too few are left to fly.
  Result<std::string, CommandError> gate_takeoff(double t);
  // A member lost (link or tracking) in flight: the record its reshape's settle times go
  // in; the previous reshape's window closes ("cf2" + `why`).
  void open_reshape_record(double t, const std::string& drone, std::string_view why);
  // Logs a drone's parameters once they verified or were refused; the full-state-to-PID
  // warning.
  void settle_params(double t, DroneLink& dl);
  // Ends the connect phase when every drone answered and its parameters settled, or at
  // the connect timeout.
  void finish_connecting(double t);
  nlohmann::json params_json(const DroneLink& dl) const;
  FinalStop put_motors_off();
  void stream(Nanos now);
  void sample_metrics(double t);
  // Every open reshape's members against their new slots (after sample_metrics' positions).
  void track_settles(double t);
  // Ends the settle window of every reshape still open (`all`: also those whose reshape has
  // not begun).
  void close_settles(std::string_view why, bool all);
  Result<nlohmann::json, CommandError> sim_fault(const nlohmann::json& body, double t);
  // The scan command (daemon/station_scan.cpp): on the ground only; the sweeps are planned
  // and queued at a later tick (after the connect phase), so the reply always comes before
  // the `scan` event.
  Result<nlohmann::json, CommandError> start_scan(double t);
  struct ScanRun;
  void plan_scan_sweeps(ScanRun& run);
  // Each tick while a scan runs: its finished sweeps; the report and the `scan` event once
  // the last one is in.
  void poll_scan(double t);
  Result<formation::ShapeSpec, CommandError> parse_shape(const nlohmann::json& shape) const;
  Result<formation::VcTrajectory, CommandError> parse_trajectory(const nlohmann::json& traj,
                                                                 double t) const;
  std::optional<formation::Vec3> known_position(std::size_t i) const;
  // How far drone i may be from known_position(i) at t (m): 0 in simulation (the truth) and
  // while its link is up; for a lost drone, the time since it was last heard times the speed
  // it was last seen at.
  double position_uncertainty(std::size_t i, double t) const;

  const config::FlightConfig config_;
  const StationOptions options_;
  std::unique_ptr<Clock> clock_;
  // Simulated runs: each mock dongle's own time on clock_ (declared before what uses them).
  std::vector<std::unique_ptr<LaneClock>> lanes_;
  Nanos epoch_{0};
  std::unique_ptr<crtp::CaptureWriter> capture_;
  std::unique_ptr<SimulatedSwarm> sim_;         // the radios with driver: mock, and their drones
  std::unique_ptr<crtp::UsbBackend> usb_;       // libusb, when a radio is real
  std::unique_ptr<crtp::UdpRadioBackend> udp_;  // udp:// links, when a radio is driver: udp
  std::map<int, std::unique_ptr<crtp::RadioScheduler>> radios_;
  std::vector<crtp::RadioScheduler*> radio_list_;
  // The air each radio is asked for (air_budget.hpp) and what it spends: its busy time
  // over the last second, sampled once a second.
  struct RadioAir {
    AirDemand demand;
    double sampled_t = -1.0;
    Nanos sampled_busy{0};
    std::optional<double> used;  // share of the last second
    bool warned = false;         // the opened dongle's kind is short of air: said once
  };
  std::map<int, RadioAir> air_;
  std::unique_ptr<crtp::TocCache> toc_cache_;        // log TOCs
  std::unique_ptr<crtp::TocCache> param_toc_cache_;  // param TOCs
  std::vector<DroneLink> links_;
  Mission mission_;
  // Real time: reshapes are planned on this thread, never in a tick. Simulated clock: the
  // mission plans them inline, so batch runs stay deterministic.
  std::unique_ptr<ReshapeWorker> planner_;
  std::unique_ptr<Recorder> recorder_;
  std::function<void(const nlohmann::json&)> sink_;

  bool started_ = false;
  double connect_deadline_ = 0.0;
  std::vector<DroneOutput> outputs_;
  std::vector<formation::DroneSample> samples_;
  std::vector<formation::DroneSample> airborne_samples_;
  formation::ReynoldsMetrics steady_;  // the flight phase, after it settled
  // Every tick with a drone in the air: the minimum separation over every drone whose
  // position is known, airborne, landed or lost.
  formation::ReynoldsMetrics airborne_;
  double min_separation_uncertainty_ = 0.0;  // of the pair at the minimum (m)
  double flying_since_ = -1.0;
  double steady_from_ = -1.0, steady_to_ = -1.0;
  double max_reference_error_ = 0.0;
  LatenessHistogram lateness_;
  LatenessHistogram tick_cost_;  // wall time a tick takes (steady clock, also when simulated)
  std::uint64_t ticks_ = 0, late_ticks_ = 0;
  std::uint64_t late_unreported_ = 0;  // late ticks not yet in the log
  Nanos worst_unreported_{0};
  double last_late_report_ = -1.0;
  bool healthy_ = true;
  std::vector<nlohmann::json> events_;  // every event, for the report (bounded)
  std::uint64_t events_dropped_ = 0;
  std::vector<ReshapeRecord> reshapes_;
  std::map<std::string, double> fault_t_;  // drone -> injected fault time
  bool emergency_seen_ = false;
  bool lost_seen_ = false;
  double next_estop_watchdog_ = 0.0;
  std::optional<FinalStop> final_stop_;
  std::unique_ptr<PoseForwarder> poses_;        // positioning.source: external
  std::unique_ptr<MarkerTracker> tracker_;      // with tracking: single_marker
  mocap::PoseFrame named_;                      // the tracker's frame, kept across frames
  std::vector<mocap::TrackingState> tracking_;  // per drone, as last seen by check_tracking
  std::map<int, crtp::RadioScheduler*> radio_by_id_;
  struct ScanRun {
    std::uint64_t number = 0;
    double started_t = 0.0;
    std::vector<ScanDrone> drones;
    std::vector<ScanDongle> dongles;
    ScanPlan plan;
    bool planned = false;
    double planned_t = 0.0;
    std::map<std::pair<int, std::uint64_t>, std::size_t> pending;  // (radio, id) -> sweep
    std::vector<ScanSweepOutcome> outcomes;
  };
  std::optional<ScanRun> scan_;
  std::uint64_t scans_started_ = 0;
  nlohmann::json last_scan_;
  const mocap::PoseSource* pose_source_ = nullptr;
  // stream.mode onboard (or auto, resolved at build): the flight phase compiled and
  // uploaded; a go waits for its start (daemon/onboard_flight.hpp).
  bool onboard_mode_ = false;
  std::unique_ptr<OnboardFlight> onboard_;
  struct PendingGo {
    double t0 = 0.0;
    std::optional<formation::VcTrajectory> trajectory;
  };
  std::optional<PendingGo> pending_go_;
  // Onboard mode in flight: the rest of the flight prepared after a reshape; its start, and
  // the members it was compiled for.
  struct PendingReentry {
    double t0 = 0.0;
    std::vector<std::size_t> members;
  };
  std::optional<PendingReentry> pending_reentry_;
  bool reentry_wanted_ = false;  // a reshape in flight ended while onboard mode flies
  void reenter_onboard(double t);
  // The members (in the mission's order) as the onboard flight is told of them.
  std::vector<OnboardMember> onboard_members(const std::vector<std::size_t>& members) const;
  // go in onboard mode: the members compiled and uploaded, the VC started at the start.
  Result<nlohmann::json, CommandError> onboard_go(double t,
                                                  std::optional<formation::VcTrajectory> traj,
                                                  const CommandOrigin& origin);
  // Each tick: the onboard flight's steps, its start when due, its events.
  void tick_onboard(double t, Nanos now);
  static constexpr double kMalformedReport_s = 5.0;
  std::uint64_t malformed_reported_ = 0;
  double malformed_reported_t_ = 0.0;
  nlohmann::json mocap_json() const;
};

}  // namespace flockd::daemon
