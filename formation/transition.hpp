#pragma once
// Transitions of the slots in the VC frame: the setup phase (from where the drones are to
// their slots while the VC waits) and reshapes in flight (from the current references to
// the slot set for a new N or a new shape while the VC keeps moving).
//
// Each drone follows a quintic Hermite blend in the VC frame from its current offset and
// rates to its new slot at rest, all drones in step. Since distances are the same in the
// VC frame as in the world, d_min is checked there; keep-out spheres are fixed in the world
// and are checked against the moving VC densely.

#include <functional>
#include <limits>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "base/result.hpp"
#include "formation/arena.hpp"
#include "formation/formation_shape.hpp"
#include "formation/references.hpp"
#include "formation/vc_trajectory.hpp"

namespace flockd::formation {

struct TransitionLimits {
  double max_relative_speed = 2.0;  // peak speed of a slot in the VC frame (m/s)
  double max_relative_accel = 4.0;  // peak acceleration of a slot in the VC frame (m/s^2)
  double min_duration = 0.3;        // s
  double max_duration = 30.0;       // s; a plan that needs longer is refused
  double check_step = 0.005;        // s between dense checks
};

// Somewhere to keep out of, in the world frame: a sphere, or the set a drone nobody
// controls any more can reach (a drift). A drift starts at t0 at `center` with horizontal
// `velocity`; at time t it is the capsule between where the drone is if it slowed as fast
// as it can (`slow` of the way) and where it is if it kept its velocity, at the height of
// `center` until `fall_at`, then falling freely to `floor_z`; its radius grows by `growth`
// per second; once it is on the floor (down_at()) it moves no more.
struct KeepOut {
  Vec3 center = Vec3::Zero();  // world frame
  double radius = 0.5;         // m
  // Absolute time it stops mattering; while finite, it is also checked after the
  // transition ends. Infinite: checked during the transition only.
  double until = std::numeric_limits<double>::infinity();

  // Drift (all defaults: a fixed sphere).
  Vec3 velocity = Vec3::Zero();  // m/s, world; only x and y are used
  double t0 = 0.0;               // absolute time `center` and `velocity` hold
  // The slow end's path as a fraction of the fast end's at each time since t0: f(dt) in
  // [0, 1] (empty: 0, stopped at once). Pure, cheap: called at every check.
  double (*slow)(double) = nullptr;
  double growth = 0.0;                                       // m/s
  double fall_at = std::numeric_limits<double>::infinity();  // absolute; motors off
  double floor_z = 0.0;
  // Or a known path instead of a drift: a lost drone that flies its uploaded trajectory on
  // (onboard mode) is where that trajectory puts it, (time, world position) samples in time
  // order, until fall_at; then it falls with the path's last velocity, ballistically.
  // center, velocity and slow only describe it (its start) then.
  std::vector<std::pair<double, Vec3>> path = {};

  // An obstacle of the arena (a pillar, a table) instead of a sphere: the set is the
  // obstacle grown by `radius` (the arena's margin); center is unused. It never drifts.
  std::optional<Obstacle> solid = std::nullopt;
  static KeepOut around(const Obstacle& o, double margin);
  // Or everything outside an arena's walls and ceiling, less its margin (its obstacles are
  // keep-outs of their own): a drone keeps inside.
  std::optional<ArenaSpec> room = std::nullopt;
  static KeepOut outside(const ArenaSpec& arena);
  // An obstacle or the outside of the walls: fixed in the world, not a sphere.
  bool shaped() const { return solid.has_value() || room.has_value(); }

