#pragma once
// Single-marker tracking (positioning.mocap.tracking: single_marker), as Crazyswarm's object
// tracker does it for big swarms: each drone carries one marker, the mocap sends unlabelled
// points, and the identities are kept here. Each frame every drone may be anywhere on the
// segment from its last position (it stopped at once) to where its velocity takes it (it
// kept going, for half a second at most); the markers are assigned to the drones by the
// optimal assignment of squared distances to those segments (formation/assignment.hpp),
// each drone allowed only the markers within its gate of it (the distance max_speed allows
// since its last marker, plus a margin, at most max_gate); a drone with none in its gate,
// or whose best is taken by a nearer claim, is untracked this frame. Markers assigned to no drone
// (reflections, other objects) are counted. A drone starts at its pad.
//
// No attitude: one marker does not give one (the drones' estimators keep their own yaw,
// positioning.mocap.send must be positions). Identity holds while no two drones come within
// a gate of each other's prediction in one frame: at 100 Hz and 3 m/s a gate is 8 cm, far
// below any d_min.

#include <Eigen/Core>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "base/clock.hpp"
#include "mocap/pose_frame.hpp"

namespace flockd::daemon {

struct MarkerTrackerConfig {
  double max_speed_m_s = 10.0;  // positioning.mocap.max_speed_m_s
  double margin_m = 0.05;       // added to every gate: noise, a frame's jitter
  double max_gate_m = 0.5;      // a drone unseen for long is looked for no farther
};

struct MarkerTrackerStats {
  std::uint64_t frames = 0;
  std::uint64_t assigned = 0;  // drone positions named
  std::uint64_t missed = 0;    // a drone with no marker in its gate
  std::uint64_t stray = 0;     // markers no drone took
};

class MarkerTracker {
 public:
  // One body per drone, named as the pose table knows it, and where each starts.
  MarkerTracker(std::vector<std::string> bodies, std::vector<Eigen::Vector3d> start,
                MarkerTrackerConfig config);

  // The frame's markers, named: `frame.bodies` becomes one body per drone (tracked with its
  // marker's position, or untracked), the markers are left as they came. `exposure` is the
  // frame's time on flockd's clock.
  void name(mocap::PoseFrame& frame, Nanos exposure);

  const MarkerTrackerStats& stats() const { return stats_; }

 private:
  struct Track {
    Eigen::Vector3d position = Eigen::Vector3d::Zero();
    Eigen::Vector3d velocity = Eigen::Vector3d::Zero();
    Nanos seen{0};
    bool ever = false;  // seen at least once (else at its pad since the start)
  };
  std::vector<std::string> bodies_;
  std::vector<Track> tracks_;
  MarkerTrackerConfig config_;
  MarkerTrackerStats stats_;
  std::optional<Nanos> start_;  // the first frame's exposure: the pads' time
  // Per frame, kept across frames: no allocation once the sizes settle.
  std::vector<double> dt_, gate_;
  Eigen::MatrixXd cost_;
};

}  // namespace flockd::daemon
