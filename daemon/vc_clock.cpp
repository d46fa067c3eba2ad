#include "daemon/vc_clock.hpp"

#include <algorithm>
#include <cmath>

#include "formation/hermite.hpp"

namespace flockd::daemon {

VcClock::VcClock(std::shared_ptr<const formation::VcTrajectory> trajectory, double t)
    : trajectory_(std::move(trajectory)), t0_(t) {
  // The smoothstep ramp's peak rate of change is 1.875 / T: at the peak speed v the extra
  // deceleration is 1.875 v / T, kept under the trajectory's acceleration limit.
  const double v = trajectory_->peak_speed();
  const double a = std::max(trajectory_->peak_accel(), 0.2);
  ramp_ = std::clamp(formation::kQuinticPeakSpeed * v / a, 0.5, 10.0);
}

namespace {

// s(u) = s0 + (s1 - s0) h(u), h the quintic smoothstep; its integral H(u) T.
double h(double u) {
  return u * u * u * (10.0 + u * (-15.0 + 6.0 * u));
}
double dh(double u) {
  return 30.0 * u * u * (1.0 - u) * (1.0 - u);
}
double ddh(double u) {
  return 60.0 * u * (1.0 - u) * (1.0 - 2.0 * u);
}
double big_h(double u) {
  return u * u * u * u * (2.5 + u * (-3.0 + u));
}

}  // namespace

double VcClock::tau(double t) const {
  const double dt = std::max(0.0, t - t0_);
  double tau;
  if (dt <= ramp_) {
    tau = tau0_ + s0_ * dt + (s1_ - s0_) * ramp_ * big_h(dt / ramp_);
  } else {
    tau = tau0_ + s0_ * ramp_ + (s1_ - s0_) * ramp_ * 0.5 + s1_ * (dt - ramp_);
  }
  return std::min(tau, trajectory_->duration());
}

double VcClock::rate(double t) const {
  if (tau(t) >= trajectory_->duration()) return 0.0;
  const double u = std::clamp((t - t0_) / ramp_, 0.0, 1.0);
  return s0_ + (s1_ - s0_) * h(u);
}

bool VcClock::at_rest(double t) const {
  return finished(t) || (s1_ == 0.0 && (s0_ == 0.0 || t - t0_ >= ramp_));
}

formation::VcState VcClock::state(double t) const {
  const double ta = tau(t);
  formation::VcState q = trajectory_->sample(ta);
  if (ta >= trajectory_->duration()) return q;
  const double u = std::clamp((t - t0_) / ramp_, 0.0, 1.0);
  const double s = s0_ + (s1_ - s0_) * h(u);
  const bool ramping = u > 0.0 && u < 1.0;
  const double ds = ramping ? (s1_ - s0_) * dh(u) / ramp_ : 0.0;
  const double dds = ramping ? (s1_ - s0_) * ddh(u) / (ramp_ * ramp_) : 0.0;
  // d3/dt3 of x(tau(t)), tau' = s: x''' s^3 + 3 x'' s s' + x' s''.
  q.jerk = q.jerk * (s * s * s) + q.acceleration * (3.0 * s * ds) + q.velocity * dds;
  q.yaw_jerk = q.yaw_jerk * (s * s * s) + q.yaw_accel * (3.0 * s * ds) + q.yaw_rate * dds;
  q.acceleration = q.acceleration * s * s + q.velocity * ds;
  q.velocity *= s;
  q.yaw_accel = q.yaw_accel * s * s + q.yaw_rate * ds;
  q.yaw_rate *= s;
  return q;
}

void VcClock::run(double t) {
  tau0_ = tau(t);
  t0_ = t;
  s0_ = s1_ = 1.0;
}

void VcClock::ramp_to(double t, double target) {
  const double ta = tau(t);
  const double s = rate(t);
  // A ramp starting mid-ramp starts from the current rate with zero rate of change only
  // approximately; acceptable: commands come seconds apart, not within a ramp.
  t0_ = t;
  tau0_ = ta;
  s0_ = s;
  s1_ = std::clamp(target, 0.0, 1.0);
}

}  // namespace flockd::daemon
