#include "daemon/mission.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <stdexcept>

#include "formation/hermite.hpp"

namespace flockd::daemon {

using formation::Reference;
using formation::SlotState;
using formation::VcState;
using formation::Vec3;

std::string_view to_string(MissionState s) {
  switch (s) {
    case MissionState::idle:
      return "idle";
    case MissionState::connecting:
      return "connecting";
    case MissionState::ready:
      return "ready";
    case MissionState::taking_off:
      return "taking_off";
    case MissionState::hovering:
      return "hovering";
    case MissionState::assembling:
      return "assembling";
    case MissionState::holding:
      return "holding";
    case MissionState::flying:
      return "flying";
    case MissionState::landing:
      return "landing";
    case MissionState::landed:
      return "landed";
    case MissionState::emergency:
      return "emergency";
  }
  return "?";
}

bool is_airborne(MissionState s) {
  switch (s) {
    case MissionState::taking_off:
    case MissionState::hovering:
    case MissionState::assembling:
    case MissionState::holding:
    case MissionState::flying:
    case MissionState::landing:
      return true;
    default:
      return false;
  }
}

std::string_view to_string(DroneRole r) {
  switch (r) {
    case DroneRole::absent:
      return "absent";
    case DroneRole::refused:
      return "refused";
    case DroneRole::ground:
      return "ground";
    case DroneRole::member:
      return "member";
    case DroneRole::solo:
      return "solo";
    case DroneRole::lost:
      return "lost";
    case DroneRole::stopping:
      return "stopping";
    case DroneRole::estopped:
      return "estopped";
  }
  return "?";
}

std::string_view to_string(DroneOutput::Kind k) {
  switch (k) {
    case DroneOutput::Kind::none:
      return "none";
    case DroneOutput::Kind::setpoint:
      return "setpoint";
    case DroneOutput::Kind::stop:
      return "stop";
    case DroneOutput::Kind::estop:
      return "estop";
  }
  return "?";
}

namespace {

// Stop setpoints sent after a landing before the drone counts as on the ground.
constexpr int kStopTicks = 10;
// A drone whose setpoints stop (supervisor.c: COMMANDER_WDT_TIMEOUT_STABILIZE and _SHUTDOWN)
// flies on its last setpoint for 0.5 s, is then levelled (roll and pitch 0, its last height
// held, x and y uncontrolled: it drifts with its momentum) and its motors stop at 2 s; then
// it falls. The drift keep-out is what it can reach meanwhile:
constexpr double kWatchdogLevel_s = 0.5;
constexpr double kWatchdogMotorsOff_s = 2.0;
// - the fast end keeps the velocity last seen (no drag at all);
// - the slow end slows as fast as it can: on its last setpoint the position loop brakes it
//   towards that setpoint with PID_POS_XY_KP 2 /s (platform_defaults_cf2.h), so at the
//   level-out it still has at least e^-1 = 0.37 of its speed (0.3 taken), and levelled
//   only drag slows it (at most 0.5 /s taken; rotor drag of a Crazyflie is nearer 0.1-0.3);
constexpr double kDriftSlowSpeedAtLevel = 0.3;
constexpr double kDriftMaxDrag = 0.5;  // 1/s
// - and the radius grows for what the last estimate does not say (its error, the tilt
//   still decaying at the level-out, wind).
constexpr double kDriftGrowth = 0.15;  // m/s
// Reshapes around a drift may use the drone's own limits: the cf2 PID clamps each tilt
// axis to 20 deg (PID_VEL_ROLL_MAX), g tan 20 = 3.6 m/s^2 per axis, and its thrust reaches
// 1.7 g (4 x THRUST_MAX 0.1125 N over 27 g), 0.7 g up: 6.8 m/s^2. Taken: 4.8 m/s^2 (with
// the VC's own 1 m/s^2, what a 100 Hz stream can change in a tick without a jump), 3 m/s.
constexpr double kEvadeAccel = 4.8;
constexpr double kEvadeSpeed = 3.0;
// Once on the floor it stays there: avoided this much longer.
constexpr double kDriftOnFloor_s = 1.0;
// A lost drone flown by its own planner (onboard mode) is stopped by the emergency-stop
// watchdog only: DEFAULT_EMERGENCY_STOP_WATCHDOG_TIMEOUT 1 s after the last feed it heard
// (platform_defaults.h), plus a feed period (the station's, 0.25 s) for when it stopped
// hearing between two.
constexpr double kOnboardMotorsOff_s = 1.25;
constexpr double kOnboardPathStep_s = 0.05;
constexpr double kOnboardGrowth = 0.05;  // m/s
// How far a lost drone's last speed may carry it before it lies on the ground (its motors
// stop 2 s after its last setpoint, then about 0.5 s of fall), taken at that speed all the
// way; an e-stopped one's, its fall. The landing keeps clear of all of it for good.
constexpr double kLostDrift_s = 2.5;
constexpr double kFallDrift_s = 0.5;
// Rotations of a polygon tried when reshaping around a keep-out.
constexpr int kPhaseCandidates = 12;
// The longest reshape planned in flight; beyond, hold the slots and reshape later.
constexpr double kMaxReshape_s = 6.0;
// After a keep-out expires, the deferred reshape waits this much more.
constexpr double kDeferredReshapeDelay_s = 0.1;
// How far above the floor a plan in flight keeps every drone.
constexpr double kFloorClearance_m = 0.1;
// A drone landing alone after its link came back: its motion checked against the others'
// plans every this much, and the waits before its descent tried, shortest first.
constexpr double kDescentSample_s = 0.05;
constexpr double kDescentWaits_s[] = {0.0, 0.5, 1.0, 1.5, 2.0, 3.0, 4.0, 6.0, 8.0};

// A reshape refused for leaving the arena (its targets, or its paths through a wall or an
// obstacle: the planner's marks) has its own code; any other is infeasible.
constexpr std::string_view kLeavesArena = "the formation would leave the arena: ";
std::string reshape_error_code(std::string_view error) {
  return error.starts_with(kLeavesArena) || formation::refused_by_arena(error) ? "outside_arena"
                                                                               : "infeasible";
}

std::string seconds(double s) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.2f", s);
  return buf;
}

double vertical_duration(double height, double speed) {
  return std::max(0.5, formation::kQuinticPeakSpeed * std::abs(height) / speed);
}

// The inverse of reference_for: a world reference as a slot state in the VC frame.
SlotState slot_state_from_world(const VcState& vc, const Reference& r) {
  const formation::Quat q(Eigen::AngleAxisd(vc.yaw, Vec3::UnitZ()));
  const Eigen::Matrix3d rt = q.toRotationMatrix().transpose();
  const Vec3 w = vc.angular_velocity(), al = vc.angular_acceleration();
  const Vec3 d = r.position - vc.position;
  SlotState s;
  s.offset = rt * d;
  const Vec3 rel_v = r.velocity - vc.velocity - w.cross(d);  // = R r'
  s.velocity = rt * rel_v;
  s.acceleration = rt * (r.acceleration - vc.acceleration - al.cross(d) - w.cross(w.cross(d)) -
                         2.0 * w.cross(rel_v));
  s.yaw = formation::wrap_angle(r.yaw - vc.yaw);
  s.yaw_rate = r.yaw_rate - vc.yaw_rate;
  return s;
}

Reference at_rest(const Vec3& p, double yaw) {
  Reference r;
  r.position = p;
  r.yaw = yaw;
  return r;
}

}  // namespace

Mission::Mission(const config::FlightConfig& config) : config_(config) {
  auto traj = formation::VcTrajectory::build(config.trajectory);
  if (!traj) throw std::invalid_argument("trajectory: " + traj.error());
  configured_trajectory_ = std::make_shared<const formation::VcTrajectory>(std::move(*traj));
  clock_ = VcClock(configured_trajectory_, 0.0);
  shape_ = config.formation.shape;
  for (const auto& dc : config.drones) {
    Drone d;
    d.name = dc.name;
    d.initial = dc.initial_position;
    d.initial_yaw = dc.initial_yaw;
    d.ground = dc.initial_position;
    d.reference = at_rest(dc.initial_position, dc.initial_yaw);
    d.solo.reserve(4);
    drones_.push_back(std::move(d));
  }
  members_.reserve(drones_.size());
  slots_.reserve(drones_.size());
  scratch_slots_.reserve(drones_.size());
  scratch_refs_.reserve(drones_.size());
}

std::optional<std::size_t> Mission::find(std::string_view name) const {
  for (std::size_t i = 0; i < drones_.size(); ++i) {
    if (drones_[i].name == name) return i;
  }
  return std::nullopt;
}

VcState Mission::vc(double t) const {
  return clock_.state(t);
}

double Mission::trajectory_progress(double t) const {
  const double d = clock_.trajectory().duration();
  return d > 0.0 ? clock_.tau(t) / d : 1.0;
}

void Mission::set_state(double t, MissionState s, std::string detail) {
  if (s == state_) return;
  MissionEvent e;
  e.t = t;
  e.kind = "state";
  e.from = std::string(to_string(state_));
  e.to = std::string(to_string(s));
  e.detail = std::move(detail);
  events_.push_back(std::move(e));
  state_ = s;
  state_since_ = t;
}

void Mission::event(double t, std::string kind, std::string drone, std::string detail,
                    double value) {
  MissionEvent e;
  e.t = t;
  e.kind = std::move(kind);
  e.drone = std::move(drone);
  e.detail = std::move(detail);
  e.value = value;
  events_.push_back(std::move(e));
}

std::vector<MissionEvent> Mission::take_events() {
  std::vector<MissionEvent> out;
  out.swap(events_);
  return out;
}

bool Mission::formation_phase() const {
  return state_ == MissionState::assembling || state_ == MissionState::holding ||
         state_ == MissionState::flying || (state_ == MissionState::landing && !descending_);
}

std::size_t Mission::airborne_count() const {
  std::size_t n = 0;
  for (const auto& d : drones_) {
    n += d.role == DroneRole::member || d.role == DroneRole::solo;
  }
  return n;
}

SlotState Mission::member_slot(std::size_t k, double t) const {
  const std::size_t s = slot_of_[k];
  if (transition_active_) return transition_.sample(s, t);
  return slots_[s];
}

SlotState Mission::predicted_member_slot(std::size_t k, double t) const {
  // As member_slot, but a transition over by t has its targets, which install() put in slots_.
  const std::size_t s = slot_of_[k];
  const bool moving = transition_active_ && t < transition_.t_end();
  return moving ? transition_.sample(s, t) : slots_[s];
}

std::optional<formation::Vec3> Mission::slot_target(std::size_t k, double t) const {
  if (!formation_phase() || k >= slot_of_.size() || slot_of_[k] >= slots_.size()) {
    return std::nullopt;
  }
  return formation::reference_for(clock_.state(t), slots_[slot_of_[k]]).position;
}

