#include "formation/motion_profile.hpp"

#include <algorithm>
#include <cassert>
#include <cmath>

namespace flockd::formation {

ProfileSamples plan_profile(double length, std::span<const double> speed_cap,
                            std::span<const double> curvature, const ProfileLimits& limits,
                            double dt, std::size_t keep_every) {
  ProfileSamples out;
  out.dt = dt;
  if (length <= 0.0) {
    out.count = 1;
    out.s = {0.0};
    out.v = {0.0};
    out.a = {0.0};
    return out;
  }
  const std::size_t n = speed_cap.size();
  assert(n >= 3 && curvature.size() == n);
  const double ds = length / static_cast<double>(n - 1);
  const double amax2 = limits.max_accel * limits.max_accel;
  // Tangential acceleration left once the normal part is paid for; never below 10 % so a
  // profile always makes progress.
  auto tangential = [&](double v, double kappa) {
    const double an = v * v * kappa;
    return std::sqrt(std::max(amax2 - an * an, 0.01 * amax2));
  };

  std::vector<double> v(n);
  for (std::size_t k = 0; k < n; ++k) v[k] = std::min(limits.max_speed, speed_cap[k]);
  v.front() = 0.0;
  v.back() = 0.0;
  for (std::size_t k = 0; k + 1 < n; ++k) {
    const double reach = std::sqrt(v[k] * v[k] + 2.0 * tangential(v[k], curvature[k]) * ds);
    v[k + 1] = std::min(v[k + 1], reach);
  }
  for (std::size_t k = n - 1; k > 0; --k) {
    const double reach = std::sqrt(v[k] * v[k] + 2.0 * tangential(v[k], curvature[k]) * ds);
    v[k - 1] = std::min(v[k - 1], reach);
  }

  // Time at each grid point, constant acceleration within a cell.
  std::vector<double> t(n, 0.0);
  for (std::size_t k = 0; k + 1 < n; ++k) t[k + 1] = t[k] + 2.0 * ds / (v[k] + v[k + 1]);

  // Resample the speed uniformly in time, then a moving average of width 2 a / j: the
  // acceleration (the average's derivative) becomes (v(t) - v(t - w)) / w, continuous, with
  // |jerk| <= 2 a_max / w = j_max. One pass; only the average's window and every
  // `keep_every`-th output are held (a 10-minute profile at 1 ms is 600,000 samples).
  const double width = 2.0 * limits.max_accel / limits.max_jerk;
  // Checked before the casts below, which a NaN or a huge duration would make undefined.
  if (!(t.back() + width <= limits.max_duration) || !(dt > 0.0) ||
      !((t.back() + width) / dt < 1e9)) {
    out.count = 0;
    return out;
  }
  const auto m_raw = static_cast<std::size_t>(std::ceil(t.back() / dt)) + 1;
  const auto w = std::max<std::size_t>(1, static_cast<std::size_t>(std::lround(width / dt)));
  const std::size_t m = m_raw + w - 1;
  const std::size_t every = std::max<std::size_t>(1, keep_every);
  out.every = every;
  out.count = m;
  const std::size_t kept = (m - 1) / every + 1;
  out.v.reserve(kept);
  out.a.reserve(kept);
  out.s.reserve(kept);
  std::vector<double> recent(w, 0.0);  // the last w resampled speeds
  std::size_t cell = 0;
  double window = 0.0, s_now = 0.0, v_prev = 0.0;
  for (std::size_t j = 0; j < m; ++j) {
    double in = 0.0;
    if (j + 1 < m_raw) {
      const double tj = std::min(static_cast<double>(j) * dt, t.back());
      while (cell + 2 < n && t[cell + 1] < tj) ++cell;
      const double acc = (v[cell + 1] * v[cell + 1] - v[cell] * v[cell]) / (2.0 * ds);
      in = std::max(0.0, v[cell] + acc * (tj - t[cell]));
    }  // the last resampled speed is 0: at rest at the end
    const double leaving = j >= w ? recent[j % w] : 0.0;
    if (j < m_raw) recent[j % w] = in;
    window += in - leaving;
    const bool last = j + 1 == m;
    const double vj = last ? 0.0 : window / static_cast<double>(w);
    const double aj = last ? 0.0 : (in - leaving) / (static_cast<double>(w) * dt);
    if (j > 0) s_now += 0.5 * (v_prev + vj) * dt;
    v_prev = vj;
    if (j % every == 0) {
      out.v.push_back(vj);
      out.a.push_back(aj);
      out.s.push_back(s_now);
    }
  }
  // Close the small integration error so the motion ends exactly at `length`.
  const double scale = length / s_now;
  for (std::size_t k = 0; k < out.s.size(); ++k) {
    out.s[k] *= scale;
    out.v[k] *= scale;
    out.a[k] *= scale;
  }
  return out;
}

}  // namespace flockd::formation
