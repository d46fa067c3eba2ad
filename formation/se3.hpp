#pragma once
// SE(3) on Eigen: the poses of the paper (sigma_VC, G_i, P_i), their composition,
// inverse and interpolation.

#include <Eigen/Geometry>
#include <cmath>

namespace flockd::formation {

using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;
using Quat = Eigen::Quaterniond;

inline constexpr double kPi = 3.14159265358979323846;

// Wraps an angle to (-pi, pi].
inline double wrap_angle(double a) {
  a = std::remainder(a, 2.0 * kPi);
  return a <= -kPi ? a + 2.0 * kPi : a;
}

inline double deg2rad(double d) {
  return d * kPi / 180.0;
}
inline double rad2deg(double r) {
  return r * 180.0 / kPi;
}

// A rigid transform: x_parent = rotation * x_child + translation.
struct Pose {
  Quat rotation = Quat::Identity();
  Vec3 translation = Vec3::Zero();

  static Pose from_yaw(const Vec3& t, double yaw) {
    return {Quat(Eigen::AngleAxisd(yaw, Vec3::UnitZ())), t};
  }

  Pose operator*(const Pose& o) const {
    return {(rotation * o.rotation).normalized(), translation + rotation * o.translation};
  }
  Vec3 operator*(const Vec3& p) const { return translation + rotation * p; }

  Pose inverse() const {
    const Quat inv = rotation.conjugate();
    return {inv, -(inv * translation)};
  }

  // Heading of the body x axis projected on the world xy plane.
  double yaw() const {
    const Vec3 x = rotation * Vec3::UnitX();
    return std::atan2(x.y(), x.x());
  }

  bool is_approx(const Pose& o, double tol = 1e-9) const {
    return (translation - o.translation).norm() <= tol &&
           rotation.angularDistance(o.rotation) <= tol;
  }
};

// Geodesic-ish interpolation: linear in translation, slerp in rotation. s in [0, 1].
inline Pose interpolate(const Pose& a, const Pose& b, double s) {
  return {a.rotation.slerp(s, b.rotation), a.translation + s * (b.translation - a.translation)};
}

}  // namespace flockd::formation