// ---- Start-up ----

void Mission::begin_connecting(double t) {
  if (state_ == MissionState::idle) set_state(t, MissionState::connecting);
}

void Mission::connected(double t, const std::vector<bool>& present,
                        const std::vector<std::string>& refusals) {
  std::size_t answered = 0, refused = 0;
  for (std::size_t i = 0; i < drones_.size() && i < present.size(); ++i) {
    Drone& d = drones_[i];
    d.refusal = i < refusals.size() && present[i] ? refusals[i] : std::string();
    d.present = present[i] && d.refusal.empty();
    d.role = d.present ? DroneRole::ground : DroneRole::absent;
    if (!d.refusal.empty()) {
      d.role = DroneRole::refused;
      d.attached = false;
      event(t, "refused", d.name, d.refusal + "; left out");
      ++refused;
    } else if (!d.present) {
      d.attached = false;
      event(t, "absent", d.name, "did not answer at start-up; left out");
    }
    answered += d.present;
  }
  set_state(t, MissionState::ready,
            std::to_string(answered) + " of " + std::to_string(drones_.size()) + " drones answer" +
                (refused > 0 ? " (" + std::to_string(refused) + " refused)" : ""));
}

// ---- Commands ----

namespace {
CommandError invalid_state(MissionState s, std::string_view what) {
  return {"invalid_state", std::string(what) + " (mission is " + std::string(to_string(s)) + ")"};
}
}  // namespace

CommandResult Mission::takeoff(double t) {
  if (state_ != MissionState::ready && state_ != MissionState::landed) {
    return unexpected(invalid_state(state_, "take off only when ready or landed"));
  }
  std::vector<std::size_t> flyers;
  for (std::size_t i = 0; i < drones_.size(); ++i) {
    const Drone& d = drones_[i];
    if (d.present && d.attached && d.link != crtp::LinkHealth::lost &&
        (d.role == DroneRole::ground)) {
      flyers.push_back(i);
    }
  }
  if (static_cast<int>(flyers.size()) < config_.mission.min_drones) {
    return unexpected(CommandError{
        "invalid_state", std::to_string(flyers.size()) + " drones can fly; mission.min_drones is " +
                             std::to_string(config_.mission.min_drones)});
  }
  if (auto misplaced = check_start_positions(flyers)) {
    event(t, "takeoff_refused", "", *misplaced);
    return unexpected(CommandError{"misplaced", *misplaced});
  }
  if (state_ == MissionState::landed) clock_ = VcClock(configured_trajectory_, t);
  set_members(flyers);
  pending_.reset();
  transition_active_ = false;
  slots_.clear();
  descending_ = false;
  landing_plan_.reset();
  pending_landing_.reset();
  for (std::size_t i : members_) {
    Drone& d = drones_[i];
    d.role = DroneRole::member;
    // Where it should stand (its pad, or where it was landed), which its telemetry was just
    // checked against: within start_tolerance_m, the difference is the positioning's error,
    // and starting from it would make the slot assignment hang on millimetres of noise.
    d.ground = start_position(d);
    d.solo.clear();
  }
  takeoff_t0_ = t;
  takeoff_duration_ =
      vertical_duration(config_.mission.takeoff_height, config_.mission.takeoff_speed);
  set_state(t, MissionState::taking_off);
  return std::to_string(members_.size()) + " drones taking off";
}

formation::Vec3 Mission::start_position(const Drone& d) const {
  return state_ == MissionState::ready ? d.initial : d.reference.position;
}

// Where each drone says it is against where it should stand (its initial position, or where
// it was landed): a positioning system that has not converged (a Kalman filter still at
// kalman.initialX/Y/Z, a Lighthouse that has not seen its base stations) or drones put on
// each other's pads would fly the formation from the wrong places, into each other.
// A drone without telemetry yet is not checked.
std::optional<std::string> Mission::check_start_positions(
    const std::vector<std::size_t>& flyers) const {
  const double tolerance = config_.mission.start_tolerance_m;
  std::string out;
  std::size_t n = 0;
  for (std::size_t i : flyers) {
    const Drone& d = drones_[i];
    if (!d.position) continue;
    const formation::Vec3 expected = start_position(d);
    const double off = (*d.position - expected).norm();
    if (!(off <= tolerance)) {  // a NaN position is misplaced too
      char line[200];
      std::snprintf(line, sizeof line,
                    "%s%s reports (%.2f, %.2f, %.2f), %.2f m from (%.2f, %.2f, %.2f)",
                    n > 0 ? "; " : "", d.name.c_str(), d.position->x(), d.position->y(),
                    d.position->z(), off, expected.x(), expected.y(), expected.z());
      out += line;
      ++n;
    }
  }
  if (n == 0) return std::nullopt;
  char tail[160];
  std::snprintf(tail, sizeof tail,
                " (mission.start_tolerance_m %.2f): positioning not converged, or drones on the "
                "wrong pads; not taking off",
                tolerance);
  return out + tail;
}

CommandResult Mission::assemble(double t) {
  if (state_ != MissionState::hovering) {
    return unexpected(invalid_state(state_, "assemble after take-off, while hovering"));
  }
  if (members_.empty()) return unexpected(CommandError{"invalid_state", "no drone to assemble"});
  set_state(t, MissionState::assembling);
  std::string error;
  if (!reshape(t, members_, shape_, {}, "assemble", &error, ReshapeKind::assembly)) {
    set_state(t, MissionState::hovering, "assembly failed");
    return unexpected(CommandError{reshape_error_code(error), "assembly: " + error});
  }
  return "assembling " + std::to_string(members_.size()) + " drones in " +
         seconds(transition_.duration()) + " s";
}

CommandResult Mission::go(double t, std::optional<formation::VcTrajectory> trajectory) {
  if (state_ == MissionState::hovering) {
    return unexpected(invalid_state(state_, "assemble first"));
  }
  if (state_ == MissionState::flying && !trajectory) return std::string("already flying");
  if (state_ != MissionState::holding && state_ != MissionState::flying) {
    return unexpected(invalid_state(state_, "go only in formation"));
  }
  // The formation as it will be (a reshape's targets) along what is left of the path.
  std::vector<formation::Slot> slots;
  for (std::size_t k = 0; k < members_.size(); ++k) {
    const SlotState& sl = transition_active_
                              ? SlotState::at_rest(transition_.targets()[slot_of_[k]])
                              : slots_[slot_of_[k]];
    slots.push_back({sl.offset, sl.yaw});
  }
  const auto refuse_outside = [&](const formation::VcTrajectory& path,
                                  double tau0) -> std::optional<CommandError> {
    auto outside =
        leaves_arena(t, members_, transition_active_ ? &transition_ : nullptr, slots, path, tau0);
    if (!outside) return std::nullopt;
    event(t, "arena_refused", "", "go: " + *outside);
    return CommandError{"outside_arena", "the flight would leave the arena: " + *outside};
  };
  if (trajectory) {
    if (!clock_.at_rest(t)) {
      return unexpected(invalid_state(state_, "a new trajectory only while the VC is at rest"));
    }
    if (auto refused = refuse_outside(*trajectory, 0.0)) return unexpected(*refused);
    clock_ = VcClock(std::make_shared<const formation::VcTrajectory>(std::move(*trajectory)), t);
    clock_.run(t);
    refresh_pending(t);
    set_state(t, MissionState::flying, "new trajectory");
    return "flying a new trajectory of " + seconds(clock_.trajectory().duration()) + " s";
  }
  if (clock_.finished(t)) {
    return unexpected(invalid_state(state_, "the trajectory is finished; give a new one"));
  }
  if (auto refused = refuse_outside(clock_.trajectory(), clock_.tau(t)))
    return unexpected(*refused);
  if (clock_.tau(t) <= 0.0 && clock_.at_rest(t)) {
    clock_.run(t);
  } else {
    clock_.ramp_to(t, 1.0);
  }
  refresh_pending(t);
  set_state(t, MissionState::flying);
  return std::string("flying");
}

CommandResult Mission::pause(double t) {
  if (state_ != MissionState::flying) return unexpected(invalid_state(state_, "pause only flying"));
  clock_.ramp_to(t, 0.0);
  refresh_pending(t);
  set_state(t, MissionState::holding, "paused");
  return "pausing over " + seconds(clock_.ramp_duration()) + " s";
}

CommandResult Mission::resume(double t) {
  if (state_ != MissionState::holding) {
    return unexpected(invalid_state(state_, "resume only when holding"));
  }
  if (clock_.finished(t)) {
    return unexpected(invalid_state(state_, "the trajectory is finished; give a new one"));
  }
  if (clock_.tau(t) <= 0.0) return go(t);
  clock_.ramp_to(t, 1.0);
  refresh_pending(t);
  set_state(t, MissionState::flying, "resumed");
  return std::string("resuming");
}

CommandResult Mission::change_formation(double t, const formation::ShapeSpec& shape) {
  if (state_ == MissionState::landing || state_ == MissionState::emergency) {
    return unexpected(invalid_state(state_, "no formation change now"));
  }
  std::size_t n = members_.size();
  if (!formation_phase() && state_ != MissionState::taking_off &&
      state_ != MissionState::hovering) {
    n = 0;
    for (const auto& d : drones_) n += d.present && d.attached;
  }
  const formation::FormationShape fs(shape, config_.formation.limits);
  if (n > 0) {
    auto slots = fs.slots(n);
    if (!slots) return unexpected(CommandError{"infeasible", slots.error().message});
  }
  if (formation_phase()) {
    std::string error;
    if (!reshape(t, members_, shape, {}, "formation", &error)) {
      return unexpected(CommandError{reshape_error_code(error), error});
    }
    shape_ = shape;
    return "reshaping in " + seconds(transition_.duration()) + " s";
  }
  shape_ = shape;
  return std::string("formation set");
}

CommandResult Mission::attach(double t, std::string_view name) {
  const auto i = find(name);
  if (!i) return unexpected(CommandError{"not_found", "no drone " + std::string(name)});
  Drone& d = drones_[*i];
  if (d.role == DroneRole::member) return std::string("already in the formation");
  if (!is_airborne(state_) && state_ != MissionState::emergency) {
    if (!d.refusal.empty()) {
      return unexpected(CommandError{"invalid_state", d.name + " was refused: " + d.refusal});
    }
    if (!d.present) {
      return unexpected(CommandError{"invalid_state", d.name + " did not answer at start-up"});
    }
    d.attached = true;
    event(t, "attach", d.name, "will fly");
    return d.name + " attached";
  }
  if (!formation_phase() || state_ == MissionState::landing) {
    return unexpected(invalid_state(state_, "attach in flight only in formation"));
  }
  if (d.role != DroneRole::solo || d.link == crtp::LinkHealth::lost) {
    return unexpected(CommandError{
        "invalid_state", d.name + " is " + std::string(to_string(d.role)) +
                             ": only a drone hovering outside the formation can join it"});
  }
  auto members = members_;
  members.push_back(*i);
  std::string error;
  // Its current motion, then a member.
  d.reference = solo_reference(d, t);
  d.solo.clear();
  d.role = DroneRole::member;
  if (!reshape(t, members, shape_, {}, "attach " + d.name, &error)) {
    d.role = DroneRole::solo;
    start_solo_brake(t, *i);
    return unexpected(CommandError{"infeasible", error});
  }
  d.attached = true;
  event(t, "attach", d.name, "joins the formation");
  return d.name + " joins the formation";
}

