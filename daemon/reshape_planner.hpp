#pragma once
// Planning a reshape away from the tick.
//
// A reshape in flight (a drone lost, detached, landed or stopped) can take the planner tens
// of milliseconds: every rotation of a polygon is tried around the keep-outs, and a plan
// that does not exist is only known when all have failed. The tick must not wait for that.
// So the mission plans a reshape that begins a little later (t_start, kPlanAhead_s after
// the event), from the slot states the members will have then: until t_start they go on
// along the plan they had, which is known, so the start state is exact. A ReshapeJob holds
// everything the planner needs, copied; plan_reshape is a pure function of it, the same
// whether it runs in the tick (simulated clock: deterministic) or on a ReshapeWorker's
// thread (real time).

#include <condition_variable>
#include <cstdint>
#include <mutex>
#include <optional>
#include <thread>
#include <vector>

#include "base/result.hpp"
#include "formation/flight_plan.hpp"
#include "formation/formation_shape.hpp"
#include "formation/transition.hpp"

namespace flockd::daemon {

struct ReshapeJob {
  std::uint64_t id = 0;
  double t_start = 0.0;  // request.t_start
  // from: the members' slot states at t_start (VC frame); to: filled per candidate, or
  // request.to as given when `fixed_targets` (the brace: each member to its own place, no
  // shape, no rotations).
  formation::TransitionRequest request;
  bool fixed_targets = false;
  formation::ShapeSpec shape;
  formation::FormationLimits formation_limits;
  formation::TransitionLimits limits;
  std::vector<double> phases{0.0};  // rotations of the shape tried, radians added to its phase
  // Or the members' landing (formation::plan_landing), which the same worker plans: a
  // swarm of 49 takes it a second and a half, far more than a tick may.
  std::optional<formation::LandingRequest> landing;
};

struct ReshapeOutcome {
  std::uint64_t id = 0;
  Result<formation::Transition> plan = unexpected(std::string("not planned"));
  std::optional<Result<formation::LandingPlan>> landing_plan;  // for a landing job
  double planning_s = 0.0;                                     // wall time the planner took
};

// Every candidate rotation; the fastest plan, preferring the first (unrotated) one unless
// another is clearly faster.
ReshapeOutcome plan_reshape(const ReshapeJob& job);

// One thread that plans jobs one at a time. A job submitted while another is queued
// replaces it (only the newest formation matters); one being planned is finished and its
// outcome delivered, and the mission drops it by id. Joins on destruction.
class ReshapeWorker {
 public:
  ReshapeWorker();
  ~ReshapeWorker();
  ReshapeWorker(const ReshapeWorker&) = delete;
  ReshapeWorker& operator=(const ReshapeWorker&) = delete;

  void submit(ReshapeJob job);
  // The oldest outcome not yet taken; never blocks.
  std::optional<ReshapeOutcome> poll();
  // Blocks until the worker is idle with nothing queued (tests).
  void wait_idle();

 private:
  void run();

  std::mutex mutex_;
  std::condition_variable wake_;
  std::condition_variable idle_;
  std::optional<ReshapeJob> queued_;
  std::vector<ReshapeOutcome> done_;
  bool busy_ = false;
  bool stop_ = false;
  std::thread thread_;
};

}  // namespace flockd::daemon
