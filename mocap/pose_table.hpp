#pragma once
// The latest pose of each body flockd tracks, and how well each is tracked: what the pose
// sources write and the station reads. A fixed set of bodies (the drones' mocap names), so
// its size never grows with what arrives; names it does not track are counted and ignored.
//
// Tracking health per body: time since its last valid pose and its pose rate over the last
// second. A pose that jumps farther from the last one than the body can fly in the time
// between (max_speed, plus noise slack) is an outlier (a marker swap, a reflection): counted
// and dropped; after reacquire_after outliers in a row the new place is believed (the old
// one was the wrong one), as it is after the body was lost.

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "base/clock.hpp"
#include "mocap/pose_frame.hpp"

namespace flockd::mocap {

enum class TrackingState {
  never,    // no valid pose yet
  tracked,  // a pose within max_age
  stale,    // the last one is older than max_age: not sent, not yet lost
  lost,     // none for lost_after: the drone cannot trust its estimate any more
};
std::string_view to_string(TrackingState s);

struct PoseTableConfig {
  Nanos max_age = std::chrono::milliseconds(30);      // since exposure; older is not sent
  Nanos lost_after = std::chrono::milliseconds(500);  // no valid pose this long: lost
  double max_speed = 10.0;                            // m/s, beyond physics for a Crazyflie
  double jump_slack = 0.05;                           // m, added to max_speed * dt
  int reacquire_after = 5;                            // outliers in a row
};
// Empty if usable; otherwise what is wrong.
std::string validate(const PoseTableConfig& c);

struct TrackedPose {
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
  std::optional<Eigen::Quaterniond> attitude;
  Nanos exposure{0};  // flockd's clock: received - the frame's latency
  Nanos received{0};
  std::uint64_t sequence = 0;
};

struct BodyTrackStats {
  std::uint64_t poses = 0;      // valid poses taken
  std::uint64_t untracked = 0;  // frames that named it but said it was not tracked
  std::uint64_t outliers = 0;   // jumps beyond max_speed, dropped
  std::uint64_t reacquired = 0;
};

class PoseTable {
 public:
  PoseTable(std::vector<std::string> bodies, PoseTableConfig config);

  // A frame received at `received`. Returns how many of its bodies were taken.
  std::size_t ingest(const PoseFrame& frame, Nanos received);

  std::size_t size() const { return bodies_.size(); }
  const std::string& name(std::size_t body) const { return bodies_[body].name; }
  std::optional<std::size_t> index(std::string_view name) const;
  // The latest valid pose, if any (whatever its age).
  const std::optional<TrackedPose>& latest(std::size_t body) const { return bodies_[body].pose; }
  // The latest valid pose if it is no older than max_age at `now`.
  std::optional<TrackedPose> fresh(std::size_t body, Nanos now) const;
  TrackingState state(std::size_t body, Nanos now) const;
  // Since the last valid pose's exposure (nullopt: never had one).
  std::optional<Nanos> age(std::size_t body, Nanos now) const;
  // Valid poses received in the last second.
  double rate_hz(std::size_t body, Nanos now) const;
  const BodyTrackStats& stats(std::size_t body) const { return bodies_[body].stats; }
  std::uint64_t unknown_bodies() const { return unknown_; }
  const PoseTableConfig& config() const { return config_; }

 private:
  static constexpr std::size_t kRateWindow = 512;  // receipts kept for the rate (> 360 Hz)
  struct Body {
    std::string name;
    std::optional<TrackedPose> pose;
    BodyTrackStats stats;
    int outliers_in_row = 0;
    std::array<Nanos, kRateWindow> receipts{};
    std::size_t next_receipt = 0;
    std::size_t receipts_kept = 0;
  };
  bool take(Body& b, const BodyPose& p, Nanos exposure, Nanos received, std::uint64_t sequence);

  std::vector<Body> bodies_;
  PoseTableConfig config_;
  std::uint64_t unknown_ = 0;
};

}  // namespace flockd::mocap