CommandResult Mission::detach(double t, std::string_view name, std::string_view reason) {
  const auto i = find(name);
  if (!i) return unexpected(CommandError{"not_found", "no drone " + std::string(name)});
  Drone& d = drones_[*i];
  if (!is_airborne(state_)) {
    d.attached = false;
    event(t, "detach", d.name, std::string(reason));
    return d.name + " will not fly";
  }
  if (d.role != DroneRole::member) {
    return unexpected(CommandError{"invalid_state", d.name + " is not in the formation"});
  }
  start_solo_brake(t, *i);
  // Then up out of the formation's plane, so the formation flying on along its path cannot
  // run into it (the reshape also keeps clear of where it brakes and hovers).
  {
    SoloMotion rise;
    const SoloMotion& brake = d.solo.back();
    rise.t0 = brake.t0 + brake.duration;
    rise.from = brake.to;
    rise.to = brake.to;
    const double climb = config_.mission.keep_out_radius + config_.formation.limits.d_min;
    rise.to.position.z() += climb;
    rise.duration = vertical_duration(climb, config_.mission.takeoff_speed);
    d.solo.push_back(rise);
  }
  d.attached = false;
  const Vec3 braked = d.solo.front().to.position;
  remove_member(t, *i,
                formation::KeepOut{braked, config_.mission.keep_out_radius,
                                   d.solo.back().t0 + d.solo.back().duration},
                reason);
  return d.name + " leaves the formation and hovers above it";
}

CommandResult Mission::land(double t, std::optional<std::string_view> name) {
  if (name) {
    const auto i = find(*name);
    if (!i) return unexpected(CommandError{"not_found", "no drone " + std::string(*name)});
    Drone& d = drones_[*i];
    if (d.role != DroneRole::member && d.role != DroneRole::solo) {
      return unexpected(CommandError{
          "invalid_state", d.name + " is not flying (" + std::string(to_string(d.role)) + ")"});
    }
    const bool was_member = d.role == DroneRole::member;
    start_solo_descent(t, *i, true);
    d.attached = false;
    if (was_member) {
      remove_member(t, *i, std::nullopt, "landing alone");  // solo drones are kept clear of
    }
    event(t, "land", d.name, "landing alone");
    return d.name + " landing";
  }
  if (state_ == MissionState::landed || state_ == MissionState::ready) {
    return std::string("already on the ground");
  }
  if (!is_airborne(state_)) return unexpected(invalid_state(state_, "nothing is flying"));
  if (state_ == MissionState::landing) return std::string("already landing");
  start_landing(t, "commanded");
  return std::string("landing");
}

CommandResult Mission::estop(double t, std::optional<std::string_view> name) {
  if (name) {
    const auto i = find(*name);
    if (!i) return unexpected(CommandError{"not_found", "no drone " + std::string(*name)});
    Drone& d = drones_[*i];
    const bool was_member = d.role == DroneRole::member;
    const Vec3 where = d.position.value_or(d.reference.position);
    d.role = DroneRole::estopped;
    d.down_by = t + fall_time(d);
    d.solo.clear();
    d.attached = false;
    event(t, "estop", d.name, "emergency stop");
    if (was_member) {
      remove_member(t, *i, formation::KeepOut{where, config_.mission.keep_out_radius, t + 1.0},
                    "emergency stop");
    }
    return d.name + " stopped";
  }
  for (auto& d : drones_) {
    if (d.present) d.role = DroneRole::estopped;
    d.down_by = t + fall_time(d);
    d.solo.clear();
  }
  set_members({});
  pending_.reset();
  transition_active_ = false;
  event(t, "estop", "", "emergency stop: all drones");
  set_state(t, MissionState::emergency, "emergency stop");
  return std::string("all drones stopped");
}

// ---- Health ----

double Mission::fall_time(const Drone& d) {
  const double h = std::max(0.0, d.position.value_or(d.reference.position).z() - d.ground.z());
  return std::sqrt(2.0 * h / 9.81) + 0.1;
}

void Mission::on_position(std::size_t i, const Vec3& p, std::optional<Vec3> v) {
  drones_[i].position = p;
  if (v && v->allFinite()) drones_[i].velocity = v;
}

std::vector<formation::KeepOut> Mission::active_keep_outs(double t) const {
  std::vector<formation::KeepOut> out;
  for (const auto& k : keep_outs_) {
    if (k.keep_out.until > t) out.push_back(k.keep_out);
  }
  return out;
}

formation::KeepOut Mission::drift_keep_out(double t, std::size_t i) const {
  const Drone& d = drones_[i];
  const auto member = std::find(members_.begin(), members_.end(), i);
  if (d.onboard && member != members_.end()) {
    return onboard_keep_out(t, static_cast<std::size_t>(member - members_.begin()));
  }
  formation::KeepOut k;
  // Declared lost lost_after_s after its last ack: the last setpoint it had is that old.
  k.t0 = t - config_.health.lost_after_s;
  k.center = d.position.value_or(d.reference.position);
  k.velocity = d.velocity.value_or(d.reference.velocity);
  k.velocity.z() = 0.0;
  k.radius = config_.mission.keep_out_radius;
  k.growth = kDriftGrowth;
  k.fall_at = k.t0 + kWatchdogMotorsOff_s;
  k.floor_z = d.ground.z();
  k.slow = [](double dt) {
    if (dt <= 0.0) return 0.0;
    // Braking on the last setpoint, then levelled: the least distance at the least speed.
    const double a = std::min(dt, kWatchdogLevel_s);
    double covered = kDriftSlowSpeedAtLevel * a;
    if (dt > kWatchdogLevel_s) {
      covered += kDriftSlowSpeedAtLevel *
                 (1.0 - std::exp(-kDriftMaxDrag * (dt - kWatchdogLevel_s))) / kDriftMaxDrag;
    }
    return covered / dt;
  };
  k.until = k.down_at() + kDriftOnFloor_s;
  return k;
}

formation::KeepOut Mission::onboard_keep_out(double t, std::size_t k) const {
  const Drone& d = drones_[members_[k]];
  formation::KeepOut ko;
  // Last heard lost_after_s ago. Its planner flies on along the uploaded trajectory, which
  // is its reference (the trajectory was compiled from it, within 5 mm); it last heard the
  // watchdog then at the latest, and the firmware stops its motors kOnboardMotorsOff_s
  // after that (supervisor.c, checkEmergencyStopWatchdog); then it falls.
  ko.t0 = t - config_.health.lost_after_s;
  ko.fall_at = ko.t0 + kOnboardMotorsOff_s;
  for (double s = ko.t0;; s += kOnboardPathStep_s) {
    const double at = std::min(s, ko.fall_at);
    ko.path.emplace_back(at,
                         formation::reference_for(clock_.state(at), member_slot(k, at)).position);
    if (at >= ko.fall_at) break;
  }
  const formation::Reference now = formation::reference_for(clock_.state(t), member_slot(k, t));
  ko.center = now.position;
  ko.velocity = now.velocity;
  ko.velocity.z() = 0.0;
  ko.radius = config_.mission.keep_out_radius;
  // Its tracking error about the trajectory (the reference error, a few cm), and wind.
  ko.growth = kOnboardGrowth;
  ko.floor_z = d.ground.z();
  ko.until = ko.down_at() + kDriftOnFloor_s;
  return ko;
}

void Mission::on_link(double t, std::size_t i, crtp::LinkHealth health,
                      std::optional<Vec3> last_position) {
  Drone& d = drones_[i];
  const crtp::LinkHealth before = d.link;
  d.link = health;
  if (last_position) d.position = last_position;
  // The first sign of a loss, 0.2 s before it is declared: whoever it would be too late
  // for steps aside now (one brace at a time, never during another plan).
  if (config_.health.brace && health == crtp::LinkHealth::degraded &&
      before == crtp::LinkHealth::ok && d.role == DroneRole::member &&
      state_ == MissionState::flying && !descending_ && !braced_for_ && !pending_ &&
      !(transition_active_ && t < transition_.t_end()) && brace(t, i)) {
    braced_for_ = i;
    return;
  }
  if (braced_for_ == i && health == crtp::LinkHealth::ok) {
    // A false alarm: back into the shape, the same members.
    braced_for_.reset();
    if (pending_ && pending_->brace_for == i) {
      pending_.reset();  // the step aside had not begun: nothing to undo
      event(t, "unbrace", d.name, "link back before the step aside began");
      return;
    }
    if (formation_phase() && !descending_ && d.role == DroneRole::member) {
      event(t, "unbrace", d.name, "link back before it was lost: back in the shape");
      request_reshape(t, {}, "link back", false, -1.0);
    }
    return;
  }
  if (braced_for_ == i && health == crtp::LinkHealth::lost) braced_for_.reset();
  if (health == crtp::LinkHealth::lost && before != crtp::LinkHealth::lost) {
    // Last heard lost_after_s ago: its watchdog stops its motors 2 s after that, then it
    // falls from its height.
    d.down_by = t - config_.health.lost_after_s + kWatchdogMotorsOff_s + fall_time(d);
    if (d.role == DroneRole::member) {
      formation::KeepOut ko = drift_keep_out(t, i);  // while it is a member: onboard, its path
      if (!ko.path.empty()) d.down_by = ko.down_at() + 0.1;
      d.role = DroneRole::lost;
      event(t, "lost", d.name, "link lost in flight");
      remove_member(t, i, std::move(ko), "link lost");
    } else if (d.role == DroneRole::solo) {
      d.role = DroneRole::lost;
      d.solo.clear();
      event(t, "lost", d.name, "link lost outside the formation");
      // The formation keeps clear of where it drifts, as of a member lost.
      if (formation_phase() && !descending_ && !members_.empty()) {
        keep_out_owner_ = i;
        auto ko = drift_keep_out(t, i);
        const double retry = ko.until + kDeferredReshapeDelay_s;
        request_reshape(t, {std::move(ko)}, "link lost outside the formation", false, retry);
      }
    } else if (d.role == DroneRole::stopping) {
      d.role = DroneRole::ground;
    }
    return;
  }
  if (health != crtp::LinkHealth::lost && before == crtp::LinkHealth::lost &&
      d.role == DroneRole::lost) {
    if (config_.health.on_link_back == config::LostPolicy::land) {
      d.role = DroneRole::solo;
      d.reference = at_rest(d.position.value_or(d.reference.position), d.reference.yaw);
      d.solo.clear();
      event(t, "link_back", d.name, "link back: landing it (not rejoining the formation)");
      start_clear_descent(t, i);
      refresh_pending(t);  // a reshape on its way keeps clear of this descent too
    } else {
      d.role = DroneRole::stopping;
      d.stop_ticks = 0;
      event(t, "link_back", d.name, "link back: stopping its motors");
    }
  }
}

