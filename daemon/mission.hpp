#pragma once
// The mission: what every drone should do at every tick, as a state machine driven by
// time, commands and link health. Pure logic: no radio, no clock, no I/O; the Station
// feeds it and turns its outputs into setpoints.
//
//   idle -> connecting -> ready -> taking_off -> hovering -> assembling -> holding
//        holding -> flying (go / resume) -> holding (pause, or the trajectory ended)
//        any airborne state -> landing -> landed;  any state -> emergency
//
// Landing from the formation: the VC brakes along its path (the formation rigid), then
// formation::plan_landing, the dry-run planner's landing: every member to the point above its
// pad (mission.landing) on a transfer checked like a reshape, then straight down, all at once.
// No safe plan: the formation holds where it is (landing_unsafe) and plans again every
// kLandingRetry_s; it never descends two drones onto each other. In real time the landing
// is planned off the tick, as a reshape is (49 drones take the planner 1.5 s): it begins
// kLandingPlanAhead_s or more after it is asked for, the members hovering meanwhile.
//
// Formation phases (assembling, flying, holding, and landing's braking) compute every
// member's reference as P_i(t) = sigma_VC(t) * G_i(t): the VC from a VcClock, G_i from the
// current slot transition (assembly or reshape) or the static slots. A member whose link
// goes LOST leaves the formation at once and the others reshape from where they are, with a
// keep-out around the lost drone, while the VC keeps moving. Such a reshape is planned off
// the tick (reshape_planner.hpp): it begins kPlanAhead_s after the event, and until then
// the others go on along the plan they had.

#include <cstddef>
#include <cstdint>
#include <limits>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "base/result.hpp"
#include "config/flight_config.hpp"
#include "crtp/link_health.hpp"
#include "daemon/reshape_planner.hpp"
#include "daemon/vc_clock.hpp"
#include "formation/flight_plan.hpp"
#include "formation/formation_shape.hpp"
#include "formation/references.hpp"
#include "formation/transition.hpp"

namespace flockd::daemon {

enum class MissionState {
  idle,
  connecting,
  ready,
  taking_off,
  hovering,  // climbed, not yet in formation
  assembling,
  holding,  // in formation, VC at rest (assembled, paused or the trajectory finished)
  flying,
  landing,
  landed,
  emergency,
};
std::string_view to_string(MissionState s);
bool is_airborne(MissionState s);

// One drone's part in the mission.
enum class DroneRole {
  absent,    // did not answer at start-up: left out
  refused,   // answered, but its firmware parameters did not verify at start-up: left out
  ground,    // on the ground, nothing streamed
  member,    // in the formation (or climbing / landing with it)
  solo,      // airborne outside the formation: braking, hovering or landing on its own
  lost,      // link LOST while airborne: nothing streamed until it answers again
  stopping,  // sending stop setpoints (motors off), then ground
  estopped,  // emergency stop
};
std::string_view to_string(DroneRole r);

struct DroneOutput {
  enum class Kind { none, setpoint, stop, estop };
  Kind kind = Kind::none;
  formation::Reference reference;  // Kind::setpoint
};
std::string_view to_string(DroneOutput::Kind k);

struct MissionEvent {
  double t = 0.0;
  std::string kind;  // state, detach, attach, lost, link_back, reshape_started, ...
  std::string drone;
  std::string from, to;
  std::string detail;
  double value = 0.0;  // duration (reshape), ...
};

// Why a command was refused; codes are the control protocol's.
struct CommandError {
  std::string code;  // invalid_state, not_found, bad_request, infeasible
  std::string message;
};
using CommandResult = Result<std::string, CommandError>;  // a one-line summary

class Mission {
 public:
  // Throws std::invalid_argument if the config's trajectory does not build (the config
  // loader has validated it already).
  explicit Mission(const config::FlightConfig& config);

