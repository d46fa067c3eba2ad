#include "formation/body_rates.hpp"

#include <cmath>

namespace flockd::formation {

namespace {
constexpr double kGravity = 9.81;   // m/s^2, the firmware's GRAV
constexpr double kMinThrust = 1.0;  // m/s^2 of specific thrust below which no attitude is set
}  // namespace

BodyRates body_rates(const Vec3& acceleration, const Vec3& jerk, double yaw, double yaw_rate) {
  BodyRates out;
  const Vec3 thrust = acceleration + Vec3(0.0, 0.0, kGravity);
  const double f = thrust.norm();
  if (!std::isfinite(f) || !jerk.allFinite() || !std::isfinite(yaw) || f < kMinThrust) return out;
  const Vec3 z_b = thrust / f;
  const Vec3 x_c(std::cos(yaw), std::sin(yaw), 0.0);
  Vec3 y_b = z_b.cross(x_c);
  const double ny = y_b.norm();
  if (ny < 1e-9) return out;  // thrust horizontal along the heading: no yaw frame
  y_b /= ny;
  const Vec3 x_b = y_b.cross(z_b);
  const Vec3 h = (jerk - jerk.dot(z_b) * z_b) / f;
  out.roll = -h.dot(y_b);
  out.pitch = h.dot(x_b);
  out.yaw = std::isfinite(yaw_rate) ? z_b.z() * yaw_rate : 0.0;
  return out;
}

}  // namespace flockd::formation