void Mission::on_tracking_lost(double t, std::size_t i) {
  land_where_it_is(t, i, "tracking_lost", "tracking lost",
                   "no pose from the mocap: landing it where it is",
                   "no pose from the mocap: landing it");
}

void Mission::on_battery_critical(double t, std::size_t i, std::string_view detail) {
  const std::string why = "battery critical (" + std::string(detail) + "): landing it where it is";
  land_where_it_is(t, i, "battery_critical", "battery critical", why, why);
}

void Mission::land_where_it_is(double t, std::size_t i, std::string_view kind,
                               std::string_view reason, std::string_view member_detail,
                               std::string_view solo_detail) {
  Drone& d = drones_[i];
  if (d.role == DroneRole::member) {
    start_solo_descent(t, i, true);
    d.attached = false;
    remove_member(t, i, std::nullopt, reason);  // solo drones are kept clear of
    event(t, std::string(kind), d.name, std::string(member_detail));
  } else if (d.role == DroneRole::solo) {
    const bool descending = !d.solo.empty() && d.solo.back().to.position.z() <= d.ground.z();
    if (!descending) start_solo_descent(t, i, true);
    event(t, std::string(kind), d.name, std::string(solo_detail));
  }
}

// ---- Formation ----

bool Mission::reshape(double t, std::vector<std::size_t> members, const formation::ShapeSpec& shape,
                      std::vector<formation::KeepOut> keep_outs, std::string_view why,
                      std::string* error, ReshapeKind kind) {
  if (!formation_phase()) {
    set_members(std::move(members));
    return true;
  }
  if (members.empty()) {
    set_members({});
    transition_active_ = false;
    slots_.clear();
    pending_.reset();
    return true;
  }
  const ReshapeJob job = make_job(t, members, shape, std::move(keep_outs), kind);
  ReshapeOutcome outcome = plan_reshape(job);
  if (!outcome.plan) {
    if (error) *error = outcome.plan.error();
    event(t, "reshape_failed", "", std::string(why) + ": " + outcome.plan.error());
    return false;
  }
  {
    // The new formation, through the reshape and along what is left of the path.
    std::vector<formation::Slot> slots = outcome.plan->targets();
    if (auto outside =
            leaves_arena(t, members, &*outcome.plan, slots, clock_.trajectory(), clock_.tau(t))) {
      const std::string reason = std::string(kLeavesArena) + *outside;
      if (error) *error = reason;
      event(t, "arena_refused", "", std::string(why) + ": " + *outside);
      return false;
    }
  }
  // This plan starts from where the members are now: one still being planned is stale.
  pending_.reset();
  install(t, std::move(members), std::move(*outcome.plan), why, outcome.planning_s);
  return true;
}

std::vector<formation::KeepOut> Mission::room_keep_outs() const {
  std::vector<formation::KeepOut> room;
  // The arena's obstacles and (when one is given: a default one is no room's) its walls.
  for (const auto& o : config_.arena.obstacles) {
    room.push_back(formation::KeepOut::around(o, config_.arena.margin));
  }
  if (!config_.arena.is_default) room.push_back(formation::KeepOut::outside(config_.arena));
  return room;
}

double Mission::flight_floor() const {
  // A plan may not take a drone through the ground (a blend from a fast descent, lengthened,
  // once sank a slot 1.2 m below it), nor within kFloorClearance_m of it.
  double floor = config_.arena.min.z();
  if (config_.arena.is_default) {
    floor = std::numeric_limits<double>::infinity();
    for (const Drone& d : drones_) floor = std::min(floor, d.ground.z());
  }
  return std::isfinite(floor) ? floor + kFloorClearance_m
                              : -std::numeric_limits<double>::infinity();
}

ReshapeJob Mission::make_job(double t_start, const std::vector<std::size_t>& members,
                             const formation::ShapeSpec& shape,
                             std::vector<formation::KeepOut> keep_outs, ReshapeKind kind) {
  const double t = t_start;
  const VcState vc = clock_.state(t);
  ReshapeJob job;
  formation::TransitionRequest& req = job.request;
  req.d_min = config_.formation.limits.d_min;
  req.t_start = t;
  job.t_start = t;
  // Every keep-out still in force (earlier lost drones too), and every drone flying
  // outside the formation, which the slots must not cross while they move.
  for (const auto& k : keep_outs) keep_outs_.push_back({k, keep_out_owner_});
  keep_outs_.erase(std::remove_if(keep_outs_.begin(), keep_outs_.end(),
                                  [t](const OwnedKeepOut& k) { return k.keep_out.until <= t; }),
                   keep_outs_.end());
  for (const auto& k : keep_outs_) {
    // A drone joining the formation may cross its own old neighbourhood.
    if (std::find(members.begin(), members.end(), k.owner) == members.end()) {
      req.keep_outs.push_back(k.keep_out);
    }
  }
  for (std::size_t i = 0; i < drones_.size(); ++i) {
    const Drone& d = drones_[i];
    if (d.role != DroneRole::solo) continue;
    if (std::find(members.begin(), members.end(), i) != members.end()) continue;
    // Where it is and where it is going (a descent: the whole column, a sphere every
    // keep-out radius along it).
    const Reference r = solo_reference(d, t);
    const Vec3 end = d.solo.empty() ? r.position : d.solo.back().to.position;
    const double radius = config_.mission.keep_out_radius;
    const int steps = static_cast<int>(std::ceil((end - r.position).norm() / radius));
    // A descent is avoided until it is over, also after the transition (finite until); a
    // drone hovering above the formation only while the slots move.
    const bool descending = !d.solo.empty() && end.z() <= d.ground.z() + 1e-9;
    const double until = descending ? d.solo.back().t0 + d.solo.back().duration
                                    : std::numeric_limits<double>::infinity();
    for (int k = 0; k <= steps; ++k) {
      const double u = steps == 0 ? 0.0 : static_cast<double>(k) / steps;
      req.keep_outs.push_back(
          formation::KeepOut{r.position + u * (end - r.position), radius, until});
    }
  }
  for (auto& k : room_keep_outs()) req.keep_outs.push_back(std::move(k));
  req.ground = flight_floor();
  for (std::size_t i : members) {
    const auto k = std::find(members_.begin(), members_.end(), i);
    if (k != members_.end() && (transition_active_ || !slots_.empty())) {
      // Where the plan it is on puts it at t_start (later than now for a plan off the tick).
      req.from.push_back(member_slot(static_cast<std::size_t>(k - members_.begin()), t));
    } else {
      req.from.push_back(slot_state_from_world(vc, drones_[i].reference));
    }
  }
  req.vc_at = [c = clock_](double tt) { return c.state(tt); };
  job.limits = config_.mission.transition;
  if (kind == ReshapeKind::assembly) {
    // The setup phase is not urgent: no faster than the VC itself may move.
    job.limits.max_relative_speed =
        std::min(job.limits.max_relative_speed, config_.trajectory.limits.max_speed);
    job.limits.max_relative_accel =
        std::min(job.limits.max_relative_accel, config_.trajectory.limits.max_accel);
  }
  if (kind == ReshapeKind::in_flight) {
    // A reshape in flight that needs longer than this is worse than holding the slots and
    // reshaping once the keep-out is gone; it also bounds the planner's work.
    job.limits.max_duration = std::min(job.limits.max_duration, kMaxReshape_s);
    // Getting out of a lost drone's way is evasion, not comfort: the drone's own limits.
    const bool evading = std::any_of(req.keep_outs.begin(), req.keep_outs.end(),
                                     [](const formation::KeepOut& k) { return k.drifts(); });
    if (evading) {
      job.request.best_effort = true;
      // Checked every 10 ms, not 5: at 3 m/s the slots move 3 cm between checks, within the
      // keep-out's 0.1 m over d_min; the drift's checks cost most of the planning.
      job.limits.check_step = std::max(job.limits.check_step, 0.01);
      job.limits.max_relative_speed = std::max(job.limits.max_relative_speed, kEvadeSpeed);
      job.limits.max_relative_accel = std::max(job.limits.max_relative_accel, kEvadeAccel);
    }
  }
  job.shape = shape;
  job.formation_limits = config_.formation.limits;
  // A polygon may come out rotated: around a keep-out, the rotation whose transition is
  // shortest (often one that keeps the survivors clear of the lost drone without a detour)
  // beats the fixed orientation with a lengthened plan. Other shapes keep their orientation
  // to the path (a line abreast must not become a column).
  job.phases = {0.0};
  if (shape.kind == formation::ShapeKind::polygon && !req.keep_outs.empty() && members.size() > 1) {
    const double sector = 2.0 * formation::kPi / static_cast<double>(members.size());
    // Around a drift the plan is needed fast (the drift moves on while it is made, and each
    // rotation is checked against it densely): four rotations.
    const bool drift = job.request.best_effort;
    const int candidates = members.size() <= 16 && !drift ? kPhaseCandidates : 4;
    for (int k = 1; k < candidates; ++k) job.phases.push_back(sector * k / candidates);
  }
  return job;
}

void Mission::install(double t, std::vector<std::size_t> members, formation::Transition transition,
                      std::string_view why, double planning_s) {
  transition_ = std::move(transition);
  transition_active_ = true;
  landing_plan_.reset();  // a reshape replaced the landing's transfer: planned again after it
  set_members(std::move(members));
  slots_.clear();
  for (const auto& sl : transition_.targets()) slots_.push_back(SlotState::at_rest(sl));
  char planned[48];
  std::snprintf(planned, sizeof planned, ", planned in %.1f ms", planning_s * 1e3);
  event(t, "reshape_started", "",
        std::string(why) + ": " + std::to_string(members_.size()) + " drones, " +
            std::string(formation::to_string(transition_.strategy())) + planned,
        transition_.duration());
  if (!transition_.keeps_clear()) {
    // A drift reached the formation before any plan could begin: this one gets out of its
    // way the fastest the drones can, but its worst case is inside it.
    event(t, "reshape_evasive", "",
          "no plan keeps clear of the lost drone's reach; the evasion comes within " +
              seconds(-transition_.min_keep_out_clearance()) + " m of its worst case",
          transition_.min_keep_out_clearance());
  }
  recheck_solo_descents(t);
}

