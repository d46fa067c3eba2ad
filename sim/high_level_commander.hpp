#pragma once
// The simulated Crazyflie's high-level commander: takeoff, land, go_to and stop, flown as
// straight moves of a setpoint handed to the commander at the high-level priority. Models
// src/modules/src/crtp_commander_high_level.c (handleCommand: takeoff, land, stop, go_to,
// start_trajectory, define_trajectory; isInGroup; crtpCommanderHighLevelTellState,
// crtpCommanderHighLevelGetSetpoint, crtpCommanderBlock) and src/modules/src/planner.c
// (plan_init, plan_stop, plan_takeoff, plan_land, plan_go_to_from, plan_current_goal,
// plan_is_finished), firmware 2026.04. The planner boots stopped (plan_init: IDLE) and, while
// stopped, hands the commander the null setpoint (motors off) at the high-level priority on
// every run: a CRTP setpoint outranks it, and after notify-setpoints-stop it is what the
// controller gets unless a high-level command starts a plan.
//
// Trajectories (firmware 2026.08): define_trajectory fills one of 10 descriptions, and
// start_trajectory plays poly4d or compressed pieces from the 4096-byte trajectory memory
// (sim/onboard_trajectory.hpp) from the moment it is handled, with the timescale, reversed,
// relative position and relative yaw of plan_start_trajectory; a compressed one only forward
// at timescale 1 (ENOEXEC otherwise). The time is the firmware's: float seconds since boot
// (usecTimestamp() / 1e6). A poly4d definition at an offset that is not 4-byte aligned makes
// the Cortex-M4 fault on its first float load (unaligned VLDR): the Crazyflie resets.
//
// Simplified: a move is a quintic rest-to-rest polynomial (or linear for a linear go_to)
// straight to its goal, where the planner fits a 7th-order piece; a definition with a
// location or type the firmware does not know is answered ENOEXEC (the firmware stores it
// and later plays nothing); the deprecated command forms and the velocity-based takeoff and
// land are not modelled.

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <string_view>

#include "base/clock.hpp"
#include "crtp/high_level_codec.hpp"
#include "crtp/packet.hpp"
#include "sim/commander.hpp"
#include "sim/onboard_trajectory.hpp"
#include "sim/packet_handling.hpp"
#include "sim/transmit_queue.hpp"

namespace flockd::sim {

// The planner's states (planner.h, enum trajectory_state): stopped is TRAJECTORY_STATE_IDLE,
// the boot state and what plan_stop leaves (it wants the motors off: the null setpoint);
// flying follows a plan and then holds its end; landing follows one and stops at its end;
// disabled produces nothing and wants nothing (only plan_disable, which this firmware calls
// after an invalid evaluation, leads there).
enum class HighLevelState { stopped, flying, landing, disabled };
std::string_view to_string(HighLevelState s);

// A straight move of the high-level setpoint: smooth (quintic, rest to rest) or linear.
struct HighLevelPlan {
  Nanos t0{0};
  double duration = 1.0;  // s
  Eigen::Vector3d from = Eigen::Vector3d::Zero();
  Eigen::Vector3d to = Eigen::Vector3d::Zero();
  double yaw_from = 0.0;
  double yaw_to = 0.0;
  bool linear = false;
};

// The plan at time t. The body rates are poly4d_eval's (pptraj.c) from the move's jerk,
// in float as the firmware computes them; the controller gets them as attitudeRate
// (crtpCommanderHighLevelGetSetpoint).
struct HighLevelEval {
  Eigen::Vector3d pos, vel, acc;
  double yaw = 0.0;
  double yaw_rate = 0.0;
  bool finished = false;
  Eigen::Vector3d jerk = Eigen::Vector3d::Zero();
  double roll_rate = 0.0;      // rad/s (omega.x)
  double pitch_rate = 0.0;     // rad/s (omega.y)
  double body_yaw_rate = 0.0;  // rad/s (omega.z = z_body.z * dyaw)
};
HighLevelEval evaluate(const HighLevelPlan& p, Nanos t);

// plan_takeoff's answer when the planner is not stopped, plan_land's when it is already
// landing (planner.c returns 1, which the reply carries as its result byte).
inline constexpr std::uint8_t kPlannerRefused = 1;

// trajectoryDescription: what define_trajectory stored for an id.
struct TrajectoryDescription {
  bool defined = false;  // TRAJECTORY_LOCATION_MEM (else INVALID: start plays nothing)
  bool compressed = false;
  std::uint32_t offset = 0;
  std::uint8_t n_pieces = 0;
};

// What the planner follows: a straight move (takeoff, land, go_to) or a trajectory.
enum class PlanType { move, poly4d, compressed };
std::string_view to_string(PlanType t);

class HighLevelCommander {
 public:
  // A fresh boot at `boot` (plan_init, and the zeroed RAM): stopped, not blocked, no plan
  // flown yet, the trajectory memory and the definitions cleared.
  void reset(Nanos boot = Nanos{0});
  // plan_stop: from the stop command, and from every setpoint above the high-level priority
  // (commander.c, commanderSetSetpoint calls crtpCommanderHighLevelStop).
  void stop() { state_ = HighLevelState::stopped; }
  // crtpCommanderBlock, every stabilizer tick with !supervisorAreMotorsAllowedToRun: a plan
  // being flown is stopped, and commands that would fly answer EBUSY while blocked.
  void block(bool blocked);

