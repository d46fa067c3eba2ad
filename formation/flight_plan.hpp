#pragma once
// A whole flight planned ahead, as the dry-run planner flies it: take off vertically,
// assemble into the formation around the VC's start pose (the paper's setup phase), fly the
// VC trajectory with the formation rigid, land vertically. Every drone's reference with
// feed-forward at any t.

#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "base/result.hpp"
#include "formation/formation_shape.hpp"
#include "formation/references.hpp"
#include "formation/transition.hpp"
#include "formation/vc_trajectory.hpp"

namespace flockd::formation {

enum class FlightPhase { takeoff, assemble, fly, land, done };
std::string_view to_string(FlightPhase p);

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

 private:
  std::vector<Vec3> initial_;
  std::vector<double> initial_yaw_;
  double takeoff_height_ = 1.0;
  double t_assemble_ = 0.0, t_fly_ = 0.0, t_land_ = 0.0, t_end_ = 0.0;
  VcTrajectory trajectory_ = VcTrajectory::stationary(Vec3::Zero(), 0.0);
  Transition assembly_;
  std::vector<Slot> slots_;
  std::vector<SlotState> slot_states_;  // slots_ at rest, for compute_references
  std::vector<Reference> landing_from_;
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

}  // namespace flockd::formation