void Mission::set_members(std::vector<std::size_t> members) {
  members_ = std::move(members);
  slot_of_.resize(members_.size());
  for (std::size_t k = 0; k < slot_of_.size(); ++k) slot_of_[k] = k;
}

void Mission::request_reshape(double t, std::vector<formation::KeepOut> keep_outs, std::string why,
                              bool last_try, double retry_at, double ahead) {
  pending_landing_.reset();  // the members change: a landing is planned again after this
  PendingReshape p;
  // Begin after the last tick and the request, and after the time this machine's plans
  // have been taking.
  const double learned = std::min(kMaxPlanAhead_s, kPlanAheadMargin * planning_s_);
  const double t_start = std::max(t, last_tick_t_) + std::max(ahead, learned);
  p.job = make_job(t_start, members_, shape_, std::move(keep_outs), ReshapeKind::in_flight);
  p.job.id = next_job_id_++;
  p.members = members_;
  p.why = std::move(why);
  p.last_try = last_try;
  p.retry_at = retry_at;
  if (pending_) drop_brace(*pending_);  // replaced before it began
  pending_ = std::move(p);
}

void Mission::drop_brace(const PendingReshape& p) {
  if (p.brace_for && braced_for_ == p.brace_for) braced_for_.reset();
}

void Mission::refresh_pending(double t) {
  if (!pending_) return;
  if (pending_->brace_for) {
    // Planned for the members as they were: a step aside made stale is not made.
    drop_brace(*pending_);
    pending_.reset();
    return;
  }
  PendingReshape p = std::move(*pending_);
  pending_.reset();
  request_reshape(t, {}, std::move(p.why), p.last_try, p.retry_at);
}

std::optional<ReshapeJob> Mission::take_reshape_job() {
  if (pending_landing_ && !pending_landing_->taken && !pending_landing_->outcome) {
    pending_landing_->taken = true;
    return pending_landing_->job;
  }
  if (!pending_ || pending_->taken || pending_->outcome) return std::nullopt;
  pending_->taken = true;
  return pending_->job;
}

void Mission::reshape_planned(double t, ReshapeOutcome outcome) {
  if (pending_landing_ && outcome.id == pending_landing_->job.id) {
    pending_landing_->outcome = std::move(outcome);
    advance_pending_landing(t);
    return;
  }
  if (!pending_ || outcome.id != pending_->job.id) return;  // superseded
  pending_->outcome = std::move(outcome);
  if (t >= pending_->job.t_start) apply_pending(t);
}

void Mission::apply_pending(double t) {
  PendingReshape p = std::move(*pending_);
  pending_.reset();
  if (!formation_phase() || descending_ || p.members != members_) {
    drop_brace(p);
    return;
  }
  ReshapeOutcome& o = *p.outcome;
  const double late = t - p.job.t_start;
  if (plans_off_tick_) planning_s_ = std::max(o.planning_s, 0.8 * planning_s_);
  if (p.brace_for) {
    // A step aside that comes too late, or cannot be made, is dropped: the members stay on
    // their plan, and a loss reshapes from there.
    if (!o.plan || late > kLatePlanAccept_s) {
      drop_brace(p);
      event(t, "reshape_failed", drones_[*p.brace_for].name,
            "brace: " + (o.plan ? "the plan came " + seconds(late) + " s after its start"
                                : o.plan.error()));
      return;
    }
    event(t, "brace", drones_[*p.brace_for].name,
          "link degraded: the drones in its way step aside in case it is lost (" +
              std::string(formation::to_string(o.plan->strategy())) + ")");
    install(t, std::move(p.members), std::move(*o.plan), "brace", o.planning_s);
    return;
  }
  if (!o.plan) {
    event(t, "reshape_failed", "", p.why + ": " + o.plan.error());
    if (p.last_try) {
      abandon_formation(t, "no reshape: " + o.plan.error());
      return;
    }
    // No safe plan around the keep-out now. The others are clear of each other on the
    // plan they are on: they go on along it (a hole where the lost drone was) and reshape
    // once the lost drone is down and its keep-out gone.
    pending_reshape_at_ = std::max(p.retry_at, t);
    event(t, "reshape_deferred", "",
          "holding slots until t = " + seconds(pending_reshape_at_) + ": " + o.plan.error());
    return;
  }
  if (late > kLatePlanAccept_s) {
    // The members went on along their old plan meanwhile: plan again from where that puts
    // them, further ahead by what this plan took.
    event(t, "reshape_replanned", "",
          p.why + ": the plan came " + seconds(late) + " s after its start (planning took " +
              seconds(o.planning_s) + " s)");
    request_reshape(t, {}, std::move(p.why), p.last_try, p.retry_at,
                    std::max(kPlanAhead_s, 2.0 * o.planning_s));
    return;
  }
  install(t, std::move(p.members), std::move(*o.plan), p.why, o.planning_s);
}

void Mission::remove_member(double t, std::size_t drone, std::optional<formation::KeepOut> keep_out,
                            std::string_view why) {
  const auto k = std::find(members_.begin(), members_.end(), drone);
  if (k == members_.end()) return;
  // The others go on along the plan they are on (it keeps them clear of each other) until
  // the reshape, planned off the tick, begins.
  const auto index = k - members_.begin();
  members_.erase(k);
  slot_of_.erase(slot_of_.begin() + index);
  event(t, "detach", drones_[drone].name, std::string(why));
  keep_out_owner_ = drone;
  if (formation_phase() && !descending_ && !members_.empty()) {
    std::vector<formation::KeepOut> kos;
    if (keep_out) kos.push_back(*keep_out);
    request_reshape(t, std::move(kos), std::string(why), false,
                    (keep_out ? keep_out->until : t) + kDeferredReshapeDelay_s);
  } else {
    pending_.reset();  // nobody left to reshape
  }
  check_min_drones(t);
}

bool Mission::brace(double t, std::size_t i) {
  // The drones make way (formation::make_way_slots) for the drift it would have if this is
  // a loss, but only for a drone the column rule puts at risk: one trailing it closer than
  // it could stop short of it once the loss is declared, not merely one beside it.
  const auto it = std::find(members_.begin(), members_.end(), i);
  if (it == members_.end() || members_.size() < 2) return false;
  const std::size_t self = static_cast<std::size_t>(it - members_.begin());
  {
    const VcState vc = clock_.state(t);
    const double speed = vc.velocity.norm();
    if (speed < 0.05) return false;
    const Vec3 ahead = vc.velocity / speed;
    const Vec3 lost_at = vc.pose() * member_slot(self, t).offset;
    bool at_risk = false;
    for (std::size_t k = 0; k < members_.size() && !at_risk; ++k) {
      at_risk = k != self &&
                formation::inside_column_rule(
                    formation::trail_of(lost_at, vc.pose() * member_slot(k, t).offset, ahead),
                    speed, config_.health.lost_after_s, config_.mission.keep_out_radius);
    }
    if (!at_risk) return false;
  }
  // Where it can be if this is a loss: heard last degraded_after_s ago.
  const double lead = config_.health.lost_after_s - config_.health.degraded_after_s;
  const formation::KeepOut drift = drift_keep_out(t + lead, i);
  // The step that starts at t0 from where the members' plan puts them then: aside
  // (make_way's places), or up over the drift (rise).
  struct Step {
    formation::TransitionRequest request;
    formation::TransitionLimits limits;
  };
  const auto step_at = [&](double t0, bool rise) -> std::optional<Step> {
    std::vector<formation::SlotState> now(members_.size());
    for (std::size_t k = 0; k < members_.size(); ++k) now[k] = member_slot(k, t0);
    formation::TransitionRequest others;
    others.t_start = t0;
    others.d_min = config_.formation.limits.d_min;
    others.vc_at = [c = clock_](double tt) { return c.state(tt); };
    // The room, which the step must not enter (margins included).
    std::vector<formation::KeepOut> room = room_keep_outs();
    others.keep_outs = room;
    others.keep_outs.push_back(drift);
    for (std::size_t k = 0; k < members_.size(); ++k) {
      if (k != self) others.from.push_back(now[k]);
    }
    const auto away = rise ? formation::rise_slots(others) : formation::make_way_slots(others);
    if (!away) return std::nullopt;
    Step s;
    formation::TransitionRequest& req = s.request;
    req.t_start = t0;
    // A margin over d_min, as make_way's: the step is sudden, and the drones track to mm.
    req.d_min = others.d_min + 0.05;
    req.keep_assignment = true;
    req.keep_outs = std::move(room);
    req.ground = flight_floor();
    req.vc_at = others.vc_at;
    req.from = now;
    std::size_t j = 0;
    for (std::size_t k = 0; k < members_.size(); ++k) {
      req.to.push_back(k == self ? formation::Slot{now[k].offset, now[k].yaw} : (*away)[j++]);
    }
    s.limits = config_.mission.transition;
    s.limits.max_relative_speed = std::max(s.limits.max_relative_speed, kEvadeSpeed);
    s.limits.max_relative_accel = std::max(s.limits.max_relative_accel, kEvadeAccel);
    s.limits.max_duration = kMaxReshape_s;
    return s;
  };
  // Member k is drone k of the plan (from member_slot(k)). A direct step is planned in the
  // tick (its check alone: direct_only) and begins at once: aside, else up (in a dense ring the
  // drones aside crowd their neighbours; over the drift only those in its way move).
  for (const bool rise : {false, true}) {
    auto now = step_at(t, rise);
    if (!now) continue;
    now->request.direct_only = true;
    auto direct = formation::plan_transition(now->request, now->limits);
    if (!direct || direct->strategy() != formation::TransitionStrategy::direct) continue;
    event(t, "brace", drones_[i].name,
          rise ? "link degraded: the drones in its way climb over it in case it is lost"
               : "link degraded: the drones in its way step aside in case it is lost");
    install(t, members_, std::move(*direct), "brace", 0.0);
    return true;
  }
  // Straight out, some would cross each other (a big grid): a staged step aside, planned
  // off the tick as a reshape is, from where their plan puts them when it begins.
  const double learned = std::min(kMaxPlanAhead_s, kPlanAheadMargin * planning_s_);
  const double t_start = std::max(t, last_tick_t_) + std::max(kPlanAhead_s, learned);
  auto later = step_at(t_start, false);
  if (!later) return false;
  PendingReshape p;
  p.job.id = next_job_id_++;
  p.job.t_start = t_start;
  p.job.request = std::move(later->request);
  p.job.limits = later->limits;
  p.job.fixed_targets = true;
  p.members = members_;
  p.why = "brace";
  p.brace_for = i;
  pending_ = std::move(p);
  return true;
}

void Mission::abandon_formation(double t, std::string_view why) {
  // No reshape keeps the members clear of a keep-out: they stop on the plan they are on (the
  // VC brakes) and land as planned, clear of the keep-outs and of each other. (Each on its
  // own, straight down, would put stacked drones onto each other.)
  pending_.reset();
  start_landing(t, why);
}

