#pragma once
// Shared by the VC trajectory's and the VC clock's tests: a VC state's jerk checked
// against its acceleration. The jerk jumps at the trajectory's knots (every 10 ms), so it is
// integrated, by midpoints of 0.1 ms that never fall on a knot, over pieces of the window,
// and each piece's integral compared with the acceleration's change across it (the yaw
// jerk likewise with the yaw acceleration's).

#include <algorithm>
#include <cmath>

#include "formation/vc_trajectory.hpp"

namespace flockd::formation::testing {

struct JerkErrors {
  double worst = 0.0;      // m/s^2, the largest piece's |integral - change|
  double worst_yaw = 0.0;  // rad/s^2
  double largest = 0.0;    // m/s^3, the largest jerk sampled: there was some to check
};

// `state(t)` gives the VcState at t.
template <class State>
JerkErrors integrated_jerk_errors(const State& state, double t0, double t1, double piece) {
  constexpr double dt = 1e-4;
  JerkErrors e;
  for (double ta = t0; ta + piece <= t1; ta += piece) {
    Vec3 integral = Vec3::Zero();
    double yaw_integral = 0.0;
    for (int k = 0; k < static_cast<int>(piece / dt + 0.5); ++k) {
      const VcState m = state(ta + (k + 0.5) * dt);
      integral += dt * m.jerk;
      yaw_integral += dt * m.yaw_jerk;
      e.largest = std::max(e.largest, m.jerk.norm());
    }
    const VcState s0 = state(ta), s1 = state(ta + piece);
    e.worst = std::max(e.worst, (integral - (s1.acceleration - s0.acceleration)).norm());
    e.worst_yaw = std::max(e.worst_yaw, std::abs(yaw_integral - (s1.yaw_accel - s0.yaw_accel)));
  }
  return e;
}

}  // namespace flockd::formation::testing