  bool drifts() const;
  // When a drift reaches the floor (t0 for a sphere).
  double down_at() const;
  double radius_at(double t) const;
  // The capsule's two ends at t (both `center` for a sphere).
  std::pair<Vec3, Vec3> ends_at(double t) const;
  // Distance from p to the set at t, less its radius: negative inside.
  double clearance(const Vec3& p, double t) const;
  // The largest radius it reaches.
  double max_radius() const;
};

// The VC at an absolute time (the trajectory, or a frozen pose during assembly).
using VcAt = std::function<VcState(double)>;

struct TransitionRequest {
  std::vector<SlotState> from;  // every drone's slot state now, VC frame
  std::vector<Slot> to;         // slots to fill (to.size() >= from.size())
  double d_min = 0.5;
  std::vector<KeepOut> keep_outs;  // world frame
  double t_start = 0.0;            // absolute time the transition begins
  VcAt vc_at;                      // required when keep_outs is not empty
  // No plan keeps clear of every keep-out: return the one that goes least deep into them
  // (pairs still clear) rather than none. For drifts that reached the drones before any
  // plan could begin; the result says so (Transition::keeps_clear()).
  bool best_effort = false;
  // Drone i goes to to[i] (to.size() == from.size()) instead of the slot the optimal
  // assignment picks: a landing sends every drone to its own pad.
  bool keep_assignment = false;
  // The VC does not move during the transition (a landing): a lengthened or waiting plan
  // can then only help against keep-outs that expire.
  bool vc_at_rest = false;
  // The lowest slot z (VC frame) a vertically staged plan may sink a drone to: with the VC at
  // rest over the ground, staging climbs instead of sinking towards it. -inf: no floor.
  double floor = -std::numeric_limits<double>::infinity();
  // The lowest world z any drone may take during the plan (the ground and a clearance), as
  // checked as a keep-out but not one: waiting or staging around it is not tried for it.
  // A drone that starts below it may not go lower. -inf: none (needs vc_at otherwise).
  double ground = -std::numeric_limits<double>::infinity();
  // Only the direct blend (a plan made in the tick): an error when it is not clear, no
  // search for a longer one.
  bool direct_only = false;
};

enum class TransitionStrategy {
  direct,
  lengthened,
  vertical_staged,
  lateral_staged,
  make_way,
  sequential
};
std::string_view to_string(TransitionStrategy s);

struct TransitionStage {
  double t_begin = 0.0, t_end = 0.0;  // absolute
  std::vector<SlotState> from;        // per drone
  std::vector<Slot> to;               // per drone
};

class Transition {
 public:
  double t_start() const { return t_start_; }
  double t_end() const { return stages_.empty() ? t_start_ : stages_.back().t_end; }
  double duration() const { return t_end() - t_start_; }
  const std::vector<int>& assignment() const { return assignment_; }  // drone -> slot index
  const std::vector<Slot>& targets() const { return targets_; }       // per drone
  const std::vector<TransitionStage>& stages() const { return stages_; }
  TransitionStrategy strategy() const { return strategy_; }
  double min_separation() const { return min_separation_; }         // over the whole transition
  double min_keep_out_clearance() const { return min_clearance_; }  // to the sphere surfaces
  // False for a best-effort plan (TransitionRequest::best_effort) that enters a keep-out.
  bool keeps_clear() const { return clear_; }

  // Slot of `drone` at absolute time t (clamped to the transition).
  SlotState sample(std::size_t drone, double t) const;
  // out.size() == number of drones. Allocates nothing.
  void sample_all(double t, std::span<SlotState> out) const;

 private:
  friend Result<Transition> plan_transition(const TransitionRequest&, const TransitionLimits&);
  friend Transition chain(Transition first, const Transition& second);
  double t_start_ = 0.0;
  std::vector<int> assignment_;
  std::vector<Slot> targets_;
  std::vector<TransitionStage> stages_;
  TransitionStrategy strategy_ = TransitionStrategy::direct;
  double min_separation_ = 0.0;
  double min_clearance_ = 0.0;
  bool clear_ = true;
};

// Optimal assignment (sum of squared distances), then the shortest blend that respects the
// limits; if it breaks d_min or a keep-out, a lengthened, vertically staged or sequential
// plan. The error says why nothing was found; when a wall or an obstacle is among the
// reasons it names it after one of these marks (refused_by_arena() finds them).
inline constexpr std::string_view kWallsMark = ", the arena's walls";
inline constexpr std::string_view kObstacleMark = ", obstacle ";
bool refused_by_arena(std::string_view plan_error);
Result<Transition> plan_transition(const TransitionRequest& request,
                                   const TransitionLimits& limits);

// Where each drone waits out of the way of the request's drifts (the first stage of a
// make_way plan), in the VC frame at request.t_start; none when no drone is in their way.
std::optional<std::vector<Slot>> make_way_slots(const TransitionRequest& request);

// Or, for a brace: each drone in a drift's way (none below it) climbs to just above its
// reach, the others stay where they are. None when no drone is in the way, or one is below
// the drift (it could fall on it).
std::optional<std::vector<Slot>> rise_slots(const TransitionRequest& request);

// `first`, then `second`, as one transition: `second` must be planned for the same drones
// from where and when `first` ends (its targets, at rest, at first.t_end()). Its strategy is
// the later of the two in TransitionStrategy's order; its closest approaches, the closer.
Transition chain(Transition first, const Transition& second);

}  // namespace flockd::formation
