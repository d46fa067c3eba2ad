#pragma once
// A rest-to-rest motion along a 1-D coordinate (arc length, or an angle): the fastest
// speed profile under a speed cap that varies along the way and an acceleration budget
// shared with the normal (centripetal) acceleration, then made jerk-limited by a moving
// average in time, which turns every acceleration step into a ramp. The result is
// sampled uniformly in time: s, ds/dt and d2s/dt2 are continuous.

#include <cstddef>
#include <limits>
#include <span>
#include <vector>

namespace flockd::formation {

struct ProfileLimits {
  double max_speed = 1.0;
  double max_accel = 1.0;  // norm of tangential and normal acceleration together
  double max_jerk = 4.0;
  // A profile that would take longer is not sampled (count 0): its samples would not fit.
  double max_duration = std::numeric_limits<double>::infinity();
};

struct ProfileSamples {
  double dt = 0.001;
  std::size_t every = 1;  // s[k], v[k], a[k] are the profile's sample k * every
  std::size_t count = 0;  // the profile's samples: the last at (count - 1) * dt, at rest
  std::vector<double> s, v, a;
  double duration() const { return count == 0 ? 0.0 : dt * static_cast<double>(count - 1); }
};

// speed_cap and curvature (normal acceleration per unit speed squared) are sampled on a
// uniform grid of at least 3 points over [0, length]. A zero length gives one sample.
// Only every keep_every-th sample is kept (from the first; the last is at rest anyway).
// Longer than limits.max_duration, or not finite (a NaN length or cap): count is 0.
ProfileSamples plan_profile(double length, std::span<const double> speed_cap,
                            std::span<const double> curvature, const ProfileLimits& limits,
                            double dt, std::size_t keep_every = 1);

}  // namespace flockd::formation