  // crtpCommanderHighLevelTellState: where a new plan starts when none is being flown.
  void tell_state(const Eigen::Vector3d& position, double yaw);
  // At a firmware tick (crtpCommanderHighLevelGetSetpoint, then commanderSetSetpoint at the
  // high-level priority): the plan's setpoint, or the null setpoint while stopped; nothing
  // while disabled. `estimate`/`yaw`: the state told when no plan runs.
  void run(Nanos t, Commander& commander, const Eigen::Vector3d& estimate, double yaw);

  // A high-level command packet; the reply (its result) goes to `out`. group_mask:
  // hlCommander.groupmask.
  Handling on_packet(const crtp::CrtpPacket& p, Nanos t, std::uint8_t group_mask,
                     TransmitQueue& out);

  // The build's STORED_ANGLE_SCALE (stored_angle_scale_of its firmware tag); kept by reset.
  void set_stored_angle_scale(float scale) { compressed_.stored_angle_scale = scale; }

  HighLevelState state() const { return state_; }
  PlanType plan_type() const { return type_; }
  bool blocked() const { return blocked_; }
  // The trajectory memory the memory subsystem reads and writes (trajectories_memory).
  TrajectoryMemory& memory() { return memory_; }
  const TrajectoryMemory& memory() const { return memory_; }
  const TrajectoryDescription& description(std::size_t id) const { return descriptions_.at(id); }
  // The plan evaluated at t (what run() would hand out while following it).
  HighLevelEval evaluate_at(Nanos t) const { return current(t); }
  // An unaligned poly4d start faulted the firmware since the last call (the Crazyflie
  // resets).
  bool take_fault() {
    const bool f = faulted_;
    faulted_ = false;
    return f;
  }
  // supervisor.info's hlTrajFinished (plan_is_finished): no plan yet, or the last plan's
  // time is over at `now`, whatever stopped it.
  bool finished(Nanos now) const;

 private:
  std::uint8_t command(const crtp::CrtpPacket& p, Nanos t, std::uint8_t group_mask);
  void start_plan(Nanos t, const Eigen::Vector3d& to, double yaw_to, double duration, bool linear,
                  HighLevelState state);
  std::uint8_t start_trajectory(const crtp::HlStartTrajectory& c, Nanos t);
  // The plan at t, whatever its type; `valid` false: a trajectory that cannot be evaluated.
  HighLevelEval current(Nanos t, bool* valid = nullptr) const;
  float firmware_time(Nanos t) const;
  bool following_plan() const {
    return state_ == HighLevelState::flying || state_ == HighLevelState::landing;
  }
  Eigen::Vector3d plan_origin(Nanos t) const;
  double plan_origin_yaw(Nanos t) const;

  HighLevelState state_ = HighLevelState::stopped;
  PlanType type_ = PlanType::move;
  bool blocked_ = false;
  bool have_plan_ = false;
  bool faulted_ = false;
  Nanos boot_{0};
  HighLevelPlan plan_;
  FwPiecewise piecewise_;
  bool reversed_ = false;
  mutable FwCompressed compressed_;  // its playhead moves as it is evaluated, as the firmware's
  TrajectoryMemory memory_{};
  std::array<TrajectoryDescription, 10> descriptions_{};  // NUM_TRAJECTORY_DEFINITIONS
  Eigen::Vector3d position_ = Eigen::Vector3d::Zero();    // the planner's current position
  double yaw_ = 0.0;
};

}  // namespace flockd::sim