std::optional<std::string> Mission::leaves_arena(double t, const std::vector<std::size_t>& members,
                                                 const formation::Transition* transition,
                                                 const std::vector<formation::Slot>& slots,
                                                 const formation::VcTrajectory& trajectory,
                                                 double tau0) const {
  const formation::ArenaSpec& arena = config_.arena;
  // A default arena is a guess around the config's own flight: it checks that flight's plan
  // (--check-config, --dry-run), not what an operator commands later.
  if (arena.is_default) return std::nullopt;
  const double step = 1.0 / config_.stream.rate_hz;
  const auto name_of = [&](const formation::ArenaViolation& v) {
    return formation::describe(v, drones_[members[v.drone]].name, arena.margin);
  };
  if (transition) {
    const auto during = formation::first_arena_violation(
        arena, members.size(), t, transition->t_end(), step, "reshape",
        [&](std::size_t k, double tt) {
          return clock_.state(tt).pose() * transition->sample(k, tt).offset;
        });
    if (during) return name_of(*during);
  }
  if (slots.size() < members.size()) return std::nullopt;
  const auto along = formation::first_arena_violation(
      arena, members.size(), tau0, trajectory.duration(), step, "flight (trajectory time)",
      [&](std::size_t k, double tau) { return trajectory.sample(tau).pose() * slots[k].offset; });
  if (along) return name_of(*along);
  return std::nullopt;
}

void Mission::check_positions_in_arena(double t) {
  const formation::ArenaSpec& arena = config_.arena;
  if (arena.is_default) return;  // no room was given
  for (std::size_t i = 0; i < drones_.size(); ++i) {
    Drone& d = drones_[i];
    if (d.left_arena || !d.position) continue;
    if (d.role != DroneRole::member && d.role != DroneRole::solo) continue;
    formation::ArenaClearance c = formation::arena_clearance(arena, *d.position);
    // The plans keep the whole margin; a drone that has used up half of it is not following
    // them (a gust, a bad estimate, a fault). Nor is one that could not stop short of that
    // line any more: where the hard brake below would bring it to rest (0.75 v^2 / a on) is
    // checked too, so a drone that heads out fast is caught while it can still stop inside.
    if (c.clearance >= -0.5 * arena.margin && d.velocity) {
      // Down is where it goes anyway (the floor has no margin): only across and up.
      Vec3 vel = *d.velocity;
      vel.z() = std::max(vel.z(), 0.0);
      const Vec3 stop = *d.position + vel * (0.75 * vel.norm() / kEvadeAccel);
      const formation::ArenaClearance at_stop = formation::arena_clearance(arena, stop);
      if (at_stop.clearance < -0.5 * arena.margin) {
        c.clearance = at_stop.clearance;
        c.what = at_stop.what + " at its stopping point";
      }
    }
    if (c.clearance >= -0.5 * arena.margin) continue;
    d.left_arena = true;
    char depth[64];
    std::snprintf(depth, sizeof depth, ": %.3f m past ", -c.clearance);
    const std::string where = formation::format_point(*d.position) + depth + c.what + " (margin " +
                              seconds(arena.margin) + " m)";
    // Straight down from where it is, unless an obstacle is below it.
    const Vec3 ground(d.position->x(), d.position->y(), d.ground.z());
    bool column_clear = true;
    for (const auto& o : arena.obstacles) {
      const double h = d.position->z() - ground.z();
      for (double z = 0.0; z <= h + 1e-9 && column_clear; z += 0.01) {
        column_clear = formation::obstacle_distance(o, ground + Vec3(0, 0, z)) > 0.0;
      }
    }
    const bool was_member = d.role == DroneRole::member;
    d.attached = false;
    if (column_clear) {
      start_solo_descent(t, i, true, true);
      event(t, "left_arena", d.name, "landing where it is: at " + where);
    } else {
      d.role = DroneRole::stopping;
      d.stop_ticks = 0;
      d.solo.clear();
      event(t, "left_arena", d.name, "stopping its motors (an obstacle is below it): at " + where);
    }
    if (was_member) {
      remove_member(t, i,
                    column_clear ? std::nullopt
                                 : std::optional(formation::KeepOut{
                                       *d.position, config_.mission.keep_out_radius, t + 2.0}),
                    "left the arena");
    }
  }
}

void Mission::check_min_drones(double t) {
  if (!is_airborne(state_) || state_ == MissionState::landing) return;
  if (static_cast<int>(members_.size()) < config_.mission.min_drones) {
    start_landing(t, std::to_string(members_.size()) + " drones left, mission.min_drones is " +
                         std::to_string(config_.mission.min_drones));
  }
}

// ---- Solo motions ----

Reference Mission::solo_reference(const Drone& d, double t) const {
  if (d.solo.empty()) return d.reference;
  const SoloMotion* m = &d.solo.front();
  for (const auto& s : d.solo) {
    if (t >= s.t0) m = &s;
  }
  const double u = std::clamp((t - m->t0) / m->duration, 0.0, 1.0);
  const formation::Hermite5 h(u);
  Reference r;
  const Vec3 zero = Vec3::Zero();
  h.eval(m->from.position, m->from.velocity, m->from.acceleration, m->to.position, zero, zero,
         m->duration, r.position, r.velocity, r.acceleration, r.jerk);
  if (u <= 0.0 || u >= 1.0) r.jerk.setZero();  // at rest before and after the move
  const double yaw1 = m->from.yaw + formation::wrap_angle(m->to.yaw - m->from.yaw);
  double yaw_accel = 0.0;
  h.eval(m->from.yaw, m->from.yaw_rate, 0.0, yaw1, 0.0, 0.0, m->duration, r.yaw, r.yaw_rate,
         yaw_accel);
  return r;
}

// The reference the drone follows now, whatever its role (for a handover).
void Mission::start_solo_brake(double t, std::size_t i, bool hard) {
  Drone& d = drones_[i];
  Reference from = d.role == DroneRole::solo ? solo_reference(d, t) : d.reference;
  if (d.role == DroneRole::member && formation_phase()) {
    const auto k = std::find(members_.begin(), members_.end(), i);
    if (k != members_.end()) {
      from = formation::reference_for(
          clock_.state(t), member_slot(static_cast<std::size_t>(k - members_.begin()), t));
    }
  }
  if (hard && d.position) {
    // From where the drone is and how it moves, not from its reference: the reference
    // that took it out may already be further out.
    from.position = *d.position;
    from.velocity = d.velocity.value_or(from.velocity);
    from.acceleration = Vec3::Zero();
  }
  d.role = DroneRole::solo;
  d.solo.clear();
  d.planned_descent = false;
  // Hard: the quintic's peak deceleration (1.5 v / T) at the drones' own limit
  // (kEvadeAccel), for a drone that must not go on where it is heading (out of the arena):
  // it stops 0.75 v^2 / a on.
  const double duration = hard ? std::max(0.2, 1.5 * from.velocity.norm() / kEvadeAccel)
                               : brake_duration(from.velocity.norm());
  SoloMotion m;
  m.t0 = t;
  m.duration = duration;
  m.from = from;
  m.to = at_rest(from.position + from.velocity * (duration / 2.0),
                 from.yaw + from.yaw_rate * (duration / 2.0));
  d.solo.push_back(m);
  d.reference = from;
}

void Mission::start_solo_descent(double t, std::size_t i, bool from_current, bool hard_brake) {
  Drone& d = drones_[i];
  if (from_current) start_solo_brake(t, i, hard_brake);
  d.role = DroneRole::solo;
  // After what it is doing, never in the past (a finished queue ends before t).
  const double t0 = d.solo.empty() ? t : std::max(t, d.solo.back().t0 + d.solo.back().duration);
  const Reference top = d.solo.empty() ? d.reference : d.solo.back().to;
  SoloMotion m;
  m.t0 = t0;
  const double drop = top.position.z() - d.ground.z();
  m.duration = vertical_duration(drop, config_.mission.land_speed);
  m.from = top;
  m.to = at_rest({top.position.x(), top.position.y(), d.ground.z()}, top.yaw);
  d.solo.push_back(m);
}

std::optional<Vec3> Mission::predicted_position(std::size_t j, double t) const {
  const Drone& d = drones_[j];
  if (d.role == DroneRole::solo) return solo_reference(d, t).position;
  if (d.role != DroneRole::member) return std::nullopt;
  const auto k = std::find(members_.begin(), members_.end(), j);
  if (k == members_.end() || !formation_phase() || (!transition_active_ && slots_.empty())) {
    return d.reference.position;  // climbing or at rest: where it was last sent
  }
  return formation::reference_for(clock_.state(t),
                                  member_slot(static_cast<std::size_t>(k - members_.begin()), t))
      .position;
}

double Mission::brake_duration(double speed) const {
  // Brake at half the reshape acceleration: the drone leaves its neighbours gently.
  const double a = std::max(0.5, config_.mission.transition.max_relative_accel / 2.0);
  return std::max(0.5, 3.0 * speed / a);
}

std::vector<std::optional<Vec3>> Mission::predicted_grid(std::size_t i, double t,
                                                         double until) const {
  std::vector<std::optional<Vec3>> others;
  const auto samples = static_cast<std::size_t>((until - t) / kDescentSample_s) + 2;
  others.reserve(samples * drones_.size());
  for (std::size_t k = 0; k < samples; ++k) {
    const double tt = t + static_cast<double>(k) * kDescentSample_s;
    for (std::size_t j = 0; j < drones_.size(); ++j) {
      others.push_back(j == i ? std::nullopt : predicted_position(j, tt));
    }
  }
  return others;
}

double Mission::closest_approach(const std::vector<SoloMotion>& plan, double t0,
                                 const std::vector<std::optional<Vec3>>& others,
                                 const std::vector<formation::KeepOut>& keep_outs,
                                 double clearance) const {
  Drone probe;
  probe.solo = plan;
  const std::size_t n = drones_.size();
  const double t1 = plan.back().t0 + plan.back().duration;
  double closest = std::numeric_limits<double>::infinity();
  for (std::size_t k = 0; k * n < others.size(); ++k) {
    const double tt = t0 + static_cast<double>(k) * kDescentSample_s;
    if (tt > t1 + kDescentSample_s) break;
    const Vec3 p = solo_reference(probe, tt).position;
    for (std::size_t j = 0; j < n; ++j) {
      if (const auto& q = others[k * n + j]) closest = std::min(closest, (*q - p).norm());
    }
    // Inside a keep-out counts as that much closer than the clearance.
    for (const auto& ko : keep_outs) {
      if (tt < ko.until) closest = std::min(closest, ko.clearance(p, tt) + clearance);
    }
  }
  return closest;
}

