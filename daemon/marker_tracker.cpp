#include "daemon/marker_tracker.hpp"

#include <algorithm>
#include <cassert>

#include "formation/assignment.hpp"

namespace flockd::daemon {

namespace {
// Above any real cost: "this marker is not in this drone's gate". Finite: the assignment
// asserts finite costs.
constexpr double kFar = 1e12;
// Unseen this long, a drone's velocity says nothing more of where it is now.
constexpr double kForgetVelocity_s = 0.5;

// The squared distance from x to the segment [a, b].
double squared_distance_to_segment(const Eigen::Vector3d& x, const Eigen::Vector3d& a,
                                   const Eigen::Vector3d& b) {
  const Eigen::Vector3d ab = b - a;
  const double len2 = ab.squaredNorm();
  const double u = len2 > 0 ? std::clamp((x - a).dot(ab) / len2, 0.0, 1.0) : 0.0;
  return (x - (a + u * ab)).squaredNorm();
}
}  // namespace

MarkerTracker::MarkerTracker(std::vector<std::string> bodies, std::vector<Eigen::Vector3d> start,
                             MarkerTrackerConfig config)
    : bodies_(std::move(bodies)), tracks_(bodies_.size()), config_(config) {
  assert(start.size() == bodies_.size());
  for (std::size_t i = 0; i < tracks_.size(); ++i) tracks_[i].position = start[i];
}

void MarkerTracker::name(mocap::PoseFrame& frame, Nanos exposure) {
  ++stats_.frames;
  if (!start_) {
    start_ = exposure;
    for (auto& t : tracks_) t.seen = exposure;
  }
  const std::size_t n = tracks_.size();
  const std::size_t m = frame.markers.size();
  std::vector<double>& dt = dt_;
  std::vector<double>& gate = gate_;
  dt.resize(n);
  gate.resize(n);
  Eigen::MatrixXd& cost = cost_;
  cost.setConstant(static_cast<Eigen::Index>(n), static_cast<Eigen::Index>(m + n), kFar);
  for (std::size_t i = 0; i < n; ++i) {
    const Track& t = tracks_[i];
    dt[i] = std::max(0.0, to_seconds(exposure - t.seen));
    // Where it can be: between where it was (it stopped at once) and where its velocity
    // takes it (it kept going, for half a second at most), within the gate. A drone hidden
    // while it flies is found where it went, and one that stopped where it stopped.
    const Eigen::Vector3d kept_going = t.position + t.velocity * std::min(dt[i], kForgetVelocity_s);
    gate[i] = std::min(config_.max_gate_m, config_.margin_m + config_.max_speed_m_s * dt[i]);
    const double g2 = gate[i] * gate[i];
    const auto row = static_cast<Eigen::Index>(i);
    for (std::size_t j = 0; j < m; ++j) {
      const double d2 = squared_distance_to_segment(frame.markers[j], t.position, kept_going);
      if (d2 <= g2) cost(row, static_cast<Eigen::Index>(j)) = d2;
    }
    // Its own "not seen" column: no cheaper than a marker at its gate's edge.
    cost(row, static_cast<Eigen::Index>(m + i)) = g2;
  }
  const std::vector<int> assignment = formation::assign_min_cost(cost);
  frame.bodies.clear();
  frame.bodies.reserve(n);
  std::size_t taken = 0;
  for (std::size_t i = 0; i < n; ++i) {
    mocap::BodyPose b;
    b.name = bodies_[i];
    const auto j = static_cast<std::size_t>(assignment[i]);
    const bool seen =
        j < m && cost(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(j)) < kFar;
    if (seen) {
      Track& t = tracks_[i];
      const Eigen::Vector3d& p = frame.markers[j];
      if (t.ever && dt[i] > 1e-3 && dt[i] < kForgetVelocity_s) {
        t.velocity = 0.5 * t.velocity + 0.5 * (p - t.position) / dt[i];
      } else {
        t.velocity.setZero();
      }
      t.position = p;
      t.seen = exposure;
      t.ever = true;
      b.tracked = true;
      b.position = p;
      ++stats_.assigned;
      ++taken;
    } else {
      b.tracked = false;
      b.position = tracks_[i].position;
      ++stats_.missed;
    }
    frame.bodies.push_back(std::move(b));
  }
  stats_.stray += m - taken;
}

}  // namespace flockd::daemon