  MissionState state() const { return state_; }
  std::size_t drones() const { return drones_.size(); }
  const std::string& name(std::size_t i) const { return drones_[i].name; }
  DroneRole role(std::size_t i) const { return drones_[i].role; }
  // Its position left the arena in flight (it was landed or stopped there).
  bool left_arena(std::size_t i) const { return drones_[i].left_arena; }
  // What it was last told to fly (its setpoint, or its solo motion).
  const formation::Reference& reference(std::size_t i) const { return drones_[i].reference; }
  bool attached(std::size_t i) const { return drones_[i].attached; }
  bool present(std::size_t i) const { return drones_[i].present; }
  // Where drone i takes off from: its initial position, or where it was landed.
  formation::Vec3 start_of(std::size_t i) const { return start_position(drones_[i]); }
  crtp::LinkHealth link(std::size_t i) const { return drones_[i].link; }
  std::optional<std::size_t> find(std::string_view name) const;
  const std::vector<std::size_t>& members() const { return members_; }
  const formation::ShapeSpec& shape() const { return shape_; }
  bool reshaping(double t) const {
    return pending_.has_value() || (transition_active_ && t < transition_.t_end());
  }
  formation::VcState vc(double t) const;
  // Where member k's slot holds it once the current transition (a reshape, the assembly) has
  // ended, at the VC's pose at t: the slot it is heading for, moving with the VC. None
  // outside the formation phases.
  std::optional<formation::Vec3> slot_target(std::size_t k, double t) const;
  // Member k's slot at a later time t if no command and no event comes before it (a
  // transition's while one runs): with vc(t), its reference as tick() would compute it. What
  // onboard trajectories are compiled from. Only in a formation phase.
  formation::SlotState predicted_member_slot(std::size_t k, double t) const;
  double trajectory_progress(double t) const;  // tau / duration

  // ---- Start-up ----
  void begin_connecting(double t);
  // present[i]: drone i answered. Leaves the others out. refusals[i], when not empty: why
  // drone i, though it answered, is left out (its firmware parameters did not verify).
  void connected(double t, const std::vector<bool>& present,
                 const std::vector<std::string>& refusals = {});

  // ---- Commands (between ticks) ----
  CommandResult takeoff(double t);
  CommandResult assemble(double t);
  // Fly the trajectory (from its start, or on from a pause). With `trajectory`: a new one,
  // which must start where the VC is (the caller builds it from the VC's pose).
  CommandResult go(double t, std::optional<formation::VcTrajectory> trajectory = std::nullopt);
  CommandResult pause(double t);
  CommandResult resume(double t);
  CommandResult change_formation(double t, const formation::ShapeSpec& shape);
  CommandResult attach(double t, std::string_view drone);
  CommandResult detach(double t, std::string_view drone, std::string_view reason = "operator");
  CommandResult land(double t, std::optional<std::string_view> drone = std::nullopt);
  CommandResult estop(double t, std::optional<std::string_view> drone = std::nullopt);

  // ---- Inputs ----
  // A health change of drone i's link; `last_position` its last known position, if any.
  void on_link(double t, std::size_t drone, crtp::LinkHealth health,
               std::optional<formation::Vec3> last_position);
  // Drone i's mocap tracking was lost (positioning.source: external): its estimate drifts
  // from now on. In the formation it leaves it and lands where it is, the formation
  // reshaping as for a lost link; flying alone it lands; on the ground nothing changes.
  void on_tracking_lost(double t, std::size_t drone);
  // Drone i's battery crossed its critical level in flight (`detail` says how low): in the
  // formation it leaves it and lands where it is, the formation reshaping around it; flying
  // alone it lands; on the ground nothing changes.
  void on_battery_critical(double t, std::size_t drone, std::string_view detail);
  // The drone's latest position (and velocity, when logged) estimate (telemetry), for
  // take-off and keep-outs.
  void on_position(std::size_t drone, const formation::Vec3& position,
                   std::optional<formation::Vec3> velocity = std::nullopt);
  // Where a drone lost at t may be from then on under its firmware's watchdog (on its last
  // setpoint, levelled and drifting, motors off, falling), from its last known state.
  formation::KeepOut drift_keep_out(double t, std::size_t drone) const;
  // A member k flown by its own planner: where its trajectory takes it until its motors stop.
  formation::KeepOut onboard_keep_out(double t, std::size_t k) const;
  // The neighbourhoods of lost or stopped drones every plan keeps out of at t (the live
  // view draws them).
  std::vector<formation::KeepOut> active_keep_outs(double t) const;

  // ---- Every tick ----
  // Advances phases by time, then writes every drone's output. out.size() == drones().
  // Allocates nothing in steady flight.
  void tick(double t, std::span<DroneOutput> out);
  std::vector<MissionEvent> take_events();

  // ---- Reshapes planned off the tick ----
  // Plans are made off the tick, in real time: learn how long they take (see
  // kPlanAheadMargin). Not with the simulated clock, whose plans take no simulated time.
  void set_plans_off_tick(bool off) { plans_off_tick_ = off; }
  // The station says whether drone i's own planner flies it (onboard mode): its reference
  // is then what its uploaded trajectory plays, and a loss keeps out of where that goes.
  void set_onboard(std::size_t i, bool onboard) { drones_[i].onboard = onboard; }

