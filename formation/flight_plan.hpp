#pragma once
// A whole flight planned ahead, as the dry-run planner flies it: take off vertically,
// assemble into the formation around the VC's start pose (the paper's setup phase), fly the
// VC trajectory with the formation rigid, land (plan_landing: every drone to a pad of its
// own, d_min checked all the way down). Every drone's reference with feed-forward at any t.
//
// plan_landing is also the daemon's landing (daemon/mission.cpp): the dry run and the
// mission land the same way.

#include <algorithm>
#include <functional>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "base/result.hpp"
#include "formation/arena.hpp"
#include "formation/formation_shape.hpp"
#include "formation/references.hpp"
#include "formation/transition.hpp"
#include "formation/vc_trajectory.hpp"

namespace flockd::formation {

enum class FlightPhase { takeoff, assemble, fly, land, done };
std::string_view to_string(FlightPhase p);

// Where every drone lands (mission.landing).
//   home      its initial position (the default)
//   in_place  straight down from where it is, when every pair of drones is at least d_min
//             apart horizontally; else home
//   pads      a pad of its own, given per drone
enum class LandingMode { home, in_place, pads };
std::string_view to_string(LandingMode m);
std::optional<LandingMode> landing_mode_from_string(std::string_view s);

// Everything a landing is planned from. The VC is at rest (the formation has braked) and
// stays where it is; the drones leave their slots for their pads.
struct LandingRequest {
  VcState vc;                   // at rest
  std::vector<SlotState> from;  // per drone, its slot state at t_start (VC frame)
  LandingMode mode = LandingMode::home;
  // Per drone: its pad, for home and pads (in_place falls back to these); world frame.
  std::vector<Vec3> pads;
  // Per drone: the ground under it, for in_place (empty: the pads' z).
  std::vector<double> ground_z;
  double approach_height = 1.0;  // m above a pad, where a drone's vertical descent begins
  double land_speed = 0.4;       // peak vertical speed of a descent (m/s)
  double d_min = 0.5;
  // World frame: drones on the ground, falling or flying on their own, which every landing
  // drone keeps out of (their whole way: transfer and descent).
  std::vector<KeepOut> keep_outs;
  double t_start = 0.0;
  TransitionLimits limits;  // the transfer's; max_duration is raised to what one drone at a
                            // time would need, a landing has no better alternative
};

// One drone's vertical descent from above its pad to the pad, rest to rest.
struct LandingDescent {
  double t0 = 0.0, duration = 0.0;
  Vec3 top = Vec3::Zero();  // where it begins: approach_height above the pad (in_place: where
                            // the drone is)
  Vec3 pad = Vec3::Zero();
  double yaw = 0.0;
};

// A transfer (a transition in the VC frame, the VC at rest) from the slots to the points
// above the pads, planned with the reshape's dense d_min and keep-out checks, then the
// vertical descents, all at once: the pads are at least d_min apart horizontally, so two
// descents never come closer than their pads are. The transfer, the first that is safe:
//   at once     straight to approach_height above the pads (or the transition's vertically
//               staged or one-at-a-time plans)
//   level       each drone at its own height (layers stay apart; lifted as one over every
//               keep-out first, if any), across to above its pad; down from there
//   the lowest layer first: only its drones go (as "at once"), the others hold still; a
//               later plan, from where they are, lands them (lands() says who lands)
class LandingPlan {
 public:
  LandingMode mode() const { return mode_; }  // the one flown (after a fallback: not the asked)
  // Why the mode asked for was not flown; empty when it was.
  const std::vector<std::string>& notes() const { return notes_; }
  bool has_transfer() const { return has_transfer_; }
  // Per drone: it descends in this plan; the others hold where the transfer leaves them
  // (the lowest layer first: a later plan, from there, lands them).
  const std::vector<bool>& lands() const { return lands_; }
  bool complete() const {
    return std::all_of(lands_.begin(), lands_.end(), [](bool b) { return b; });
  }
  const Transition& transfer() const { return transfer_; }  // VC frame
  const VcState& vc() const { return vc_; }
  const std::vector<LandingDescent>& descents() const { return descents_; }  // per drone
  double t_start() const { return t_start_; }
  double t_descent() const { return t_descent_; }  // the transfer's end, the descents' start
  double t_end() const { return t_end_; }
  double duration() const { return t_end_ - t_start_; }
  // The closest two drones come over the landing, on the ground included.
  double min_separation() const { return min_separation_; }
  // One line: mode, transfer strategy and durations.
  std::string summary() const;

  // Drone i's reference at t (clamped to the landing). Allocates nothing.
  Reference sample(std::size_t drone, double t) const;

 private:
  friend Result<LandingPlan> plan_landing(const LandingRequest&);
  LandingMode mode_ = LandingMode::home;
  std::vector<std::string> notes_;
  std::string how_;  // at once (empty), level, over the keep-outs, the lowest layer first
  std::vector<bool> lands_;
  bool has_transfer_ = false;
  Transition transfer_;
  VcState vc_;
  std::vector<LandingDescent> descents_;
  double t_start_ = 0.0, t_descent_ = 0.0, t_end_ = 0.0;
  double min_separation_ = 0.0;
};

// The landing in the mode asked for, else the next safe one (in_place -> home; home or
// pads -> in_place), the fallback's reason in notes(). The error says why none is safe
// (the pair and the distance, or the keep-out). Plan again, from where it leaves the
// others, while a plan is not complete().
Result<LandingPlan> plan_landing(const LandingRequest& request);

struct FlightPlanSpec {
  std::vector<Vec3> initial_positions;  // one per drone, on the ground
  std::vector<double> initial_yaws;     // rad, one per drone (empty: all 0)
  ShapeSpec shape;
  FormationLimits limits;
  TrajectorySpec trajectory;
  TransitionLimits transition;
  double takeoff_height = 1.0;  // m above the initial position
  double takeoff_speed = 0.5;   // peak vertical speed (m/s)
  double land_speed = 0.4;      // peak vertical speed (m/s)
  LandingMode landing = LandingMode::home;
  std::vector<Vec3> landing_pads;  // per drone, for LandingMode::pads
  // The arena's obstacles (KeepOut::around) and its walls (KeepOut::outside): the assembly
  // and the landing keep out of them.
  std::vector<KeepOut> obstacles;
};

class FlightPlan {
 public:
  static Result<FlightPlan> build(const FlightPlanSpec& spec);