void Mission::start_clear_descent(double t, std::size_t i) {
  Drone& d = drones_[i];
  d.planned_descent = true;
  const Reference now = solo_reference(d, t);
  // A drone still moving (re-planned mid-descent) first comes to rest, as a brake does.
  SoloMotion brake;
  brake.t0 = t;
  brake.from = now;
  const double speed = now.velocity.norm();
  brake.duration = speed > 1e-6 ? brake_duration(speed) : 0.0;
  brake.to = at_rest(now.position + now.velocity * (brake.duration / 2.0), now.yaw);
  const Reference here = brake.to;
  const double clearance =
      std::max(config_.mission.keep_out_radius, config_.formation.limits.d_min);
  // Up above everybody else (as a detached drone), for the plans that wait up there.
  double top_z = here.position.z();
  for (std::size_t j = 0; j < drones_.size(); ++j) {
    if (j == i) continue;
    if (const auto q = predicted_position(j, t)) top_z = std::max(top_z, q->z());
  }
  const double climb =
      top_z - here.position.z() + config_.mission.keep_out_radius + config_.formation.limits.d_min;
  const double rise_speed =
      std::max(config_.mission.takeoff_speed, config_.mission.transition.max_relative_speed);
  auto make_plan = [&](double up, double wait) {
    std::vector<SoloMotion> plan;
    Reference top = here;
    double at = t;
    if (brake.duration > 0.0) {
      plan.push_back(brake);
      at += brake.duration;
    }
    if (up > 0.0) {
      SoloMotion rise;
      rise.t0 = at;
      rise.from = top;
      rise.to = top;
      rise.to.position.z() += up;
      rise.duration = vertical_duration(up, rise_speed);
      plan.push_back(rise);
      top = rise.to;
      at += rise.duration;
    }
    if (wait > 0.0) {
      SoloMotion hold;
      hold.t0 = at;
      hold.duration = wait;
      hold.from = hold.to = top;
      plan.push_back(hold);
      at += wait;
    }
    SoloMotion down;
    down.t0 = at;
    down.from = top;
    down.to = at_rest({top.position.x(), top.position.y(), d.ground.z()}, top.yaw);
    down.duration = vertical_duration(top.position.z() - d.ground.z(), config_.mission.land_speed);
    plan.push_back(down);
    return plan;
  };
  // Straight down now, else after waiting where it is, else up out of the way first:
  // the first whose whole motion keeps clear of every other drone on its plan.
  std::vector<std::vector<SoloMotion>> candidates;
  double horizon = 0.0;
  for (const double up : {0.0, climb}) {
    for (const double wait : kDescentWaits_s) {
      candidates.push_back(make_plan(up, wait));
      horizon = std::max(horizon, candidates.back().back().t0 + candidates.back().back().duration);
    }
  }
  // Where everybody else will be, once, on the samples every candidate is checked at.
  const auto others = predicted_grid(i, t, horizon);
  // Neighbourhoods still avoided (lost drones, falling or fallen), but not its own.
  std::vector<formation::KeepOut> avoid;
  for (const auto& k : keep_outs_) {
    if (k.owner != i && k.keep_out.until > t) avoid.push_back(k.keep_out);
  }
  std::vector<SoloMotion> chosen;
  double chosen_closest = -1.0;
  bool clear = false;
  for (auto& plan : candidates) {
    const double closest = closest_approach(plan, t, others, avoid, clearance);
    if (closest > chosen_closest) {
      chosen = std::move(plan);
      chosen_closest = closest;
    }
    if (closest >= clearance) {
      clear = true;
      break;
    }
  }
  d.solo = std::move(chosen);
  d.reference = now;
  const bool straight = d.solo.back().t0 <= t + brake.duration + 1e-9;
  if (clear && straight) return;  // straight down (after coming to rest)
  const double waited = d.solo.back().t0 - t;
  const std::string how = (d.solo.front().to.position.z() > here.position.z() + 1e-9
                               ? "up " + seconds(climb) + " m, then "
                               : std::string()) +
                          "down after " + seconds(waited) + " s";
  if (clear) {
    event(t, "descent_waiting", d.name, "the formation is in the way of its descent: " + how);
  } else {
    event(t, "descent_unsafe", d.name,
          "no way down keeps " + seconds(clearance) + " m from the others; the best (" + how +
              ") comes within " + seconds(chosen_closest) + " m");
  }
}

void Mission::start_landing(double t, std::string_view why) {
  if (state_ == MissionState::landing) return;
  const bool in_formation = formation_phase();
  set_state(t, MissionState::landing, std::string(why));
  landing_plan_.reset();
  pending_landing_.reset();
  landing_mode_ = config_.mission.landing;
  landing_group_.clear();
  landing_retry_at_ = -1.0;
  landing_unsafe_.clear();
  for (std::size_t i = 0; i < drones_.size(); ++i) {
    // One already on its way down (planned clear of the formation) goes on with it.
    const Drone& d = drones_[i];
    const bool landing_already =
        !d.solo.empty() && d.solo.back().to.position.z() <= d.ground.z() + 1e-9;
    if (d.role == DroneRole::solo && !landing_already) start_solo_descent(t, i, true);
  }
  if (in_formation) {
    // The formation brakes rigidly along the VC's path first, then every drone descends.
    // A reshape asked for (a loss just now, below min_drones) still runs, planned for the
    // braking VC: the survivors keep clear of the lost drone while they stop.
    descending_ = false;
    clock_.ramp_to(t, 0.0);
    refresh_pending(t);
  } else {
    pending_.reset();
    begin_descent_of_members(t);
  }
  recheck_solo_descents(t);  // the others' motion changed under them
}

void Mission::recheck_solo_descents(double t) {
  const double clearance =
      std::max(config_.mission.keep_out_radius, config_.formation.limits.d_min);
  for (std::size_t i = 0; i < drones_.size(); ++i) {
    Drone& d = drones_[i];
    if (d.role != DroneRole::solo || !d.planned_descent || d.solo.empty()) continue;
    const SoloMotion& last = d.solo.back();
    if (t >= last.t0 + last.duration) continue;
    // Its remaining motion against the others' new plans, on the same grid as its choice.
    const auto others = predicted_grid(i, t, last.t0 + last.duration);
    if (closest_approach(d.solo, t, others, {}, clearance) < clearance) {
      start_clear_descent(t, i);
    }
  }
}

std::vector<formation::KeepOut> Mission::ground_keep_outs() const {
  std::vector<formation::KeepOut> out;
  const double d_min = config_.formation.limits.d_min;
  const double radius = config_.mission.keep_out_radius;
  for (const Drone& d : drones_) {
    const Vec3 where = d.position.value_or(d.reference.position);
    switch (d.role) {
      case DroneRole::absent:   // not heard, but maybe on the ground where it was put
      case DroneRole::refused:  // on the ground, never flown
      case DroneRole::ground:
      case DroneRole::stopping:
        // A drone on the ground: another may not land on it or pass within d_min of it.
        out.push_back(formation::KeepOut{where, d_min, std::numeric_limits<double>::infinity()});
        break;
      case DroneRole::lost:
      case DroneRole::estopped: {
        // It has fallen, or falls, from where it was last known, drifting on the way: a
        // lost drone's firmware flies its last setpoint for 0.5 s, levels it and stops the
        // motors at 2 s (docs/mock-radio.md); an e-stopped one falls at once. Everywhere its
        // last speed can carry it meanwhile, down to the ground, for good.
        const Vec3 v(d.reference.velocity.x(), d.reference.velocity.y(), 0.0);
        const Vec3 far = where + v * (d.role == DroneRole::lost ? kLostDrift_s : kFallDrift_s);
        const double ground = std::min(where.z(), d.ground.z());
        // The air it can fall through matters until it is down (d.down_by); the ground under
        // its way for good. (For good everywhere, a drone the reshape left inside the curtain
        // could never plan a way out of it, and hovered there.)
        const int along = static_cast<int>(std::ceil((far - where).norm() / radius));
        const int down = static_cast<int>(std::ceil((where.z() - ground) / radius));
        for (int a = 0; a <= along; ++a) {
          const double u = along == 0 ? 0.0 : static_cast<double>(a) / along;
          for (int b = 0; b <= down; ++b) {
            Vec3 c = where + u * (far - where);
            c.z() += (down == 0 ? 0.0 : static_cast<double>(b) / down) * (ground - where.z());
            const double until = b == down ? std::numeric_limits<double>::infinity() : d.down_by;
            out.push_back(formation::KeepOut{c, radius, until});
          }
        }
        break;
      }
      case DroneRole::member:
      case DroneRole::solo:  // flying: the reshape's keep-outs cover its way (make_job)
        break;
    }
  }
  return out;
}

void Mission::plan_members_landing(double t) {
  if (members_.empty()) {
    begin_descent_of_members(t);
    return;
  }
  // Off the tick it begins later than the slowest recent plan took (the members hover at
  // rest until then); on the simulated clock at once.
  if (plans_off_tick_) {
    t += std::min(kMaxLandingPlanAhead_s,
                  std::max(kLandingPlanAhead_s, kPlanAheadMargin * landing_planning_s_));
  }
  // Where the members are and what they keep clear of, as for a reshape (lost drones' keep-
  // outs, the ways of drones flying on their own), with the setup phase's gentle limits.
  const ReshapeJob job = make_job(t, members_, shape_, {}, ReshapeKind::assembly);
  formation::LandingRequest req;
  req.vc = clock_.state(t);
  req.from = job.request.from;
  req.mode = landing_mode_;
  for (std::size_t i : members_) {
    const Drone& d = drones_[i];
    const auto& pad = config_.drones[i].landing_pad;
    req.pads.push_back(config_.mission.landing == formation::LandingMode::pads && pad ? *pad
                                                                                      : d.initial);
    req.ground_z.push_back(d.ground.z());
  }
  req.approach_height = config_.mission.takeoff_height;
  req.land_speed = config_.mission.land_speed;
  req.d_min = config_.formation.limits.d_min;
  req.keep_outs = job.request.keep_outs;
  for (const auto& k : ground_keep_outs()) req.keep_outs.push_back(k);
  req.t_start = t;
  req.limits = job.limits;
  // Planned as a job (off the tick in real time): it begins later, the members holding at
  // rest meanwhile; on the simulated clock now, in this tick.
  PendingLanding p;
  p.job.id = next_job_id_++;
  p.job.t_start = t;
  p.job.landing = std::move(req);
  p.members = members_;
  pending_landing_ = std::move(p);
}

