#pragma once
// The VC's progress along its trajectory as a time scaling: the trajectory's own time tau
// advances at a rate s(t) in [0, 1]. Flying is s = 1; pause ramps s smoothly to 0 (the VC
// decelerates along its path and stops: holding), resume ramps it back to 1. Because tau
// moves along the same path, the VC never leaves it, and its velocity and acceleration stay
// continuous:  v = p'(tau) s,  a = p''(tau) s^2 + p'(tau) s'.

#include <memory>

#include "formation/vc_trajectory.hpp"

namespace flockd::daemon {

class VcClock {
 public:
  VcClock() = default;
  // At rest at tau = 0 at time t.
  // The trajectory is shared, never copied: a long one's knot table is megabytes, and the
  // clock is copied into every reshape's keep-out check.
  VcClock(std::shared_ptr<const formation::VcTrajectory> trajectory, double t);
  VcClock(formation::VcTrajectory trajectory, double t)
      : VcClock(std::make_shared<const formation::VcTrajectory>(std::move(trajectory)), t) {}

  const formation::VcTrajectory& trajectory() const { return *trajectory_; }
  // The VC at absolute time t (t >= the last command's time). Past the end: at rest there.
  formation::VcState state(double t) const;
  double tau(double t) const;
  double rate(double t) const;  // s(t)
  bool finished(double t) const { return tau(t) >= trajectory_->duration(); }
  // Stopped (s = 0 and not ramping) or at the end.
  bool at_rest(double t) const;

  // Rate 1 from t at once: only where the trajectory itself is at rest (its start).
  void run(double t);
  // Ramps s towards `target` (0 or 1) from t, over a time that keeps the extra deceleration
  // within the trajectory's acceleration limit.
  void ramp_to(double t, double target);
  double ramp_duration() const { return ramp_; }

 private:
  std::shared_ptr<const formation::VcTrajectory> trajectory_ =
      std::make_shared<const formation::VcTrajectory>(
          formation::VcTrajectory::stationary({0, 0, 1}, 0.0));
  double t0_ = 0.0, tau0_ = 0.0;  // ramp start
  double s0_ = 0.0, s1_ = 0.0;    // rate at the ramp start and at its end
  double ramp_ = 0.5;             // s
};

}  // namespace flockd::daemon