  // How far after its event a reshape begins: the planner's time budget.
  static constexpr double kPlanAhead_s = 0.05;
  // A plan that arrives this much after its start is still taken (the members left the
  // plan they were on at most ~a*t^2 ago, a centimetre); a later one is planned again.
  static constexpr double kLatePlanAccept_s = 0.1;
  // Plans made off the tick (real time) begin this much later than the slowest recent plan
  // took, at most kMaxPlanAhead_s: a plan that comes after its start is thrown away and
  // made again, and the survivors hold their slots meanwhile, so starting late enough the
  // first time is the quicker way out of a drift on a slow machine.
  static constexpr double kPlanAheadMargin = 1.5;
  static constexpr double kMaxPlanAhead_s = 0.6;
  // No safe landing plan: the formation holds and plans again this much later.
  static constexpr double kLandingRetry_s = 1.0;
  // A landing planned off the tick begins at least this much after it is asked for, and at
  // most kMaxLandingPlanAhead_s (the members hover at rest meanwhile, so waiting costs only
  // time; fifty drones take the planner 1.5 s).
  static constexpr double kLandingPlanAhead_s = 0.5;
  static constexpr double kMaxLandingPlanAhead_s = 10.0;
  // The reshape (or the members' landing: job.landing) waiting to be planned, once (the
  // caller plans it on a ReshapeWorker and gives the outcome to reshape_planned). One nobody
  // takes is planned inline by the tick that reaches its start: deterministic on a
  // simulated clock, where a landing starts in the tick it is asked for.
  std::optional<ReshapeJob> take_reshape_job();
  void reshape_planned(double t, ReshapeOutcome outcome);

  // The time of the current state's start; the VC time scaling.
  double state_since() const { return state_since_; }
  const VcClock& vc_clock() const { return clock_; }

 private:
  // A rest-or-moving start to a rest end, as one quintic per axis; then holds the end.
  struct SoloMotion {
    double t0 = 0.0, duration = 0.0;
    formation::Reference from, to;  // to: at rest
  };
  struct Drone {
    std::string name;
    formation::Vec3 initial = formation::Vec3::Zero();
    double initial_yaw = 0.0;
    bool present = false;
    std::string refusal;  // why it was refused at start-up (role refused)
    bool attached = true;
    crtp::LinkHealth link = crtp::LinkHealth::ok;
    DroneRole role = DroneRole::ground;
    formation::Vec3 ground = formation::Vec3::Zero();  // where it took off
    std::optional<formation::Vec3> position;           // last known (telemetry)
    std::optional<formation::Vec3> velocity;           // last known (telemetry)
    formation::Reference reference;                    // last output
    std::vector<SoloMotion> solo;                      // queue: brake, hover, descend
    int stop_ticks = 0;
    bool planned_descent = false;  // solo: a descent chosen clear of the others' plans
    bool left_arena = false;       // its position left the arena (handled once)
    // Lost or e-stopped: by when it lies on the ground at the latest (its watchdog's motor
    // stop and the fall, or the fall), after which only the ground under its way matters.
    double down_by = std::numeric_limits<double>::infinity();
    // Its high-level planner flies it along its uploaded trajectory (onboard mode): lost,
    // it flies on along it until the emergency-stop watchdog stops its motors.
    bool onboard = false;
  };

