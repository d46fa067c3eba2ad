#include "formation/reynolds_metrics.hpp"

#include <algorithm>
#include <cassert>
#include <cmath>

namespace flockd::formation {

void RunningStat::add(double x) {
  ++n_;
  const double delta = x - mean_;
  mean_ += delta / static_cast<double>(n_);
  m2_ += delta * (x - mean_);
  min_ = std::min(min_, x);
  max_ = std::max(max_, x);
}

double RunningStat::stddev() const {
  if (n_ < 2) return 0.0;
  return std::sqrt(std::max(0.0, m2_ / static_cast<double>(n_)));
}

ReynoldsMetrics::ReynoldsMetrics(std::size_t drones, MetricsWindow window)
    : n_(drones), window_(window) {
  assert(window_.t_begin <= window_.t_end);
  summary_.cohesion.resize(n_);
  summary_.reference_error.resize(n_);
  summary_.alignment.resize(n_);
  summary_.separation.assign(n_, std::vector<RunningStat>(n_));
}

void ReynoldsMetrics::add(double t, const VcState& vc, std::span<const DroneSample> drones) {
  assert(drones.size() == n_ && "ReynoldsMetrics::add: wrong number of drones");
  const bool in_window = t >= window_.t_begin && t <= window_.t_end;

  if (in_window) {
    // R = Rz(yaw); the drone's velocity seen in the (translating and rotating) VC frame is
    // R^T (v_i - v_VC - w x (p_i - p_VC)).
    const Mat3 r_t = Eigen::AngleAxisd(vc.yaw, Vec3::UnitZ()).toRotationMatrix().transpose();
    const Vec3 w = vc.angular_velocity();
    for (std::size_t i = 0; i < n_; ++i) {
      const DroneSample& d = drones[i];
      if (!d.attached) continue;
      const Vec3 r = d.position - vc.position;
      summary_.cohesion[i].add(r.norm());
      summary_.reference_error[i].add((d.position - d.ref_position).norm());
      const Vec3 rel = r_t * (d.velocity - vc.velocity - w.cross(r));
      summary_.alignment[i].add(rel.norm());
    }
  }

  for (std::size_t i = 0; i < n_; ++i) {
    if (!drones[i].attached) continue;
    for (std::size_t j = i + 1; j < n_; ++j) {
      if (!drones[j].attached) continue;
      const double dist = (drones[i].position - drones[j].position).norm();
      if (in_window) {
        summary_.separation[i][j].add(dist);
        summary_.separation[j][i].add(dist);
      }
      if (dist < summary_.min_separation) {
        summary_.min_separation = dist;
        summary_.min_pair_i = static_cast<int>(i);
        summary_.min_pair_j = static_cast<int>(j);
        summary_.min_separation_t = t;
      }
    }
  }
}

}  // namespace flockd::formation
