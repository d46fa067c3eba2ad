#pragma once
// Onboard flight (stream.mode: onboard, docs/onboard.md): the flight phase compiled into
// trajectories the drones' high-level planners fly, instead of a setpoint per drone per
// tick. Its steps, on the station's thread:
//
//   go at t            the VC is not started yet: the start is t0 = t + onboard_lead_s. A
//                      copy of the mission goes at t0; its VC is sampled every 10 ms over the
//                      flight.
//   compiling          a few members a tick: each member's reference sampled from the copy
//                      (as the mission will compute it), compile_samples (trajectory/), compressed
//                      where the yaw stays zero or the drone's firmware reads a compressed yaw
//                      (2026.08 and later), else poly4d (or as stream.onboard_format says), at
//                      most the trajectory memory; a flight longer than fits is cut, and the rest
//                      is streamed (no rolling upload yet).
//   uploading          TrajectoryUpload into each member's memory at 0, read back.
//   defining           define_trajectory (an id per flight, 1..9 in turn) -> its reply.
//   ready              streamed as before until t0.
//   at t0              the station starts the mission's VC (go at t0); the ready members'
//                      setpoint mailboxes are emptied and start_trajectory is broadcast on
//                      every dongle, two copies back to back. A repeated start restarts a
//                      trajectory (crtp_commander_high_level.c: t_begin = now), so a drone
//                      starts at the last copy it hears: every copy goes within a few ms.
//   confirming         each ready member is asked hl_control_active (supervisor query,
//                      protocol 12): its planner follows a plan if it heard a start. A CRTP
//                      setpoint outranks the planner, so until the answer the drone holds its
//                      last streamed setpoint, at rest (the VC starts from rest).
//   onboard            notify-setpoints-stop hands it to its planner; nothing streamed.
//   A member that did not start, whose upload failed, or that is not eligible (no supervisor
//   query before protocol 12) is streamed for the whole flight, with the reason.
//   Re-entry: once a reshape in flight is over and no member is onboard any more, the
//   station prepares the rest of the flight the same way (the mission as it is, a start
//   onboard_lead_s ahead, the next trajectory id) and starts it without a go: the members
//   go back onboard (Station::tick_onboard).
//   Each tick, an onboard member whose mission plan leaves what its trajectory plays (its
//   reference now, and as the mission predicts it 0.25, 0.5 and 1 s ahead: a reshape, a
//   pause, a formation change, the end of a cut flight show at once) by more than 2 cm or
//   3 degrees goes back to streaming: the next streamed setpoint stops its planner. So does
//   every member when the mission leaves the flying state (landing, emergency).
//   A drone that loses its link flies on along its trajectory, where a streamed one would
//   be stopped by its commander's watchdog: onboard mode therefore always feeds the
//   supervisor's emergency-stop watchdog (health.estop_watchdog), and a drone that stops
//   hearing it stops its motors a second later.
//
// Not yet: rolling uploads across trajectory ids for flights longer than the memory, a
// reshape compiled and uploaded (the survivors are streamed for it, then go back onboard),
// pause and time scaling as restarts with an offset and timescale, group masks.

#include <nlohmann/json.hpp>

#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "base/clock.hpp"
#include "config/flight_config.hpp"
#include "crtp/link.hpp"
#include "crtp/radio_scheduler.hpp"
#include "crtp/trajectory_upload.hpp"
#include "daemon/mission.hpp"
#include "trajectory/trajectory_compiler.hpp"

namespace flockd::daemon {

enum class OnboardState {
  streaming,  // not onboard (why() says why)
  compiling,  // waiting for its turn to compile
  uploading,
  defining,
  ready,         // uploaded and defined; streamed until the start
  confirming,    // the start broadcast; asked whether its planner follows it
  handing_over,  // notify-setpoints-stop sent
  onboard,       // its planner flies it
};
std::string_view to_string(OnboardState s);

// What the station tells about a member at go.
struct OnboardMember {
  std::size_t drone = 0;   // the station's index
  std::size_t member = 0;  // its place among the mission's members
  std::string name;
  std::shared_ptr<crtp::CrazyflieLink> link;
  std::optional<int> protocol_version;
  std::optional<std::string> firmware_version;  // its tag (13:1), as it answered at start
  double exchange_air_s = 0.0007;               // one exchange on its dongle (air_budget.hpp)
};

// Whether a firmware build reads a compressed trajectory's stored yaw in tenths of a degree
// (2026.08 and later, its release candidates and the builds past them). Before commit
// 7ce8c762 a stored v read as 10 v radians; a build past an older tag (" +N") may or may not
// have the fix, and an unknown tag is treated as old: their yawing trajectories are poly4d.
bool firmware_reads_compressed_yaw(const std::optional<std::string>& firmware_tag);

class OnboardFlight {
 public:
  explicit OnboardFlight(const config::StreamConfig& stream, std::size_t drones);

  // A go in onboard mode at t: `future` is the mission as it will be after go at t0.
  void prepare(double t, double t0, const Mission& future, std::vector<OnboardMember> members);
  // Compiles a few members, drives uploads and definitions. `now` the clock's.
  void tick(double t, Nanos now);
  // The start is due (t >= t0 while preparing): the station starts the VC, then calls this.
  void start(double t, const std::vector<crtp::RadioScheduler*>& radios);
  // Drops the flight: every drone streamed (a go that failed at t0, an e-stop, a landing
  // before the start).
  void cancel(double t, const std::string& why);
  // A result drained from drone i's link; true if it was one of ours.
  bool on_result(std::size_t i, const crtp::RequestResult& r, double t, Nanos now);
  // After the mission's tick: members whose reference left their trajectory are streamed.
  void check(double t, const Mission& m);
  // False while drone i's planner flies it (or waits for the answer that it does).
  bool streamed(std::size_t i) const;
  // Preparing or flying: some member is (or is to be) flown by its planner. Off, none
  // is, so memory can be written again without disturbing a trajectory being played.
  bool active() const { return phase_ != Phase::off; }
  std::vector<nlohmann::json> take_events() { return std::exchange(events_, {}); }
  // For status and the report.
  nlohmann::json status_json() const;

 private:
  enum class Phase { off, preparing, flying };
  struct Drone {
    OnboardState state = OnboardState::streaming;
    std::string why;
    OnboardMember m;
    std::optional<trajectory::CompiledTrajectory> compiled;
    std::function<trajectory::DecodedPoint(double)> plays;  // seconds from t0
    std::unique_ptr<crtp::TrajectoryUpload> upload;
    crtp::RequestId request = 0;
    double upload_s = 0.0;
    double upload_air_s = 0.0;
    double onboard_t = -1.0;  // when it was handed over
  };
  // Samples drone d's reference from the future mission, then compiles it.
  void compile(Drone& d);
  void fall_back(double t, Drone& d, std::string why);
  void event(double t, std::string kind, const std::string& drone, nlohmann::json fields);

  config::StreamConfig cfg_;
  std::vector<Drone> drones_;
  Phase phase_ = Phase::off;
  double t0_ = 0.0;
  double window_s_ = 0.0;
  // The mission as it will be after go at t0, and its VC every sample step over the flight
  // (one VC for every member: computed once).
  std::optional<Mission> future_;
  std::vector<formation::VcState> vc_;
  std::uint8_t id_ = 0;
  std::uint64_t flights_ = 0;
  std::vector<nlohmann::json> events_;
};

}  // namespace flockd::daemon
