#pragma once
// The virtual centroid's trajectory sigma_VC(t): built once from a plain spec (segments,
// limits, yaw mode), then sampled at any t in O(1) for pose, velocity, acceleration,
// angular velocity and angular acceleration. Continuous in position, velocity and
// acceleration; starts and ends at rest.

#include <optional>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

#include "base/result.hpp"
#include "formation/se3.hpp"

namespace flockd::formation {

// Bounds that keep a trajectory's computation finite and its knot table small (a knot every
// 10 ms: 1800 s is 180,000 knots, about 17 MB). build() refuses a spec outside them.
inline constexpr double kMaxCoordinate = 1000.0;          // m, |x|, |y|, |z| of any point
inline constexpr double kMaxTrajectoryDuration = 1800.0;  // s, the whole trajectory

enum class YawMode { path_facing, fixed, waypoints };
std::string_view to_string(YawMode m);
std::optional<YawMode> yaw_mode_from_string(std::string_view s);

// Segments; each starts where the previous one ended, at rest. Angles in radians.
struct WaypointsSegment {
  std::vector<Vec3> points;  // a C2 spline passes through all of them
  std::vector<double> yaws;  // optional, one per point (yaw: waypoints)
};
struct LineSegment {
  std::optional<Vec3> to;  // end point, or
  double length = 0.0;     // distance along the current heading
};
struct ArcSegment {  // also circle (angle = 2*pi*turns) and helix (climb != 0)
  double radius = 1.0;
  double angle = kPi / 2.0;  // > 0 turns left (counter-clockwise seen from above)
  double climb = 0.0;        // height gained over the whole arc (m)
};
struct Figure8Segment {  // a lemniscate of Gerono, first lobe to the left
  double length = 4.0;   // extent along the current heading (m)
  double width = 2.0;    // extent across it (m)
  double climb = 0.0;    // height gained over the figure (m)
};
struct RotateSegment {
  double angle = 0.0;  // yaw change in place, > 0 counter-clockwise
};
struct HoldSegment {
  double duration = 1.0;  // s
};
using SegmentSpec = std::variant<WaypointsSegment, LineSegment, ArcSegment, Figure8Segment,
                                 RotateSegment, HoldSegment>;
std::string_view segment_name(const SegmentSpec& s);

struct TrajectoryLimits {
  double max_speed = 0.5;           // m/s
  double max_accel = 1.0;           // m/s^2, norm of the whole acceleration
  double max_jerk = 0.0;            // m/s^3; 0 = 4 * max_accel
  double max_yaw_rate = kPi / 2.0;  // rad/s
  double max_yaw_accel = kPi;       // rad/s^2
};

struct TrajectorySpec {
  Vec3 start = Vec3(0, 0, 1);
  double start_yaw = 0.0;
  YawMode yaw = YawMode::path_facing;
  TrajectoryLimits limits;
  std::vector<SegmentSpec> segments;
};

// The VC at one instant. The VC rotates about world z only (yaw).
struct VcState {
  Vec3 position = Vec3::Zero();
  Vec3 velocity = Vec3::Zero();
  Vec3 acceleration = Vec3::Zero();
  double yaw = 0.0;
  double yaw_rate = 0.0;
  double yaw_accel = 0.0;
  // Third derivatives, for the body-rate feed-forward (zero where not computed).
  Vec3 jerk = Vec3::Zero();
  double yaw_jerk = 0.0;

  Pose pose() const { return Pose::from_yaw(position, yaw); }
  Vec3 angular_velocity() const { return {0.0, 0.0, yaw_rate}; }
  Vec3 angular_acceleration() const { return {0.0, 0.0, yaw_accel}; }
};

// What one built segment became.
struct SegmentInfo {
  std::string kind;  // "line", "rotate", ... ("rotate" also when inserted)
  double t_begin = 0.0;
  double t_end = 0.0;
  double length = 0.0;    // path length (m) or |angle| (rad) for rotate
  bool inserted = false;  // a turn flockd inserted to face the next segment
};

class VcTrajectory {
 public:
  // Validates the spec (limits > 0, every number finite and within the bounds above,
  // segments well formed) and builds the knot table.
  static Result<VcTrajectory> build(const TrajectorySpec& spec);
  // A VC at rest at `pose` forever (for holding and tests).
  static VcTrajectory stationary(const Vec3& position, double yaw);

  double duration() const { return duration_; }
  // t is clamped to [0, duration].
  VcState sample(double t) const;
  const std::vector<SegmentInfo>& segments() const { return segments_; }
  // Largest speed, acceleration norm and yaw rate over the knots.
  double peak_speed() const { return peak_speed_; }
  double peak_accel() const { return peak_accel_; }
  double peak_yaw_rate() const { return peak_yaw_rate_; }

 private:
  struct Knot {
    Vec3 p, v, a;
    double yaw, yaw_rate, yaw_accel;
  };
  friend class TrajectoryBuilder;
  double knot_dt_ = 0.01;
  double duration_ = 0.0;
  double peak_speed_ = 0.0, peak_accel_ = 0.0, peak_yaw_rate_ = 0.0;
  std::vector<Knot> knots_;
  std::vector<SegmentInfo> segments_;
};

}  // namespace flockd::formation
