#pragma once
// The compiler: one drone's reference over a window, fitted as the pieces the high-level
// commander plays, within a tolerance, in as few bytes as the format allows.
//
// Each piece matches the reference's position, velocity and acceleration at both of its
// ends (so consecutive pieces join with C2 continuity, up to the format's quantization) and
// fits the reference in between by least squares with the two degree-7 terms left free
// (tau^3 (1 - tau)^3 and tau^4 (1 - tau)^3, which leave the ends alone). Pieces are as long
// as the tolerance allows, found by bisection, in whole sample steps (5 ms by default).
//
// The report is measured on what was encoded: the bytes are decoded again and evaluated
// against the reference on every sample, so float rounding (poly4d) and the millimetre
// control points (compressed) are in it.

#include <Eigen/Core>
#include <cstdint>
#include <functional>
#include <span>
#include <string_view>
#include <vector>

#include "base/result.hpp"

namespace flockd::trajectory {

// The reference at one instant, in the world frame of the drone's estimator.
struct ReferencePoint {
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
  Eigen::Vector3d velocity = Eigen::Vector3d::Zero();
  Eigen::Vector3d acceleration = Eigen::Vector3d::Zero();
  double yaw = 0.0;       // rad
  double yaw_rate = 0.0;  // rad/s
};
using ReferenceFunction = std::function<ReferencePoint(double t)>;

enum class TrajectoryFormat { poly4d, compressed };
std::string_view to_string(TrajectoryFormat f);

// The floors: 5 mm, 2 degrees, 0.05 m/s.
struct FitTolerance {
  double position_m = 0.005;
  double yaw_rad = 2.0 * 3.14159265358979323846 / 180.0;
  double velocity_m_s = 0.05;
};

struct CompileOptions {
  TrajectoryFormat format = TrajectoryFormat::compressed;
  FitTolerance tolerance;
  double max_piece_s = 4.0;
  double min_piece_s = 0.02;
  // compile_trajectory samples the reference this often (a whole number of ms); pieces are
  // whole steps long, fitted to and checked on the samples.
  double sample_step_s = 0.005;
  std::size_t max_bytes = 4096;  // the part of the trajectory memory this upload may use
  // The compressed format carries a yaw: only for firmware that reads its stored yaw in
  // tenths of a degree (2026.08 and later, compressed_format.hpp). Off, a yaw must stay 0.
  bool compressed_yaw = false;
};

struct FitReport {
  double max_position_error_m = 0.0;
  double max_yaw_error_rad = 0.0;
  double max_velocity_error_m_s = 0.0;
  // At the joints, between the end of one decoded piece and the start of the next.
  double max_joint_position_jump_m = 0.0;
  double max_joint_velocity_jump_m_s = 0.0;
  double max_joint_acceleration_jump_m_s2 = 0.0;
  std::size_t pieces = 0;
  std::size_t bytes = 0;
  double duration_s = 0.0;
};

struct CompiledTrajectory {
  TrajectoryFormat format = TrajectoryFormat::compressed;
  std::vector<std::uint8_t> bytes;  // the trajectory memory image
  std::uint8_t n_pieces = 0;        // what define_trajectory says (poly4d: the pieces)
  FitReport report;
};

// The reference over [t0, t1], as `options.format`. Errors: a stretch that no piece of
// min_piece_s fits, a trajectory larger than max_bytes (or 255 poly4d pieces), a position
// outside the compressed format's +-32.767 m, or, for the compressed format without
// compressed_yaw, a yaw that is not zero (firmware before 2026.08 reads its stored yaw at
// another scale: see compressed_format.hpp).
Result<CompiledTrajectory> compile_trajectory(const ReferenceFunction& reference, double t0,
                                              double t1, const CompileOptions& options);
// The same from samples of the reference, samples[k] at k step_s from the trajectory's start
// (step_s a whole number of ms): what the daemon passes, sampled once per drone.
Result<CompiledTrajectory> compile_samples(std::span<const ReferencePoint> samples, double step_s,
                                           const CompileOptions& options);

// The encoded trajectory evaluated in double at t (seconds from its start), from its
// bytes: what the report measures. After the end, the end.
struct DecodedPoint {
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
  Eigen::Vector3d velocity = Eigen::Vector3d::Zero();
  Eigen::Vector3d acceleration = Eigen::Vector3d::Zero();
  double yaw = 0.0;
};
Result<std::function<DecodedPoint(double)>> decoded_trajectory(const CompiledTrajectory& c);

}  // namespace flockd::trajectory