void Mission::advance_pending_landing(double t) {
  PendingLanding& p = *pending_landing_;
  if (t < p.job.t_start - 1e-9) return;
  if (!p.outcome) {
    if (p.taken) return;              // on the worker: the members hold until it is back
    p.outcome = plan_reshape(p.job);  // nobody took it: planned here
  }
  PendingLanding done = std::move(p);
  pending_landing_.reset();
  if (state_ != MissionState::landing || done.members != members_ || descending_) return;
  const ReshapeOutcome& o = *done.outcome;
  if (plans_off_tick_) landing_planning_s_ = std::max(o.planning_s, 0.8 * landing_planning_s_);
  const double late = t - done.job.t_start;
  if (late > kLatePlanAccept_s) {
    // Its transfer began while the members held: planned again, further ahead.
    event(t, "landing_replanned", "",
          "the plan came " + seconds(late) + " s after its start (planning took " +
              seconds(o.planning_s) + " s)");
    return;
  }
  install_landing(t, *o.landing_plan);
}

void Mission::install_landing(double t, Result<formation::LandingPlan> plan) {
  // The planner counts the members 0, 1, ...: which drones those are.
  std::string legend = " (";
  for (std::size_t k = 0; k < members_.size(); ++k) {
    legend += (k == 0 ? "drone " : ", ") + std::to_string(k) + ": " + drones_[members_[k]].name;
  }
  legend += ")";
  if (!plan) {
    // Holding where it is keeps them clear of each other; a keep-out may expire, a drone be
    // landed by hand.
    landing_retry_at_ = t + kLandingRetry_s;
    if (plan.error() != landing_unsafe_) {
      landing_unsafe_ = plan.error();
      event(t, "landing_unsafe", "",
            plan.error() + "; holding in formation, planning again every " +
                seconds(kLandingRetry_s) + " s" + legend);
    }
    return;
  }
  landing_unsafe_.clear();
  if (!plan->notes().empty()) {
    std::string why;
    for (const auto& note : plan->notes()) why += (why.empty() ? "" : "; ") + note;
    event(t, "landing_fallback", "",
          "landing " + std::string(formation::to_string(plan->mode())) + " instead: not " + why +
              legend);
  }
  event(t, "landing_planned", "", std::to_string(members_.size()) + " drones, " + plan->summary(),
        plan->duration());
  landing_members_ = members_;
  landing_mode_ = plan->mode();
  landing_plan_ = std::move(*plan);
  if (!landing_plan_->has_transfer()) {
    begin_descent_of_members(t);
    return;
  }
  // The transfer runs as the members' transition, the VC at rest; then begin_descent.
  transition_ = landing_plan_->transfer();
  transition_active_ = true;
  set_members(std::vector<std::size_t>(members_));
  slots_.clear();
  for (const auto& sl : transition_.targets()) slots_.push_back(SlotState::at_rest(sl));
  recheck_solo_descents(t);
}

void Mission::begin_descent_of_members(double t) {
  const auto members = members_;
  const bool planned = landing_plan_.has_value() && state_ == MissionState::landing &&
                       !descending_ && landing_members_ == members_;
  std::vector<std::size_t> holding;  // members a later plan lands
  std::vector<SlotState> holding_slots;
  if (planned) {
    // Above its pad (or where it is, in place): the plan's descent, every drone it lands at
    // once; the pads are d_min apart horizontally, so no two descents come closer than that.
    landing_group_.clear();
    for (std::size_t k = 0; k < members.size(); ++k) {
      Drone& d = drones_[members[k]];
      const std::size_t index = slot_of_[k];
      d.reference = formation::reference_for(clock_.state(t), member_slot(k, t));
      if (!landing_plan_->lands()[index]) {
        holding.push_back(members[k]);
        holding_slots.push_back(member_slot(k, t));
        continue;
      }
      const formation::LandingDescent& plan = landing_plan_->descents()[index];
      d.role = DroneRole::solo;
      d.solo.clear();
      d.planned_descent = false;
      SoloMotion down;
      down.t0 = t;
      down.duration = plan.duration;
      down.from = at_rest(d.reference.position, d.reference.yaw);
      down.to = at_rest(plan.pad, d.reference.yaw);
      d.solo.push_back(down);
      d.ground = plan.pad;  // where it will be on the ground
      landing_group_.push_back(members[k]);
    }
  } else {
    // Not in formation (taking off, hovering): straight down where each took off, those
    // still climbing after a brake; a drone above another waits until that one is down.
    auto order = members;
    std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
      return drones_[a].reference.position.z() < drones_[b].reference.position.z();
    });
    const double clearance = config_.formation.limits.d_min + 0.05;
    std::vector<std::pair<std::size_t, double>> landed_at;  // drone, end of its descent
    for (std::size_t i : order) {
      Drone& d = drones_[i];
      const bool moving = d.reference.velocity.norm() > 1e-3;
      d.role = DroneRole::solo;
      d.solo.clear();
      double wait_until = t;
      for (const auto& [j, end] : landed_at) {
        const Vec3 dp = d.reference.position - drones_[j].reference.position;
        if (dp.z() > 1e-6 && dp.head<2>().norm() < clearance) {
          wait_until = std::max(wait_until, end);
        }
      }
      if (moving) {
        start_solo_brake(t, i);
      } else if (wait_until > t) {
        SoloMotion hold;
        hold.t0 = t;
        hold.duration = wait_until - t;
        hold.from = hold.to = at_rest(d.reference.position, d.reference.yaw);
        d.solo.push_back(hold);
      }
      start_solo_descent(t, i, false);
      landed_at.emplace_back(i, d.solo.back().t0 + d.solo.back().duration);
    }
  }
  set_members(std::move(holding));
  pending_.reset();
  transition_active_ = false;
  slots_ = std::move(holding_slots);
  descending_ = members_.empty();
  landing_plan_.reset();
  recheck_solo_descents(t);
}

// ---- The tick ----

void Mission::tick(double t, std::span<DroneOutput> out) {
  last_tick_t_ = std::max(last_tick_t_, t);
  if (is_airborne(state_)) check_positions_in_arena(t);
  // Phases that end by time.
  if (transition_active_ && t >= transition_.t_end()) {
    transition_active_ = false;
    if (!landing_plan_) {  // the landing's transfer is not a reshape
      event(t, "reshape_completed", "", std::to_string(members_.size()) + " drones in formation",
            transition_.duration());
    }
    if (state_ == MissionState::assembling) set_state(t, MissionState::holding, "assembled");
  }
  if (pending_reshape_at_ >= 0.0 && t >= pending_reshape_at_) {
    pending_reshape_at_ = -1.0;
    if (formation_phase() && state_ != MissionState::landing && !members_.empty()) {
      request_reshape(t, {}, "deferred reshape", true, -1.0);
    }
  }
  if (pending_ && t >= pending_->job.t_start) {
    // Nobody took it to plan elsewhere: plan it now (simulated clock, tests).
    if (!pending_->taken && !pending_->outcome) pending_->outcome = plan_reshape(pending_->job);
    if (pending_->outcome) apply_pending(t);
  }
  switch (state_) {
    case MissionState::taking_off:
      if (t >= takeoff_t0_ + takeoff_duration_) set_state(t, MissionState::hovering);
      break;
    case MissionState::flying:
      if (clock_.finished(t)) {
        event(t, "trajectory_done", "", "the VC reached the end of its trajectory");
        set_state(t, MissionState::holding, "trajectory finished");
      }
      break;
    case MissionState::landing:
      if (!pending_landing_ && !descending_ && clock_.at_rest(t) && !reshaping(t)) {
        const bool group_down =
            std::none_of(landing_group_.begin(), landing_group_.end(),
                         [&](std::size_t i) { return drones_[i].role == DroneRole::solo; });
        if (landing_plan_ && landing_members_ == members_) {
          begin_descent_of_members(t);  // the transfer is over: down
        } else if (!group_down) {
          // The last plan's drones still descend: the next plan counts them on the ground.
        } else if (landing_plan_ || t >= landing_retry_at_) {
          // Not planned yet, a member left during the transfer, or the last try found none.
          landing_plan_.reset();
          plan_members_landing(t);
        }
      }
      if (pending_landing_) advance_pending_landing(t);
      break;
    default:
      break;
  }

  // Formation members' references, the VC's rotation once per tick.
  if (formation_phase() && !members_.empty()) {
    const VcState vc = clock_.state(t);
    scratch_slots_.resize(members_.size());
    scratch_refs_.resize(members_.size());
    for (std::size_t k = 0; k < members_.size(); ++k) scratch_slots_[k] = member_slot(k, t);
    formation::compute_references(vc, scratch_slots_, scratch_refs_);
    for (std::size_t k = 0; k < members_.size(); ++k)
      drones_[members_[k]].reference = scratch_refs_[k];
  } else if ((state_ == MissionState::taking_off || state_ == MissionState::hovering)) {
    const double h = config_.mission.takeoff_height;
    for (std::size_t i : members_) {
      Drone& d = drones_[i];
      Reference r = at_rest(d.ground, d.initial_yaw);
      const double u = std::clamp((t - takeoff_t0_) / takeoff_duration_, 0.0, 1.0);
      double z = 0.0, vz = 0.0, az = 0.0, jz = 0.0;
      formation::Hermite5(u).eval(d.ground.z(), 0.0, 0.0, d.ground.z() + h, 0.0, 0.0,
                                  takeoff_duration_, z, vz, az, jz);
      r.position.z() = z;
      r.velocity.z() = vz;
      r.acceleration.z() = az;
      r.jerk.z() = u > 0.0 && u < 1.0 ? jz : 0.0;
      d.reference = r;
    }
  }

  for (std::size_t i = 0; i < drones_.size(); ++i) {
    Drone& d = drones_[i];
    DroneOutput& o = out[i];
    o.kind = DroneOutput::Kind::none;
    o.reference = d.reference;  // where it should be, for the record even when nothing is sent
    switch (d.role) {
      case DroneRole::member:
        o.kind = DroneOutput::Kind::setpoint;
        o.reference = d.reference;
        break;
      case DroneRole::solo: {
        d.reference = solo_reference(d, t);
        o.kind = DroneOutput::Kind::setpoint;
        o.reference = d.reference;
        if (!d.solo.empty()) {
          const SoloMotion& last = d.solo.back();
          const bool on_ground = last.to.position.z() <= d.ground.z() + 1e-9;
          if (on_ground && t >= last.t0 + last.duration) {
            d.role = DroneRole::stopping;
            d.stop_ticks = 0;
            d.solo.clear();
            event(t, "landed", d.name);
          }
        }
        break;
      }
      case DroneRole::stopping:
        o.kind = DroneOutput::Kind::stop;
        if (++d.stop_ticks >= kStopTicks) d.role = DroneRole::ground;
        break;
      case DroneRole::estopped:
        o.kind = DroneOutput::Kind::estop;
        break;
      default:
        break;
    }
  }

  if (state_ == MissionState::landing && descending_ && airborne_count() == 0) {
    set_state(t, MissionState::landed);
  }
}

}  // namespace flockd::daemon
