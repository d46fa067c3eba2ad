#pragma once
// The simulated Crazyflie's high-level commander: takeoff, land, go_to and stop, flown as
// straight moves of a setpoint handed to the commander at the high-level priority. Models
// src/modules/src/crtp_commander_high_level.c (handleCommand: takeoff, land, stop, go_to,
// start_trajectory, define_trajectory; isInGroup; crtpCommanderHighLevelTellState,
// crtpCommanderHighLevelGetSetpoint) and src/modules/src/planner.c (plan_takeoff_or_landing,
// plan_go_to, plan_eval, plan_is_finished).
//
// Simplified: a move is a quintic rest-to-rest polynomial (or linear for a linear go_to)
// straight to its goal, where the planner fits a 7th-order piece; no trajectory memory
// (start_trajectory is accepted and flies nothing); the deprecated command forms and the
// velocity-based takeoff and land are not modelled.

#include <Eigen/Core>
#include <cstdint>
#include <string_view>

#include "base/clock.hpp"
#include "crtp/packet.hpp"
#include "sim/commander.hpp"
#include "sim/packet_handling.hpp"
#include "sim/transmit_queue.hpp"

namespace flockd::sim {

// The high-level planner: disabled (no opinion: the last setpoint stands and ages), a
// trajectory (takeoff, land, go_to) being flown or held at its end, or stopped (motors off).
enum class HighLevelState { disabled, active, stopped };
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
  bool landing = false;  // stops the motors when it ends
};

// The plan at time t.
struct HighLevelEval {
  Eigen::Vector3d pos, vel, acc;
  double yaw = 0.0;
  double yaw_rate = 0.0;
  bool finished = false;
};
HighLevelEval evaluate(const HighLevelPlan& p, Nanos t);

class HighLevelCommander {
 public:
  // A fresh boot, or the supervisor locked: disabled.
  void disable() { state_ = HighLevelState::disabled; }

  // crtpCommanderHighLevelTellState: where a new plan starts when none is being flown.
  void tell_state(const Eigen::Vector3d& position, double yaw);
  // At a firmware tick: flies the plan into the commander, unless disabled or a
  // higher-priority setpoint is there. `estimate`/`yaw`: the state told when no plan runs.
  void run(Nanos t, Commander& commander, const Eigen::Vector3d& estimate, double yaw);

  // A high-level command packet; the reply (its errno) goes to `out`. locked: the
  // supervisor refuses to start flying. group_mask: hlCommander.groupmask.
  Handling on_packet(const crtp::CrtpPacket& p, Nanos t, bool locked, std::uint8_t group_mask,
                     TransmitQueue& out);

  HighLevelState state() const { return state_; }
  // supervisor.info's hlTrajFinished: no plan, or the plan is over at `now`.
  bool finished(Nanos now) const;

 private:
  std::uint8_t command(const crtp::CrtpPacket& p, Nanos t, bool locked, std::uint8_t group_mask,
                       Handling& handling);
  void start_plan(Nanos t, const Eigen::Vector3d& to, double yaw_to, double duration, bool linear,
                  bool landing);
  Eigen::Vector3d plan_origin(Nanos t) const;
  double plan_origin_yaw(Nanos t) const;

  HighLevelState state_ = HighLevelState::disabled;
  HighLevelPlan plan_;
  Eigen::Vector3d position_ = Eigen::Vector3d::Zero();  // the planner's current position
  double yaw_ = 0.0;
};

}  // namespace flockd::sim
