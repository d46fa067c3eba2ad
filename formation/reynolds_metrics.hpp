#pragma once
// Reynolds metrics exactly as the paper defines them, from sampled actual and reference
// states:
//   cohesion        ||P_i - P_VC||                               (per drone)
//   separation      ||P_i - P_j||                                (per pair)
//   alignment       ||P_i'^VC||: the drone's velocity relative to the moving VC frame,
//                   R^T (v_i - v_VC - w x (p_i - p_VC))           (per drone)
//   reference error ||P_i - P_i^ref||                            (per drone)
// Mean and standard deviation over a steady-state window [t_begin, t_end]; the minimum
// pair separation over every sample given (the whole flight).

#include <cstddef>
#include <limits>
#include <span>
#include <vector>

#include "formation/vc_trajectory.hpp"

namespace flockd::formation {

// Running mean and population standard deviation (Welford).
class RunningStat {
 public:
  void add(double x);
  std::size_t count() const { return n_; }
  double mean() const { return mean_; }
  double stddev() const;  // population std; 0 for fewer than 2 samples
  double min() const { return min_; }
  double max() const { return max_; }

 private:
  std::size_t n_ = 0;
  double mean_ = 0.0, m2_ = 0.0;
  double min_ = std::numeric_limits<double>::infinity();
  double max_ = -std::numeric_limits<double>::infinity();
};

// One drone at one instant.
struct DroneSample {
  Vec3 position = Vec3::Zero();      // actual (measured or simulated)
  Vec3 velocity = Vec3::Zero();      // actual, world frame
  Vec3 ref_position = Vec3::Zero();  // its reference at the same instant
  bool attached = true;              // detached drones are left out of every metric
};

struct MetricsWindow {
  double t_begin = 0.0;
  double t_end = std::numeric_limits<double>::infinity();
};

struct ReynoldsSummary {
  std::vector<RunningStat> cohesion;                 // [i]
  std::vector<RunningStat> reference_error;          // [i]
  std::vector<RunningStat> alignment;                // [i]
  std::vector<std::vector<RunningStat>> separation;  // [i][j], symmetric, diagonal empty
  double min_separation = std::numeric_limits<double>::infinity();  // whole flight
  int min_pair_i = -1, min_pair_j = -1;
  double min_separation_t = 0.0;
};

class ReynoldsMetrics {
 public:
  ReynoldsMetrics(std::size_t drones, MetricsWindow window);

  // drones.size() must equal the count given at construction. Allocates nothing.
  void add(double t, const VcState& vc, std::span<const DroneSample> drones);
  const ReynoldsSummary& summary() const { return summary_; }

 private:
  std::size_t n_;
  MetricsWindow window_;
  ReynoldsSummary summary_;
};

}  // namespace flockd::formation