  std::size_t drones() const { return initial_.size(); }
  double t_assemble() const { return t_assemble_; }
  double t_fly() const { return t_fly_; }
  double t_land() const { return t_land_; }
  double duration() const { return t_end_; }
  FlightPhase phase_at(double t) const;

  // The VC: at its start pose until the flight begins, at its end pose after.
  VcState vc_at(double t) const;
  // out.size() == drones(). Allocates nothing.
  void sample(double t, std::span<Reference> out) const;

  const VcTrajectory& trajectory() const { return trajectory_; }
  const Transition& assembly() const { return assembly_; }
  const std::vector<Slot>& slots() const { return slots_; }  // per drone, after assignment
  // The landing: one plan, or several when one lands only some drones (the lowest layer
  // first), each from where the last left the others.
  const std::vector<LandingPlan>& landings() const { return landings_; }
  std::string landing_summary() const;

 private:
  std::vector<Vec3> initial_;
  std::vector<double> initial_yaw_;
  double takeoff_height_ = 1.0;
  double t_assemble_ = 0.0, t_fly_ = 0.0, t_land_ = 0.0, t_end_ = 0.0;
  VcTrajectory trajectory_ = VcTrajectory::stationary(Vec3::Zero(), 0.0);
  Transition assembly_;
  std::vector<Slot> slots_;
  std::vector<SlotState> slot_states_;  // slots_ at rest, for compute_references
  std::vector<LandingPlan> landings_;
  std::vector<std::vector<int>> landing_index_;  // per plan: drone -> its index there, or -1
  std::vector<Vec3> pad_;                        // per drone: where it landed
  std::vector<double> pad_yaw_;
};

// Peak figures and the closest approach of a plan, sampled every `step` seconds.
struct FlightPlanReport {
  std::vector<double> peak_speed, peak_accel;  // per drone
  double min_separation = 0.0;
  int min_pair_i = -1, min_pair_j = -1;
  double min_separation_t = 0.0;
  double min_initial_separation = 0.0;  // on the ground, before take-off
  bool feasible = false;
  std::string reason;  // why not, when not feasible
};

FlightPlanReport analyse(const FlightPlan& plan, double d_min, double step);

// A drone close behind another along the flight (a column, a grid's rows): when the one
// ahead is lost, its last setpoint holds it while the one behind flies on for the
// detection time (health.lost_after_s) before it can turn away, so it must trail by more
// than speed x detect_s + keep_out_radius, or be offset sideways by keep_out_radius or more.
// The pair with the least margin over the flight phase (sampled every `step`), or nullopt.
struct ColumnExposure {
  std::size_t leader = 0, follower = 0;
  double t = 0.0;        // s, plan time
  double speed = 0.0;    // the follower's, m/s
  double gap = 0.0;      // along its velocity, m
  double lateral = 0.0;  // across it, m
  double needed = 0.0;   // speed x detect_s + keep_out_radius, m
};
std::optional<ColumnExposure> column_exposure(const FlightPlan& plan, double detect_s,
                                              double keep_out_radius, double step);

// How far `follower` trails `leader` along the unit direction `ahead` (gap > 0: behind it)
// and how far it is aside; the column rule's test for one pair: inside it when
// 0 < gap < speed x detect_s + keep_out_radius and lateral < keep_out_radius.
struct Trail {
  double gap = 0.0;
  double lateral = 0.0;
};
Trail trail_of(const Vec3& leader, const Vec3& follower, const Vec3& ahead);
bool inside_column_rule(const Trail& trail, double speed, double detect_s, double keep_out_radius);

// The first reference of a plan that leaves the arena (or comes within its margin of a wall,
// the ceiling or an obstacle).
struct ArenaViolation {
  std::size_t drone = 0;
  std::string phase;  // a FlightPhase, "reshape", "landing", ...
  double t = 0.0;     // s, the plan's time
  Vec3 point = Vec3::Zero();
  std::string what;    // the wall or obstacle (ArenaClearance::what)
  double depth = 0.0;  // m past the margin
};
// "cf2 in fly at t = 12.30 s at (6.80, 2.00, 1.00): 0.10 m past the wall x = 7 (margin 0.3)"
std::string describe(const ArenaViolation& v, std::string_view drone_name, double margin);

// Every `step` seconds, each drone's reference position, and every drone's end point.
std::optional<ArenaViolation> first_arena_violation(const FlightPlan& plan, const ArenaSpec& arena,
                                                    double step);
// Positions given by `position_at(drone, t)` for t in [t0, t1] every step, then t1.
std::optional<ArenaViolation> first_arena_violation(
    const ArenaSpec& arena, std::size_t drones, double t0, double t1, double step,
    std::string_view phase, const std::function<Vec3(std::size_t, double)>& position_at);

}  // namespace flockd::formation