  // How long a drone falls from where it was last known to its ground, with 0.1 s for what
  // the last estimate does not say.
  static double fall_time(const Drone& d);
  void set_state(double t, MissionState s, std::string detail = {});
  void event(double t, std::string kind, std::string drone = {}, std::string detail = {},
             double value = 0.0);
  formation::SlotState member_slot(std::size_t k, double t) const;
  // The setup phase moves no faster than the VC may; a reshape in flight is bounded in
  // duration (beyond it, holding the slots is better).
  enum class ReshapeKind { assembly, in_flight };
  // Plans the formation for `members` from their current references (t), with keep-outs,
  // now (commands, whose reply says whether it can be done).
  bool reshape(double t, std::vector<std::size_t> members, const formation::ShapeSpec& shape,
               std::vector<formation::KeepOut> keep_outs, std::string_view why,
               std::string* error = nullptr, ReshapeKind kind = ReshapeKind::in_flight);
  // Everything the planner needs for a reshape of `members` beginning at t_start, from the
  // slot states they will have then. Records the new keep-outs.
  ReshapeJob make_job(double t_start, const std::vector<std::size_t>& members,
                      const formation::ShapeSpec& shape, std::vector<formation::KeepOut> keep_outs,
                      ReshapeKind kind);
  void install(double t, std::vector<std::size_t> members, formation::Transition transition,
               std::string_view why, double planning_s);
  // A reshape of the current members, planned off the tick, beginning `ahead` after t (or
  // later: kPlanAheadMargin).
  // Failing: reshape again at retry_at (or, if `last_try`, land everyone).
  void request_reshape(double t, std::vector<formation::KeepOut> keep_outs, std::string why,
                       bool last_try, double retry_at, double ahead = kPlanAhead_s);
  void apply_pending(double t);
  // The formation's commands changed what a pending plan assumed (the VC's motion).
  void refresh_pending(double t);
  void set_members(std::vector<std::size_t> members);
  void remove_member(double t, std::size_t drone, std::optional<formation::KeepOut> keep_out,
                     std::string_view why);
  void start_solo_brake(double t, std::size_t drone, bool hard = false);
  void start_solo_descent(double t, std::size_t drone, bool from_current, bool hard_brake = false);
  // A landing alone that crosses nobody: straight down if every other airborne drone (the
  // formation on its plan, solo drones on theirs) stays clear of it; else after a wait where
  // it is, or up out of the formation's way first (the first such plan that is clear).
  void start_clear_descent(double t, std::size_t drone);
  // The closest a drone on `plan` (from t0 to its end) comes to the others: `others` holds,
  // for every kDescentSample_s from t0, every drone's predicted position (none: itself, or
  // not flying); being inside a keep-out counts as closer than `clearance` by as much.
  double closest_approach(const std::vector<SoloMotion>& plan, double t0,
                          const std::vector<std::optional<formation::Vec3>>& others,
                          const std::vector<formation::KeepOut>& keep_outs, double clearance) const;
  // Every other drone's predicted position (none for drone i itself, or not flying) every
  // kDescentSample_s from t to until, drone-major within a sample.
  std::vector<std::optional<formation::Vec3>> predicted_grid(std::size_t i, double t,
                                                             double until) const;
  // How long a brake from `speed` to rest takes.
  double brake_duration(double speed) const;
  // The others' plans changed (a reshape, the landing): a drone landing on a descent chosen
  // against the old ones that would now come too close chooses again, from where it is.
  void recheck_solo_descents(double t);
  // Where drone j will be at t, on the plan it is on now (members and solo drones).
  std::optional<formation::Vec3> predicted_position(std::size_t j, double t) const;
  void start_landing(double t, std::string_view why);
  // The braked formation's landing (formation::plan_landing): installs its transfer as the
  // members' transition, or starts the descents at once (in place); none safe: holds.
  void plan_members_landing(double t);
  // Drones the landing must keep clear of besides those a reshape avoids (keep-outs, solo
  // drones): every drone on the ground, and a lost or stopped one's fall below where it was.
  std::vector<formation::KeepOut> ground_keep_outs() const;
  // Members on the landing plan's descents (after its transfer; those it does not land hold
  // where it left them, for the next plan), else (not in formation: taking off, hovering)
  // straight down where they took off.
  void begin_descent_of_members(double t);
  void check_min_drones(double t);
  // The arena (config.arena): where `members` leave it first, on `transition` (from t to
  // its end; nullptr: none) and then in `slots` (one per member, VC frame) along
  // `trajectory` from tau0 to its end; empty when they stay inside. "cf2 in fly at ...".
  std::optional<std::string> leaves_arena(double t, const std::vector<std::size_t>& members,
                                          const formation::Transition* transition,
                                          const std::vector<formation::Slot>& slots,
                                          const formation::VcTrajectory& trajectory,
                                          double tau0) const;
  // A drone whose position left the arena beyond half the margin: landed where it is if
  // the column below is clear of obstacles, else stopped; the others reshape.
  void check_positions_in_arena(double t);
  // Take-off: the drones whose telemetry puts them further than start_tolerance_m from where
  // they should stand, in words; nullopt when all are there.
  std::optional<std::string> check_start_positions(const std::vector<std::size_t>& flyers) const;
  // Where a drone taking off should stand: its pad when ready, where it was landed after.
  formation::Vec3 start_position(const Drone& d) const;
  // Out of the formation (which reshapes) and down where it is; alone, down if not already
  // descending; on the ground nothing. `kind` the event, `reason` the detach's.
  void land_where_it_is(double t, std::size_t i, std::string_view kind, std::string_view reason,
                        std::string_view member_detail, std::string_view solo_detail);
  // Every member on its own, then land all.
  void abandon_formation(double t, std::string_view why);
  // Member i's link went DEGRADED: the members in its way should it be lost step aside
  // now (it keeps its slot); false when none is, or no plan does it safely.
  bool brace(double t, std::size_t i);
  // What every plan in flight keeps out of: the arena's obstacles and walls (margins
  // included).
  std::vector<formation::KeepOut> room_keep_outs() const;
  // The lowest a drone may go in flight (world z): the floor and a clearance.
  double flight_floor() const;
  bool formation_phase() const;
  formation::Reference solo_reference(const Drone& d, double t) const;
  std::size_t airborne_count() const;

  const config::FlightConfig config_;
  std::shared_ptr<const formation::VcTrajectory> configured_trajectory_;
  std::vector<Drone> drones_;
  MissionState state_ = MissionState::idle;
  double state_since_ = 0.0;
  formation::ShapeSpec shape_;
  VcClock clock_;
  // Formation members; members_[k] follows the transition's (or slots_') drone slot_of_[k]
  // (the identity, until a member leaves and the others go on along the plan they had).
  std::vector<std::size_t> members_;
  std::vector<std::size_t> slot_of_;
  formation::Transition transition_;
  bool transition_active_ = false;
  std::vector<formation::SlotState> slots_;  // per member, at rest: the transition's targets
  std::vector<formation::SlotState> scratch_slots_;
  std::vector<formation::Reference> scratch_refs_;
  double takeoff_t0_ = 0.0, takeoff_duration_ = 0.0;
  bool descending_ = false;  // landing: members left the formation and descend
  // The landing planned for landing_members_ (its transfer is transition_ while it runs).
  std::optional<formation::LandingPlan> landing_plan_;
  struct PendingLanding {
    ReshapeJob job;  // job.landing set
    std::vector<std::size_t> members;
    bool taken = false;
    std::optional<ReshapeOutcome> outcome;
  };
  std::optional<PendingLanding> pending_landing_;
  double landing_planning_s_ = 0.0;  // the slowest recent landing plan, off the tick
  // Plans it inline when nobody took it by its start; installs it once it is back.
  void advance_pending_landing(double t);
  void install_landing(double t, Result<formation::LandingPlan> plan);
  std::vector<std::size_t> landing_members_;
  // The mode the next landing plan is asked for: the configured one, then the one the
  // first plan flew (a fallback holds for the drones landed by the later plans too).
  formation::LandingMode landing_mode_ = formation::LandingMode::home;
  // The drones the last plan lands: the next plan (for those it left holding: the lowest
  // layer first) waits until they are down.
  std::vector<std::size_t> landing_group_;
  double landing_retry_at_ = -1.0;  // no safe landing: when to plan again
  std::string landing_unsafe_;      // the reason last reported
  std::vector<MissionEvent> events_;
  double pending_reshape_at_ = -1.0;  // a deferred reshape's time (-1: none)
  // The member whose link went DEGRADED and that the others stepped aside for (brace).
  std::optional<std::size_t> braced_for_;
  struct OwnedKeepOut {
    formation::KeepOut keep_out;
    std::size_t owner = 0;  // the drone it is around
  };
  std::vector<OwnedKeepOut> keep_outs_;  // neighbourhoods still in force
  std::size_t keep_out_owner_ = 0;       // of the keep-outs reshape() is given
  struct PendingReshape {
    ReshapeJob job;
    std::vector<std::size_t> members;
    std::string why;
    bool last_try = false;
    double retry_at = -1.0;
    std::optional<std::size_t> brace_for;  // a step aside for this drone (brace), no reshape
    bool taken = false;
    std::optional<ReshapeOutcome> outcome;
  };
  std::optional<PendingReshape> pending_;
  // A pending step aside that will not be made: the member it was for is braced no more.
  void drop_brace(const PendingReshape& p);
  std::uint64_t next_job_id_ = 1;
  double last_tick_t_ = 0.0;
  bool plans_off_tick_ = false;
  double planning_s_ = 0.0;  // the slowest recent plan (decaying), real time only
};

}  // namespace flockd::daemon
